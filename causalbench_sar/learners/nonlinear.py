"""Nonlinear NOTEARS with MLPs (Zheng, Dan, Aragam, Ravikumar and Xing 2020, "Learning sparse
nonparametric DAGs"), with scipy's L-BFGS-B.

Each variable j has its own one-hidden-layer MLP  f_j(x) = sum_k v_jk sigmoid(a_jk . x + b_jk)
+ c_j  over all d inputs. The first-layer weights a_jk[i] are split as a = a+ - a- with a+, a- >= 0,
so the L1 penalty is linear and the bounds of L-BFGS-B hold forbidden inputs (i = j and edges
outside ``allowed``) at exactly 0. The weighted graph is  W_ij = ||(a_j1[i], ..., a_jm[i])||_2,
and acyclicity is NOTEARS' h(W) = tr exp(W o W + c R) - d, where the required edges (mask R,
c = ``base.REQUIRED_WEIGHT``) count as edges that are always there (``notears_solver``'s docstring
gives the reasoning; the base class keeps them whatever their weight). The augmented Lagrangian

    1/(2n) ||X - f(X)||^2 + lambda1 sum(a+ + a-) + lambda2/2 (||a||^2 + ||v||^2)
        + rho/2 h^2 + alpha h

is minimised by L-BFGS-B for increasing rho (x10 until h falls below a quarter of its last
value), then alpha += rho h, until h <= h_tol or rho >= rho_max, as in the reference (defaults
too: 10 hidden units, lambda1 = lambda2 = 0.01, 100 dual steps, h_tol 1e-8, rho_max 1e16).

The gradient is written out (backpropagation through one hidden layer, and
d h / d a_jk[i] = 2 a_jk[i] exp(W o W)_ji) rather than taken from torch autograd: on our shared
2-core machine one torch evaluation cost 2-8x a numpy one (2.1 vs 0.3 ms at d=3, n=10; 6-8 vs
3.5 ms at d=10, n=1000, single-threaded), and torch's OpenMP threads fought BLAS's under load.
tests/test_torch_learners.py checks this gradient against torch autograd.

The initial weights are random (a+, a- ~ U(0, 1/sqrt(d)), the rest ~ U(+-1/sqrt(fan-in))), drawn
from numpy's generator for ``seed``: the same seed gives the same W, and a sweep passes restart
seeds, so ``deterministic`` is False. ``info_.iterations`` counts dual-ascent (alpha) updates.
"""
from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import scipy.linalg as sla
import scipy.optimize as sopt

from .base import FitInfo, Learner, check_int, check_number
from .golem import required_offset


def _blocks(theta: np.ndarray, d: int, m: int) -> tuple[np.ndarray, ...]:
    """Views a+, a- [j, k, i], b [j, k], v [j, k], c [j] of the flat parameter vector."""
    sizes = np.cumsum([0, d * m * d, d * m * d, d * m, d * m, d])
    pos, neg, b, v, c = (theta[sizes[k]:sizes[k + 1]] for k in range(5))
    return pos.reshape(d, m, d), neg.reshape(d, m, d), b.reshape(d, m), v.reshape(d, m), c


