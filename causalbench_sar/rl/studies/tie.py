"""Tie discovery quality to RL outcomes (``tie``) and reproduce the paper's Tables I-III
(``reproduce_rl``): the orchestration (planning the runs and running the collection; one run and
its summary row are ``run``, the time estimate ``plan.plan_note``); the report of both is
``report.tie.write_report``.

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
"""
from __future__ import annotations

import re
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from ... import executor, learners, runs
from ...errors import InputError, expect_int
from ..agents import policy as policy_
from ..agents import spec as spec_
from ..agents.explore import ExplorationBonus
from ..world import scenarios
from ..world.vec_env import SearchAndRescueVecEnv
from . import analysis
from .plan import plan_note
from .run import RunTask, load_rows, run_task

__all__ = ["BUDGETS", "PAPER_TABLES", "RunTask", "budget_note", "load_rows", "plan_note", "reproduce_rl",
           "run_collection", "run_stored", "tie"]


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
    "small": {"timesteps": {"I": 1_000_000, "II": 1_000_000, "III": 1_000_000}, "seeds": 1, "backend": "local"},
    "medium": {"timesteps": {"I": 6_000_000, "II": 6_000_000, "III": 12_000_000}, "seeds": 2, "backend": "local"},
    "paper": {"timesteps": {"I": 8_000_000, "II": 8_000_000, "III": 200_000_000}, "seeds": 1, "backend": "dask"},
}
"""Timesteps per run, seeds per scenario and the default backend. ``paper`` is the paper's budget
(8M timesteps, Table III up to 200M, early stopping at MGR 1 ten times): about 100M timesteps plus
400M for Table III, days here, so it runs on Dask (a LocalCluster unless ``--scheduler`` names one)
and resumes run by run. ``medium`` reaches saturation in the paper's world (MGR 1 from about 4.5M
timesteps in one run of Table II's scenario) overnight on 2 cores: 28 runs, at most 192M timesteps
(early stopping cuts runs that saturate), about 3.3 hours at 8,000 timesteps/s per run. ``small`` is what a session affords: its 14 runs of 1M timesteps took 21
minutes (2 local workers, the machine shared with other jobs)."""


