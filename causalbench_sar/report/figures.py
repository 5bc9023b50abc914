"""The report's figures (matplotlib, no pyplot state): curves with CI bands, the paper's twin-axis
view, samples-to-target heatmaps, Fig 8 and runtime."""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .. import metrics, sweep
from .labels import BASELINE_STYLE, curve_of, is_baseline, label_by, learner_order, palette
from .page import fmt, style


def _band(ax: Any, curve: pd.DataFrame, colour: Any, label: str, *, dashed: bool = False,
          min_success: int | None = None) -> None:
    """One curve: its mean line with its CI band (a baseline: the line alone). Points resting on
    fewer successful datasets than ``min_success`` (default: all) are drawn hollow, and every
    point with a failed dataset also gets a cross."""
    line = BASELINE_STYLE.get(label.split(" ")[0], (None, ":"))[1]
    kw = dict(ls=line, lw=1.6) if dashed else dict(ls="-", lw=1.8)
    ax.plot(curve["n"], curve["mean"], color=colour, label=label, marker="" if dashed else "o", ms=3, **kw)
    if not dashed:
        ax.fill_between(curve["n"], curve["ci_low"], curve["ci_high"], color=colour, alpha=0.15, lw=0)
    if "successes" in curve.columns and len(curve):
        low = curve[~sweep.eligible(curve, min_success)]
        ax.plot(low["n"], low["mean"], ls="", marker="o", ms=6, mfc="white", mec=colour, mew=1.3)
        failed = curve[curve["successes"] < curve["datasets"]]
        ax.plot(failed["n"], failed["mean"], ls="", marker="x", ms=4, color=colour)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def curves_figure(summary: pd.DataFrame, U: str, metric_names: Sequence[str], *,
                  min_success: int | None = None) -> Figure:
    """One universe: each metric against samples, every learner overlaid with its 95% CI band,
    the baselines as mean lines in their ``BASELINE_STYLE``."""
    order = learner_order(summary[summary["U"] == U])
    colours = palette(order)
    with style():
        fig = Figure(figsize=(4.6 * len(metric_names), 3.4))
        axes = fig.subplots(1, len(metric_names), squeeze=False)[0]
        for ax, metric in zip(axes, metric_names):
            for L in order:
                curve = curve_of(summary, U, L, metric)
                if len(curve):
                    _band(ax, curve, colours[L], L, dashed=is_baseline(L), min_success=min_success)
            ax.set_xlabel("samples n")
            ax.set_ylabel(metric)
            ax.set_title(f"{metric} ({BETTER_WORD[metrics.BETTER.get(metric, 'neither')]})", fontsize=10)
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 5), frameon=False,
                   bbox_to_anchor=(0.5, -0.02))
        fig.tight_layout(rect=(0, 0.1, 1, 1))
    return fig


BETTER_WORD = {"higher": "higher is better", "lower": "lower is better", "neither": "closer to the truth is better"}


def twin_figure(summary: pd.DataFrame, panels: Sequence[str], learner: str, shd: str, precision: str,
                paper: Mapping[str, Any] | None = None, variables: Mapping[str, int | None] | None = None,
                *, min_success: int | None = None) -> Figure:
    """The paper's view: one panel per universe, ``shd`` on the left axis and ``precision`` on the
    right against samples, for one learner (CI bands), the empty baseline thin and dashed; with
    ``paper``, its stated stable point and values for the universe's variable count as markers."""
    cols = min(3, len(panels))
    rows_ = math.ceil(len(panels) / cols)
    c_shd, c_prec = sns.color_palette("colorblind", 2)
    with style():
        fig = Figure(figsize=(4.4 * cols, 3.3 * rows_))
        axes = fig.subplots(rows_, cols, squeeze=False).ravel()
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        legend: list[Any] = []
        for ax, U in zip(axes, panels):
            right = ax.twinx()
            right.grid(False)
            for axis, metric, colour in ((ax, shd, c_shd), (right, precision, c_prec)):
                curve = curve_of(summary, U, learner, metric)
                if len(curve):
                    _band(axis, curve, colour, f"{learner}: {metric}", min_success=min_success)
                base = curve_of(summary, U, "empty", metric)
                if len(base):
                    axis.plot(base["n"], base["mean"], color=colour, ls="--", lw=1, alpha=0.7,
                              label=f"empty: {metric}")
            d = (variables or {}).get(U)
            if paper is not None and d in paper["stable_n"]:
                x = paper["stable_n"][d]
                ax.axvline(x, color="0.5", ls=":", lw=1, label="paper: stable point")
                if d in paper["stable_shd"]:
                    ax.plot([x], [paper["stable_shd"][d]], marker="D", color=c_shd, ms=6, mec="black",
                            ls="", label=f"paper: {shd} there")
                if d in paper["stable_precision"]:
                    right.plot([x], [paper["stable_precision"][d]], marker="D", color=c_prec, ms=6,
                               mec="black", ls="", label=f"paper: {precision} there")
            ax.set_ylabel(shd, color=c_shd)
            right.set_ylabel(precision, color=c_prec)
            right.set_ylim(-0.02, 1.05)
            ax.set_ylim(bottom=-0.05)
            ax.set_xlabel("samples n")
            ax.set_title(U, fontsize=10)
            for axis in (ax, right):
                legend += zip(*axis.get_legend_handles_labels())
        unique = dict((label, handle) for handle, label in legend)
        fig.legend(list(unique.values()), list(unique), loc="lower center", ncol=3, frameon=False,
                   bbox_to_anchor=(0.5, -0.02))
        fig.tight_layout(rect=(0, 0.06 + 0.04 * math.ceil(len(unique) / 3) / rows_, 1, 1))
    return fig


