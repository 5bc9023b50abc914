"""The bnlearn repository's networks as universes: reading their files, and the ``network`` family.

The files ship in ``universes/networks/`` (sources, licence and references in its README):
discrete networks as BIF (``NAME.bif.gz``) and linear-Gaussian ones as pgmpy's JSON
(``NAME.json``). A universe file with ``family = "network"`` and the parameter ``network``
(a shipped name, or a path to a ``.bif``, ``.bif.gz`` or ``.json`` file) becomes:

- discrete: one ``binary`` or ``categorical`` variable per node with its BIF levels (level code
  i is the i-th state the file lists); a root draws from its table as ``probs``, any other node
  has a ``cpt`` mechanism whose table is the node's BIF table (``cpt`` gives the layout);
- Gaussian: ``X = intercept + sum_j b_j Pa_j + N(0, variance)``, a ``linear-gaussian``
  mechanism with ``noise`` = sqrt(variance), and a root is ``normal(intercept, sqrt(variance))``.

BIF files are read by pgmpy's ``BIFReader`` (chosen by measurement over pyAgrum, see
docs/networks.md: it reads every bnlearn file, pyAgrum's parser rejects child's state
``Asy/Patch``, and it keeps the files' values in float64 where pyAgrum rounds them to float32).
Its parse costs seconds per file (it builds its pyparsing grammar each time), so the parsed
tables are cached: once per process, and on disk as ``.npz`` in ``cache_dir()`` keyed by the
SHA-256 of the file, so a file is parsed once per machine and an edited file is parsed again.
"""
from __future__ import annotations

import contextlib
import functools
import gzip
import hashlib
import io
import json
import logging
import math
import os
import warnings
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

CACHE_VERSION = 1  # bump when the cached layout changes: old entries are then ignored
SUFFIXES = (".bif.gz", ".bif", ".json")
ROW_TOLERANCE = 1e-3  # a BIF row may miss 1 by this much (rounded printed values); it is rescaled


@dataclass(frozen=True)
class Discrete:
    """A discrete network as its file gives it: nodes in file order, each node's states, its
    parents in its table's order, and its table of shape (*parent states, states)."""

    nodes: tuple[str, ...]
    states: tuple[tuple[str, ...], ...]
    parents: tuple[tuple[str, ...], ...]
    tables: tuple[np.ndarray, ...]


@dataclass(frozen=True)
class Gaussian:
    """A linear-Gaussian network: per node its parents, intercept, coefficients and variance."""

    nodes: tuple[str, ...]
    parents: tuple[tuple[str, ...], ...]
    intercepts: tuple[float, ...]
    weights: tuple[tuple[float, ...], ...]
    variances: tuple[float, ...]


def network_dir() -> Path:
    """Where the shipped network files are: ``networks/`` beside the universe files."""
    from .universes import universe_dir

    return universe_dir() / "networks"


def cache_dir() -> Path:
    """The on-disk cache of parsed BIF files: ``$CAUSALBENCH_CACHE`` if set, else
    ``$XDG_CACHE_HOME/causalbench_sar`` (``~/.cache/causalbench_sar``), folder ``networks``."""
    root = os.environ.get("CAUSALBENCH_CACHE") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache",
                                                         "causalbench_sar")
    return Path(root) / "networks"


def shipped() -> dict[str, Path]:
    """Every shipped network by name (the file name without its suffix)."""
    out = {}
    for path in sorted(network_dir().iterdir()):
        for suffix in SUFFIXES:
            if path.name.endswith(suffix):
                out[path.name[: -len(suffix)]] = path
    return out


def file_params(params: Mapping[str, Any]) -> tuple[str, ...]:
    """The parameters of a ``network`` universe that name a file (``families.PATHS``):
    ``network`` when it ends in a suffix of ``SUFFIXES``, none for a shipped network's name."""
    network = params.get("network")
    return ("network",) if isinstance(network, str) and network.endswith(SUFFIXES) else ()


