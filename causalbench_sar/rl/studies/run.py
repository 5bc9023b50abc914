"""One run of a collection (``RunTask``, ``run_task``: trained, then summarised in one row with
its discovery scores and belief ablation) and the stored rows read back (``load_rows``). The
orchestration that plans and runs the tasks is ``tie``."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ... import metrics, runs, universes
from ..agents import mind as mind_
from ..agents import spec as spec_
from ..agents import train as train_
from . import ablation, analysis

SUMMARY_COLUMNS = ["final_mgr", "final_mtt", "final_mmi", "final_mii", "best_mgr", analysis.T_TARGET,
                   analysis.S_TARGET, "target", "mgr_auc", "initial_mgr", "timesteps", "stopped_early", "seconds",
                   "fps", "cpu_seconds"]
SHIFT_COLUMNS = [f"final_shift_{m}" for m in ("mgr", "mtt", "mmi", "mii")]
LEGACY_COLUMNS = {"timesteps_to_0.9": analysis.T_TARGET, "seconds_to_0.9": analysis.S_TARGET}
"""Columns of collections stored before the target was a scenario's: their target was MGR 0.9."""


@dataclass(frozen=True)
class RunTask:
    """One A2C run of a collection: its key (the store's cell), labels, ``train`` arguments, and
    the collection's command line (for the run's manifest)."""

    key: str
    run_dir: str
    labels: dict[str, Any]
    options: dict[str, Any] = field(default_factory=dict)
    command: list[str] | None = None
    ablate: bool = False


def run_task(task: RunTask) -> dict[str, Any]:
    """Train one run (resuming it if its directory holds a checkpoint) and return its summary row:
    the labels, ``summarise_curve`` of its curve (with a shifted world its ``final_shift_*``), for
    a learned agent the discovered graph's scores (``shd``, ``shd_into``, ``shd_skeleton``,
    ``precision``, ``recall``) and parents, and with ``ablate`` the trained model's scores under
    each replaced belief (``ablation.ablate``, on the run's evaluation episodes)."""
    result = train_.train(run_dir=task.run_dir, progress=False, command=task.command, **task.options)
    row: dict[str, Any] = {"cell": task.key, **task.labels, "run": Path(task.run_dir).name,
                           **{k: result.summary[k] for k in SUMMARY_COLUMNS + SHIFT_COLUMNS if k in result.summary}}
    if task.ablate:
        row["belief_error"] = ablation.belief_error(task.run_dir)
        spec = spec_.RLSpec.from_dict(runs.read_manifest(task.run_dir)["spec"])
        cpu = time.process_time()
        row.update(ablation.ablate(task.run_dir, spec.eval_episodes))
        row["ablation_cpu_seconds"] = time.process_time() - cpu
    found = result.details.get("discovery")
    if found:
        found = {**found, "parents": result.details["belief"]["parents"]}
    if task.labels["agent"] == "online":
        found = online_discovery(task.run_dir)
    if found:
        row.update({k: found["scores"].get(k, math.nan) for k in ("shd", "shd_into", "shd_skeleton", "precision",
                                                                   "recall")})
        row["parents"] = ",".join(found["parents"])
        row["discovery_failure"] = found.get("failure")
    elif task.labels["agent"] == "oracle":
        row.update(shd=0.0, shd_into=0.0, shd_skeleton=0.0, precision=1.0, recall=1.0)
    if task.labels["agent"] == "online":  # last, so the store's columns keep one order whichever run ends first
        row["pushes_to_belief"] = ablation.pushes_to_belief(task.run_dir, KNOWN)
        row["first_fit_timesteps"] = first_fit(result.curve)
    return {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}


KNOWN = 0.05
"""The belief error below which the online mind counts as knowing movability (``pushes_to_belief``)."""


def first_fit(curve: pd.DataFrame) -> float:
    """The first evaluated timesteps at which an online run's mind had refitted (its belief no
    longer the 0.5 prior); NaN if it never did."""
    if "mind_fits" not in curve:
        return math.nan
    fitted = curve.loc[pd.to_numeric(curve["mind_fits"], errors="coerce") > 0]
    return float(fitted["timesteps"].iloc[0]) if len(fitted) else math.nan


def online_discovery(run_dir: str | Path) -> dict[str, Any] | None:
    """The online agent's last learned graph (``ablation.restored_mind``), scored against the
    truth like a learned agent's; None when no record was saved."""
    spec = spec_.RLSpec.from_dict(runs.read_manifest(run_dir)["spec"])
    mind = ablation.restored_mind(run_dir, spec)
    if mind is None:
        return None
    u = universes.from_spec(spec.universe)
    order = list(u.observed)
    adjacency = mind.learned_adjacency(order)
    return {"scores": {**metrics.evaluate(u.true_adjacency(), adjacency, with_sid=False),
                       "shd_into": metrics.shd_into(u.true_adjacency(), adjacency, order.index(mind_.TARGET))},
            "parents": list(mind.parents_)}


def load_rows(run_dir: str | Path) -> pd.DataFrame:
    """The summary rows of a collection, with numeric columns numeric (NULL as NaN) and the run
    store's sweep columns that a collection leaves empty dropped."""
    rows = runs.load(run_dir).rename(columns=LEGACY_COLUMNS)
    if "target" not in rows:
        rows["target"] = 0.9
    unused = [c for c in runs.BASE_COLUMNS if c not in ("cell", "universe", "learner", "n", "seed", "seconds")]
    rows = rows.drop(columns=[c for c in unused if c in rows and rows[c].isna().all()])
    for col in [*SUMMARY_COLUMNS, *SHIFT_COLUMNS, "n", "shd", "shd_into", "shd_skeleton", "precision", "recall"]:
        if col in rows.columns and col != "stopped_early":
            rows[col] = pd.to_numeric(rows[col], errors="coerce")
    return rows


def with_belief_error(rows: pd.DataFrame, root: Path) -> pd.DataFrame:
    """The rows with ``belief_error`` (``ablation.belief_error``) filled in from the run folders
    where a collection stored before it existed lacks it."""
    have = rows["belief_error"] if "belief_error" in rows else pd.Series(np.nan, index=rows.index)
    fill = [ablation.belief_error(root / "runs" / r) if pd.isna(v) and a != "none" and (root / "runs" / r).exists()
            else v for r, a, v in zip(rows["run"], rows["agent"], have)]
    return rows.assign(belief_error=pd.to_numeric(pd.Series(fill, index=rows.index), errors="coerce"))
