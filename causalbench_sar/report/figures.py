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
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from .. import curves, metrics
from .labels import BASELINE_STYLE, curve_of, is_baseline, label_by, learner_order, palette
from .page import fmt, style


FAILED_MARK = dict(ls="", marker="x", ms=4, color="0.15")
HOLLOW_MARK = dict(ls="", marker="o", ms=6, mfc="white", mec="0.15", mew=1.3)
DEGENERATE_MARK = dict(ls="", marker="D", ms=5, color="0.15", mec="0.15", mew=0.8)
"""The marks of points with failed fits (a cross), of points left out of first n and stable n
(hollow), and of points where every dataset agreed (a diamond: the band there is the share of the
population the datasets could have missed, ``stats.unseen_mass``), drawn in the curve's colour and
named once in each figure's legend."""

BETTER_WORD = {"higher": "higher is better", "lower": "lower is better", "neither": "closer to the truth is better"}


def band(ax: Any, curve: pd.DataFrame, colour: Any, label: str, *, dashed: bool = False, marker: str = "o",
          min_success: int | None = None) -> set[str]:
    """One curve: its mean line with its CI band (a baseline: the line alone). Points resting on
    fewer successful datasets than ``min_success`` (default: all) are drawn hollow, every point
    with a failed dataset also gets a cross, and a learner's point where every dataset agreed
    (``degenerate``) a diamond. Returns the marks drawn ("hollow", "failed", "degenerate")."""
    line = BASELINE_STYLE.get(label.split(" ")[0], (None, ":"))[1]
    kw = dict(ls=line, lw=1.6) if dashed else dict(ls="-", lw=1.8)
    ax.plot(curve["n"], curve["mean"], color=colour, label=label, marker="" if dashed else marker, ms=3, **kw)
    if not dashed:
        ax.fill_between(curve["n"], curve["ci_low"], curve["ci_high"], color=colour, alpha=0.15, lw=0)
    marks = set()
    if "successes" in curve.columns and len(curve):
        low = curve[~curves.eligible(curve, min_success)]
        ax.plot(low["n"], low["mean"], **{**HOLLOW_MARK, "mec": colour})
        failed = curve[curve["successes"] < curve["datasets"]]
        ax.plot(failed["n"], failed["mean"], **{**FAILED_MARK, "color": colour})
        lost = failed[failed["mean"].isna()]  # no fit at all: no mean to draw, so a cross at the bottom
        if len(lost):
            ax.plot(lost["n"], np.full(len(lost), 0.02), transform=ax.get_xaxis_transform(), clip_on=False,
                    **{**FAILED_MARK, "color": colour})
        marks |= {"hollow"} if len(low) else set()
        marks |= {"failed"} if len(failed) else set()
    if not dashed and "degenerate" in curve.columns:
        agreed = curve[curve["degenerate"].astype(bool)]
        ax.plot(agreed["n"], agreed["mean"], **{**DEGENERATE_MARK, "color": colour})
        marks |= {"degenerate"} if len(agreed) else set()
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    return marks


def mark_handles(marks: set[str]) -> list[tuple[Any, str]]:
    """Legend entries (handle, label) for the marks drawn: a cross for a point with a failed fit,
    a hollow circle for a point left out of first n and stable n, a diamond where every dataset
    agreed."""
    out = []
    if "failed" in marks:
        out.append((Line2D([], [], **FAILED_MARK), "x: a fit failed at this n (at the bottom: every fit)"))
    if "hollow" in marks:
        out.append((Line2D([], [], **HOLLOW_MARK), "hollow: too few datasets fitted (left out of first n, stable n)"))
    if "degenerate" in marks:
        out.append((Line2D([], [], **DEGENERATE_MARK), "diamond: every dataset agreed; band: a share they could miss"))
    return out


