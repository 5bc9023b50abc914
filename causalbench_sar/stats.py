"""Interval estimates for results over a few independent replicates (training seeds, datasets).

* ``t_interval``: the mean of ``k`` replicates with Student's t interval,
  ``mean +- t_{(1+level)/2, k-1} * sd / sqrt(k)``; with as few as 5 seeds it keeps its level
  under normal errors, where a percentile bootstrap of 5 values is too narrow.
* ``paired_difference``: the t interval of the per-replicate differences ``a_k - b_k``; with
  common random numbers (seed k gives both agents the same training episodes and evaluation
  episodes) this removes the seed-to-seed variation both share.
* ``spearman``: Spearman's rank correlation with a percentile bootstrap interval over pairs.
* ``proportion_interval``: Wilson's score interval for a share of ``n`` trials (Wilson 1927),
  which, unlike the normal interval, does not collapse to a point at 0 or 1.
* ``bca_interval``: the BCa bootstrap interval of a mean (Efron 1987).
* ``mean_interval``: the interval of a mean over datasets of a discrete or bounded score that the
  sweep summaries use: Wilson for two-valued data and for agreeing values of a bounded score,
  BCa otherwise.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import special
from scipy import stats as sps


def _finite(values: Sequence[float] | np.ndarray) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    return x[np.isfinite(x)]


def t_interval(values: Sequence[float] | np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high) of the finite values: Student's t interval at ``level``; NaN bounds for
    fewer than two values, and a zero-width interval when all values agree."""
    x = _finite(values)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if len(x) < 2:
        return mean, math.nan, math.nan
    half = float(special.stdtrit(len(x) - 1, (1 + level) / 2) * x.std(ddof=1) / math.sqrt(len(x)))
    return mean, mean - half, mean + half


def paired_difference(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray,
                      level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high) of ``a_k - b_k`` over the pairs where both are finite (t interval)."""
    a, b = np.asarray(a, dtype=np.float64).reshape(-1), np.asarray(b, dtype=np.float64).reshape(-1)
    if a.shape != b.shape:
        raise ValueError(f"paired_difference: {a.size} and {b.size} values do not pair")
    return t_interval(a - b, level)


def spearman(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray, *, n_boot: int = 2000,
             seed: int = 0, level: float = 0.95) -> tuple[float, float, float]:
    """(rho, low, high): Spearman's rho of the finite pairs and its percentile bootstrap interval
    (pairs resampled with replacement; resamples with a constant side are skipped)."""
    x, y = np.asarray(x, dtype=np.float64).reshape(-1), np.asarray(y, dtype=np.float64).reshape(-1)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan, math.nan, math.nan
    rho = float(sps.spearmanr(x, y).statistic)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(x), (n_boot, len(x)))
    rx, ry = x[idx], y[idx]
    ok = (np.ptp(rx, axis=1) > 0) & (np.ptp(ry, axis=1) > 0)
    rx, ry = sps.rankdata(rx[ok], axis=1), sps.rankdata(ry[ok], axis=1)
    rx, ry = rx - rx.mean(axis=1, keepdims=True), ry - ry.mean(axis=1, keepdims=True)
    boot = (rx * ry).sum(axis=1) / np.sqrt((rx ** 2).sum(axis=1) * (ry ** 2).sum(axis=1))
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return rho, float(lo), float(hi)


def proportion_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float, float]:
    """(share, low, high): Wilson's score interval for ``successes`` of ``n`` trials."""
    if n <= 0:
        return math.nan, math.nan, math.nan
    p, z = successes / n, float(special.ndtri((1 + level) / 2))
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return p, centre - half, centre + half


def bca_interval(values: Sequence[float] | np.ndarray, level: float = 0.95, *, n_boot: int = 2000,
                 seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high): the bias-corrected and accelerated bootstrap interval of the mean
    (Efron 1987) of the finite values.

    With bootstrap means t*_b (``n_boot`` resamples drawn from ``default_rng([seed, m])``), the
    bias correction z0 = Phi^-1(share of t*_b below the mean, ties counting 1/2) and the
    acceleration a = sum(u_i^3) / (6 (sum u_i^2)^1.5) from the jackknife means (u_i = their mean
    minus the i-th leave-one-out mean), the bounds are the quantiles of t* at
    Phi(z0 + (z0 + z) / (1 - a (z0 + z))) for z = Phi^-1((1 -+ level) / 2). Unlike the percentile
    interval it corrects for a skewed, biased bootstrap distribution. NaN bounds for fewer than
    two values; zero width when all values agree (the bootstrap has nothing to resample).
    """
    x = _finite(values)
    m = len(x)
    if m == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if m < 2:
        return mean, math.nan, math.nan
    if np.ptp(x) == 0:
        return mean, mean, mean
    idx = np.random.default_rng([seed, m]).integers(0, m, (n_boot, m))
    boot = x[idx].mean(axis=1)
    share = (np.sum(boot < mean) + 0.5 * np.sum(boot == mean)) / n_boot
    z0 = float(special.ndtri(min(max(share, 0.5 / n_boot), 1 - 0.5 / n_boot)))
    u = mean - (x.sum() - x) / (m - 1)  # jackknife: the mean minus each leave-one-out mean
    scale = np.abs(u).max()  # a is scale-free; values equal but for rounding leave u = 0 (then a = 0)
    v = u / scale if scale > 0 else u
    a = float((v ** 3).sum() / (6 * (v ** 2).sum() ** 1.5)) if scale > 0 else 0.0
    z = special.ndtri(np.array([(1 - level) / 2, (1 + level) / 2]))
    probs = special.ndtr(z0 + (z0 + z) / (1 - a * (z0 + z)))
    low, high = np.quantile(boot, probs)
    return mean, float(low), float(high)


def mean_interval(values: Sequence[float] | np.ndarray, level: float = 0.95, *,
                  bounds: tuple[float, float] | None = None, n_boot: int = 2000,
                  seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high) of a mean over a few replicates of a discrete or bounded score, by an
    interval that does not collapse where the values agree:

    - two distinct values a < b: the data are a share p of b's; Wilson's interval for p
      (``proportion_interval``) mapped to a + (b - a) p;
    - one value v, with the score's range ``bounds = (lo, hi)`` known: Wilson's interval for the
      share (v - lo) / (hi - lo) of m trials, mapped back: a score in [lo, hi] with that mean has
      at most the variance of such a share, so the interval is conservative, and it does not
      shrink to a point because 10 datasets happened to agree;
    - otherwise ``bca_interval`` (one value without bounds: zero width).

    A value outside ``bounds`` is a ValueError (the bounds are then wrong, and so would be the
    interval).
    """
    x = _finite(values)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    levels = np.unique(x)
    mean = float(x.mean())
    if len(levels) == 2:
        a, b = float(levels[0]), float(levels[1])
        _, lo, hi = proportion_interval(int(np.sum(x == b)), len(x), level)
        return mean, a + (b - a) * lo, a + (b - a) * hi
    if bounds is not None and (x.min() < bounds[0] or x.max() > bounds[1]):
        raise ValueError(f"mean_interval: values in [{x.min():g}, {x.max():g}] lie outside bounds {tuple(bounds)}")
    if len(levels) == 1 and bounds is not None and bounds[1] > bounds[0]:
        lo_b, hi_b = bounds
        share = (mean - lo_b) / (hi_b - lo_b)
        _, lo, hi = proportion_interval(share * len(x), len(x), level)
        return mean, lo_b + (hi_b - lo_b) * lo, lo_b + (hi_b - lo_b) * hi
    return bca_interval(x, level, n_boot=n_boot, seed=seed)