def _grid_panel(ax: Any, wide: pd.DataFrame, title: str) -> None:
    """A learners x universes heatmap of sample counts, "never" where a curve never gets there."""
    values = wide.to_numpy(dtype=float)
    annot = np.array([[fmt(v) for v in row] for row in values])  # masked (NaN) cells are not annotated
    sns.heatmap(wide, annot=annot, fmt="", cmap="crest", cbar=False, ax=ax, linewidths=0.5,
                mask=np.isnan(values))
    for i, j in zip(*np.nonzero(np.isnan(values))):
        ax.text(j + 0.5, i + 0.5, "never", ha="center", va="center", fontsize=9, color="0.3")
    ax.set_facecolor("0.93")
    ax.grid(False)
    ax.tick_params(axis="y", labelrotation=0)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("")
    ax.set_ylabel("")
    ax.tick_params(axis="x", labelrotation=25)
    for label in ax.get_xticklabels():
        label.set_horizontalalignment("right")


def targets_figure(panels: Sequence[tuple[str, pd.DataFrame]]) -> Figure:
    """Samples-to-target heatmaps: one panel per (title, learners x universes table of n)."""
    rows_ = math.ceil(len(panels) / 2)
    width = max(w.shape[1] for _, w in panels)
    height = max(w.shape[0] for _, w in panels)
    with style():
        fig = Figure(figsize=(min(2 * (2.2 + 1.1 * width), 13), rows_ * (1.6 + 0.45 * height)))
        axes = fig.subplots(rows_, 2, squeeze=False).ravel()
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        for ax, (title, wide) in zip(axes, panels):
            _grid_panel(ax, wide, title)
        fig.tight_layout()
    return fig


def scale_figure(scale: pd.DataFrame, top: float, paper: Mapping[str, Any] | None = None) -> Figure:
    """Fig 8: per target, the first n reaching it against the parameter (such as nodes), one line
    per learner with its CI as error bars; "never" is drawn as an x at ``top`` (the
    largest sampled n), and a CI bound beyond the sampled sizes is cut at ``top``. With ``paper``,
    its stated first n per variable count are diamonds on the nodes axes."""
    groups = list(scale.groupby(["param", "metric", "op", "target"], sort=True))
    labelled = scale.assign(L=label_by(scale, "learner", "learner_params"))
    colours = palette(list(dict.fromkeys(labelled["L"])))
    with style():
        fig = Figure(figsize=(5 * len(groups), 3.6))
        axes = fig.subplots(1, len(groups), squeeze=False)[0]
        for ax, ((param, metric, op, target), _) in zip(axes, groups):
            part = labelled[(labelled["param"] == param) & (labelled["metric"] == metric) &
                            (labelled["op"] == op) & (labelled["target"] == target)]
            for L, line in part.groupby("L", sort=False):
                line = line.sort_values("value")
                x = line["value"].to_numpy(dtype=float)
                y = line["n"].to_numpy(dtype=float)
                lo = np.minimum(line["ci_low"].to_numpy(dtype=float), top)
                hi = np.minimum(line["ci_high"].to_numpy(dtype=float), top)
                ok = ~np.isnan(y)
                ax.errorbar(x[ok], y[ok], yerr=[y[ok] - lo[ok], hi[ok] - y[ok]], color=colours[L],
                            marker="o", ms=4, capsize=3, label=L)
                ax.plot(x[~ok], np.full((~ok).sum(), top), ls="", marker="x", ms=7, color=colours[L])
            if paper is not None and param == "nodes":
                stated = sorted(paper["first_n"].items())
                ax.plot([d for d, _ in stated], [n for _, n in stated], ls="", marker="D", color="0.3",
                        mec="black", label=f"paper (stated, precision >= {fmt(float(paper['target']))})")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_xlabel(str(param))
            ax.set_ylabel("smallest n reaching the target")
            ax.set_ylim(0, top + 1)
            ax.set_title(f"{metric} {op} {fmt(float(target))}", fontsize=10)
            ax.legend(fontsize=8, frameon=False)
        fig.tight_layout()
    return fig


def runtime_figure(rows: pd.DataFrame, order: Sequence[str]) -> Figure:
    """Seconds per fit for each learner (successful fits), as box plots on a log axis; fits
    timed at 0 are drawn at 1 microsecond."""
    ok = rows[(rows["error"] == "") & rows["seconds"].notna()].copy()
    ok["seconds"] = ok["seconds"].clip(lower=1e-6)
    order = [L for L in order if L in set(ok["L"])]
    with style():
        fig = Figure(figsize=(8, 0.5 + 0.45 * max(len(order), 1)))
        ax = fig.subplots()
        if order:
            ax.boxplot([ok.loc[ok["L"] == L, "seconds"] for L in order], orientation="horizontal",
                       tick_labels=order, patch_artist=True, boxprops={"facecolor": "#9ecae1"},
                       medianprops={"color": "black"}, flierprops={"markersize": 2})
            ax.invert_yaxis()
        ax.set_xscale("log")
        ax.set_xlabel("seconds per fit (log scale)")
        ax.set_ylabel("")
        fig.tight_layout()
    return fig