def curves_figure(summary: pd.DataFrame, U: str, metric_names: Sequence[str], *,
                  min_success: int | None = None) -> Figure:
    """One universe: each metric against samples, every learner overlaid with its 95% CI band,
    the baselines as mean lines in their ``BASELINE_STYLE``; the legend names every line and mark."""
    order = learner_order(summary[summary["U"] == U])
    colours = palette(order)
    marks: set[str] = set()
    with style():
        fig = Figure(figsize=(4.6 * len(metric_names), 3.6))
        axes = fig.subplots(1, len(metric_names), squeeze=False)[0]
        for ax, metric in zip(axes, metric_names):
            for L in order:
                curve = curve_of(summary, U, L, metric)
                if len(curve):
                    marks |= band(ax, curve, colours[L], L, dashed=is_baseline(L), min_success=min_success)
            ax.set_xlabel("samples n")
            ax.set_ylabel(metric)
            ax.set_title(f"{metric} ({BETTER_WORD[metrics.BETTER.get(metric, 'neither')]})", fontsize=10)
        # every panel's lines: a learner scored on one metric only (pc, ges on cpdag_shd) is named too
        unique = {lb: h for ax in axes for h, lb in zip(*ax.get_legend_handles_labels())}
        unique.update({lb: h for h, lb in mark_handles(marks)})
        handles, labels = list(unique.values()), list(unique)
        fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), frameon=False,
                   bbox_to_anchor=(0.5, -0.02), fontsize=9)
        fig.suptitle(f"{U}: {', '.join(metric_names)} against samples n", fontsize=11)
        fig.tight_layout(rect=(0, 0.08 + 0.05 * math.ceil(len(labels) / 4), 1, 1))
    return fig


def twin_figure(summary: pd.DataFrame, panels: Sequence[str], learner: str, shd: str, precision: str,
                paper: Mapping[str, Any] | None = None, variables: Mapping[str, int | None] | None = None,
                *, min_success: int | None = None) -> Figure:
    """The paper's view: one panel per universe, ``shd`` on the left axis (circles) and
    ``precision`` on the right (triangles) against samples, for one learner (CI bands), the empty
    baseline thin and dashed with hollow squares; with ``paper``, its stated stable point and
    values for the universe's variable count as diamonds. The left axis reaches 1.25 times the
    largest SHD drawn (at least 1.25), so an SHD of 1 does not sit on the line of precision 1."""
    cols = min(3, len(panels))
    rows_ = math.ceil(len(panels) / cols)
    c_shd, c_prec = sns.color_palette("colorblind", 2)
    marks: set[str] = set()
    with style():
        fig = Figure(figsize=(4.4 * cols, 3.3 * rows_))
        axes = fig.subplots(rows_, cols, squeeze=False).ravel()
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        legend: list[Any] = []
        for ax, U in zip(axes, panels):
            right = ax.twinx()
            right.grid(False)
            top = 1.0
            for axis, metric, colour, marker in ((ax, shd, c_shd, "o"), (right, precision, c_prec, "^")):
                curve = curve_of(summary, U, learner, metric)
                if len(curve):
                    marks |= band(axis, curve, colour, f"{learner}: {metric}", marker=marker,
                                   min_success=min_success)
                base = curve_of(summary, U, "empty", metric)
                if len(base):
                    axis.plot(base["n"], base["mean"], color=colour, ls="--", lw=1, alpha=0.8, marker="s", ms=4,
                              mfc="white", markevery=3, label=f"empty: {metric}")
                if axis is ax:
                    top = max([top, *curve["ci_high"].dropna(), *base["mean"].dropna()])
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
            ax.set_ylim(-0.05, 1.25 * top)
            ax.set_xlabel("samples n")
            ax.set_title(U, fontsize=10)
            for axis in (ax, right):
                legend += zip(*axis.get_legend_handles_labels())
        unique = dict((label, handle) for handle, label in legend)
        unique.update({label: handle for handle, label in mark_handles(marks)})
        ncol = 3 if len(panels) > 1 else 1  # one panel (the first screen's): a legend no wider than it
        fig.legend(list(unique.values()), list(unique), loc="lower center", ncol=ncol, frameon=False,
                   bbox_to_anchor=(0.5, -0.02), fontsize=10 if ncol > 1 else 8)
        fig.suptitle(f"{learner}: {shd} (left axis) and {precision} (right axis)" + (" against samples n" if ncol > 1
                     else ""), fontsize=11 if ncol > 1 else 9)
        if ncol > 1:
            fig.tight_layout(rect=(0, 0.06 + 0.04 * math.ceil(len(unique) / 3) / rows_, 1, 1))
        else:  # the legend's rows below the panel, at about 0.17 inch each
            fig.set_size_inches(4.4, 3.3 + 0.17 * len(unique))
            fig.tight_layout(rect=(0, 0.17 * len(unique) / (3.3 + 0.17 * len(unique)), 1, 1))
    return fig


