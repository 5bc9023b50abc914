"""Speed of A2C training end to end (Stable-Baselines3, CPU, torch on one thread).

Setups, each trained with the paper's hyperparameters (n_steps 100):

* ``ours E``: ``policy_.make_model`` on the vectorised env with E sub-envs (``GridExtractor``,
  ``ReusedDictRolloutBuffer``, full Dict observation of the 3-variable world, 18 objects);
* ``zero-cost E``: the same model on a VecEnv of the same spaces that does nothing (returns
  fixed buffers, an episode end every 800 steps): SB3's own ceiling for this policy;
* ``SB3 default E``: the vectorised env with SB3's own MultiInputPolicy (combined extractor,
  two 64-64 tanh nets) and rollout buffer;
* ``original 10``: the original's way: our single env, one per process in SB3's
  ``SubprocVecEnv`` of 10, the paper's integer-grid observation and SB3's MlpPolicy;
* ``train() E`` (script mode, once): the full ``train`` call, evaluation every 50,000
  timesteps included.

Script mode (medians of interleaved rounds, side by side, and the ratio to the original)::

    .venv/bin/python tests/benchmarks/bench_a2c.py [--rounds 5] [--updates 4] [--envs 64 256]

pytest-benchmark mode (one A2C update: forward and backward on a full rollout)::

    .venv/bin/python -m pytest tests/benchmarks/bench_a2c.py --benchmark-enable
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv

from causalbench_sar.rl.agents import train
from causalbench_sar.rl.agents import policy as policy_
from causalbench_sar.rl.agents import spec as spec_
from causalbench_sar.rl.world.env import SearchAndRescueEnv
from causalbench_sar.rl.world.vec_env import SearchAndRescueVecEnv

UNIVERSE, OBJECTS, SUBPROC_ENVS = "paper-3var-one-parent", 18, 10


class ZeroCostVecEnv(VecEnv):
    """A VecEnv of a real env's spaces that costs nothing: fixed observation buffers, zero rewards,
    and every sub-env ending its episode every ``episode`` steps (with a terminal observation)."""

    def __init__(self, num_envs: int, like: SearchAndRescueVecEnv, episode: int = 800) -> None:
        observation_space = like.observation_space
        super().__init__(num_envs, observation_space, spaces.Discrete(4))
        self.cfg = like.cfg
        self.obs = {k: np.zeros((num_envs, *s.shape), s.dtype) for k, s in observation_space.spaces.items()}
        self.terminal = {k: v[0].copy() for k, v in self.obs.items()}
        self.episode, self.t = episode, 0

    def reset(self) -> Any:
        return self.obs

    def step_async(self, actions: np.ndarray) -> None:
        pass

    def step_wait(self) -> Any:
        self.t += 1
        end = self.t % self.episode == 0
        infos = [{"terminal_observation": self.terminal, "TimeLimit.truncated": True} if end else {}
                 for _ in range(self.num_envs)]
        return self.obs, np.zeros(self.num_envs, np.float32), np.full(self.num_envs, end), infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [None] * self.num_envs

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        pass

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any) -> list[Any]:
        return [None] * self.num_envs

    def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:
        return [False] * self.num_envs


def spec(envs: int) -> spec_.RLSpec:
    return spec_.RLSpec(universe=UNIVERSE, objects=OBJECTS, agent="oracle", envs=envs)


def ours(envs: int) -> A2C:
    """Our model on the vectorised env, oracle belief."""
    s = spec(envs)
    belief, _ = train.build_belief(s)
    return policy_.make_model(s, SearchAndRescueVecEnv(envs, belief=belief, **s.env_options()), 0)


def zero_cost(envs: int) -> A2C:
    """Our model on a do-nothing VecEnv of the same spaces."""
    s = spec(envs)
    return policy_.make_model(s, ZeroCostVecEnv(envs, SearchAndRescueVecEnv(1, **s.env_options())), 0)


def sb3_default(envs: int) -> A2C:
    """SB3's default MultiInputPolicy and rollout buffer on our vectorised env."""
    s = spec(envs)
    hp = dict(spec_.A2C_PAPER)
    n_steps = int(hp.pop("n_steps"))
    return A2C("MultiInputPolicy", SearchAndRescueVecEnv(envs, **s.env_options()), n_steps=n_steps, seed=0,
               device="cpu", **hp)


