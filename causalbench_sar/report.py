"""HTML/PNG reports of a run: curves with CI bands, the paper's twin-axis view, samples to target,
the variable-count plot (Fig 8), baselines (empty, random, and the sortnregress artefact
baselines), the artefact checks (the data's var- and R^2-sortability per universe), the comparison
with the paper, runtime and metadata.

A report is one ``index.html`` that opens offline: every figure is a PNG written next to it and
also embedded as a base64 data URI, the CSS is inline, and every piece of text is HTML-escaped.
``page``, ``figure``, ``img`` and ``table`` are the one template, shared with the RL report.

Numbers come from ``sweep.summarise`` (per universe, learner and n: the mean over dataset
replicates and a 95% CI, ``stats.mean_interval``), ``sweep.first_reaching`` and ``sweep.stable_from``
(samples-to-target and stable points) and ``sweep.samples_to_target`` (Fig 8). Findings (where a
learner does not beat a baseline, where we agree with the paper) are computed from those tables;
"beats" compares means: a higher (or lower, by ``metrics.BETTER``) mean than the baseline's at
the same n, ties counting as not beating.
"""
from __future__ import annotations

import base64
import html
import json
import math
import os
import re
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from . import metrics, runs, sweep, universes
from .errors import InputError

BASELINES: dict[str, str] = {
    "empty": "the empty graph",
    "random": "a random DAG (edge probability fixed at its density, 0.5 by default, whatever the truth)",
    "random-true-density": "a random DAG with the truth's edge density (a baseline that knows the true edge count)",
    "sortnregress": ("the sort-and-regress baseline (orders the variables by marginal variance, then regresses "
                     "each on its predecessors; it exploits var-sortability, Reisach et al. 2021)"),
    "r2-sortnregress": ("the R^2 sort-and-regress baseline (orders the variables by their R^2 given all others, "
                        "then regresses; it exploits R^2-sortability, Reisach et al. 2023)"),
}
"""Learners that are baselines, and how the report names them in sentences."""

BASELINE_STYLE: dict[str, tuple[Any, str]] = {
    "empty": ("black", "--"), "random": ("0.45", ":"), "random-true-density": ("0.6", "-."),
    "sortnregress": ("#a0522d", (0, (5, 1, 1, 1, 1, 1))), "r2-sortnregress": ("#d2691e", (0, (1, 1))),
}
"""Each baseline's colour and line style in the curve plots (mean lines, no band)."""

SORTABILITY = ("var_sortability", "r2_sortability")
"""The artefact checks stored on every row: the data's var- and R^2-sortability."""

SORTABILITY_WARN = 0.9
"""Sortability above which the report warns (Reisach et al. 2021): sorting by the score alone then
recovers most of the causal order, so a learner's score there may come from the data's scale."""

CURVE_METRICS = ("shd", "precision")
"""The corrected metrics drawn against samples for every run (directed SHD, edge precision)."""

SUMMARY_METRICS = ("shd", "shd_skeleton", "sid", "precision", "recall", "f1", "aupr", "paper_precision")
"""Metrics the report summarises (those present in the run)."""

TARGET = ("precision", ">=", 0.75)
"""The samples-to-target criterion for every run (the paper's 0.75, on edge precision)."""

STABLE_TOL: dict[str, float] = {"shd": 0.25, "shd_skeleton": 0.25, "precision": 0.05, "paper_precision": 0.05}
"""How far (absolute) a curve may stray from its plateau (``sweep.stable_from``) and still count as stable."""

STABLE_SLACK = 2.0
"""Samples by which our stable point may differ from the paper's and still agree: the paper read
its stable points (about 13.5 and 16) off its figures by eye."""

PAPER_DISCOVERY: dict[str, Any] = {
    "source": ("Paper Section IV.C (Causal Discovery Discussion), which reads its Fig 8 for the first "
               "n reaching 0.75 precision and Figs 3-7 for the stable points. The paper's 'precision' "
               "is cdt's AUPR of the undirected skeletons and its SHD the skeleton SHD (reference notes "
               "on the original code), so the comparison uses paper_precision and shd_skeleton."),
    "learner": "notears-lasso",
    "shd_metric": "shd_skeleton",
    "precision_metric": "paper_precision",
    "target": 0.75,
    "first_n": {2: 1, 3: 4},        # variables -> first n whose mean precision reaches the target
    "stable_n": {2: 13.5, 3: 16},   # variables -> samples from which the structure is stable
    "stable_shd": {2: 0.3},         # variables -> mean SHD at the stable point
    "stable_precision": {2: 0.9},   # variables -> mean precision at the stable point
    "more_variable": 3,             # "the standard deviation is significantly higher" with 3 variables
}
"""The paper's stated causal-discovery numbers (Section IV.C), for the "Against the paper" section."""

PAPER_FIGURES = ("Fig 3", "Fig 4", "Fig 5", "Fig 6", "Fig 7")
"""The paper's SHD/precision-against-samples figures; universes with these are paper universes."""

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

DPI = 110
STYLE = "whitegrid"

CSS = """
body{font:15px/1.5 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#1d1d1f;margin:0;background:#fafafa}
main{max-width:1100px;margin:0 auto;padding:1rem 1.5rem 3rem;background:#fff}
h1{font-size:1.6rem;margin:.5rem 0}h2{font-size:1.25rem;margin-top:2rem;border-bottom:1px solid #ddd}
h3{font-size:1.05rem}nav ol{columns:2;font-size:.9rem}
figure{margin:1rem 0}img{max-width:100%;height:auto;display:block}figcaption{font-size:.85rem;color:#555}
.scroll{overflow-x:auto}table{border-collapse:collapse;font-size:.85rem;margin:.5rem 0}
th,td{border:1px solid #ddd;padding:.25rem .5rem;text-align:left;vertical-align:top}
th{background:#f2f2f2}td.num{text-align:right;font-variant-numeric:tabular-nums}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:.5rem .8rem}
.agree{color:#1b5e20}.differ{color:#b71c1c}code,pre{font-size:.8rem;white-space:pre-wrap;word-break:break-word}
"""


# -- the template: page, figure, img, table (shared with the RL report) ----------------------

def esc(value: Any) -> str:
    """Text as HTML: the ``str`` of ``value`` with &, <, >, and quotes escaped."""
    return html.escape(str(value), quote=True)


def slug(text: str) -> str:
    """A file- and anchor-safe name: lower-case letters, digits and dashes."""
    return re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-") or "x"


def page(title: str, sections: Sequence[tuple[str, str]]) -> str:
    """The report's one HTML template: a title, a table of contents, and ``(title, html)``
    sections, each under an ``<h2>`` with an anchor. Section bodies are HTML already built from
    escaped text; titles are escaped here."""
    ids = [f"s{i}-{slug(t)}" for i, (t, _) in enumerate(sections, 1)]
    nav = "".join(f'<li><a href="#{i}">{esc(t)}</a></li>' for i, (t, _) in zip(ids, sections))
    body = "".join(f'<section id="{i}"><h2>{esc(t)}</h2>{h}</section>' for i, (t, h) in zip(ids, sections))
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><style>{CSS}</style></head>"
            f"<body><main><h1>{esc(title)}</h1><nav><ol>{nav}</ol></nav>{body}</main></body></html>\n")


