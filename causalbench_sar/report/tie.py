"""The report of a ``tie`` or ``reproduce_rl`` collection (``rl.studies.tie``): ``write_report``.

It opens with the built-in checks (``rl.studies.checks``: the no-signal warning first, the value of
causal knowledge against the best model-free arm, the learning-time reduction, the shift, the
belief ablation), shows the drop under a shift, plots timesteps to the target, AUC, final MGR and
final MII against the learned graph's SHD and n, shows the paper's Tables I-III
layout (Agent, No. of objects, MGR, MTT, MMI, MII; the last evaluation, mean over seeds) with the
paper's numbers beside ours for a reproduction, learning curves, and a PNG strip of one episode.
It reads the collection's stored rows and run folders only, so a report can be rebuilt. Its figures
are in ``tie_figures``, its sections of words and tables in ``tie_sections``.
"""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from .. import runs
from ..errors import InputError
from ..rl.studies import analysis, transplant
from ..rl.studies import run as run_
from ..rl.studies import tie as tie_
from .page import beside, embed, page, paragraphs, table
from .tie_figures import curves_figure, first_arms, first_figure, label_of, outcome_figure, run_curves, strip_section
from .tie_sections import (checks_section, key_findings, layout_table, overview, shift_section, tie_scores,
                           transplant_section, trend_section)

__all__ = ["checks_section", "curves_figure", "layout_table", "outcome_figure", "shift_section", "transplant_section",
           "trend_section", "write_report"]


