"""Reading a run (or a directory of runs) and summarising it: ``collect``, the per-(universe,
learner, n) summary with its computed baselines, and the artefact checks (sortability)."""
from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import fitting, metrics, orientation, runs
from ..curves import KEYS, per_dataset, samples_to_target, summarise
from ..errors import InputError
from .labels import CURVE_METRICS, SORTABILITY, SORTABILITY_WARN, label, universe_of
from .page import fmt
from .ranking import class_panel


@dataclass
class Runs:
    """Everything a report reads from a run directory.

    ``rows`` holds every fit of every run found; ``curves`` the rows to draw against samples
    (the curve runs', or every row when there are only scale runs); ``scale`` the samples-to-target
    tables of the scale runs (``scale_table`` format); ``manifests`` each run's path and manifest.
    """

    rows: pd.DataFrame
    curves: pd.DataFrame
    scale: pd.DataFrame
    manifests: list[tuple[Path, dict[str, Any]]]


SCALE_COLUMNS = ["universe", "param", "value", "learner", "learner_params", "metric", "op", "target",
                 "n", "ci_low", "ci_high", "datasets", "excluded"]


def scale_table(result: pd.DataFrame) -> pd.DataFrame:
    """A ``curves.samples_to_target`` result in the report's long form: its parameter column
    (such as ``nodes``) becomes ``param`` (the name) and ``value``, giving ``SCALE_COLUMNS``."""
    fixed = {"universe", "learner", "learner_params", "metric", "op", "target", "n", "ci_low",
             "ci_high", "datasets", "excluded"}
    if "excluded" not in result.columns:
        result = result.assign(excluded="")
    extra = [c for c in result.columns if c not in fixed]
    if len(extra) != 1 or not fixed <= set(result.columns):
        raise InputError("scale: expected a curves.samples_to_target table (universe, PARAM, learner, "
                         f"learner_params, metric, op, target, n, ci_low, ci_high, datasets), got "
                         f"columns {list(result.columns)}")
    out = result.rename(columns={extra[0]: "value"}).assign(param=extra[0])
    return out[SCALE_COLUMNS].reset_index(drop=True)


def collect(run_dir: str | os.PathLike[str], *, min_success: int | None = None) -> Runs:
    """Read a run directory, or a directory holding runs (any depth), into a ``Runs``.

    A scale run (manifest kind ``scale`` with ``scale: {param, target}``; ``target`` may be a list)
    contributes its ``samples_to_target`` tables (``min_success`` passes to it); its rows join
    ``rows``. Manifests without results (such as a reproduction's own) are kept for the metadata.
    """
    root = Path(run_dir)
    paths = sorted({p.parent for p in root.glob(f"**/{runs.MANIFEST}")} |
                   {p.parent for p in root.glob(f"**/{runs.RESULTS}")})
    manifests = [(p, runs.read_manifest(p)) for p in paths if (p / runs.MANIFEST).exists()]
    loaded, curve_parts, scales = [], [], []
    for path, manifest in [(p, m) for p, m in manifests if (p / runs.RESULTS).exists()]:
        rows = runs.load(path)
        loaded.append(rows)
        if manifest.get("kind") == "scale":
            info = manifest.get("scale") or {}
            targets = info.get("target", [])
            for target in [targets] if isinstance(targets, str) else targets:
                scales.append(scale_table(samples_to_target(rows, target, by=info["param"],
                                                            min_success=min_success)))
        else:
            curve_parts.append(rows)
    if not loaded:
        raise InputError(f"{run_dir}: no run found (no {runs.RESULTS} in it or below it)")
    rows = pd.concat(loaded, ignore_index=True)
    curves = pd.concat(curve_parts, ignore_index=True) if curve_parts else rows
    scale = pd.concat(scales, ignore_index=True) if scales else pd.DataFrame(columns=SCALE_COLUMNS)
    return Runs(rows, curves, scale, manifests)


@dataclass
class Context:
    """What every section reads: the run, its summary, its per-dataset scores (for the paired
    comparisons), the paper's numbers (or None), where the figures go, and the minimum of fitted
    datasets a point needs."""

    found: Runs
    summary: pd.DataFrame
    datasets: pd.DataFrame
    paper: dict[str, Any] | None
    out: Path
    min_success: int | None

    @property
    def compared(self) -> list[str]:
        """The metrics the report compares: the corrected ones, the CPDAG-to-CPDAG SHD where a
        learner returns no DAG, and, in paper mode, the paper's."""
        names = list(CURVE_METRICS) + (["cpdag_shd"] if class_panel(self.summary) else []) + (
            [self.paper["shd_metric"], self.paper["precision_metric"]] if self.paper else [])
        return [m for m in dict.fromkeys(names) if m in set(self.summary["metric"])]