def figure(fig: Figure, path: str | os.PathLike[str]) -> tuple[Path, str]:
    """Save a matplotlib figure as a PNG at ``path`` and return the path and its base64 data URI.

    The PNG carries no software/date metadata, so the same figure gives the same bytes.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    return path, "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def png_uri(path: str | os.PathLike[str]) -> str:
    """The base64 data URI of a PNG file already on disk."""
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def img(uri: str, alt: str, caption: str | None = None) -> str:
    """An embedded image with alt text and an optional caption, as an HTML ``<figure>``."""
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    return f'<figure><img src="{esc(uri)}" alt="{esc(alt)}">{cap}</figure>'


def table(df: pd.DataFrame, *, digits: int = 2) -> str:
    """A DataFrame as a plain HTML table: every cell escaped, numbers right-aligned and rounded to
    ``digits`` decimals (integers as integers, NaN as a dash)."""
    head = "".join(f"<th>{esc(c)}</th>" for c in df.columns)
    body = []
    for row in df.itertuples(index=False):
        cells = []
        for v in row:
            numeric = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
            cells.append(f'<td class="num">{esc(fmt(v, digits))}</td>' if numeric else f"<td>{esc(fmt(v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table></div>'


def fmt(value: Any, digits: int = 2) -> str:
    """A value as short text: NaN or None as a dash, whole floats as integers, other floats
    rounded to ``digits`` decimals, infinity as the sign and "inf"."""
    if value is None or value is pd.NA:
        return "–"
    if isinstance(value, (float, np.floating)):
        if math.isnan(value):
            return "–"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return str(int(value)) if float(value).is_integer() else f"{value:.{digits}f}"
    return str(value)


def paragraphs(lines: Sequence[str], cls: str | None = None) -> str:
    """Plain sentences as an HTML list (one ``<li>`` each, escaped)."""
    attr = f' class="{cls}"' if cls else ""
    return f"<ul{attr}>" + "".join(f"<li>{esc(s)}</li>" for s in lines) + "</ul>"


def _p(text: str, cls: str | None = None) -> str:
    attr = f' class="{cls}"' if cls else ""
    return f"<p{attr}>{esc(text)}</p>"


def _style() -> Any:
    return sns.axes_style(STYLE)


# -- reading a run (or a directory of runs) -------------------------------------------------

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
    """A ``sweep.samples_to_target`` result in the report's long form: its parameter column
    (such as ``nodes``) becomes ``param`` (the name) and ``value``, giving ``SCALE_COLUMNS``."""
    fixed = {"universe", "learner", "learner_params", "metric", "op", "target", "n", "ci_low",
             "ci_high", "datasets", "excluded"}
    if "excluded" not in result.columns:
        result = result.assign(excluded="")
    extra = [c for c in result.columns if c not in fixed]
    if len(extra) != 1 or not fixed <= set(result.columns):
        raise InputError("scale: expected a sweep.samples_to_target table (universe, PARAM, learner, "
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
                scales.append(scale_table(sweep.samples_to_target(rows, target, by=info["param"],
                                                                  seed=int(manifest.get("seed") or 0),
                                                                  min_success=min_success)))
        else:
            curve_parts.append(rows)
    if not loaded:
        raise InputError(f"{run_dir}: no run found (no {runs.RESULTS} in it or below it)")
    rows = pd.concat(loaded, ignore_index=True)
    curves = pd.concat(curve_parts, ignore_index=True) if curve_parts else rows
    scale = pd.concat(scales, ignore_index=True) if scales else pd.DataFrame(columns=SCALE_COLUMNS)
    return Runs(rows, curves, scale, manifests)


# -- labels and universes --------------------------------------------------------------------

def _labels(df: pd.DataFrame, name: str, params: str) -> pd.Series:
    """``name`` alone when one parameter set goes with it in ``df``, else name plus parameters."""
    sets = df.groupby(name)[params].nunique()
    return pd.Series([n if sets[n] <= 1 else f"{n} {p}" for n, p in zip(df[name], df[params])],
                     index=df.index, dtype=object)


def _label(df: pd.DataFrame) -> pd.DataFrame:
    return df.assign(U=_labels(df, "universe", "universe_params"), L=_labels(df, "learner", "learner_params"))


@lru_cache(maxsize=256)
def _universe(name: str, params: str) -> universes.Universe | None:
    try:
        return universes.get(name, **json.loads(params))
    except (InputError, ValueError, TypeError):
        return None


def _variables(name: str, params: str) -> int | None:
    u = _universe(name, params)
    return len(u.observed) if u is not None else None


def _figure_of(name: str, params: str) -> str | None:
    u = _universe(name, params)
    return u.figure if u is not None else None


# -- summaries -------------------------------------------------------------------------------

def summary_table(rows: pd.DataFrame, metric_names: Sequence[str], *, seed: int = 0) -> pd.DataFrame:
    """``sweep.summarise`` of the named metrics (those present), labelled (columns ``U``, ``L``),
    with the empty baseline computed from each universe's true graph when the run did not fit it
    (an empty prediction does not depend on the data, so its scores are exact; ``count`` 0), and
    the sortnregress baseline from a ``--sortnregress`` sweep's artefact columns
    (``sortnregress_rows``) when the run did not fit it as a learner."""
    present = [m for m in metric_names if m in rows.columns]
    cols = sweep.KEYS + ["n", "replicate", "restart", "error", *present]
    artefact = sortnregress_rows(rows, present)
    summary = sweep.summarise(pd.concat([rows[cols], artefact], ignore_index=True) if len(artefact) else rows[cols],
                              seed=seed)
    if not (rows["learner"] == "empty").any():
        extra = []
        for (u, up), group in rows.groupby(["universe", "universe_params"], sort=True):
            uni = _universe(u, up)
            if uni is None:
                continue
            truth = uni.true_adjacency()
            scores = metrics.evaluate(truth, np.zeros(truth.shape)) | (
                {"sid": math.nan} if sweep.sid_note(uni) else {})
            extra += [(u, up, "empty", "{}", int(n), m, scores[m], 0.0, scores[m], scores[m], 0, 0, 0, 0, 0)
                      for n in sorted(group["n"].unique()) for m in present]
        summary = pd.concat([summary, pd.DataFrame(extra, columns=summary.columns)], ignore_index=True)
    return _label(summary)


def sortnregress_rows(rows: pd.DataFrame, metric_names: Sequence[str]) -> pd.DataFrame:
    """The sortnregress artefact check of a sweep run with ``--sortnregress`` (columns
    ``sortnregress_<metric>``, the same on every row of a dataset) as rows of a learner
    ``sortnregress``, one per dataset (universe, n, replicate, restart); a dataset with no value
    is a failed fit. Empty when the run has no such columns or fitted sortnregress itself."""
    extra = [m for m in metric_names if f"{sweep.SORTNREGRESS}_{m}" in rows.columns]
    keys = ["universe", "universe_params", "n", "replicate", "restart"]
    if not extra or (rows["learner"] == sweep.SORTNREGRESS).any():
        return pd.DataFrame(columns=sweep.KEYS + ["n", "replicate", "restart", "error", *metric_names])
    data = rows.drop_duplicates(keys)[keys + [f"{sweep.SORTNREGRESS}_{m}" for m in extra]]
    data = data.rename(columns={f"{sweep.SORTNREGRESS}_{m}": m for m in extra})
    fitted = data[extra].notna().any(axis=1)
    return data.assign(learner=sweep.SORTNREGRESS, learner_params="{}",
                       error=np.where(fitted, "", "sortnregress artefact check not fitted"))


def sortability_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Per universe (columns ``U``, ``universe``, ``universe_params``): the mean over its datasets
    (each (n, replicate, restart) once, whatever the learners) of the data's var- and
    R^2-sortability (``metrics.sortability``; NaN where undefined, such as a truth with no edge),
    with ``datasets`` (datasets in the run) and ``<score> datasets`` (those with a value)."""
    present = [c for c in SORTABILITY if c in rows.columns]
    keys = ["universe", "universe_params", "n", "replicate", "restart"]
    data = _label(rows.drop_duplicates(keys).assign(learner="", learner_params="{}"))
    out = []
    for (U, u, up), g in data.groupby(["U", "universe", "universe_params"], sort=False):
        values = {c: g[c].astype(float) for c in present}
        out.append((U, u, up, len(g), *(v.mean() for v in values.values()),
                    *(int(v.notna().sum()) for v in values.values())))
    return pd.DataFrame(out, columns=["U", "universe", "universe_params", "datasets", *present,
                                      *(f"{c} datasets" for c in present)])


