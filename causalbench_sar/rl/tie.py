"""Tie discovery quality to RL outcomes (``tie``), reproduce the paper's Tables I-III
(``reproduce_rl``), and report both (``write_report``).

``tie``: for each discovery sample size n and seed k, the ``learned`` agent's belief comes from
a graph learned on n observational rows (its SHD against the truth is recorded), and A2C is
trained with it; the ``oracle`` (true mechanism) and ``none`` (no belief channel) agents are
trained with the same seeds as the bounds. ``reproduce_rl``: the paper's scenarios, causal
agent = ``oracle``, non-causal = ``none``, at a stated budget. Both hand their independent A2C
runs to ``executor.run_tasks`` (local processes by default, or Dask), store each run in its own
directory under ``runs/`` (curve, model, manifest; see ``train``), and one summary row per run
in the collection's store, committed as each run finishes, so an interrupted collection resumes
where it stopped. Seed k gives every agent the same A2C seed and training episodes (common
random numbers), so agent differences are not episode luck.

The report plots final MGR, timesteps to MGR >= 0.9 and final MII against the learned graph's
SHD and against n (mean over seeds, error bars one standard deviation), shows the paper's
Tables I-III layout (Agent, No. of objects, MGR, MTT, MMI, MII; the last evaluation, mean over
seeds) with the paper's numbers beside ours for a reproduction, learning curves, and a PNG strip
of one episode.
"""
from __future__ import annotations

import contextlib
import json
import math
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from .. import executor, learners, report, runs
from ..errors import InputError
from . import train as train_
from .vec_env import SearchAndRescueVecEnv

TARGET_MGR = 0.9
OUTCOMES = (("final_mgr", "final MGR (higher is better)"),
            (f"timesteps_to_{TARGET_MGR:g}", f"timesteps to MGR >= {TARGET_MGR:g} (lower is better)"),
            ("final_mii", "final MII (lower is better)"))
LABELS = {"oracle": "Causal (oracle)", "none": "Non-causal (none)", "learned": "Learned", "online": "Online"}

PAPER_TABLES: dict[str, dict[str, Any]] = {
    "I": {"title": "Table I. 2 variables causally connected", "universe": "paper-2var-connected",
          "random_room": False, "rows": {
              ("oracle", 6): (0.98, 0.52, 4.44, 8.70), ("none", 6): (0.93, 0.31, 3.27, 5.87),
              ("oracle", 12): (1.00, 0.29, 2.74, 7.72), ("none", 12): (0.95, 0.29, 3.43, 8.31),
              ("oracle", 18): (1.00, 0.20, 2.97, 6.55), ("none", 18): (0.93, 0.28, 3.08, 10.24)}},
    "II": {"title": "Table II. 3 variables partially connected", "universe": "paper-3var-one-parent",
           "random_room": False, "rows": {
               ("oracle", 6): (1.00, 0.38, 3.42, 5.50), ("none", 6): (0.94, 0.29, 3.48, 5.53),
               ("oracle", 12): (1.00, 0.21, 3.53, 7.77), ("none", 12): (0.99, 0.29, 2.97, 8.74),
               ("oracle", 18): (0.98, 0.29, 2.92, 8.50), ("none", 18): (0.76, 0.58, 2.61, 19.41)}},
    "III": {"title": "Table III. 3 variables causally connected, random room position",
            "universe": "paper-3var-two-parents", "random_room": True, "rows": {
                ("oracle", 18): (0.90, 0.73, 4.16, 49.67), ("none", 18): (0.72, 0.68, 10.69, 51.91)}},
}
"""The paper's Tables I-III (Section IV.E): (agent, objects) -> (MGR, MTT, MMI, MII). Causal is our
oracle agent, non-causal our none agent. The paper's MTT is "mean time taken to reach the goal"
(its code logs wall-clock seconds per episode); ours is episode steps / 800."""

