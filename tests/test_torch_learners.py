"""The gradient-based learners: NOTEARS-MLP, GOLEM-EV/NV, DAGMA-linear.

Data are numpy-generated linear-Gaussian SEMs on random DAGs; the closed-form gradients of the
learners are checked against torch autograd.
"""
from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from causalbench_sar import learners, metrics
from causalbench_sar.errors import InputError
from causalbench_sar.learners import NotConvergedWarning
from causalbench_sar.learners.golem import golem_score
from causalbench_sar.learners.nonlinear import mlp_objective

# Fast settings for the small graphs here (the defaults are sized for d=10, n=1000).
FAST = {
    "golem-ev": {"num_iter": 5000},
    "golem-nv": {"num_iter": 4000},
    "dagma-linear": {"warm_iter": 3000, "max_iter": 6000, "checkpoint": 500},
    "notears-mlp": {},
}
# Just-run settings for tests that check structure, not accuracy.
TINY = {
    "golem-ev": {"num_iter": 300},
    "golem-nv": {"num_iter": 300},
    "dagma-linear": {"T": 2, "warm_iter": 1000, "max_iter": 1000},
    "notears-mlp": {"max_iter": 1},
}
# SHD bounds with margin over what was measured on ``_er(5, 0.6, 500, seed=5)`` (1 for each);
# the true graph has 7 edges, so the empty graph scores 7 there.
SHD_BOUND = {"golem-ev": 2, "golem-nv": 2, "dagma-linear": 2, "notears-mlp": 3}


