"""A universe family's sortability, measured per n over random graphs: the artefact check of a
data generator before anything is fitted (Reisach, Seiler and Weichwald 2021, "Beware of the
simulated DAG!"; Reisach et al. 2023, "A scale-invariant sorting criterion").

``over_graphs`` draws one dataset per (graph, n): graph g is the universe with ``graph_seed = g``
when the universe has that parameter (so the interval is over graphs and their data), otherwise
dataset replicate g of the one graph. Each value is ``metrics.sortability`` of that dataset;
``summary`` gives per n the mean and Student's t 95% interval over the graphs. Sortability is
reported per n, never averaged over n: at tiny n the estimate sits near 0.5 by noise and would
hide a high value at the n a learner is judged at.
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from . import data, metrics, stats, universes
from .errors import InputError, expect_int

SCORES = ("var_sortability", "r2_sortability")
GRAPH_PARAM = "graph_seed"
MAX_GRAPHS = 1000


def over_graphs(name: str, params: dict[str, Any], samples: Sequence[int], graphs: int, *, seed: int = 0,
                standardize: bool = False) -> pd.DataFrame:
    """One row per (graph, n): ``graph``, ``n`` and the two sortabilities of a dataset of n rows.

    Graph g is ``universes.get(name, **params, graph_seed=g)`` when the universe has a
    ``graph_seed`` parameter (and ``params`` does not fix it), else the universe itself; its data
    come from ``data.cell_seed(seed, "sortability", universe, params, g, n)``. ``standardize``
    measures the data with columns scaled to unit variance (what ``--standardize`` gives the
    learners): R^2 is unchanged by scaling, and the variances are then all 1, so var-sortability
    measures rounding only and is reported as NaN.
    """
    expect_int("--graphs", graphs)
    if graphs > MAX_GRAPHS:
        raise InputError(f"--graphs {graphs}: more than the limit of {MAX_GRAPHS}")
    base = universes.get(name, **params)
    vary = GRAPH_PARAM in base.params and GRAPH_PARAM not in params
    rows = []
    for g in range(graphs):
        u = universes.get(name, **{**params, GRAPH_PARAM: g}) if vary else base
        truth = u.true_adjacency()
        for n in samples:
            u.check_samples(n, "--samples")
            X = u.sample(n, data.cell_seed(seed, "sortability", *universes.stream_keys(u.name, u.params), g, n))
            x = X.to_numpy(dtype=float)
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                scores = metrics.sortability(x, truth)
            if standardize:
                scores["var_sortability"] = math.nan
            rows.append({"graph": g, "n": int(n), **scores})
    return pd.DataFrame(rows, columns=["graph", "n", *SCORES])


def summary(rows: pd.DataFrame, level: float = 0.95) -> pd.DataFrame:
    """Per n and score (an ``over_graphs`` table): ``mean``, ``ci_low``, ``ci_high`` (Student's t
    over the graphs at ``level``) and ``graphs`` (those with a value), and ``covers_half``: whether
    the interval includes 0.5, chance."""
    out = []
    for n, g in rows.groupby("n", sort=True):
        for score in SCORES:
            v = g[score].to_numpy(dtype=float)
            mean, low, high = stats.t_interval(v, level)
            out.append((int(n), score, mean, low, high, int(np.isfinite(v).sum()), bool(low <= 0.5 <= high)))
    return pd.DataFrame(out, columns=["n", "score", "mean", "ci_low", "ci_high", "graphs", "covers_half"])
