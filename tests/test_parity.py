"""Parity with other people's code, each on data where the two should agree, with a stated
tolerance (docs/parity.md gives the results and why each tolerance is what it is):

- ``metrics.cpdag`` (Meek's rules) against causal-learn's ``dag2cpdag``: exact, 1000 random DAGs;
- ``active.bdeu`` and the exact posterior of ``active.Posterior`` against pgmpy's ``BDeu`` score:
  1e-9 relative;
- ``dagma-linear`` against the authors' ``dagma`` package: same thresholded graph, weights within
  5e-3 (measured: 1e-11 to 1.1e-3 on ER2 d = 10, n = 1000, graphs 0-4);
- ``golem-ev`` and ``golem-nv`` against gCastle's GOLEM (float32 torch): same graph, weights
  within 2e-3.

Each skips when its reference package is missing (all are in the ``dev`` extras).
"""
from __future__ import annotations

import logging
import math

import numpy as np
import pandas as pd
import pytest

from causalbench_sar import active, data, learners, metrics, universes


def er(d: int, graph_seed: int, n: int) -> np.ndarray:
    """er-linear data as ``causalbench generate er-linear:nodes=D,graph_seed=G --samples N`` draws it."""
    u = universes.get("er-linear", nodes=d, graph_seed=graph_seed)
    return u.sample(n, data.cell_seed(0, *universes.stream_keys(u.name, u.params), n, 0)).to_numpy()


def random_dag(rng: np.random.Generator, d: int) -> np.ndarray:
    adj = np.triu(rng.random((d, d)) < rng.uniform(0.1, 0.8), 1).astype(np.int8)
    perm = rng.permutation(d)
    return adj[np.ix_(perm, perm)]


# -- the CPDAG: Meek's rules against causal-learn -------------------------------------------------

def test_cpdag_equals_causallearn_dag2cpdag_on_1000_random_dags():
    pytest.importorskip("causallearn")
    from causallearn.graph.Dag import Dag
    from causallearn.graph.GraphNode import GraphNode
    from causallearn.utils.DAG2CPDAG import dag2cpdag

    from causalbench_sar.learners.causallearn_peer import to_adjacency

    rng = np.random.default_rng(0)
    undirected = 0
    for _ in range(1000):
        adj = random_dag(rng, int(rng.integers(2, 11)))
        nodes = [GraphNode(f"X{i}") for i in range(len(adj))]
        dag = Dag(nodes)
        for i, j in zip(*np.nonzero(adj)):
            dag.add_directed_edge(nodes[i], nodes[j])
        ours = metrics.cpdag(adj)
        np.testing.assert_array_equal(ours, to_adjacency(dag2cpdag(dag).graph))
        undirected += int((ours & ours.T).sum()) // 2
    print(f"\ncpdag: 1000 DAGs, d = 2..10, {undirected} undirected edges, all equal to causal-learn's")
    assert undirected > 1000, "too few undirected edges for the comparison to mean much"


# -- BDeu against pgmpy -------------------------------------------------------------------------

def _pgmpy_bdeu(frame: pd.DataFrame, levels: dict[str, int], ess: float):
    pytest.importorskip("pgmpy")
    from pgmpy.estimators import BDeu

    return BDeu(frame, equivalent_sample_size=ess, state_names={c: list(range(k)) for c, k in levels.items()})


def test_bdeu_family_score_equals_pgmpy():
    """300 random families (1-4 variables of 2-4 levels, 1-199 rows, ess 0.5, 1, 10). pgmpy 1.1.2
    counts with ``reindex=False`` and adds back the parent configurations never seen, but not the
    child states never seen: where a child state is absent and there are parents, its score lacks
    lnG(a_jk) for each such state and each parent configuration seen (pgmpy's bug; ours is the
    textbook sum over all q r cells). Those cases are checked to differ by exactly that."""
    from scipy.special import gammaln

    rng = np.random.default_rng(1)
    explained = 0
    for case in range(300):
        levels = {f"v{i}": int(rng.integers(2, 5)) for i in range(int(rng.integers(1, 5)))}
        names = list(levels)
        n = int(rng.integers(1, 200))
        frame = pd.DataFrame({c: rng.integers(0, k, n) for c, k in levels.items()})
        ess = [0.5, 1.0, 10.0][case % 3]
        child, parents = names[0], names[1:]
        q = math.prod(levels[p] for p in parents)
        code = np.ravel_multi_index(tuple(frame[p] for p in parents), [levels[p] for p in parents]) if parents \
            else np.zeros(n, np.int64)
        counts = np.zeros((q, levels[child]))
        np.add.at(counts, (code, frame[child].to_numpy()), 1)
        expected = _pgmpy_bdeu(frame, levels, ess).local_score(child, parents)
        absent = int((counts.sum(axis=0) == 0).sum()) if parents else 0
        if absent:
            explained += 1
            expected += absent * int((counts.sum(axis=1) > 0).sum()) * gammaln(ess / counts.size)
        assert active.bdeu(counts, ess) == pytest.approx(expected, rel=1e-9)
    print(f"\nbdeu: 300 families, equal to pgmpy's to 1e-9; {explained} differ by pgmpy's unseen child states")
    assert 0 < explained < 100