def sortability_warnings(table_: pd.DataFrame, standardized: bool = False) -> list[str]:
    """Plain sentences for each universe whose mean sortability (``sortability_table``) exceeds
    ``SORTABILITY_WARN``. Var-sortability is of the data as sampled: when the learners saw them
    ``standardized`` (unit variances) it could not be exploited, and the sentence says so; R^2 is
    unchanged by scaling, so R^2-sortability applies either way."""
    out = []
    for r in table_.itertuples(index=False):
        values = r._asdict()
        var, r2 = values.get("var_sortability", math.nan), values.get("r2_sortability", math.nan)
        if var > SORTABILITY_WARN:
            out.append(f"{r.U}: var-sortability {fmt(var)} > {fmt(SORTABILITY_WARN)}: sorting the variables by "
                       "their variance alone recovers most of the causal order (Reisach et al. 2021). "
                       + ("The learners saw standardised data (every variance 1), so they could not use it."
                          if standardized else
                          "A learner can score well here from the data's scale rather than from learning; "
                          "compare it with sortnregress and rerun with --standardize."))
        if r2 > SORTABILITY_WARN:
            out.append(f"{r.U}: R^2-sortability {fmt(r2)} > {fmt(SORTABILITY_WARN)}: sorting by R^2 (each "
                       "variable regressed on all others) recovers most of the causal order, and standardising "
                       "does not change R^2; compare the learners with r2-sortnregress.")
    return out


def _curve(summary: pd.DataFrame, U: str, L: str, metric: str) -> pd.DataFrame:
    part = summary[(summary["U"] == U) & (summary["L"] == L) & (summary["metric"] == metric)]
    return part.sort_values("n")


def _is_baseline(learner_label: str) -> bool:
    return learner_label.split(" ")[0] in BASELINES


def _learner_order(summary: pd.DataFrame) -> list[str]:
    """Learners in first-seen order, baselines last."""
    labels = list(dict.fromkeys(summary["L"]))
    return [lb for lb in labels if not _is_baseline(lb)] + [lb for lb in labels if _is_baseline(lb)]


def _palette(labels: Sequence[str]) -> dict[str, Any]:
    learners_ = [lb for lb in labels if not _is_baseline(lb)]
    colours = dict(zip(learners_, sns.color_palette("colorblind", max(len(learners_), 1))))
    return {**colours, **{lb: BASELINE_STYLE[lb.split(" ")[0]][0] for lb in labels if _is_baseline(lb)}}


def ranges(values: Sequence[float], grid: Sequence[float]) -> str:
    """Values as runs of consecutive points of ``grid``: ``2–5, 8`` (grid = the sampled sizes)."""
    index = {v: i for i, v in enumerate(sorted(grid))}
    picked = sorted(values, key=lambda v: index[v])
    runs_: list[list[float]] = []
    for v in picked:
        if runs_ and index[v] == index[runs_[-1][-1]] + 1:
            runs_[-1].append(v)
        else:
            runs_.append([v])
    return ", ".join(fmt(r[0]) if len(r) == 1 else f"{fmt(r[0])}–{fmt(r[-1])}" for r in runs_)


def _span(values: Sequence[float]) -> str:
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    return fmt(lo) if math.isclose(lo, hi) else f"{fmt(lo)}–{fmt(hi)}"


# -- plots -----------------------------------------------------------------------------------

def _band(ax: Any, curve: pd.DataFrame, colour: Any, label: str, *, dashed: bool = False,
          min_success: int | None = None) -> None:
    """One curve: its mean line with its CI band (a baseline: the line alone). Points resting on
    fewer successful datasets than ``min_success`` (default: all) are drawn hollow, and every
    point with a failed dataset also gets a cross."""
    line = BASELINE_STYLE.get(label.split(" ")[0], (None, ":"))[1]
    style = dict(ls=line, lw=1.6) if dashed else dict(ls="-", lw=1.8)
    ax.plot(curve["n"], curve["mean"], color=colour, label=label, marker="" if dashed else "o", ms=3, **style)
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
    order = _learner_order(summary[summary["U"] == U])
    colours = _palette(order)
    with _style():
        fig = Figure(figsize=(4.6 * len(metric_names), 3.4))
        axes = fig.subplots(1, len(metric_names), squeeze=False)[0]
        for ax, metric in zip(axes, metric_names):
            for L in order:
                curve = _curve(summary, U, L, metric)
                if len(curve):
                    _band(ax, curve, colours[L], L, dashed=_is_baseline(L), min_success=min_success)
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
    with _style():
        fig = Figure(figsize=(4.4 * cols, 3.3 * rows_))
        axes = fig.subplots(rows_, cols, squeeze=False).ravel()
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        legend: list[Any] = []
        for ax, U in zip(axes, panels):
            right = ax.twinx()
            right.grid(False)
            for axis, metric, colour in ((ax, shd, c_shd), (right, precision, c_prec)):
                curve = _curve(summary, U, learner, metric)
                if len(curve):
                    _band(axis, curve, colour, f"{learner}: {metric}", min_success=min_success)
                base = _curve(summary, U, "empty", metric)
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
    with _style():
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
    labelled = scale.assign(L=_labels(scale, "learner", "learner_params"))
    colours = _palette(list(dict.fromkeys(labelled["L"])))
    with _style():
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
    with _style():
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


# -- findings --------------------------------------------------------------------------------

