"""The shared learner plumbing in learners/base.py: the one-BLAS-thread context, check_data, and
the step from W to the returned graph (threshold rule, required edges, DAG outputs)."""
import re
from typing import ClassVar

import networkx as nx
import numpy as np
import pandas as pd
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from causalbench_sar import learners, metrics, universes
from causalbench_sar.errors import InputError
from causalbench_sar.learners.base import FitInfo, Learner, check_data, one_blas_thread


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_one_blas_thread_limits_blas_and_restores_the_previous_limits():
    assert _blas_threads(), "no BLAS library is loaded, so the test would check nothing"
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        for _ in range(2):  # the second time through uses the cached controller
            with one_blas_thread():
                assert set(_blas_threads()) == {1}
            assert _blas_threads() == before


def test_check_data_drops_underscore_columns_and_keeps_the_rest_in_order():
    df = pd.DataFrame({"b": [1.0, 2.0, 3.0], "_do": ["x", "x", "x"], "a": [1, 0, 1],
                       "c": [True, False, True]})
    arr, columns = check_data(df)
    assert columns == ["b", "a", "c"]
    np.testing.assert_array_equal(arr, df[["b", "a", "c"]].to_numpy(dtype=np.float64))
    assert arr.dtype == np.float64


def test_check_data_matches_the_plain_selection_on_random_frames():
    rng = np.random.default_rng(0)
    for _ in range(20):
        n, d = int(rng.integers(1, 8)), int(rng.integers(1, 6))
        df = pd.DataFrame(rng.normal(size=(n, d)), columns=[f"X{i}" for i in range(d)])
        arr, columns = check_data(df, min_rows=1)
        assert columns == list(df.columns)
        np.testing.assert_array_equal(arr, df.to_numpy())


@pytest.mark.parametrize("frame, message", [
    (pd.DataFrame({"a": [1.0, 2.0], "b": ["x", "y"]}), "X: column 'b', row 1: 'x' is not a number"),
    (pd.DataFrame({"a": [1.0, np.nan]}), "X: column 'a', row 2: nan; expected finite numbers"),
    (pd.DataFrame({"a": [1.0, np.inf]}), "X: column 'a', row 2: inf; expected finite numbers"),
    (pd.DataFrame({"a": [1.0, 2e200]}), "X: column 'a': values up to 2e+200 overflow float64 when squared"),
    (pd.DataFrame({"a": [1.0]}), "1 row(s)"),
    (pd.DataFrame({"_do": ["x", "y"]}), "no columns"),
])
def test_check_data_rejects_bad_frames(frame, message):
    with pytest.raises(InputError, match=re.escape(message)):
        check_data(frame)


# -- from W to the returned graph: the threshold rule, required edges, DAG outputs ------------

class Fixed(Learner):
    """Returns the weight matrix it was given, whatever the data."""

    name: ClassVar[str] = "fixed"
    W: ClassVar[np.ndarray] = np.zeros((3, 3))

    def _solve(self, X, allowed):
        return Fixed.W * allowed, FitInfo()


def _fixed(W, **params) -> Learner:
    Fixed.W = np.asarray(W, dtype=float)
    return Fixed(**params).fit(np.random.default_rng(0).normal(size=(5, len(W))))


def test_a_weight_equal_to_the_threshold_is_kept():
    # NOTEARS, CausalNex and DAGMA zero |w| < t, so |w| = t stays an edge; 0 is never an edge.
    fitted = _fixed([[0, 0.3, 0], [0, 0, -0.2999], [0, 0, 0]], w_threshold=0.3)
    np.testing.assert_array_equal(fitted.adjacency_, [[0, 1, 0], [0, 0, 0], [0, 0, 0]])
    assert np.isnan(fitted.info_.dag_threshold)
    assert _fixed(np.zeros((3, 3)), w_threshold=0.0).adjacency_.sum() == 0


def test_a_cycle_left_by_the_threshold_is_cut_at_the_smallest_threshold_that_makes_a_dag():
    # X0 -> X1 (0.9) -> X2 (0.6) -> X0 (0.5): the 3-cycle loses its weakest edge, at t = 0.6.
    W = [[0, 0.9, 0], [0, 0, -0.6], [0.5, 0, 0]]
    fitted = _fixed(W, w_threshold=0.3)
    np.testing.assert_array_equal(fitted.adjacency_, [[0, 1, 0], [0, 0, 1], [0, 0, 0]])
    assert fitted.info_.dag_threshold == 0.6
    assert nx.is_directed_acyclic_graph(fitted.graph_)
    # a 2-cycle of equal weights goes whole: both directions are dropped together
    tie = _fixed([[0, 0.7, 0], [0.7, 0, 0], [0, 0, 0]], w_threshold=0.3)
    assert tie.adjacency_.sum() == 0 and tie.info_.dag_threshold > 0.7
    # required edges stay, and the threshold rises among the other edges only
    kept = _fixed(W, w_threshold=0.3, required_edges=[("X2", "X0")], constraints="posthoc")
    assert kept.adjacency_[2, 0] == 1 and kept.adjacency_[0, 1] + kept.adjacency_[1, 2] == 1
    assert nx.is_directed_acyclic_graph(kept.graph_)


