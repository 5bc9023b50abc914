"""Speed against CausalNex 0.12.2 (the paper's library), both measured in the same run.

CausalNex runs in its worker (``learners/causalnex_peer.py``), which times each
``from_pandas_*`` call alone: the subprocess start and the ~6 s import of
``causalnex.structure`` are excluded. Ours is timed in-process with ``time.perf_counter``.

1. Paper setting: notears-lasso (w_threshold 0.8, beta 0.01, max_iter 50) on 3 binary variables
   (paper-3var-one-parent), n = 10. Ours: fits/s of one batched ``fit_many`` over all datasets
   (median over rounds). CausalNex: 1 / median seconds of its per-fit times on the first datasets.
   Target: ratio >= 50.
2. notears-linear (lambda1 0.1, w_threshold 0.3) on ER2 graphs, d = 20, n = 1000, linear-Gaussian
   data (er-linear), against from_pandas_lasso(beta=0.1, w_threshold=0.3) on the same centred
   data; each side fits every dataset once, one at a time (no batching for ours), and the median
   seconds per fit are compared, with the mean SHD. Target: >= 5x faster at equal or better SHD.

Under ``--benchmark-disable`` (plain ``make test``) each runs once at a small size and only
prints; with the benchmark enabled (``make bench``) the targets are asserted. Script mode,
printing the ratios: ``.venv/bin/python tests/benchmarks/bench_vs_causalnex.py``.
"""
from __future__ import annotations

import argparse
import statistics
import time
from typing import Any, Callable

import numpy as np
import pytest

from causalbench_sar import data, metrics, universes
from causalbench_sar.learners import get
from causalbench_sar.learners.causalnex_peer import CausalNexPeer

PAPER = {"w_threshold": 0.8, "beta": 0.01, "max_iter": 50}
LINEAR = {"lambda1": 0.1, "w_threshold": 0.3}
PAPER_TARGET, ER_TARGET = 50.0, 5.0

needs_venv = pytest.mark.skipif(not CausalNexPeer().available(),
                                reason="CausalNex venv .venv-causalnex missing: run make causalnex-venv")


def paper_datasets(count: int) -> list[np.ndarray]:
    """``count`` samples of n = 10 from the paper's 3-variable one-parent world."""
    u = universes.get("paper-3var-one-parent")
    return [u.sample(10, seed=data.cell_seed(7, "bench-paper", k)).to_numpy(dtype=np.float64)
            for k in range(count)]


def er_datasets(count: int) -> tuple[list[np.ndarray], np.ndarray]:
    """``count`` centred samples of n = 1000 from one ER2 linear-Gaussian SEM with d = 20."""
    u = universes.get("er-linear", nodes=20, edges_per_node=2, graph="ER", noise="gauss")
    out = []
    for k in range(count):
        X = u.sample(1000, seed=data.cell_seed(7, "bench-er", k)).to_numpy(dtype=np.float64)
        out.append(X - X.mean(axis=0))
    return out, u.true_adjacency()


def median_seconds(fn: Callable[[], Any], rounds: int) -> float:
    """Median wall time of ``rounds`` calls of ``fn``."""
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def compare_paper(count: int = 200, causalnex_count: int = 50,
                  timer: Callable[[Callable[[], Any]], float] = lambda fn: median_seconds(fn, 5)) -> dict[str, float]:
    """Fits per second, ours (one batched fit_many, ``timer`` gives its seconds) and CausalNex's."""
    datasets = paper_datasets(count)
    learner = get("notears-lasso", **PAPER)
    ours = count / timer(lambda: learner.fit_many(datasets))
    fits = CausalNexPeer().fit_many(datasets[:causalnex_count], None, "from_pandas_lasso", PAPER)
    theirs = 1.0 / statistics.median(f["seconds"] for f in fits)
    return {"ours_fits_per_s": ours, "causalnex_fits_per_s": theirs, "ratio": ours / theirs}