def baseline_findings(summary: pd.DataFrame, metric_names: Sequence[str]) -> list[str]:
    """Plain sentences: for each universe, learner, baseline and metric, the sampled n at which the
    learner's mean is not better than the baseline's (ties included), or that it beats every
    baseline at every n. A metric whose better direction is "neither" (nnz) is skipped."""
    out: list[str] = []
    for U in dict.fromkeys(summary["U"]):
        part = summary[summary["U"] == U]
        order = _learner_order(part)
        bases = [L for L in order if _is_baseline(L)]
        grid = sorted(part["n"].unique())
        for L in [L for L in order if not _is_baseline(L)]:
            lost = []
            for B in bases:
                for metric in metric_names:
                    better = metrics.BETTER.get(metric, "neither")
                    mine, base = _curve(part, U, L, metric), _curve(part, U, B, metric)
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
                                f"{_span(worse['mean'])}, {B} {_span(worse['mean_b'])}).")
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
            where = ", ".join(f"{_span([r['min'], r['max']])} in {U}" for U, r in high.iterrows())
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
        hit = _label(sweep.first_reaching(summary, metric, value, op, min_success=min_success))
        hit = hit[keys + ["n"]].rename(columns={"n": col})
        table_ = table_.merge(hit, on=keys, how="left")
        panels.append((col, table_.pivot(index="L", columns="U", values=col)))
    for metric in [m for m in stable if m in have]:
        tol = STABLE_TOL.get(metric, 0.05)
        col = f"stable from n: {metric} (±{fmt(tol)})"
        st = _label(sweep.stable_from(summary, metric, tol, min_success=min_success))
        st[f"{col}: 95% bracket"] = [f"[{fmt(lo)}, {fmt(hi)}]" for lo, hi in zip(st["ci_low"], st["ci_high"])]
        st = st[keys + ["n", f"{col}: 95% bracket", "plateau"]].rename(columns={"n": col, "plateau": f"plateau {metric}"})
        table_ = table_.merge(st, on=keys, how="left")
        panels.append((col, table_.pivot(index="L", columns="U", values=col)))
    if panels:
        table_ = table_.merge(left_out(summary, min_success), on=keys, how="left")
    u_order = list(dict.fromkeys(summary["U"]))
    l_order = _learner_order(summary)
    panels = [(t, w.reindex(index=[L for L in l_order if L in w.index], columns=u_order)) for t, w in panels]
    rank = table_["U"].map(u_order.index) * len(l_order) + table_["L"].map(l_order.index)
    table_ = table_.iloc[np.argsort(rank.to_numpy(), kind="stable")].reset_index(drop=True)
    return table_.rename(columns={"U": "universe", "L": "learner"}), panels


def _paper_dict(paper: Mapping[str, Any]) -> dict[str, Any]:
    """The paper's numbers with integer variable counts as keys (JSON gives them as text)."""
    need = ("learner", "shd_metric", "precision_metric", "target", "first_n", "stable_n", "stable_shd",
            "stable_precision")
    missing = [k for k in need if k not in paper]
    if missing:
        raise InputError(f"paper: missing {', '.join(missing)}; expected the keys of report.PAPER_DISCOVERY")
    out = dict(paper)
    for key in ("first_n", "stable_n", "stable_shd", "stable_precision"):
        try:
            out[key] = {int(k): float(v) for k, v in dict(paper[key]).items()}
        except (TypeError, ValueError):
            raise InputError(f"paper.{key}: expected {{variables: number}}, got {paper[key]!r}") from None
    return out


def _compare(ours: float, paper: float, lo: float = math.nan, hi: float = math.nan, *,
             slack: float = 0.0, later: tuple[str, str] = ("higher", "lower")) -> str:
    """A verdict: agrees (equal, or within ``slack``), consistent (the paper's value inside our
    CI), or differs (and which way)."""
    if math.isnan(ours):
        return "cannot check: not reached in our run"
    if abs(ours - paper) <= slack + 1e-9:
        return "agrees" if slack == 0 else f"agrees (within {fmt(slack)} samples)"
    if lo <= paper <= hi:
        return "consistent: the paper's value lies inside our 95% CI"
    return f"differs: ours is {later[0] if ours > paper else later[1]}"


def _meets(verdict: str) -> bool:
    """Whether a ``_compare`` verdict meets the paper's claim (agrees, or is consistent with it)."""
    return verdict.startswith(("agrees", "consistent"))


def _vacuous(verdict: str, empty_verdict: str, what: str) -> str:
    """Our verdict, and when the empty graph meets the claim as well, a clause that says so: the
    claim then does not show learning."""
    if _meets(verdict) and _meets(empty_verdict):
        return f"{verdict}, but the empty graph also {what} here: the claim does not show learning"
    return verdict


EMPTY_COLUMN = "the empty graph"
"""The comparison table's column with the empty graph's own number and verdict for each claim."""


