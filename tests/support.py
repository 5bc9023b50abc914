"""Helpers shared by the tests (imported by name: tests/ holds no package)."""
from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def stored(run_dir: Path) -> int:
    """How many rows a run's store holds now (0 before it exists), read while the run writes."""
    try:
        with sqlite3.connect(f"file:{run_dir / 'results.sqlite'}?mode=ro", uri=True, timeout=5) as con:
            return con.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    except sqlite3.Error:
        return 0


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``causalbench ARGS`` in a subprocess, as a user would, and capture its output."""
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([sys.executable, str(ROOT / "cli.py"), *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, env=env, timeout=600)


def as_rows(obs, i):
    """Sub-env ``i``'s observation in a batch (a dict of arrays or an array)."""
    return {k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i]


def same(a, b) -> bool:
    """Whether two observations (dicts of arrays or arrays) are equal."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    return np.array_equal(a, b)


def replay_count(options: dict, steps: int, seeds: tuple[int, ...] = (11, 0, 7, 123, 5)) -> int:
    """Step the vectorised env and one single env per seed with the same random actions, assert
    they agree step for step (observations, rewards, ends, interactions, episode stats), and
    return how many episodes ended."""
    from causalbench_sar.rl.world.env import SearchAndRescueEnv
    from causalbench_sar.rl.world.vec_env import SearchAndRescueVectorEnv

    venv = SearchAndRescueVectorEnv(len(seeds), **options)
    singles = [SearchAndRescueEnv(**options) for _ in seeds]
    obs, _ = venv.reset(seed=list(seeds))
    for i, (env, sd) in enumerate(zip(singles, seeds)):
        assert same(as_rows(obs, i), env.reset(seed=sd)[0])
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(steps):
        actions = rng.integers(0, 4, len(seeds))
        obs, reward, term, trunc, infos = venv.step(actions)
        for i, env in enumerate(singles):
            o, r, te, tr, info = env.step(actions[i])
            assert (r, te, tr) == (reward[i], term[i], trunc[i])
            assert venv.batch.interaction_rows[i] == info["interaction_row"]
            if te or tr:
                episodes += 1
                assert same(infos["final_obs"][i], o)
                for k in ("goal_reached", "steps", "movable_interactions", "immovable_interactions"):
                    assert infos[k][i] == info[k]
                o, _ = env.reset()
            assert same(as_rows(obs, i), o)
    return episodes