def _er(d: int, p: float, n: int, seed: int) -> tuple[pd.DataFrame, np.ndarray]:
    """A linear-Gaussian SEM on a random DAG: edge probability p, weights +-U(0.5, 2), unit noise."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(d)
    B = np.triu(rng.random((d, d)) < p, k=1)[np.ix_(order, order)]
    W = B * rng.uniform(0.5, 2.0, (d, d)) * rng.choice([-1.0, 1.0], (d, d))
    X = rng.normal(size=(n, d)) @ np.linalg.inv(np.eye(d) - W)
    return pd.DataFrame(X, columns=[f"V{i}" for i in range(d)]), B.astype(np.int8)


def _shd(true: np.ndarray, est: np.ndarray) -> float:
    return metrics.evaluate(true, est, with_sid=False)["shd"]


def _fit(name: str, X, **params):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotConvergedWarning)
        return learners.get(name, **{**FAST[name], **params}).fit(X)


@pytest.fixture(scope="module")
def er5():
    return _er(5, 0.6, 500, seed=5)


@pytest.mark.parametrize("name", list(FAST))
def test_recovers_small_er_graph(name, er5):
    X, B = er5
    assert SHD_BOUND[name] < B.sum()  # so the empty graph fails the bound
    model = learners.get(name, **FAST[name])
    fitted = model.fit(X)
    assert fitted is model
    assert _shd(B, model.adjacency_) <= SHD_BOUND[name]
    assert model.weights_.shape == (5, 5) and model.adjacency_.dtype == np.int8
    assert np.all(np.diag(model.weights_) == 0)
    assert sorted(model.graph_.nodes) == list(X.columns)
    edges = {(X.columns[i], X.columns[j]) for i, j in zip(*np.nonzero(model.adjacency_))}
    assert set(model.graph_.edges) == edges
    info = model.info_
    assert info.iterations > 0 and info.seconds > 0 and info.converged and 0 <= info.h < 1e-3


@pytest.mark.parametrize("name", list(FAST))
def test_repeat_fits_are_identical(name):
    X, _ = _er(3, 0.7, 100, seed=1)
    first = _fit(name, X, **TINY[name]).weights_
    assert np.array_equal(first, _fit(name, X, **TINY[name]).weights_)


def test_mlp_seed_changes_the_start():
    X, _ = _er(3, 0.7, 100, seed=1)
    a = _fit("notears-mlp", X, **TINY["notears-mlp"], seed=1).weights_
    assert not np.array_equal(a, _fit("notears-mlp", X, **TINY["notears-mlp"], seed=2).weights_)
    assert not learners.learner_class("notears-mlp").deterministic


@pytest.mark.parametrize("name", list(FAST))
def test_forbidden_edges_stay_zero(name):
    X, B = _er(4, 0.8, 300, seed=2)
    cause, effect = map(int, np.argwhere(B)[0])
    forbidden = [(X.columns[cause], X.columns[effect])]
    model = _fit(name, X, forbidden_edges=forbidden, **TINY[name])
    assert model.weights_[cause, effect] == 0 and model.adjacency_[cause, effect] == 0
    assert np.all(np.diag(model.weights_) == 0)


def test_mlp_finds_a_nonlinear_edge():
    # X1 = 2 sin(2 X0) + noise, equal noise variances (the case least squares identifies).
    rng = np.random.default_rng(3)
    x0 = rng.normal(size=300)
    X = np.column_stack([x0, 2 * np.sin(2 * x0) + rng.normal(size=300)])
    A = _fit("notears-mlp", X).adjacency_
    assert A[0, 1] == 1 and A[1, 0] == 0


def test_non_convergence_warns_and_returns():
    X, _ = _er(3, 0.7, 100, seed=1)
    with pytest.warns(NotConvergedWarning):
        model = learners.get("dagma-linear", lr=0.5, max_restarts=0).fit(X)
    assert not model.info_.converged
    for name in ("golem-ev", "golem-nv"):  # 200 steps: the score is still falling
        with pytest.warns(NotConvergedWarning):
            model = learners.get(name, num_iter=200).fit(X)
        assert not model.info_.converged
        assert learners.get(name, num_iter=5000).fit(X).info_.converged


@pytest.mark.parametrize("name, params", [
    ("golem-ev", {"lambda1": -1.0}), ("golem-ev", {"num_iter": 0}), ("golem-nv", {"ev_lambda1": -0.1}),
    ("golem-nv", {"learning_rate": 0.0}), ("golem-ev", {"tol": 0.0}), ("dagma-linear", {"T": 0}), ("dagma-linear", {"s": []}),
    ("dagma-linear", {"mu_factor": 1.5}), ("dagma-linear", {"beta1": 1.0}),
    ("notears-mlp", {"hidden": 0}), ("notears-mlp", {"seed": -1}), ("notears-mlp", {"rho_max": 1.0}),
    ("notears-mlp", {"w_threshold": -0.1}),
])
def test_bad_params_raise_input_error(name, params):
    with pytest.raises(InputError, match=next(iter(params))):
        learners.get(name, **params)


def test_golem_nv_rejects_a_constant_column():
    X = np.column_stack([np.arange(10.0), np.ones(10)])
    with pytest.raises(InputError, match="constant"):
        learners.get("golem-nv").fit(X)


@pytest.mark.parametrize("equal_variances", [True, False])
def test_golem_gradient_matches_autograd(equal_variances):
    torch = pytest.importorskip("torch")
    X, _ = _er(4, 0.7, 50, seed=4)
    Xc = X.to_numpy() - X.to_numpy().mean(axis=0)
    S = Xc.T @ Xc
    W = np.random.default_rng(5).normal(scale=0.3, size=(4, 4))
    value, grad = golem_score(W, S, equal_variances=equal_variances, lambda1=0.1, lambda2=2.0)
    Wt = torch.tensor(W, requires_grad=True)
    A = torch.eye(4, dtype=torch.float64) - Wt
    rss = torch.diag(A.T @ torch.from_numpy(S) @ A)
    likelihood = 2 * torch.log(rss.sum()) if equal_variances else 0.5 * torch.log(rss).sum()
    score = (likelihood - torch.linalg.slogdet(A)[1] + 0.1 * Wt.abs().sum()
             + 2.0 * (torch.linalg.matrix_exp(Wt * Wt).trace() - 4))
    score.backward()
    assert value == pytest.approx(score.item(), rel=1e-10)
    np.testing.assert_allclose(grad, Wt.grad.numpy(), rtol=1e-8, atol=1e-10)


def test_mlp_gradient_matches_autograd():
    torch = pytest.importorskip("torch")
    n, d, m = 30, 3, 4
    rng = np.random.default_rng(6)
    X = rng.normal(size=(n, d))
    theta = rng.normal(scale=0.3, size=2 * d * m * d + 2 * d * m + d)
    value, grad = mlp_objective(theta, X, m, 0.05, 0.02, 3.0, 0.7)
    flat = torch.tensor(theta, requires_grad=True)
    cut = np.cumsum([0, d * m * d, d * m * d, d * m, d * m, d])
    pos, neg, b, v, c = (flat[cut[k]:cut[k + 1]] for k in range(5))
    a = (pos - neg).view(d, m, d)  # [output j, hidden k, input i]
    Xt = torch.from_numpy(X)
    hidden = torch.sigmoid(torch.einsum("ni,jki->njk", Xt, a) + b.view(d, m))
    fitted = (hidden * v.view(d, m)).sum(dim=2) + c
    h = torch.linalg.matrix_exp((a * a).sum(dim=1).T).trace() - d
    objective = (0.5 / n * ((Xt - fitted) ** 2).sum() + 0.05 * (pos.sum() + neg.sum())
                 + 0.01 * ((a * a).sum() + (v * v).sum()) + 1.5 * h * h + 0.7 * h)
    objective.backward()
    assert value == pytest.approx(objective.item(), rel=1e-10)
    np.testing.assert_allclose(grad, flat.grad.numpy(), rtol=1e-8, atol=1e-10)