BUDGETS: dict[str, dict[str, Any]] = {
    "small": {"timesteps": {"I": 1_000_000, "II": 1_000_000, "III": 1_000_000}, "seeds": 1},
    "paper": {"timesteps": {"I": 8_000_000, "II": 8_000_000, "III": 200_000_000}, "seeds": 1},
}
"""Timesteps per run and seeds per scenario. ``paper`` is the paper's budget (8M timesteps, Table III
up to 200M, early stopping at MGR 1 ten times): about 100M timesteps plus 400M for Table III, days
here. ``small`` is what this 2-core machine affords: its 14 runs of 1M timesteps took 21 minutes
(2 local workers, the machine shared with other jobs)."""

SUMMARY_COLUMNS = ["final_mgr", "final_mtt", "final_mmi", "final_mii", "best_mgr",
                   f"timesteps_to_{TARGET_MGR:g}", "timesteps", "stopped_early", "seconds", "fps"]


@dataclass(frozen=True)
class RunTask:
    """One A2C run of a collection: its key (the store's cell), labels, ``train`` arguments, and
    the collection's command line (for the run's manifest)."""

    key: str
    run_dir: str
    labels: dict[str, Any]
    options: dict[str, Any] = field(default_factory=dict)
    command: list[str] | None = None


def run_task(task: RunTask) -> dict[str, Any]:
    """Train one run (resuming it if its directory holds a checkpoint) and return its summary row:
    the labels, ``summarise_curve`` of its curve, and for a learned agent the discovered graph's
    scores (``shd``, ``shd_skeleton``, ``precision``, ``recall``) and parents."""
    result = train_.train(run_dir=task.run_dir, progress=False, command=task.command, **task.options)
    row: dict[str, Any] = {"cell": task.key, **task.labels, "run": Path(task.run_dir).name,
                           **{k: result.summary[k] for k in SUMMARY_COLUMNS}}
    found = result.details.get("discovery")
    if found:
        row.update({k: found["scores"][k] for k in ("shd", "shd_skeleton", "precision", "recall")})
        row["parents"] = ",".join(result.details["belief"]["parents"])
    elif task.labels["agent"] == "oracle":
        row.update(shd=0.0, shd_skeleton=0.0, precision=1.0, recall=1.0)
    return {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}


@contextlib.contextmanager
def _progress(enabled: bool | None, total: int, done: int) -> Iterator[Callable[[], None]]:
    """A rich bar over runs on a terminal (stderr), else a no-op."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        yield lambda: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("A2C runs"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=Console(stderr=True)) as bar:
        job = bar.add_task("runs", total=total, completed=done)
        yield lambda: bar.advance(job, 1)


def run_collection(run_dir: str | Path, kind: str, spec: Mapping[str, Any], tasks: Sequence[RunTask], *,
                   backend: str = "local", jobs: int | None = None, scheduler: Any = None,
                   progress: bool | None = None, command: list[str] | None = None,
                   notes: Sequence[str] = ()) -> pd.DataFrame:
    """Run the tasks not yet stored through the executor, committing each summary row as it
    arrives; return every stored row (``runs.load``)."""
    store = runs.RunStore(run_dir, kind, spec, command=command, notes=notes, expected_cells=len(tasks))
    try:
        done = store.done()
        todo = [t for t in tasks if t.key not in done]
        with _progress(progress, len(tasks), len(tasks) - len(todo)) as advance:
            for _, row in executor.run_tasks(run_task, todo, backend=backend, jobs=jobs, scheduler=scheduler):
                store.write([row])
                advance()
    except BaseException:
        store.close()
        raise
    store.finish(runs_run=len(todo))
    return load_rows(run_dir)


def load_rows(run_dir: str | Path) -> pd.DataFrame:
    """The summary rows of a collection, with numeric columns numeric (NULL as NaN) and the run
    store's sweep columns that a collection leaves empty dropped."""
    rows = runs.load(run_dir)
    unused = [c for c in runs.BASE_COLUMNS if c not in ("cell", "universe", "learner", "n", "seed", "seconds")]
    rows = rows.drop(columns=[c for c in unused if c in rows and rows[c].isna().all()])
    for col in [*SUMMARY_COLUMNS, "n", "shd", "shd_skeleton", "precision", "recall"]:
        if col in rows.columns and col != "stopped_early":
            rows[col] = pd.to_numeric(rows[col], errors="coerce")
    return rows


