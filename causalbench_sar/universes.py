"""The universe registry: small causal worlds described by TOML files in ``universes``/ (their model
``universe_model``, the checks of the file format ``universe_format``).

A universe file gives a name, a description, the paper figure it reproduces (if any), default
parameters, and its variables. Each variable has a ``kind`` (binary, categorical or continuous),
``levels`` or a root ``distribution``, may be ``hidden``, and, unless it is a root, a
``mechanism`` from a fixed set:

=================  ===========================================================  ==========
mechanism kind     value                                                        outcome
=================  ===========================================================  ==========
copy, not          the single parent, or 1 - parent                             binary
and, or, xor       logical function of binary parents                           binary
threshold          1[w . parents + bias > threshold]                            binary
logistic           Bernoulli(sigmoid(w . parents + bias))                       binary
linear-gaussian    w . parents + bias + noise (std ``noise``, or a distribution) continuous
cpt                a draw from ``table``'s row for the parents' levels (``cpt``)  binary or categorical
=================  ===========================================================  ==========

Binary outcomes of the logic and scored kinds take ``flip``: the probability the value is
inverted. A ``cpt`` mechanism's ``table`` holds P(value | parents) for every configuration of
its discrete parents (shape and row order in ``cpt``'s docstring). The true DAG is derived
from the mechanisms' parents and is never written twice. A string ``"$name"`` in a field is
replaced by the parameter ``name``. Families whose variable list depends on their parameters
(``paper-scaling``, ``er-linear``) and real data (``sachs``) name a builder in ``family``
(``families.FAMILIES``).

Wherever a universe name goes (``get``, ``from_spec``, every ``--universe``), a path to a
universe file goes too: a name ending in ``.toml`` or holding a ``/``. Such a universe's
``name`` is the file's absolute path, so ``get(u.name)`` finds it again in worker processes
and reports; its random streams are keyed by the name it declares and, for the files a family reads (a
dataset's data), their contents (``seed_name``, ``stream_keys``), so moving the files keeps their data.
"""
from __future__ import annotations

import functools
import json
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from . import data
from .errors import InputError
from .universe_format import TOP_FIELDS, VARIABLE_FIELDS, _need, build, file_params
from .universe_model import (DISTRIBUTION_ARGS, DISTRIBUTIONS, KINDS, LOGIC, MAX_LEVELS, MAX_VARIABLES,
                             MECHANISMS, SCALES, SCORED, Mechanism, Universe, Variable, parse_do)

__all__ = ["DISTRIBUTIONS", "DISTRIBUTION_ARGS", "KINDS", "LOGIC", "MAX_LEVELS", "MAX_VARIABLES", "MECHANISMS",
           "SCALES", "SCORED", "TOP_FIELDS", "VALIDATE_ROWS", "VARIABLE_FIELDS", "Mechanism", "Universe", "Variable",
           "absolute_spec", "build", "from_spec", "get", "is_file_name", "load_file", "names", "parse_do",
           "seed_name", "stream_keys", "universe_dir", "validate_file"]

VALIDATE_ROWS = 20  # rows ``validate_file`` draws, so that errors of sampling show at validation


def universe_dir() -> Path:
    """Where the universe files are: ``universes/`` of a checkout, or the copy inside the wheel."""
    checkout = Path(__file__).resolve().parent.parent / "universes"
    if checkout.is_dir():
        return checkout
    return Path(str(resources.files(__package__) / "_universes"))




def is_file_name(name: str) -> bool:
    """Whether a universe name is a path to a universe file (it ends in .toml or holds a /)."""
    return name.endswith(".toml") or "/" in name


def absolute_spec(spec: str) -> str:
    """A spec ``NAME[:k=v,...]`` whose name, when it is a universe file, is made an absolute
    path (so that a run resumed, reported or evaluated from another folder finds the file);
    other specs come back as they are."""
    name, sep, rest = spec.partition(":")
    if not is_file_name(name.strip()):
        return spec
    return str(Path(name.strip()).expanduser().resolve()) + sep + rest


