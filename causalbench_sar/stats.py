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
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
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
    half = float(sps.t.ppf((1 + level) / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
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
    p, z = successes / n, float(sps.norm.ppf((1 + level) / 2))
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return p, centre - half, centre + half
