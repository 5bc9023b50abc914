"""DAGMA, linear (Bello, Aragam and Ravikumar 2022, "DAGMA: Learning DAGs via M-matrices and a
log-determinant acyclicity characterization"), in numpy.

Acyclicity is the log-det function  h_s(W) = -log det(sI - W o W) + d log s,  defined on the
domain where sI - W o W is an M-matrix (spectral radius of W o W below s); there h_s >= 0 with
equality exactly for DAGs, and h_s grows to infinity at the boundary, so it acts as a barrier.

Central path: for t = 1..T minimise  mu_t (Q(W) + lambda1 ||W||_1) + h_{s_t}(W)  from the last
solution, with Q(W) = 1/(2n) ||X - XW||^2 = 1/2 tr((I - W)^T C (I - W)), C = X^T X / n of
centred X, and mu_{t+1} = mu_factor * mu_t. Gradients: dQ/dW = -C (I - W),
dh_s/dW = 2 W o (sI - W o W)^{-T}. Each inner problem runs Adam (lr 3e-4, betas 0.99, 0.999) for
up to ``warm_iter`` steps (``max_iter`` in the last), stopping early when the objective changes
by at most ``tol`` (relative) between checks every ``checkpoint`` steps. A step that leaves the
domain (some entry of (sI - W o W)^{-1} negative) abandons the inner problem, which is restarted
from its start point with half the learning rate and s_t + 0.1 (a larger domain), as the
authors' code does; after ``max_restarts`` such restarts the fit keeps the last central-path
point and reports ``converged = False``.

W starts at zero, so a fit is deterministic: no seed. ``info_.iterations`` counts every Adam step
(restarts included); ``info_.h`` is the NOTEARS h(W) = tr exp(W o W) - d of the final W, and
``converged`` is whether every inner problem finished inside the domain and h(W) <= ``h_tol``
(default 1e-6; the default path ends near h = 1e-8 on ER2 graphs with d=10, n=1000).
"""
from __future__ import annotations

from typing import ClassVar, Sequence

import numpy as np

from ..errors import InputError
from .base import Edge, FitInfo, Learner
from .golem import notears_h


def _inner(W: np.ndarray, C: np.ndarray, mask: np.ndarray, *, mu: float, s: float, lambda1: float,
           lr: float, num_iter: int, beta1: float, beta2: float, tol: float,
           checkpoint: int) -> tuple[np.ndarray, int, bool]:
    """Adam on mu (Q + lambda1 |W|_1) + h_s from W; returns (W, steps taken, stayed in domain)."""
    d = W.shape[0]
    eye = np.eye(d)
    m = np.zeros_like(W)
    v = np.zeros_like(W)
    previous = np.inf
    for t in range(1, num_iter + 1):
        M_inv = np.linalg.inv(s * eye - W * W)
        if np.any(M_inv < -1e-16):
            return W, t, False
        grad = mu * (-C @ (eye - W) + lambda1 * np.sign(W)) + 2 * W * M_inv.T
        m = beta1 * m + (1 - beta1) * grad
        v = beta2 * v + (1 - beta2) * grad * grad
        W = (W - lr * (m / (1 - beta1 ** t)) / (np.sqrt(v / (1 - beta2 ** t)) + 1e-8)) * mask
        if t % checkpoint == 0 or t == num_iter:
            M = s * eye - W * W
            if np.any(np.linalg.inv(M) < -1e-16):
                return W, t, False
            A = eye - W
            objective = (mu * (0.5 * np.sum(A * (C @ A)) + lambda1 * np.abs(W).sum())
                         - np.linalg.slogdet(M)[1] + d * np.log(s))
            if abs(previous - objective) <= tol * abs(objective):
                return W, t, True
            previous = objective
    return W, num_iter, True


class DagmaLinear(Learner):
    """DAGMA with the least-squares score: a central path of log-det-barrier problems."""

    name: ClassVar[str] = "dagma-linear"
    description: ClassVar[str] = "DAGMA, least squares + L1, log-det acyclicity barrier (Bello et al. 2022)"

    def __init__(self, *, lambda1: float = 0.03, T: int = 5, mu_init: float = 1.0,
                 mu_factor: float = 0.1, s: float | Sequence[float] = (1.0, 0.9, 0.8, 0.7, 0.6),
                 warm_iter: int = 30000, max_iter: int = 60000, lr: float = 3e-4,
                 beta1: float = 0.99, beta2: float = 0.999, tol: float = 1e-6,
                 checkpoint: int = 1000, max_restarts: int = 10, h_tol: float = 1e-6,
                 w_threshold: float = 0.3, standardize: bool = False,
                 forbidden_edges: Sequence[Edge] | None = None,
                 required_edges: Sequence[Edge] | None = None) -> None:
        super().__init__(w_threshold=w_threshold, standardize=standardize,
                         forbidden_edges=forbidden_edges, required_edges=required_edges)
        for key, value in (("T", T), ("warm_iter", warm_iter), ("max_iter", max_iter),
                           ("checkpoint", checkpoint)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise InputError(f"{self.name}: {key} must be a positive integer, got {value!r}")
        if not isinstance(max_restarts, int) or isinstance(max_restarts, bool) or max_restarts < 0:
            raise InputError(f"{self.name}: max_restarts must be an integer >= 0, got {max_restarts!r}")
        for key, value in (("mu_init", mu_init), ("lr", lr), ("tol", tol), ("h_tol", h_tol)):
            if not value > 0:
                raise InputError(f"{self.name}: {key} must be > 0, got {value}")
        if not lambda1 >= 0:
            raise InputError(f"{self.name}: lambda1 must be >= 0, got {lambda1}")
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

    def _solve(self, X: np.ndarray, allowed: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        """Follow the central path mu_init, mu_init * mu_factor, ... for T steps from W = 0."""
        Xc = X - X.mean(axis=0)
        C = Xc.T @ Xc / X.shape[0]
        mask = allowed.astype(np.float64)
        schedule = [self.s] if isinstance(self.s, (int, float)) else list(self.s)
        schedule += [schedule[-1]] * (self.T - len(schedule))
        W, steps, in_domain = self._path(C, mask, schedule)
        h = notears_h(W)
        return W, FitInfo(iterations=steps, h=h, converged=in_domain and h <= self.h_tol)

    def _path(self, C: np.ndarray, mask: np.ndarray, schedule: list[float]) -> tuple[np.ndarray, int, bool]:
        """The T central-path steps from W = 0; returns W, Adam steps taken, stayed in domain."""
        W, mu, steps = np.zeros(C.shape), self.mu_init, 0
        for t in range(self.T):
            lr, s = self.lr, float(schedule[t])
            num_iter = self.max_iter if t == self.T - 1 else self.warm_iter
            for _ in range(self.max_restarts + 1):
                W_new, taken, ok = _inner(W, C, mask, mu=mu, s=s, lambda1=self.lambda1, lr=lr,
                                          num_iter=num_iter, beta1=self.beta1, beta2=self.beta2,
                                          tol=self.tol, checkpoint=self.checkpoint)
                steps += taken
                if ok:
                    W = W_new
                    break
                lr, s = lr / 2, s + 0.1
            else:
                return W, steps, False
            mu *= self.mu_factor
        return W, steps, True
