"""Parameters written as text: ``NAME:key=value,key=value`` and ``key=value`` flags."""
from __future__ import annotations

import math
from typing import Any

from .errors import InputError


def parse_value(text: str) -> Any:
    """Read a scalar from text: bool (true/false), int, float, or else the string itself."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text.strip()


def parse_pairs(text: str, where: str) -> dict[str, Any]:
    """Parse ``k=v,k=v`` into a dict; ``where`` names the flag or spec in the error message."""
    out: dict[str, Any] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"{where}: expected key=value, got {item!r}")
        out[key.strip()] = parse_value(value)
    return out


def parse_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """Split ``NAME:k=v,...`` into the name and its parameters."""
    name, _, rest = spec.partition(":")
    if not name.strip():
        raise InputError(f"{spec!r}: expected NAME or NAME:key=value,...")
    return name.strip(), parse_pairs(rest, name.strip())


def split_specs(text: str) -> list[str]:
    """Split ``A:k=v,k=v,B,C:k=v`` into specs: an item holding ``=`` but no ``:`` continues the
    previous spec's parameters."""
    specs: list[str] = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        if "=" in item and ":" not in item and specs:
            specs[-1] += "," + item
        else:
            specs.append(item)
    return specs


EDGE_PARAMS = ("forbidden_edges", "required_edges")
"""Learner parameters that hold edge lists, written ``a->b;c->d`` on the command line."""

TRUE_WORDS, FALSE_WORDS = ("true", "1", "yes"), ("false", "0", "no")


def parse_edges(value: Any, where: str) -> list[list[str]]:
    """An edge list from ``a->b;c->d`` (empty text: no edges) or from a sequence of pairs."""
    if isinstance(value, str):
        items = [s.strip() for s in value.split(";") if s.strip()]
        pairs = [item.split("->") for item in items]
    elif isinstance(value, (list, tuple)):
        pairs = [list(p) if isinstance(p, (list, tuple)) else [p] for p in value]
    else:
        pairs = [[value]]
    out = []
    for pair in pairs:
        if len(pair) != 2 or not all(isinstance(x, str) and x.strip() for x in pair):
            shown = "->".join(map(str, pair))
            raise InputError(f"{where}: expected edges FROM->TO separated by ';' "
                             f"(such as texture->movability;shape->movability), got {shown!r}")
        out.append([pair[0].strip(), pair[1].strip()])
    return out


def parse_bool(value: Any, where: str) -> bool:
    """A strict boolean: True/False, 1/0, or the words true/false, yes/no, 1/0 (any case)."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in TRUE_WORDS + FALSE_WORDS:
        return value.strip().lower() in TRUE_WORDS
    raise InputError(f"{where}: expected true or false (also yes/no, 1/0), got {value!r}")


def coerce_params(defaults: dict[str, Any], params: dict[str, Any], name: str) -> dict[str, Any]:
    """Check learner ``name``'s parameters, given as text or values, against its constructor's
    defaults and return them typed; messages start with the name (``notears-linear: max_iter ...``).

    A parameter whose default is a bool must be a strict boolean (``parse_bool``); one whose
    default is an integer must be one (an integral float such as 1e3 becomes an int; above 64 bits,
    text and bools fail), one whose default is a float a finite real number; an
    edge-list parameter (``EDGE_PARAMS``) becomes a list of ``[from, to]`` pairs
    (``parse_edges``). A NaN is refused wherever it is given. Unknown names are an InputError
    listing the known ones. Values of the right type are returned as they were, so that
    already-typed parameters (as read back from a manifest) compare equal.
    """
    out: dict[str, Any] = {}
    for key, value in params.items():
        if key not in defaults:
            raise InputError(f"learner {name!r} has no parameter {key!r}; expected one of: {', '.join(defaults)}")
        default, flag = defaults[key], f"{name}: {key}"
        if key in EDGE_PARAMS:
            value = parse_edges(value, flag)
        elif isinstance(default, bool):
            value = parse_bool(value, flag)
        elif isinstance(default, int) and value is not None:
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if isinstance(value, bool) or not isinstance(value, int) or abs(value) >= 2**63:
                raise InputError(f"{flag} must be an integer (of at most 64 bits), got {value!r}")
        elif isinstance(default, float) and value is not None:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{flag} must be a finite number, got {value!r}")
        elif isinstance(value, float) and math.isnan(value):
            raise InputError(f"{flag} must be a number, got nan")
        out[key] = value
    return out