def _options(universe: str, objects: int, agent: str, seed: int, timesteps: int, common: Mapping[str, Any],
             **extra: Any) -> dict[str, Any]:
    return {"universe": universe, "objects": objects, "agent": agent, "seed": seed, "timesteps": timesteps,
            **common, **extra}


def _check(options: Mapping[str, Any]) -> None:
    """Validate one run's options as ``train`` would (spec, learner, env), writing nothing."""
    known = set(train_.RLSpec.__dataclass_fields__) | {"timesteps"}
    for key in options:
        if key not in known:
            raise InputError(f"options: unknown train option {key!r}; expected some of {', '.join(sorted(known))}")
    fields = {k: v for k, v in options.items() if k not in ("timesteps", "universe", "scenario")}
    spec = train_.make_spec(options["universe"], options.get("scenario", "paper"), **fields)
    if spec.learner:
        learners.get(spec.learner, **dict(spec.learner_params))
    SearchAndRescueVecEnv(1, **spec.env_options())


def _samples(samples: Sequence[int]) -> list[int]:
    out = [train_._int("--samples", n, 1) for n in samples]
    if not out or len(set(out)) != len(out):
        raise InputError(f"--samples: expected distinct sizes >= 1, got {list(samples)}")
    return sorted(out)


def tie(universe: str, learner: str, *, run_dir: str | Path, samples: Sequence[int] = (1, 2, 4, 8, 16),
        seeds: int = 3, timesteps: int = 500_000, objects: int = 18, learner_params: Mapping[str, Any] | None = None,
        random_room: bool = False, envs: int = 64, eval_every: int = 50_000, eval_episodes: int = 32,
        options: Mapping[str, Any] | None = None, backend: str = "local", jobs: int | None = None,
        scheduler: Any = None, progress: bool | None = None, report: bool = True,
        command: list[str] | None = None) -> pd.DataFrame:
    """Train the learned agent for every discovery size in ``samples`` and seed in
    ``range(seeds)``, and the oracle and none agents for every seed, into ``run_dir``; return one
    row per run (agent, n, seed, SHD and scores of the learned graph, summary of the curve).

    ``options``: more ``train`` arguments for every run (``max_steps``, ``immovable_penalty``,
    ``hidden``, ``stop_after``, ...). With ``report`` the report is written to
    ``run_dir/report/index.html``.
    """
    samples = _samples(samples)
    command = list(sys.argv) if command is None else command
    train_._int("--seeds", seeds, 1)
    train_._int("--timesteps", timesteps, 0)
    params = dict(sorted(dict(learner_params or {}).items()))
    common = {"random_room": random_room, "envs": envs, "eval_every": eval_every, "eval_episodes": eval_episodes,
              **dict(options or {})}
    spec = {"universe": universe, "learner": learner, "learner_params": params, "samples": samples,
            "seeds": seeds, "timesteps": timesteps, "objects": objects, **common}
    _check(_options(universe, objects, "learned", 0, timesteps, common, learner=learner, learner_params=params,
                    discovery_samples=samples[0]))
    root = Path(run_dir)
    tasks = []
    for k in range(seeds):
        for agent in ("oracle", "none"):
            key = f"{agent}-s{k}"
            tasks.append(RunTask(key, str(root / "runs" / key), {"agent": agent, "n": None, "seed": k,
                                                                 "objects": objects, "universe": universe},
                                 _options(universe, objects, agent, k, timesteps, common), command))
        for n in samples:
            key = f"learned-n{n}-s{k}"
            tasks.append(RunTask(key, str(root / "runs" / key),
                                 {"agent": "learned", "n": n, "seed": k, "objects": objects, "universe": universe,
                                  "learner": learner},
                                 _options(universe, objects, "learned", k, timesteps, common, learner=learner,
                                          learner_params=params, discovery_samples=n), command))
    rows = run_collection(root, "tie", spec, tasks, backend=backend, jobs=jobs, scheduler=scheduler,
                          progress=progress, command=command)
    if report:
        write_report(root, root / "report")
    return rows


