"""The batched world (``batch.SARBatch``) behind the vector-env interfaces.

``SearchAndRescueVecEnv`` (Stable-Baselines3) returns the batch's two alternating observation
buffers without copying, so an observation stays valid until the second next step, as SB3's
algorithms need; copy it to keep it longer. ``SearchAndRescueVectorEnv`` (``gymnasium.make_vec``)
returns copies.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from stable_baselines3.common.vec_env import VecEnv

from ...errors import InputError
from .batch import EPISODE_KEYS, SARBatch
from .pool import Belief, ObjectPool

__all__ = ["EPISODE_KEYS", "SARBatch", "SearchAndRescueVecEnv", "SearchAndRescueVectorEnv"]


def _row(obs: Any, i: int) -> Any:
    """Sub-env ``i``'s observation, copied out of a batch."""
    return {k: v[i].copy() for k, v in obs.items()} if isinstance(obs, dict) else obs[i].copy()


def _seed_list(seed: int | Sequence[int | None] | None, n: int) -> list[int | None]:
    """Per-sub-env seeds: an int ``s`` gives ``s, s+1, ...``; a sequence is taken as is."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise InputError(f"seed: expected {n} seeds, got {len(seeds)}")
    return seeds


class SearchAndRescueVecEnv(VecEnv):
    """The batch as a Stable-Baselines3 ``VecEnv`` (auto-reset, ``terminal_observation``,
    ``TimeLimit.truncated``, and the episode stats in the info of a sub-env's last step).

    ``reset(seed=...)`` also takes an int or one seed per sub-env; ``seed()`` works as in SB3.
    Sub-envs share one configuration and belief, so ``get_attr``, ``set_attr`` and
    ``env_method`` act on the whole batch (``env_method("set_belief", table)``).
    """

    def __init__(self, num_envs: int = 256, *, render_mode: str | None = None, belief: Belief = None,
                 **options: Any) -> None:
        if render_mode not in (None, "rgb_array"):
            raise InputError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.batch = SARBatch(num_envs, belief=belief, **options)
        self.render_mode = render_mode
        self._actions = np.zeros(self.batch.n, np.int64)
        super().__init__(self.batch.n, self.batch.space, spaces.Discrete(4))

    @property
    def cfg(self) -> Any:
        """The validated options (``config.SARConfig``)."""
        return self.batch.cfg

    @property
    def pool(self) -> ObjectPool:
        """The object pool: ``pool.features[row]`` are the features of pool row ``row``."""
        return self.batch.pool

    @property
    def interaction_rows(self) -> np.ndarray:
        """Per sub-env, the pool row of the object bumped in the last step (-1 if none)."""
        return self.batch.interaction_rows

    @property
    def interaction_moved(self) -> np.ndarray:
        """Per sub-env, whether the object bumped in the last step moved."""
        return self.batch.interaction_moved

    def set_belief(self, belief: Belief) -> None:
        """Replace the movability belief; each sub-env shows it from its next episode."""
        self.batch.set_belief(belief)

    def reset(self, seed: int | Sequence[int | None] | None = None) -> Any:
        """Reset every sub-env, from ``seed`` if given, else from the seeds of ``seed()``."""
        seeds = _seed_list(seed, self.num_envs) if seed is not None else list(self._seeds)
        obs = self.batch.reset(seeds)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions for ``step_wait``."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[Any, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step every sub-env; done ones come back already reset."""
        obs, reward, terminated, truncated, done_ids, final, stats = self.batch.step(self._actions)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for j, i in enumerate(done_ids.tolist()):
            info = infos[i]
            info["terminal_observation"] = _row(final, j)
            info["TimeLimit.truncated"] = bool(truncated[i])
            for k in EPISODE_KEYS:
                info[k] = stats[k][j].item()
        return obs, reward.astype(np.float32), terminated | truncated, infos

    def close(self) -> None:
        """Nothing to release."""

    def _all_envs(self, indices: Any, what: str) -> list[int]:
        """The indices, which must name every sub-env (they share one configuration)."""
        idx = list(self._get_indices(indices))
        if sorted(idx) != list(range(self.num_envs)):
            raise InputError(f"{what}: sub-envs share one configuration; expected indices=None")
        return idx

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The batch's attribute, once per sub-env in ``indices``."""
        return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute of the whole batch."""
        self._all_envs(indices, "set_attr")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        """Call a method of the batch once; its result is repeated for each sub-env."""
        idx = self._all_envs(indices, "env_method")
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result] * len(idx)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: Any = None) -> list[bool]:
        """Sub-envs are not gymnasium envs, so never wrapped."""
        return [False] * len(list(self._get_indices(indices)))

    def get_images(self) -> list[np.ndarray | None]:
        """RGB pictures of all sub-envs (None each unless ``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return self.batch.images(range(self.num_envs))


class SearchAndRescueVectorEnv(gym.vector.VectorEnv):
    """The batch as a Gymnasium ``VectorEnv`` (``gymnasium.make_vec``), same-step auto-reset.

    Infos are dicts of arrays with ``_key`` masks: ``final_obs`` (the last observation of each
    done sub-env) and the episode stats, set where a sub-env's episode ended.
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 16, *, render_mode: str | None = None, belief: Belief = None,
                 **options: Any) -> None:
        if render_mode not in (None, "rgb_array"):
            raise InputError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.batch = SARBatch(num_envs, belief=belief, **options)
        self.num_envs = self.batch.n
        self.render_mode = render_mode
        self.single_observation_space = self.batch.space
        self.single_action_space = spaces.Discrete(4)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def set_belief(self, belief: Belief) -> None:
        """Replace the movability belief; each sub-env shows it from its next episode."""
        self.batch.set_belief(belief)

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict | None = None) -> tuple[Any, dict[str, Any]]:
        """Reset every sub-env (an int seed ``s`` gives sub-env ``i`` the seed ``s + i``)."""
        obs = self.batch.reset(_seed_list(seed, self.num_envs))
        return _copy(obs), {}

    def step(self, actions: np.ndarray) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env; done ones come back already reset."""
        obs, reward, terminated, truncated, done_ids, final, stats = self.batch.step(actions)
        infos: dict[str, Any] = {}
        if done_ids.size:
            mask = np.zeros(self.num_envs, bool)
            mask[done_ids] = True
            finals = np.empty(self.num_envs, dtype=object)
            for j, i in enumerate(done_ids.tolist()):
                finals[i] = _row(final, j)
            infos["final_obs"], infos["_final_obs"] = finals, mask
            for k, v in stats.items():
                full = np.zeros(self.num_envs, v.dtype)
                full[done_ids] = v
                infos[k], infos["_" + k] = full, mask.copy()
        return _copy(obs), reward, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """RGB pictures of all sub-envs when ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(self.batch.images(range(self.num_envs)))


def _copy(obs: Any) -> Any:
    """A copy of a batch observation (the buffers are reused two steps later)."""
    return {k: v.copy() for k, v in obs.items()} if isinstance(obs, dict) else obs.copy()