def run_collection(run_dir: str | Path, kind: str, spec: Mapping[str, Any], tasks: Sequence[RunTask], *,
                   backend: str = "local", jobs: int | None = None, scheduler: Any = None,
                   progress: bool | None = None, command: list[str] | None = None,
                   notes: Sequence[str] = (), announce: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Run the tasks not yet stored through the executor, committing each summary row as it
    arrives; return every stored row (``runs.load``). The spec's ``seeds`` may grow between
    invocations: more seeds add runs, stored ones are kept. ``announce`` receives the plan of
    the runs still to do (``plan_note``) before any starts."""
    store = runs.RunStore(run_dir, kind, spec, command=command, notes=notes, expected_cells=len(tasks),
                          extendable=("seeds",))

    def before(todo: Sequence[Any], done: Any) -> None:
        if announce is not None:
            announce(plan_note(todo, jobs, backend, stored=len(tasks) - len(todo),
                               rows=load_rows(run_dir) if done else None))

    run_stored(store, tasks, run_task, f"{kind} {run_dir}", "A2C runs", backend=backend, jobs=jobs,
               scheduler=scheduler, progress=progress, before=before)
    return load_rows(run_dir)


def run_stored(store: runs.RunStore, tasks: Sequence[Any], fn: Callable[[Any], dict[str, Any]], label: str,
               unit: str, *, backend: str, jobs: int | None, scheduler: Any = None, progress: bool | None = None,
               before: Callable[[Sequence[Any], Any], None] | None = None) -> int:
    """Run through the executor the ``tasks`` (each with a ``key``) whose rows ``store`` does not
    hold yet, committing each row of ``fn(task)`` as it arrives, and finish the store (closed on
    any error or interruption); ``before(todo, done)`` is called before any starts. Returns how
    many ran."""
    with store.running():  # closed on any error; a Ctrl-C is errors.Interrupted
        done = store.done()
        todo = [t for t in tasks if t.key not in done]
        if before is not None:
            before(todo, done)
        with executor.progress(label, len(tasks), len(tasks) - len(todo), unit=unit, enabled=progress) as advance:
            for _, row in executor.run_tasks(fn, todo, backend=backend, jobs=jobs, scheduler=scheduler):
                store.write([row])
                advance()
    store.finish(runs_run=len(todo))
    return len(todo)


def _options(universe: str, objects: int, agent: str, seed: int, timesteps: int, common: Mapping[str, Any],
             **extra: Any) -> dict[str, Any]:
    return {"universe": universe, "objects": objects, "agent": agent, "seed": seed, "timesteps": timesteps,
            **common, **extra}


def _check(options: Mapping[str, Any]) -> None:
    """Validate one run's options as ``train`` would (spec, learner, env), writing nothing."""
    known = set(spec_.RLSpec.__dataclass_fields__) | {"timesteps"}
    for key in options:
        if key not in known:
            raise InputError(f"options: unknown train option {key!r}; expected some of {', '.join(sorted(known))}")
    fields = {k: v for k, v in options.items() if k not in ("timesteps", "universe", "scenario")}
    spec = spec_.make_spec(options["universe"], options.get("scenario", "paper"), **fields)
    if spec.learner:
        learners.get(spec.learner, **dict(spec.learner_params))
    venv = SearchAndRescueVecEnv(1, **spec.env_options())
    if spec.explore:
        ExplorationBonus(venv, spec.explore, spec.explore_bonus)


def _samples(samples: Sequence[int]) -> list[int]:
    """Distinct discovery sizes >= 1, sorted; none at all runs only the oracle and none agents."""
    out = [expect_int("--samples", n, 1) for n in samples]
    if len(set(out)) != len(out):
        raise InputError(f"--samples: expected distinct sizes >= 1, got {list(samples)}")
    return sorted(out)


LearnerSpec = tuple[str, Mapping[str, Any]]


def tie(universe: str | None = None, learners_: Sequence[LearnerSpec] = (), *, run_dir: str | Path,
        scenario: str = "sar-sites", samples: Sequence[int] | None = None, seeds: int = 10,
        timesteps: int | None = None, objects: int = 18, online: bool | None = None, explore: Sequence[str] = (),
        baselines: Sequence[str] | None = None, options: Mapping[str, Any] | None = None, backend: str = "local",
        jobs: int | None = None, scheduler: Any = None, progress: bool | None = None, report: bool = True,
        command: list[str] | None = None, announce: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Train, for every seed in ``range(seeds)``, the oracle agent, one model-free (none) agent per
    algorithm in ``baselines`` (``policy.ALGOS``: A2C, and RecurrentPPO as A2C with an LSTM), the
    learned agent for every learner in ``learners_`` (name, parameters) and discovery size in
    ``samples``, and with ``online`` the online agent (in a fixed world refitting with the first
    learner, and one more online agent per strategy in ``explore`` with that strategy's
    exploration bonus; in a site world the exact posterior over the declared rules), into
    ``run_dir``; return one row per run (agent, algorithm, learner, n, seed, SHD and scores of the
    learned graph, the curve's summary, and for agents with a belief the belief ablation).

    ``scenario`` gives the world and A2C defaults, the universe when ``universe`` is None, and
    (``Scenario.tie``) the defaults of ``samples``, ``learners_``, ``online`` and ``baselines``;
    ``timesteps`` defaults to the scenario's ``tie_timesteps``; ``options`` more ``train``
    settings for every run (``envs``, ``eval_every``, ``bump_steps``, ...). ``announce`` receives
    the plan and its estimated wall time before anything runs. With ``report`` the report is
    written to ``run_dir/report/index.html``.
    """
    found = scenarios.get(scenario)
    universe = universe or found.universe
    learners_ = [(learners.canonical(name), params) for name, params in learners_] or [
        (name, {}) for name in found.tie.learners]
    samples = _samples(found.tie.samples if samples is None else samples)
    online = found.tie.online if online is None else online
    baselines = list(found.tie.baselines if baselines is None else baselines)
    command = list(sys.argv) if command is None else command
    expect_int("--seeds", seeds, 1)
    timesteps = expect_int("--timesteps", found.tie_timesteps if timesteps is None else timesteps, 0)
    common = {"scenario": scenario, **dict(options or {})}
    names = [name for name, _ in learners_]
    if len(set(names)) != len(names):
        raise InputError(f"--learner: each learner once, got {', '.join(names)}")
    explore = list(explore)
    if len(set(explore)) != len(explore):
        raise InputError(f"--explore: each strategy once, got {', '.join(explore)}")
    if not baselines or len(set(baselines)) != len(baselines) or not set(baselines) <= set(policy_.ALGOS):
        raise InputError(f"--baselines: expected distinct algorithms among {', '.join(policy_.ALGOS)}, "
                         f"got {', '.join(baselines) or 'none'}")
    sites = bool(spec_.make_spec(universe, scenario).mechanisms)
    spec = {"universe": universe, "scenario": scenario, "learners": [[n, dict(p)] for n, p in learners_],
            "samples": samples, "seeds": seeds, "timesteps": timesteps, "objects": objects, "online": online,
            **({"explore": explore} if explore else {}),  # absent when unused: older collections resume
            **({"baselines": baselines} if baselines != ["a2c"] else {}), **common}
    root = Path(run_dir)

    def task(agent: str, k: int, key: str, learner: LearnerSpec | None = None, n: int | None = None,
             strategy: str | None = None, algo: str = "a2c") -> RunTask:
        extra: dict[str, Any] = {}
        if learner is not None:
            extra = {"learner": learner[0], "learner_params": dict(sorted(dict(learner[1]).items()))}
        if n is not None:
            extra["discovery_samples"] = n
        if strategy is not None:
            extra["explore"] = strategy
        if algo != "a2c":
            extra["algo"] = algo
        labels = {"agent": agent, "algo": algo, "n": n, "seed": k, "objects": objects, "universe": universe,
                  "learner": learner[0] if learner else None, "explore": strategy}
        return RunTask(key, str(root / "runs" / key), labels, _options(universe, objects, agent, k, timesteps, common,
                                                                     **extra), command, ablate=agent != "none")

    tasks = []
    for k in range(seeds):
        tasks.append(task("oracle", k, f"oracle-s{k}"))
        tasks += [task("none", k, f"none-s{k}" if algo == "a2c" else f"none-{analysis.RECURRENT[algo]}-s{k}",
                       algo=algo) for algo in baselines]
        if online:
            tasks.append(task("online", k, f"online-s{k}", None if sites else learners_[0]))
        tasks += [task("online", k, f"online-{st}-s{k}", learners_[0], strategy=st) for st in explore]
        for lr in learners_:
            prefix = "learned" if len(learners_) == 1 else f"learned-{_slug(lr[0])}"
            tasks += [task("learned", k, f"{prefix}-n{n}-s{k}", lr, n) for n in samples]
    for t in {t.options["agent"] + str(t.options.get("learner")) + str(t.options.get("explore"))
              + str(t.options.get("algo")): t for t in tasks}.values():
        _check(t.options)
    rows = run_collection(root, "tie", spec, tasks, backend=backend, jobs=jobs, scheduler=scheduler, announce=announce,
                          progress=progress, command=command)
    if report:
        from ...report.tie import write_report
        write_report(root, root / "report")
    return rows


def _slug(learner: str) -> str:
    """A learner's name as a folder name: ``learners.plugins.short_name`` (a plug-in file by its
    file's name), with characters other than letters, digits and ``._+-`` as ``_``."""
    return re.sub(r"[^\w.+-]", "_", learners.plugins.short_name(learner))


def reproduce_rl(run_dir: str | Path, *, budget: str = "small", tables: Sequence[str] = ("I", "II", "III"),
                 seeds: int | None = None, timesteps: int | None = None, envs: int = 64, eval_every: int = 50_000,
                 eval_episodes: int = 32, options: Mapping[str, Any] | None = None, backend: str | None = None,
                 jobs: int | None = None, scheduler: Any = None, progress: bool | None = None, report: bool = True,
                 command: list[str] | None = None) -> pd.DataFrame:
    """The scenarios of the paper's Tables I-III (causal = oracle, non-causal = none) in the paper's
    world and A2C (scenario ``paper``) at a budget from ``BUDGETS`` (``timesteps``/``seeds``
    override it; ``backend`` defaults to the budget's), into ``run_dir``; one row per run.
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
    backend = backend or plan["backend"]
    command = list(sys.argv) if command is None else command
    seeds = expect_int("--seeds", plan["seeds"] if seeds is None else seeds, 1)
    per_table = {t: expect_int("--timesteps", plan["timesteps"][t] if timesteps is None else timesteps, 0)
                 for t in tables}
    common = {"scenario": "paper", "envs": envs, "eval_every": eval_every, "eval_episodes": eval_episodes,
              **dict(options or {})}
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
        from ...report.tie import write_report
        write_report(root, root / "report")
    return rows


def budget_note(budget: str, per_table: Mapping[str, int], seeds: int) -> str:
    """The budget in one sentence, for the manifest and the report."""
    steps = ", ".join(f"Table {t}: {n:,}" for t, n in per_table.items())
    return (f"Budget {budget!r}: timesteps per run ({steps}), {seeds} seed(s) per scenario, early stopping once "
            f"10 evaluations reach MGR 1. The paper trained 8,000,000 timesteps per run (Table III up to "
            f"200,000,000) with the same stopping rule.")
