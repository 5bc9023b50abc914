"""Training of the search-and-rescue agents, with evaluation, early stopping and a run store.

``train`` runs the spec's algorithm (``policy.ALGOS``, by default A2C with the paper's
hyperparameters) on CPU on the natively vectorised env (``vec_env.SearchAndRescueVecEnv``). The
paper ran 10 envs; we default to 64: an update then covers 6,400 timesteps instead of 1,000,
which amortises SB3's per-step Python cost over the batch (about 2x the timesteps/s of 16 envs
here), at the price of fewer updates per timestep.

Evaluation (``evaluation.evaluate``) at 0, every ``eval_every`` timesteps and at the end; with a
``shift`` also in the shifted world (the ``shift_*`` scores). Its row in the run store:
``timesteps``, the scores, the training episodes so far and the share of recent ones that reached
the goal (``train_mgr``). Training stops early once ``stop_after`` evaluations have reached
``mgr >= stop_mgr`` (the paper: 10 times MGR 1; the original tested ``== 10``, we test ``>=``).
Each evaluation first saves the model (``model.zip``, atomically) and then commits its row, so a
run killed at any moment keeps its curve up to the last evaluation, and running ``train`` again on
the same ``run_dir`` resumes from that checkpoint (with a fresh episode stream, so a resumed run's
later numbers differ from an uninterrupted one's).
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger

from ... import data, executor, runs
from ...errors import InputError, expect_int
from ..world.scenarios import get as get_scenario
from ..world.batch import SARBatch
from ..world.vec_env import SearchAndRescueVecEnv
from . import mind as mind_
from .evaluation import EVAL_SEED0, evaluate, load_curve, summarise_curve
from .explore import ExplorationBonus
from .policy import float32, load_model, make_model
from .spec import RLSpec, make_spec

MODEL, MIND = "model.zip", "mind.npz"
KIND = "rl"


@dataclass
class RLResult:
    """A finished (or stopped) run: its directory, learning curve, summary (``summarise_curve``)
    and the manifest's details about the belief (for ``learned``: the discovered graph and scores)."""

    run_dir: Path
    curve: pd.DataFrame
    summary: dict[str, Any]
    details: dict[str, Any]


# -- callbacks ---------------------------------------------------------------------------------------

class OnlineMind(BaseCallback):
    """The online agent's digital mind: after every training step it records the sub-envs'
    bumps that tell movability (``SARBatch.evidence``: the object's features and whether it
    moved; a bump that moved nothing counts only when the object had room to move); every
    ``every`` finished training episodes it refits and sends the new belief to the training and
    evaluation envs."""

    def __init__(self, mind: mind_.DigitalMind, every: int, envs: list[Any]) -> None:
        super().__init__()
        self.mind, self.every, self.envs = mind, every, envs
        self.episodes, self.next_fit, self.fits = 0, every, 0

    def _on_step(self) -> bool:
        batch: SARBatch = self.training_env.batch
        ids, rows, moved = batch.evidence()
        if ids.size:
            self.mind.record(batch.pool.features[rows], moved, np.asarray(self.locals["actions"]).reshape(-1)[ids])
        self.episodes += int(self.locals["dones"].sum())
        if self.episodes >= self.next_fit:
            self.refit()
            self.next_fit = self.episodes + self.every
        return True

    def refit(self) -> None:
        belief = self.mind.fit()
        for env in self.envs:
            env.set_belief(belief)
        self.fits += 1