def reproduce_rl(run_dir: str | Path, *, budget: str = "small", tables: Sequence[str] = ("I", "II", "III"),
                 seeds: int | None = None, timesteps: int | None = None, envs: int = 64, eval_every: int = 50_000,
                 eval_episodes: int = 32, options: Mapping[str, Any] | None = None, backend: str = "local",
                 jobs: int | None = None, scheduler: Any = None, progress: bool | None = None, report: bool = True,
                 command: list[str] | None = None) -> pd.DataFrame:
    """The scenarios of the paper's Tables I-III (causal = oracle, non-causal = none) at a budget
    from ``BUDGETS`` (``timesteps``/``seeds`` override it), into ``run_dir``; one row per run.
    ``options``: more ``train`` arguments for every run, as in ``tie``.

    With ``report`` the report (our numbers beside the paper's) is written to
    ``run_dir/report/index.html``.
    """
    if budget not in BUDGETS:
        raise InputError(f"--budget: expected one of {', '.join(BUDGETS)}, got {budget!r}")
    unknown = [t for t in tables if t not in PAPER_TABLES]
    if unknown or not tables:
        raise InputError(f"--tables: expected some of {', '.join(PAPER_TABLES)}, got {list(tables)}")
    plan = BUDGETS[budget]
    command = list(sys.argv) if command is None else command
    seeds = train_._int("--seeds", plan["seeds"] if seeds is None else seeds, 1)
    per_table = {t: train_._int("--timesteps", plan["timesteps"][t] if timesteps is None else timesteps, 0)
                 for t in tables}
    common = {"envs": envs, "eval_every": eval_every, "eval_episodes": eval_episodes, **dict(options or {})}
    _check(_options(PAPER_TABLES[tables[0]]["universe"], 18, "oracle", 0, 0, common))
    spec = {"budget": budget, "tables": list(tables), "seeds": seeds, "timesteps": per_table, **common}
    root = Path(run_dir)
    tasks = []
    for t in tables:
        paper = PAPER_TABLES[t]
        for (agent, objects) in paper["rows"]:
            for k in range(seeds):
                key = f"table{t}-{agent}-o{objects}-s{k}"
                tasks.append(RunTask(key, str(root / "runs" / key),
                                     {"table": t, "agent": agent, "n": None, "seed": k, "objects": objects,
                                      "universe": paper["universe"]},
                                     _options(paper["universe"], objects, agent, k, per_table[t],
                                              {**common, "random_room": paper["random_room"]}), command))
    note = budget_note(budget, per_table, seeds)
    rows = run_collection(root, "reproduce-rl", spec, tasks, backend=backend, jobs=jobs, scheduler=scheduler,
                          progress=progress, command=command, notes=[note])
    if report:
        write_report(root, root / "report")
    return rows


def budget_note(budget: str, per_table: Mapping[str, int], seeds: int) -> str:
    """The budget in one sentence, for the manifest and the report."""
    steps = ", ".join(f"Table {t}: {n:,}" for t, n in per_table.items())
    return (f"Budget {budget!r}: timesteps per run ({steps}), {seeds} seed(s) per scenario, early stopping once "
            f"10 evaluations reach MGR 1. The paper trained 8,000,000 timesteps per run (Table III up to "
            f"200,000,000) with the same stopping rule.")


# -- the report ------------------------------------------------------------------------------------

def _fig(fig: Figure, out_dir: Path, name: str, alt: str, caption: str) -> str:
    _, uri = report.figure(fig, out_dir / f"{name}.png")
    return report.img(uri, alt, caption)


def _curves(rows: pd.DataFrame, root: Path) -> pd.DataFrame:
    parts = []
    for _, r in rows.iterrows():
        path = root / "runs" / r["run"]
        if (path / runs.RESULTS).exists():
            c = train_.load_curve(path)[["timesteps", "mgr", "mtt", "mmi", "mii"]]
            parts.append(c.assign(cell=r["cell"], agent=r["agent"], n=r["n"], seed=r["seed"], objects=r["objects"],
                                  table=r.get("table")))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def _label(row: Mapping[str, Any]) -> str:
    if row["agent"] == "learned":
        return f"Learned (n={int(row['n'])})"
    return LABELS[row["agent"]]


