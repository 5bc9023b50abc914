"""GOLEM (Ng, Ghassami and Zhang 2020, "On the role of sparsity and DAG constraints for learning
linear DAGs"): a Gaussian likelihood score with soft sparsity and acyclicity penalties, minimised
by Adam over the weighted adjacency matrix W.

For centred data X (n x d) and S = X^T X, the residual sums of squares are the diagonal of
R(W) = (I - W)^T S (I - W), so after S is formed a step costs O(d^3), whatever n is:

    EV (equal noise variances):     L(W) = d/2 log tr R(W)        - log|det(I - W)|
    NV (non-equal noise variances): L(W) = 1/2 sum_j log R(W)_jj  - log|det(I - W)|

    score(W) = L(W) + lambda1 ||W||_1 + lambda2 h(W),   h(W) = tr exp(W o W + c R) - d,

with gradients  d tr R / dW = -2 S (I - W),  d log|det(I - W)| / dW = -(I - W)^{-T},
d h / dW = 2 W o exp(W o W + c R)^T.  W starts at zero (EV) or at the EV solution (NV), so a fit is
deterministic: no seed. Forbidden edges are held at 0 by Adam's mask; a required edge (R, its 0/1
mask; c = ``base.REQUIRED_WEIGHT``) is a free entry that h counts as always present, so the
penalty acts on any path that would close a cycle through it (``notears_solver``'s docstring gives
the reasoning), and the base class keeps it whatever its weight.

Deviations from the paper's code: numpy with these closed-form gradients instead of TensorFlow
autograd (a torch version spent 0.5-6 ms a step on our busy 2-core machine against 0.05-0.25 ms
here); 8000 Adam steps by default instead of 1e5, with the paper's learning rate 1e-3, which on
ER2 graphs with d=10, n=1000 reaches the same graph in a few seconds.

``info_.converged`` needs two things: the score has stopped moving (relative change over the
last 1000 steps, or the last half of a shorter run, at most ``tol``, default 1e-4; on those graphs
it is 2e-3 after 2000 steps and 1e-7..3e-5 after 8000), and the final h(W) is at most ``h_tol``. GOLEM's acyclicity is a soft
penalty, so h does not go to 0: with lambda2 = 5 GOLEM-EV settles at h = 1e-4..8e-3 there (the
same after 5e4 steps), GOLEM-NV at 1e-5..2e-4, and both threshold to DAGs; ``h_tol`` defaults
to 1e-2. Where the thresholded graph still has a cycle, the base class raises the threshold until
it is a DAG (``Learner._finish``), the reference's ``threshold_till_dag`` step.
"""
from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import scipy.linalg as sla

from ..errors import InputError
from .base import REQUIRED_WEIGHT, FitInfo, Learner, check_int, check_number


def golem_score(W: np.ndarray, S: np.ndarray, *, equal_variances: bool, lambda1: float,
                lambda2: float, offset: np.ndarray | float = 0.0) -> tuple[float, np.ndarray]:
    """The GOLEM score of W (see the module docstring) and its (sub)gradient; ``offset`` is c R,
    the required edges' constant inside h."""
    d = S.shape[0]
    A = np.eye(d) - W
    SA = S @ A
    rss = (A * SA).sum(axis=0)
    if equal_variances:
        likelihood = 0.5 * d * np.log(rss.sum())
        grad = -d * SA / rss.sum()
    else:
        likelihood = 0.5 * np.log(rss).sum()
        grad = -SA / rss
    E = sla.expm(W * W + offset)
    score = (likelihood - np.linalg.slogdet(A)[1] + lambda1 * np.abs(W).sum()
             + lambda2 * (np.trace(E) - d))
    grad = grad + np.linalg.inv(A).T + lambda1 * np.sign(W) + lambda2 * 2 * W * E.T
    return float(score), grad


