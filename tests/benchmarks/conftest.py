"""The reference workload that makes benchmark times comparable across machines.

Absolute times move with the CPU, its clock and its load. Before and after each enabled benchmark this
measures a fixed numpy loop (``reference_workload``: small matrix-vector products and
elementwise ops in a Python loop, the mix our solvers spend their time on) and stores its median
seconds in ``benchmark.extra_info["reference_median"]``. ``tests/benchmarks/check.py`` gates on
each benchmark's median divided by that: a ratio, measured minutes apart on the same machine.
Under ``--benchmark-disable`` (plain ``make test``) nothing is measured.
"""
from __future__ import annotations

import statistics
import time
from collections.abc import Iterator

import numpy as np
import pytest

REFERENCE_ROUNDS = 15
REFERENCE_STEPS = 4000


def reference_workload(steps: int = REFERENCE_STEPS) -> float:
    """A fixed numpy loop: ``x <- tanh(A x) + 0.1 x`` with a fixed 16 x 16 ``A``, ``steps`` times;
    returns the sum of ``x`` (so the work cannot be skipped)."""
    A = np.linspace(-1.0, 1.0, 256).reshape(16, 16) / 4.0
    x = np.ones(16)
    for _ in range(steps):
        x = np.tanh(A @ x) + 0.1 * x
    return float(x.sum())


def reference_times(rounds: int = REFERENCE_ROUNDS) -> list[float]:
    """Wall seconds of ``rounds`` runs of ``reference_workload`` (after one warm-up)."""
    reference_workload()
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        reference_workload()
        times.append(time.perf_counter() - start)
    return times


@pytest.fixture(autouse=True)
def _record_reference(request: pytest.FixtureRequest) -> Iterator[None]:
    """Store in every enabled benchmark's extra_info the median of the reference workload,
    timed just before and just after the benchmark (so it brackets the benchmark's load)."""
    benchmark = request.getfixturevalue("benchmark") if "benchmark" in request.fixturenames else None
    if benchmark is None or not benchmark.enabled:
        yield
        return
    before = reference_times()
    yield
    benchmark.extra_info["reference_median"] = statistics.median(before + reference_times())