def _with_budget(rows: pd.DataFrame) -> pd.DataFrame:
    """Runs that never reached MGR >= 0.9 count as their timesteps run (censored at the budget)."""
    col = f"timesteps_to_{TARGET_MGR:g}"
    return rows.assign(**{col: rows[col].fillna(rows["timesteps"].astype(float))})


def _bounds(ax: Any, rows: pd.DataFrame, metric: str) -> None:
    for agent, colour in (("oracle", "tab:green"), ("none", "tab:red")):
        vals = rows.loc[rows["agent"] == agent, metric].astype(float)
        if len(vals):
            m, s = vals.mean(), vals.std(ddof=0)
            ax.axhline(m, color=colour, ls="--", lw=1.4, label=LABELS[agent])
            ax.axhspan(m - s, m + s, color=colour, alpha=0.12, lw=0)


def outcome_figure(rows: pd.DataFrame, x: str, xlabel: str) -> Figure:
    """Final MGR, timesteps to MGR >= 0.9 and final MII of the learned runs against ``x`` (SHD or
    n): each run a dot, mean over seeds with one-standard-deviation error bars; the oracle and
    none agents as dashed lines with their standard-deviation bands."""
    data = _with_budget(rows)
    learned = data[data["agent"] == "learned"].dropna(subset=[x])
    with sns.axes_style(report.STYLE):
        fig = Figure(figsize=(4.6 * len(OUTCOMES), 3.5))
        axes = fig.subplots(1, len(OUTCOMES), squeeze=False)[0]
        for ax, (metric, title) in zip(axes, OUTCOMES):
            _bounds(ax, data, metric)
            if len(learned):
                ax.scatter(learned[x], learned[metric], s=14, color="tab:blue", alpha=0.45, lw=0)
                g = learned.groupby(x)[metric].agg(["mean", "std"]).reset_index()
                ax.errorbar(g[x], g["mean"], yerr=g["std"].fillna(0), color="tab:blue", marker="o", ms=4,
                            capsize=3, label="Learned (mean ± sd over seeds)")
            ax.set_xlabel(xlabel)
            ax.set_title(title, fontsize=10)
            if x == "n":
                ax.set_xscale("log", base=2)
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=3, frameon=False, bbox_to_anchor=(0.5, -0.02))
        fig.tight_layout(rect=(0, 0.1, 1, 1))
    return fig


def curves_figure(curves: pd.DataFrame, panels: Sequence[tuple[str, pd.DataFrame]]) -> Figure:
    """Evaluation MGR against timesteps, one panel per group, one line per agent (mean over seeds)."""
    with sns.axes_style(report.STYLE):
        fig = Figure(figsize=(4.6 * len(panels), 3.4))
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        for ax, (title, part) in zip(axes, panels):
            for label, g in part.groupby("label", sort=True):
                mean = g.groupby("timesteps")["mgr"].mean()
                ax.plot(mean.index, mean.values, lw=1.5, label=label)
            ax.set_xlabel("timesteps")
            ax.set_ylabel("evaluation MGR")
            ax.set_ylim(-0.02, 1.02)
            ax.set_title(title, fontsize=10)
            ax.legend(fontsize=7, frameon=False)
        fig.tight_layout()
    return fig


AGENT_ORDER = {"oracle": 0, "learned": 1, "online": 2, "none": 3}