def compare_er(count: int = 3) -> dict[str, float]:
    """Median seconds per fit and mean SHD, notears-linear against CausalNex lasso, ER2 d=20."""
    datasets, truth = er_datasets(count)
    learner = get("notears-linear", **LINEAR)
    seconds, shd = [], []
    for X in datasets:
        start = time.perf_counter()
        model = learner.fit(X)
        seconds.append(time.perf_counter() - start)
        shd.append(metrics.evaluate(truth, model.adjacency_, with_sid=False)["shd"])
    fits = CausalNexPeer().fit_many(datasets, None, "from_pandas_lasso",
                                    {"beta": LINEAR["lambda1"], "w_threshold": LINEAR["w_threshold"]})
    ours_s, theirs_s = statistics.median(seconds), statistics.median(f["seconds"] for f in fits)
    return {"ours_s_per_fit": ours_s, "causalnex_s_per_fit": theirs_s, "ratio": theirs_s / ours_s,
            "ours_shd": float(np.mean(shd)),
            "causalnex_shd": float(np.mean([metrics.evaluate(truth, f["adjacency"], with_sid=False)["shd"]
                                            for f in fits]))}


def paper_line(r: dict[str, float]) -> str:
    return (f"paper setting (notears-lasso, d=3, n=10): ours {r['ours_fits_per_s']:.0f} fits/s batched, "
            f"CausalNex {r['causalnex_fits_per_s']:.1f} fits/s -> ratio {r['ratio']:.1f} (target >= {PAPER_TARGET:g})")


def er_line(r: dict[str, float]) -> str:
    return (f"ER2 d=20 n=1000 (notears-linear vs from_pandas_lasso beta=0.1): ours {r['ours_s_per_fit']:.2f} s/fit "
            f"SHD {r['ours_shd']:.1f}, CausalNex {r['causalnex_s_per_fit']:.2f} s/fit SHD {r['causalnex_shd']:.1f} "
            f"-> {r['ratio']:.1f}x faster (target >= {ER_TARGET:g} at equal or better SHD)")


def pytest_timer(benchmark: Any, rounds: int) -> Callable[[Callable[[], Any]], float]:
    """A timer that records its function in pytest-benchmark (median of ``rounds`` when enabled)."""
    def timer(fn: Callable[[], Any]) -> float:
        if benchmark.enabled:
            benchmark.pedantic(fn, rounds=rounds, iterations=1, warmup_rounds=1)
            return benchmark.stats.stats.median
        start = time.perf_counter()
        benchmark.pedantic(fn, rounds=1, iterations=1)
        return time.perf_counter() - start
    return timer


@pytest.mark.causalnex
@needs_venv
def test_paper_setting_vs_causalnex(benchmark):
    big = benchmark.enabled
    result = compare_paper(200 if big else 20, 50 if big else 5, pytest_timer(benchmark, 5))
    benchmark.extra_info.update(result)
    print("\n" + paper_line(result))
    if big:
        assert result["ratio"] >= PAPER_TARGET


@pytest.mark.slow
@pytest.mark.causalnex
@needs_venv
def test_er_linear_vs_causalnex(benchmark):
    """The ratio uses our own per-fit timing; pytest-benchmark records one more fit of dataset 0."""
    big = benchmark.enabled
    result = compare_er(3 if big else 1)
    benchmark.extra_info.update(result)
    print("\n" + er_line(result))
    datasets, _ = er_datasets(1)
    benchmark.pedantic(get("notears-linear", **LINEAR).fit, args=(datasets[0],), rounds=1, iterations=1)
    if big:
        assert result["ratio"] >= ER_TARGET and result["ours_shd"] <= result["causalnex_shd"]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Measure our learners against CausalNex, side by side.")
    parser.add_argument("--paper-count", type=int, default=200, help="datasets in our batch (paper setting)")
    parser.add_argument("--causalnex-count", type=int, default=50, help="of those, fitted by CausalNex")
    parser.add_argument("--er-count", type=int, default=3, help="ER2 d=20 datasets fitted by each")
    args = parser.parse_args()
    if not CausalNexPeer().available():
        raise SystemExit("CausalNex venv .venv-causalnex missing: run make causalnex-venv")
    print(paper_line(compare_paper(args.paper_count, args.causalnex_count)))
    print(er_line(compare_er(args.er_count)))
