"""The reference workload that makes benchmark times comparable across machines and loads.

Absolute times move with the CPU, its clock and its load. Before and after each enabled benchmark this
measures a fixed numpy loop (``reference_workload``: small matrix-vector products and
elementwise ops in a Python loop, the mix our solvers spend their time on) and stores its fastest
and median seconds in ``benchmark.extra_info["reference_min"]`` and ``["reference_median"]``.
``tests/benchmarks/check.py`` gates on each benchmark's fastest round divided by the reference's
fastest: a ratio, measured seconds apart on the same machine. The fastest rounds, because on a
shared machine contention (caches, a busy host under a virtual CPU) only ever adds time.
The reference is timed with the benchmarks' own timer (``--benchmark-timer``; ``make bench``
uses ``time.process_time``, this process's CPU seconds, so time spent waiting for a core that
other processes hold counts for neither). Under ``--benchmark-disable`` (plain ``make test``)
nothing is measured.

Test-only hook: ``CAUSALBENCH_BENCH_SLOWDOWN=K`` (an integer, default 1) makes every benchmark
run its timed function K times per call, a K-fold slowdown of the code under test that leaves
the reference alone; ``make bench-check`` must then fail (see ``Makefile``). The value is stored
in ``extra_info["slowdown"]``.
"""
from __future__ import annotations

import os
import statistics
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from pytest_benchmark.fixture import BenchmarkFixture
from pytest_benchmark.utils import load_timer

REFERENCE_ROUNDS = 15
REFERENCE_STEPS = 4000
SLOWDOWN_VAR = "CAUSALBENCH_BENCH_SLOWDOWN"


def reference_workload(steps: int = REFERENCE_STEPS) -> float:
    """A fixed numpy loop: ``x <- tanh(A x) + 0.1 x`` with a fixed 16 x 16 ``A``, ``steps`` times;
    returns the sum of ``x`` (so the work cannot be skipped)."""
    A = np.linspace(-1.0, 1.0, 256).reshape(16, 16) / 4.0
    x = np.ones(16)
    for _ in range(steps):
        x = np.tanh(A @ x) + 0.1 * x
    return float(x.sum())


def reference_times(timer: Callable[[], float], rounds: int = REFERENCE_ROUNDS) -> list[float]:
    """Seconds by ``timer`` of ``rounds`` runs of ``reference_workload`` (after one warm-up)."""
    reference_workload()
    times = []
    for _ in range(rounds):
        start = timer()
        reference_workload()
        times.append(timer() - start)
    return times


def slowdown() -> int:
    """The test-only slowdown factor from ``CAUSALBENCH_BENCH_SLOWDOWN`` (1 when unset)."""
    value = os.environ.get(SLOWDOWN_VAR, "1")
    if not value.isdigit() or int(value) < 1:
        raise pytest.UsageError(f"{SLOWDOWN_VAR}: expected a whole number >= 1, got {value!r}")
    return int(value)


def repeated(fn: Callable[..., Any], times: int) -> Callable[..., Any]:
    """``fn`` called ``times`` times per call (the result of the last call is returned)."""
    def run(*args: Any, **kwargs: Any) -> Any:
        for _ in range(times - 1):
            fn(*args, **kwargs)
        return fn(*args, **kwargs)
    return run


class SlowedFixture(BenchmarkFixture):
    """pytest-benchmark's fixture with its timed function run ``slowdown`` times per call (the
    ``CAUSALBENCH_BENCH_SLOWDOWN`` hook); pytest-benchmark requires the fixture's own class, so the
    ``benchmark`` fixture below swaps an instance's class to this subclass."""

    slowdown = 1

    def __call__(self, function_to_benchmark: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        return super().__call__(repeated(function_to_benchmark, self.slowdown), *args, **kwargs)

    def pedantic(self, target: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        return super().pedantic(repeated(target, self.slowdown), *args, **kwargs)


@pytest.fixture
def benchmark(benchmark: BenchmarkFixture) -> BenchmarkFixture:
    """pytest-benchmark's fixture, slowed by ``CAUSALBENCH_BENCH_SLOWDOWN`` when that is set."""
    times = slowdown()
    if times > 1:
        benchmark.__class__ = SlowedFixture
        benchmark.slowdown = times
    return benchmark


@pytest.fixture(autouse=True)
def _record_reference(request: pytest.FixtureRequest) -> Iterator[None]:
    """Store in every enabled benchmark's extra_info the fastest and the median round of the
    reference workload, timed just before and just after the benchmark (so it brackets the
    benchmark's load)."""
    bench = request.getfixturevalue("benchmark") if "benchmark" in request.fixturenames else None
    if bench is None or not bench.enabled:
        yield
        return
    timer = load_timer(request.config.getoption("benchmark_timer")).target
    before = reference_times(timer)
    yield
    times = before + reference_times(timer)
    bench.extra_info["reference_min"] = min(times)
    bench.extra_info["reference_median"] = statistics.median(times)
    bench.extra_info["slowdown"] = slowdown()