def _scored(rows: pd.DataFrame, present: Sequence[str]) -> pd.DataFrame:
    """The rows of the named metrics, with the sortnregress baseline's rows from a
    ``--sortnregress`` sweep's artefact columns (``sortnregress_rows``) when it was not fitted."""
    cols = KEYS + ["n", "replicate", "restart", "error", *present]
    artefact = sortnregress_rows(rows, present)
    return pd.concat([rows[cols], artefact], ignore_index=True) if len(artefact) else rows[cols]


def _empty_scores(rows: pd.DataFrame, present: Sequence[str]) -> dict[tuple[str, str], dict[str, float]]:
    """Per (universe, universe_params) of a run that did not fit the empty graph: its exact scores
    (an empty prediction does not depend on the data; SID NaN under hidden confounding)."""
    if (rows["learner"] == "empty").any():
        return {}
    out = {}
    for u, up in rows[["universe", "universe_params"]].drop_duplicates().itertuples(index=False):
        uni = universe_of(u, up)
        if uni is not None:
            truth = uni.true_adjacency()
            empty = np.zeros(truth.shape)
            scores = (metrics.evaluate(truth, empty) | orientation.scores(truth, empty, "DAG")
                      | ({"sid": math.nan} if fitting.sid_note(uni) else {}))
            out[(u, up)] = {m: scores[m] for m in present}
    return out


def summary_table(rows: pd.DataFrame, metric_names: Sequence[str]) -> pd.DataFrame:
    """``curves.summarise`` of the named metrics (those present), labelled (columns ``U``, ``L``),
    with the empty baseline computed from each universe's true graph when the run did not fit it
    (its scores are exact: ``count`` 0, a zero-width interval), and the sortnregress baseline from
    a ``--sortnregress`` sweep's artefact columns when the run did not fit it as a learner."""
    present = [m for m in metric_names if m in rows.columns]
    summary = summarise(_scored(rows, present))
    extra = [(u, up, "empty", "{}", int(n), m, s[m], 0.0, s[m], s[m], 0, 0, 0, 0, 0, False)
             for (u, up), s in _empty_scores(rows, present).items()
             for n in sorted(rows.loc[(rows["universe"] == u) & (rows["universe_params"] == up), "n"].unique())
             for m in present]
    if extra:
        summary = pd.concat([summary, pd.DataFrame(extra, columns=summary.columns)], ignore_index=True)
    return label(summary)


def dataset_table(rows: pd.DataFrame, metric_names: Sequence[str]) -> pd.DataFrame:
    """The per-dataset scores behind ``summary_table`` (``curves.per_dataset``: one row per
    universe, learner, n and replicate, restarts averaged), labelled, with the same computed
    baselines: the empty graph's exact scores on every dataset of its universe. The paired
    comparisons (``beats.verdicts``) read it."""
    present = [m for m in metric_names if m in rows.columns]
    ds = per_dataset(_scored(rows, present))
    extra = [ds.loc[(ds["universe"] == u) & (ds["universe_params"] == up)].drop_duplicates(["n", "replicate"])
             .assign(learner="empty", learner_params="{}", **s) for (u, up), s in _empty_scores(rows, present).items()]
    return label(pd.concat([ds, *extra], ignore_index=True) if extra else ds)


def sortnregress_rows(rows: pd.DataFrame, metric_names: Sequence[str]) -> pd.DataFrame:
    """The sortnregress artefact check of a sweep run with ``--sortnregress`` (columns
    ``sortnregress_<metric>``, the same on every row of a dataset) as rows of a learner
    ``sortnregress``, one per dataset (universe, n, replicate, restart); a dataset with no value
    is a failed fit. Empty when the run has no such columns or fitted sortnregress itself."""
    extra = [m for m in metric_names if f"{fitting.SORTNREGRESS}_{m}" in rows.columns]
    keys = ["universe", "universe_params", "n", "replicate", "restart"]
    if not extra or (rows["learner"] == fitting.SORTNREGRESS).any():
        return pd.DataFrame(columns=KEYS + ["n", "replicate", "restart", "error", *metric_names])
    data = rows.drop_duplicates(keys)[keys + [f"{fitting.SORTNREGRESS}_{m}" for m in extra]]
    data = data.rename(columns={f"{fitting.SORTNREGRESS}_{m}": m for m in extra})
    fitted = data[extra].notna().any(axis=1)
    return data.assign(learner=fitting.SORTNREGRESS, learner_params="{}",
                       error=np.where(fitted, "", "sortnregress artefact check not fitted"))


