"""Required and forbidden edges inside the solvers (``Learner.constraints``): what reaches each
optimiser, what is refused, and the two er-linear d = 6 cases that post-hoc constraints break."""
from __future__ import annotations

from importlib.util import find_spec

import numpy as np
import pandas as pd
import pytest
from support import run_cli

from causalbench_sar import data, learners, metrics, sweep, universes
from causalbench_sar.errors import InputError

# Learners whose optimiser takes both kinds of constraint, and the continuous ones among them
# that are fast enough here (the MLP learners: test_mlp_learners_take_a_required_edge_in_their_acyclicity).
CONTINUOUS = ("notears-linear", "notears-lasso", "golem-ev", "dagma-linear")


def er6(graph_seed: int, n: int) -> tuple[pd.DataFrame, np.ndarray]:
    """The data of ``causalbench generate er-linear:nodes=6,graph_seed=G --samples N`` (seed 0)
    and the true DAG."""
    u = universes.get("er-linear", nodes=6, graph_seed=graph_seed)
    X = u.sample(n, data.cell_seed(0, *universes.stream_keys(u.name, u.params), n, 0))
    return X, u.true_adjacency()


def shd(truth: np.ndarray, fitted: learners.Learner) -> float:
    return metrics.evaluate(truth, fitted.adjacency_)["shd"]


# -- the review's case: a true edge required reversed -------------------------------------------

def test_a_true_edge_required_reversed_collapses_the_graph_only_post_hoc():
    """graph 8, n = 200: the truth has X1 -> X4 (weight 1.5 in the fit); requiring X4 -> X1 after
    the fit leaves a 2-cycle, the DAG threshold rises to 1.76 and keeps 2 edges (SHD 11). In the
    solver no cycle is left to cut."""
    X, truth = er6(8, 200)
    assert truth[1, 4] == 1 and truth[4, 1] == 0
    required = [("X4", "X1")]
    post = learners.get("notears-linear", required_edges=required, constraints="posthoc").fit(X)
    assert post.info_.dag_threshold == pytest.approx(1.756, abs=1e-3)
    assert post.adjacency_.sum() == 2 and shd(truth, post) == 11
    inside = learners.get("notears-linear", required_edges=required).fit(X)
    assert np.isnan(inside.info_.dag_threshold) and inside.info_.converged
    assert inside.adjacency_[4, 1] == 1 and inside.adjacency_[1, 4] == 0
    assert inside.adjacency_.sum() == 7 and shd(truth, inside) == 7


@pytest.mark.filterwarnings("ignore::causalbench_sar.learners.NotConvergedWarning")
@pytest.mark.parametrize("name", CONTINUOUS)
def test_every_continuous_solver_keeps_more_of_the_graph_with_the_reversed_requirement(name):
    X, truth = er6(8, 200)
    post = learners.get(name, required_edges=[("X4", "X1")], constraints="posthoc").fit(X)
    inside = learners.get(name, required_edges=[("X4", "X1")]).fit(X)
    assert post.adjacency_.sum() <= 2 and shd(truth, post) >= 11       # measured: 1-2 edges, SHD 11-12
    assert inside.adjacency_.sum() >= 7 and shd(truth, inside) <= 7     # measured: 7-10 edges, SHD 5-7
    assert inside.adjacency_[4, 1] == 1 and metrics.is_dag(inside.adjacency_)
    # the acyclicity the solver met counts the required edge: X1 -> X4 did not survive beside it
    assert abs(inside.weights_[1, 4]) < inside.w_threshold or inside.adjacency_[1, 4] == 0


# -- the other use: correcting the one edge a learner got reversed -------------------------------

@pytest.mark.parametrize("name", ["notears-linear", "golem-ev", "dagma-linear"])
def test_requiring_the_reversed_edge_keeps_the_other_edges(name):
    """graph 60, n = 200: notears-linear alone finds 11 edges with X2 -> X4 for the true X4 -> X2
    (and misses X1 -> X4). Requiring X4 -> X2 in the solver gives the true graph, all 12 edges;
    post hoc the 2-cycle costs notears-linear 3 edges (SHD 3)."""
    X, truth = er6(60, 200)
    free = learners.get("notears-linear").fit(X)
    assert free.adjacency_[2, 4] == 1 and truth[4, 2] == 1 and shd(truth, free) == 2
    inside = learners.get(name, required_edges=[("X4", "X2")]).fit(X)
    np.testing.assert_array_equal(inside.adjacency_, truth)
    if name == "notears-linear":
        post = learners.get(name, required_edges=[("X4", "X2")], constraints="posthoc").fit(X)
        assert post.info_.dag_threshold > 0.5 and shd(truth, post) == 3


