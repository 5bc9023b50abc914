"""A run's manifest (``manifest.json``): what the run is and where it came from (command lines,
package versions, git commit, seeds and times), written atomically (write, then rename), and the
first difference between two specs (a resume of another sweep is refused by it)."""
from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

from .errors import InputError

MANIFEST = "manifest.json"
PACKAGES = ("causalbench_sar", "numpy", "scipy", "pandas", "networkx", "torch", "cdt", "gadjid",
            "CausalDisco", "joblib", "dask", "distributed", "gymnasium", "stable-baselines3")


def now() -> str:
    """The current UTC time in ISO 8601, to the second."""
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def package_versions() -> dict[str, str | None]:
    """Installed versions of the packages that shape results (None where one is missing)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit() -> dict[str, Any] | None:
    """The git commit of the toolkit's source tree and whether it had local changes, if in git."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": head, "dirty": bool(dirty)}


def _json_default(value: Any) -> Any:
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    return str(value)


def read_manifest(run_dir: str | Path) -> dict[str, Any]:
    """The manifest of a run directory; a missing or unreadable one is an InputError."""
    path = Path(run_dir) / MANIFEST
    if not path.exists():
        raise InputError(f"{run_dir}: not a run directory (no {MANIFEST})")
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: unreadable manifest ({exc})") from None


def write_manifest(run_dir: str | Path, manifest: Mapping[str, Any]) -> Path:
    """Write the manifest atomically: to a temporary file, flushed, then renamed over the old one."""
    path = Path(run_dir) / MANIFEST
    tmp = path.with_suffix(".json.tmp")
    with open(tmp, "w") as fh:
        json.dump(manifest, fh, indent=2, sort_keys=False, default=_json_default)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def _first_difference(old: Any, new: Any, where: str = "") -> str:
    """The first place two JSON values differ, as ``field: old -> new``."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in list(old) + [k for k in new if k not in old]:
            if old.get(key) != new.get(key):
                return _first_difference(old.get(key), new.get(key), f"{where}.{key}" if where else key)
    return f"{where or 'spec'}: {json.dumps(old, default=str)} -> {json.dumps(new, default=str)}"
