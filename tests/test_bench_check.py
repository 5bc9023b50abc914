"""``tests/benchmarks/check.py`` (make bench-check): ratios, the margin, the timer, exit codes; and the
test-only slowdown hook of ``tests/benchmarks/conftest.py``."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

spec = importlib.util.spec_from_file_location("bench_check", Path(__file__).parent / "benchmarks" / "check.py")
check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check)


def results(path: Path, fastest: dict[str, float], reference: float, timer: str | None = None,
            slowdown: int = 1) -> Path:
    """A pytest-benchmark JSON of the given fastest rounds (``timer``: the run's ``--benchmark-timer``)."""
    options = {"timer": timer} if timer else {}
    benchmarks = [{"fullname": k, "stats": {"min": v}, "options": options,
                   "extra_info": {"reference_min": reference, "slowdown": slowdown}} for k, v in fastest.items()]
    path.write_text(json.dumps({"benchmarks": benchmarks}))
    return path


def test_gate_is_on_the_ratio_to_the_reference(tmp_path, capsys):
    base = tmp_path / "baseline.json"
    first = results(tmp_path / "a.json", {"a": 2.0, "b": 1.0, "c": 5.0}, reference=1.0)
    assert check.main(["--json", str(first), "--baseline", str(base), "--update"]) == 0
    assert json.loads(base.read_text())["ratios"] == {"a": 2.0, "b": 1.0, "c": 5.0}
    # A machine twice as slow: every time doubles with the reference, so nothing regresses.
    slower = results(tmp_path / "b.json", {"a": 4.0, "b": 2.0, "c": 10.0}, reference=2.0)
    assert check.main(["--json", str(slower), "--baseline", str(base)]) == 0
    # b alone 1.6x slower than its baseline ratio (margin 1.5): a regression; c not run: missing.
    worse = results(tmp_path / "c.json", {"a": 2.9, "b": 1.6, "new": 1.0}, reference=1.0)
    assert check.main(["--json", str(worse), "--baseline", str(base)]) == 1
    out = capsys.readouterr().out
    assert "REGRESSION" in out and "missing" in out and "new" in out
    assert [r[4] for r in check.compare({"a": 2.9, "b": 1.6}, {"a": 2.0, "b": 1.0}, 1.5)] == ["ok", "REGRESSION"]
    assert check.compare({"b": 9.0}, {"b": 1.0}, 1.5, ungated={"b"})[0][4] == "ungated"


def test_no_results_or_no_baseline_exit_2(tmp_path):
    run = results(tmp_path / "a.json", {"a": 1.0}, reference=1.0)
    assert check.main(["--json", str(tmp_path / "none.json")]) == 2
    assert check.main(["--json", str(run), "--baseline", str(tmp_path / "none.json")]) == 2


def test_a_run_timed_by_another_timer_is_refused(tmp_path, capsys):
    base = tmp_path / "baseline.json"
    cpu = results(tmp_path / "cpu.json", {"a": 1.0}, reference=1.0, timer="process_time")
    assert check.main(["--json", str(cpu), "--baseline", str(base), "--update"]) == 0
    assert json.loads(base.read_text())["timer"] == "process_time"
    assert check.main(["--json", str(cpu), "--baseline", str(base)]) == 0
    wall = results(tmp_path / "wall.json", {"a": 1.0}, reference=1.0)  # no timer named: the default
    assert check.main(["--json", str(wall), "--baseline", str(base)]) == 2
    assert "timed by perf_counter, the baseline by process_time" in capsys.readouterr().err


def test_the_injected_slowdown_is_named(tmp_path, capsys):
    base = tmp_path / "baseline.json"
    check.main(["--json", str(results(tmp_path / "a.json", {"a": 1.0}, reference=1.0)), "--baseline", str(base),
                "--update"])
    slowed = results(tmp_path / "b.json", {"a": 2.0}, reference=1.0, slowdown=2)
    assert check.main(["--json", str(slowed), "--baseline", str(base)]) == 1
    assert "test-only slowdown x2 injected" in capsys.readouterr().out


conf_spec = importlib.util.spec_from_file_location("bench_conftest", Path(__file__).parent / "benchmarks" / "conftest.py")
conftest = importlib.util.module_from_spec(conf_spec)
conf_spec.loader.exec_module(conftest)


def test_the_slowdown_hook_repeats_the_timed_function(monkeypatch):
    calls = []
    assert conftest.repeated(lambda k: calls.append(k) or k, 3)(7) == 7 and calls == [7, 7, 7]
    assert issubclass(conftest.SlowedFixture, conftest.BenchmarkFixture)  # pytest-benchmark checks the class
    monkeypatch.setenv(conftest.SLOWDOWN_VAR, "2")
    assert conftest.slowdown() == 2
    monkeypatch.setenv(conftest.SLOWDOWN_VAR, "0")
    with pytest.raises(pytest.UsageError, match="whole number >= 1"):
        conftest.slowdown()
    monkeypatch.delenv(conftest.SLOWDOWN_VAR)
    assert conftest.slowdown() == 1
