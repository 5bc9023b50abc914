"""``make bench-check``: gate the newest ``make bench`` results on a committed baseline.

Each benchmark's score is its fastest round's seconds divided by the fastest round of the
reference workload measured just before and after it in the same run (``extra_info["reference_min"]``,
see ``conftest.py``), both by the same timer: a machine-independent "cost in reference loops".
``make bench`` times by CPU (``--benchmark-timer time.process_time``, one BLAS thread), so another
process holding a core does not count; the baseline records its timer, and a run timed by another
timer is refused (exit 2) rather than compared. The baseline ``tests/benchmarks/baseline.json``
holds one such ratio per benchmark, the margin and the timer. A benchmark
fails when ``ratio > baseline * margin`` (default margin 1.5: 50 % slower relative to the
reference). Fastest rounds, not medians: contention on a shared machine only adds time.
Benchmarks not in this run (skipped, such as the CausalNex ones without their venv), benchmarks
new to the baseline, and the baseline's ``ungated`` ones (multi-process setups: this
process's CPU leaves out its workers', and their wall time depends on free cores) are listed but
do not fail.

    .venv/bin/python tests/benchmarks/check.py [--json FILE] [--margin 1.5]
    .venv/bin/python tests/benchmarks/check.py --update [--json FILE ...]

Exit 0: no regression; 1: a regression; 2: no results, no baseline, or another timer.
``--update`` writes as the new baseline each benchmark's median ratio over the given runs
(default: the newest) and their timer, keeping the margin and the ungated list; review and commit
it deliberately.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Collection
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
BASELINE = Path(__file__).with_name("baseline.json")
RESULTS = ROOT / ".benchmarks"
MARGIN = 1.5
DEFAULT_TIMER = "perf_counter"  # pytest-benchmark's default (as its JSON names it), for results and baselines that name none


def newest_results(folder: Path = RESULTS) -> Path | None:
    """The most recently written pytest-benchmark JSON under ``folder`` (None if there is none)."""
    files = sorted(folder.glob("**/*.json"), key=lambda p: p.stat().st_mtime)
    return files[-1] if files else None


def ratios(results: dict[str, Any]) -> dict[str, float]:
    """Per benchmark fullname: fastest round's seconds / the reference's fastest round (benchmarks
    without a recorded reference are left out)."""
    out = {}
    for b in results.get("benchmarks", []):
        ref = b.get("extra_info", {}).get("reference_min")
        if ref:
            out[b["fullname"]] = b["stats"]["min"] / ref
    return out


def timer_of(results: dict[str, Any]) -> str:
    """The timer a pytest-benchmark run used (``options.timer`` of its benchmarks; the default
    when they name none). Raises ValueError when its benchmarks name different timers."""
    timers = {b.get("options", {}).get("timer", DEFAULT_TIMER) for b in results.get("benchmarks", [])}
    if len(timers) > 1:
        raise ValueError(f"benchmarks timed by different timers: {', '.join(sorted(timers))}")
    return timers.pop() if timers else DEFAULT_TIMER


def compare(current: dict[str, float], baseline: dict[str, float], margin: float,
            ungated: Collection[str] = ()) -> list[tuple[str, str, str, str, str]]:
    """Table rows (benchmark, baseline ratio, current ratio, current/baseline, status); status
    is ok, REGRESSION (current > baseline * margin), ungated, missing (not run) or new (no
    baseline)."""
    rows = []
    for name in sorted(set(current) | set(baseline)):
        base, cur = baseline.get(name), current.get(name)
        if cur is None:
            rows.append((name, f"{base:.3g}", "-", "-", "missing"))
        elif base is None:
            rows.append((name, "-", f"{cur:.3g}", "-", "new"))
        else:
            rows.append((name, f"{base:.3g}", f"{cur:.3g}", f"{cur / base:.2f}",
                         "ungated" if name in ungated else "REGRESSION" if cur > base * margin else "ok"))
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the comparison table and return the exit code (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, nargs="+", help="pytest-benchmark JSON (default: newest in .benchmarks/)")
    parser.add_argument("--baseline", type=Path, default=BASELINE)
    parser.add_argument("--margin", type=float, help="allowed slow-down factor (default: the baseline's)")
    parser.add_argument("--update", action="store_true", help="write the median ratios of the given runs as the baseline")
    args = parser.parse_args(argv)
    paths = args.json or [p for p in [newest_results()] if p is not None]
    if not paths or not all(p.is_file() for p in paths):
        print("bench-check: no pytest-benchmark results; run `make bench` first", file=sys.stderr)
        return 2
    loaded = [json.loads(p.read_text()) for p in paths]
    runs = [ratios(r) for r in loaded]
    try:
        timers = {timer_of(r) for r in loaded}
    except ValueError as e:
        print(f"bench-check: {e}", file=sys.stderr)
        return 2
    old = json.loads(args.baseline.read_text()) if args.baseline.is_file() else {}
    if args.update:
        if len(timers) > 1:
            print(f"bench-check: runs timed by different timers: {', '.join(sorted(timers))}", file=sys.stderr)
            return 2
        names = sorted({name for run in runs for name in run})
        margin = args.margin or old.get("margin", MARGIN)
        new = {"margin": margin, "timer": timers.pop(), "ungated": old.get("ungated", {}),
               "sources": [p.name for p in paths],
               "ratios": {n: statistics.median(r[n] for r in runs if n in r) for n in names}}
        args.baseline.write_text(json.dumps(new, indent=2) + "\n")
        print(f"bench-check: wrote {len(names)} ratios from {len(runs)} run(s) to {args.baseline} (margin {margin:g})")
        return 0
    if not old:
        print(f"bench-check: no baseline {args.baseline}; create it with --update", file=sys.stderr)
        return 2
    if len(paths) > 1:
        print("bench-check: give one --json to check (several only with --update)", file=sys.stderr)
        return 2
    path, current, baseline = paths[0], runs[0], old
    timer, base_timer = timers.pop(), baseline.get("timer", DEFAULT_TIMER)
    if timer != base_timer:
        print(f"bench-check: {path.name} was timed by {timer}, the baseline by {base_timer}; run `make bench` "
              "(or update the baseline)", file=sys.stderr)
        return 2
    margin = args.margin or baseline.get("margin", MARGIN)
    rows = compare(current, baseline["ratios"], margin, baseline.get("ungated", {}))
    header = ("benchmark", "baseline", "current", "cur/base", "status")
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(5)]
    for r in [header, *rows]:
        print("  ".join(str(v).ljust(w) for v, w in zip(r, widths)))
    bad = [r[0] for r in rows if r[4] == "REGRESSION"]
    slowed = {b.get("extra_info", {}).get("slowdown", 1) for b in loaded[0].get("benchmarks", [])} - {1}
    print(f"\n{path.name}: ratio = fastest round / reference's fastest ({timer}); fail above baseline x {margin:g}; "
          f"{len(bad)} regression(s)" + (f"; test-only slowdown x{max(slowed)} injected" if slowed else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
