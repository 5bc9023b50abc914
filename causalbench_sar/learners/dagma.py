"""DAGMA (Bello, Aragam and Ravikumar 2022, "DAGMA: Learning DAGs via M-matrices and a
log-determinant acyclicity characterization"), linear and MLP, in numpy.

Acyclicity is the log-det function  h_s(W) = -log det(sI - W o W) + d log s,  defined on the
domain where sI - W o W is an M-matrix (spectral radius of W o W below s); there h_s >= 0 with
equality exactly for DAGs, and h_s grows to infinity at the boundary, so it acts as a barrier.
Forbidden edges are held at 0 by Adam's mask. Required edges (mask R) enter h_s as edges that are
always there, W o W + c R with c = ``base.REQUIRED_WEIGHT`` (``notears_solver``'s docstring gives
the reasoning): W = 0 is still inside the domain (R is acyclic), h_s is 0 exactly when W's edges
plus the required ones form a DAG, and the gradient keeps its form with (sI - W o W - c R)^{-T};
the base class keeps a required edge whatever its weight.

Central path (shared by both learners): for t = 1..T minimise  mu_t score + h_{s_t}  from the
last solution, with mu_{t+1} = mu_factor * mu_t. Each inner problem runs Adam (betas 0.99,
0.999) for up to ``warm_iter`` steps (``max_iter`` in the last), stopping early when the
objective changes by at most ``tol`` (relative) between checks every ``checkpoint`` steps. A step
that leaves the domain (some entry of (sI - W o W)^{-1} negative) is, in dagma-linear while
s_t > 0.9, first taken back and retried at half the learning rate inside the inner problem, as the
authors' linear code does (``_adam`` with ``backtrack``). Otherwise (the first step, s_t <= 0.9,
or dagma-mlp, whose authors' code does not backtrack) it abandons the inner problem, which is
restarted from its start point with half the learning rate and s_t + 0.1 (a larger domain), as
the authors' linear code does (their nonlinear code resets s_t to 1); after ``max_restarts`` such
restarts the fit keeps the last central-path point and reports ``converged = False``. ``info_.iterations`` counts every Adam
step (restarts included); ``info_.h`` is the NOTEARS h(W) = tr exp(W o W) - d of the final W,
and ``converged`` is whether every inner problem finished inside the domain and h(W) <= ``h_tol``
(default 1e-6).

dagma-linear: score Q(W) + lambda1 ||W||_1 with Q(W) = 1/(2n) ||X - XW||^2
= 1/2 tr((I - W)^T C (I - W)), C = X^T X / n of centred X. Gradients: dQ/dW = -C (I - W),
dh_s/dW = 2 W o (sI - W o W)^{-T}. Defaults (the paper's): lr 3e-4, s = 1, .9, .8, .7, .6, T = 5.
W starts at zero, so a fit is deterministic: no seed. The default path ends near h = 1e-8 on ER2
graphs with d=10, n=1000.

dagma-mlp: one MLP per variable, f_j(x) = sum_k v_jk sigmoid(a_jk . x + b_jk) + c_j over all d
inputs (the network and backpropagation of ``nonlinear.py``), W_ij = ||(a_j1[i], ..., a_jm[i])||_2,
so W o W = A with A_ij = sum_k a_jk[i]^2 (the paper's section 4.2). The score is the log-MSE of
the authors' nonlinear code plus penalties,

    d/2 log(||X - f(X)||^2 / n) + lambda1 ||a||_1 + lambda2/2 (||a||^2 + ||v||^2),

(their L2 term is Adam weight decay mu lambda2 on every parameter, i.e. the same gradient on a
and v; biases are not penalised here). As there, a and b start at 0 and v, c ~ U(+-1/sqrt(m))
from numpy's generator for ``seed`` (so ``deterministic`` is False), L1 enters by its
subgradient lambda1 sign(a), and forbidden inputs (i = j and edges outside ``allowed``) are held at
exactly 0 by Adam's mask. Paper defaults kept: 10 hidden units, lambda1 = 0.02, lambda2 = 0.005,
mu_init 0.1, mu_factor 0.1, s = 1, T = 4, w_threshold 0.3. Changed for this CPU: the authors run
5e4 warm / 8e4 final Adam steps at lr 2e-4 (2.3e5 steps; at about 2 ms a step for d=10, n=1000
on our shared 2-core machine that is 7-8 minutes a fit); the defaults here take 5e3 / 1e4 steps at
lr 2e-3 (2.5e4 steps, under a minute, about the same total step length lr x steps), and on ER2
d=10 graph 0 a run of 1e4 steps at lr 5e-3 gave the same SHD. The log-MSE is invariant to one
common scale of X while lambda1 is fixed, so where column variances differ by orders of magnitude
the gradient into a weak column's net at a = 0 can stay below lambda1 and its edges never open:
on er-linear graph 1 (variances 1 to 3.9e3) the default fit returned 3 edges for 20 true ones (SHD 17).
"""
from __future__ import annotations