def locate(network: Any, where: str) -> Path:
    """The file of the ``network`` parameter: a shipped name, or a path ending in a suffix of
    ``SUFFIXES``; anything else is an InputError naming ``where``."""
    if not isinstance(network, str) or not network:
        raise InputError(f"{where}: parameter network must be a network name or a file, got {network!r}")
    if network.endswith(SUFFIXES):
        path = Path(network).expanduser()
        if not path.is_file():
            raise InputError(f"{where}: parameter network {network!r}: no such file")
        return path
    files = shipped()
    if network not in files:
        raise InputError(f"{where}: parameter network: unknown network {network!r}; expected one of "
                         f"{', '.join(files)}, or a {', '.join(SUFFIXES)} file")
    return files[network]


def read(path: str | Path) -> Discrete | Gaussian:
    """The network in a file (by its suffix), parsed once per process and BIF files once per
    machine (see the module docstring); a file that cannot be read is an InputError naming it."""
    path = Path(path)
    try:
        blob = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return _read(str(path), hashlib.sha256(blob).hexdigest())


@functools.lru_cache(maxsize=64)
def _read(path: str, digest: str) -> Discrete | Gaussian:
    blob = Path(path).read_bytes()
    if path.endswith(".json"):
        return read_gaussian(blob, path)
    cached = cache_dir() / f"{digest}-v{CACHE_VERSION}.npz"
    with contextlib.suppress(OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile):
        return _from_npz(cached)
    if path.endswith(".gz"):
        try:
            blob = gzip.decompress(blob)
        except (OSError, EOFError):
            raise InputError(f"{path}: not a gzip file; expected a gzipped BIF file") from None
    net = read_bif(blob, path)
    with contextlib.suppress(OSError):
        _to_npz(net, cached)
    return net


def read_bif(blob: bytes, where: str) -> Discrete:
    """A discrete network from BIF text by pgmpy's ``BIFReader``: each node's states, parents
    and table (rows rescaled to sum to 1 when they miss it by at most ``ROW_TOLERANCE``)."""
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{where}: not a text file; expected a BIF file (UTF-8)") from None
    try:
        from pgmpy.readwrite import BIFReader
    except ImportError:
        raise InputError(f"{where}: reading BIF files needs pgmpy; install it with: pip install pgmpy") from None
    try:
        with _quiet():
            reader = BIFReader(string=text)
            model = reader.get_model()
    except Exception as exc:  # pgmpy's parse errors have no common type; each is bad input
        raise InputError(f"{where}: not a valid BIF file: {type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:200]}") from None
    if not reader.variable_names:
        raise InputError(f"{where}: not a BIF file: it declares no variable")
    nodes, states, parents, tables = [], [], [], []
    for node in reader.variable_names:  # file order
        cpd = model.get_cpds(node)
        if cpd is None:
            raise InputError(f"{where}: variable {node!r} has no probability block")
        values = np.moveaxis(np.asarray(cpd.values, dtype=np.float64), 0, -1)
        sums = values.sum(axis=-1)
        worst = float(np.abs(sums - 1).max())
        if worst > ROW_TOLERANCE:
            raise InputError(f"{where}: node {node!r}: a row of its table sums to 1 {'+-'} {worst:.3g}; "
                             f"expected rows summing to 1 (within {ROW_TOLERANCE:g})")
        nodes.append(str(node))
        states.append(tuple(str(s) for s in cpd.state_names[node]))
        parents.append(tuple(str(p) for p in cpd.variables[1:]))
        tables.append(values / sums[..., None])
    return Discrete(tuple(nodes), tuple(states), tuple(parents), tuple(tables))


