"""NOTEARS (Zheng et al. 2018): three learners on one batched augmented-Lagrangian solver.

All three solve   min_W  L(W; X) + lambda * |W|_1   subject to   h(W) = tr(exp(W o W)) - d = 0,
with W split as W+ - W- (both >= 0, so the L1 term is linear), and the augmented Lagrangian
    L(W) + lambda * sum(W+ + W-) + rho/2 h(W)^2 + alpha h(W).
Each subproblem is solved from the last accepted iterate; then, as in the reference code,
rho *= 10 while h_new > h_prev / 4, otherwise alpha += rho * h_new, until h <= h_tol, rho >= rho_max
or max_iter accepted steps.

* ``notears-linear``: the reference linear NOTEARS (loss l2 on centred data, logistic or Poisson).
* ``notears-lasso``: CausalNex's ``from_pandas_lasso``: l2 loss on raw data, rho up to 1e20.
* ``notears-mixed``: a loss per column kind (Gaussian, logistic, softmax), with intercepts.

The inner solver is our own projected L-BFGS (two-loop recursion on the free variables, projected
backtracking line search, scipy's L-BFGS-B stopping rules), vectorised over a batch of problems
that each run their own schedule; a fit of one dataset is the batch of one, so ``fit`` and
``fit_many`` run the same arithmetic.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
from scipy.special import expit, logsumexp

from ..errors import InputError
from .base import FitInfo, Learner

# Arrays are held batch-last: a problem is a column ([p, K] vectors, [d, d, K] matrices), so that
# each numpy call works on long contiguous rows. Sums over a problem's entries go through _sum0,
# which adds in a fixed order: numpy's own reductions change order with the array's shape, and a
# problem must get the same bits whether it is fitted alone or in a batch (on the paper's tiny
# binary data, where two columns are often equal, rounding decides which way an edge points).

# An objective maps (x [p, K], cols [K]) to (value [K], gradient [p, K], h [K], grad h [p, K]),
# where ``cols`` picks each problem's data out of the batch.
Objective = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]

_TAYLOR = 1.0 / np.cumprod(np.r_[1.0, np.arange(1.0, 17.0)])  # 1/k!, k = 0..16
_THETA = 0.8  # 0.8^17/17! < 1e-16: degree-16 Taylor is exact to double precision below this norm


def _sum0(a: np.ndarray) -> np.ndarray:
    """Sum over the first axis by pairwise halving, in an order that does not depend on the shape."""
    while a.shape[0] > 1:
        half = a.shape[0] // 2
        b = a[:half] + a[half:2 * half]
        if a.shape[0] % 2:
            b[0] += a[-1]
        a = b
    return a[0]


def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Matrix product of batch-last stacks: A [a, b, K] @ B [b, c, K] -> [a, c, K].

    Short inner dimensions by an explicit loop, long ones by numpy's matmul per problem; both do
    each problem's arithmetic independently of K.
    """
    if A.shape[1] <= 4:
        C = A[:, 0, None, :] * B[None, 0]
        for j in range(1, A.shape[1]):
            C += A[:, j, None, :] * B[None, j]
        return C
    return np.ascontiguousarray((A.transpose(2, 0, 1) @ B.transpose(2, 0, 1)).transpose(1, 2, 0))


def expm_nonneg(A: np.ndarray) -> np.ndarray:
    """exp(A) for a batch-last stack [d, d, K] of entrywise nonnegative matrices (such as W o W).

    Taylor series of degree 16 (every term is nonnegative, so truncation is the only error,
    below 1e-16 once the max row sum is <= 0.8), evaluated by Paterson-Stockmeyer in A^4,
    after scaling each matrix by 2^-s and squaring it back s times (s per matrix).
    """
    norm = np.nan_to_num(_sum0(A.transpose(1, 0, 2)).max(axis=0), nan=np.inf, posinf=1e300)
    s = np.clip(np.ceil(np.log2(np.maximum(norm, 1e-300) / _THETA)), 0, 64).astype(int)
    A = A * np.ldexp(1.0, -s)
    powers = [np.eye(A.shape[0])[:, :, None], A, _mm(A, A)]
    powers.append(_mm(powers[2], A))
    A4 = _mm(powers[3], A)
    E = _TAYLOR[16] * A4
    for j in (3, 2, 1, 0):
        E = sum(_TAYLOR[4 * j + r] * powers[r] for r in range(4)) + (_mm(A4, E) if j < 3 else E)
    for q in range(1, int(s.max(initial=0)) + 1):
        E = np.where(s >= q, _mm(E, E), E)
    return E


