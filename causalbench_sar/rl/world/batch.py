"""The search-and-rescue world stepped for a batch of sub-envs at once, in numpy (``SARBatch``).

``SARBatch`` holds ``B`` sub-envs in one ``EpisodeState`` and applies the push mechanics of
``env.SearchAndRescueEnv`` to all of them with array operations (no Python loop over envs or
objects). Finished sub-envs are reset in the same step (auto-reset) from the key chained from
their last episode, as the single env does on ``reset()`` without a seed, so sub-env ``i``
after ``reset(seed=[s0, s1, ...])`` replays the single env's episodes after ``reset(seed=s_i)``.

Observations are rewritten only at the cells a step may change (robot's cell, the cell in
front, the cell behind, and with a camera the cells in view), into two alternating buffers; a
reset sub-env is rewritten whole. The batch behind the vector-env interfaces is in ``vec_env``.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ...errors import InputError
from .config import ACTION_COLS, ACTION_ROWS, FREE, GOAL, WALL, goal_reward, make_config, view_cells
from .observe import (N_STATIC_VIEWS, cell_items, empty_observation, grid_items, observe, write_cells,
                      write_vectors)
from .pictures import render_frame
from .pool import Belief, ObjectPool, pool_belief
from .state import EpisodeState, seed_key

EPISODE_KEYS = ("goal_reached", "steps", "movable_interactions", "immovable_interactions")


class SARBatch:
    """``num_envs`` search-and-rescue sub-envs as one numpy state, stepped together.

    After each step, ``interaction_rows`` holds the pool row of the object each sub-env bumped
    (-1 if none) and ``interaction_moved`` whether it moved; ``evidence`` keeps the bumps that
    tell movability: the digital mind's data.
    """

    def __init__(self, num_envs: int, belief: Belief = None, **options: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise InputError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
        self.cfg = make_config(**options)
        self.n = int(num_envs)
        self.state = EpisodeState(self.cfg, self.n)
        self.space = self.state.space
        self.belief = pool_belief(self.cfg.pool, belief)
        self.deltas = ACTION_ROWS * self.cfg.grid_size + ACTION_COLS
        self.goal_rewards = goal_reward(np.arange(self.cfg.max_steps), self.cfg.max_steps)
        self.bufs = [empty_observation(self.space, self.n) for _ in range(2)]
        self.buf_items = [grid_items(b, self.state.width) for b in self.bufs]
        self.cur = 0
        self.pending = [np.zeros(0, np.int64)] * 2       # per buffer: sub-envs to rewrite whole
        self.next_key = np.zeros(self.n, np.uint64)
        self.started = False
        self.interaction_rows = np.full(self.n, -1, np.int64)
        self.interaction_moved = np.zeros(self.n, bool)
        self._actions = np.zeros(self.n, np.int64)
        self._done = np.zeros(self.n, bool)
        all_ = np.arange(self.n)
        self._cell0 = all_ * self.cfg.cells
        self._slot0 = all_ * self.cfg.n_slots
        self._view0 = (all_ * (N_STATIC_VIEWS + self.cfg.n_slots))[:, None]
        self._all = all_
        st = self.state
        self._occ, self._terrain, self._revealed = st.occ.reshape(-1), st.terrain.reshape(-1), st.revealed.reshape(-1)
        self._movable, self._rows = st.movable.reshape(-1), st.rows.reshape(-1)
        self._cells = np.zeros((self.n, 3), np.int64)
        self._views = np.zeros((self.n, 3), np.int64)
        self._last_at = np.zeros(0, np.int64)
        self._last_items = self.state.view_items[:0]

    @property
    def pool(self) -> ObjectPool:
        """The object pool (feature rows, movability, types) episodes draw from."""
        return self.cfg.pool

    def set_belief(self, belief: Belief) -> None:
        """Replace the movability belief of every sub-env; it shows from each one's next episode."""
        self.belief = pool_belief(self.cfg.pool, belief)

    def reset(self, seeds: Sequence[int | None]) -> dict[str, np.ndarray] | np.ndarray:
        """Start an episode in every sub-env: seed ``seeds[i]``'s key, else the chained key
        (a fresh random key for a sub-env that never ran)."""
        keys = np.array([seed_key(sd) if sd is not None else self.next_key[i] if self.started
                         else np.random.SeedSequence().generate_state(1, np.uint64)[0]
                         for i, sd in enumerate(seeds)], np.uint64)
        self.next_key[:] = self.state.reset(self._all, keys, self.belief)
        self.started = True
        full = observe(self.state, self._all)
        for buf in self.bufs:
            for dst, src in _pairs(buf, full):
                dst[...] = src
        self.pending = [self._all[:0], self._all[:0]]
        self._last_at = self._last_at[:0]
        self._last_items = self._last_items[:0]
        self.interaction_rows = np.full(self.n, -1, np.int64)
        self.interaction_moved = np.zeros(self.n, bool)
        self._done = np.zeros(self.n, bool)
        return self.bufs[self.cur]

    def step(self, actions: np.ndarray) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                 Any, dict[str, np.ndarray]]:
        """One action per sub-env; returns (obs, reward, terminated, truncated, done ids, final
        observations of the done sub-envs, their episode stats) and auto-resets the done ones.

        The push mechanics of ``SearchAndRescueEnv.step`` on flat arrays. ``b`` is the cell
        behind a movable object in front, else the front cell itself (so every index stays in
        its sub-env); the views of the three cells a step can change (robot's cell, front, b)
        follow from the same masks.
        """
        s, cfg = self.state, self.cfg
        a = np.asarray(actions, dtype=np.int64).reshape(self.n)
        if a.min() < 0 or a.max() > 3:
            raise InputError("actions: expected integers in 0..3")
        occ, terrain, revealed = self._occ, self._terrain, self._revealed
        pos = s.robot
        d = self.deltas[a]
        front = pos + d
        f_at = self._cell0 + front
        slot = occ[f_at]
        ter = terrain[f_at]
        has = slot >= 0
        slot_at = self._slot0 + np.maximum(slot, 0)
        movable = has & self._movable[slot_at]
        immovable = has & ~movable
        b = np.where(movable, front + d, front)
        b_at = self._cell0 + b
        occ_b, ter_b = occ[b_at], terrain[b_at]
        push = movable & (ter_b == FREE) & (occ_b < 0)
        telling = cfg.push_history or cfg.family is not None
        if telling:     # the pushes that tell movability: moved, or stuck with room to move
            behind_at = self._cell0 + np.where(has, front + d, front)
            told = push | (immovable & (terrain[behind_at] == FREE) & (occ[behind_at] < 0))
        goal = ter == GOAL
        moved = (~has & (ter != WALL)) | push

        occ[f_at] = np.where(push, -1, slot)
        occ[b_at] = np.where(push, slot, occ_b)
        revealed[f_at] = True
        revealed[b_at] = True
        s.robot = np.where(moved, front, pos)
        reward = self.goal_rewards[s.steps] * goal
        if cfg.immovable_penalty:
            reward -= cfg.immovable_penalty * immovable
        s.steps += 1
        if cfg.bump_steps:
            s.steps += cfg.bump_steps * immovable
            np.minimum(s.steps, cfg.max_steps, out=s.steps)
        s.n_movable += movable
        s.n_immovable += immovable
        if cfg.history:
            s.actions[:, :-1] = s.actions[:, 1:]
            s.actions[:, -1] = a
        self.interaction_rows = np.where(has, self._rows[slot_at], -1)
        self.interaction_moved = push
        told_ids = np.flatnonzero(told) if telling else self._all[:0]
        whole = s.tell(told_ids, slot[told_ids].astype(np.int64), push[told_ids]) if told_ids.size else told_ids
        truncated = s.steps >= cfg.max_steps
        truncated &= ~goal
        done = goal | truncated
        self._actions, self._done = a, done

        # views after the step (see observe.N_STATIC_VIEWS): the robot's old cell is free or still
        # the robot's; in front an object that stayed, or the wall / robot / robot on goal; at b
        # the pushed object or what blocked it (object, wall, goal), or the front view again.
        obj = N_STATIC_VIEWS + slot
        v_front = np.where(has & ~push, obj, _FRONT_VIEW[ter])
        v_b = np.where(push, obj, np.where(occ_b >= 0, N_STATIC_VIEWS + occ_b, _BLOCK_VIEW[ter_b]))
        cells, views = self._cells, self._views
        cells[:, 0], cells[:, 1], cells[:, 2] = pos, front, b
        views[:, 0], views[:, 1], views[:, 2] = np.where(moved, 2, 3), v_front, np.where(movable, v_b, v_front)
        at = (self._cell0[:, None] + cells).ravel()
        new_items = s.view_items[(self._view0 + views).ravel()]
        if cfg.view_radius:
            seen = view_cells(cfg, s.robot)
            revealed[(self._cell0[:, None] + seen).ravel()] = True
            at = np.concatenate([at, (self._cell0[:, None] + seen).ravel()])
            new_items = np.concatenate([new_items, cell_items(s, self._all[:, None], seen)])

        done_ids = np.flatnonzero(done)
        final, stats = None, {}
        if done_ids.size:
            final = observe(s, done_ids)
            stats = dict(zip(EPISODE_KEYS, (goal[done_ids], s.steps[done_ids].copy(),
                                            s.n_movable[done_ids].copy(), s.n_immovable[done_ids].copy())))
            self.next_key[done_ids] = s.reset(done_ids, self.next_key[done_ids], self.belief)
        rewrite = np.union1d(done_ids, whole) if whole.size else done_ids
        return self._write(at, new_items, rewrite), reward, goal, truncated, done_ids, final, stats

    def evidence(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The last step's bumps that are evidence about movability, as (sub-env ids, pool rows,
        moved): every bumped object that moved, and every one that did not although the cell
        behind it was free (with a wall, the goal or another object behind it, a movable object
        stays too). A bump that moved nothing on an episode's last step is left out: its world is
        already reset."""
        hit = self.interaction_rows >= 0
        keep = hit & self.interaction_moved
        still = np.flatnonzero(hit & ~self.interaction_moved & ~self._done)
        behind = self._cell0[still] + self.state.robot[still] + 2 * self.deltas[self._actions[still]]
        keep[still[(self._terrain[behind] == FREE) & (self._occ[behind] < 0)]] = True
        ids = np.flatnonzero(keep)
        return ids, self.interaction_rows[ids], self.interaction_moved[ids]

    def _write(self, at: np.ndarray, new_items: np.ndarray, done_ids: np.ndarray) -> Any:
        """Bring the other buffer (last written two steps ago) up to date: the cells of the last
        step with their views then, then this step's cells; sub-envs reset (or whose every object
        view changed, ``done_ids``) since it was written are rewritten whole."""
        self.cur ^= 1
        buf, out, s = self.bufs[self.cur], self.buf_items[self.cur], self.state
        out[self._last_at] = self._last_items
        out[at] = new_items
        self._last_at, self._last_items = at, new_items
        stale = self.pending[self.cur]
        self.pending[self.cur], self.pending[1 - self.cur] = stale[:0], done_ids
        if stale.size or done_ids.size:
            ids = np.union1d(stale, done_ids)
            write_cells(buf, s, ids[:, None], ids[:, None],
                        np.broadcast_to(np.arange(self.cfg.cells), (ids.size, self.cfg.cells)))
        write_vectors(buf, s, slice(None), slice(None))
        return buf

    def images(self, indices: Sequence[int]) -> list[np.ndarray]:
        """RGB pictures of sub-envs ``indices``."""
        return [render_frame(self.state, int(i)) for i in indices]


_FRONT_VIEW = np.array([3, 1, 5])    # terrain FREE, WALL, GOAL in front (no object): robot, wall, robot on goal
_BLOCK_VIEW = np.array([2, 1, 4])    # terrain behind a blocked push (no object): -, wall, goal


def _pairs(a: Any, b: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """Matching arrays of two observations (dicts of arrays or arrays)."""
    return [(a[k], b[k]) for k in a] if isinstance(a, dict) else [(a, b)]