def make_single() -> SearchAndRescueEnv:
    """One original-style env: the paper's integer grid (module level, for the worker processes)."""
    return SearchAndRescueEnv(universe=UNIVERSE, num_objects=OBJECTS, observation="paper")


def original() -> A2C:
    """The original's setup: SubprocVecEnv of 10 single envs, integer grid, MlpPolicy."""
    hp = dict(spec_.A2C_PAPER)
    n_steps = int(hp.pop("n_steps"))
    venv = SubprocVecEnv([make_single for _ in range(SUBPROC_ENVS)], start_method="fork")
    return A2C("MlpPolicy", venv, n_steps=n_steps, seed=0, device="cpu", **hp)


def rate(model: A2C, updates: int) -> tuple[float, float]:
    """Timesteps per second (wall, and this process's CPU) of ``updates`` rollouts + updates."""
    steps = updates * model.n_steps * model.n_envs
    wall, cpu = time.perf_counter(), time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - wall), steps / max(time.process_time() - cpu, 1e-9)


# -- pytest-benchmark -----------------------------------------------------------------------------

def test_bench_a2c_update(benchmark):
    th.set_num_threads(1)
    model = ours(64)
    model.learn(model.n_steps * model.n_envs)      # one rollout in the buffer
    benchmark(model.train)
    assert model.rollout_buffer.full


# -- script mode ----------------------------------------------------------------------------------

def main() -> None:
    """Measure each setup in interleaved rounds and print the medians and the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--updates", type=int, default=4, help="rollouts + updates per measurement")
    parser.add_argument("--envs", type=int, nargs="+", default=[64])
    parser.add_argument("--train-timesteps", type=int, default=300_000, help="0 skips the train() row")
    args = parser.parse_args()
    th.set_num_threads(1)
    setups: dict[str, A2C] = {}
    for e in args.envs:
        setups[f"ours {e}"] = ours(e)
        setups[f"zero-cost {e}"] = zero_cost(e)
        setups[f"SB3 default {e}"] = sb3_default(e)
    setups[f"original {SUBPROC_ENVS}"] = original()
    walls: dict[str, list[float]] = {k: [] for k in setups}
    cpus: dict[str, list[float]] = {k: [] for k in setups}
    try:
        for model in setups.values():
            rate(model, 1)                           # warm up
        for _ in range(args.rounds):
            for name, model in setups.items():
                updates = args.updates * (10 if name.startswith("original") else 1)
                wall, cpu = rate(model, updates)
                walls[name].append(wall)
                cpus[name].append(cpu)
    finally:
        setups[f"original {SUBPROC_ENVS}"].env.close()
    if args.train_timesteps:
        for e in args.envs:
            with tempfile.TemporaryDirectory() as d:
                r = train.train(UNIVERSE, objects=OBJECTS, agent="oracle", envs=e, timesteps=args.train_timesteps,
                                run_dir=d, progress=False, stop_after=0)
            walls[f"train() {e}"] = [r.summary["timesteps"] / r.summary["seconds"]]
    base = statistics.median(walls[f"original {SUBPROC_ENVS}"])
    print(f"{'setup':<18}{'median timesteps/s':>20}{'min':>10}{'max':>10}{'x original':>12}{'CPU timesteps/s':>17}")
    for name, xs in walls.items():
        med = statistics.median(xs)
        cpu = f"{statistics.median(cpus[name]):,.0f}" if name in cpus and not name.startswith("original") else "n/a"
        print(f"{name:<18}{med:>20,.0f}{min(xs):>10,.0f}{max(xs):>10,.0f}{med / base:>12.1f}{cpu:>17}")
    print(f"({args.rounds} interleaved rounds of {args.updates} updates (original: {10 * args.updates}); "
          f"torch threads 1; {UNIVERSE}, {OBJECTS} objects; train() rows: one run of {args.train_timesteps:,} "
          f"timesteps with evaluation every 50,000; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
