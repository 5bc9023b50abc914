"""The sections of the RL collections' report (``report.tie``) in words and tables: the built-in
checks, the shift, belief transplants, the trends, the paper's Tables I-III layout and the
collection's overview."""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from .. import runs
from ..rl.agents import evaluation as evaluation_
from ..rl.agents import spec as spec_
from ..rl.studies import analysis, checks, transplant
from ..rl.world import scenarios
from .page import paragraphs, table
from .tie_figures import OUTCOMES, label_of

AGENT_ORDER = {"oracle": 0, "learned": 1, "online": 2, "none": 3}


def trend_section(rows: pd.DataFrame) -> str:
    """The within-seed slopes (paired by seed) and the pooled Spearman table, and a plain
    sentence when no interval of either excludes 0."""
    slopes, trends = analysis.slopes(rows), analysis.trends(rows)
    drop = ["slope", "rho", "low", "high"]
    body = (paragraphs(["Within-seed slopes: for each seed, the least-squares slope of the learned runs' "
                        "outcome on x (they share the A2C seed and episodes, so seed effects cancel), then "
                        "the mean over seeds with its 95% t interval. Below it, Spearman's rho pooled over "
                        "runs with a bootstrap interval. Many outcome-x pairs are shown: read one interval "
                        "that excludes 0 among them as a lead, not as a finding."])
            + table(slopes.drop(columns=drop, errors="ignore"))
            + table(trends.drop(columns=drop, errors="ignore")))
    resolved = [t for t in (slopes, trends) if len(t) and ((t["low"] > 0) | (t["high"] < 0)).any()]
    if (len(slopes) or len(trends)) and not resolved:
        body = paragraphs(["No trend is resolved at this budget: every interval includes 0. The learned runs' "
                           "outcomes lie within the seed-to-seed spread of single runs, which is as wide as "
                           "the whole oracle-to-none gap; more seeds per n narrow it (see the README)."],
                          cls="note") + body
    return body


def layout_table(rows: pd.DataFrame, paper: Mapping[tuple[str, int], tuple[float, ...]] | None = None) -> pd.DataFrame:
    """The paper's Tables I-III layout: Agent, No. of objects, MGR, MTT, MMI, MII (last evaluation,
    mean ± sd over seeds), with the paper's value after each of ours when ``paper`` is given.
    Rows by objects, then oracle, learned (by n), online, none."""
    key = rows.assign(order=rows["agent"].map(AGENT_ORDER), n_=rows["n"].fillna(-1), arm_=analysis.arm(rows))
    out = []
    for (objects, _, n, _, agent), g in key.groupby(["objects", "order", "n_", "arm_", "agent"], sort=True):
        rec: dict[str, Any] = {"Agent": label_of(g.iloc[0]), "No. of objects": int(objects), "seeds": len(g)}
        ref = paper.get((agent, int(objects))) if paper else None
        for i, (metric, name) in enumerate((("final_mgr", "MGR"), ("final_mtt", "MTT"), ("final_mmi", "MMI"),
                                            ("final_mii", "MII"))):
            vals = g[metric].astype(float)
            rec[name] = f"{vals.mean():.2f}" + (f" ± {vals.std(ddof=0):.2f}" if len(vals) > 1 else "")
            if paper is not None:
                rec[f"{name} (paper)"] = "–" if ref is None else f"{ref[i]:.2f}"
        out.append(rec)
    return pd.DataFrame(out)


def first_spec(rows: pd.DataFrame, root: Path) -> spec_.RLSpec | None:
    """The spec of the collection's first stored run (its world and A2C settings), or None."""
    first = next((root / "runs" / r for r in rows["run"] if (root / "runs" / r / runs.MANIFEST).exists()), None)
    return spec_.RLSpec.from_dict(runs.read_manifest(first)["spec"]) if first else None


def _reached_line(rows: pd.DataFrame) -> str:
    """Timesteps to the target per arm, over the runs that reached it; "not reached" where none did."""
    data = analysis.with_arms(rows)
    if analysis.T_TARGET not in data:
        return ""
    target = float(data["target"].iloc[0]) if "target" in data else math.nan
    data = data[data["agent"] != "learned"]
    tables = "table" in data and data["table"].notna().any()  # a reproduction: per table, never pooled
    keys = [data["table"].map(lambda t: f"Table {t} "), data["arm"]] if tables else [data["arm"].map(lambda _: ""),
                                                                                    data["arm"]]
    parts = [f"{t}{a} {analysis._mean_text(g[analysis.T_TARGET].astype(float) / 1000, analysis.T_TARGET)}"
             for (t, a), g in data.groupby(keys, sort=False)]
    return (f"Timesteps to the target MGR {target:g}, in thousands (mean over the runs that reached it, 95% t "
            "interval; a run that did not reach it is \"not reached\", never the budget): " + "; ".join(parts) + ".")