def write_report(run_dir: str | Path, out_dir: str | Path) -> Path:
    """Write ``out_dir/index.html`` (and its PNGs) for a ``tie`` or ``reproduce_rl`` collection."""
    root, out = Path(run_dir), Path(out_dir)
    manifest = runs.read_manifest(root)
    kind = manifest.get("kind")
    if kind not in ("tie", "reproduce-rl"):
        raise InputError(f"{run_dir}: not a tie or reproduce-rl collection (kind {kind!r})")
    rows = run_.load_rows(root)
    if kind == "tie":
        rows = run_.with_belief_error(rows, root)
    out.mkdir(parents=True, exist_ok=True)
    curves = run_curves(rows, root)
    if len(curves):
        curves["label"] = [label_of(r) for _, r in curves.iterrows()]
    sections: list[tuple[str, str]] = [("Run", overview(kind, manifest, rows, root))]
    if kind == "tie":
        spec = manifest["spec"]
        sections.insert(0, ("Checks: does causal knowledge pay here, and is the belief used?", checks_section(rows, spec, verdicts=False)))
        if "final_shift_mgr" in rows:
            sections.insert(1, ("The shift: what each agent loses when the correlate stops correlating",
                                shift_section(rows)))
        moved = transplant.load(root)
        if len(moved):
            sections.insert(2, ("Belief transplants: the trained oracle given learned beliefs", transplant_section(moved)))
        known = rows.get("pushes_to_belief", pd.Series(dtype=float)).notna().any()
        bonus = rows.get("explore", pd.Series(dtype=object)).map(lambda v: isinstance(v, str)).any()
        if (rows["agent"] == "online").any() and (known or bonus):  # a refitting mind, or bonus arms to compare
            sections.insert(1, ("The online mind: how soon it knows, and how much of the gap it closes",
                                paragraphs([
                                    "The online agent's digital mind learns from its own pushes. Pushes to belief "
                                    f"error < {run_.KNOWN:g}: the length of its record from which a mind refitted "
                                    "on it stays that close to the truth. The policy sees a learned belief only from "
                                    "the mind's first refit (every online_every training episodes). An exploration "
                                    "bonus pays a fading reward for pushing what an active-discovery strategy would "
                                    "push; it can shorten the gap only where the pushes, not the refits, are what "
                                    "the mind waits for. Differences are paired by seed, with 95% t intervals."])
                                + table(analysis.online(rows))))
        if not (rows["agent"] == "learned").any():
            sections.append(("RL outcome against discovery quality", paragraphs([
                "No learned agent in this collection (no discovery sizes: --samples), so there is no discovery "
                "quality to set the outcomes against. The table gives each arm's outcomes (and the online agent's "
                "last graph, if any)."])
                + table(tie_scores(rows))))
        else:
            sections.append(("RL outcome against discovery quality", "".join([
                embed(outcome_figure(rows, "shd", "SHD of the learned graph"), out, "outcome-vs-shd",
                      "RL outcomes against SHD", "Each dot is one learned-agent run; error bars the 95% t interval over "
                      "the runs with that SHD. Dashed: oracle and none agents (bands their 95% intervals over seeds). "
                      "Runs that never reached the target are left out of its panel (not reached)."),
                embed(outcome_figure(rows, "belief_error", "belief error (mean |p - truth| over objects)", binned=True),
                      out, "outcome-vs-belief-error", "RL outcomes against the belief's error",
                      "The belief each learned run was trained with, against the truth: its mean absolute error over "
                      "the world's objects (0 for the oracle; 0.5 everywhere scores 0.5 in a deterministic world). "
                      "Runs are grouped in four bins of the error (quartiles); error bars the 95% t interval per bin."),
                embed(outcome_figure(rows, "n", "discovery samples n"), out, "outcome-vs-n",
                      "RL outcomes against discovery samples", "Mean over seeds with 95% t intervals; dashed lines and "
                      "bands as above."),
                paragraphs(["Trend: Spearman's rho over the learned runs, with a 95% bootstrap interval over "
                            "runs. Better discovery learning faster shows as a positive rho of SHD or belief "
                            "error with timesteps to the target (negative with AUC), and a negative rho of n with "
                            "timesteps to the target (positive with AUC)."]),
                trend_section(rows),
                table(tie_scores(rows))])))
        sections.append((f"Tables I–III layout ({spec['universe']}, {spec['objects']} objects)",
                         table(layout_table(rows))))
        if len(curves):
            sections.append(("Learning curves", embed(curves_figure(curves, [("all agents", curves)]), out,
                                                      "curves", "MGR against timesteps",
                                                      "Evaluation MGR, mean over seeds.")))
    else:
        for t in manifest["spec"]["tables"]:
            part = rows[rows["table"] == t]
            paper = tie_.PAPER_TABLES[t]
            body = table(layout_table(part, paper["rows"]))
            if len(curves):
                c = curves[curves["table"] == t]
                panels = [(f"{o} objects", c[c["objects"] == o]) for o in sorted(c["objects"].unique())]
                body += embed(curves_figure(c, panels), out, f"curves-table-{t}", f"Table {t} learning curves",
                                    "Evaluation MGR against timesteps, causal (oracle) and non-causal (none).")
            sections.append((paper["title"] + " — ours beside the paper", body))
    sections.append(("An episode", strip_section(rows, root, out)))
    meta = pd.DataFrame([(k, v if isinstance(v, str) else json.dumps(v, default=str)) for k, v in manifest.items()],
                        columns=["field", "value"])
    sections.append(("Run metadata", table(meta)))
    lead = key_findings(kind, manifest, rows, root)
    if len(curves):
        target = float(rows["target"].dropna().iloc[0]) if rows["target"].notna().any() else 0.9
        learned = (curves["agent"] == "learned").any()
        shown, rest = first_arms(curves), '"Learning curves" below'
        where = " Learned agents at their largest n." if learned else ''
        if kind != "tie":  # one scenario: the first table at its most objects
            t = manifest["spec"]["tables"][0]
            shown = curves[curves["table"] == t]
            shown = shown[shown["objects"] == shown["objects"].max()]
            where, rest = f" Table {t}, {int(shown['objects'].max())} objects.", "each table's curves below"
        lead = beside(lead, embed(first_figure(shown, target), out, "first", "MGR against timesteps per arm",
                                  "Learning curves of each arm: evaluation MGR (the share of the fixed evaluation "
                                  "episodes reaching the goal), mean over seeds with its 95% t band (none with one "
                                  f"seed); the dotted line is the target MGR {target:g}.{where} Every curve: {rest}."))
    index = out / "index.html"
    title = "causalbench RL: " + ("discovery quality vs RL outcome" if kind == "tie" else "Tables I–III")
    index.write_text(page(title, sections, lead), encoding="utf-8")
    return index