def _adam_golem(S: np.ndarray, allowed: np.ndarray, W0: np.ndarray, *, equal_variances: bool,
                lambda1: float, lambda2: float, num_iter: int, lr: float,
                offset: np.ndarray | float = 0.0) -> tuple[np.ndarray, float]:
    """Minimise the GOLEM score from W0 by ``num_iter`` Adam steps (beta 0.9, 0.999; eps 1e-8).

    ``allowed`` masks W: the diagonal and forbidden edges stay 0; ``offset`` is the required
    edges' constant in h (``golem_score``). Returns W and the relative
    change of the score over the last 1000 steps (the last half of shorter runs), which says how
    far from stationary it still is.
    """
    mask = allowed.astype(np.float64)
    W = W0 * mask
    m = np.zeros_like(W)
    v = np.zeros_like(W)
    check = num_iter - min(1000, max(1, num_iter // 2))
    for t in range(1, num_iter + 1):
        score, g = golem_score(W, S, equal_variances=equal_variances, lambda1=lambda1, lambda2=lambda2,
                               offset=offset)
        if t == check + 1:
            score_before = score
        g *= mask
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        W = W - lr * (m / (1 - 0.9 ** t)) / (np.sqrt(v / (1 - 0.999 ** t)) + 1e-8)
    score, _ = golem_score(W, S, equal_variances=equal_variances, lambda1=lambda1, lambda2=lambda2,
                           offset=offset)
    return W, abs(score - score_before) / max(abs(score), 1e-12)


def notears_h(W: np.ndarray, required: np.ndarray | None = None) -> float:
    """The NOTEARS acyclicity h(W) = tr exp(W o W + c R) - d: zero exactly when W's edges, with the
    ``required`` ones (R; c = ``base.REQUIRED_WEIGHT``) when given, form a DAG."""
    return float(np.trace(sla.expm(W * W + required_offset(required))) - W.shape[0])


def required_offset(required: np.ndarray | None) -> np.ndarray | float:
    """c R: the required edges' constant inside an acyclicity function of W o W (0 when none)."""
    return 0.0 if required is None else REQUIRED_WEIGHT * required.astype(np.float64)


class _Golem(Learner):
    """Shared parameters and validation of the two GOLEM variants."""

    solver_constraints: ClassVar[frozenset[str]] = frozenset({"forbidden", "required"})
    # S, W, its mask, Adam's moments, A, SA, exp(W o W) (scipy's Pade work space), inv(A), the
    # gradient's terms: 19.4-19.6 d x d arrays measured at d = 60-120 (tracemalloc), with a margin.
    square_arrays: ClassVar[int] = 24

    def __init__(self, *, lambda1: float, lambda2: float = 5.0, num_iter: int = 8000,
                 learning_rate: float = 1e-3, tol: float = 1e-4, h_tol: float = 1e-2,
                 **common: Any) -> None:
        super().__init__(**common)
        check_number(self.name, "lambda1", lambda1)
        check_number(self.name, "lambda2", lambda2)
        check_int(self.name, "num_iter", num_iter)
        for key, value in (("learning_rate", learning_rate), ("tol", tol), ("h_tol", h_tol)):
            check_number(self.name, key, value, strict=True)
        self.lambda1 = lambda1
        self.lambda2 = lambda2
        self.num_iter = num_iter
        self.learning_rate = learning_rate
        self.tol = tol
        self.h_tol = h_tol

    def _run(self, S: np.ndarray, allowed: np.ndarray, required: np.ndarray, W0: np.ndarray,
             equal_variances: bool, lambda1: float) -> tuple[np.ndarray, float]:
        return _adam_golem(S, allowed, W0, equal_variances=equal_variances, lambda1=lambda1,
                           lambda2=self.lambda2, num_iter=self.num_iter, lr=self.learning_rate,
                           offset=required_offset(required))

    def _converged(self, change: float, h: float) -> bool:
        """The score stopped moving (relative change over the last 1000 steps <= tol), h <= h_tol."""
        return change <= self.tol and h <= self.h_tol


def _scatter(X: np.ndarray) -> np.ndarray:
    """S = X^T X of the column-centred data."""
    Xc = X - X.mean(axis=0)
    return Xc.T @ Xc


class GolemEV(_Golem):
    """GOLEM-EV: linear SEM with equal noise variances; paper defaults lambda1=2e-2, lambda2=5."""

    name: ClassVar[str] = "golem-ev"
    description: ClassVar[str] = "GOLEM, equal-variance Gaussian likelihood + L1 + soft h(W) (Ng et al. 2020)"

    def __init__(self, *, lambda1: float = 2e-2, **kwargs: Any) -> None:
        super().__init__(lambda1=lambda1, **kwargs)

    def _solve(self, X: np.ndarray, allowed: np.ndarray, required: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        """Adam on the EV score from W = 0 (no edges at all when every column is constant)."""
        S = _scatter(X)
        if not S.any():
            return np.zeros(allowed.shape), FitInfo()
        W, change = self._run(S, allowed, required, np.zeros(allowed.shape), True, self.lambda1)
        h = notears_h(W, required)
        return W, FitInfo(iterations=self.num_iter, h=h, converged=self._converged(change, h))


class GolemNV(_Golem):
    """GOLEM-NV: non-equal noise variances, started from the GOLEM-EV solution (as in the paper).

    The EV stage uses ``ev_lambda1`` (the EV default 2e-2), the same lambda2 and ``num_iter``;
    ``info_.iterations`` counts the Adam steps of both stages.
    """

    name: ClassVar[str] = "golem-nv"
    description: ClassVar[str] = "GOLEM, non-equal-variance likelihood, started from GOLEM-EV (Ng et al. 2020)"
    rejects_constant: ClassVar[bool] = True  # log R(W)_jj -> -inf for a zero-variance column j

    def __init__(self, *, lambda1: float = 2e-3, ev_lambda1: float = 2e-2, **kwargs: Any) -> None:
        super().__init__(lambda1=lambda1, **kwargs)
        if not ev_lambda1 >= 0:
            raise InputError(f"{self.name}: ev_lambda1 must be >= 0, got {ev_lambda1}")
        self.ev_lambda1 = ev_lambda1

    def _solve(self, X: np.ndarray, allowed: np.ndarray, required: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        """Adam on the EV score from W = 0, then on the NV score from the EV solution."""
        S = _scatter(X)
        W_ev, _ = self._run(S, allowed, required, np.zeros(allowed.shape), True, self.ev_lambda1)
        W, change = self._run(S, allowed, required, W_ev, False, self.lambda1)
        h = notears_h(W, required)
        return W, FitInfo(iterations=2 * self.num_iter, h=h, converged=self._converged(change, h))