def read_gaussian(blob: bytes, where: str) -> Gaussian:
    """A linear-Gaussian network from pgmpy's JSON (``nodes``; ``cpds``: per node ``parents``,
    ``coefficients`` with ``(Intercept)`` and one per parent, ``variance``), every field checked."""
    try:
        raw = json.loads(blob)
        nodes = [str(n) for n in raw["nodes"]]
        cpds = raw["cpds"]
        parents = [tuple(str(p) for p in cpds[n]["parents"]) for n in nodes]
        coefficients = [cpds[n]["coefficients"] for n in nodes]
        intercepts = [float(c["(Intercept)"][0]) for c in coefficients]
        weights = [tuple(float(c[p][0]) for p in ps) for c, ps in zip(coefficients, parents)]
        variances = [float(cpds[n]["variance"][0]) for n in nodes]
    except (ValueError, TypeError, KeyError, IndexError) as exc:
        reason = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc).splitlines()[0]
        raise InputError(f"{where}: not a linear-Gaussian network file (pgmpy JSON): {reason}") from None
    numbers = [*intercepts, *variances, *(w for ws in weights for w in ws)]
    if not all(math.isfinite(x) for x in numbers) or min(variances, default=0.0) < 0:
        raise InputError(f"{where}: coefficients must be finite and variances finite and >= 0")
    return Gaussian(tuple(nodes), tuple(parents), tuple(intercepts), tuple(weights), tuple(variances))


def variables(net: Discrete | Gaussian) -> list[dict[str, Any]]:
    """The universe variables of a network (see the module docstring), in file order."""
    if isinstance(net, Gaussian):
        out = []
        for node, ps, b, ws, var in zip(net.nodes, net.parents, net.intercepts, net.weights, net.variances):
            if ps:
                out.append({"name": node, "kind": "continuous",
                            "mechanism": {"kind": "linear-gaussian", "parents": list(ps), "weights": list(ws),
                                          "bias": b, "noise": math.sqrt(var)}})
            else:
                out.append({"name": node, "kind": "continuous",
                            "distribution": {"kind": "normal", "mean": b, "std": math.sqrt(var)}})
        return out
    out = []
    for node, states, ps, table in zip(net.nodes, net.states, net.parents, net.tables):
        v: dict[str, Any] = {"name": node, "kind": "binary"} if len(states) == 2 else \
            {"name": node, "kind": "categorical", "levels": len(states)}
        if ps:
            v["mechanism"] = {"kind": "cpt", "parents": list(ps), "table": table}
        else:
            v["probs"] = [float(p) for p in table]
        out.append(v)
    return out


def warm_up() -> None:
    """Read every shipped network once, so that later reads come from the on-disk cache
    (``make setup`` runs it; about 3-8 s per BIF file the first time)."""
    for path in shipped().values():
        read(path)


def family(params: dict, where: str) -> dict:
    """The ``network`` family: the variables of the network named by the parameter ``network``."""
    return {"variables": variables(read(locate(params.get("network"), where)))}


@contextlib.contextmanager
def _quiet() -> Any:
    """pgmpy's reader logs and warns about the files' style (and prints nothing useful)."""
    logger = logging.getLogger("pgmpy")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def _to_npz(net: Discrete, path: Path) -> None:
    """Write a parsed network to ``path`` atomically (a temporary file renamed into place)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"nodes": net.nodes, "states": net.states, "parents": net.parents,
            "shapes": [t.shape for t in net.tables]}
    values = np.concatenate([t.ravel() for t in net.tables]) if net.tables else np.zeros(0)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        np.savez(f, meta=np.array(json.dumps(meta)), values=values)
    os.replace(tmp, path)


def _from_npz(path: Path) -> Discrete:
    """A parsed network back from ``_to_npz``'s file (an OSError, EOFError, ValueError, KeyError
    or BadZipFile if it is missing or damaged: the caller then parses the BIF file again)."""
    with np.load(path, allow_pickle=False) as z:
        meta, values = json.loads(str(z["meta"])), z["values"]
    sizes = [math.prod(s) for s in meta["shapes"]]
    if sum(sizes) != values.size:
        raise ValueError(f"{path}: damaged cache entry")
    chunks = np.split(values, np.cumsum(sizes)[:-1]) if sizes else []
    tables = tuple(c.reshape(s) for c, s in zip(chunks, meta["shapes"]))
    return Discrete(tuple(meta["nodes"]), tuple(tuple(s) for s in meta["states"]),
                    tuple(tuple(p) for p in meta["parents"]), tables)
