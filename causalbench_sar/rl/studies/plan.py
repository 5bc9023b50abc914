"""Honest time estimates for a collection of RL runs: the plan measures its rate here and now.

The cost of a run is CPU time, which the machine's load does not change: training timesteps
over a training rate (timesteps per CPU second), plus its evaluations (two a checkpoint under a
shift) and, for an agent with a belief, its ablation (one evaluation per belief of
``ablation.BELIEFS``). The rates come from the collection's own stored runs of the same scenario,
algorithm and agent (their ``cpu_seconds``: training with evaluation, and
``ablation_cpu_seconds``), else from a short calibration run made now (``calibrate``:
``CALIBRATION`` timesteps of training and one evaluation of the untrained policy on the run's own
episodes). A run's policy learns, so its evaluations cost less than the untrained one's; the
ratios ``RUN_OVERHEAD``, ``TRAINED_EVALUATION`` and ``ABLATION_EVALUATION`` turn the calibration
into a run's cost, and ``tests/benchmarks/rl_plan_costs.py`` measures them. Wall time is CPU time
over the share of a core a worker gets, measured during calibration as CPU seconds over wall
seconds (it folds in the load beside us and our niceness), over the workers in parallel (at most
the runs to do); the plan prints the load (1-minute average, ``os.getloadavg``) it was measured
at.
"""
from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from stable_baselines3.common.logger import Logger

from ... import executor, runs
from ...errors import InputError

from ..agents import evaluation as evaluation_
from ..agents import policy as policy_
from ..agents import spec as spec_
from ..agents import train as train_
from ..world.vec_env import SearchAndRescueVecEnv
from . import ablation as ablation_
from .run import RunTask

CALIBRATION = 8192
RUN_OVERHEAD = 1.13
"""A run's CPU outside its evaluations (checkpoints, the store, the online mind's refits) over
its timesteps at the calibrated training rate. Measured by ``tests/benchmarks/rl_plan_costs.py``
(a 1-seed default ``tie``, twice on 2026-12-24 at load 0.5 to 1): 1.03 and 1.14 (oracle), 1.08
and 1.24 (none), 1.12 and 1.27 (online); the median of the six."""
TRAINED_EVALUATION = 0.5
"""A run's mean evaluation CPU over the untrained policy's on the same episodes: the policy is
asked only about running episodes, and a trained one ends them early. In those measurements
0.44 and 0.45 (oracle), 0.59 and 0.52 (none), 0.49 and 0.54 (online), against 2.7 to 4.2 CPU s
for the untrained policy on 256 episodes; the median."""
ABLATION_EVALUATION = 0.3
"""The trained policy's evaluation CPU in the ablation over the untrained one's: 0.27 and 0.37
(oracle), 0.29 and 0.24 (online) in those measurements; the median, rounded."""


@dataclass(frozen=True)
class Rate:
    """What a run of one kind costs: training timesteps per CPU second with its evaluations
    (``per_run``: True when that rate already includes them, as stored rates do), CPU seconds
    per evaluation and per ablation, the CPU share of a core a worker gets, and where the
    numbers come from."""

    timesteps_per_cpu: float
    evaluation_cpu: float
    ablation_cpu: float
    share: float
    source: str
    per_run: bool = False


def kind(options: Mapping[str, Any]) -> tuple[str, str, str]:
    """What sets a run's cost: its scenario, algorithm and agent."""
    return (str(options.get("scenario", "paper")), str(options.get("algo", "a2c")), str(options["agent"]))


def _spec(options: Mapping[str, Any]) -> spec_.RLSpec:
    fields = {k: v for k, v in options.items() if k not in ("timesteps", "universe", "scenario")}
    return spec_.make_spec(options["universe"], options.get("scenario", "paper"), **fields)


def calibrate(options: Mapping[str, Any]) -> Rate:
    """Measure the rate of a run with ``options`` here and now: time ``CALIBRATION`` timesteps of
    training after a warm-up and one evaluation of the untrained policy on the run's episodes, in
    CPU and wall seconds, and scale them to a run by ``RUN_OVERHEAD``, ``TRAINED_EVALUATION``
    and ``ABLATION_EVALUATION``."""
    spec = _spec(options)
    belief, _ = train_.build_belief(spec) if spec.agent != "learned" else (None, {})
    venv = SearchAndRescueVecEnv(spec.envs, belief=belief, **spec.env_options())
    model = policy_.make_model(spec, venv, 0)
    with train_.torch_threads(1):
        model.set_logger(Logger(folder=None, output_formats=[]))
        model.learn(256)
        wall, cpu = time.perf_counter(), time.process_time()
        model.learn(CALIBRATION, reset_num_timesteps=False)
        train_cpu = time.process_time() - cpu
        batch = SearchAndRescueVecEnv(spec.eval_episodes, belief=belief, **spec.env_options()).batch
        cpu_e = time.process_time()
        evaluation_.evaluate(model, batch, [evaluation_.EVAL_SEED0 + i for i in range(spec.eval_episodes)])
        eval_cpu = time.process_time() - cpu_e
        share = (time.process_time() - cpu) / max(time.perf_counter() - wall, 1e-9)
    return scaled(spec, CALIBRATION / max(train_cpu, 1e-9), eval_cpu, min(share, 1.0))


