"""The active world: one dataset of pushes per task (``run_task``), its rows for a ``runs`` store.

The camera shows a pool of M objects, each an independent draw of a universe's observed variables;
the target (movability) of an object shows only once it is pushed. Each step a strategy
(``strategies.STRATEGIES``) picks one object, the robot pushes it and sees the target, and the pushed
object is replaced by a fresh draw, which the camera sees. The objects of dataset k are one seeded
stream, ``cell_seed(root, "active-objects", universe, params, k, block)`` in blocks of ``BLOCK`` draws,
shared by every strategy (common random numbers: strategies are compared paired by dataset) and
independent of the pool size and the number of pushes.

After each push the learned graph is the posterior's MAP graph (ties: the one with fewest edges) and
two beliefs P(movable | configuration) are scored against the truth (mean |p - truth| over every
configuration of the features, each counted once): ``belief_error``, the digital mind's rule
(``rl.agents.mind.MovabilityBelief``: Beta(1, 1) means over the configurations of the MAP graph's parents of
the target), and ``belief_error_bayes``, the posterior predictive (the BDeu predictive averaged over
graphs by their posterior).

Not done: the features' DAG beyond 4 features (no approximation, such as a bootstrap ensemble of a
bank learner, is built), more than 10 features, continuous features, and a target with children in
the true graph (all are InputErrors, or NaN for the whole graph's SHD).
"""
from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pandas as pd

from .. import data, metrics, universes
from ..errors import InputError
from .posterior import Posterior, entropy, first_max
from .strategies import choose

BLOCK = 64


@dataclass(frozen=True)
class Task:
    """One (universe, strategy, dataset replicate): ``pushes`` pushes from a pool of ``pool``."""

    root: int
    universe: str
    universe_params: str
    strategy: str
    replicate: int
    pool: int
    pushes: int
    target: str
    ess: float

    def key(self, t: int) -> str:
        """The stored cell of the state after t pushes."""
        return (f"{self.universe}{self.universe_params}|{self.strategy}|pool={self.pool}|ess={self.ess:g}"
                f"|replicate={self.replicate}|pushes={t}")


@dataclass(frozen=True)
class World:
    """A universe as the active world needs it: its feature columns, its true graph over the observed
    columns, and per configuration of the features (``itertools.product`` order of their levels) the
    true P(target = 1 | configuration) and the probability of meeting it (``frequencies``)."""

    universe: universes.Universe
    features: list[str]
    truth: np.ndarray
    p_true: np.ndarray
    frequencies: np.ndarray


MAX_JOINT = 1 << 16  # joint assignments of every variable (hidden ones included) enumerated for the frequencies


def config_frequencies(u: universes.Universe, features: list[str]) -> np.ndarray:
    """The exact probability of each configuration of ``features`` under ``u``: the joint of every
    variable (hidden ones included), prod_v P(v | parents) in topological order (a root's ``probs``
    or uniform levels, a binary mechanism's ``p_one``), summed over everything but the features."""
    names = list(u.order)
    variables = [u.variable(n) for n in names]
    if any(v.kind == "continuous" for v in variables):
        raise InputError(f"active: universe {u.name} has a continuous hidden variable; the frequencies of the "
                         "configurations are computed exactly over discrete variables only")
    size = math.prod(v.levels for v in variables)
    if size > MAX_JOINT:
        raise InputError(f"active: universe {u.name} has {size} joint assignments; at most {MAX_JOINT} are enumerated")
    values = np.array(list(itertools.product(*(range(v.levels) for v in variables))), dtype=np.int64)
    prob = np.ones(len(values))
    for i, v in enumerate(variables):
        if v.mechanism is None:
            prob *= (np.asarray(v.probs) if v.probs is not None else np.full(v.levels, 1 / v.levels))[values[:, i]]
        else:
            p1 = v.mechanism.p_one(values[:, [names.index(q) for q in v.parents]].astype(float))
            prob *= np.where(values[:, i] == 1, p1, 1 - p1)
    cols = [names.index(f) for f in features]
    code = np.ravel_multi_index(tuple(values[:, cols].T), tuple(u.levels[f] for f in features))
    return np.bincount(code, prob, math.prod(u.levels[f] for f in features))


@lru_cache(maxsize=16)
def world(name: str, params: str, target: str) -> World:
    """The ``World`` of a universe (``params`` its resolved parameters as JSON), checked for what the
    exact posterior needs."""
    u = universes.get(name, **json.loads(params))
    if target not in u.observed:
        raise InputError(f"--target {target}: not an observed variable of {name}; expected one of {u.observed}")
    if any(k == "continuous" for k in u.kinds.values()):
        raise InputError(f"active: universe {name} has continuous variables; the exact posterior needs discrete ones")
    truth = u.true_adjacency()
    t = u.observed.index(target)
    Posterior([u.levels[c] for c in u.observed], t)  # the sizes it can enumerate
    if truth[t].any():
        raise InputError(f"active: in {name} the target {target} has children; the hypotheses are target-sink DAGs")
    features = [c for c in u.observed if c != target]
    grid = pd.DataFrame(list(itertools.product(*(range(u.levels[c]) for c in features))), columns=features)
    return World(u, features, truth, u.probability(target, grid), config_frequencies(u, features))