def test_exact_posterior_equals_pgmpy_scores_of_every_hypothesis():
    """active.Posterior from its sufficient statistics against pgmpy scoring the raw rows: the
    features' DAGs on every object seen, the target's parent sets on the pushes, each normalised
    over the hypotheses."""
    pytest.importorskip("pgmpy")
    from pgmpy.models import DiscreteBayesianNetwork

    rng = np.random.default_rng(2)
    flevels, ess = [2, 3, 2], 1.0
    features = [f"f{i}" for i in range(len(flevels))]
    post = active.Posterior(flevels + [2], target=3, ess=ess)
    seen = pd.DataFrame({f: rng.integers(0, k, 80) for f, k in zip(features, flevels)})
    seen["f2"] = (seen["f0"] + (rng.random(80) < 0.2)) % 2          # a dependence to find
    pushed = seen.sample(30, random_state=3).reset_index(drop=True)
    pushed["target"] = ((pushed["f0"] == 1) ^ (rng.random(30) < 0.1)).astype(int)
    for row in seen.itertuples(index=False):
        post.see(post.config(np.array(row)))
    for row in pushed.itertuples(index=False):
        post.push(post.config(np.array(row[:3])), int(row[3]))

    score = _pgmpy_bdeu(seen, dict(zip(features, flevels)), ess)
    logp = []
    for dag in active.dags(len(features)):
        model = DiscreteBayesianNetwork([(features[i], features[j]) for i, j in zip(*np.nonzero(dag))])
        model.add_nodes_from(features)
        logp.append(score.score(model))
    logp = np.array(logp)
    np.testing.assert_allclose(post.feature_log_posterior(), logp - np.logaddexp.reduce(logp), rtol=1e-9)

    target = _pgmpy_bdeu(pushed, dict(zip(features, flevels)) | {"target": 2}, ess)
    logp = np.array([target.local_score("target", [features[k] for k in range(3) if m >> k & 1])
                     for m in active.parent_sets(3)])
    np.testing.assert_allclose(post.target_log_posterior(), logp - np.logaddexp.reduce(logp), rtol=1e-9)


# -- DAGMA against the authors' package ----------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("graph_seed", range(5))
def test_dagma_linear_matches_the_authors_package(graph_seed, monkeypatch):
    """The authors' DagmaLinear with our defaults (the paper's) and the diagonal excluded (they
    leave it to h to hold self-loops at 0; ours holds it by a mask, so this is the same problem)."""
    pytest.importorskip("dagma")
    monkeypatch.setenv("TQDM_DISABLE", "1")  # its progress bar
    from dagma.linear import DagmaLinear

    X = er(10, graph_seed, 1000)
    ours = learners.get("dagma-linear").fit(X)
    theirs = DagmaLinear(loss_type="l2").fit(
        X.copy(), lambda1=0.03, w_threshold=0.0, T=5, mu_init=1.0, mu_factor=0.1, s=[1.0, 0.9, 0.8, 0.7, 0.6],
        warm_iter=30000, max_iter=60000, lr=3e-4, checkpoint=1000, beta_1=0.99, beta_2=0.999,
        exclude_edges=tuple((i, i) for i in range(10)))
    print(f"\ndagma-linear, ER2 d = 10, n = 1000, graph {graph_seed}: max |dW| = "
          f"{np.abs(ours.weights_ - theirs).max():.1e}, {int(ours.adjacency_.sum())} edges")
    np.testing.assert_allclose(ours.weights_, theirs, atol=5e-3)
    np.testing.assert_array_equal(ours.adjacency_, (np.abs(theirs) >= 0.3).astype(np.int8))


# -- GOLEM against gCastle -----------------------------------------------------------------------

def _gcastle_golem(X: np.ndarray, *, lambda1: float, equal_variances: bool, num_iter: int,
                   B_init: np.ndarray | None = None) -> np.ndarray:
    """gCastle's GOLEM (torch, float32, one thread) on column-centred X, as the GOLEM authors'
    code centres it (gCastle does not); its W before thresholding."""
    pytest.importorskip("castle")
    import torch

    logging.disable(logging.INFO)  # gCastle logs its backend and every checkpoint at INFO
    dtype = torch.get_default_dtype()  # importing castle.algorithms sets float64 for the process
    try:
        from castle.algorithms import GOLEM

        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            model = GOLEM(B_init=B_init, lambda_1=lambda1, lambda_2=5.0, equal_variances=equal_variances,
                          learning_rate=1e-3, num_iter=num_iter, checkpoint_iter=None, graph_thres=0.3)
            model.learn(X - X.mean(axis=0))
        finally:
            torch.set_num_threads(threads)
    finally:
        logging.disable(logging.NOTSET)
        torch.set_default_dtype(dtype)
    return np.asarray(model.weight_causal_matrix, dtype=np.float64)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::causalbench_sar.learners.NotConvergedWarning")  # 3000 steps: still moving
@pytest.mark.parametrize("variant, graph_seed", [("ev", 0), ("ev", 1), ("nv", 0)])
def test_golem_matches_gcastle(variant, graph_seed):
    X = er(5, graph_seed, 500)
    steps = 3000
    ours = learners.get(f"golem-{variant}", num_iter=steps).fit(X)
    W = _gcastle_golem(X, lambda1=2e-2, equal_variances=True, num_iter=steps)
    if variant == "nv":  # GOLEM-NV starts from the GOLEM-EV solution, as the paper does
        W = _gcastle_golem(X, lambda1=2e-3, equal_variances=False, num_iter=steps, B_init=W.astype(np.float32))
    print(f"\ngolem-{variant}, ER2 d = 5, n = 500, graph {graph_seed}, {steps} steps: max |dW| = "
          f"{np.abs(ours.weights_ - W).max():.1e}, {int(ours.adjacency_.sum())} edges")
    np.testing.assert_allclose(ours.weights_, W, atol=2e-3)
    np.testing.assert_array_equal(ours.adjacency_, (np.abs(W) >= 0.3).astype(np.int8))