def paper_comparison(summary: pd.DataFrame, scale: pd.DataFrame, curves: pd.DataFrame,
                     paper: Mapping[str, Any], *, min_success: int | None = None) -> pd.DataFrame:
    """Each of the paper's stated numbers beside ours, with a computed verdict, and the empty
    graph's number and verdict under the same rule (column ``EMPTY_COLUMN``).

    - first n reaching the target: from the scale results (node count = variables; verdict by
      equality, or the paper's n inside our CI) and from the curves of the paper
      universes with that many variables (``sweep.first_reaching``, equality);
    - stable point: the later of the SHD and precision curves' ``sweep.stable_from`` points,
      agreeing within ``STABLE_SLACK`` samples, consistent when the paper's lies in its bracket;
    - SHD and precision at the stable point: our mean at the first sampled n at or after it,
      agreeing when the paper's value lies inside our 95% CI;
    - variability: the mean over n of the per-n standard deviation of precision, compared between
      the paper universes with 2 and 3 variables.

    Where our verdict and the empty graph's both meet the claim (agree or consistent), the verdict
    says so: a claim that the empty graph also meets does not show learning.
    """
    shd, prec, target = paper["shd_metric"], paper["precision_metric"], float(paper["target"])
    mine = summary[summary["learner"] == paper["learner"]]
    paper_u = mine[[_figure_of(u, up) in PAPER_FIGURES for u, up in zip(mine["universe"], mine["universe_params"])]]
    pairs = paper_u[["U", "L", "universe", "universe_params", "learner"]].drop_duplicates()
    pairs = [(U, L, u, lrn, _variables(u, up)) for U, L, u, up, lrn in pairs.itertuples(index=False)]
    grid = sorted(paper_u["n"].unique())
    empty_all = summary[summary["learner"] == "empty"]
    out: list[tuple[str, str, str, str, str, str]] = []

    def add(claim: str, where: str, stated: float | str, ours: str, verdict: str,
            empty: tuple[str, str, str] | None) -> None:
        """One claim; ``empty`` is the empty graph's (number, verdict, what it does) or None when
        the run has no empty graph to check."""
        text = "not in this run" if empty is None else f"{empty[0]}: {empty[1]}"
        if empty is not None:
            verdict = _vacuous(verdict, empty[1], empty[2])
        out.append((claim, where, stated if isinstance(stated, str) else f"{stated:g}", ours, verdict, text))

    def empty_curve(U: str) -> pd.DataFrame:
        part = empty_all[empty_all["U"] == U]
        return part[part["L"] == part["L"].iloc[0]] if len(part) else part

    def stable(curve: pd.DataFrame) -> tuple[float, float, float]:
        """The later of the SHD and precision curves' stable points, and its 95% bracket (the
        later of the two brackets' ends: a bracket for the later point)."""
        points = [sweep.stable_from(curve, m, STABLE_TOL.get(m, 0.05), min_success=min_success).iloc[0]
                  for m in (shd, prec) if m in set(curve["metric"])]
        if not points:
            return math.nan, math.nan, math.nan
        n, lo, hi = (max(float(p[c]) for p in points) for c in ("n", "ci_low", "ci_high"))
        return n, lo, hi

    def judge_stable(point: tuple[float, float, float], n_paper: float) -> str:
        if grid and grid[-1] > n_paper + STABLE_SLACK:
            return _compare(point[0], n_paper, point[1], point[2], slack=STABLE_SLACK, later=("later", "earlier"))
        return (f"cannot check: our samples stop at n = {fmt(grid[-1]) if grid else '–'}, before the "
                "paper's stable point and its slack")

    def value(curve: pd.DataFrame, metric: str, n: float) -> tuple[float, float, float]:
        """The mean and 95% CI of ``metric`` at n (NaN when not sampled)."""
        row = curve[(curve["metric"] == metric) & (curve["n"] == n)]
        mean, lo, hi = (float(row[c].iloc[0]) if len(row) else math.nan for c in ("mean", "ci_low", "ci_high"))
        return mean, lo, hi

    for d, n_paper in paper["first_n"].items():
        claim = f"first n with mean precision >= {fmt(target)}, {d} variables"
        part = scale[(scale["param"] == "nodes") & (scale["value"] == d) & (scale["learner"] == paper["learner"])]
        for r in part.itertuples(index=False):
            base = scale[(scale["param"] == "nodes") & (scale["value"] == d) & (scale["learner"] == "empty")
                         & (scale["universe"] == r.universe) & (scale["metric"] == r.metric)
                         & (scale["op"] == r.op) & (scale["target"] == r.target)]
            empty = None
            if len(base):
                e = base.iloc[0]
                empty = (f"{fmt(e.n)} [{fmt(e.ci_low)}, {fmt(e.ci_high)}]",
                         _compare(float(e.n), n_paper, float(e.ci_low), float(e.ci_high), later=("later", "earlier")),
                         f"reaches {r.metric} {r.op} {fmt(float(r.target))} at n = {fmt(e.n)}")
            add(claim, f"scale: {r.universe} nodes={d}", n_paper,
                f"{fmt(r.n)} [{fmt(r.ci_low)}, {fmt(r.ci_high)}] ({r.metric} {r.op} {fmt(float(r.target))})",
                _compare(float(r.n), n_paper, float(r.ci_low), float(r.ci_high), later=("later", "earlier")), empty)
        for U, L, u, lrn, _ in [p for p in pairs if p[4] == d]:
            part = paper_u[(paper_u["U"] == U) & (paper_u["L"] == L)]
            first = float(sweep.first_reaching(part, prec, target, ">=", min_success=min_success)["n"].iloc[0])
            ours = f"{fmt(first)} ({prec} >= {fmt(target)}, learner {L})"
            fits = curves[(curves["universe"] == u) & (curves["learner"] == lrn) & (curves["n"] == n_paper)]
            if not (fits["error"] == "").any():
                why = fits["error"].iloc[0] if len(fits) else "not sampled"
                ours += f"; no fit at n = {fmt(n_paper)} in our run ({why})"
            base, empty = empty_curve(U), None
            if len(base):
                e_first = float(sweep.first_reaching(base, prec, target, ">=", min_success=min_success)["n"].iloc[0])
                e_mean = _curve(base, U, base["L"].iloc[0], prec)
                e_mean = e_mean.loc[e_mean["n"] == e_first, "mean"]
                empty = (fmt(e_first), _compare(e_first, n_paper, later=("later", "earlier")),
                         f"scores {prec} {fmt(float(e_mean.iloc[0]) if len(e_mean) else math.nan)} at n = "
                         f"{fmt(e_first)}")
            add(claim, U, n_paper, ours, _compare(first, n_paper, later=("later", "earlier")), empty)
    for d, n_paper in paper["stable_n"].items():
        for U, L, _, _, _ in [p for p in pairs if p[4] == d]:
            part = paper_u[(paper_u["U"] == U) & (paper_u["L"] == L)]
            base = empty_curve(U)
            ours = stable(part)
            text = (f"{fmt(ours[0])} [{fmt(ours[1])}, {fmt(ours[2])}]"
                    + (" (only at the largest sampled n)" if grid and ours[0] == grid[-1] else ""))
            empty = None
            if len(base):
                e = stable(base)
                empty = (f"{fmt(e[0])} [{fmt(e[1])}, {fmt(e[2])}]", judge_stable(e, n_paper),
                         f"is stable from n = {fmt(e[0])}")
            add(f"stable from n ({shd} within {fmt(STABLE_TOL.get(shd, 0.05))} and {prec} within "
                f"{fmt(STABLE_TOL.get(prec, 0.05))} of their plateaus), {d} variables", f"{U} ({L})",
                n_paper, text, judge_stable(ours, n_paper), empty)
            at = [n for n in grid if n >= n_paper]
            for metric, stated in ((shd, paper["stable_shd"]), (prec, paper["stable_precision"])):
                if d not in stated:
                    continue
                claim = f"{metric} at the stable point, {d} variables"
                if not at:
                    add(claim, f"{U} ({L})", stated[d], f"not sampled (largest n is {fmt(grid[-1])})",
                        "cannot check: n not sampled", None)
                    continue
                mean, lo, hi = value(part, metric, at[0])
                empty = None
                if len(base):
                    e_mean, e_lo, e_hi = value(base, metric, at[0])
                    empty = (f"{fmt(e_mean)} [{fmt(e_lo)}, {fmt(e_hi)}]", _compare(e_mean, stated[d], e_lo, e_hi),
                             f"scores {fmt(e_mean)}")
                add(claim, f"{U} ({L})", stated[d], f"{fmt(mean)} [{fmt(lo)}, {fmt(hi)}] at n = {fmt(at[0])}",
                    _compare(mean, stated[d], lo, hi), empty)
    if paper.get("more_variable"):
        high = int(paper["more_variable"])
        other = 2 if high == 3 else 3

        def spreads(learner_rows: pd.DataFrame) -> dict[int, float]:
            out_ = {}
            for d in (high, other):
                us = {p[0] for p in pairs if p[4] == d}
                part = learner_rows[(learner_rows["metric"] == prec) & learner_rows["U"].isin(us)]
                out_[d] = float(part["std"].mean()) if part["std"].notna().any() else math.nan
            return out_

        def judge(spread: dict[int, float]) -> str:
            if any(math.isnan(v) for v in spread.values()):
                return f"cannot check: needs paper universes with {other} and {high} variables"
            # rounding leaves a std of about 1e-16 where every dataset scores the same
            return "agrees" if spread[high] > spread[other] + 1e-12 else "differs: ours is not higher"

        spread, e_spread = spreads(paper_u), spreads(empty_all)
        add(f"standard deviation of {prec} across datasets is higher with {high} variables than with {other}",
            "paper universes", f"higher with {high}",
            f"mean std {fmt(spread[high])} ({high} variables), {fmt(spread[other])} ({other} variables)", judge(spread),
            (f"mean std {fmt(e_spread[high])} and {fmt(e_spread[other])}", judge(e_spread), "varies that way")
            if len(empty_all) else None)
    return pd.DataFrame(out, columns=["claim", "where", "paper", "ours", "verdict", EMPTY_COLUMN])


# -- sections --------------------------------------------------------------------------------

def _fig(fig: Figure, out_dir: Path, name: str, alt: str, caption: str) -> str:
    _, uri = figure(fig, out_dir / f"{name}.png")
    return img(uri, alt, caption)