def _objects(task: Task) -> Iterator[tuple[np.ndarray, int]]:
    """The dataset's objects in order: (feature values, target), drawn in seeded blocks."""
    w = world(task.universe, task.universe_params, task.target)
    for block in itertools.count():
        seed = data.cell_seed(task.root, "active-objects", *universes.stream_keys(task.universe, task.universe_params),
                              task.replicate, block)
        df = w.universe.sample(BLOCK, seed)
        yield from zip(df[w.features].to_numpy(), df[task.target].to_numpy())


BELIEF_COLUMNS = {"mind": "belief_error", "bayes": "belief_error_bayes"}
"""The stored column of each belief's unweighted error; its weighted error is the column + ``WEIGHTED``."""
WEIGHTED = "_weighted"


def belief_errors(mind: np.ndarray, bayes: np.ndarray, w: World) -> dict[str, float]:
    """Each belief's error against the truth: unweighted, the mean of |p_c - truth_c| over the
    configurations (each counted once), and weighted, sum_c f_c |p_c - truth_c| with f_c the
    probability of meeting configuration c (``World.frequencies``): the expected error on the next
    object met."""
    out = {}
    for belief, col in zip((mind, bayes), BELIEF_COLUMNS.values()):
        err = np.abs(belief - w.p_true)
        out[col], out[col + WEIGHTED] = float(err.mean()), float(err @ w.frequencies)
    return out


def world_seed(task: Task) -> int:
    """The id of the dataset's stream of objects (its first block's seed), the same for every strategy."""
    keys = universes.stream_keys(task.universe, task.universe_params)
    return data.seed_id(data.cell_seed(task.root, "active-objects", *keys, task.replicate, 0))


def run_task(task: Task) -> list[dict[str, Any]]:
    """Run one dataset: the pool, then ``pushes`` pushes chosen by the strategy; one row per number
    of pushes (0 to ``pushes``) with the MAP graph's SHD (NaN beyond ``MAX_DAG_FEATURES`` features),
    its SHD on the edges into the target (the part that pushes inform: the features' edges are
    learned from what the camera sees, the same for every strategy), both belief errors, the
    entropy of the target's parent sets and the probability of the MAP set, and the object pushed
    (a pure function of the task)."""
    w = world(task.universe, task.universe_params, task.target)
    u, truth = w.universe, w.truth
    post = Posterior([u.levels[c] for c in u.observed], u.observed.index(task.target), task.ess)
    rng = data.rng(data.cell_seed(task.root, "active-strategy", *universes.stream_keys(task.universe,
                                  task.universe_params), task.strategy, task.replicate))
    stream = _objects(task)
    pool_c, pool_m = np.zeros(task.pool, np.int64), np.zeros(task.pool, np.int64)
    for i in range(task.pool):
        x, m = next(stream)
        pool_c[i], pool_m[i] = post.config(x), m
        post.see(pool_c[i])
    shd: dict[tuple[int, int], float] = {}
    seed = world_seed(task)
    rows = []
    pushed, moved = -1, -1
    for t in range(task.pushes + 1):
        if t:
            i = choose(task.strategy, post, pool_c, rng)
            pushed, moved = int(pool_c[i]), int(pool_m[i])
            post.push(pushed, moved)
            x, m = next(stream)
            pool_c[i], pool_m[i] = post.config(x), m
            post.see(pool_c[i])
        (logp,), (p,), (mind,), (bayes,) = post.beliefs(post.tried, post.moved)
        h = first_max(post.feature_log_posterior()) if post.dags is not None else -1
        if (h, p) not in shd:
            shd[h, p] = metrics.evaluate(truth, post.graph(h, p), with_sid=False)["shd"] if h >= 0 else math.nan
        into = post.graph(None, p)[:, post.target]
        parents = [u.observed[i] for i in np.flatnonzero(into)]
        rows.append({"cell": task.key(t), "universe": task.universe, "universe_params": task.universe_params,
                     "learner": task.strategy, "learner_params": "{}", "pool": task.pool, "n": t,
                     "replicate": task.replicate, "restart": 0, "seed": seed, "error": "", "shd": shd[h, p],
                     "shd_target": float((into != truth[:, post.target]).sum()),
                     **belief_errors(mind, bayes, w),
                     "entropy": float(entropy(np.exp(logp))), "map_probability": float(np.exp(logp[p])),
                     "map_parents": ",".join(parents), "pushed": pushed, "moved": moved})
    return rows
