"""The report's tables and findings: where a learner does not beat a baseline, where the empty
graph scores high and why, and samples to target and stable points."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from .. import metrics, sweep
from .labels import BASELINES, curve_of, is_baseline, label, learner_order
from .page import fmt, ranges, span

TARGET = ("precision", ">=", 0.75)
"""The samples-to-target criterion for every run (the paper's 0.75, on edge precision)."""

STABLE_TOL: dict[str, float] = {"shd": 0.25, "shd_skeleton": 0.25, "precision": 0.05, "paper_precision": 0.05}
"""How far (absolute) a curve may stray from its plateau (``sweep.stable_from``) and still count as stable."""

EMPTY_WHY: dict[str, str] = {
    "precision": "it predicts no edge, hence no wrong edge, and a precision with nothing predicted "
                 "counts as 1 (the metrics' zero-denominator convention)",
    "paper_precision": "the AUPR of an all-zero score is (1 + share of true entries) / 2, and 1 when "
                       "the true skeleton is empty too",
    "aupr": "the AUPR of an all-zero score is (1 + share of true entries) / 2, not 0",
    "recall": "when the true graph has no edge there is nothing to miss, so recall counts as 1",
    "f1": "when both graphs are empty there is nothing to get wrong, so f1 counts as 1",
}
"""Why an empty prediction scores high on a metric (see the metrics module's docstring)."""


def baseline_findings(summary: pd.DataFrame, metric_names: Sequence[str]) -> list[str]:
    """Plain sentences: for each universe, learner, baseline and metric, the sampled n at which the
    learner's mean is not better than the baseline's (ties included), or that it beats every
    baseline at every n. A metric whose better direction is "neither" (nnz) is skipped."""
    out: list[str] = []
    for U in dict.fromkeys(summary["U"]):
        part = summary[summary["U"] == U]
        order = learner_order(part)
        bases = [L for L in order if is_baseline(L)]
        grid = sorted(part["n"].unique())
        for L in [L for L in order if not is_baseline(L)]:
            lost = []
            for B in bases:
                for metric in metric_names:
                    better = metrics.BETTER.get(metric, "neither")
                    mine, base = curve_of(part, U, L, metric), curve_of(part, U, B, metric)
                    if better == "neither" or not len(mine) or not len(base):
                        continue
                    both = mine.merge(base, on="n", suffixes=("", "_b")).dropna(subset=["mean", "mean_b"])
                    gap = both["mean"] - both["mean_b"] if better == "higher" else both["mean_b"] - both["mean"]
                    worse = both[gap <= 1e-12]
                    if not len(worse):
                        continue
                    tied = np.abs(worse["mean"] - worse["mean_b"]) <= 1e-12
                    how = "; ".join(f"{word} at n = {ranges(list(worse.loc[mask, 'n']), grid)}"
                                    for word, mask in (("worse", ~tied), ("tied", tied)) if mask.any())
                    lost.append(f"{L} does not beat {BASELINES[B.split(' ')[0]]} ({B}) on {metric} at "
                                f"n = {ranges(list(worse['n']), grid)} in {U}: {how} (mean {L} "
                                f"{span(worse['mean'])}, {B} {span(worse['mean_b'])}).")
            if lost:
                out += lost
            elif bases:
                out.append(f"{L} beats {' and '.join(bases)} on {', '.join(metric_names)} at every "
                           f"sampled n in {U}.")
    return out


def empty_notes(summary: pd.DataFrame, metric_names: Sequence[str]) -> list[str]:
    """Plain sentences on where the empty graph scores high, and why that is no credit to a
    learner; and the universes whose true graph the empty graph matches (SHD 0)."""
    empty = summary[summary["L"].str.split(" ").str[0] == "empty"]
    out = []
    for metric in metric_names:
        if metrics.BETTER.get(metric) != "higher":
            continue
        part = empty[(empty["metric"] == metric) & empty["mean"].notna()]
        high = part.groupby("U", sort=False)["mean"].agg(["min", "max"])
        high = high[high["max"] >= 0.5]
        if len(high):
            where = ", ".join(f"{span([r['min'], r['max']])} in {U}" for U, r in high.iterrows())
            why = EMPTY_WHY.get(metric, "its formula gives a prediction with no edges a high value")
            out.append(f"The empty graph (no edges at all) scores {metric} {where}: {why}. A learner's "
                       f"{metric} is credit to it only where it beats the empty graph's.")
    for metric in ("shd", "shd_skeleton"):
        part = empty[(empty["metric"] == metric) & empty["mean"].notna()]
        perfect = [U for U, g in part.groupby("U", sort=False)["mean"] if (g == 0).all()]
        if perfect:
            out.append(f"In {', '.join(perfect)} the true graph has no edges ({metric} of the empty graph "
                       "is 0): predicting nothing is the right answer there, and a learner can at best tie it.")
            break
    return out


LEFT_OUT = "left out of first n and stable n (failed fits)"


def left_out(summary: pd.DataFrame, min_success: int | None = None) -> pd.DataFrame:
    """Per curve (columns ``U``, ``L``, ``LEFT_OUT``): the points with fewer successful datasets
    than ``min_success`` (default: all), with their counts (``sweep.eligible``)."""
    one = summary[summary["metric"] == summary["metric"].iloc[0]] if len(summary) else summary
    out = [(U, L, sweep.excluded_points(g.sort_values("n"), sweep.eligible(g.sort_values("n"), min_success)))
           for (U, L), g in one.groupby(["U", "L"], sort=False)]
    return pd.DataFrame(out, columns=["U", "L", LEFT_OUT])


def targets_tables(summary: pd.DataFrame, targets: Sequence[tuple[str, str, float]],
                   stable: Sequence[str], *, min_success: int | None = None
                   ) -> tuple[pd.DataFrame, list[tuple[str, pd.DataFrame]]]:
    """Per (universe, learner): the first n reaching each target (``sweep.first_reaching``), and
    the n from which each ``stable`` metric's curve stays within ``STABLE_TOL`` of its plateau, with
    its 95% bracket (``sweep.stable_from``), as one table, plus learners x universes tables for the
    plots."""
    keys = ["U", "L"]
    have = set(summary["metric"])
    table_ = summary[keys].drop_duplicates().reset_index(drop=True)
    panels = []
    for metric, op, value in [t for t in targets if t[0] in have]:
        col = f"first n: {metric} {op} {fmt(value)}"
        hit = label(sweep.first_reaching(summary, metric, value, op, min_success=min_success))
        hit = hit[keys + ["n"]].rename(columns={"n": col})
        table_ = table_.merge(hit, on=keys, how="left")
        panels.append((col, table_.pivot(index="L", columns="U", values=col)))
    for metric in [m for m in stable if m in have]:
        tol = STABLE_TOL.get(metric, 0.05)
        col = f"stable from n: {metric} (±{fmt(tol)})"
        st = label(sweep.stable_from(summary, metric, tol, min_success=min_success))
        st[f"{col}: 95% bracket"] = [f"[{fmt(lo)}, {fmt(hi)}]" for lo, hi in zip(st["ci_low"], st["ci_high"])]
        st = st[keys + ["n", f"{col}: 95% bracket", "plateau"]].rename(columns={"n": col, "plateau": f"plateau {metric}"})
        table_ = table_.merge(st, on=keys, how="left")
        panels.append((col, table_.pivot(index="L", columns="U", values=col)))
    if panels:
        table_ = table_.merge(left_out(summary, min_success), on=keys, how="left")
    u_order = list(dict.fromkeys(summary["U"]))
    l_order = learner_order(summary)
    panels = [(t, w.reindex(index=[L for L in l_order if L in w.index], columns=u_order)) for t, w in panels]
    rank = table_["U"].map(u_order.index) * len(l_order) + table_["L"].map(l_order.index)
    table_ = table_.iloc[np.argsort(rank.to_numpy(), kind="stable")].reset_index(drop=True)
    return table_.rename(columns={"U": "universe", "L": "learner"}), panels