def sortability_table(rows: pd.DataFrame, *, per_n: bool = False) -> pd.DataFrame:
    """Per universe (columns ``U``, ``universe``, ``universe_params``, ``n``): the mean over its
    datasets at its largest sampled n (each replicate and restart once, whatever the learners) of
    the data's var- and R^2-sortability (``metrics.sortability``; NaN where undefined, such as a
    truth with no edge), with ``datasets`` (datasets at that n) and ``<score> datasets`` (those with
    a value); ``per_n`` gives one row per universe and n instead. Never averaged over n: at tiny n
    the estimate sits near 0.5 by noise, which would hide a high value at the n that counts."""
    present = [c for c in SORTABILITY if c in rows.columns]
    keys = ["universe", "universe_params", "n", "replicate", "restart"]
    data = label(rows.drop_duplicates(keys).assign(learner="", learner_params="{}"))
    out = []
    for (U, u, up), g in data.groupby(["U", "universe", "universe_params"], sort=False):
        for n in sorted(g["n"].unique()) if per_n else [g["n"].max()]:
            at = g[g["n"] == n]
            values = {c: at[c].astype(float) for c in present}
            out.append((U, u, up, int(n), len(at), *(v.mean() for v in values.values()),
                        *(int(v.notna().sum()) for v in values.values())))
    return pd.DataFrame(out, columns=["U", "universe", "universe_params", "n", "datasets", *present,
                                      *(f"{c} datasets" for c in present)])


def sortability_warnings(table_: pd.DataFrame, standardized: bool = False) -> list[str]:
    """Plain sentences for each universe whose mean sortability at its largest n
    (``sortability_table``) exceeds ``SORTABILITY_WARN``. Var-sortability is of the data as sampled: when the learners saw them
    ``standardized`` (unit variances) it could not be exploited, and the sentence says so; R^2 is
    unchanged by scaling, so R^2-sortability applies either way."""
    out = []
    for r in table_.itertuples(index=False):
        values = r._asdict()
        var, r2 = values.get("var_sortability", math.nan), values.get("r2_sortability", math.nan)
        if var > SORTABILITY_WARN:
            out.append(f"{r.U}: var-sortability {fmt(var)} > {fmt(SORTABILITY_WARN)} at n = {r.n}: sorting the variables by "
                       "their variance alone recovers most of the causal order (Reisach et al. 2021). "
                       + ("The learners saw standardised data (every variance 1), so they could not use it."
                          if standardized else
                          "A learner can score well here from the data's scale rather than from learning; "
                          "compare it with sortnregress and rerun with --standardize."))
        if r2 > SORTABILITY_WARN:
            out.append(f"{r.U}: R^2-sortability {fmt(r2)} > {fmt(SORTABILITY_WARN)} at n = {r.n}: sorting by R^2 (each "
                       "variable regressed on all others) recovers most of the causal order, and standardising "
                       "does not change R^2; compare the learners with r2-sortnregress.")
    return out


def standardization(manifests: Sequence[tuple[Path, dict[str, Any]]]) -> tuple[str, bool]:
    """What data the learners saw, from the runs' sweep specs (``SweepSpec.standardize``; a spec
    without it is raw): a sentence for the report's header, and whether every run standardised."""
    flags = {path: bool(m["spec"].get("standardize", False)) for path, m in manifests if "spec" in m}
    if flags and all(flags.values()):
        return ("Data: standardised: every learner fitted each dataset with its columns centred and scaled to "
                "unit variance (--standardize); the sortabilities are of the data as sampled.", True)
    if any(flags.values()):
        which = ", ".join(p.name for p, on in flags.items() if on)
        return (f"Data: mixed: the runs {which} standardised each dataset (--standardize), the others gave the "
                "learners raw (unstandardised) data.", False)
    return ("Data: raw (unstandardised) data: every learner fitted each dataset as sampled (--standardize "
            "gives them standardised data).", False)