from typing import Any, Callable, ClassVar, Sequence

import numpy as np

from ..errors import InputError
from .base import FitInfo, Learner, check_int, check_number
from .golem import required_offset, notears_h
from .nonlinear import check_mlp_params, mlp_backward, mlp_forward

# The inner problem at one (mu, s): its gradient and its objective, each None outside the domain.
Gradient = Callable[[np.ndarray], "np.ndarray | None"]
Objective = Callable[[np.ndarray], "float | None"]


def _adam(x: np.ndarray, mask: np.ndarray, gradient: Gradient, objective: Objective, *, lr: float,
          num_iter: int, beta1: float, beta2: float, tol: float,
          checkpoint: int, backtrack: bool = False) -> tuple[np.ndarray, int, bool]:
    """Adam from x, entries where ``mask`` is 0 held at 0; returns (x, steps, stayed in domain).

    Stops when the objective changes by at most ``tol`` relative between checks every
    ``checkpoint`` steps. When a step leaves the domain: without ``backtrack`` it returns at once
    (not in domain); with it, as the authors' linear code does, the step is taken back and
    retried with half the learning rate (kept halved from then on) until it lands inside, and the
    problem counts as solved (in domain) once the rate falls below 1e-16. A start outside the
    domain always returns at once.
    """
    m = np.zeros_like(x)
    v = np.zeros_like(x)
    previous = np.inf
    start, direction = x, None
    t = 0
    while True:
        grad = gradient(x)
        while grad is None:
            if direction is None or not backtrack:
                return x, max(t, 1), False
            lr /= 2
            if lr <= 1e-16:
                return start, t, True
            x = (start - lr * direction[0] / direction[1]) * mask
            grad = gradient(x)
        if t and (t % checkpoint == 0 or t == num_iter):
            value = objective(x)  # in the domain: the gradient exists there
            if abs(previous - value) <= tol * abs(value):
                return x, t, True
            previous = value
        if t == num_iter:
            return x, t, True
        t += 1
        m = beta1 * m + (1 - beta1) * grad
        v = beta2 * v + (1 - beta2) * grad * grad
        direction = (m / (1 - beta1 ** t), np.sqrt(v / (1 - beta2 ** t)) + 1e-8)
        start, x = x, (x - lr * direction[0] / direction[1]) * mask


def _barrier_inverse(A: np.ndarray, s: float) -> np.ndarray | None:
    """(sI - A)^{-1} for A = W o W, or None when sI - A is no M-matrix (a negative entry)."""
    M_inv = np.linalg.inv(s * np.eye(A.shape[0]) - A)
    return None if np.any(M_inv < -1e-16) else M_inv


def _log_det_h(A: np.ndarray, s: float) -> float | None:
    """h_s = -log det(sI - A) + d log s, or None outside the domain."""
    if _barrier_inverse(A, s) is None:
        return None
    return float(-np.linalg.slogdet(s * np.eye(A.shape[0]) - A)[1] + A.shape[0] * np.log(s))


