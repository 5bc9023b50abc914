"""The report's sections and ``write_report``, which puts them on one page."""
from __future__ import annotations

import json
import os
import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
from matplotlib.figure import Figure

from .. import sweep
from ..errors import InputError
from .figures import curves_figure, runtime_figure, scale_figure, targets_figure, twin_figure
from .labels import (BASELINES, CURVE_METRICS, PAPER_FIGURES, SORTABILITY, SORTABILITY_WARN, SUMMARY_METRICS,
                     figure_of, is_baseline, label, label_by, learner_order, universe_of, variables_of)
from .page import esc, figure, fmt, img, p, page, paragraphs, png_uri, ranges, slug, span, table
from .paper import PAPER_DISCOVERY, STABLE_SLACK, meets, paper_comparison, paper_dict
from .reading import Runs, collect, scale_table, sortability_table, sortability_warnings, standardization, summary_table
from .tables import TARGET, baseline_findings, empty_notes, targets_tables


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
             "Learners: " + ", ".join(learner_order(summary)) + ". Baselines: "
             + "; ".join(f"{b} is {BASELINES[b]}" for b in BASELINES if b in set(summary["learner"])) + ".",
             CI_NOTE]
    keyed = summary[["U", "universe", "universe_params"]].drop_duplicates()
    for U, u, up in keyed.itertuples(index=False):
        uni = universe_of(u, up)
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
    parts = [p("Each universe's directed SHD and edge precision against the number of samples, every "
                "learner overlaid with its 95% CI band; the empty graph is dashed (black), random (fixed "
                "density) dotted (grey), random-true-density (the truth's density) dash-dotted (light "
                "grey), and sortnregress and r2-sortnregress (the artefact baselines, brown) dash-dot-dotted "
                "and dotted on the same axes (baselines as mean lines only; their values are tabulated "
                "under Baselines).")]
    need = "every dataset" if min_success is None else f"at least {min_success} datasets"
    parts.append(p(f"A point is drawn hollow when fewer than {need} of its datasets were fitted (the "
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
    order = learner_order(summary)
    if paper is not None:
        named = [L for L in order if L.split(" ")[0] == paper["learner"]]
        if named:
            return named[0]
    return order[0]


def _paper_panels(summary: pd.DataFrame) -> list[str]:
    keyed = summary[["U", "universe", "universe_params"]].drop_duplicates()
    figs = {U: figure_of(u, up) for U, u, up in keyed.itertuples(index=False)}
    paper_u = sorted((U for U, f in figs.items() if f in PAPER_FIGURES), key=lambda U: PAPER_FIGURES.index(figs[U]))
    return paper_u or list(figs)


def _twin_section(summary: pd.DataFrame, out_dir: Path, paper: Mapping[str, Any] | None,
                  min_success: int | None = None) -> str:
    shd, prec = (paper["shd_metric"], paper["precision_metric"]) if paper else CURVE_METRICS
    if not {shd, prec} <= set(summary["metric"]):
        return p(f"This run has no {shd} or {prec} values to draw.")
    learner = _main_learner(summary, paper)
    panels = _paper_panels(summary)
    keyed = summary[["U", "universe", "universe_params"]].drop_duplicates()
    variables = {U: variables_of(u, up) for U, u, up in keyed.itertuples(index=False)}
    names = {U: f"{U} ({figure_of(u, up)})" if figure_of(u, up) else U for U, u, up in keyed.itertuples(index=False)}
    text = (f"The paper's layout: {shd} on the left axis and {prec} on the right, against samples, one panel "
            f"per {'paper ' if paper else ''}universe, for {learner}; the empty graph's values are the thin "
            "dashed lines in the same colours.")
    if paper is not None:
        text += " Diamonds on the dotted line are the paper's stated stable point and its values there."
    caption = "; ".join(names[U] for U in panels) + f". {CI_NOTE}"
    return p(text) + _fig(twin_figure(summary, panels, learner, shd, prec, paper, variables,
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
        return p("This run has none of the metrics the samples-to-target figures use.")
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
    return (p(text) + table(wide) +
            _fig(targets_figure(panels), out_dir, "samples-to-target", "samples to target per learner and universe",
                 "Samples to target and stable points, learners by universes."))


def _scale_section(found: Runs, out_dir: Path, paper: Mapping[str, Any] | None) -> str:
    scale = found.scale
    if not len(scale):
        return p("This run has no scale results (the paper's Fig 8 comes from `causalbench scale`).")
    top = float(found.rows["n"].max())
    text = ("For each value of the parameter, the smallest n whose mean over datasets reaches the target, "
            "with a 95% CI found by inverting the per-n intervals of the mean: from the first n whose "
            "interval reaches the target to the first n whose whole interval meets it (a coverage "
            "simulation in the tests checks that it holds its level). An x at the top marks a "
            "target never reached within the sampled sizes; a bound of inf lies beyond them.")
    shown = scale.assign(learner=label_by(scale, "learner", "learner_params"),
                         target=[f"{m} {op} {fmt(float(t))}" for m, op, t in zip(scale["metric"], scale["op"],
                                                                               scale["target"])])
    shown = shown[["universe", "param", "value", "learner", "target", "n", "ci_low", "ci_high", "datasets",
                   "excluded"]].rename(columns={"excluded": "sizes left out (failed fits)"})
    shown = shown.rename(columns={"value": "param value", "n": "first n"})
    caption = f"Samples needed against the parameter (largest sampled n: {fmt(top)})."
    return (p(text) + table(shown) + _fig(scale_figure(scale, top, paper), out_dir, "scale",
                                           "smallest n reaching the target against the parameter", caption))


def _baselines_section(summary: pd.DataFrame, rows: pd.DataFrame, paper: Mapping[str, Any] | None) -> str:
    names = list(CURVE_METRICS) + ([paper["shd_metric"], paper["precision_metric"]] if paper else [])
    names = [m for m in dict.fromkeys(names) if m in set(summary["metric"])]
    parts = [p("Where a learner's mean is not better than a baseline's at the same n (ties count as "
                "not beating it), on " + ", ".join(names) + ".")]
    if not (rows["learner"] == "empty").any():
        parts.append(p("This run did not fit the empty baseline; its scores here are computed from each "
                        "universe's true graph (an empty prediction does not depend on the data).", "note"))
    if not (rows["learner"] == "random").any():
        parts.append(p("This run has no random-DAG baseline (add --learner random).", "note"))
    parts.append(p("random is " + BASELINES["random"] + "; random-true-density is "
                    + BASELINES["random-true-density"] + ", so it is the harder baseline: in a world "
                    "whose truth joins every pair it always returns the true skeleton, and in one with no "
                    "edge the truth itself."))
    parts.append(paragraphs(baseline_findings(summary, names)))
    notes = empty_notes(summary, [m for m in SUMMARY_METRICS if m in set(summary["metric"])])
    if notes:
        parts.append("<h3>High scores of the empty graph are not credit</h3>" + paragraphs(notes, "note"))
    base = summary[summary["L"].map(is_baseline)]
    if len(base):
        spans = base.groupby(["U", "L", "metric"], sort=False)["mean"].agg(
            lambda v: span(v) if v.notna().any() else "–").unstack("metric")
        spans = spans[[m for m in SUMMARY_METRICS if m in spans.columns]].reset_index()
        parts.append("<h3>What the baselines score (range of the mean over n)</h3>" +
                     table(spans.rename(columns={"U": "universe", "L": "baseline"})))
    return "".join(parts)



def _artefact_section(found: Runs, summary: pd.DataFrame) -> str:
    table_ = sortability_table(found.rows)
    present = [c for c in SORTABILITY if c in table_.columns]
    if not present:
        return p("This run stores no sortability values.")
    parts = [p("Var-sortability and R^2-sortability of the data (Reisach et al. 2021, 2023): over pairs joined by "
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
        parts.append(p(f"{' and '.join(sorters)} run beside the learners: their curves are in the plots, and "
                        "the baseline statements say where a learner does not beat them."))
    else:
        parts.append(p("This run has no sortnregress baseline (add --learner sortnregress, or --sortnregress "
                        "to a curve sweep).", "note"))
    return "".join(parts)


def _paper_section(summary: pd.DataFrame, found: Runs, paper: Mapping[str, Any],
                   min_success: int | None = None) -> str:
    table_ = paper_comparison(summary, found.scale, found.curves, paper, min_success=min_success)
    if not len(table_):
        return p(f"No row of this run matches the paper's setting (learner {paper['learner']} on the paper's "
                  "universes, or scale results over nodes).")
    verdicts = table_["verdict"]
    agree = int(verdicts.map(meets).sum())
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
    return (p(f"Source of the paper's numbers: {paper.get('source', 'given by the caller')}") +
            paragraphs(lines) + table(table_) + p(criteria))


def _runtime_section(rows: pd.DataFrame, out_dir: Path) -> str:
    rows = label(rows)
    order = learner_order(rows)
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
    parts = [p("Seconds per fit as the learner reports them (a batched fit_many call shares its time "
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
    return "".join(parts) or p("No manifest found.")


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
        return paper_dict(PAPER_DISCOVERY) if paper is True or reproduction else None
    if not isinstance(paper, Mapping):
        raise InputError(f"paper: expected a dict like report.PAPER_DISCOVERY, True/False or None, got {paper!r}")
    return paper_dict(paper)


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