CI_NOTE = ("Bands and brackets are 95% confidence intervals of the mean over dataset replicates (each "
           "replicate's value is its mean over restarts): Wilson's score interval where the values take "
           "two levels, and where they all agree Wilson's interval for their place in the range the curve "
           "takes over all n (so ten agreeing datasets do not give a zero-width band); otherwise the BCa "
           "bootstrap (1000 resamples, seed 0).")


def _overview(found: Runs, summary: pd.DataFrame, paper: Mapping[str, Any] | None) -> str:
    rows, curves = found.rows, found.curves
    failed = int((rows["error"] != "").sum())
    grid = sorted(curves["n"].unique())
    lines = [standardization(found.manifests)[0],
             f"{len(rows)} fits in all ({failed} failed). Curves: {len(curves)} fits of "
             f"{summary['U'].nunique()} universe(s) and {summary['L'].nunique()} learner(s), with "
             f"n = {ranges(grid, grid)} and {curves['replicate'].nunique()} dataset replicate(s) per n."
             + (f" Scale results: {len(found.scale)} rows." if len(found.scale) else ""),
             "Universes: " + ", ".join(dict.fromkeys(summary["U"])) + ".",
             "Learners: " + ", ".join(_learner_order(summary)) + ". Baselines: "
             + "; ".join(f"{b} is {BASELINES[b]}" for b in BASELINES if b in set(summary["learner"])) + ".",
             CI_NOTE]
    keyed = summary[["U", "universe", "universe_params"]].drop_duplicates()
    for U, u, up in keyed.itertuples(index=False):
        uni = _universe(u, up)
        note = sweep.sid_note(uni) if uni is not None else ""
        if note:
            lines.append(f"In {U}, {note}: parent adjustment in the observed graph does not identify the "
                         "interventional distributions, so no SID is reported there.")
    if paper is not None:
        lines.append(f"This is a paper reproduction. The paper's SHD is {paper['shd_metric']} and its "
                     f"'precision' is {paper['precision_metric']}; the curves below show the corrected "
                     "metrics (directed SHD, edge precision) and the paper's view shows the paper's.")
    return paragraphs(lines)


def _failure_lines(summary: pd.DataFrame, min_success: int | None) -> list[str]:
    """One sentence per curve with failed fits: at which n, how many datasets were fitted, and
    which points are left out of first n and stable n."""
    one = summary[summary["metric"] == summary["metric"].iloc[0]] if len(summary) else summary
    lines = []
    for (U, L), g in one.groupby(["U", "L"], sort=False):
        g = g.sort_values("n")
        bad = g[g["successes"] < g["datasets"]]
        if not len(bad):
            continue
        ok = sweep.eligible(g, min_success)
        counts = "; ".join(f"n = {fmt(r.n)}: {r.successes} of {r.datasets}" for r in bad.itertuples())
        out = g.loc[~ok, "n"].tolist()
        lines.append(f"{L} in {U}: datasets fitted {counts}. "
                     + (f"Drawn hollow and left out of first n and stable n: n = {ranges(out, g['n'].tolist())}."
                        if out else "Every such point still has the minimum number of datasets."))
    return lines


def _curves_section(summary: pd.DataFrame, out_dir: Path, min_success: int | None = None) -> str:
    parts = [_p("Each universe's directed SHD and edge precision against the number of samples, every "
                "learner overlaid with its 95% CI band; the empty graph is dashed (black), random (fixed "
                "density) dotted (grey), random-true-density (the truth's density) dash-dotted (light "
                "grey), and sortnregress and r2-sortnregress (the artefact baselines, brown) dash-dot-dotted "
                "and dotted on the same axes (baselines as mean lines only; their values are tabulated "
                "under Baselines).")]
    need = "every dataset" if min_success is None else f"at least {min_success} datasets"
    parts.append(_p(f"A point is drawn hollow when fewer than {need} of its datasets were fitted (the "
                    "mean then rests on the fits that succeeded) and is left out of first n and stable n; "
                    "a cross marks every point with a failed fit."))
    failures = _failure_lines(summary, min_success)
    if failures:
        parts.append("<h3>Points with failed fits</h3>" + paragraphs(failures, "note"))
    present = [m for m in CURVE_METRICS if m in set(summary["metric"])]
    for i, U in enumerate(dict.fromkeys(summary["U"]), 1):
        parts.append(f"<h3>{esc(U)}</h3>")
        parts.append(_fig(curves_figure(summary, U, present, min_success=min_success), out_dir,
                          f"curves-{i}-{slug(U)}",
                          f"{' and '.join(present)} against samples in {U}",
                          f"{U}: {', '.join(present)} against samples. {CI_NOTE}"))
    return "".join(parts)


def _main_learner(summary: pd.DataFrame, paper: Mapping[str, Any] | None) -> str:
    order = _learner_order(summary)
    if paper is not None:
        named = [L for L in order if L.split(" ")[0] == paper["learner"]]
        if named:
            return named[0]
    return order[0]


def _paper_panels(summary: pd.DataFrame) -> list[str]:
    keyed = summary[["U", "universe", "universe_params"]].drop_duplicates()
    figs = {U: _figure_of(u, up) for U, u, up in keyed.itertuples(index=False)}
    paper_u = sorted((U for U, f in figs.items() if f in PAPER_FIGURES), key=lambda U: PAPER_FIGURES.index(figs[U]))
    return paper_u or list(figs)


def _twin_section(summary: pd.DataFrame, out_dir: Path, paper: Mapping[str, Any] | None,
                  min_success: int | None = None) -> str:
    shd, prec = (paper["shd_metric"], paper["precision_metric"]) if paper else CURVE_METRICS
    if not {shd, prec} <= set(summary["metric"]):
        return _p(f"This run has no {shd} or {prec} values to draw.")
    learner = _main_learner(summary, paper)
    panels = _paper_panels(summary)
    keyed = summary[["U", "universe", "universe_params"]].drop_duplicates()
    variables = {U: _variables(u, up) for U, u, up in keyed.itertuples(index=False)}
    names = {U: f"{U} ({_figure_of(u, up)})" if _figure_of(u, up) else U for U, u, up in keyed.itertuples(index=False)}
    text = (f"The paper's layout: {shd} on the left axis and {prec} on the right, against samples, one panel "
            f"per {'paper ' if paper else ''}universe, for {learner}; the empty graph's values are the thin "
            "dashed lines in the same colours.")
    if paper is not None:
        text += " Diamonds on the dotted line are the paper's stated stable point and its values there."
    caption = "; ".join(names[U] for U in panels) + f". {CI_NOTE}"
    return _p(text) + _fig(twin_figure(summary, panels, learner, shd, prec, paper, variables,
                                       min_success=min_success), out_dir,
                           "paper-view", f"{shd} and {prec} against samples for {learner}", caption)


