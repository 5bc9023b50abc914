"""Quality regression: the golden summary curves (``tests/golden/curves.csv``).

The test re-runs the golden sweep (``causalbench_sar.golden``: 5 paper universes x 4 learners x
n in 1, 2, 4, 8, 16, 30 x 10 datasets, seed 0; about 15 s) and compares each point's mean
shd, precision, shd_skeleton and paper_precision with the committed CSV.

Tolerance: absolute ``golden.TOLERANCE`` = 1.5 / datasets = 0.15 on each mean. A mean is over 10
datasets, so one dataset flipping one edge (a weight on the threshold, moved by a different
BLAS's rounding) moves it by at most 0.1 and passes; two flips, or one dataset's SHD moving by
2, fail. NaN (no fit succeeded at that n) must stay NaN. Only these four metrics are compared.

A deliberate change of results is recorded with ``causalbench golden update``, which rewrites
the CSV and writes ``tests/golden/curves.diff`` to review before committing. A missing CSV fails.
"""
from __future__ import annotations

import math

import pandas as pd
import pytest

from causalbench_sar import golden
from causalbench_sar.errors import InputError


@pytest.fixture(scope="module")
def current() -> pd.DataFrame:
    return golden.compute()


def test_golden_curves_unchanged(current):
    committed = golden.load()  # a missing CSV raises InputError: the test fails, it does not skip
    moved = golden.compare(committed, current)
    assert moved.empty, ("golden curves moved beyond tolerance "
                         f"{golden.TOLERANCE:g} (run `causalbench golden update` if intended):\n"
                         + moved.to_string(index=False))


def test_golden_covers_every_point(current):
    keys = {(u, lrn, n) for u in golden.UNIVERSES for lrn, _ in golden.LEARNERS for n in golden.SAMPLES}
    assert set(zip(current["universe"], current["learner"], current["n"])) == keys


def test_compare_flags_moves_beyond_tolerance_only(current):
    shifted = current.copy()
    i, j = shifted.index[shifted["shd"].notna()][:2]
    shifted.loc[i, "shd"] += golden.TOLERANCE * 0.9
    shifted.loc[j, "precision"] = math.nan if not math.isnan(shifted.loc[j, "precision"]) else 0.5
    shifted = shifted.drop(index=shifted.index[-1])
    moved = golden.compare(current, shifted)
    assert golden.compare(current, current).empty
    assert set(moved["change"]) == {"NaN", "missing"}
    bigger = current.copy()
    bigger.loc[i, "shd"] += golden.TOLERANCE * 1.1
    assert list(golden.compare(current, bigger)["metric"]) == ["shd"]


def test_missing_golden_csv_is_a_clear_error(tmp_path):
    with pytest.raises(InputError, match="golden update"):
        golden.load(tmp_path / "nope.csv")


def test_update_writes_csv_and_diff(tmp_path, monkeypatch, current):
    path = tmp_path / "curves.csv"
    path.write_text(golden.to_csv_text(current.assign(shd=current["shd"] + 1)))
    monkeypatch.setattr(golden, "compute", lambda: current)
    csv, diff, moved = golden.update(path)
    assert golden.compare(golden.load(csv), current).empty
    assert len(moved) == current["shd"].notna().sum()
    text = diff.read_text()
    assert text.startswith(f"# golden update: {len(moved)} point(s)") and "+++ curves.csv (new)" in text