def test_required_edges_must_fit_in_a_dag_and_not_be_forbidden():
    with pytest.raises(InputError, match="cycle"):
        _fixed(np.zeros((3, 3)), required_edges=[("X0", "X1"), ("X1", "X0")], constraints="posthoc")
    with pytest.raises(InputError, match="both required and forbidden"):
        _fixed(np.zeros((3, 3)), required_edges=[("X0", "X1")], forbidden_edges=[("X0", "X1")],
               constraints="posthoc")


FAST_DAG_LEARNERS = ("notears-linear", "notears-lasso", "notears-mixed", "golem-ev", "golem-nv",
                     "sortnregress", "r2-sortnregress", "empty", "random", "random-true-density")


@pytest.mark.filterwarnings("ignore::causalbench_sar.learners.NotConvergedWarning")
@pytest.mark.parametrize("name", FAST_DAG_LEARNERS)
def test_every_learner_returns_a_dag_at_its_defaults(name):
    X = universes.get("er-linear", nodes=5).sample(200, seed=0)
    fitted = learners.get(name).fit(X)
    assert learners.learner_class(name).output == "DAG"
    assert nx.is_directed_acyclic_graph(fitted.graph_) and metrics.is_dag(fitted.adjacency_)
    if name == "notears-lasso":
        # its default (CausalNex's w_threshold 0) keeps every nonzero weight, a cyclic graph
        # here; the threshold was raised to the smallest value that gives a DAG
        W = fitted.weights_
        assert not metrics.is_dag((W != 0) & ~np.eye(5, dtype=bool))
        t = fitted.info_.dag_threshold
        assert t > 0 and not metrics.is_dag((np.abs(W) >= np.max(np.abs(W)[np.abs(W) < t])))


# -- the work-space guard: an absurd d refused in one line before allocation -------------------

LIMIT = 16 * 2**20  # a memory limit small enough that the boundary d fits quickly
QUICK = {"dagma-linear": dict(T=1, warm_iter=3, max_iter=3), "golem-ev": dict(num_iter=3),
         "golem-nv": dict(num_iter=3), "dagma-mlp": dict(T=1, warm_iter=3, max_iter=3), "notears-mlp": dict(max_iter=1)}


@pytest.mark.parametrize("name", list(QUICK))
def test_the_work_space_guard_refuses_the_d_past_it_and_fits_the_largest_d_within_it(name, monkeypatch):
    """With the limit at 16 MiB, the largest d the message names fits (tracemalloc's peak within the
    estimate, and more than a third of it, so the estimate is of the real work space) and d + 1 is
    refused in one line before allocation; at the real limit an absurd d is refused on two rows."""
    import tracemalloc

    from causalbench_sar import data

    model = learners.get(name, **QUICK[name])
    with pytest.raises(InputError, match=rf"^X: 100000 variables; {name} holds about \d+ 100000 x 100000 .*it takes "
                                         r"at most \d+ variables$"):
        model.fit(np.zeros((2, 100_000)))
    monkeypatch.setattr(data, "memory_limit", lambda: LIMIT)
    with pytest.raises(InputError, match=r"it takes at most (\d+) variables") as refused:
        model.check_size(10_000)
    most = int(re.search(r"at most (\d+) variables", str(refused.value)).group(1))
    assert model.work_bytes(most) <= LIMIT < model.work_bytes(most + 1)
    X = np.random.default_rng(0).normal(size=(20, most))
    tracemalloc.start()
    try:
        model.fit(X)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert model.work_bytes(most) / 3 < peak <= model.work_bytes(most), (peak, model.work_bytes(most))
    tracemalloc.start()
    try:
        with pytest.raises(InputError, match=rf"^X: {most + 1} variables; {name} holds about"):
            model.fit(np.random.default_rng(0).normal(size=(20, most + 1)))
        assert tracemalloc.get_traced_memory()[1] < model.work_bytes(most) / 3  # refused before its work space
    finally:
        tracemalloc.stop()
