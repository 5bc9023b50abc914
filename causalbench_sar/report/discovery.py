"""The discovery report's sections and ``write_report``, which puts them on one page: the key
findings first, then one explanation of the terms, then a figure per question, with the long
tables and the run metadata in collapsed ``<details>`` (the diagnostic sections are ``diagnostics``'s)."""
from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import pandas as pd

from .. import beats, curves
from ..errors import InputError
from .diff import diff_section, parse_cells, resolve
from .diagnostics import artefact_section, metadata_section, runtime_section
from .figures import curves_figure, scale_figure, targets_figure, twin_figure, verdicts_figure
from .findings import key_findings, reading_guide
from .labels import (CURVE_METRICS, PAPER_FIGURES, SUMMARY_METRICS, figure_of, is_baseline, label_by,
                     learner_order, variables_of)
from .page import beside, details, embed, fmt, img, p, page, paragraphs, png_uri, ranges, slug, span, table
from .ranking import (class_panel, finding_lines, like_for_like, like_for_like_verdicts, ranking_section, rankings,
                      truth_notes)
from .paper import EMPTY_COLUMN, PAPER_DISCOVERY, STABLE_SLACK, paper_comparison, paper_dict
from .reading import Context, collect, dataset_table, scale_table, sortability_table, summary_table
from .stability import no_truth_lead, of_universes, stability_section, truthless
from .tables import (TARGET, baseline_table, empty_notes, targets_tables,
                     versus_every_baseline)


def _main_learner(summary: pd.DataFrame, paper: Mapping[str, Any] | None, metric: str | None = None) -> str:
    """The learner the report leads with: the paper's (with ``paper``), else the first in the report's
    order; with ``metric``, only among learners scored on it (a CPDAG learner has no DAG ``shd``)."""
    order = learner_order(summary)
    if metric is not None:
        scored = set(summary.loc[(summary["metric"] == metric) & summary["mean"].notna(), "L"])
        order = [L for L in order if L in scored] or order
    if paper is not None:
        named = [L for L in order if L.split(" ")[0] == paper["learner"]]
        if named:
            return named[0]
    return order[0]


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
        ok = curves.eligible(g, min_success)
        counts = "; ".join(f"n = {fmt(r.n)}: {r.successes} of {r.datasets}" for r in bad.itertuples())
        out = g.loc[~ok, "n"].tolist()
        lines.append(f"{L} in {U}: datasets fitted {counts}. "
                     + (f"Drawn hollow and left out of first n and stable n: n = {ranges(out, g['n'].tolist())}."
                        if out else "Every such point still has the minimum number of datasets."))
    return lines


def _baselines_section(ctx: Context, verdicts: pd.DataFrame, every: pd.DataFrame) -> str:
    summary, rows = ctx.summary, ctx.found.curves
    parts = []
    if not (rows["learner"] == "empty").any():
        parts.append(p("This run did not fit the empty baseline; its scores are computed from each universe's "
                       "true graph (an empty prediction does not depend on the data).", "note"))
    if not (rows["learner"] == "random").any():
        parts.append(p("This run has no random-DAG baseline (add --learner random).", "note"))
    if len(every):
        grids = []
        for U, g in every.groupby("U", sort=False):
            score = g.pivot(index="L", columns="metric", values="beats") - g.pivot(index="L", columns="metric",
                                                                                  values="worse")
            score = score / g.pivot(index="L", columns="metric", values="compared")
            text = g.assign(t=[f"{b}/{t}/{w}" for b, t, w in zip(g["beats"], g["ties"], g["worse"])]).pivot(
                index="L", columns="metric", values="t")
            cols = [m for m in ctx.compared if m in score.columns]
            order = [L for L in dict.fromkeys(g["L"])]
            grids.append((U, score.loc[order, cols], text.loc[order, cols]))
        parts.append(p("Each cell counts the sampled n at which the learner beats every baseline / ties the best "
                       "of them / is worse than at least one (beats/ties/worse); blue: mostly beats, red: mostly "
                       f"worse. Beats and worse are paired: the learner's score minus the baseline's on the same "
                       f"datasets has an interval that excludes 0 at a familywise {beats.LEVEL:.0%} per curve "
                       f"({beats.CORRECTION}); with few datasets per n most points tie."))
        parts.append(embed(verdicts_figure(grids), ctx.out, "baselines", "learners against baselines per universe",
                           "Learners (rows) against every baseline, per metric (columns) and universe."))
        parts.append(details("Per baseline: beats, ties, worse, and the n where the learner does not beat it",
                             table(baseline_table(verdicts))))
    notes = empty_notes(summary, [m for m in SUMMARY_METRICS if m in set(summary["metric"])])
    if notes:
        parts.append(details("Why the empty graph scores high, and why that is not credit", paragraphs(notes, "note")))
    base = summary[summary["L"].map(is_baseline)]
    if len(base):
        spans = base.groupby(["U", "L", "metric"], sort=False)["mean"].agg(
            lambda v: span(v) if v.notna().any() else "–").unstack("metric")
        spans = spans[[m for m in SUMMARY_METRICS if m in spans.columns]].reset_index()
        parts.append(details("What the baselines score (range of the mean over n)",
                             table(spans.rename(columns={"U": "universe", "L": "baseline"}))))
    return "".join(parts)


