"""DAGMA-MLP: its hand-written gradient against torch autograd, forbidden edges, parameter
validation, and recovery of a small nonlinear chain."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from causalbench_sar import learners, metrics
from causalbench_sar.errors import InputError
from causalbench_sar.learners import NotConvergedWarning
from causalbench_sar.learners.dagma import dagma_mlp_objective

# Short central path for the small problems here (the defaults are sized for d=10, n=1000).
FAST = {"warm_iter": 1000, "max_iter": 2000, "lr": 5e-3}


def _chain(n: int, seed: int) -> np.ndarray:
    """X0 -> X1 -> X2 with X1 = 2 tanh(2 X0) + e1, X2 = X1^2 / 2 + X1 + e2, noise sd 0.5."""
    rng = np.random.default_rng(seed)
    x0 = rng.normal(size=n)
    x1 = 2 * np.tanh(2 * x0) + 0.5 * rng.normal(size=n)
    x2 = x1 ** 2 / 2 + x1 + 0.5 * rng.normal(size=n)
    return np.column_stack([x0, x1, x2])


def _fit(X, **params):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotConvergedWarning)
        return learners.get("dagma-mlp", **{**FAST, **params}).fit(X)


def test_gradient_matches_autograd():
    torch = pytest.importorskip("torch")
    n, d, m = 30, 3, 4
    mu, s, lambda1, lambda2 = 0.3, 1.5, 0.05, 0.02
    rng = np.random.default_rng(6)
    X = rng.normal(size=(n, d))
    theta = rng.normal(scale=0.3, size=d * m * d + 2 * d * m + d)
    value, grad = dagma_mlp_objective(theta, X, m, mu=mu, s=s, lambda1=lambda1, lambda2=lambda2)
    flat = torch.tensor(theta, requires_grad=True)
    cut = np.cumsum([0, d * m * d, d * m, d * m, d])
    a, b, v, c = (flat[cut[k]:cut[k + 1]] for k in range(4))
    a = a.view(d, m, d)  # [output j, hidden k, input i]
    Xt = torch.from_numpy(X)
    hidden = torch.sigmoid(torch.einsum("ni,jki->njk", Xt, a) + b.view(d, m))
    fitted = (hidden * v.view(d, m)).sum(dim=2) + c
    A = (a * a).sum(dim=1).T
    h = -torch.linalg.slogdet(s * torch.eye(d, dtype=torch.float64) - A)[1] + d * np.log(s)
    score = 0.5 * d * torch.log(((Xt - fitted) ** 2).sum() / n)
    objective = mu * (score + lambda1 * a.abs().sum()
                      + 0.5 * lambda2 * ((a * a).sum() + (v * v).sum())) + h
    objective.backward()
    assert value == pytest.approx(objective.item(), rel=1e-10)
    np.testing.assert_allclose(grad, flat.grad.numpy(), rtol=1e-8, atol=1e-10)


def test_objective_is_none_outside_the_domain():
    d, m = 2, 1
    X = np.random.default_rng(0).normal(size=(20, d))
    theta = np.zeros(d * m * d + 2 * d * m + d)
    theta[[1, 2]] = 1.2  # a_00[1] and a_10[0]: edges 1 -> 0 and 0 -> 1, a 2-cycle of weight 1.44
    assert dagma_mlp_objective(theta, X, m, mu=0.1, s=1.0, lambda1=0.0, lambda2=0.0) is None
    assert dagma_mlp_objective(theta, X, m, mu=0.1, s=2.0, lambda1=0.0, lambda2=0.0) is not None


def test_recovers_a_nonlinear_chain():
    X = _chain(300, seed=3)
    model = learners.get("dagma-mlp", **FAST)
    assert model.fit(X) is model
    true = np.array([[0, 1, 0], [0, 0, 1], [0, 0, 0]])
    skeleton = lambda A: np.triu(A + A.T) > 0  # noqa: E731
    found = skeleton(model.adjacency_)
    assert found[skeleton(true)].all()  # both true adjacencies; the empty graph has neither
    assert (found != skeleton(true)).sum() <= 1
    assert metrics.evaluate(true, model.adjacency_, with_sid=False)["shd"] <= 1
    info = model.info_
    assert info.converged and 0 <= info.h < 1e-6 and info.iterations > 0
    assert np.all(np.diag(model.weights_) == 0)


def test_forbidden_edges_stay_zero():
    X = _chain(200, seed=4)
    model = _fit(X, forbidden_edges=[("X0", "X1"), ("X2", "X0")], T=2, warm_iter=300, max_iter=300)
    assert model.weights_[0, 1] == 0 and model.weights_[2, 0] == 0
    assert model.adjacency_[0, 1] == 0 and np.all(np.diag(model.weights_) == 0)
    assert model.weights_[1, 2] > 0  # the open edges do move


def test_seed_changes_the_start_and_repeats_are_identical():
    X = _chain(100, seed=1)
    tiny = {"T": 1, "warm_iter": 200, "max_iter": 200}
    first = _fit(X, seed=1, **tiny).weights_
    assert np.array_equal(first, _fit(X, seed=1, **tiny).weights_)
    assert not np.array_equal(first, _fit(X, seed=2, **tiny).weights_)
    assert not learners.learner_class("dagma-mlp").deterministic


def test_leaving_the_domain_without_restarts_is_not_converged():
    X = _chain(100, seed=1)
    with pytest.warns(NotConvergedWarning):
        model = learners.get("dagma-mlp", lr=0.5, max_restarts=0, mu_init=10.0, T=1,
                             warm_iter=500, max_iter=500).fit(X)
    assert not model.info_.converged


@pytest.mark.parametrize("params", [
    {"hidden": 0}, {"hidden": 2.5}, {"lambda1": -0.1}, {"lambda2": -1.0}, {"seed": -1},
    {"T": 0}, {"mu_init": 0.0}, {"mu_factor": 1.0}, {"s": []}, {"lr": -1e-3},
    {"warm_iter": 0}, {"beta2": 1.0}, {"w_threshold": -0.1},
])
def test_bad_params_raise_input_error(params):
    with pytest.raises(InputError, match=next(iter(params))):
        learners.get("dagma-mlp", **params)


def test_adam_backtracks_a_step_out_of_the_domain_when_asked():
    """A 1-D problem with domain x < 1 and a constant push towards it: Adam's steps are about lr
    long, so from 0 at lr 0.3 the fourth step lands at 1.2, outside. The reference DAGMA-linear
    code takes that step back and retries it at half the rate until it lands inside; without
    backtracking the inner problem is abandoned (reported out of domain)."""
    from causalbench_sar.learners.dagma import _adam

    def gradient(x):
        return None if x[0] >= 1 else np.array([-1.0])

    def objective(x):
        return None if x[0] >= 1 else float(-x[0])

    common = dict(lr=0.3, num_iter=50, beta1=0.0, beta2=0.0, tol=0.0, checkpoint=1000)
    x, steps, ok = _adam(np.zeros(1), np.ones(1), gradient, objective, **common)
    assert not ok and steps == 4
    x, steps, ok = _adam(np.zeros(1), np.ones(1), gradient, objective, backtrack=True, **common)
    # it creeps up to the boundary, halving the rate, and stops once the rate is below 1e-16
    assert ok and 0.99 < x[0] < 1 and steps < 50
