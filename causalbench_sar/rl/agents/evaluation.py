"""Evaluation of a policy, and the outcome of a run from its learning curve.

The policy plays one episode on each of ``eval_episodes`` fixed seeds (``EVAL_SEED0 + i``, the
same for every agent and run), vectorised, sampling its actions as the original's evaluation did
(``eval_deterministic`` takes the most probable action instead; a deterministic policy often gets
stuck pushing a wall). Its scores: ``mgr`` (share of episodes reaching the goal), ``mtt`` (mean
episode steps / max_steps; a failed episode counts 1), ``mmi``/``mii`` (mean movable / immovable
interactions). A run's outcome (``summarise_curve``) averages its last ``FINAL_K`` evaluations.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ... import runs
from ..world.batch import EPISODE_KEYS, SARBatch
from .policy import Actor

EVAL_SEED0 = 1_000_000

def play(model: Any, batch: SARBatch, seeds: list[int], *, deterministic: bool = False,
         action_seed: int = EVAL_SEED0) -> dict[str, np.ndarray]:
    """Play one episode per seed with the policy, all sub-envs at once, and return each
    episode's stats (``EPISODE_KEYS``: goal reached, steps, movable and immovable interactions).

    The policy samples its actions, as the original's evaluation did (``deterministic=False``),
    by inverse CDF from a numpy stream seeded with ``action_seed`` (so an evaluation is a
    function of the policy alone and leaves torch's random state alone); ``deterministic=True``
    takes the most probable action. The policy is asked only about the episodes still running
    (a finished sub-env steps on with action 0, and its draw is taken and discarded), so the
    cost follows the episodes' total length, not the longest one's times their number.
    """
    rng = np.random.default_rng(action_seed)
    obs = batch.reset(seeds)
    actor = Actor(model.policy, batch.n)
    first: dict[str, np.ndarray] = {k: np.zeros(batch.n) for k in EPISODE_KEYS}
    finished = np.zeros(batch.n, bool)
    actions = np.zeros(batch.n, np.int64)
    while not finished.all():
        rows = np.flatnonzero(~finished)
        probs = actor(obs, rows if len(rows) < batch.n else None)
        draws = rng.random((batch.n, 1))[rows]
        actions[finished] = 0
        if deterministic:
            actions[rows] = probs.argmax(axis=1)
        else:
            actions[rows] = np.minimum((probs.cumsum(axis=1) < draws).sum(axis=1), probs.shape[1] - 1)
        obs, _, _, _, ids, _, stats = batch.step(actions)
        actor.restart(ids)
        if ids.size:
            new = ~finished[ids]
            for k in EPISODE_KEYS:
                first[k][ids[new]] = stats[k][new]
            finished[ids] = True
    return first


def episode_scores(episodes: Mapping[str, np.ndarray], max_steps: int) -> dict[str, float]:
    """The evaluation scores of played episodes (``play``): ``mgr`` (share reaching the goal),
    ``mtt`` (mean steps / max_steps; a failed episode counts 1), ``mmi``, ``mii``."""
    return {"mgr": float(episodes["goal_reached"].mean()),
            "mtt": float((episodes["steps"] / max_steps).mean()),
            "mmi": float(episodes["movable_interactions"].mean()),
            "mii": float(episodes["immovable_interactions"].mean())}


def evaluate(model: Any, batch: SARBatch, seeds: list[int], *, deterministic: bool = False,
             action_seed: int = EVAL_SEED0) -> dict[str, float]:
    """``episode_scores`` of one episode per seed played by the policy (``play``)."""
    return episode_scores(play(model, batch, seeds, deterministic=deterministic, action_seed=action_seed),
                          batch.cfg.max_steps)


FINAL_K = 3
"""How many of the last evaluations the ``final_*`` outcomes average (one checkpoint swings by
up to 0.18 in MGR from the next)."""


def summarise_curve(curve: pd.DataFrame, target: float = 0.9, budget: int | None = None,
                    last: int = FINAL_K) -> dict[str, Any]:
    """The outcome of a run from its curve:

    * ``final_mgr``, ``final_mtt``, ``final_mmi``, ``final_mii``: the mean of the last ``last``
      evaluations (with a shifted evaluation world also ``final_shift_*``);
    * ``timesteps_to_target`` and ``seconds_to_target``: the first evaluation at which the mean MGR
      of it and the ``last - 1`` before it (fewer at the start) reaches ``target`` (NaN if never:
      "not reached"), so one lucky checkpoint does not count; ``target`` is recorded with them;
    * ``mgr_auc``: the area under the MGR learning curve over ``[0, budget]`` divided by ``budget``
      (trapezoids between evaluations; a run that stopped early keeps its last MGR to the
      budget), in [0, 1]: 1 is MGR 1 from the start;
    * ``best_mgr``, ``initial_mgr`` (the untrained policy's MGR, the evaluation at 0; NaN if not
      stored) and the ``timesteps`` run."""
    keys = ("final_mgr", "final_mtt", "final_mmi", "final_mii", "best_mgr", "timesteps_to_target",
            "seconds_to_target", "mgr_auc", "initial_mgr")
    if curve.empty:
        return {**dict.fromkeys(keys, math.nan), "target": float(target), "timesteps": 0}
    ts, mgr = curve["timesteps"].to_numpy(float), curve["mgr"].to_numpy(float)
    hit = np.flatnonzero(curve["mgr"].astype(float).rolling(last, min_periods=1).mean().to_numpy() >= target)
    end = float(max(budget or 0, ts[-1]))
    if end > ts[-1]:
        ts, mgr = np.append(ts, end), np.append(mgr, mgr[-1])
    auc = float(np.sum(np.diff(ts) * (mgr[1:] + mgr[:-1]) / 2) / end) if end > 0 else float(mgr[0])
    tail = curve.iloc[-last:]
    out = {f"final_shift_{m}": float(tail[f"shift_{m}"].astype(float).mean())
           for m in ("mgr", "mtt", "mmi", "mii") if f"shift_{m}" in curve}
    return out | dict(zip(keys, (*(float(tail[m].astype(float).mean()) for m in ("mgr", "mtt", "mmi", "mii")),
                                 float(curve["mgr"].max()),
                                 float(curve["timesteps"].iloc[hit[0]]) if len(hit) else math.nan,
                                 float(curve["seconds"].iloc[hit[0]]) if len(hit) else math.nan, auc,
                                 float(curve["mgr"].iloc[0]) if curve["timesteps"].iloc[0] == 0 else math.nan)),
                      target=float(target), timesteps=int(curve["timesteps"].iloc[-1]))


def load_curve(run_dir: str | Path) -> pd.DataFrame:
    """The learning curve of an RL run directory, one row per evaluation, by timesteps."""
    rows = runs.load(run_dir)
    return rows.sort_values("timesteps", kind="stable").reset_index(drop=True)