class _Dagma(Learner):
    """Shared parameters, validation and central path of the DAGMA learners."""

    # Whether a step out of the domain is first taken back at half the learning rate, inside the
    # inner problem (the authors' linear code, while s > 0.9), before the problem is restarted.
    backtracks: ClassVar[bool] = False
    solver_constraints: ClassVar[frozenset[str]] = frozenset({"forbidden", "required"})

    def __init__(self, *, lambda1: float, T: int, mu_init: float, s: float | Sequence[float],
                 warm_iter: int, max_iter: int, lr: float, mu_factor: float = 0.1,
                 beta1: float = 0.99, beta2: float = 0.999, tol: float = 1e-6,
                 checkpoint: int = 1000, max_restarts: int = 10, h_tol: float = 1e-6,
                 **common: Any) -> None:
        super().__init__(**common)
        for key, value in (("T", T), ("warm_iter", warm_iter), ("max_iter", max_iter),
                           ("checkpoint", checkpoint)):
            check_int(self.name, key, value)
        check_int(self.name, "max_restarts", max_restarts, 0)
        for key, value in (("mu_init", mu_init), ("lr", lr), ("tol", tol), ("h_tol", h_tol)):
            check_number(self.name, key, value, strict=True)
        check_number(self.name, "lambda1", lambda1)
        if not 0 < mu_factor < 1:
            raise InputError(f"{self.name}: mu_factor must be in (0, 1), got {mu_factor}")
        for key, value in (("beta1", beta1), ("beta2", beta2)):
            if not 0 <= value < 1:
                raise InputError(f"{self.name}: {key} must be in [0, 1), got {value}")
        schedule = [s] if isinstance(s, (int, float)) else list(s)
        if not schedule or not all(isinstance(x, (int, float)) and x > 0 for x in schedule):
            raise InputError(f"{self.name}: s must be a positive number or a list of them, got {s!r}")
        self.lambda1 = lambda1
        self.T = T
        self.mu_init = mu_init
        self.mu_factor = mu_factor
        self.s = s
        self.warm_iter = warm_iter
        self.max_iter = max_iter
        self.lr = lr
        self.beta1 = beta1
        self.beta2 = beta2
        self.tol = tol
        self.checkpoint = checkpoint
        self.max_restarts = max_restarts
        self.h_tol = h_tol

    def _path(self, x: np.ndarray, mask: np.ndarray,
              problem: Callable[[float, float], tuple[Gradient, Objective]]) -> tuple[np.ndarray, int, bool]:
        """The T central-path steps from x; returns x, Adam steps taken, stayed in domain.

        Step t solves ``problem(mu_t, s_t)`` by Adam from the last solution, with
        mu_{t+1} = mu_factor * mu_t and s_t from the schedule ``s`` (its last value repeated).
        """
        schedule = [self.s] if isinstance(self.s, (int, float)) else list(self.s)
        schedule += [schedule[-1]] * (self.T - len(schedule))
        mu, steps = self.mu_init, 0
        for t in range(self.T):
            lr, s = self.lr, float(schedule[t])
            num_iter = self.max_iter if t == self.T - 1 else self.warm_iter
            for _ in range(self.max_restarts + 1):
                x_new, taken, ok = _adam(x, mask, *problem(mu, s), lr=lr, num_iter=num_iter,
                                         beta1=self.beta1, beta2=self.beta2, tol=self.tol,
                                         checkpoint=self.checkpoint, backtrack=self.backtracks and s > 0.9)
                steps += taken
                if ok:
                    x = x_new
                    break
                lr, s = lr / 2, s + 0.1
            else:
                return x, steps, False
            mu *= self.mu_factor
        return x, steps, True


