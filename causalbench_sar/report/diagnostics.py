"""The discovery report's diagnostic sections: the artefact checks (sortability), runtime,
convergence and errors, and the run metadata (every manifest)."""
from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Any

import pandas as pd

from .figures import runtime_figure
from .labels import SORTABILITY, SORTABILITY_WARN, label, learner_order
from .page import details, embed, fmt, p, paragraphs, ranges, table
from .reading import Context, Runs, sortability_table, sortability_warnings, standardization


def artefact_section(ctx: Context, table_: pd.DataFrame) -> str:
    """The sortability warnings of ``table_`` (``reading.sortability_table``), with the sorters' note and the
    per-n table collapsed."""
    found, summary = ctx.found, ctx.summary
    present = [c for c in SORTABILITY if c in table_.columns]
    if not present:
        return p("This run stores no sortability values.")
    standardized = standardization(found.manifests)[1]
    warnings_ = sortability_warnings(table_, standardized)
    parts = []
    for col, word in (("var_sortability", "variance"), ("r2_sortability", "R^2 given all other variables")):
        high = table_.loc[table_[col] > SORTABILITY_WARN, "U"].tolist() if col in present else []
        if high:
            parts.append(p(f"{col} above {fmt(SORTABILITY_WARN)} in {', '.join(high)}: sorting by {word} alone "
                           "recovers most of the causal order there"
                           + (" (the learners saw standardised data, so not by variance)." if standardized and
                              col == "var_sortability" else "; compare the learners with the sortnregress baselines."),
                           "note"))
    if not parts:
        parts.append(p(f"No universe's mean var- or R^2-sortability at its largest n exceeds {fmt(SORTABILITY_WARN)}."))
    sorters = [b for b in ("sortnregress", "r2-sortnregress") if b in set(summary["learner"])]
    if not sorters:
        parts.append(p("This run has no sortnregress baseline (add --learner sortnregress, or --sortnregress "
                       "to a curve sweep).", "note"))
    why = ("Var-sortability and R^2-sortability (Reisach et al. 2021, 2023): over pairs joined by a directed path "
           "of the truth, the share whose variance (or R^2 given all other variables) rises along the path; 0.5 "
           "is chance, 1 means sorting by the score alone gives the causal order. Mean over each universe's "
           "datasets at its largest sampled n (never averaged over n: at tiny n the estimate sits near 0.5 by noise; "
           f"the second table gives every n); undefined where the truth has no edge. Above {fmt(SORTABILITY_WARN)} a learner's numbers "
           "may reflect the data's scale, not learning: compare them with the sortnregress baselines"
           + (f" ({' and '.join(sorters)} run beside the learners here)." if sorters else "."))
    per_n = sortability_table(found.rows, per_n=True)
    parts.append(details("Sortability per universe, and the warnings in full", p(why) + (
        paragraphs(warnings_, "note") if warnings_ else "") + table(
        table_.drop(columns=["universe", "universe_params"]).rename(columns={"U": "universe"}))
        + p("Every sampled n:") + table(per_n.drop(columns=["universe", "universe_params"]).rename(
            columns={"U": "universe"}))))
    return "".join(parts)


def runtime_section(ctx: Context) -> str:
    """Seconds per fit by learner (a figure), the fits, failures and convergence per learner, and the errors."""
    rows = label(ctx.found.rows)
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
    how = ("Seconds per fit as the learner reports them (a batched fit_many call shares its time among its fits). "
           "Failed fits raised an error; non-converged fits ran out of iterations or tolerance and still return "
           "a graph. \"Threshold raised to a DAG\" counts the fits whose thresholded graph had a cycle: the "
           "threshold was raised to the smallest value that leaves a DAG (as GOLEM's and DAGMA's reference code "
           "do), recorded as dag_threshold.")
    parts = [embed(runtime_figure(rows, order), ctx.out, "runtime", "seconds per fit by learner",
                   "Seconds per successful fit, by learner (log scale)."),
             details("Table: fits, failures, convergence and seconds per learner", p(how) + table(stats, digits=4))]
    if (~ok).any():
        errors = rows[~ok].assign(message=rows.loc[~ok, "error"].str.slice(0, 200))
        grid = sorted(rows["n"].unique())
        errs = [(L, msg, len(g), ranges(sorted(g["n"].unique()), grid))
                for (L, msg), g in errors.groupby(["L", "message"], sort=False)]
        parts.append(details(f"Errors ({int((~ok).sum())} failed fits)",
                             table(pd.DataFrame(errs, columns=["learner", "error", "fits", "at n"]))))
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


def metadata_section(found: Runs, run_dir: Path) -> str:
    """Every manifest of the run, one collapsed table each."""
    parts = []
    for path, manifest in found.manifests:
        where = path.relative_to(run_dir) if path != run_dir else Path(".")
        kv = pd.DataFrame([(k, _manifest_value(k, v)) for k, v in manifest.items()], columns=["field", "value"])
        parts.append(details(f"Manifest: {run_dir.name if str(where) == '.' else where}", table(kv)))
    return "".join(parts) or p("No manifest found.")