def verdicts_figure(grids: Sequence[tuple[str, pd.DataFrame, pd.DataFrame]]) -> Figure:
    """Learners against baselines: one heatmap per universe (``(universe, score, text)``; learners
    by metrics), each cell coloured by ``score`` = (sampled n where the learner beats every
    baseline - n where some baseline beats it) / n compared, from -1 to 1, and annotated with
    ``text`` (beats/ties/worse counts); one colorbar for all."""
    cols = min(3, len(grids))
    rows_ = math.ceil(len(grids) / cols)
    height = max(len(score) for _, score, _ in grids)
    width = max(score.shape[1] for _, score, _ in grids)
    with style():
        fig = Figure(figsize=(1.6 + 2.9 * cols * max(width, 2) / 4, 0.9 + rows_ * (1.0 + 0.42 * height)),
                     layout="constrained")
        axes = fig.subplots(rows_, cols, squeeze=False)
        for ax in axes.ravel()[len(grids):]:
            ax.set_visible(False)
        image = None
        for ax, (U, score, text) in zip(axes.ravel(), grids):
            values = score.to_numpy(dtype=float)
            image = ax.imshow(np.ma.masked_invalid(values), cmap="RdBu", vmin=-1, vmax=1, aspect="auto")
            for i in range(values.shape[0]):
                for j in range(values.shape[1]):
                    ink = "white" if abs(values[i, j]) > 0.6 else "black"
                    ax.text(j, i, text.iat[i, j], ha="center", va="center", fontsize=8, color=ink)
            ax.set_xticks(range(score.shape[1]), score.columns, rotation=25, ha="right", fontsize=8)
            ax.set_yticks(range(len(score)), score.index, fontsize=8)
            ax.grid(False)
            ax.set_title(U, fontsize=9)
        fig.suptitle("cell: sampled n where the learner beats every baseline / ties / is worse than one", fontsize=9)
        fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8,
                     label="(n beaten - n worse) / n compared").ax.tick_params(labelsize=8)
    return fig


def _grid_panel(ax: Any, numbers: pd.DataFrame, colours: pd.DataFrame | None, title: str,
                colour_label: str, better: str) -> None:
    """A learners x universes heatmap: the numbers (sample counts) written in the cells, "never"
    where a curve never gets there; cells coloured by ``colours`` (a value such as the plateau a
    curve is stable at; ``better`` "higher" or "lower" sets the colour map's direction, red the
    worse end) or, without them, by the numbers; a colorbar labelled ``colour_label``."""
    values = numbers.to_numpy(dtype=float)
    shade = numbers if colours is None else colours.reindex(index=numbers.index, columns=numbers.columns)
    if colours is None:
        cmap, vmin, vmax = "crest", None, None
    else:
        cmap = "RdYlBu" if better == "higher" else "RdYlBu_r"
        finite = shade.to_numpy(dtype=float)
        finite = finite[np.isfinite(finite)]
        vmin, vmax = 0.0, max(1.0, float(finite.max()) if len(finite) else 1.0)
    annot = np.array([[fmt(v) for v in row] for row in values])  # masked (NaN) cells are not annotated
    sns.heatmap(shade.astype(float), annot=annot, fmt="", cmap=cmap, vmin=vmin, vmax=vmax, ax=ax, linewidths=0.5,
                mask=np.isnan(values) | np.isnan(shade.to_numpy(dtype=float)),
                cbar_kws={"label": colour_label, "shrink": 0.9})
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