def mlp_forward(a: np.ndarray, b: np.ndarray, v: np.ndarray, c: np.ndarray,
                X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hidden units H[n, j, k] = sigmoid(a_jk . x_n + b_jk) and residuals R = f(X) - X.

    ``a`` is [output j, hidden k, input i]; f_j(x) = sum_k v_jk H_jk + c_j (module docstring).
    """
    n, d = X.shape
    m = b.shape[1]
    H = 0.5 + 0.5 * np.tanh(0.5 * ((X @ a.reshape(d * m, d).T).reshape(n, d, m) + b))  # sigmoid
    return H, np.einsum("njk,jk->nj", H, v) + c - X


def mlp_backward(dR: np.ndarray, H: np.ndarray, v: np.ndarray,
                 X: np.ndarray) -> tuple[np.ndarray, ...]:
    """Backpropagation: from dL/dR (n x d) to dL/da, dL/db, dL/dv, dL/dc, by the chain rule
    through f_j = sum_k v_jk sigmoid(z_jk) + c_j with sigmoid' = H (1 - H)."""
    n, d, m = H.shape
    dZ = dR[:, :, None] * v * H * (1.0 - H)
    da = (dZ.reshape(n, d * m).T @ X).reshape(d, m, d)
    return da, dZ.sum(axis=0), np.einsum("njk,nj->jk", H, dR), dR.sum(axis=0)


def mlp_objective(theta: np.ndarray, X: np.ndarray, m: int, lambda1: float, lambda2: float,
                  rho: float, alpha: float, offset: np.ndarray | float = 0.0) -> tuple[float, np.ndarray]:
    """The augmented Lagrangian of NOTEARS-MLP (module docstring) at theta, and its gradient;
    ``offset`` is c R, the required edges' constant inside h."""
    n, d = X.shape
    pos, neg, b, v, c = _blocks(theta, d, m)
    a = pos - neg
    H, R = mlp_forward(a, b, v, c, X)
    E = sla.expm((a * a).sum(axis=1).T + offset)
    h = np.trace(E) - d
    value = (0.5 / n * (R * R).sum() + lambda1 * (pos.sum() + neg.sum())
             + 0.5 * lambda2 * ((a * a).sum() + (v * v).sum()) + 0.5 * rho * h * h + alpha * h)
    da, db, dv, dc = mlp_backward(R / n, H, v, X)
    da = da + lambda2 * a + (rho * h + alpha) * 2.0 * a * E[:, None, :]
    dv = dv + lambda2 * v
    grad = np.concatenate([(da + lambda1).ravel(), (lambda1 - da).ravel(), db.ravel(),
                           dv.ravel(), dc])
    return float(value), grad


def check_mlp_params(name: str, hidden: Any, lambda2: Any, seed: Any) -> None:
    """Validate the parameters every MLP learner shares: hidden units, L2 weight, seed."""
    check_int(name, "hidden", hidden)
    check_number(name, "lambda2", lambda2)
    check_int(name, "seed", seed, 0)


class NotearsMLP(Learner):
    """NOTEARS-MLP: one MLP per variable, first-layer group norms as edge weights."""

    name: ClassVar[str] = "notears-mlp"
    description: ClassVar[str] = "nonlinear NOTEARS with one MLP per variable (Zheng et al. 2020)"
    deterministic: ClassVar[bool] = False
    solver_constraints: ClassVar[frozenset[str]] = frozenset({"forbidden", "required"})
    # The first layers' two halves, L-BFGS-B's bounds (a Python pair per weight) and memory,
    # gradient: 126-129 d x d x hidden float64s measured at d = 40-120, hidden 5-10 (tracemalloc),
    # with a margin.
    hidden_arrays: ClassVar[int] = 136

    def __init__(self, *, hidden: int = 10, lambda1: float = 0.01, lambda2: float = 0.01,
                 max_iter: int = 100, h_tol: float = 1e-8, rho_max: float = 1e16, seed: int = 0,
                 **common: Any) -> None:
        super().__init__(**common)
        check_mlp_params(self.name, hidden, lambda2, seed)
        check_int(self.name, "max_iter", max_iter)
        check_number(self.name, "lambda1", lambda1)
        check_number(self.name, "h_tol", h_tol, strict=True)
        check_number(self.name, "rho_max", rho_max, 1, strict=True)
        self.hidden = hidden
        self.lambda1 = lambda1
        self.lambda2 = lambda2
        self.max_iter = max_iter
        self.h_tol = h_tol
        self.rho_max = rho_max
        self.seed = seed

    def _solve(self, X: np.ndarray, allowed: np.ndarray, required: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        """Dual ascent on the augmented Lagrangian, each primal step by L-BFGS-B."""
        d, m = X.shape[1], self.hidden
        rng = np.random.default_rng(self.seed)
        open_input = np.tile(np.broadcast_to(allowed.T[:, None, :], (d, m, d)).ravel(), 2)
        theta = np.concatenate([rng.uniform(0, 1 / np.sqrt(d), open_input.size) * open_input,
                                rng.uniform(-1, 1, d * m) / np.sqrt(d),
                                rng.uniform(-1, 1, d * m + d) / np.sqrt(m)])
        bounds = ([(0.0, None if ok else 0.0) for ok in open_input]
                  + [(None, None)] * (2 * d * m + d))
        args, offset = (X, m, self.lambda1, self.lambda2), required_offset(required)

        def h_at(theta: np.ndarray) -> float:
            pos, neg, *_ = _blocks(theta, d, m)
            return float(np.trace(sla.expm(((pos - neg) ** 2).sum(axis=1).T + offset)) - d)

        rho, alpha, h, outer = 1.0, 0.0, np.inf, 0
        for outer in range(1, self.max_iter + 1):
            while True:
                theta = sopt.minimize(mlp_objective, theta, args=args + (rho, alpha, offset), jac=True,
                                      method="L-BFGS-B", bounds=bounds).x
                h_new = h_at(theta)
                if h_new <= 0.25 * h or rho >= self.rho_max:
                    break
                rho *= 10
            h = h_new
            alpha += rho * h
            if h <= self.h_tol or rho >= self.rho_max:
                break
        pos, neg, *_ = _blocks(theta, d, m)
        W = np.sqrt(((pos - neg) ** 2).sum(axis=1).T)
        return W, FitInfo(iterations=outer, h=h, converged=h <= self.h_tol)