class Evaluator(BaseCallback):
    """Evaluation at 0, every ``eval_every`` timesteps and at the end; each one checkpoints
    the model (and the online mind), commits a curve row, counts toward early stopping and
    updates the progress line."""

    def __init__(self, run: "_Run") -> None:
        super().__init__()
        self.run = run
        self.next_eval = 0
        self.episodes = self.goals = 0
        self.stopped = False

    def _on_training_start(self) -> None:
        ts = self.num_timesteps
        self.next_eval = (ts // self.run.spec.eval_every + 1) * self.run.spec.eval_every
        if ts not in self.run.evaluated:
            self.evaluate()

    def _on_step(self) -> bool:
        dones = self.locals["dones"]
        if dones.any():
            infos = self.locals["infos"]
            ended = np.flatnonzero(dones)
            self.episodes += len(ended)
            self.goals += sum(infos[i]["goal_reached"] for i in ended)
        if self.num_timesteps >= self.next_eval:
            self.next_eval = (self.num_timesteps // self.run.spec.eval_every + 1) * self.run.spec.eval_every
            self.evaluate()
        self.run.tick(self.num_timesteps)
        return not self.stopped

    def _on_training_end(self) -> None:
        if not self.stopped and self.num_timesteps not in self.run.evaluated:
            self.evaluate()

    def evaluate(self) -> None:
        self.stopped = self.run.evaluate(self.model, self.num_timesteps, self.episodes, self.goals)
        self.goals = 0


# -- progress ----------------------------------------------------------------------------------------

@contextlib.contextmanager
def _progress(enabled: bool | None, total: int, done: int) -> Iterator[Callable[..., None]]:
    """A rich progress line (timesteps, fps, latest MGR) on a terminal; off a terminal (``enabled``
    None) a plain line every 5 s (``executor.progress``); False reports nothing."""
    if enabled is False:
        yield lambda *a, **k: None
        return
    if enabled is None and not sys.stderr.isatty():
        with executor.progress("rl", total, done, unit="timesteps") as advance:
            seen = [done]

            def update(ts: int, **_fields: Any) -> None:
                ts = min(ts, total)
                advance(max(0, ts - seen[0]))
                seen[0] = max(seen[0], ts)
            yield update
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    columns = (TextColumn("timesteps"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("{task.fields[fps]:>8.0f} ts/s  MGR {task.fields[mgr]}"))
    with Progress(*columns, console=Console(stderr=True)) as bar:
        job = bar.add_task("timesteps", total=max(total, 1), completed=done, fps=0.0, mgr="-")
        yield lambda ts, **fields: bar.update(job, completed=min(ts, total), **fields)


# -- a run -------------------------------------------------------------------------------------------

class _Run:
    """The state of one training invocation: store, envs, beliefs, timing and stopping count."""

    def __init__(self, spec: RLSpec, store: runs.RunStore, eval_env: SearchAndRescueVecEnv,
                 online: Any, explorer: ExplorationBonus | None, update: Callable[..., None], start_ts: int,
                 shift_env: SearchAndRescueVecEnv | None = None) -> None:
        self.spec, self.store, self.eval_env, self.online, self.update = spec, store, eval_env, online, update
        self.shift_env = shift_env
        self.explorer = explorer
        empty = pd.DataFrame(columns=["timesteps", "mgr", "seconds", "train_episodes"])
        curve = load_curve(store.dir) if store.done() else empty
        self.evaluated = set(curve["timesteps"].astype(int))
        self.episodes0 = int(curve["train_episodes"].max()) if len(curve) else 0
        self.last_episodes = 0
        self.hits = int((curve["mgr"] >= spec.stop_mgr).sum())
        self.seconds0 = float(curve["seconds"].max()) if len(curve) else 0.0
        self.cpu0 = float(curve["cpu_seconds"].max()) if "cpu_seconds" in curve and len(curve) else 0.0
        self.start, self.start_ts, self.cpu_start = time.perf_counter(), start_ts, time.process_time()
        self.last_tick = 0.0
        self.mgr = "-" if curve.empty else f"{curve['mgr'].iloc[-1]:.2f}"
        self.seeds = [EVAL_SEED0 + i for i in range(spec.eval_episodes)]

    def fps(self, ts: int) -> float:
        """Timesteps per second of this invocation so far."""
        return (ts - self.start_ts) / max(time.perf_counter() - self.start, 1e-9)

    def tick(self, ts: int) -> None:
        """Refresh the progress line, at most five times a second."""
        now = time.perf_counter()
        if now - self.last_tick >= 0.2:
            self.last_tick = now
            self.update(ts, fps=self.fps(ts), mgr=self.mgr)

    def evaluate(self, model: Any, ts: int, episodes: int, goals: int) -> bool:
        """Evaluate, checkpoint, commit the row (with the training episodes so far, and the share
        of those since the last evaluation that reached the goal); return whether to stop early."""
        scores = evaluate(model, self.eval_env.batch, self.seeds, deterministic=self.spec.eval_deterministic)
        if self.shift_env is not None:
            shifted = evaluate(model, self.shift_env.batch, self.seeds, deterministic=self.spec.eval_deterministic)
            scores.update({f"shift_{k}": v for k, v in shifted.items()})
        checkpoint(model, self.store.dir, self.online.mind if self.online is not None else None)
        spec = self.spec
        row: dict[str, Any] = {"cell": f"t{ts:012d}", "universe": spec.universe, "learner": spec.learner,
                               "learner_params": json.dumps(dict(spec.learner_params), sort_keys=True),
                               "n": spec.discovery_samples, "seed": spec.seed, "agent": spec.agent,
                               "objects": spec.objects, "timesteps": int(ts), **scores,
                               "train_episodes": self.episodes0 + int(episodes),
                               "train_mgr": goals / max(episodes - self.last_episodes, 1) if ts else math.nan,
                               "fps": self.fps(ts),
                               "seconds": self.seconds0 + time.perf_counter() - self.start,
                               "cpu_seconds": self.cpu0 + time.process_time() - self.cpu_start}
        if self.online is not None:
            row["mind_rows"] = self.online.mind.n_rows
            row["mind_fits"] = self.online.fits
            row["parents"] = ",".join(self.online.mind.parents_)
        if self.explorer is not None:
            row["bonus_paid"], row["bonus_pushes"] = self.explorer.paid, self.explorer.rewarded
        self.store.write([row])
        self.last_episodes = episodes
        self.evaluated.add(int(ts))
        self.hits += scores["mgr"] >= spec.stop_mgr
        self.mgr = f"{scores['mgr']:.2f}"
        self.update(ts, fps=self.fps(ts), mgr=self.mgr)
        return spec.stop_after > 0 and self.hits >= spec.stop_after


def _fps(run: _Run, ts: int, start: int, curve: pd.DataFrame) -> float:
    """Timesteps per second of this invocation, or, when it trained nothing (a finished run opened
    again), the rate its curve last recorded."""
    if ts > start or "fps" not in curve or curve["timesteps"].max() <= 0:
        return run.fps(ts)
    return float(curve.loc[curve["timesteps"] > 0, "fps"].iloc[-1])


def checkpoint(model: Any, run_dir: Path, mind: mind_.DigitalMind | None) -> None:
    """Save the model (and the online mind's record) atomically: write aside, then rename."""
    tmp = run_dir / "model.tmp.zip"
    model.save(tmp)
    os.replace(tmp, run_dir / MODEL)
    if mind is not None:
        mind.save(run_dir / MIND)


def _seed(root: int, *keys: Any) -> int:
    """A 32-bit seed (what SB3 and numpy's legacy seeding take) for one purpose of a run."""
    return int(data.cell_seed(root, *keys).generate_state(1)[0])


def build_belief(spec: RLSpec) -> tuple[Any, dict[str, Any]]:
    """The agent's initial belief and what to record about it in the manifest.

    oracle: the true mechanism; learned: offline discovery from ``discovery_samples`` rows drawn
    from ``cell_seed(seed, "discovery", n)``, with its graph's scores; online: the Beta(1, 1)
    prior (0.5 everywhere) until its first refit; none: no belief channel.
    """
    if spec.agent == "oracle":
        return mind_.oracle_belief(spec.universe), {"belief": "true mechanism"}
    if spec.agent == "learned":
        found = mind_.learned_belief(spec.universe, spec.learner, spec.discovery_samples,
                                     data.cell_seed(spec.seed, "discovery", spec.discovery_samples),
                                     learner_params=dict(spec.learner_params))
        return found.belief, {"belief": found.belief.describe(), "discovery": {
            "order": found.order, "adjacency": found.adjacency.tolist(), "scores": found.scores,
            "failure": found.failure}}
    return None, {"belief": "prior 0.5" if spec.agent == "online" else "no belief channel"}


def train(universe: str, *, run_dir: str | Path, scenario: str = "paper", timesteps: int = 200_000,
          threads: int = 1, progress: bool | None = None, command: list[str] | None = None,
          **settings: Any) -> RLResult:
    """Train A2C for one agent in one world into ``run_dir`` (or resume it) and return its curve.

    ``universe``: a spec ``NAME[:k=v,...]``; ``scenario`` a name in ``scenarios.SCENARIOS``
    (``paper``: the paper's world and A2C; ``sar-camera``: camera, random sides, features shown;
    ``sar-blind``: the same with the policy blind to the features and a bump costing a step),
    whose settings ``settings`` override (any ``RLSpec`` field: ``agent``, ``objects``,
    ``learner``/``learner_params`` for learned and online, ``discovery_samples`` for learned,
    ``envs``, ``seed`` the root of every stream of the run, ``eval_every``, ``eval_episodes``,
    ``stop_mgr``/``stop_after``, ``a2c`` overrides of the hyperparameters, ...; None keeps the
    scenario's value). ``timesteps`` is the budget; ``threads`` torch's intra-op threads (1 is
    fastest here). Bad input is a one-line InputError before anything is written.
    """
    expect_int("--timesteps", timesteps, 0)
    expect_int("--threads", threads, 1)
    spec = make_spec(universe, scenario, **settings)
    agent = spec.agent
    if (spec.observation_mode == "full") == (agent == "none"):
        raise InputError(f"--observation {spec.observation_mode}: the {agent!r} agent needs "
                         + ("an observation without a belief channel" if agent == "none" else "the full observation"))
    belief, details = build_belief(spec)
    venv = SearchAndRescueVecEnv(spec.envs, belief=belief, **spec.env_options())
    eval_env = SearchAndRescueVecEnv(spec.eval_episodes, belief=belief, **spec.env_options())
    shift_env = (SearchAndRescueVecEnv(spec.eval_episodes, belief=belief, **spec.env_options(shifted=True))
                 if spec.shift else None)
    explorer = ExplorationBonus(venv, spec.explore, spec.explore_bonus) if spec.explore else None
    store = runs.RunStore(run_dir, KIND, spec.to_dict(), command=command,
                          details={"timesteps": timesteps, "env": _env_details(venv), **details})
    with torch_threads(threads):
        return _train(spec, store, venv, eval_env, explorer, timesteps, progress, shift_env)


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` torch intra-op threads (1 is fastest here for these small
    networks; more threads spin against other processes on a shared machine) and torch's default
    dtype float32 (``policy.float32``: training and evaluation never depend on the process's)."""
    old = th.get_num_threads()
    th.set_num_threads(n)
    try:
        with float32():
            yield
    finally:
        th.set_num_threads(old)


def _env_details(venv: SearchAndRescueVecEnv) -> dict[str, Any]:
    cfg = venv.cfg
    return {"num_starts": cfg.num_starts, "history": cfg.history, "features": list(cfg.pool.names),
            "pool_size": len(cfg.pool.movable), "observation": cfg.observation}


def _train(spec: RLSpec, store: runs.RunStore, venv: SearchAndRescueVecEnv, eval_env: SearchAndRescueVecEnv,
           explorer: ExplorationBonus | None, timesteps: int, progress: bool | None,
           shift_env: SearchAndRescueVecEnv | None) -> RLResult:
    run_dir = store.dir
    with store.running("evaluations"):  # closed on any error; a Ctrl-C is errors.Interrupted
        resumed = (run_dir / MODEL).exists() and bool(store.done())
        learn_env = explorer if explorer is not None else venv
        if resumed:
            model = load_model(spec, run_dir / MODEL, env=learn_env)
            model.set_random_seed(_seed(spec.seed, "resume", model.num_timesteps))
        else:
            model = make_model(spec, learn_env, _seed(spec.seed, "a2c"))
        online = None
        if spec.agent == "online" and not spec.mechanisms:
            names, levels = venv.cfg.pool.names, venv.cfg.pool.levels
            mind = mind_.DigitalMind(names, levels, learner=spec.learner, learner_params=dict(spec.learner_params))
            online = OnlineMind(mind, spec.online_every, [e for e in (venv, eval_env, shift_env) if e is not None])
            if resumed and (run_dir / MIND).exists():
                mind.restore(run_dir / MIND)
                online.refit()
                if explorer is not None:
                    explorer.learn(mind.data()[list(names)].to_numpy(), mind.data()[mind_.TARGET].to_numpy())
        start = int(model.num_timesteps)
        with _progress(progress, timesteps, start) as update:
            run = _Run(spec, store, eval_env, online, explorer, update, start, shift_env)
            evaluator = Evaluator(run)
            done = spec.stop_after > 0 and run.hits >= spec.stop_after
            if not done and timesteps > start:
                callbacks = [online, evaluator] if online is not None else [evaluator]
                model.set_logger(Logger(folder=None, output_formats=[]))  # SB3's default makes a /tmp/SB3-* folder per learn()
                model.learn(timesteps - start, callback=callbacks, reset_num_timesteps=not resumed)
            elif start not in run.evaluated:
                run.evaluate(model, start, 0, 0)
    curve = load_curve(run_dir)
    summary = {**summarise_curve(curve, target=get_scenario(spec.scenario).target, budget=timesteps),
               "stopped_early": spec.stop_after > 0 and run.hits >= spec.stop_after,
               "seconds": float(curve["seconds"].max()), "fps": _fps(run, int(model.num_timesteps), start, curve),
               "cpu_seconds": float(curve["cpu_seconds"].max()) if "cpu_seconds" in curve else math.nan}
    store.finish(timesteps=int(model.num_timesteps), stopped_early=summary["stopped_early"])
    return RLResult(run_dir, curve, summary, {k: store.manifest.get(k) for k in ("belief", "discovery")})
