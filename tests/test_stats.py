"""The intervals of ``stats``: edge cases that once broke them, and BCa's level in a simulation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from causalbench_sar import stats


@pytest.mark.parametrize("values", [[0.1 + 0.2, 0.3, 0.3], [1e-300, 2e-300, 1e-300, 1e-300]])
def test_bca_survives_values_equal_but_for_rounding_or_tiny(values):
    mean, low, high = stats.bca_interval(values)
    assert low <= mean <= high and math.isfinite(low) and math.isfinite(high)


def test_bca_holds_its_level_on_skewed_data():
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(400):
        x = rng.exponential(1.0, 30)  # true mean 1
        _, low, high = stats.bca_interval(x, n_boot=1000, seed=int(rng.integers(1 << 30)))
        hits += low <= 1.0 <= high
    assert 0.90 <= hits / 400 <= 0.98  # nominal 0.95; 400 trials give a binomial sd of about 0.011


def test_mean_interval_rejects_values_outside_its_bounds():
    with pytest.raises(ValueError, match="outside bounds"):
        stats.mean_interval([1.2, 1.2], bounds=(0.0, 1.0))
    mean, low, high = stats.mean_interval([1.0, 1.0], bounds=(0.0, 1.0))
    assert mean == 1.0 and low < 1.0 and high == pytest.approx(1.0)