class DagmaLinear(_Dagma):
    """DAGMA with the least-squares score: a central path of log-det-barrier problems."""

    name: ClassVar[str] = "dagma-linear"
    description: ClassVar[str] = "DAGMA, least squares + L1, log-det acyclicity barrier (Bello et al. 2022)"
    backtracks: ClassVar[bool] = True
    # C, W, Adam's moments and mask, the barrier's sI - A and its inverse, gradient and objective
    # temporaries: 17-25 d x d arrays measured at d = 60-120 (tracemalloc), with a margin.
    square_arrays: ClassVar[int] = 28

    def __init__(self, *, lambda1: float = 0.03, T: int = 5, mu_init: float = 1.0,
                 s: float | Sequence[float] = (1.0, 0.9, 0.8, 0.7, 0.6), warm_iter: int = 30000,
                 max_iter: int = 60000, lr: float = 3e-4, **kwargs: Any) -> None:
        super().__init__(lambda1=lambda1, T=T, mu_init=mu_init, s=s, warm_iter=warm_iter,
                         max_iter=max_iter, lr=lr, **kwargs)

    def _solve(self, X: np.ndarray, allowed: np.ndarray, required: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        """Follow the central path mu_init, mu_init * mu_factor, ... for T steps from W = 0."""
        Xc = X - X.mean(axis=0)
        C = Xc.T @ Xc / X.shape[0]
        eye = np.eye(C.shape[0])
        offset = required_offset(required)

        def problem(mu: float, s: float) -> tuple[Gradient, Objective]:
            def gradient(W: np.ndarray) -> np.ndarray | None:
                M_inv = _barrier_inverse(W * W + offset, s)
                if M_inv is None:
                    return None
                return mu * (-C @ (eye - W) + self.lambda1 * np.sign(W)) + 2 * W * M_inv.T

            def objective(W: np.ndarray) -> float | None:
                h = _log_det_h(W * W + offset, s)
                A = eye - W
                return None if h is None else (mu * (0.5 * np.sum(A * (C @ A))
                                                     + self.lambda1 * np.abs(W).sum()) + h)
            return gradient, objective

        W, steps, in_domain = self._path(np.zeros(C.shape), allowed.astype(np.float64), problem)
        h = notears_h(W, required)
        return W, FitInfo(iterations=steps, h=h, converged=in_domain and h <= self.h_tol)


def _mlp_blocks(theta: np.ndarray, d: int, m: int) -> tuple[np.ndarray, ...]:
    """Views a [j, k, i], b [j, k], v [j, k], c [j] of the flat DAGMA-MLP parameter vector."""
    sizes = np.cumsum([0, d * m * d, d * m, d * m, d])
    a, b, v, c = (theta[sizes[k]:sizes[k + 1]] for k in range(4))
    return a.reshape(d, m, d), b.reshape(d, m), v.reshape(d, m), c


def dagma_mlp_objective(theta: np.ndarray, X: np.ndarray, m: int, *, mu: float, s: float,
                        lambda1: float, lambda2: float,
                        offset: np.ndarray | float = 0.0) -> tuple[float, np.ndarray] | None:
    """The DAGMA-MLP inner objective (module docstring) at theta and its (sub)gradient, or None
    when A = sum_k a_jk[i]^2 + offset (c R, the required edges) leaves the domain (sI - A not an
    M-matrix).

    d/dR of d/2 log(||R||^2 / n) is d R / ||R||^2; d h_s / dA = (sI - A)^{-T}, so
    d h_s / d a_jk[i] = 2 a_jk[i] [(sI - A)^{-1}]_ji; the L1 term contributes lambda1 sign(a).
    """
    n, d = X.shape
    a, b, v, c = _mlp_blocks(theta, d, m)
    A = (a * a).sum(axis=1).T + offset
    M_inv = _barrier_inverse(A, s)
    if M_inv is None:
        return None
    H, R = mlp_forward(a, b, v, c, X)
    rss = (R * R).sum()
    h = -np.linalg.slogdet(s * np.eye(d) - A)[1] + d * np.log(s)
    value = mu * (0.5 * d * np.log(rss / n) + lambda1 * np.abs(a).sum()
                  + 0.5 * lambda2 * ((a * a).sum() + (v * v).sum())) + h
    da, db, dv, dc = mlp_backward(mu * d * R / rss, H, v, X)
    da = da + mu * (lambda1 * np.sign(a) + lambda2 * a) + 2.0 * a * M_inv[:, None, :]
    dv = dv + mu * lambda2 * v
    return float(value), np.concatenate([da.ravel(), db.ravel(), dv.ravel(), dc])


class DagmaMLP(_Dagma):
    """DAGMA-MLP: one MLP per variable, the log-det barrier on its first-layer group norms."""

    name: ClassVar[str] = "dagma-mlp"
    description: ClassVar[str] = "nonlinear DAGMA with one MLP per variable, log-det acyclicity (Bello et al. 2022)"
    deterministic: ClassVar[bool] = False
    # a, its mask, Adam's moments, gradient and the step's temporaries: 13.7-14.3 d x d x hidden
    # arrays measured at d = 60-120, hidden 5-10 (tracemalloc), with a margin.
    hidden_arrays: ClassVar[int] = 16

    def __init__(self, *, hidden: int = 10, lambda1: float = 0.02, lambda2: float = 0.005,
                 seed: int = 0, T: int = 4, mu_init: float = 0.1, s: float | Sequence[float] = 1.0,
                 warm_iter: int = 5000, max_iter: int = 10000, lr: float = 2e-3,
                 **kwargs: Any) -> None:
        super().__init__(lambda1=lambda1, T=T, mu_init=mu_init, s=s, warm_iter=warm_iter,
                         max_iter=max_iter, lr=lr, **kwargs)
        check_mlp_params(self.name, hidden, lambda2, seed)
        self.hidden = hidden
        self.lambda2 = lambda2
        self.seed = seed

    def _solve(self, X: np.ndarray, allowed: np.ndarray, required: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        """The central path from a = b = 0 and random output layers v, c ~ U(+-1/sqrt(hidden))."""
        d, m = X.shape[1], self.hidden
        rng = np.random.default_rng(self.seed)
        theta = np.concatenate([np.zeros(d * m * d + d * m), rng.uniform(-1, 1, d * m + d) / np.sqrt(m)])
        mask = np.concatenate([np.broadcast_to(allowed.T[:, None, :], (d, m, d)).ravel(),
                               np.ones(2 * d * m + d)]).astype(np.float64)
        params = {"lambda1": self.lambda1, "lambda2": self.lambda2, "offset": required_offset(required)}

        def problem(mu: float, s: float) -> tuple[Gradient, Objective]:
            def gradient(theta: np.ndarray) -> np.ndarray | None:
                out = dagma_mlp_objective(theta, X, m, mu=mu, s=s, **params)
                return None if out is None else out[1]

            def objective(theta: np.ndarray) -> float | None:
                out = dagma_mlp_objective(theta, X, m, mu=mu, s=s, **params)
                return None if out is None else out[0]
            return gradient, objective

        theta, steps, in_domain = self._path(theta, mask, problem)
        a = _mlp_blocks(theta, d, m)[0]
        W = np.sqrt((a * a).sum(axis=1).T)
        h = notears_h(W, required)
        return W, FitInfo(iterations=steps, h=h, converged=in_domain and h <= self.h_tol)
