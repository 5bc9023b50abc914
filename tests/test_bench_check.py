"""``tests/benchmarks/check.py`` (make bench-check): ratios, the margin, and exit codes."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

spec = importlib.util.spec_from_file_location("bench_check", Path(__file__).parent / "benchmarks" / "check.py")
check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check)


def results(path: Path, medians: dict[str, float], reference: float) -> Path:
    benchmarks = [{"fullname": k, "stats": {"median": v}, "extra_info": {"reference_median": reference}}
                  for k, v in medians.items()]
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
