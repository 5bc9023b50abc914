"""Universe families: builders that make a universe's variable list from its parameters.

A universe file naming ``family = "NAME"`` has its ``[params]`` handed to ``FAMILIES[NAME]``,
which returns the fields to merge into the file's table (``variables``, and for real data
``table`` and ``table_graph``, see ``datasets``). ``universes.build`` consults this registry; a
new family is one entry here.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import networkx as nx
import numpy as np

from . import data, datasets, networks
from .errors import InputError
from .universes import MAX_VARIABLES


def _int_param(params: dict, key: str, low: int, where: str, high: int | None = None) -> int:
    value = params[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        expected = f"an integer >= {low}" if high is None else f"an integer in {low}..{high}"
        raise InputError(f"{where}: parameter {key} must be {expected}, got {value!r}")
    return value


def _scaling(params: dict, where: str) -> dict:
    """Fig 8: k uniform nodes, Node_1 += Node_0, the rest independent."""
    k = _int_param(params, "nodes", 2, where, MAX_VARIABLES)
    variables = [{"name": f"Node_{i}", "kind": "continuous", "distribution": {"kind": "uniform"}} for i in range(k)]
    variables[1] = {"name": "Node_1", "kind": "continuous",
                    "mechanism": {"kind": "linear-gaussian", "parents": ["Node_0"], "weights": [1.0],
                                  "noise": {"kind": "uniform"}}}
    return {"variables": variables}


def _er_linear(params: dict, where: str) -> dict:
    """The NOTEARS benchmark SEM: ER or SF graph, weights uniform on +-[0.5, 2], noise scale 1;
    with the parameter ``scm = "iscm"`` (a universe file that lists it, such as ``er-iscm``) the
    same graph and weights internally standardised (``standardized_scm``)."""
    d = _int_param(params, "nodes", 2, where, MAX_VARIABLES)
    k = params["edges_per_node"]
    if isinstance(k, bool) or not isinstance(k, (int, float)) or not 0 < k < math.inf:
        raise InputError(f"{where}: parameter edges_per_node must be a number > 0, got {k!r}")
    if params["graph"] not in ("ER", "SF"):
        raise InputError(f"{where}: parameter graph must be ER or SF, got {params['graph']!r}")
    if params["graph"] == "ER":  # round(k d) edges of the d (d - 1) / 2 a DAG can hold
        edges, most, what = int(round(k * d)), d * (d - 1) // 2, "edges in all"
    else:  # each node attaches to round(k) earlier ones
        edges, most, what = int(round(k)), d - 1, "parents per node"
    if edges > most:
        raise InputError(f"{where}: parameter edges_per_node={k:g} asks for {edges} {what}; an {params['graph']} "
                         f"graph on {d} nodes holds at most {most}")
    _int_param(params, "graph_seed", 0, where)
    noises = {"gauss": {"kind": "normal"}, "exp": {"kind": "exponential"}, "gumbel": {"kind": "gumbel"}}
    if params["noise"] not in noises:
        raise InputError(f"{where}: parameter noise must be one of {list(noises)}, got {params['noise']!r}")
    r = np.random.default_rng(data.cell_seed(int(params["graph_seed"]), "er-linear-graph", d, k, params["graph"]))
    if params["graph"] == "ER":
        und = nx.gnm_random_graph(d, edges, seed=int(r.integers(2**31)))
    else:
        und = nx.barabasi_albert_graph(d, max(1, edges), seed=int(r.integers(2**31)))
    order = r.permutation(d)  # a random causal order; edges point from earlier to later
    rank = np.argsort(order)
    parents: dict[int, list[int]] = {j: [] for j in range(d)}
    for a, b in und.edges():
        src, dst = (a, b) if rank[a] < rank[b] else (b, a)
        parents[dst].append(src)
    scm = params.get("scm", "raw")
    if scm not in SCMS:
        raise InputError(f"{where}: parameter scm must be one of {list(SCMS)}, got {scm!r}")
    weights = {}
    for j in range(d):  # drawn in node order whatever scm is, so that every scm has the same graph and signs
        if parents[j]:
            weights[j] = r.uniform(0.5, 2.0, len(parents[j])) * r.choice([-1.0, 1.0], len(parents[j]))
    scales = np.ones(d)
    if scm == "iscm":
        weights, scales = standardized_scm(parents, weights, order, NOISE_VARIANCE[params["noise"]])
    variables = []
    for j in range(d):
        noise = {**noises[params["noise"]], **({NOISE_SCALE[params["noise"]]: float(scales[j])} if scm != "raw" else {})}
        if not parents[j]:
            variables.append({"name": f"X{j}", "kind": "continuous", "distribution": noise})
            continue
        variables.append({"name": f"X{j}", "kind": "continuous",
                          "mechanism": {"kind": "linear-gaussian", "parents": [f"X{p}" for p in sorted(parents[j])],
                                        "weights": list(weights[j]), "noise": noise}})
    return {"variables": variables}


SCMS = ("raw", "iscm")
"""The er-linear family's weight designs (parameter ``scm``): ``raw``, the NOTEARS benchmark's
(weights uniform on +-[0.5, 2], noise scale 1; variances grow down the causal order), and
``iscm``, the same graph and weights internally standardised (Ormaniec et al. 2024)."""
NOISE_VARIANCE = {"gauss": 1.0, "exp": 1.0, "gumbel": math.pi ** 2 / 6}
"""The variance of each noise kind at scale 1 (normal std 1, exponential scale 1, Gumbel scale 1)."""
NOISE_SCALE = {"gauss": "std", "exp": "scale", "gumbel": "scale"}
"""The distribution argument that scales each noise kind."""


def standardized_scm(parents: dict[int, list[int]], weights: dict[int, np.ndarray], order: np.ndarray,
                     noise_variance: float) -> tuple[dict[int, np.ndarray], np.ndarray]:
    """The internally standardised SCM (iSCM, Ormaniec, Sussex, Lorch, Schoelkopf and Krause 2024,
    "Standardizing structural causal models") of a linear SEM, in closed form.

    Each variable is divided by its population standard deviation as it is generated, so its
    children see a unit-variance parent: in causal order, with the covariance ``S`` of the
    variables already standardised, ``X_j = (w_j . X_pa(j) + e_j) / s_j`` where
    ``s_j^2 = w_j' S[pa, pa] w_j + Var(e_j)``. This is again a linear SEM with weights ``w_j / s_j``
    and noise scale ``1 / s_j`` (times the noise kind's scale-1 standard deviation), returned as
    (weights per node, noise scale per node); every variable then has variance 1, so no variance
    grows down the causal order, and R^2 does not accumulate along it (the iSCM's point).
    """
    d = len(order)
    cov = np.zeros((d, d))
    out, scales = {}, np.ones(d)
    for j in order:
        pa = sorted(parents[j])
        w = weights.get(j, np.zeros(0))
        explained = float(w @ cov[np.ix_(pa, pa)] @ w) if pa else 0.0
        s = math.sqrt(explained + noise_variance)
        scales[j] = 1.0 / s
        if pa:
            out[j] = w / s
            cov[j, :] = out[j] @ cov[pa, :]  # Cov(X_j, X_k) for every k generated so far
            cov[:, j] = cov[j, :]
        cov[j, j] = 1.0
    return out, scales


FAMILIES: dict[str, Callable[[dict, str], dict]] = {
    "scaling": _scaling,
    "er-linear": _er_linear,
    "dataset": datasets.family,
    "network": networks.family,
}

PATHS: dict[str, Callable[[Mapping[str, Any]], tuple[str, ...]]] = {
    "dataset": lambda params: datasets.PATHS,
    "network": networks.file_params,
}
"""Per family, the parameters of ``params`` that name files (a network's ``network`` only when
it is a file, not a shipped name); ``universes.build`` reads a relative one from the universe
file's folder (the parameter keeps its text as written, so moving the folder keeps the
universe's seeds)."""