def _curves_section(ctx: Context) -> str:
    summary = ctx.summary
    parts = [p("Directed SHD and edge precision against samples, learners with their 95% bands, baselines as "
               "mean lines. Like with like: these two panels score DAG learners against the true DAG; where a "
               "learner returns a CPDAG or PAG (pc, ges, hc, fci) it is drawn only in a third panel, cpdag_shd, "
               "where every learner's equivalence class meets the truth's.")]
    failures = _failure_lines(summary, ctx.min_success)
    if failures:
        parts.append(details(f"Points with failed fits ({len(failures)} curves)", paragraphs(failures, "note")))
    for i, U in enumerate(dict.fromkeys(summary["U"]), 1):
        present = [m for m in CURVE_METRICS if m in set(summary["metric"])] + class_panel(summary, U)
        parts.append(embed(curves_figure(summary, U, present, min_success=ctx.min_success), ctx.out,
                           f"curves-{i}-{slug(U)}", f"{' and '.join(present)} against samples in {U}", U))
    return "".join(parts)


def _paper_panels(summary: pd.DataFrame) -> list[str]:
    keyed = summary[["U", "universe", "universe_params"]].drop_duplicates()
    figs = {U: figure_of(u, up) for U, u, up in keyed.itertuples(index=False)}
    paper_u = sorted((U for U, f in figs.items() if f in PAPER_FIGURES), key=lambda U: PAPER_FIGURES.index(figs[U]))
    return paper_u or list(figs)


def _twin_section(ctx: Context) -> str:
    summary, paper = ctx.summary, ctx.paper
    shd, prec = (paper["shd_metric"], paper["precision_metric"]) if paper else CURVE_METRICS
    if not {shd, prec} <= set(summary["metric"]):
        return p(f"This run has no {shd} or {prec} values to draw.")
    learner = _main_learner(summary, paper, shd)
    panels = _paper_panels(summary)
    keyed = summary[["U", "universe", "universe_params"]].drop_duplicates()
    variables = {U: variables_of(u, up) for U, u, up in keyed.itertuples(index=False)}
    names = {U: f"{U} ({figure_of(u, up)})" if figure_of(u, up) else U for U, u, up in keyed.itertuples(index=False)}
    text = f"The paper's layout for {learner}: {shd} left (circles), {prec} right (triangles); empty graph dashed."
    if paper is not None:
        text += " Diamonds: the paper's stated stable point and values."
    return p(text) + embed(twin_figure(summary, panels, learner, shd, prec, paper, variables,
                                       min_success=ctx.min_success), ctx.out,
                           "paper-view", f"{shd} and {prec} against samples for {learner}",
                           "; ".join(names[U] for U in panels) + ".")


def _first_screen(ctx: Context, findings: str) -> str:
    """The key findings beside one figure: the main learner's SHD and precision against samples in
    the first universe of the paper's view (``twin_figure`` of one panel), or the findings alone
    when the run has neither metric."""
    summary, paper = ctx.summary, ctx.paper
    shd, prec = (paper["shd_metric"], paper["precision_metric"]) if paper else CURVE_METRICS
    if not {shd, prec} <= set(summary["metric"]):
        return findings
    learner, U = _main_learner(summary, paper, shd), _paper_panels(summary)[0]
    keyed = summary[["U", "universe", "universe_params"]].drop_duplicates()
    variables = {V: variables_of(u, up) for V, u, up in keyed.itertuples(index=False)}
    fig = twin_figure(summary, [U], learner, shd, prec, paper, variables, min_success=ctx.min_success)
    caption = (f"{learner} in {U}: {shd} (circles, left) and {prec} (triangles, right) with 95% bands; the empty "
               "graph dashed. Every universe: \"The paper's view\" below.")
    return beside(findings, embed(fig, ctx.out, "first", f"{shd} and {prec} against samples for {learner} in {U}",
                                  caption))