def key_findings(kind: str, manifest: Mapping[str, Any], rows: pd.DataFrame, root: Path) -> str:
    """The first screen's box: what the collection tests, then for a tie collection the no-signal
    warning before the verdicts it overrides and each check's verdict in plain words
    (``checks.check_lines``: "not testable: N seeds" below ``analysis.MIN_SEEDS``), then timesteps
    to the target per arm with censored runs as "not reached"."""
    spec, run = manifest["spec"], first_spec(rows, root)
    seeds = int(rows["seed"].nunique())
    order = {a: (AGENT_ORDER.get(a.split("/")[0].split("+")[0], 9), a) for a in set(analysis.arm(rows))}
    arms = ", ".join(sorted(order, key=order.get))
    if kind == "tie":
        what = (f"What this collection tests: whether causal knowledge makes A2C learn faster in {spec['scenario']} "
                f"({spec['universe']}, {spec['objects']} objects): the arms {arms}, {seeds} seed{'s' * (seeds != 1)} "
                f"of {int(spec['timesteps']):,} timesteps each, paired by seed.")
        if run is not None and not run.show_features:
            what += (" The oracle is handed labels the baseline cannot see: this is not a fair test of causal "
                     "knowledge.")
        warning, lines = checks.check_lines(rows, _eval_episodes(spec))
    else:
        tables = f"Table{'s' * (len(spec['tables']) > 1)} {', '.join(spec['tables'])}"
        what = (f"What this collection tests: the paper's {tables} (causal = oracle, "
                f"non-causal = none) at the budget {spec['budget']!r}, {seeds} seed{'s' * (seeds != 1)} per scenario; "
                "our numbers beside the paper's below.")
        warning, lines = "", []
    lines = [what, *lines, *filter(None, [_reached_line(rows)])]
    return ('<section id="key-findings" class="key"><h2>Key findings</h2>'
            + paragraphs(lines[:1]) + (paragraphs([warning], cls="note") if warning else "")
            + paragraphs(lines[1:]) + "</section>")


def overview(kind: str, manifest: Mapping[str, Any], rows: pd.DataFrame, root: Path) -> str:
    """The collection in plain words: runs, time, the world and A2C settings of its runs (read
    from the first run's own spec), evaluation, and what the none agent sees."""
    spec = first_spec(rows, root)
    lines = [f"{len(rows)} of {manifest.get('expected_cells', len(rows))} A2C runs stored "
             f"({kind}); {int(rows['stopped_early'].fillna(False).astype(bool).sum())} stopped early.",
             f"Total training time {rows['seconds'].sum() / 60:.1f} min; median speed "
             f"{rows['fps'].median():,.0f} timesteps/s per run (evaluation included).", *manifest.get("notes", [])]
    if spec is not None:
        hp = spec.hyperparameters
        camera = (f"a camera of radius {spec.view_radius} (objects show before they are touched)" if spec.view_radius
                  else "no camera (objects show once bumped)")
        lines += [f"Scenario {spec.scenario!r}: {camera}; room sides "
                  + ("drawn per episode" if spec.random_sides else "fixed (B, F, G, K movable)")
                  + f"; cost of an immovable bump: {1 + spec.bump_steps} step(s)"
                  + (f" and reward -{spec.immovable_penalty:g}" if spec.immovable_penalty else "") + ".",
                  f"A2C (Stable-Baselines3, CPU): gamma {hp['gamma']:g}, n_steps {int(hp['n_steps'])}, ent_coef "
                  f"{hp['ent_coef']:g}, vf_coef {hp['vf_coef']:g}, max_grad_norm {hp['max_grad_norm']:g}, learning rate "
                  f"{hp['learning_rate']:g}, RMSprop with epsilon {hp['rms_prop_eps']:g} (the original code's optimiser; "
                  f"the paper says Adam), {spec.envs} parallel envs.",
                  f"Evaluation every {spec.eval_every:,} timesteps: one episode on each of {spec.eval_episodes} fixed "
                  "seeds, the same for every agent, actions sampled from the policy (as in the original code); MGR = "
                  f"share reaching the goal, MTT = mean episode steps / {spec.max_steps} (a failed episode counts 1), "
                  "MMI/MII = mean movable/immovable interactions. Final values are the mean of the last "
                  f"{evaluation_.FINAL_K} evaluations; timesteps to the target are the first evaluation at which "
                  f"the mean MGR of the last {evaluation_.FINAL_K} reaches MGR {scenarios.get(spec.scenario).target:g}.",
                  "The none agent sees each object's features but no belief channel, so it must learn which "
                  "objects move by RL alone." if spec.show_features else "Every agent is blind to the objects' "
                  "features (as the paper's non-causal agent, which saw one code for every object): only the "
                  "belief channel carries movability. The oracle is handed labels the baseline cannot see: this is "
                  "not a fair test of causal knowledge."]
        if spec.push_history:
            lines.append("Every agent sees the push history: which objects were pushed and moved, and which were "
                         "pushed and stuck with room to move.")
        if spec.mechanisms:
            lines.append(f"Unknown sites: every episode draws its movability rule from {', '.join(spec.mechanisms)} "
                         f"(flip noise {spec.site_flip:g} per object); the oracle sees the episode's rule, the online "
                         "agent the exact posterior over these rules from the episode's pushes so far.")
    return paragraphs(lines)