@pytest.mark.slow
@pytest.mark.parametrize("name", ["notears-mlp", "dagma-mlp"])
def test_mlp_learners_take_a_required_edge_in_their_acyclicity(name):
    """A nonlinear chain a -> b -> c that both MLP learners (short runs) orient c -> b -> a. With
    a -> c required after the fit, the cycle a -> c -> b -> a is cut at a threshold above 1.5,
    leaving 1-2 edges; in the solver no cycle is left (3 edges kept, no DAG threshold)."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=300)
    b = np.tanh(2 * a) + 0.3 * rng.normal(size=300)
    c = np.tanh(2 * b) + 0.3 * rng.normal(size=300)
    X = pd.DataFrame({"a": a, "b": b, "c": c})
    params = {"notears-mlp": {"max_iter": 20}, "dagma-mlp": {"warm_iter": 1000, "max_iter": 2000}}[name]
    post = learners.get(name, required_edges=[("a", "c")], constraints="posthoc", **params).fit(X)
    assert post.info_.dag_threshold > 1.5 and post.adjacency_.sum() <= 2
    inside = learners.get(name, required_edges=[("a", "c")], **params).fit(X)
    assert np.isnan(inside.info_.dag_threshold) and inside.adjacency_.sum() == 3
    assert inside.adjacency_[0, 2] == 1 and metrics.is_dag(inside.adjacency_)


# -- what each learner takes, and what is refused ----------------------------------------------

TAKES_BOTH = ("notears-linear", "notears-lasso", "notears-mixed", "notears-mlp", "golem-ev", "golem-nv",
              "dagma-linear", "dagma-mlp", "pc", "empty", "random", "random-true-density")
TAKES_NONE = ("sortnregress", "r2-sortnregress", "ges")
TAKES_FORBIDDEN = ("causalnex-lasso", "causalnex-notears", "hc", "fci")


def test_every_learner_declares_what_its_solver_takes():
    assert set(TAKES_BOTH) | set(TAKES_NONE) | set(TAKES_FORBIDDEN) == set(learners.names())
    for name in TAKES_BOTH:
        assert learners.learner_class(name).solver_constraints == {"forbidden", "required"}, name
    for name in TAKES_NONE:
        assert learners.learner_class(name).solver_constraints == frozenset(), name
    for name in TAKES_FORBIDDEN:
        assert learners.learner_class(name).solver_constraints == {"forbidden"}, name


@pytest.mark.parametrize("name, kind", [(n, k) for n in TAKES_NONE for k in ("forbidden", "required")]
                         + [(name, "required") for name in TAKES_FORBIDDEN])
def test_a_constraint_the_solver_cannot_take_is_refused_in_one_line_unless_posthoc(name, kind):
    edge = {f"{kind}_edges": "a->b"}
    with pytest.raises(InputError) as error:
        learners.get(name, **edge)
    message = str(error.value)
    assert "\n" not in message and message.startswith(f"{name}: {kind}_edges cannot reach its solver (")
    assert message.endswith("give constraints=posthoc to apply them after the fit")
    assert learners.get(name, constraints="posthoc", **edge).constraints == "posthoc"


def test_constraints_is_typed_and_checked():
    assert learners.learner_class("notears-linear").param_defaults()["constraints"] == "solver"
    with pytest.raises(InputError, match="constraints must be one of solver, posthoc, got 'later'"):
        learners.get("empty", constraints="later")


def test_a_sweep_refuses_a_constraint_its_learner_cannot_take_before_any_cell_runs(tmp_path):
    three = ("paper-3var-one-parent", {})
    spec = sweep.SweepSpec(universes=[three], learners=[("sortnregress", {"required_edges": "shape->movability"})],
                           samples=[10], datasets=1)
    with pytest.raises(InputError, match="sortnregress: required_edges cannot reach its solver"):
        sweep.run(spec, tmp_path / "r", backend="serial", progress=False)
    assert not (tmp_path / "r").exists()
    ok = sweep.SweepSpec(universes=[three], samples=[10], datasets=1,
                         learners=[("sortnregress", {"required_edges": "shape->movability", "constraints": "posthoc"})])
    rows = sweep.run(ok, tmp_path / "ok", backend="serial", progress=False)
    assert len(rows) == 1 and rows["nnz"].iloc[0] >= 1


def test_posthoc_hands_the_solver_no_constraint():
    X, _ = er6(8, 200)
    free = learners.get("notears-linear").fit(X)
    post = learners.get("notears-linear", forbidden_edges=[("X2", "X0")], required_edges=[("X4", "X1")],
                        constraints="posthoc").fit(X)
    np.testing.assert_array_equal(post.weights_, free.weights_)
    assert post.adjacency_[2, 0] == 0 and post.adjacency_[4, 1] == 1


# -- the data-blind baselines take constraints in their draw -----------------------------------

def test_empty_with_required_edges_is_the_required_graph():
    X, _ = er6(8, 20)
    fitted = learners.get("empty", required_edges=[("X4", "X1"), ("X0", "X4")]).fit(X)
    expected = np.zeros((6, 6), dtype=int)
    expected[4, 1] = expected[0, 4] = 1
    np.testing.assert_array_equal(fitted.adjacency_, expected)


def test_random_draws_its_order_around_the_required_edges():
    X, _ = er6(8, 20)
    required = [("X5", "X0"), ("X0", "X3"), ("X4", "X3")]
    model = learners.get("random", required_edges=required, density=0.5, seed=3)
    for _ in range(30):
        model.fit(X)
        assert all(model.adjacency_[int(a[1]), int(b[1])] == 1 for a, b in required)
        assert metrics.is_dag(model.adjacency_) and np.isnan(model.info_.dag_threshold)
    # forbidden edges: in the draw or after it, the same DAGs (the same random numbers are used)
    inside = learners.get("random", forbidden_edges=[("X0", "X1")], seed=4)
    after = learners.get("random", forbidden_edges=[("X0", "X1")], seed=4, constraints="posthoc")
    for _ in range(10):
        np.testing.assert_array_equal(inside.fit(X).adjacency_, after.fit(X).adjacency_)


# -- PC: background knowledge, and a required pair is never tested ----------------------------

@pytest.mark.skipif(find_spec("causallearn") is None, reason="needs causal-learn")
def test_pc_keeps_a_required_pair_that_its_test_calls_independent():
    """x and y independent, z = x + y: PC alone finds the collider x -> z <- y. With x -> y
    required in the search, x and y stay adjacent, so there is no v-structure at z (its edges stay
    undirected); post hoc the collider is found and x -> y only added afterwards."""
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=(2, 500))
    df = pd.DataFrame({"x": x, "y": y, "z": x + y + 0.5 * rng.normal(size=500)})
    assert learners.get("pc").fit(df).adjacency_.tolist() == [[0, 0, 1], [0, 0, 1], [0, 0, 0]]
    inside = learners.get("pc", required_edges=[("x", "y")]).fit(df)
    assert inside.adjacency_.tolist() == [[0, 1, 1], [0, 0, 1], [1, 1, 0]]
    post = learners.get("pc", required_edges=[("x", "y")], constraints="posthoc").fit(df)
    assert post.adjacency_.tolist() == [[0, 1, 1], [0, 0, 1], [0, 0, 0]]


def test_fit_refuses_in_one_line_and_exits_2(tmp_path):
    csv = tmp_path / "er6.csv"
    er6(8, 30)[0].to_csv(csv, index=False)
    res = run_cli("fit", str(csv), "-l", "ges:required_edges=X4->X1")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines()[-1] == (
        "causalbench: error: ges: required_edges cannot reach its solver (causal-learn's GES takes no "
        "background knowledge); give constraints=posthoc to apply them after the fit")