STABLE_HOW = ("First n: the smallest sampled n whose mean reaches the target (\"never\" when none does). "
              f"Stable from n: the plateau is the mean of the curve over its last {curves.STABLE_LAST} sampled sizes "
              "(at most half of them; not the noisy final mean alone), and the band is the plateau plus or minus "
              "the tolerance; stable from n is the smallest sampled n from which every later mean lies inside "
              "the band (a dash when the last means spread beyond it). Its 95% bracket comes from the per-n 95% "
              "intervals: from the first n from which every later interval meets the band (the data cannot rule "
              "out stability) to the first n from which every later interval lies inside it (inf when no sampled "
              "n is: the intervals are wider than the band, and more datasets are needed to tell). Only points "
              "with every dataset fitted (or the --min-datasets minimum) count; the last column of the table "
              "names the points left out.")


def _targets_section(ctx: Context) -> tuple[str, pd.DataFrame]:
    """The section, and its table (for the key findings)."""
    targets, stable = [TARGET], list(CURVE_METRICS)
    if ctx.paper is not None:
        targets.append((ctx.paper["precision_metric"], ">=", float(ctx.paper["target"])))
        stable = [ctx.paper["shd_metric"], ctx.paper["precision_metric"]]
    wide, panels = targets_tables(ctx.summary, list(dict.fromkeys(targets)), stable, min_success=ctx.min_success)
    if not panels:
        return p("This run has none of the metrics the samples-to-target figures use."), wide
    text = ("Top: the first n whose mean reaches the target, coloured by n. Bottom: the n from which the curve "
            "stays near its plateau, coloured by the plateau itself, so a curve stable at a poor value shows red.")
    return (p(text) + embed(targets_figure(panels), ctx.out, "samples-to-target",
                            "samples to target per learner and universe",
                            "Samples to target and stable points, learners by universes.")
            + details("How first n and stable n are found", p(STABLE_HOW))
            + details("Table: first n, stable n with 95% brackets and plateaus", table(wide))), wide


def _scale_section(ctx: Context) -> str:
    found = ctx.found
    scale = found.scale
    if not len(scale):
        return p("This run has no scale results (the paper's Fig 8 comes from `causalbench scale`).")
    top = float(found.rows["n"].max())
    text = ("The smallest n whose mean reaches the target, per parameter value, with its 95% interval (from "
            "the per-n intervals); an arrow up: beyond the sampled sizes (from a hollow mark: never reached).")
    how = ("The interval runs from the first n whose interval of the mean reaches the target to the first n "
           "whose whole interval meets it (a coverage simulation in the tests checks that it holds its level); "
           "a bound of inf lies beyond the sampled sizes.")
    shown = scale.assign(learner=label_by(scale, "learner", "learner_params"),
                         target=[f"{m} {op} {fmt(float(t))}" for m, op, t in zip(scale["metric"], scale["op"],
                                                                               scale["target"])])
    shown = shown[["universe", "param", "value", "learner", "target", "n", "ci_low", "ci_high", "datasets",
                   "excluded"]].rename(columns={"excluded": "sizes left out (failed fits)"})
    shown = shown.rename(columns={"value": "param value", "n": "first n"})
    caption = f"Samples needed against the parameter (largest sampled n: {fmt(top)})."
    return (p(text) + embed(scale_figure(scale, top, ctx.paper), ctx.out, "scale",
                            "smallest n reaching the target against the parameter", caption)
            + details("Table: first n per parameter value, with 95% intervals", p(how) + table(shown)))


def _short_verdict(verdict: str) -> str:
    if "the claim does not show learning" in verdict:
        return verdict.split(",", 1)[0] + "; empty graph too"
    return verdict.split(":", 1)[0] if verdict.startswith("consistent") else verdict