def scaled(spec: spec_.RLSpec, timesteps_per_cpu: float, untrained_cpu: float, share: float) -> Rate:
    """A run's rate from a calibration: the pure training rate over ``RUN_OVERHEAD``; an
    evaluation costs ``TRAINED_EVALUATION`` times the untrained policy's ``untrained_cpu`` (twice
    under a shift: the shifted world is evaluated too); the ablation ``ABLATION_EVALUATION`` times
    it for each belief of ``ablation.BELIEFS``, for an agent with a belief."""
    per_eval = untrained_cpu * TRAINED_EVALUATION * (2 if spec.shift else 1)
    ablation_cpu = untrained_cpu * ABLATION_EVALUATION * len(ablation_.BELIEFS) if spec.agent != "none" else 0.0
    return Rate(timesteps_per_cpu / RUN_OVERHEAD, per_eval, ablation_cpu, share, "calibrated")


def stored_rate(rows: pd.DataFrame, options: Mapping[str, Any], share: float) -> Rate | None:
    """The median rate of the collection's stored runs (one scenario) of the same algorithm and
    agent, None without any that recorded their CPU seconds."""
    if rows.empty or "cpu_seconds" not in rows:
        return None
    _, algo, agent = kind(options)
    algos = rows["algo"].fillna("a2c") if "algo" in rows else pd.Series("a2c", index=rows.index)
    same = rows[(rows["agent"] == agent) & (algos == algo) & rows["cpu_seconds"].notna() & (rows["timesteps"] > 0)]
    if same.empty:
        return None
    ablation = float(same["ablation_cpu_seconds"].median()) if "ablation_cpu_seconds" in same else 0.0
    rate = float((same["timesteps"] / same["cpu_seconds"]).median())
    return Rate(rate, 0.0, ablation if math.isfinite(ablation) else 0.0, share, f"stored ({len(same)} runs)", True)


def estimate(todo: Sequence[tuple[Mapping[str, Any], int]], rows: pd.DataFrame, workers: int) -> tuple[float, str]:
    """Wall seconds to run ``todo`` (each a run's options and the timesteps it already holds) on
    ``workers`` workers, and one sentence on how it was measured (rates, share, load)."""
    if not todo:
        return 0.0, "nothing to run"
    load = os.getloadavg()[0]
    rates: dict[tuple[str, str, str], Rate] = {}
    share = math.nan
    for options, _ in todo:
        key = kind(options)
        if key in rates:
            continue
        stored = stored_rate(rows, options, share)
        if stored is None or not math.isfinite(share):
            measured = calibrate(options)
            share = measured.share if not math.isfinite(share) else share
            stored = stored_rate(rows, options, share)
        rates[key] = stored if stored is not None else measured
    cpu = 0.0
    for options, done in todo:
        r = rates[kind(options)]
        left = max(0, int(options["timesteps"]) - done)
        spec = _spec(options)
        evals = 0 if r.per_run else left // spec.eval_every + 1 + (done == 0)
        cpu += left / r.timesteps_per_cpu + evals * r.evaluation_cpu + r.ablation_cpu
    wall = cpu / max(share, 1e-3) / max(1, min(workers, len(todo)))
    how = "; ".join(f"{'/'.join(k)}: {r.timesteps_per_cpu:,.0f} timesteps per CPU s, {r.source}"
                    for k, r in rates.items())
    return wall, (f"{cpu / 60:.0f} CPU min at a measured share of {share:.2f} of a core per worker, load "
                  f"{load:.1f} (1-min average) when measured; {how}")


def plan_note(tasks: Sequence[RunTask], jobs: int | None, backend: str, stored: int = 0,
              rows: pd.DataFrame | None = None) -> str:
    """The plan in one line with its estimated wall time (``plan.estimate``: the CPU cost of the
    timesteps still to train, their evaluations and ablations, at rates measured here now or
    stored by the collection's earlier runs ``rows``, over the measured share of a core and the
    parallel workers; a run folder with a checkpoint resumes from its last evaluation), the load
    it assumed, and how many runs are already stored (skipped)."""
    workers = 1 if backend == "serial" else jobs or executor.default_jobs()
    done = [_trained(t) for t in tasks]
    left = [max(0, t.options["timesteps"] - d) for t, d in zip(tasks, done)]
    wall, how = estimate([(t.options, d) for t, d in zip(tasks, done)],
                              pd.DataFrame() if rows is None else rows, workers)
    where = {"serial": "worker (serial)", "dask": "Dask worker(s)"}.get(backend, "local worker(s)")
    resumed = sum(d > 0 for d in done)
    return (f"{len(tasks)} RL runs to do" + (f" ({resumed} resumed from a checkpoint)" if resumed else "")
            + f", {sum(left):,} timesteps in all; estimated {wall / 60:.0f} min on {workers} {where} ({how})"
            + (f"; {stored} stored runs skipped." if stored else "."))


def _trained(task: RunTask) -> int:
    """The timesteps a run folder already holds (its last evaluation; 0 without one)."""
    path = Path(task.run_dir)
    if not (path / runs.RESULTS).exists() or not (path / train_.MODEL).exists():
        return 0
    try:
        return int(evaluation_.load_curve(path)["timesteps"].max())
    except (InputError, ValueError):
        return 0
