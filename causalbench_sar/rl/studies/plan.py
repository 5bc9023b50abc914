"""Honest time estimates for a collection of RL runs: the plan measures its rate here and now.

The cost of a run is CPU time, which the machine's load does not change: training timesteps
over a training rate (timesteps per CPU second), plus its evaluations and, for an agent with a
belief, its ablation (one evaluation per replaced belief), each an evaluation's CPU cost. The
rates come from the collection's own stored runs of the same scenario, algorithm and agent
(their ``cpu_seconds``: training with evaluation, and ``ablation_cpu_seconds``), else from a
short calibration run made now (``calibrate``: ``CALIBRATION`` timesteps of training and one
evaluation of the untrained policy on ``CALIBRATION_EPISODES`` episodes, scaled to the run's
episodes and by ``TRAINED_EVALUATION``, what a trained policy's evaluation costs against an
untrained one's). Wall time is CPU time over the share of a core a worker gets, measured during
calibration as CPU seconds over wall seconds (it folds in the load beside us and our niceness),
over the workers in parallel (at most the runs to do); the plan prints the load (1-minute
average, ``os.getloadavg``) it was measured at.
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
from .run import RunTask

CALIBRATION = 2048
CALIBRATION_EPISODES = 16
TRAINED_EVALUATION = 0.6
"""A trained policy's evaluation CPU over the untrained one's, averaged over a run: measured in
sar-sites, 2.5 s against 4.9 s for 256 episodes at the end of training (the policy is asked only
about running episodes), with the untrained cost at the start of the run."""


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
    training after a warm-up and one evaluation on ``CALIBRATION_EPISODES`` episodes, in CPU and
    wall seconds."""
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
        batch = SearchAndRescueVecEnv(CALIBRATION_EPISODES, belief=belief, **spec.env_options()).batch
        cpu_e = time.process_time()
        evaluation_.evaluate(model, batch, [evaluation_.EVAL_SEED0 + i for i in range(CALIBRATION_EPISODES)])
        eval_cpu = time.process_time() - cpu_e
        share = (time.process_time() - cpu) / max(time.perf_counter() - wall, 1e-9)
    per_eval = eval_cpu * spec.eval_episodes / CALIBRATION_EPISODES * TRAINED_EVALUATION
    return Rate(CALIBRATION / max(train_cpu, 1e-9), per_eval, per_eval * (4 if spec.agent != "none" else 0),
                min(share, 1.0), "calibrated")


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
    workers = jobs or executor.default_jobs()
    done = [_trained(t) for t in tasks]
    left = [max(0, t.options["timesteps"] - d) for t, d in zip(tasks, done)]
    wall, how = estimate([(t.options, d) for t, d in zip(tasks, done)],
                              pd.DataFrame() if rows is None else rows, workers)
    where = "local worker(s)" if backend != "dask" else "Dask worker(s)"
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