def _paper_section(ctx: Context, table_: pd.DataFrame) -> str:
    paper = ctx.paper
    assert paper is not None
    if not len(table_):
        return p(f"No row of this run matches the paper's setting (learner {paper['learner']} on the paper's "
                 "universes, or scale results over nodes).")
    shown = table_.drop(columns=[EMPTY_COLUMN]).assign(verdict=table_["verdict"].map(_short_verdict))
    criteria = (f"Criteria: sample counts agree when equal, and are consistent when the paper's value lies "
                f"inside our 95% CI; stable points agree within {fmt(STABLE_SLACK)} samples (the paper read them "
                "by eye) and are consistent inside our 95% bracket; values are consistent inside our 95% CI. The "
                "empty-graph column applies the same rule to the empty graph: where it meets the claim too, the "
                "claim does not show learning (\"empty graph too\").")
    return (p("Each of the paper's stated numbers beside ours (consistent: inside our 95% interval).")
            + table(shown)
            + details("Full verdicts, the empty graph's numbers, criteria and source",
                      p(criteria) + p(f"Source of the paper's numbers: {paper.get('source', 'given by the caller')}")
                      + table(table_)))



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
                 min_success: int | None = None, diff: Sequence[str] = ()) -> Path:
    """Write ``out_dir/index.html`` and its PNG figures for the run(s) in ``run_dir``; return the
    path of ``index.html``.

    ``paper``: the paper's numbers (a dict like ``PAPER_DISCOVERY``) for the "Against the paper"
    section and the paper's metrics in the twin-axis view; None uses ``PAPER_DISCOVERY`` when a
    manifest's kind starts with "reproduce" and nothing otherwise; True/False force it on/off.
    ``scale``: extra ``curves.samples_to_target`` tables (beside those of the scale runs found).
    ``sections``: extra ``(title, html)`` sections, or ``(title, path to a PNG)`` to embed.
    ``min_success``: the fewest successfully fitted datasets a point needs to count for first n and
    stable n (and to be drawn filled); None means every dataset of the point.
    ``diff``: the cells to draw beside their truth (``UNIVERSE:LEARNER:N[:REPLICATE]``, ``report.diff``);
    empty: one per universe by its default rule. A cell the run does not hold is an InputError,
    raised before anything is written.
    """
    run_dir, out = Path(run_dir), Path(out_dir)
    found = collect(run_dir, min_success=min_success)
    every_row, unscored = found.rows, truthless(found.rows)  # universes without a truth: no scores
    cells = parse_cells(diff)
    resolve(every_row, cells, run_dir)  # a --diff cell the run lacks: one line, before anything is written
    if unscored:
        found = replace(found, rows=found.rows[~of_universes(found.rows, unscored)],
                        curves=found.curves[~of_universes(found.curves, unscored)])
    extras = [(t, _extra(b)) for t, b in sections]
    graphs = [("Graphs without a truth", stability_section(every_row[of_universes(every_row, unscored)], out))
              ] if unscored else []
    note = no_truth_lead(every_row, unscored) if unscored else ""
    if found.rows.empty:  # nothing to score: graphs, times and the metadata
        out.mkdir(parents=True, exist_ok=True)
        ctx = Context(replace(found, rows=every_row), pd.DataFrame(), pd.DataFrame(), None, out, min_success)
        body = graphs + [("Learned graph against the truth", diff_section(every_row, cells, out, run_dir)),
                         ("Runtime, convergence and errors", runtime_section(ctx)),
                         ("Run metadata", metadata_section(found, run_dir))] + extras
        index = out / "index.html"
        index.write_text(page(title or f"causalbench report: {run_dir.resolve().name}", body, note), encoding="utf-8")
        return index
    if scale is not None:
        extra = [scale] if isinstance(scale, pd.DataFrame) else list(scale)
        found.scale = pd.concat([found.scale, *map(scale_table, extra)], ignore_index=True)
    chosen = _resolve_paper(paper, found.manifests)
    out.mkdir(parents=True, exist_ok=True)
    ctx = Context(found, like_for_like(summary_table(found.curves, SUMMARY_METRICS)),
                  dataset_table(found.curves, SUMMARY_METRICS), chosen, out, min_success)
    verdicts = like_for_like_verdicts(beats.verdicts(ctx.datasets, ctx.compared, is_baseline), ctx.summary,
                                      ctx.datasets)
    every = versus_every_baseline(verdicts)
    sortability = sortability_table(found.rows)
    comparison = (paper_comparison(ctx.summary, found.scale, found.curves, chosen, min_success=min_success)
                  if chosen is not None else None)
    targets_html, targets = _targets_section(ctx)
    ranked = rankings(found.curves)
    body = [
        ("How to read this report", reading_guide(found, ctx.summary, ctx.compared, chosen, min_success)),
        *([("Learner ranking, like for like", ranking_section(ranked))] if ranked else []),
        ("Learners against baselines", _baselines_section(ctx, verdicts, every)),
        ("SHD and precision against samples", _curves_section(ctx)),
        ("Learned graph against the truth", diff_section(every_row, cells, out, run_dir, found.curves)),
        ("The paper's view (twin axes)", _twin_section(ctx)),
        ("Samples to target", targets_html),
        ("Variable count (Fig 8)", _scale_section(ctx)),
    ]
    if comparison is not None:
        body.append(("Against the paper", _paper_section(ctx, comparison)))
    body += graphs + [("Artefact checks: sortability", artefact_section(ctx, sortability)),
             ("Runtime, convergence and errors", runtime_section(ctx)),
             ("Run metadata", metadata_section(found, run_dir))]
    body += extras
    lines = key_findings(found, ctx.summary, every, targets, comparison, sortability, ctx.compared,
                         _main_learner(ctx.summary, chosen), finding_lines(ranked))
    truth = truth_notes(ctx.summary)
    lead = note + _first_screen(ctx, f'<section id="key-findings" class="key"><h2>Key findings</h2>'
                                     f'{paragraphs(lines)}{paragraphs(truth, "note") if truth else ""}</section>')
    index = out / "index.html"
    index.write_text(page(title or f"causalbench report: {run_dir.resolve().name}", body, lead), encoding="utf-8")
    return index