def load_file(path: str | Path, **params: Any) -> Universe:
    """Read and validate one universe file; every error names the file and the field."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory; expected a universe .toml file") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file; expected a universe .toml file (UTF-8 TOML)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    return build(raw, params, where=str(path), folder=path.parent)


def validate_file(path: str | Path, **params: Any) -> Universe:
    """Read a universe file as ``load_file`` does, then draw a few rows and compute its true
    graph, so that a value only sampling would trip over is reported now, naming the file."""
    u = load_file(path, **params)
    try:
        u.sample(min(VALIDATE_ROWS, len(u.table)) if u.table is not None else VALIDATE_ROWS, 0)
        if u.has_truth:
            u.true_adjacency()
    except InputError:
        raise
    except (TypeError, ValueError, ArithmeticError) as exc:
        raise InputError(f"{path}: drawing {VALIDATE_ROWS} rows failed: {type(exc).__name__}: "
                         f"{' '.join(str(exc).split())}") from None
    return u


@functools.lru_cache(maxsize=1)
def _files() -> dict[str, Path]:
    out = {}
    for path in sorted(universe_dir().glob("*.toml")):
        out[tomllib.loads(path.read_text()).get("name", path.stem)] = path
    return out


def names() -> list[str]:
    """Every universe name in the registry."""
    return list(_files())


def get(name: str, **params: Any) -> Universe:
    """A universe by name with parameter overrides (``get("paper-2var-connected", flip=0.1)``),
    or from a universe file (``get("./my-world.toml", flip=0.1)``), named by its absolute path."""
    if is_file_name(name):
        u = load_file(absolute_spec(name), **params)
        u.name = absolute_spec(name)
        return u
    if name not in _files():
        raise InputError(f"unknown universe {name!r}; expected one of: {', '.join(_files())}, "
                         f"or a path to a universe .toml file")
    return load_file(_files()[name], **params)


@functools.lru_cache(maxsize=64)
def _declared(name: str) -> tuple[str, str | None, Path | None]:
    """A universe's declared name, family and folder (None for a name outside the registry)."""
    path = Path(name) if is_file_name(name) else _files().get(name)
    if path is None:
        return name, None, None
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    return str(_need(raw, "name", name)) if is_file_name(name) else name, raw.get("family"), path.parent


def seed_name(name: str) -> str:
    """The name a universe's random streams are keyed by (``data.cell_seed``): a registry name as it
    is, and for a universe file the ``name`` it declares, not its path, so that moving or copying
    the file keeps its data (and a copy of a registry file draws the registry world's data)."""
    return _declared(name)[0]


def stream_keys(name: str, params: dict[str, Any] | str) -> tuple[str, dict[str, Any] | str]:
    """The keys a universe's random streams are drawn by, ``data.cell_seed(root, tag,
    *stream_keys(name, params), ...)``: its ``seed_name`` and its resolved parameters (a dict, or
    their JSON text), in which every file the family reads (``families.PATHS``: a dataset's data
    and truth) is named by the SHA-256 of its bytes (``data.file_digest``) instead of its path.
    The data, not where it lies, fixes the streams: moving, renaming or copying the files (with
    their universe file or apart, run from any folder) keeps every subsample and fit, and an
    edited data file draws new ones. The declared name stays a key, as for every universe, so two
    universes over one file draw independent streams. Parameters naming no file come back as they
    are (so other universes keep their streams)."""
    declared, family, folder = _declared(name)
    values = json.loads(params) if isinstance(params, str) else params
    files = file_params(family, values, folder) if family is not None else {}
    if not files:
        return declared, params
    return declared, {**values, **{k: "sha256:" + data.file_digest(p) for k, p in files.items()}}


def from_spec(spec: str) -> Universe:
    """A universe from a command-line spec ``NAME:key=value,...``."""
    from .params import parse_spec

    name, params = parse_spec(spec)
    return get(name, **params)