def layout_table(rows: pd.DataFrame, paper: Mapping[tuple[str, int], tuple[float, ...]] | None = None) -> pd.DataFrame:
    """The paper's Tables I-III layout: Agent, No. of objects, MGR, MTT, MMI, MII (last evaluation,
    mean ± sd over seeds), with the paper's value after each of ours when ``paper`` is given.
    Rows by objects, then oracle, learned (by n), online, none."""
    key = rows.assign(order=rows["agent"].map(AGENT_ORDER), n_=rows["n"].fillna(-1))
    out = []
    for (objects, _, n, agent), g in key.groupby(["objects", "order", "n_", "agent"], sort=True):
        rec: dict[str, Any] = {"Agent": _label(g.iloc[0]), "No. of objects": int(objects), "seeds": len(g)}
        ref = paper.get((agent, int(objects))) if paper else None
        for i, (metric, name) in enumerate((("final_mgr", "MGR"), ("final_mtt", "MTT"), ("final_mmi", "MMI"),
                                            ("final_mii", "MII"))):
            vals = g[metric].astype(float)
            rec[name] = f"{vals.mean():.2f}" + (f" ± {vals.std(ddof=0):.2f}" if len(vals) > 1 else "")
            if paper is not None:
                rec[f"{name} (paper)"] = "–" if ref is None else f"{ref[i]:.2f}"
        out.append(rec)
    return pd.DataFrame(out)


def episode_strip(run_dir: str | Path, out: str | Path, frames: int = 20, seed: int = train_.EVAL_SEED0) -> Path:
    """A PNG strip of one episode played by the trained model of an RL run directory: the
    policy's sampled actions (numpy stream ``seed``), ``frames`` frames evenly spaced in time."""
    from .env import SearchAndRescueEnv, save_strip_png

    run_dir = Path(run_dir)
    manifest = runs.read_manifest(run_dir)
    spec = train_.RLSpec.from_dict(manifest["spec"])
    belief, _ = train_.build_belief(spec)
    env = SearchAndRescueEnv(render_mode="rgb_array", belief=belief, **spec.env_options())
    model = train_.A2C.load(run_dir / train_.MODEL, device="cpu")
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    shots = [env.render()]
    done = False
    while not done:
        probs = train_.action_probs(model.policy, obs)[0]
        action = min(int((probs.cumsum() < rng.random()).sum()), len(probs) - 1)
        obs, _, term, trunc, _ = env.step(action)
        shots.append(env.render())
        done = term or trunc
    pick = np.unique(np.linspace(0, len(shots) - 1, min(frames, len(shots))).astype(int))
    return save_strip_png([shots[i] for i in pick], out, columns=10)


def _strip_section(rows: pd.DataFrame, root: Path, out: Path) -> str:
    pick = rows[rows["agent"] == "oracle"]
    if pick.empty:
        pick = rows
    for _, r in pick.iterrows():
        path = root / "runs" / r["run"]
        if (path / train_.MODEL).exists():
            png = episode_strip(path, out / "episode.png")
            return report.img(report.png_uri(png), "frames of one episode",
                              f"One evaluation episode (seed {train_.EVAL_SEED0}) of run {r['run']}, frames evenly "
                              "spaced in time: red movable, blue immovable objects, yellow robot, green goal; "
                              "cells the robot has not revealed are darker.")
    return "<p>No trained model found.</p>"


def _overview(kind: str, manifest: Mapping[str, Any], rows: pd.DataFrame) -> str:
    spec = manifest.get("spec", {})
    lines = [f"{len(rows)} of {manifest.get('expected_cells', len(rows))} A2C runs stored "
             f"({kind}); {int(rows['stopped_early'].fillna(False).astype(bool).sum())} stopped early.",
             f"Total training time {rows['seconds'].sum() / 60:.1f} min; median speed "
             f"{rows['fps'].median():,.0f} timesteps/s per run (evaluation included).",
             "A2C (Stable-Baselines3, CPU): gamma 0.995, n_steps 100, ent_coef 0.002, vf_coef 0.5, max_grad_norm 1, "
             "learning rate 3e-4, RMSprop with epsilon 1e-7 (the original code's optimiser; the paper says Adam), "
             f"{spec.get('envs', '?')} parallel envs.",
             f"Evaluation every {spec.get('eval_every', 0):,} timesteps: one episode on each of "
             f"{spec.get('eval_episodes', '?')} fixed seeds, actions sampled from the policy (as in the original "
             "code); MGR = share reaching the goal, MTT = mean episode steps / 800 (a failed episode counts 1), "
             "MMI/MII = mean movable/immovable interactions. The table values are the last evaluation.",
             "The none agent sees each object's features but no belief channel; the paper's non-causal agent saw "
             "one code for every object.", *manifest.get("notes", [])]
    return report.paragraphs(lines)


