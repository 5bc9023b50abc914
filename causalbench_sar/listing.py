"""``runs list``: every run directory under a folder, with what its manifest and store say."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from .errors import InputError
from .manifest import MANIFEST, read_manifest
from .runs import RESULTS, _counts, store_problem

LIST_COLUMNS = ["run_dir", "kind", "created", "universes", "learners", "cells", "expected_cells", "failed",
                "finished", "problem"]
"""The columns of ``list_runs``."""


def _names(spec: Mapping[str, Any]) -> dict[str, str]:
    """The universes and learners a run's spec names, for ``list_runs``: a sweep's lists, one RL
    run's or a tie collection's universe (and learner), an active run's strategies."""
    def first(items: Any) -> str:
        return ",".join(str(i[0]) if isinstance(i, (list, tuple)) else str(i) for i in items or [])

    return {"universes": first(spec.get("universes")) or str(spec.get("universe") or ""),
            "learners": first(spec.get("learners")) or first(spec.get("strategies")) or str(spec.get("learner") or "")}


def list_runs(root: str | Path = "runs") -> pd.DataFrame:
    """One row per run directory under ``root`` (searched recursively for manifests): its path,
    kind, creation time, universes, learners, stored and expected cells, failed cells, whether
    the last invocation finished, and ``problem``: why the manifest or the store cannot be read
    ("" when both can; such a run is listed with what could be read, never skipped). The counts
    are nullable integers (missing where unknown). A missing ``root`` is an InputError."""
    if not Path(root).is_dir():
        raise InputError(f"--root {root}: no such folder")
    rows = []
    for manifest_path in sorted(Path(root).glob(f"**/{MANIFEST}")):
        run_dir = manifest_path.parent
        problem = ""
        try:
            manifest = read_manifest(run_dir)
            if not isinstance(manifest, dict):
                raise InputError(f"{manifest_path}: not a JSON object")
        except InputError:
            manifest, problem = {}, f"{MANIFEST} unreadable"
        spec = manifest.get("spec") if isinstance(manifest.get("spec"), dict) else {}
        stored, failed = 0, 0
        if (run_dir / RESULTS).exists():
            bad = store_problem(run_dir / RESULTS)
            if bad:
                problem = "; ".join(filter(None, [problem, f"{RESULTS} {bad}"]))
                stored = failed = None
            else:
                stored, failed = _counts(run_dir / RESULTS)
        history = manifest.get("history") or [{}]
        rows.append({
            "run_dir": str(run_dir), "kind": manifest.get("kind"), "created": manifest.get("created"),
            **_names(spec),
            "cells": stored, "expected_cells": manifest.get("expected_cells"), "failed": failed,
            "finished": history[-1].get("finished") is not None if manifest else None, "problem": problem,
        })
    df = pd.DataFrame(rows, columns=LIST_COLUMNS)
    for column in ("cells", "expected_cells", "failed"):
        df[column] = df[column].astype("Int64")
    df["finished"] = df["finished"].astype("boolean")
    return df