def acyclicity(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """h(W) = tr(exp(W o W)) - d and its gradient exp(W o W)^T o 2W, for a stack [d, d, K]."""
    d = W.shape[0]
    E = expm_nonneg(W * W)
    return _sum0(E[np.arange(d), np.arange(d)]) - d, E.transpose(1, 0, 2) * W * 2


def solve_batch(objective: Objective, x0: np.ndarray, lower: np.ndarray, *, max_iter: int, h_tol: float,
                rho_max: float, memory: int = 10, pgtol: float = 1e-5, ftol: float = 2.220446049250313e-9,
                max_inner: int = 15000, max_ls: int = 20) -> tuple[np.ndarray, list[FitInfo]]:
    """Run the NOTEARS augmented Lagrangian on a batch of problems in lockstep.

    ``x0`` [p, B] are the starting points (one column per problem), ``lower`` [p] the lower
    bounds (0 for W+/W-, -inf for free parameters such as intercepts); there are no upper bounds.
    Every tick evaluates the objective once at each unfinished problem's trial point; each problem
    then moves through its own line search, L-BFGS iteration and outer (rho, alpha) schedule.
    An inner solve stops as scipy's L-BFGS-B does: max |projected gradient| <= pgtol, relative
    decrease <= ftol, max_inner iterations, or max_ls failed line-search steps.
    Returns the final x [p, B] and one FitInfo per problem.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _Batch(objective, x0.astype(np.float64), lower[:, None], max_iter, h_tol, rho_max, memory, pgtol,
                      ftol, max_inner, max_ls).run()


class _Batch:
    """The state of B augmented-Lagrangian runs, one column each; finished columns are dropped."""

    _PER_COL = ("cols", "x_est", "h_est", "rho", "alpha", "outer", "x", "f", "g", "h", "S", "Y", "valid",
                "d", "t", "nls", "inner", "trial", "start", "dead")

    def __init__(self, objective: Objective, x0: np.ndarray, lower: np.ndarray, max_iter: int, h_tol: float,
                 rho_max: float, memory: int, pgtol: float, ftol: float, max_inner: int, max_ls: int) -> None:
        p, B = x0.shape
        self.objective, self.lower = objective, lower
        self.max_iter, self.h_tol, self.rho_max = max_iter, h_tol, rho_max
        self.pgtol, self.ftol, self.max_inner, self.max_ls = pgtol, ftol, max_inner, max_ls
        self.cols = np.arange(B)                      # original index of each live column
        self.x_est, self.h_est = x0.copy(), np.full(B, np.inf)
        self.rho, self.alpha, self.outer = np.ones(B), np.zeros(B), np.zeros(B, dtype=int)
        self.x, self.f, self.g, self.h = x0.copy(), np.zeros(B), np.zeros((p, B)), np.zeros(B)
        self.S, self.Y = np.zeros((memory, p, B)), np.zeros((memory, p, B))   # newest pair first
        self.valid = np.zeros((memory, B), dtype=bool)
        self.d, self.t, self.nls = np.zeros((p, B)), np.zeros(B), np.zeros(B, dtype=int)
        self.inner = np.zeros(B, dtype=int)
        self.trial, self.start = x0.copy(), np.ones(B, dtype=bool)
        self.dead = np.zeros(B, dtype=bool)          # finished, awaiting compaction
        self.out_x, self.out_info = x0.copy(), [FitInfo() for _ in range(B)]

    def run(self) -> tuple[np.ndarray, list[FitInfo]]:
        while self.cols.size:
            self.tick()
        return self.out_x, self.out_info

    def tick(self) -> None:
        """One objective evaluation for every live problem, then each problem's next move."""
        fl, gl, h, gh = self.objective(self.trial, self.cols)
        F = fl + (0.5 * self.rho * h + self.alpha) * h
        G = gl + (self.rho * h + self.alpha) * gh
        step = self.trial - self.x
        slope = _sum0(self.g * step)
        ok = ~self.start & (F <= self.f + 1e-4 * slope)
        accept = self.start | ok
        fail = ~accept
        self.remember(ok, step, G - self.g)
        stalled = ok & (self.f - F <= self.ftol * np.maximum(np.maximum(np.abs(self.f), np.abs(F)), 1.0))
        # a failed step backtracks by safeguarded quadratic interpolation
        quad = np.nan_to_num(self.t * -slope / (2.0 * (F - self.f - slope)), nan=0.0)
        self.t = np.where(fail, np.clip(quad, 0.1 * self.t, 0.5 * self.t), self.t)
        self.nls = np.where(fail, self.nls + 1, 0)
        self.x = np.where(accept, self.trial, self.x)
        self.g = np.where(accept, G, self.g)
        self.f, self.h = np.where(accept, F, self.f), np.where(accept, h, self.h)
        self.inner += ok
        pg = np.abs(self.x - np.maximum(self.x - self.g, self.lower)).max(axis=0)
        done = accept & ((pg <= self.pgtol) | stalled | (self.inner >= self.max_inner))
        done |= fail & (self.nls >= self.max_ls)
        self.new_direction(accept & ~done)
        self.trial = np.where(fail, np.maximum(self.x + self.t * self.d, self.lower), self.trial)
        self.start[:] = False
        if done.any():
            self.outer_step(done)

    def remember(self, ok: np.ndarray, s: np.ndarray, y: np.ndarray) -> None:
        """Push (s, y) onto the L-BFGS memory of the problems in ``ok`` with positive curvature."""
        push = ok & (_sum0(s * y) > 2.2e-16 * _sum0(y * y))
        if push.any():
            self.S = np.where(push, np.concatenate([s[None], self.S[:-1]]), self.S)
            self.Y = np.where(push, np.concatenate([y[None], self.Y[:-1]]), self.Y)
            self.valid = np.where(push, np.concatenate([push[None], self.valid[:-1]]), self.valid)

    def new_direction(self, cols: np.ndarray) -> None:
        """A quasi-Newton step in the free variables, for the problems in ``cols``.

        Variables at their bound with a positive gradient are held; the two-loop recursion runs
        on the memory restricted to the free variables (pairs without positive curvature there
        are skipped). Without memory, or without descent, the step is steepest descent of length
        1 / |g|, as L-BFGS-B's first step.
        """
        free = (self.x > self.lower) | (self.g < 0)
        Yf = self.Y * free
        sy, yy = _sum0((self.S * Yf).transpose(1, 0, 2)), _sum0((Yf * Yf).transpose(1, 0, 2))
        use = self.valid & (sy > 2.2e-16 * yy)
        rs = np.where(use, 1.0 / np.where(use, sy, 1.0), 0.0)
        q = np.where(free, self.g, 0.0)
        a = np.zeros_like(rs)
        for k in range(rs.shape[0]):
            a[k] = rs[k] * _sum0(self.S[k] * q)
            q = q - a[k] * Yf[k]
        newest = np.argmax(use, axis=0)[None]
        ys, yy = np.take_along_axis(sy, newest, 0)[0], np.take_along_axis(yy, newest, 0)[0]
        r = np.where(use.any(axis=0), ys / np.where(yy > 0, yy, 1.0), 1.0) * q
        for k in reversed(range(rs.shape[0])):
            r = r + (a[k] - rs[k] * _sum0(Yf[k] * r)) * self.S[k]
        d = np.where(free, -r, 0.0)
        descent = _sum0(d * self.g) < 0
        d = np.where(descent, d, np.where(free, -self.g, 0.0))
        first = ~descent | ~use.any(axis=0)
        t = np.where(first, 1.0 / np.maximum(np.sqrt(_sum0(d * d)), 1e-300), 1.0)
        self.d = np.where(cols, d, self.d)
        self.t = np.where(cols, t, self.t)
        self.trial = np.where(cols, np.maximum(self.x + t * d, self.lower), self.trial)

    def outer_step(self, done: np.ndarray) -> None:
        """The augmented-Lagrangian update for problems whose subproblem just finished."""
        done = done & ~self.dead
        worse = done & (self.h > 0.25 * self.h_est)
        self.rho = np.where(worse, self.rho * 10.0, self.rho)
        take = done & (~worse | (self.rho >= self.rho_max))
        self.x_est = np.where(take, self.x, self.x_est)
        self.h_est = np.where(take, self.h, self.h_est)
        self.alpha = np.where(take, self.alpha + self.rho * self.h, self.alpha)
        self.outer += take
        finished = take & ((self.h_est <= self.h_tol) | (self.rho >= self.rho_max) | (self.outer >= self.max_iter))
        # a new subproblem starts from the last accepted iterate, with an empty memory
        restart = done & ~finished
        self.trial = np.where(restart, self.x_est, self.trial)
        self.x = np.where(restart, self.x_est, self.x)
        self.start |= restart
        self.inner[restart] = 0
        self.valid[:, restart] = False
        for i in np.flatnonzero(finished):
            self.out_x[:, self.cols[i]] = self.x_est[:, i]
            self.out_info[self.cols[i]] = FitInfo(iterations=int(self.outer[i]), h=float(self.h_est[i]),
                                                  converged=bool(self.h_est[i] <= self.h_tol))
        self.dead |= finished
        if self.dead.sum() >= max(1, self.cols.size // 8):
            for name in self._PER_COL:
                setattr(self, name, getattr(self, name)[..., ~self.dead])


# -- W = W+ - W- over the allowed entries ---------------------------------------------------

def _l2_loss(G: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """0.5/n |X - XW|^2 = 0.5 tr((I-W)^T G (I-W)) with G = X^T X / n; gradient -G (I-W)."""
    d = W.shape[0]
    R = np.eye(d)[:, :, None] - W
    GR = _mm(G, R)
    return 0.5 * _sum0((R * GR).reshape(d * d, -1)), -GR


def _logistic_loss(X: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1/n sum(log(1 + e^M) - X o M) with M = XW; gradient X^T (sigmoid(M) - X) / n."""
    n, d, _ = X.shape
    M = _mm(X, W)
    value = _sum0((np.logaddexp(0.0, M) - X * M).reshape(n * d, -1)) / n
    return value, _mm(X.transpose(1, 0, 2), expit(M) - X) / n


def _poisson_loss(X: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1/n sum(e^M - X o M) with M = XW; gradient X^T (e^M - X) / n."""
    n, d, _ = X.shape
    M = _mm(X, W)
    S = np.exp(M)
    return _sum0((S - X * M).reshape(n * d, -1)) / n, _mm(X.transpose(1, 0, 2), S - X) / n


_LOSSES = {"l2": _l2_loss, "logistic": _logistic_loss, "poisson": _poisson_loss}


def fit_edges(X: np.ndarray, allowed: np.ndarray, *, lam: float, loss: str, max_iter: int, h_tol: float,
              rho_max: float) -> list[tuple[np.ndarray, FitInfo]]:
    """NOTEARS on a stack X [B, n, d]: min L(W) + lam |W|_1 s.t. h(W) = 0, one W per problem.

    Only the entries where ``allowed`` is True are variables (as W+ and W-, bounded below by 0);
    the others, the diagonal among them, stay 0 (the reference's (0, 0) bounds). Starts at W = 0.
    """
    B, n, d = X.shape
    free = np.flatnonzero(allowed)
    m = free.size
    Xt = np.ascontiguousarray(X.transpose(1, 2, 0))                       # [n, d, B]
    data = _mm(Xt.transpose(1, 0, 2), Xt) / n if loss == "l2" else Xt     # Gram [d, d, B] for l2
    loss_fn = _LOSSES[loss]

    def objective(x: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, ...]:
        W = np.zeros((d * d, x.shape[1]))
        W[free] = x[:m] - x[m:]
        W = W.reshape(d, d, -1)
        value, grad = loss_fn(data[..., cols], W)
        h, grad_h = acyclicity(W)
        gW, ghW = grad.reshape(d * d, -1)[free], grad_h.reshape(d * d, -1)[free]
        return value + lam * _sum0(x), np.concatenate([gW + lam, lam - gW]), h, np.concatenate([ghW, -ghW])

    x, infos = solve_batch(objective, np.zeros((2 * m, B)), np.zeros(2 * m),
                           max_iter=max_iter, h_tol=h_tol, rho_max=rho_max)
    out = []
    for b in range(B):
        W = np.zeros(d * d)
        W[free] = x[:m, b] - x[m:, b]
        out.append((W.reshape(d, d), infos[b]))
    return out


def _check_schedule(name: str, max_iter: Any, h_tol: Any) -> None:
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise InputError(f"{name}: max_iter must be an integer >= 1, got {max_iter!r}")
    if not isinstance(h_tol, (int, float)) or not h_tol > 0:
        raise InputError(f"{name}: h_tol must be a number > 0, got {h_tol!r}")


def _check_weight(name: str, field: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise InputError(f"{name}: {field} must be a number >= 0, got {value!r}")


class NotearsLinear(Learner):
    """Linear NOTEARS as in Zheng et al. (2018) and their reference code.

    Loss ``l2`` (0.5/n |X - XW|^2 on column-centred X), ``logistic`` (0/1 data) or ``poisson``
    (counts), plus lambda1 |W|_1; rho grows tenfold while h does not fall below a quarter of its
    previous value; stops at h <= h_tol, rho >= rho_max or max_iter dual steps.
    """

    name = "notears-linear"
    description = "NOTEARS, linear SEM, augmented Lagrangian with exp-trace acyclicity (Zheng et al. 2018)"

    def __init__(self, *, lambda1: float = 0.1, loss: str = "l2", max_iter: int = 100, h_tol: float = 1e-8,
                 rho_max: float = 1e16, w_threshold: float = 0.3, **common: Any) -> None:
        super().__init__(w_threshold=w_threshold, **common)
        self.lambda1, self.loss, self.max_iter, self.h_tol, self.rho_max = lambda1, loss, max_iter, h_tol, rho_max
        _check_weight(self.name, "lambda1", lambda1)
        _check_schedule(self.name, max_iter, h_tol)
        if loss not in _LOSSES:
            raise InputError(f"{self.name}: loss must be one of {', '.join(_LOSSES)}, got {loss!r}")
        if not isinstance(rho_max, (int, float)) or not rho_max > 1:
            raise InputError(f"{self.name}: rho_max must be a number > 1, got {rho_max!r}")

    def _solve(self, X: np.ndarray, allowed: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        return self._solve_many([X], allowed)[0]

    def _solve_many(self, Xs: list[np.ndarray], allowed: np.ndarray) -> list[tuple[np.ndarray, FitInfo]]:
        X = np.stack(Xs)
        if self.loss == "l2":
            X = X - X.mean(axis=1, keepdims=True)
        elif self.loss == "logistic" and not np.isin(X, (0.0, 1.0)).all():
            raise InputError(f"{self.name}: loss 'logistic' needs 0/1 data")
        elif self.loss == "poisson" and (X < 0).any():
            raise InputError(f"{self.name}: loss 'poisson' needs nonnegative data")
        return fit_edges(X, allowed, lam=self.lambda1, loss=self.loss, max_iter=self.max_iter,
                         h_tol=self.h_tol, rho_max=self.rho_max)


class NotearsLasso(Learner):
    """CausalNex's ``from_pandas_lasso``: linear NOTEARS with an L1 weight ``beta``.

    The same augmented Lagrangian as ``notears-linear`` with loss l2, but on the raw (uncentred)
    data and with CausalNex's rho ceiling of 1e20. CausalNex has no default for beta; ours is 0.1.
    Its other defaults are CausalNex's: w_threshold 0, max_iter 100, h_tol 1e-8. The paper used
    beta=0.01, w_threshold=0.8, max_iter=50.
    """

    name = "notears-lasso"
    description = "NOTEARS with lasso as in CausalNex's from_pandas_lasso (the paper's learner)"
    RHO_MAX = 1e20

    def __init__(self, *, beta: float = 0.1, max_iter: int = 100, h_tol: float = 1e-8,
                 w_threshold: float = 0.0, **common: Any) -> None:
        super().__init__(w_threshold=w_threshold, **common)
        self.beta, self.max_iter, self.h_tol = beta, max_iter, h_tol
        _check_weight(self.name, "beta", beta)
        _check_schedule(self.name, max_iter, h_tol)

    def _solve(self, X: np.ndarray, allowed: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        return self._solve_many([X], allowed)[0]

    def _solve_many(self, Xs: list[np.ndarray], allowed: np.ndarray) -> list[tuple[np.ndarray, FitInfo]]:
        return fit_edges(np.stack(Xs), allowed, lam=self.beta, loss="l2", max_iter=self.max_iter,
                         h_tol=self.h_tol, rho_max=self.RHO_MAX)
