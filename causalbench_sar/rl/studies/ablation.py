"""Belief ablation: a trained model evaluated with its movability belief replaced.

If a policy uses the belief channel, replacing the belief with a wrong one must cost it; if it
scores the same under every belief, it ignores the channel and discovery quality cannot show in
its outcome. ``BELIEFS``, each a function of a table of P(movable) per object type (along its last
axis; in a site world the episode's table, after every push for the online agent):

* ``true``: the belief the run was trained with (the true mechanism for oracle, the learned
  table for learned, the mind's last belief or the episode's posterior for online);
* ``uniform``: 0.5 for every object (no knowledge);
* ``inverted``: ``1 - p``;
* ``shuffled``: each object type shows the belief of the next type (type ``t`` takes
  ``p[(t + 1) mod K]``, a cyclic shift, so no type keeps its own value unless all agree);
  continuous features (no types): a fixed random permutation of the pool rows.

``evaluate_run`` plays ``episodes`` fixed-seed episodes (``evaluation.EVAL_SEED0 + i``, the seeds
of every evaluation) and returns the scores with 95% intervals over episodes; ``ablate`` does so
for every belief and adds the differences from ``true`` paired by episode.
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ... import runs, stats
from ...errors import InputError, expect_int
from ..agents import evaluation as evaluation_
from ..agents import mind as mind_
from ..agents import policy as policy_
from ..agents import spec as spec_
from ..agents import train as train_
from ..world.pool import ObjectPool, pool_belief
from ..world.batch import SARBatch

BELIEFS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "true": lambda p: p,
    "uniform": lambda p: np.full_like(p, 0.5),
    "inverted": lambda p: 1.0 - p,
    "shuffled": lambda p: np.roll(p, -1, axis=-1),
}
"""Belief replacements by name: a table of P(movable) per type (last axis) -> the table shown."""


def replaced(pool: ObjectPool, p: np.ndarray, belief: str) -> np.ndarray:
    """The per-pool-row belief shown in place of the per-row belief ``p`` under ``BELIEFS[belief]``
    (types' table in and out; a row permutation for ``shuffled`` without types)."""
    if pool.types is None:
        return p[np.random.default_rng(0).permutation(len(p))] if belief == "shuffled" else BELIEFS[belief](p)
    table = np.full(pool.n_types, 0.5)
    table[pool.types] = p
    return BELIEFS[belief](table)[pool.types]


def load_run(run_dir: str | Path, model: bool = True) -> tuple[spec_.RLSpec, Any, Any]:
    """The spec, trained model (None without ``model``) and training belief of an RL run
    directory (one-line InputError when it is not one, or holds no model yet)."""
    run_dir = Path(run_dir)
    if not (run_dir / runs.MANIFEST).exists():
        raise InputError(f"{run_dir}: not a run directory (no {runs.MANIFEST})")
    manifest = runs.read_manifest(run_dir)
    if manifest.get("kind") != train_.KIND:
        raise InputError(f"{run_dir}: not an RL run (kind {manifest.get('kind')!r}); give one of a "
                         "collection's runs/<name> folders")
    if model and not (run_dir / train_.MODEL).exists():
        raise InputError(f"{run_dir}: no trained model ({train_.MODEL}) yet")
    spec = spec_.RLSpec.from_dict(manifest["spec"])
    belief, _ = train_.build_belief(spec)
    mind = restored_mind(run_dir, spec)
    if mind is not None:
        belief = mind.belief_
    policy = policy_.load_model(spec, run_dir / train_.MODEL) if model else None
    return spec, policy, belief


def belief_error(run_dir: str | Path) -> float:
    """The mean absolute error of a run's trained-with belief over the objects of its world:
    ``mean_i |p(row_i) - P_true(movable | row_i)|`` over the env's pool rows (objects drawn as
    the episodes draw them). 0 for the oracle, NaN for an agent without a belief channel and in a
    site world (the belief there is the episode's, not one table)."""
    spec, _, belief = load_run(run_dir, model=False)
    if spec.observation_mode != "full" or spec.mechanisms:
        return float("nan")
    return _pool_error(spec)(belief)


def _pool_error(spec: spec_.RLSpec) -> Callable[[Any], float]:
    """``belief_error`` of a belief in the run's world: its mean |p - truth| over the pool rows."""
    pool = SARBatch(1, **spec.env_options()).pool
    truth = pool_belief(pool, mind_.oracle_belief(spec.universe)).astype(np.float64)
    return lambda belief: float(np.abs(pool_belief(pool, belief).astype(np.float64) - truth).mean())


def pushes_to_belief(run_dir: str | Path, threshold: float = 0.05) -> float:
    """How many recorded pushes the online mind needed to know movability: the first length n of
    its record, on the grid 8, 16, ..., 256 (steps of 8), then 512, 1024, ... (and the whole
    record), from which a mind refitted on
    the first n rows has ``belief_error`` below ``threshold`` at n and at every longer length;
    NaN if never, or for a run that is not online or has no record yet."""
    spec = spec_.RLSpec.from_dict(runs.read_manifest(run_dir)["spec"])
    mind = restored_mind(run_dir, spec)
    if mind is None:
        return float("nan")
    record, error = mind.data(), _pool_error(spec)
    total = len(record)
    grid = sorted({*range(8, min(total, 256) + 1, 8), *(2 ** k for k in range(9, max(9, total.bit_length()))),
                   total} - {0})
    below = []
    for n in grid:
        part = mind_.DigitalMind(mind.names, list(mind.levels.values()), learner=spec.learner,
                                 learner_params=dict(spec.learner_params))
        part.record(record[list(mind.names)].to_numpy()[:n], record[mind_.TARGET].to_numpy()[:n] == 1)
        below.append(error(part.fit()) < threshold)
    later = [n for i, n in enumerate(grid) if all(below[i:])]
    return float(later[0]) if later else float("nan")


def restored_mind(run_dir: str | Path, spec: spec_.RLSpec) -> mind_.DigitalMind | None:
    """An online run's digital mind refitted on its saved interaction record (its last belief
    and learned graph); None for other agents or before the first checkpoint."""
    path = Path(run_dir) / train_.MIND
    if spec.agent != "online" or not path.exists():
        return None
    mind = mind_.DigitalMind(*mind_.feature_names(spec.universe), learner=spec.learner,
                             learner_params=dict(spec.learner_params))
    mind.restore(path)
    mind.fit()
    return mind


def play_with(spec: spec_.RLSpec, model: Any, belief: Any, episodes: int, *, shifted: bool = False,
              view: Callable[[np.ndarray], np.ndarray] | None = None,
              deterministic: bool | None = None) -> dict[str, np.ndarray]:
    """``episodes`` fixed-seed episodes of ``model`` in the run's world (``shifted``: its shifted
    world) with the per-row ``belief`` (any ``pool_belief`` format), or for an episode belief
    the table function ``view``."""
    batch = SARBatch(episodes, belief=belief, **spec.env_options(shifted=shifted))
    batch.state.view = view
    seeds = [evaluation_.EVAL_SEED0 + i for i in range(episodes)]
    det = spec.eval_deterministic if deterministic is None else deterministic
    with train_.torch_threads(1):
        return evaluation_.play(model, batch, seeds, deterministic=det)


def _play(run_dir: str | Path, belief: str, episodes: int,
          deterministic: bool | None) -> tuple[spec_.RLSpec, dict[str, np.ndarray]]:
    """The run's spec and its model's ``episodes`` fixed-seed episodes with the belief replaced."""
    if belief not in BELIEFS:
        raise InputError(f"--belief: expected one of {', '.join(BELIEFS)}, got {belief!r}")
    expect_int("--episodes", episodes, 1)
    spec, model, trained = load_run(run_dir)
    if spec.observation_mode != "full":
        raise InputError(f"{run_dir}: the {spec.agent!r} agent has no belief channel to replace")
    if spec.mechanisms:
        return spec, play_with(spec, model, None, episodes, view=BELIEFS[belief], deterministic=deterministic)
    pool = SARBatch(1, **spec.env_options()).pool
    shown = replaced(pool, pool_belief(pool, trained).astype(np.float64), belief)
    return spec, play_with(spec, model, lambda _features: shown, episodes, deterministic=deterministic)


def _per_episode(played: dict[str, np.ndarray], max_steps: int) -> dict[str, np.ndarray]:
    return {"mgr": played["goal_reached"].astype(np.float64), "mtt": played["steps"] / max_steps,
            "mmi": played["movable_interactions"].astype(np.float64),
            "mii": played["immovable_interactions"].astype(np.float64)}


def evaluate_run(run_dir: str | Path, belief: str = "true", *, episodes: int = 256,
                 deterministic: bool | None = None) -> dict[str, Any]:
    """Evaluate a run's model on ``episodes`` fixed-seed episodes with its belief replaced by
    ``BELIEFS[belief]``; returns ``mgr``/``mtt``/``mmi``/``mii`` with ``*_low``/``*_high`` 95%
    intervals over episodes (Wilson for MGR, t for the others) and the settings used."""
    spec, played = _play(run_dir, belief, episodes, deterministic)
    out: dict[str, Any] = {"run": str(run_dir), "agent": spec.agent, "belief": belief, "episodes": episodes,
                           **evaluation_.episode_scores(played, spec.max_steps)}
    _, out["mgr_low"], out["mgr_high"] = stats.proportion_interval(int(played["goal_reached"].sum()), episodes)
    for key, values in _per_episode(played, spec.max_steps).items():
        if key != "mgr":
            _, out[f"{key}_low"], out[f"{key}_high"] = stats.t_interval(values)
    return out


def ablate(run_dir: str | Path, episodes: int) -> dict[str, float]:
    """The belief ablation of one run as the columns of its summary row: for every belief of
    ``BELIEFS``, ``ablation_<belief>_<m>`` for m in mgr, mtt, mii with ``_low``/``_high`` 95%
    intervals over the episodes (Wilson for MGR, t otherwise), and for every replaced belief the
    difference from ``true`` paired by episode (the same seeds), ``ablation_<belief>_d<m>`` with its
    t interval: what one trained model's ablation is judged on."""
    out: dict[str, float] = {}
    per = {}
    for belief in BELIEFS:
        spec, played = _play(run_dir, belief, episodes, None)
        per[belief] = _per_episode(played, spec.max_steps)
        for m in ("mgr", "mtt", "mii"):
            x = per[belief][m]
            interval = (stats.proportion_interval(int(x.sum()), len(x)) if m == "mgr" else stats.t_interval(x))
            out[f"ablation_{belief}_{m}"], out[f"ablation_{belief}_{m}_low"], out[f"ablation_{belief}_{m}_high"] = (
                float(x.mean()), *interval[1:])
            if belief != "true":
                d = stats.paired_difference(x, per["true"][m])
                out[f"ablation_{belief}_d{m}"], out[f"ablation_{belief}_d{m}_low"], out[f"ablation_{belief}_d{m}_high"] = d
    return out