def targets_figure(panels: Sequence[tuple[str, pd.DataFrame, pd.DataFrame | None, str, str]]) -> Figure:
    """Samples-to-target heatmaps, one panel per ``(title, numbers, colours, colour label, better)``
    (learners x universes; see ``_grid_panel``), each with its colorbar."""
    rows_ = math.ceil(len(panels) / 2)
    width = max(p[1].shape[1] for p in panels)
    height = max(p[1].shape[0] for p in panels)
    with style():
        fig = Figure(figsize=(min(2 * (3.0 + 1.1 * width), 14), rows_ * (1.6 + 0.45 * height)))
        axes = fig.subplots(rows_, 2, squeeze=False).ravel()
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        for ax, (title, numbers, colours, colour_label, better) in zip(axes, panels):
            _grid_panel(ax, numbers, colours, title, colour_label, better)
        fig.tight_layout()
    return fig


MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")
"""Fig 8's markers, one per learner in order (with its colour, so that a reader without colour
can tell the learners, and their "never" marks, apart)."""
ARROW = dict(arrowstyle="-|>", lw=1.2, shrinkA=0, shrinkB=0, mutation_scale=10)


def _up(ax: Any, x: float, y: float, roof: float, colour: Any) -> None:
    """An arrow from (x, y) up to ``roof``: a value or bound beyond the sampled sizes."""
    ax.annotate("", xy=(x, roof), xytext=(x, y), arrowprops={**ARROW, "color": colour}, annotation_clip=False)


def _fig8_panel(ax: Any, part: pd.DataFrame, top: float, roof: float, colours: Mapping[str, Any],
                markers: Mapping[str, str]) -> bool:
    """One target's panel of Fig 8: per learner (dodged sideways so that equal points stay
    apart) its first n with the 95% interval as an error bar; an upper bound beyond the sampled
    sizes continues as an arrow, and "never reached" is the learner's hollow marker on the dotted
    line of the largest sampled n (``top``) with an arrow up. Returns whether any arrow was drawn."""
    values = np.sort(part["value"].unique().astype(float))
    step = float(np.diff(values).min()) if len(values) > 1 else 1.0
    learners_ = list(dict.fromkeys(part["L"]))
    arrows = False
    for k, L in enumerate(learners_):
        line = part[part["L"] == L].sort_values("value")
        x = line["value"].to_numpy(dtype=float) + (k - (len(learners_) - 1) / 2) * 0.06 * step
        y, lo, hi = (line[c].to_numpy(dtype=float) for c in ("n", "ci_low", "ci_high"))
        ok = ~np.isnan(y)
        open_ = ok & ~np.isfinite(hi)
        colour, marker = colours[L], markers[L]
        ax.errorbar(x[ok], y[ok], yerr=[y[ok] - np.minimum(lo[ok], y[ok]), np.where(open_, y, hi)[ok] - y[ok]],
                    color=colour, marker=marker, ms=5, capsize=3, label=L)
        for xi, yi in zip(x[open_], y[open_]):
            _up(ax, xi, yi, roof, colour)
        ax.plot(x[~ok], np.full((~ok).sum(), top), ls="", marker=marker, ms=6, mfc="white", mec=colour, mew=1.4)
        for xi in x[~ok]:
            _up(ax, xi, top, roof, colour)
        arrows = arrows or bool(open_.any() or (~ok).any())
    ax.axhline(top, color="0.55", ls=":", lw=1)
    return arrows


