"""Speed of NOTEARS alone (no peer): the paper setting batched, and ER2 with d = 20, n = 1000.

1. ``notears-lasso`` with the paper's parameters (w_threshold 0.8, beta 0.01, max_iter 50) fits
   200 samples of n = 10 from paper-3var-one-parent in one batched ``fit_many`` call.
2. ``notears-linear`` (lambda1 0.1, w_threshold 0.3) fits one ER2 linear-Gaussian dataset with
   d = 20, n = 1000 (the same data as ``bench_vs_causalnex.py``).

Both run on one BLAS thread. Under ``--benchmark-disable`` each runs once at a small size (the
ER fit is marked slow); ``make bench`` times them and ``make bench-check`` gates on their ratio
to the reference workload (``conftest.py``).
"""
from __future__ import annotations

import pytest
from bench_vs_causalnex import LINEAR, PAPER, er_datasets, paper_datasets
from threadpoolctl import threadpool_limits

from causalbench_sar.learners import get


def test_bench_notears_paper_batched(benchmark):
    datasets = paper_datasets(200 if benchmark.enabled else 20)
    learner = get("notears-lasso", **PAPER)
    with threadpool_limits(limits=1):
        fitted = benchmark.pedantic(learner.fit_many, args=(datasets,), rounds=5, warmup_rounds=1)
    assert len(fitted) == len(datasets)


@pytest.mark.slow
def test_bench_notears_er20(benchmark):
    (X,), truth = er_datasets(1)
    learner = get("notears-linear", **LINEAR)
    with threadpool_limits(limits=1):
        fitted = benchmark.pedantic(learner.fit, args=(X,), rounds=3 if benchmark.enabled else 1)
    assert fitted.adjacency_.shape == truth.shape