def tie_scores(rows: pd.DataFrame) -> pd.DataFrame:
    """Per arm, learner and n: runs, mean SHD, runs that reached the target, and each outcome's
    mean with its 95% interval over seeds (timesteps to the target: over the runs that reached it)."""
    table = analysis.by_group(rows)
    for col in [c for c, _ in OUTCOMES]:
        table[col] = [analysis._ci(m, lo, hi) for m, lo, hi in zip(table[col], table[col + "_low"],
                                                                   table[col + "_high"])]
        table = table.drop(columns=[col + "_low", col + "_high"])
    return table


def checks_section(rows: pd.DataFrame, spec: Mapping[str, Any], verdicts: bool = True) -> str:
    """The built-in checks (``checks.check_lines``): the no-signal warning first, then the verdicts
    in plain words (or, with ``verdicts`` False, a pointer to the key findings that hold them), the
    value tables (oracle, and online, against the best model-free arm) and the ablation."""
    if verdicts:
        warning, lines = checks.check_lines(rows, _eval_episodes(spec))
        body = (paragraphs([warning], cls="note") if warning else "") + paragraphs(lines)
    else:
        body = paragraphs(["The verdicts in words are in the key findings at the top; here their tables."])
    for arm in ("oracle", "online"):
        value = analysis.causal_value(rows, arm) if arm in set(analysis.arm(rows)) else pd.DataFrame()
        if len(value):
            body += table(value.drop(columns=["column", "diff", "low", "high"]))
    abl = analysis.ablation(rows)
    if len(abl):
        body += paragraphs([f"The trained oracle on the {_eval_episodes(spec)} evaluation episodes with its belief "
                            "replaced (true; uniform 0.5; inverted 1 - p; shuffled: each object type shows the next "
                            "type's belief); mean over seeds with 95% t intervals (one model: over its episodes). "
                            "`causalbench rl evaluate RUN --belief B` gives one run."])
        body += table(abl)
    return body


def transplant_section(rows: pd.DataFrame) -> str:
    """The law over learners x n from belief transplants (``studies.transplant``): slopes paired by
    seed and the mean outcome per learner and n."""
    slopes = analysis.slopes(rows, agent="transplant")
    slopes = slopes[slopes["x"].isin(["SHD into movability", "SHD of the learned graph"])
                    & slopes["outcome"].isin(["final MGR", "final MGR, shifted world", "MGR drop under shift"])]
    return (paragraphs(["Each trained oracle (one per seed) is evaluated, on its evaluation episodes, with the belief "
                        "a learner finds on n samples (the learned agent's discovery rows of that seed) instead of "
                        "the truth: how discovery errors reach a policy that trusts its belief, without training a "
                        "policy per belief. Slopes: per seed, the least-squares slope over that seed's learners and "
                        "n, then the mean with its 95% t interval over seeds. Not what a policy trained with a "
                        "wrong belief learns: the learned agents' rows above measure that."])
            + table(slopes.drop(columns=["slope", "low", "high"]))
            + table(transplant.summary(rows)))


def shift_section(rows: pd.DataFrame) -> str:
    """The drop under the shift per arm (and learner and n), paired within each run: final MGR in
    the training world minus in the shifted one, with 95% t intervals over seeds."""
    return (paragraphs(["Every run is evaluated in its training world and in the shifted world (the shift's "
                        "features drawn independently of the rest), on the same episode seeds; the drop is final "
                        "MGR in the first minus in the second. SHD into movability: the features that are a "
                        "parent of movability in one graph (the learned or the true) and not in the other."])
            + table(analysis.drops(rows)))


def _eval_episodes(spec: Mapping[str, Any]) -> int:
    return int(spec.get("eval_episodes") or scenarios.get(spec.get("scenario", "paper")).settings.get(
        "eval_episodes", spec_.RLSpec.eval_episodes))