def scale_figure(scale: pd.DataFrame, top: float, paper: Mapping[str, Any] | None = None) -> Figure:
    """Fig 8: per target, the first n reaching it against the parameter (such as nodes), one line
    per learner in its colour and marker with its CI as error bars (``_fig8_panel``: arrows for
    "never" and for bounds beyond ``top``, the largest sampled n). With ``paper``, its stated
    first n per variable count are diamonds on the nodes axes of its precision metric, labelled
    with the target its text names and, when given (``script_target``), the one its script
    computed them at. The figure's title names the universes and the parameter."""
    groups = list(scale.groupby(["param", "metric", "op", "target"], sort=True))
    labelled = scale.assign(L=label_by(scale, "learner", "learner_params"))
    order = list(dict.fromkeys(labelled["L"]))
    colours = palette(order)
    markers = {L: MARKERS[i % len(MARKERS)] for i, L in enumerate(order)}
    roof = top * 1.12 + 1
    with style():
        fig = Figure(figsize=(5 * len(groups), 4.6))
        axes = fig.subplots(1, len(groups), squeeze=False)[0]
        legend: dict[str, Any] = {}
        arrows = False
        for ax, ((param, metric, op, target), _) in zip(axes, groups):
            part = labelled[(labelled["param"] == param) & (labelled["metric"] == metric) &
                            (labelled["op"] == op) & (labelled["target"] == target)]
            arrows = _fig8_panel(ax, part, top, roof, colours, markers) or arrows
            if paper is not None and param == "nodes" and metric == paper.get("precision_metric", metric):
                stated = sorted(paper["first_n"].items())
                said = f"{op} {fmt(float(paper['target']))}"
                script = paper.get("script_target")
                how = f"text: {said}; its script: {op} {fmt(float(script))}" if script is not None else said
                ax.plot([d for d, _ in stated], [n for _, n in stated], ls="", marker="D", color="0.3",
                        mec="black", label=f"paper's stated n ({how})")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_xlabel(str(param))
            ax.set_ylabel("smallest n reaching the target")
            ax.set_ylim(0, roof)
            ax.set_title(f"{metric} {op} {fmt(float(target))}", fontsize=10)
            legend.update({lb: h for h, lb in zip(*ax.get_legend_handles_labels())})
        legend[f"dotted: the largest sampled n ({fmt(top)})"] = Line2D([], [], color="0.55", ls=":", lw=1)
        if arrows:
            legend["arrow up: beyond the sampled n (from a hollow mark: never reached; from a point: its 95% upper bound)"] = \
                Line2D([], [], ls="", marker=r"$\uparrow$", ms=9, color="0.3")
        ncol = min(len(groups), 3)
        fig.legend(list(legend.values()), list(legend), loc="lower center", ncol=ncol, frameon=False, fontsize=8,
                   bbox_to_anchor=(0.5, -0.02))
        universes_ = ", ".join(dict.fromkeys(scale["universe"].astype(str)))
        params = ", ".join(dict.fromkeys(scale["param"].astype(str)))
        fig.suptitle(f"Fig 8: {universes_}: smallest n reaching each target against {params}", fontsize=11)
        fig.tight_layout(rect=(0, 0.03 + 0.045 * math.ceil(len(legend) / ncol), 1, 1))
    return fig


def runtime_figure(rows: pd.DataFrame, order: Sequence[str]) -> Figure:
    """Seconds per fit for each learner (successful fits, every universe of ``rows``), as box
    plots on a log axis; fits timed at 0 are drawn at 1 microsecond."""
    ok = rows[(rows["error"] == "") & rows["seconds"].notna()].copy()
    ok["seconds"] = ok["seconds"].clip(lower=1e-6)
    order = [L for L in order if L in set(ok["L"])]
    with style():
        fig = Figure(figsize=(8, 0.9 + 0.45 * max(len(order), 1)))  # its title, its axis label and a row per learner
        ax = fig.subplots()
        if order:
            ax.boxplot([ok.loc[ok["L"] == L, "seconds"] for L in order], orientation="horizontal",
                       tick_labels=order, patch_artist=True, boxprops={"facecolor": "#9ecae1"},
                       medianprops={"color": "black"}, flierprops={"markersize": 2})
            ax.invert_yaxis()
        ax.set_xscale("log")
        ax.set_xlabel("seconds per fit (log scale)")
        ax.set_ylabel("")
        where = sorted(set(ok["universe"])) if "universe" in ok.columns else []
        shown = ", ".join(where) if len(where) <= 3 else f"{len(where)} universes"
        ax.set_title(f"seconds per successful fit{': ' + shown if shown else ''}", fontsize=10)
        fig.tight_layout()
    return fig