def _targets_section(summary: pd.DataFrame, out_dir: Path, paper: Mapping[str, Any] | None,
                     min_success: int | None = None) -> str:
    targets = [TARGET]
    stable = list(CURVE_METRICS)
    if paper is not None:
        targets.append((paper["precision_metric"], ">=", float(paper["target"])))
        stable = [paper["shd_metric"], paper["precision_metric"]]
    targets = list(dict.fromkeys(targets))
    wide, panels = targets_tables(summary, targets, stable, min_success=min_success)
    if not panels:
        return _p("This run has none of the metrics the samples-to-target figures use.")
    text = ("Only points whose datasets were all fitted (or at least the --min-datasets minimum) count; the "
            "last column names the points left out and why. "
            "First n: the smallest sampled n whose mean reaches the target (\"never\" when none does). "
            f"Stable from n: the plateau is the mean of the curve over its last {sweep.STABLE_LAST} sampled "
            "sizes (at most half of them; not the noisy final mean alone), and the band is the plateau plus or minus the tolerance; "
            "stable from n is the smallest sampled n from which every later mean lies inside the band (a "
            "dash when the last means spread beyond it). Its 95% bracket comes from the per-n 95% intervals: "
            "from the first n from which every later interval meets the band (the data cannot rule out "
            "stability) to the first n from which every later interval lies inside it (stable at the intervals' "
            "level; inf when no sampled n is, that is, the intervals are wider than the band and more "
            "datasets are needed to tell).")
    return (_p(text) + table(wide) +
            _fig(targets_figure(panels), out_dir, "samples-to-target", "samples to target per learner and universe",
                 "Samples to target and stable points, learners by universes."))


def _scale_section(found: Runs, out_dir: Path, paper: Mapping[str, Any] | None) -> str:
    scale = found.scale
    if not len(scale):
        return _p("This run has no scale results (the paper's Fig 8 comes from `causalbench scale`).")
    top = float(found.rows["n"].max())
    text = ("For each value of the parameter, the smallest n whose mean over datasets reaches the target, "
            "with a 95% CI found by inverting the per-n intervals of the mean: from the first n whose "
            "interval reaches the target to the first n whose whole interval meets it (a coverage "
            "simulation in the tests checks that it holds its level). An x at the top marks a "
            "target never reached within the sampled sizes; a bound of inf lies beyond them.")
    shown = scale.assign(learner=_labels(scale, "learner", "learner_params"),
                         target=[f"{m} {op} {fmt(float(t))}" for m, op, t in zip(scale["metric"], scale["op"],
                                                                               scale["target"])])
    shown = shown[["universe", "param", "value", "learner", "target", "n", "ci_low", "ci_high", "datasets",
                   "excluded"]].rename(columns={"excluded": "sizes left out (failed fits)"})
    shown = shown.rename(columns={"value": "param value", "n": "first n"})
    caption = f"Samples needed against the parameter (largest sampled n: {fmt(top)})."
    return (_p(text) + table(shown) + _fig(scale_figure(scale, top, paper), out_dir, "scale",
                                           "smallest n reaching the target against the parameter", caption))


def _baselines_section(summary: pd.DataFrame, rows: pd.DataFrame, paper: Mapping[str, Any] | None) -> str:
    names = list(CURVE_METRICS) + ([paper["shd_metric"], paper["precision_metric"]] if paper else [])
    names = [m for m in dict.fromkeys(names) if m in set(summary["metric"])]
    parts = [_p("Where a learner's mean is not better than a baseline's at the same n (ties count as "
                "not beating it), on " + ", ".join(names) + ".")]
    if not (rows["learner"] == "empty").any():
        parts.append(_p("This run did not fit the empty baseline; its scores here are computed from each "
                        "universe's true graph (an empty prediction does not depend on the data).", "note"))
    if not (rows["learner"] == "random").any():
        parts.append(_p("This run has no random-DAG baseline (add --learner random).", "note"))
    parts.append(_p("random is " + BASELINES["random"] + "; random-true-density is "
                    + BASELINES["random-true-density"] + ", so it is the harder baseline: in a world "
                    "whose truth joins every pair it always returns the true skeleton, and in one with no "
                    "edge the truth itself."))
    parts.append(paragraphs(baseline_findings(summary, names)))
    notes = empty_notes(summary, [m for m in SUMMARY_METRICS if m in set(summary["metric"])])
    if notes:
        parts.append("<h3>High scores of the empty graph are not credit</h3>" + paragraphs(notes, "note"))
    base = summary[summary["L"].map(_is_baseline)]
    if len(base):
        spans = base.groupby(["U", "L", "metric"], sort=False)["mean"].agg(
            lambda v: _span(v) if v.notna().any() else "–").unstack("metric")
        spans = spans[[m for m in SUMMARY_METRICS if m in spans.columns]].reset_index()
        parts.append("<h3>What the baselines score (range of the mean over n)</h3>" +
                     table(spans.rename(columns={"U": "universe", "L": "baseline"})))
    return "".join(parts)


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


def _artefact_section(found: Runs, summary: pd.DataFrame) -> str:
    table_ = sortability_table(found.rows)
    present = [c for c in SORTABILITY if c in table_.columns]
    if not present:
        return _p("This run stores no sortability values.")
    parts = [_p("Var-sortability and R^2-sortability of the data (Reisach et al. 2021, 2023): over pairs joined by "
                "a directed path of the truth, the share whose variance (or R^2 given all other variables) "
                "rises along the path; 0.5 is chance, 1 means sorting by the score alone gives the causal "
                "order. Mean over each universe's datasets (each dataset once, n and replicates pooled); "
                f"undefined where the truth has no edge. Above {fmt(SORTABILITY_WARN)} the numbers of any "
                "learner there may reflect the data's scale, not learning: compare them with the sortnregress "
                "baselines.")]
    warnings_ = sortability_warnings(table_, standardization(found.manifests)[1])
    if warnings_:
        parts.append(paragraphs(warnings_, "note"))
    parts.append(table(table_.drop(columns=["universe", "universe_params"]).rename(columns={"U": "universe"})))
    sorters = [b for b in ("sortnregress", "r2-sortnregress") if b in set(summary["learner"])]
    if sorters:
        parts.append(_p(f"{' and '.join(sorters)} run beside the learners: their curves are in the plots, and "
                        "the baseline statements say where a learner does not beat them."))
    else:
        parts.append(_p("This run has no sortnregress baseline (add --learner sortnregress, or --sortnregress "
                        "to a curve sweep).", "note"))
    return "".join(parts)


def _paper_section(summary: pd.DataFrame, found: Runs, paper: Mapping[str, Any],
                   min_success: int | None = None) -> str:
    table_ = paper_comparison(summary, found.scale, found.curves, paper, min_success=min_success)
    if not len(table_):
        return _p(f"No row of this run matches the paper's setting (learner {paper['learner']} on the paper's "
                  "universes, or scale results over nodes).")
    verdicts = table_["verdict"]
    agree = int(verdicts.map(_meets).sum())
    vacuous = int(verdicts.str.contains("the claim does not show learning", regex=False).sum())
    differ = int(verdicts.str.startswith("differs").sum())
    lines = [f"{len(table_)} comparisons: {agree} agree with the paper ({vacuous} of them met by the empty graph "
             f"too, so they do not show learning), {differ} differ, {len(table_) - agree - differ} cannot be "
             "checked with this run."]
    lines += [f"{r.claim} in {r.where}: the paper says {r.paper}, we find {r.ours}; {r.verdict}."
              for r in table_.itertuples(index=False) if r.verdict.startswith("differs")]
    criteria = (f"Criteria: sample counts agree when equal, or when the paper's value lies inside our 95% "
                f"CI; stable points agree within {fmt(STABLE_SLACK)} samples (the paper read them "
                "by eye) and are consistent when the paper's lies inside our 95% bracket; values agree when the paper's lies inside our 95% CI. The last column applies the "
                "same rule to the empty graph (no edges, whatever the data): where it meets the claim too, "
                "the claim does not show learning, and the verdict says so.")
    return (_p(f"Source of the paper's numbers: {paper.get('source', 'given by the caller')}") +
            paragraphs(lines) + table(table_) + _p(criteria))


