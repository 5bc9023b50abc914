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
backtracking line search, scipy's L-BFGS-B stopping rules; its memory is kept across subproblems
while rho is unchanged), vectorised over a batch of problems that each run their own schedule;
a fit of one dataset is the batch of one, so ``fit`` and ``fit_many`` give the same bits.
"""
from __future__ import annotations

from typing import Any, Callable, ClassVar

import numpy as np
from scipy.special import expit, logsumexp

from ..errors import InputError
from .base import FitInfo, Learner

# A batch holds one problem per row: [K, p] vectors, [K, d, d] matrices. Every dot product goes
# through np.vecdot and every matrix product through np.matmul, which compute each row or matrix
# alike whatever K is, so a problem gets the same bits fitted alone or in a batch (on the paper's
# tiny binary data, where two columns are often equal, rounding decides which way an edge points).

# An objective maps (x [K, p], rows [K]) to (value [K], gradient [K, p], h [K], grad h [K, p]),
# where ``rows`` picks each problem's data out of the batch.
Objective = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]

_TAYLOR = 1.0 / np.cumprod(np.r_[1.0, np.arange(1.0, 17.0)])  # 1/k!, k = 0..16
_THETA = 0.8  # 0.8^17/17! < 1e-16: degree-16 Taylor is exact to double precision below this norm


def expm_nonneg(A: np.ndarray) -> np.ndarray:
    """exp(A) for a stack [K, d, d] of entrywise nonnegative matrices (such as W o W).

    Taylor series of degree 16 (every term is nonnegative, so truncation is the only error,
    below 1e-16 once the max row sum is <= 0.8), evaluated by Paterson-Stockmeyer in A^4,
    after scaling each matrix by 2^-s and squaring it back s times (s per matrix).
    """
    norm = np.fmin(np.vecdot(A, np.ones(A.shape[-1])).max(axis=-1), 1e300)  # NaN and inf -> 1e300
    s = np.clip(np.ceil(np.log2(norm / _THETA)), 0, 64).astype(int)
    A = A * np.ldexp(1.0, -s)[:, None, None]
    powers = [np.eye(A.shape[-1]), A, A @ A]
    powers.append(powers[2] @ A)
    A4 = powers[3] @ A
    E = _TAYLOR[16] * A4
    for j in (3, 2, 1, 0):
        E = sum(_TAYLOR[4 * j + r] * powers[r] for r in range(4)) + (A4 @ E if j < 3 else E)
    for q in range(1, int(s.max(initial=0)) + 1):
        E = np.where((s >= q)[:, None, None], E @ E, E)
    return E


def acyclicity(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """h(W) = tr(exp(W o W)) - d and its gradient exp(W o W)^T o 2W, for a stack [K, d, d]."""
    E = expm_nonneg(W * W)
    return np.trace(E, axis1=1, axis2=2) - W.shape[-1], E.transpose(0, 2, 1) * W * 2


def solve_batch(objective: Objective, x0: np.ndarray, lower: np.ndarray, *, max_iter: int, h_tol: float,
                rho_max: float, memory: int = 7, pgtol: float = 1e-5, ftol: float = 2.220446049250313e-9,
                max_inner: int = 15000, max_ls: int = 20) -> tuple[np.ndarray, list[FitInfo]]:
    """Run the NOTEARS augmented Lagrangian on a batch of problems in lockstep.

    ``x0`` [B, p] are the starting points (one row per problem), ``lower`` [p] the lower
    bounds (0 for W+/W-, -inf for free parameters such as intercepts); there are no upper bounds.
    Every tick evaluates the objective once at each unfinished problem's trial point; each problem
    then moves through its own line search, L-BFGS iteration and outer (rho, alpha) schedule.
    An inner solve stops as scipy's L-BFGS-B does: max |projected gradient| <= pgtol, relative
    decrease <= ftol, max_inner iterations, or max_ls failed line-search steps. ``memory`` is the
    number of L-BFGS pairs (7 measured fastest on the paper's problems and on d = 20).
    Returns the final x [B, p] and one FitInfo per problem.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _Batch(objective, x0.astype(np.float64), lower, max_iter, h_tol, rho_max, memory, pgtol,
                      ftol, max_inner, max_ls).run()


class _Batch:
    """The state of B augmented-Lagrangian runs, one row each; finished rows are dropped."""

    _PER_ROW = ("rows", "x_est", "h_est", "rho", "alpha", "outer", "x", "f", "g", "h", "S", "Y", "valid",
                "d", "t", "nls", "inner", "trial", "start", "dead")

    def __init__(self, objective: Objective, x0: np.ndarray, lower: np.ndarray, max_iter: int, h_tol: float,
                 rho_max: float, memory: int, pgtol: float, ftol: float, max_inner: int, max_ls: int) -> None:
        B, p = x0.shape
        self.objective, self.lower = objective, lower
        self.max_iter, self.h_tol, self.rho_max = max_iter, h_tol, rho_max
        self.pgtol, self.ftol, self.max_inner, self.max_ls = pgtol, ftol, max_inner, max_ls
        self.rows = np.arange(B)                      # original index of each live row
        self.x_est, self.h_est = x0.copy(), np.full(B, np.inf)
        self.rho, self.alpha, self.outer = np.ones(B), np.zeros(B), np.zeros(B, dtype=int)
        self.x, self.f, self.g, self.h = x0.copy(), np.zeros(B), np.zeros((B, p)), np.zeros(B)
        self.S, self.Y = np.zeros((memory, B, p)), np.zeros((memory, B, p))   # newest pair first
        self.valid = np.zeros((memory, B), dtype=bool)
        self.d, self.t, self.nls = np.zeros((B, p)), np.zeros(B), np.zeros(B, dtype=int)
        self.inner = np.zeros(B, dtype=int)
        self.trial, self.start = x0.copy(), np.ones(B, dtype=bool)
        self.dead = np.zeros(B, dtype=bool)          # finished, awaiting compaction
        self.out_x, self.out_info = x0.copy(), [FitInfo() for _ in range(B)]

    def run(self) -> tuple[np.ndarray, list[FitInfo]]:
        while self.rows.size:
            self.tick()
        return self.out_x, self.out_info

    def tick(self) -> None:
        """One objective evaluation for every live problem, then each problem's next move."""
        fl, gl, h, gh = self.objective(self.trial, self.rows)
        F = fl + (0.5 * self.rho * h + self.alpha) * h
        G = gl + (self.rho * h + self.alpha)[:, None] * gh
        step = self.trial - self.x
        slope = np.vecdot(self.g, step)
        ok = ~self.start & (F <= self.f + 1e-4 * slope)
        accept = self.start | ok
        fail = ~accept
        self.remember(ok, step, G - self.g)
        stalled = ok & (self.f - F <= self.ftol * np.maximum(np.maximum(np.abs(self.f), np.abs(F)), 1.0))
        # a failed step backtracks by safeguarded quadratic interpolation
        quad = self.t * -slope / (2.0 * (F - self.f - slope))
        self.t = np.where(fail, np.fmax(np.fmin(quad, 0.5 * self.t), 0.1 * self.t), self.t)  # NaN -> t/2
        self.nls = np.where(fail, self.nls + 1, 0)
        self.x = np.where(accept[:, None], self.trial, self.x)
        self.g = np.where(accept[:, None], G, self.g)
        self.f, self.h = np.where(accept, F, self.f), np.where(accept, h, self.h)
        self.inner += ok
        pg = np.abs(self.x - np.maximum(self.x - self.g, self.lower)).max(axis=1, initial=0.0)
        done = accept & ((pg <= self.pgtol) | stalled | (self.inner >= self.max_inner))
        done |= fail & (self.nls >= self.max_ls)
        self.new_direction(accept & ~done)
        self.trial = np.where(fail[:, None], np.maximum(self.x + self.t[:, None] * self.d, self.lower), self.trial)
        self.start[:] = False
        if done.any():
            self.outer_step(done)

    def remember(self, ok: np.ndarray, s: np.ndarray, y: np.ndarray) -> None:
        """Push (s, y) onto the L-BFGS memory of the problems in ``ok`` with positive curvature."""
        push = ok & (np.vecdot(s, y) > 2.2e-16 * np.vecdot(y, y))
        if push.any():
            self.S = np.where(push[:, None], np.concatenate([s[None], self.S[:-1]]), self.S)
            self.Y = np.where(push[:, None], np.concatenate([y[None], self.Y[:-1]]), self.Y)
            self.valid = np.where(push, np.concatenate([push[None], self.valid[:-1]]), self.valid)

    def new_direction(self, rows: np.ndarray) -> None:
        """A quasi-Newton step in the free variables, for the problems in ``rows``.

        Variables at their bound with a positive gradient are held; the two-loop recursion runs
        on the memory restricted to the free variables (pairs without positive curvature there
        are skipped). Without memory, or without descent, the step is steepest descent of length
        1 / |g|, as L-BFGS-B's first step.
        """
        free = (self.x > self.lower) | (self.g < 0)
        S, Yf = self.S, self.Y * free
        sy, yy = np.vecdot(S, Yf), np.vecdot(Yf, Yf)
        use = self.valid & (sy > 2.2e-16 * yy)
        rs = np.where(use, 1.0 / np.where(use, sy, 1.0), 0.0)[:, :, None]
        q = np.where(free, self.g, 0.0)
        a = []
        for k in range(len(S)):
            a.append(rs[k] * np.vecdot(S[k], q)[:, None])
            q = q - a[k] * Yf[k]
        r = np.where(use[0], sy[0] / np.where(use[0], yy[0], 1.0), 1.0)[:, None] * q
        for k in reversed(range(len(S))):
            r = r + (a[k] - rs[k] * np.vecdot(Yf[k], r)[:, None]) * S[k]
        d = np.where(free, -r, 0.0)
        descent = np.vecdot(d, self.g) < 0
        d = np.where(descent[:, None], d, np.where(free, -self.g, 0.0))
        first = ~descent | ~use.any(axis=0)
        t = np.where(first, 1.0 / np.maximum(np.sqrt(np.vecdot(d, d)), 1e-300), 1.0)
        self.d = np.where(rows[:, None], d, self.d)
        self.t = np.where(rows, t, self.t)
        self.trial = np.where(rows[:, None], np.maximum(self.x + t[:, None] * d, self.lower), self.trial)

    def outer_step(self, done: np.ndarray) -> None:
        """The augmented-Lagrangian update for problems whose subproblem just finished."""
        done = done & ~self.dead
        worse = done & (self.h > 0.25 * self.h_est)
        self.rho = np.where(worse, self.rho * 10.0, self.rho)
        take = done & (~worse | (self.rho >= self.rho_max))
        self.x_est = np.where(take[:, None], self.x, self.x_est)
        self.h_est = np.where(take, self.h, self.h_est)
        self.alpha = np.where(take, self.alpha + self.rho * self.h, self.alpha)
        self.outer += take
        finished = take & ((self.h_est <= self.h_tol) | (self.rho >= self.rho_max) | (self.outer >= self.max_iter))
        # a new subproblem starts from the last accepted iterate; its memory survives while rho stays
        restart = done & ~finished
        self.trial = np.where(restart[:, None], self.x_est, self.trial)
        self.x = np.where(restart[:, None], self.x_est, self.x)
        self.start |= restart
        self.inner[restart] = 0
        self.valid[:, restart & worse] = False
        for i in np.flatnonzero(finished):
            self.out_x[self.rows[i]] = self.x_est[i]
            self.out_info[self.rows[i]] = FitInfo(iterations=int(self.outer[i]), h=float(self.h_est[i]),
                                                  converged=bool(self.h_est[i] <= self.h_tol))
        self.dead |= finished
        if self.dead.sum() >= max(1, self.rows.size // 8):
            for name in self._PER_ROW:
                value = getattr(self, name)
                setattr(self, name, value[:, ~self.dead] if name in ("S", "Y", "valid") else value[~self.dead])


# -- W = W+ - W- over the allowed entries ---------------------------------------------------

def _l2_loss(G: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """0.5/n |X - XW|^2 = 0.5 tr((I-W)^T G (I-W)) with G = X^T X / n; gradient -G (I-W)."""
    K, d, _ = W.shape
    R = np.eye(d) - W
    GR = G @ R
    return 0.5 * np.vecdot(R.reshape(K, -1), GR.reshape(K, -1)), -GR


def _logistic_loss(X: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1/n sum(log(1 + e^M) - X o M) with M = XW; gradient X^T (sigmoid(M) - X) / n."""
    K, n, _ = X.shape
    M = X @ W
    value = (np.logaddexp(0.0, M) - X * M).reshape(K, -1).sum(axis=1) / n
    return value, X.transpose(0, 2, 1) @ (expit(M) - X) / n


def _poisson_loss(X: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1/n sum(e^M - X o M) with M = XW; gradient X^T (e^M - X) / n."""
    K, n, _ = X.shape
    M = X @ W
    S = np.exp(M)
    return (S - X * M).reshape(K, -1).sum(axis=1) / n, X.transpose(0, 2, 1) @ (S - X) / n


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
    data = X.transpose(0, 2, 1) @ X / n if loss == "l2" else X       # the Gram matrices for l2
    loss_fn = _LOSSES[loss]

    def objective(x: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, ...]:
        K = x.shape[0]
        W = np.zeros((K, d * d))
        W[:, free] = x[:, :m] - x[:, m:]
        W = W.reshape(K, d, d)
        value, grad = loss_fn(data[rows], W)
        h, grad_h = acyclicity(W)
        gW, ghW = grad.reshape(K, -1)[:, free], grad_h.reshape(K, -1)[:, free]
        return (value + lam * x.sum(axis=1), np.concatenate([gW + lam, lam - gW], axis=1),
                h, np.concatenate([ghW, -ghW], axis=1))

    x, infos = solve_batch(objective, np.zeros((B, 2 * m)), np.zeros(2 * m),
                           max_iter=max_iter, h_tol=h_tol, rho_max=rho_max)
    out = []
    for b in range(B):
        W = np.zeros(d * d)
        W[free] = x[b, :m] - x[b, m:]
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
    min_rows: ClassVar[int] = 1  # CausalNex fits one row, and the paper's sweeps start at n = 1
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


# -- mixed data: one loss per column kind ---------------------------------------------------

KINDS = ("binary", "categorical", "continuous")


def infer_kind(column: np.ndarray, max_levels: int) -> str:
    """The kind of a data column: two distinct values -> binary; integers with 3..max_levels
    distinct values -> categorical; anything else (a constant column too) -> continuous."""
    levels = np.unique(column)
    if levels.size == 2:
        return "binary"
    if 3 <= levels.size <= max_levels and np.all(levels == np.round(levels)):
        return "categorical"
    return "continuous"


def _expand(X: np.ndarray, kinds: list[str]) -> tuple[np.ndarray, list[np.ndarray]]:
    """The design Z [n, D] and each variable's columns in it: a binary column as 0/1 (its larger
    value is 1), a categorical one as one indicator per level seen, a continuous one as it is."""
    blocks, groups, at = [], [], 0
    for j, kind in enumerate(kinds):
        x = X[:, j]
        if kind == "binary":
            block = (x == x.max())[:, None].astype(float)
        elif kind == "categorical":
            block = (x[:, None] == np.unique(x)[None, :]).astype(float)
        else:
            block = x[:, None]
        blocks.append(block)
        groups.append(np.arange(at, at + block.shape[1]))
        at += block.shape[1]
    return np.hstack(blocks), groups


class NotearsMixed(Learner):
    """Linear NOTEARS on mixed data, in the manner of CausalNex's ``dist_type_schema``.

    Each variable is predicted from the others' expanded columns, M = Z W + b (b: intercepts,
    not penalised): Gaussian loss 0.5/n |z - m|^2 for a continuous variable, logistic loss for a
    binary one, softmax cross-entropy over its indicator columns for a categorical one; plus
    lambda1 |W|_1. The acyclicity constraint acts on the variables: h = tr(exp(A)) - d with
    A[u, v] the sum of W^2 over the block u -> v, so that no cycle can pass through a category.
    ``kinds`` maps column names to "binary" / "categorical" / "continuous"; columns it leaves out
    are inferred by ``infer_kind`` (two values: binary; 3..max_levels integer values:
    categorical; otherwise continuous). weights_[u, v] is the signed weight where both are
    single columns, else the block's Frobenius norm.
    """

    name = "notears-mixed"
    description = "NOTEARS with a loss per variable kind: Gaussian, logistic, softmax"

    def __init__(self, *, lambda1: float = 0.1, kinds: dict[str, str] | None = None, max_levels: int = 10,
                 max_iter: int = 100, h_tol: float = 1e-8, rho_max: float = 1e16, w_threshold: float = 0.3,
                 **common: Any) -> None:
        super().__init__(w_threshold=w_threshold, **common)
        self.lambda1, self.kinds, self.max_levels = lambda1, kinds, max_levels
        self.max_iter, self.h_tol, self.rho_max = max_iter, h_tol, rho_max
        _check_weight(self.name, "lambda1", lambda1)
        _check_schedule(self.name, max_iter, h_tol)
        if not isinstance(rho_max, (int, float)) or not rho_max > 1:
            raise InputError(f"{self.name}: rho_max must be a number > 1, got {rho_max!r}")
        if isinstance(max_levels, bool) or not isinstance(max_levels, int) or max_levels < 3:
            raise InputError(f"{self.name}: max_levels must be an integer >= 3, got {max_levels!r}")
        if kinds is not None and not isinstance(kinds, dict):
            raise InputError(f"{self.name}: kinds must be a dict column -> kind, got {type(kinds).__name__}")
        for column, kind in (kinds or {}).items():
            if kind not in KINDS:
                raise InputError(f"{self.name}: kinds[{column!r}] must be one of {', '.join(KINDS)}, got {kind!r}")

    def _prepare(self, X: Any) -> tuple[np.ndarray, list[str]]:
        arr, columns = super()._prepare(X)
        unknown = sorted(set(self.kinds or {}) - set(columns))
        if unknown:
            raise InputError(f"{self.name}: kinds names {unknown[0]!r}, not a column of {columns}")
        self._declared = [(self.kinds or {}).get(c) for c in columns]
        return arr, columns

    def _column_kinds(self, X: np.ndarray) -> list[str]:
        declared = getattr(self, "_declared", [None] * X.shape[1])
        kinds = []
        for j, kind in enumerate(declared):
            kind = kind or infer_kind(X[:, j], self.max_levels)
            values = np.unique(X[:, j])
            if kind == "binary" and values.size > 2:
                raise InputError(f"{self.name}: column {j} is declared binary but has {values.size} values")
            if kind == "categorical" and not np.all(values == np.round(values)):
                raise InputError(f"{self.name}: column {j} is declared categorical but has non-integer values")
            kinds.append(kind)
        return kinds

    def _solve(self, X: np.ndarray, allowed: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        kinds = self._column_kinds(X)
        Z, groups = _expand(X, kinds)
        n, D = Z.shape
        d = X.shape[1]
        S = np.zeros((D, d))
        for j, g in enumerate(groups):
            S[g, j] = 1.0
        free = np.flatnonzero(S @ allowed @ S.T > 0)
        m = free.size
        lam = self.lambda1

        def loss(W: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
            """The summed per-variable losses and their gradient with respect to M = ZW + b."""
            M = Z @ W + b
            value, R = 0.0, np.empty_like(M)
            for kind, g in zip(kinds, groups):
                z, mg = Z[:, g], M[:, g]
                if kind == "continuous":
                    value += 0.5 * np.sum((mg - z) ** 2) / n
                    R[:, g] = (mg - z) / n
                elif kind == "binary":
                    value += np.sum(np.logaddexp(0.0, mg) - z * mg) / n
                    R[:, g] = (expit(mg) - z) / n
                else:
                    lse = logsumexp(mg, axis=1, keepdims=True)
                    value += np.sum(lse[:, 0] - np.sum(z * mg, axis=1)) / n
                    R[:, g] = (np.exp(mg - lse) - z) / n
            return value, R

        def one(x: np.ndarray) -> tuple[float, np.ndarray, float, np.ndarray]:
            W = np.zeros(D * D)
            W[free] = x[:m] - x[m:2 * m]
            W = W.reshape(D, D)
            value, R = loss(W, x[2 * m:])
            gW = (Z.T @ R).ravel()[free]
            E = expm_nonneg((S.T @ (W * W) @ S)[None])[0]
            ghW = (2 * W * (S @ E.T @ S.T)).ravel()[free]
            grad = np.concatenate([gW + lam, lam - gW, R.sum(axis=0)])
            return value + lam * x[:2 * m].sum(), grad, np.trace(E) - d, np.concatenate([ghW, -ghW, np.zeros(D)])

        def objective(x: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, ...]:
            return tuple(np.array(v) for v in zip(*(one(row) for row in x)))

        lower = np.r_[np.zeros(2 * m), np.full(D, -np.inf)]
        (x,), (info,) = solve_batch(objective, np.zeros((1, 2 * m + D)), lower, max_iter=self.max_iter,
                                    h_tol=self.h_tol, rho_max=self.rho_max)
        W = np.zeros(D * D)
        W[free] = x[:m] - x[m:2 * m]
        W = W.reshape(D, D)
        out = np.sqrt(S.T @ (W * W) @ S)
        for u, gu in enumerate(groups):
            for v, gv in enumerate(groups):
                if gu.size == gv.size == 1:
                    out[u, v] = W[gu[0], gv[0]]
        return out, info