def write_report(run_dir: str | Path, out_dir: str | Path) -> Path:
    """Write ``out_dir/index.html`` (and its PNGs) for a ``tie`` or ``reproduce_rl`` collection."""
    root, out = Path(run_dir), Path(out_dir)
    manifest = runs.read_manifest(root)
    kind = manifest.get("kind")
    if kind not in ("tie", "reproduce-rl"):
        raise InputError(f"{run_dir}: not a tie or reproduce-rl collection (kind {kind!r})")
    rows = load_rows(root)
    out.mkdir(parents=True, exist_ok=True)
    curves = _curves(rows, root)
    if len(curves):
        curves["label"] = [_label(r) for _, r in curves.iterrows()]
    sections: list[tuple[str, str]] = [("Run", _overview(kind, manifest, rows))]
    if kind == "tie":
        spec = manifest["spec"]
        sections.append(("RL outcome against discovery quality", "".join([
            _fig(outcome_figure(rows, "shd", "SHD of the learned graph"), out, "outcome-vs-shd",
                        "RL outcomes against SHD", "Each dot is one learned-agent run; error bars one standard "
                        "deviation over the runs with that SHD. Dashed: oracle and none agents (bands one sd over "
                        "seeds). Runs that never reached MGR 0.9 count as their training budget."),
            _fig(outcome_figure(rows, "n", "discovery samples n"), out, "outcome-vs-n",
                        "RL outcomes against discovery samples", "Mean over seeds with one-standard-deviation "
                        "error bars; dashed lines and bands as above."),
            report.table(_tie_scores(rows))])))
        sections.append((f"Tables I–III layout ({spec['universe']}, {spec['objects']} objects)",
                         report.table(layout_table(rows))))
        if len(curves):
            sections.append(("Learning curves", _fig(curves_figure(curves, [("all agents", curves)]), out,
                                                             "curves", "MGR against timesteps",
                                                             "Evaluation MGR, mean over seeds.")))
    else:
        for t in manifest["spec"]["tables"]:
            part = rows[rows["table"] == t]
            paper = PAPER_TABLES[t]
            body = report.table(layout_table(part, paper["rows"]))
            if len(curves):
                c = curves[curves["table"] == t]
                panels = [(f"{o} objects", c[c["objects"] == o]) for o in sorted(c["objects"].unique())]
                body += _fig(curves_figure(c, panels), out, f"curves-table-{t}", f"Table {t} learning curves",
                                    "Evaluation MGR against timesteps, causal (oracle) and non-causal (none).")
            sections.append((paper["title"] + " — ours beside the paper", body))
    sections.append(("An episode", _strip_section(rows, root, out)))
    meta = pd.DataFrame([(k, v if isinstance(v, str) else json.dumps(v, default=str)) for k, v in manifest.items()],
                        columns=["field", "value"])
    sections.append(("Run metadata", report.table(meta)))
    index = out / "index.html"
    title = "causalbench RL: " + ("discovery quality vs RL outcome" if kind == "tie" else "Tables I–III")
    index.write_text(report.page(title, sections), encoding="utf-8")
    return index


def _tie_scores(rows: pd.DataFrame) -> pd.DataFrame:
    """Per agent and n: runs, mean SHD of the learned graph, and mean outcomes."""
    data = _with_budget(rows)
    cols = ["shd", "final_mgr", f"timesteps_to_{TARGET_MGR:g}", "final_mii"]
    g = data.groupby(["agent", data["n"].fillna(-1)], sort=False)
    table = g[cols].mean().reset_index()
    table.insert(2, "runs", g.size().values)
    table["n"] = [math.nan if v < 0 else v for v in table["n"]]
    hit = rows[f"timesteps_to_{TARGET_MGR:g}"].notna().groupby([rows["agent"], rows["n"].fillna(-1)], sort=False)
    table[f"reached {TARGET_MGR:g}"] = hit.sum().astype(int).values
    return table