def _runtime_section(rows: pd.DataFrame, out_dir: Path) -> str:
    rows = _label(rows)
    order = _learner_order(rows)
    ok = rows["error"] == ""
    not_converged = rows["converged"].astype("boolean").eq(False).fillna(False)
    raised = (rows["dag_threshold"].notna() if "dag_threshold" in rows.columns
              else pd.Series(False, index=rows.index))
    per = []
    for L in order:
        mine = rows["L"] == L
        secs = rows.loc[mine & ok, "seconds"].dropna()
        iters = rows.loc[mine & ok, "iterations"].dropna()
        per.append((L, int(mine.sum()), int((mine & ~ok).sum()), int((mine & not_converged).sum()),
                    int((mine & raised).sum()), secs.median(), secs.quantile(0.9), secs.sum(), iters.median()))
    stats = pd.DataFrame(per, columns=["learner", "fits", "failed", "not converged", "threshold raised to a DAG",
                                       "median s/fit", "90th pct s/fit", "total s", "median iterations"])
    parts = [_p("Seconds per fit as the learner reports them (a batched fit_many call shares its time "
                "among its fits). Failed fits raised an error; non-converged fits ran out of iterations "
                "or tolerance and still return a graph. \"Threshold raised to a DAG\" counts the fits "
                "whose thresholded graph had a cycle: the threshold was raised to the smallest value that "
                "leaves a DAG (as GOLEM's and DAGMA's reference code do), recorded as dag_threshold."),
             table(stats, digits=4)]
    if (~ok).any():
        errors = rows[~ok].assign(message=rows.loc[~ok, "error"].str.slice(0, 200))
        grid = sorted(rows["n"].unique())
        errs = [(L, msg, len(g), ranges(sorted(g["n"].unique()), grid))
                for (L, msg), g in errors.groupby(["L", "message"], sort=False)]
        parts.append("<h3>Errors</h3>" + table(pd.DataFrame(errs, columns=["learner", "error", "fits", "at n"])))
    parts.append(_fig(runtime_figure(rows, order), out_dir, "runtime", "seconds per fit by learner",
                      "Seconds per successful fit, by learner (log scale)."))
    return "".join(parts)


def _manifest_value(key: str, value: Any) -> str:
    if key == "command" and isinstance(value, list):
        return shlex.join(str(v) for v in value)
    if key == "versions" and isinstance(value, dict):
        return ", ".join(f"{k} {v}" for k, v in value.items())
    if key == "git" and isinstance(value, dict):
        return f"{value.get('commit')}" + (" (with local changes)" if value.get("dirty") else "")
    if key == "history" and isinstance(value, list):
        return "; ".join(f"started {h.get('started')}, finished {h.get('finished') or 'no'}: "
                         f"{shlex.join(str(c) for c in h.get('command', []))}" for h in value)
    if isinstance(value, (dict, list)):
        return json.dumps(value, sort_keys=True, default=str)
    return str(value)


def _metadata_section(found: Runs, run_dir: Path) -> str:
    parts = []
    for path, manifest in found.manifests:
        where = path.relative_to(run_dir) if path != run_dir else Path(".")
        kv = pd.DataFrame([(k, _manifest_value(k, v)) for k, v in manifest.items()], columns=["field", "value"])
        parts.append(f"<h3>{esc(run_dir.name if str(where) == '.' else where)}</h3>" + table(kv))
    return "".join(parts) or _p("No manifest found.")


def _extra(body: str | os.PathLike[str]) -> str:
    if isinstance(body, os.PathLike):
        return img(png_uri(body), Path(body).stem, Path(body).name)
    return body


def _resolve_paper(paper: Mapping[str, Any] | bool | None,
                   manifests: Sequence[tuple[Path, dict[str, Any]]]) -> dict[str, Any] | None:
    if paper is False:
        return None
    if paper is None or paper is True:
        reproduction = any(str(m.get("kind", "")).startswith("reproduce") for _, m in manifests)
        return _paper_dict(PAPER_DISCOVERY) if paper is True or reproduction else None
    if not isinstance(paper, Mapping):
        raise InputError(f"paper: expected a dict like report.PAPER_DISCOVERY, True/False or None, got {paper!r}")
    return _paper_dict(paper)


def write_report(run_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str], *, title: str | None = None,
                 paper: Mapping[str, Any] | bool | None = None,
                 scale: pd.DataFrame | Sequence[pd.DataFrame] | None = None,
                 sections: Sequence[tuple[str, str | os.PathLike[str]]] = (),
                 min_success: int | None = None) -> Path:
    """Write ``out_dir/index.html`` and its PNG figures for the run(s) in ``run_dir``; return the
    path of ``index.html``.

    ``paper``: the paper's numbers (a dict like ``PAPER_DISCOVERY``) for the "Against the paper"
    section and the paper's metrics in the twin-axis view; None uses ``PAPER_DISCOVERY`` when a
    manifest's kind starts with "reproduce" and nothing otherwise; True/False force it on/off.
    ``scale``: extra ``sweep.samples_to_target`` tables (beside those of the scale runs found).
    ``sections``: extra ``(title, html)`` sections, or ``(title, path to a PNG)`` to embed.
    ``min_success``: the fewest successfully fitted datasets a point needs to count for first n and
    stable n (and to be drawn filled); None means every dataset of the point.
    """
    run_dir, out = Path(run_dir), Path(out_dir)
    found = collect(run_dir, min_success=min_success)
    if scale is not None:
        extra = [scale] if isinstance(scale, pd.DataFrame) else list(scale)
        found.scale = pd.concat([found.scale, *map(scale_table, extra)], ignore_index=True)
    chosen = _resolve_paper(paper, found.manifests)
    out.mkdir(parents=True, exist_ok=True)
    summary = summary_table(found.curves, SUMMARY_METRICS)
    body = [
        ("Run", _overview(found, summary, chosen)),
        ("SHD and precision against samples", _curves_section(summary, out, min_success)),
        ("Baselines: empty and random", _baselines_section(summary, found.curves, chosen)),
        ("Artefact checks: sortability", _artefact_section(found, summary)),
        ("The paper's view (twin axes)", _twin_section(summary, out, chosen, min_success)),
        ("Samples to target", _targets_section(summary, out, chosen, min_success)),
        ("Variable count (Fig 8)", _scale_section(found, out, chosen)),
    ]
    if chosen is not None:
        body.append(("Against the paper", _paper_section(summary, found, chosen, min_success)))
    body += [("Runtime, convergence and errors", _runtime_section(found.rows, out)),
             ("Run metadata", _metadata_section(found, run_dir))]
    body += [(t, _extra(b)) for t, b in sections]
    index = out / "index.html"
    index.write_text(page(title or f"causalbench report: {run_dir.resolve().name}", body), encoding="utf-8")
    return index
