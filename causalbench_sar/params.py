"""Parameters written as text: ``NAME:key=value,key=value`` and ``key=value`` flags."""
from __future__ import annotations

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
