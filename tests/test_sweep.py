"""Sweeps: expansion and seeding, batching, failures, backends, summaries and scale."""
from __future__ import annotations

import io
import json
import math
import warnings
from typing import ClassVar

import numpy as np
import pandas as pd
import pytest
from scipy import stats as scipy_stats

from causalbench_sar import curves, executor, fitting, learners, metrics, runs, stats, sweep, universes
from causalbench_sar.errors import InputError
from causalbench_sar.learners.base import FitInfo, Learner

pytestmark = [pytest.mark.filterwarnings("ignore::causalbench_sar.sweep.RepeatedRestartWarning"),
              pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")]

TWO = ("paper-2var-connected", {})
PAPER = {"w_threshold": 0.8, "beta": 0.01, "max_iter": 50}  # the paper's notears-lasso
THREE = ("paper-3var-one-parent", {})


def small(**kw) -> sweep.SweepSpec:
    """A quick sweep: two binary worlds, the empty and random baselines."""
    base = dict(universes=[TWO, THREE], learners=[("empty", {}), ("random", {})],
                samples=[3, 6], datasets=3, restarts=2, seed=7, batch=4)
    return sweep.SweepSpec(**{**base, **kw})


def frame(rows: pd.DataFrame) -> pd.DataFrame:
    """Rows without their timings, for comparing runs."""
    return rows.drop(columns="seconds").reset_index(drop=True)


# -- a fake learner, patched into the registry (serial backend only: workers do not see it) --

class OddFails(Learner):
    """Raises InputError on datasets whose first column sums to an odd number; otherwise
    returns the empty graph, reporting non-convergence on 3-row datasets."""

    name: ClassVar[str] = "oddfails"
    calls: ClassVar[list[int]] = []

    def _solve(self, X, allowed):
        OddFails.calls.append(len(X))
        if int(X[:, 0].sum()) % 2:
            raise InputError("oddfails: odd first column")
        d = X.shape[1]
        return np.zeros((d, d)), FitInfo(iterations=5, h=0.0, converged=len(X) != 3)


@pytest.fixture
def fake(monkeypatch):
    real = learners.learner_class
    monkeypatch.setattr(learners, "learner_class", lambda name: OddFails if name == "oddfails" else real(name))
    OddFails.calls.clear()
    return OddFails


# -- parsing and validation ----------------------------------------------------------------

def test_parse_range():
    assert sweep.parse_range("1:5") == [1, 2, 3, 4, 5]
    assert sweep.parse_range("10:40:10") == [10, 20, 30, 40]
    assert sweep.parse_range("10,20,50") == [10, 20, 50]
    for bad in ("a:b", "1:5:0", "5:1", "", "1:2:3:4"):
        with pytest.raises(InputError, match="--samples"):
            sweep.parse_range(bad)


def test_spec_validation_and_round_trip():
    spec = small()
    assert sweep.SweepSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    for bad in (dict(samples=[0]), dict(datasets=0), dict(restarts=-1), dict(learners=[]),
                dict(seed=-1), dict(batch=0), dict(universes=[("x", "nope")])):
        with pytest.raises(InputError):
            small(**bad)
    with pytest.raises(InputError, match="unknown universe"):
        sweep.plan(small(universes=[("no-such-world", {})]))
    with pytest.raises(InputError, match="no parameter"):
        sweep.plan(small(learners=[("empty", {"bogus": 1})]))
    with pytest.raises(InputError, match="twice"):
        sweep.plan(small(universes=[TWO, ("paper-2var-connected", {"flip": 0.0})]))


# -- expansion, restarts and seeding --------------------------------------------------------

def test_expansion_counts_and_deterministic_restarts(tmp_path):
    p = sweep.plan(small())
    # empty is deterministic: one restart; random is seeded: two.
    per = {"empty": 1, "random": 2}
    assert len(p.cells) == 2 * 2 * 3 * sum(per.values())
    assert len({c.key for c in p.cells}) == len(p.cells)
    assert sorted(c.key for t in p.tasks for c in t.cells) == sorted(c.key for c in p.cells)
    assert any("empty is deterministic" in note for note in p.notes)
    with pytest.warns(sweep.RepeatedRestartWarning, match="empty is deterministic"):
        sweep.run(small(samples=[3], datasets=1), tmp_path / "r", backend="serial", progress=False)
    manifest = runs.read_manifest(tmp_path / "r")
    assert manifest["notes"] == sweep.plan(small(samples=[3], datasets=1)).notes
    assert manifest["universe_params"] == [{"flip": 0.0}, {"flip": 0.0}]
    assert manifest["learner_params"][0] == learners.get("empty").get_params()
    assert "learner_seed" in manifest["learner_params"][1]["seed"]
    assert not any(note.startswith("random") for note in p.notes)
    # with bootstrap, a deterministic learner keeps its restarts
    boot = sweep.plan(small(bootstrap=True))
    assert sum(c.learner == "empty" for c in boot.cells) == 2 * 2 * 3 * 2
    assert not boot.notes
    # tasks never exceed the batch size in datasets and never mix n or columns
    for t in p.tasks:
        assert len(t.datasets) <= 4
        assert len({n for _, _, n, _ in t.datasets}) == 1


def test_dataset_independent_of_other_cells_and_order():
    a = small()
    b = small(universes=[("paper-3var-two-parents", {}), THREE, TWO], samples=[6, 12, 3],
              learners=[("random", {}), ("empty", {})], datasets=5, batch=2)
    cell_a = next(c for c in sweep.plan(a).cells if c.universe == TWO[0] and c.n == 6 and c.replicate == 2)
    cell_b = next(c for c in sweep.plan(b).cells if c.key == cell_a.key)
    pd.testing.assert_frame_equal(fitting.cell_data(cell_a, a.seed), fitting.cell_data(cell_b, b.seed))
    other = next(c for c in sweep.plan(a).cells if c.universe == TWO[0] and c.n == 6 and c.replicate == 1)
    assert not fitting.cell_data(other, a.seed).equals(fitting.cell_data(cell_a, a.seed))
    assert cell_a.learner_seed(a.seed) == cell_b.learner_seed(b.seed)


def test_common_cells_identical_across_specs(tmp_path):
    a = sweep.run(small(), tmp_path / "a", backend="serial", progress=False)
    b = sweep.run(small(universes=[THREE, TWO], samples=[6, 3, 4], datasets=4, batch=3),
                  tmp_path / "b", backend="serial", progress=False)
    merged = frame(a).merge(frame(b), on="cell", suffixes=("", "_b"))
    assert len(merged) == len(a)
    for col in frame(a).columns.drop("cell"):
        pd.testing.assert_series_equal(merged[col], merged[f"{col}_b"], check_names=False)


def test_learners_share_each_dataset(tmp_path):
    rows = sweep.run(small(), tmp_path / "r", backend="serial", progress=False)
    per = rows.groupby(["universe", "n", "replicate"])
    assert (per["seed"].nunique() == 1).all()
    assert (per["var_sortability"].nunique(dropna=False) == 1).all()
    assert rows.groupby(["universe", "n"])["seed"].nunique().eq(3).all()
    # random restarts get distinct seeds, and its draws differ between restarts somewhere
    rnd = rows[rows.learner == "random"]
    assert rnd.groupby(["universe", "n", "replicate"])["learner_seed"].nunique().eq(2).all()
    assert rows.loc[rows.learner == "empty", "learner_seed"].isna().all()


def test_bootstrap_restarts_resample_rows():
    spec = small(bootstrap=True, samples=[30])
    cells = [c for c in sweep.plan(spec).cells if c.universe == TWO[0] and c.learner == "empty"
             and c.replicate == 0]
    base, boot = (fitting.cell_data(c, spec.seed, bootstrap=True) for c in cells)
    original = fitting.cell_data(cells[0], spec.seed)
    pd.testing.assert_frame_equal(base, original)
    assert len(boot) == len(original) and not boot.equals(original)
    # every resampled row is a row of the dataset
    keys = set(map(tuple, original.to_numpy()))
    assert set(map(tuple, boot.to_numpy())) <= keys


# -- what is scored ---------------------------------------------------------------------------

def test_rows_score_the_returned_graph_with_required_and_forbidden_edges(tmp_path):
    """Rows score ``adjacency_``: a required edge counts even when its weight is below the
    threshold (or 0), and a forbidden edge never appears."""
    required, forbidden = [["shape", "movability"]], [["movability", "texture"]]
    lasso = {**PAPER, "required_edges": required, "forbidden_edges": forbidden}
    empty = {"required_edges": required}
    spec = sweep.SweepSpec(universes=[THREE], learners=[("notears-lasso", lasso), ("empty", empty)],
                           samples=[4, 12], datasets=3, seed=3)
    rows = sweep.run(spec, tmp_path / "r", backend="serial", progress=False)
    # Hand-checked: the truth is texture -> movability; the empty graph plus shape -> movability
    # misses the true edge and adds one: SHD 2, one predicted edge, precision 0.
    base = rows[rows.learner == "empty"]
    assert (base["nnz"] == 1).all() and (base["shd"] == 2).all() and (base["precision"] == 0).all()
    truth = fitting._universe(THREE[0], '{"flip":0.0}').true_adjacency()
    cells = {c.key: c for c in sweep.plan(spec).cells}
    for row in rows[rows.learner == "notears-lasso"].itertuples():
        fitted = learners.get("notears-lasso", **lasso).fit(fitting.cell_data(cells[row.cell], spec.seed))
        cols = fitted.columns_
        assert fitted.adjacency_[cols.index("shape"), cols.index("movability")] == 1
        assert fitted.adjacency_[cols.index("movability"), cols.index("texture")] == 0
        assert row.nnz == fitted.adjacency_.sum()
        assert row.shd == metrics.evaluate(truth, fitted.adjacency_)["shd"]


def test_sid_is_nan_with_its_reason_under_hidden_confounding(tmp_path):
    # sar-confounded: hidden material -> texture, movability. Its observed truth is empty, so an
    # empty prediction would score SID 0 although p(movability | do(texture)) is not
    # p(movability | texture).
    spec = sweep.SweepSpec(universes=[("sar-confounded", {}), THREE], learners=[("empty", {})],
                           samples=[20], datasets=2, seed=0)
    rows = sweep.run(spec, tmp_path / "r", backend="serial", progress=False).set_index("universe")
    confounded = rows.loc["sar-confounded"]
    assert confounded["sid"].isna().all()
    assert confounded["sid_note"].str.contains("hidden common cause").all()
    assert confounded["sid_note"].str.contains("material -> texture, movability").all()
    plain = rows.loc[THREE[0]]
    # the empty guess misses texture -> movability: only p(movability | do(texture)) is wrong
    assert (plain["sid"] == 1).all() and (plain["sid_note"] == "").all()
    assert "sid_note" not in curves.metric_columns(rows.reset_index())


# -- failures and non-convergence -----------------------------------------------------------

def test_failed_cells_are_recorded_and_the_sweep_goes_on(tmp_path, fake):
    spec = small(learners=[("oddfails", {}), ("empty", {})], samples=[3, 4], datasets=4, restarts=1)
    rows = sweep.run(spec, tmp_path / "r", backend="serial", progress=False)
    assert len(rows) == len(sweep.plan(spec).cells)
    mine = rows[rows.learner == "oddfails"]
    for _, row in mine.iterrows():
        cell = next(c for c in sweep.plan(spec).cells if c.key == row["cell"])
        odd = int(fitting.cell_data(cell, spec.seed).iloc[:, 0].sum()) % 2 == 1
        assert (row["error"] != "") == odd
        if odd:
            assert "odd first column" in row["error"] and np.isnan(row["shd"])
            assert pd.isna(row["converged"])
        else:
            assert row["converged"] == (row["n"] != 3) and row["iterations"] == 5
            assert not np.isnan(row["shd"])
    assert mine["error"].ne("").any() and mine["error"].eq("").any()
    assert rows.loc[rows.learner == "empty", "error"].eq("").all()


# -- resume ---------------------------------------------------------------------------------

def test_resume_skips_completed_cells(tmp_path, fake):
    spec = small(learners=[("oddfails", {})], restarts=1)
    first = sweep.run(spec, tmp_path / "r", backend="serial", progress=False)
    fits = len(OddFails.calls)
    assert fits > 0
    again = sweep.run(spec, tmp_path / "r", backend="serial", progress=False)
    assert len(OddFails.calls) == fits  # nothing refitted
    pd.testing.assert_frame_equal(first, again)
    history = runs.read_manifest(tmp_path / "r")["history"]
    assert [h["cells_run"] for h in history] == [len(first), 0]


def test_a_different_spec_is_refused(tmp_path):
    sweep.run(small(samples=[3]), tmp_path / "r", backend="serial", progress=False)
    before = runs.load(tmp_path / "r")
    with pytest.raises(InputError, match="samples") as err:
        sweep.run(small(samples=[3, 4]), tmp_path / "r", backend="serial", progress=False)
    assert "\n" not in str(err.value)
    pd.testing.assert_frame_equal(runs.load(tmp_path / "r"), before)


# -- backends -------------------------------------------------------------------------------

def _square(x: int) -> int:
    return x * x


def test_run_tasks_backends_and_errors():
    for backend, jobs in (("serial", 1), ("local", 1)):  # local with 2 jobs: in the next test
        got = dict(executor.run_tasks(_square, range(7), backend=backend, jobs=jobs))
        assert got == {i: i * i for i in range(7)}
    with pytest.raises(InputError, match="--backend"):
        executor.run_tasks(_square, [1], backend="mpi")
    with pytest.raises(InputError, match="--jobs"):
        executor.run_tasks(_square, [1], jobs=0)
    with pytest.raises(InputError, match="--scheduler"):
        executor.run_tasks(_square, [1], backend="local", scheduler="tcp://x:1")


@pytest.mark.slow
def test_same_results_for_every_backend_and_worker_count(tmp_path):
    pytest.importorskip("distributed")
    spec = small(learners=[("notears-lasso", {**PAPER, "max_iter": 10}), ("random", {})], samples=[4, 8],
                 datasets=2, batch=2, sortnregress=True)
    serial = sweep.run(spec, tmp_path / "serial", backend="serial", progress=False)
    two = sweep.run(spec, tmp_path / "two", backend="local", jobs=2, progress=False)
    # no scheduler: run_tasks makes (and closes) a LocalCluster of two worker processes
    dask = sweep.run(spec, tmp_path / "dask", backend="dask", jobs=2, progress=False)
    assert len(serial) == len(sweep.plan(spec).cells)
    assert "sortnregress_shd" in serial.columns
    pd.testing.assert_frame_equal(frame(serial), frame(two))
    pd.testing.assert_frame_equal(frame(serial), frame(dask))


def test_dask_scheduler_address():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        got = dict(executor.run_tasks(_square, range(5), backend="dask", scheduler=cluster.scheduler_address))
    assert got == {i: i * i for i in range(5)}


def test_progress_lines_without_a_terminal(tmp_path, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sweep.run(small(samples=[3]), tmp_path / "r", backend="serial")
        out = capsys.readouterr()
        assert out.out == ""
        assert out.err.splitlines()[-1].startswith(f"curve {tmp_path / 'r'}: 18/18 cells (100%), ")
        sweep.run(small(samples=[3]), tmp_path / "quiet", backend="serial", progress=False)
        assert capsys.readouterr() == ("", "")


def test_progress_writes_a_line_when_due_and_one_at_the_end():
    stream = io.StringIO()
    with executor.progress("curve runs/x", 10, 4, every=0, stream=stream) as advance:
        advance(2)
        advance(4)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3
    assert lines[0].startswith("curve runs/x: 6/10 cells (60%), ") and "left" in lines[0]
    assert lines[-1].startswith("curve runs/x: 10/10 cells (100%), ") and "left" not in lines[-1]
    quiet = io.StringIO()
    with executor.progress("x", 3, enabled=False, stream=quiet) as advance:
        advance(3)
    assert quiet.getvalue() == ""


# -- summaries ------------------------------------------------------------------------------

def synthetic(values: dict[int, list[float]], metric: str = "precision", **keys) -> pd.DataFrame:
    """Result rows with given per-replicate values of one metric at each n."""
    base = {"universe": "u", "universe_params": "{}", "learner": "l", "learner_params": "{}", **keys}
    rows = [{**base, "cell": f"{keys}{n}-{r}", "n": n, "replicate": r, "restart": 0, "seed": 0,
             "learner_seed": None, "error": "", metric: v}
            for n, vs in values.items() for r, v in enumerate(vs)]
    return pd.DataFrame(rows)


def hull(values, lo: float, hi: float) -> tuple[float, float]:
    """The interval ``stats.mean_intervals`` should give, from scipy and the formulas by hand: the
    hull of the t interval, Clopper-Pearson on two levels, and the unseen mass q = 1 - 0.025^(1/m)
    of the way to each end of [lo, hi], clipped to [lo, hi]."""
    x = np.asarray(values, dtype=float)
    m, mean = len(x), float(x.mean())
    q = 1 - 0.025 ** (1 / m)
    low, high = mean - q * (mean - lo), mean + q * (hi - mean)
    if np.ptp(x) > 0:
        t = scipy_stats.ttest_1samp(x, 0).confidence_interval(0.95)
        low, high = min(low, t.low), max(high, t.high)
    levels = np.unique(x)
    if len(levels) == 2:
        ci = scipy_stats.binomtest(int((x == levels[1]).sum()), m).proportion_ci(0.95, method="exact")
        low = min(low, levels[0] + (levels[1] - levels[0]) * ci.low)
        high = max(high, levels[0] + (levels[1] - levels[0]) * ci.high)
    return max(low, lo), min(high, hi)


def test_summarise_mean_std_and_ci():
    rng = np.random.default_rng(3)
    vals = {n: list(rng.normal(n, 1.0, 12)) for n in (1, 2, 3)} | {4: [2.0] * 5}
    summary = curves.summarise(synthetic(vals, "shd"))
    again = curves.summarise(synthetic(vals, "shd"))
    pd.testing.assert_frame_equal(summary, again)
    lo, hi = min(min(x) for x in vals.values()), max(max(x) for x in vals.values())
    for n, v in vals.items():
        row = summary[(summary.n == n) & (summary.metric == "shd")].iloc[0]
        assert row["mean"] == pytest.approx(np.mean(v))
        assert row["count"] == len(v)
        # the hull of t and of the unseen mass in the curve's range [lo, hi]; five agreeing values
        # get the unseen mass alone, not a point (the old rule gave Wilson's interval of their place)
        assert (row["ci_low"], row["ci_high"]) == pytest.approx(hull(v, lo, hi))
        assert row["ci_low"] < row["mean"] < row["ci_high"]
        if n == 4:
            assert row["std"] == 0
        else:
            assert row["std"] == pytest.approx(np.std(v, ddof=1))
            t = scipy_stats.ttest_1samp(v, 0).confidence_interval(0.95)
            assert row["ci_low"] <= t.low and row["ci_high"] >= t.high


def test_intervals_of_agreeing_discrete_values_do_not_collapse():
    # The example: shd_skeleton in {0, 1}; at n = 22 all ten datasets give 1. The
    # percentile bootstrap said [1, 1]; ten agreeing datasets miss at most a share
    # 1 - 0.025^(1/10) = 0.3085 of the population, so the mean lies in [0.6915, 1] (the old rule,
    # Wilson's interval for 10 of 10, said [0.7225, 1]).
    summary = curves.summarise(synthetic({21: [1.0] * 6 + [0.0] * 4, 22: [1.0] * 10}, "shd_skeleton"))
    at22 = summary[(summary.n == 22) & (summary.metric == "shd_skeleton")].iloc[0]
    assert at22["ci_low"] == pytest.approx(0.6915, abs=1e-4) and at22["ci_high"] == pytest.approx(1.0)
    at21 = summary[(summary.n == 21) & (summary.metric == "shd_skeleton")].iloc[0]
    assert (at21["ci_low"], at21["ci_high"]) == pytest.approx(hull([1.0] * 6 + [0.0] * 4, 0.0, 1.0))


def test_summarise_averages_restarts_and_skips_failures():
    rows = synthetic({5: [1.0, 3.0]}, "f1")
    extra = rows.copy()
    extra["restart"], extra["f1"] = 1, [3.0, 5.0]
    failed = rows.iloc[[0]].assign(restart=2, f1=np.nan, error="InputError: x")
    summary = curves.summarise(pd.concat([rows, extra, failed]))
    row = summary[summary.metric == "f1"].iloc[0]
    assert row["mean"] == pytest.approx(3.0)  # replicate means 2 and 4
    assert (row["count"], row["cells"], row["failed"]) == (2, 5, 1)


def test_first_reaching_and_stable_from():
    curve = {1: [0.2], 2: [0.5], 3: [0.8], 4: [0.95], 5: [0.7], 6: [0.9], 7: [0.92], 8: [0.91]}
    summary = curves.summarise(synthetic(curve))
    assert curves.first_reaching(summary, "precision", 0.75)["n"].item() == 3
    assert curves.first_reaching(summary, "precision", 0.99)["n"].isna().item()
    assert curves.first_reaching(summary, "precision", 0.3, op="<=")["n"].item() == 1
    stable = curves.stable_from(summary, "precision", 0.05, last=3)
    assert stable["n"].item() == 6 and stable["plateau"].item() == pytest.approx(0.91)  # mean of n = 6..8
    # by default the plateau is the mean of the last 4 (half the curve), 0.8575 with the dip at
    # n = 5, and 0.91 at n = 8 lies outside 0.8575 +- 0.05: not stable at this tolerance
    stable = curves.stable_from(summary, "precision", 0.05)
    assert stable["last"].item() == 4 and stable["plateau"].item() == pytest.approx(0.8575)
    assert stable["n"].isna().item()
    assert curves.stable_from(summary, "precision", 1.0)["n"].item() == 1
    with pytest.raises(InputError, match="last"):
        curves.stable_from(summary, "precision", 0.05, last=0)
    with pytest.raises(InputError, match="not in the summary"):
        curves.first_reaching(summary, "nope", 1)


def failing(values: dict[int, list[float | None]], **keys) -> pd.DataFrame:
    """``synthetic`` rows where a None value is a failed fit (an error, no metric)."""
    rows = synthetic({n: [np.nan if v is None else v for v in vs] for n, vs in values.items()}, **keys)
    rows.loc[rows["precision"].isna(), "error"] = "InputError: cannot fit"
    return rows


def test_points_with_failed_fits_do_not_reach_targets_or_make_stable_points():
    # n = 2: one of three datasets fitted, with precision 1 (a nanmean would say 1.0 and reach
    # the target at n = 2); n = 3: all fitted, mean 0.8.
    rows = failing({1: [0.2, 0.2, 0.2], 2: [1.0, None, None], 3: [0.8, 0.8, 0.8], 4: [0.8, 0.8, 0.8]})
    summary = curves.summarise(rows)
    at2 = summary[(summary.metric == "precision") & (summary.n == 2)].iloc[0]
    assert (at2["datasets"], at2["successes"], at2["mean"]) == (3, 1, 1.0)
    first = curves.first_reaching(summary, "precision", 0.75)
    assert first["n"].item() == 3 and first["excluded"].item() == "n = 2 (1 of 3 datasets fitted)"
    assert curves.first_reaching(summary, "precision", 0.75, min_success=1)["n"].item() == 2
    assert curves.first_reaching(summary, "precision", 0.9)["n"].isna().item()
    # n = 2 lies inside the band around the plateau 0.8 (the mean of n = 3, 4; tol 0.25) but is
    # left out, so the curve is stable from n = 3, not from n = 2
    assert curves.stable_from(summary, "precision", 0.25)["n"].item() == 3
    assert curves.stable_from(summary, "precision", 0.25, min_success=1)["n"].item() == 2
    with pytest.raises(InputError, match="--min-datasets"):
        curves.first_reaching(summary, "precision", 0.75, min_success=0)
    # Fig 8's first n: the same rule, per size of the replicate x n table
    scale = failing({1: [0.2, 0.2, 0.2], 2: [1.0, None, None], 3: [0.8, 0.8, 0.8]},
                    universe_params='{"nodes": 2}')
    out = curves.samples_to_target(scale, "precision>=0.75", by="nodes")
    # ci_low 1: three datasets agreeing at 0.2 may miss a share 1 - 0.025^(1/3) = 0.71 of the
    # population, so the mean at n = 1 may be as high as 0.2 + 0.71 * 0.8 = 0.77 (the range is [0.2, 1])
    assert out["n"].item() == 3 and out["ci_low"].item() == 1 and "n = 2 (1 of 3" in out["excluded"].item()
    assert curves.samples_to_target(scale, "precision>=0.75", by="nodes", min_success=1)["n"].item() == 2


def test_parse_target():
    assert curves.parse_target("precision>=0.75") == ("precision", ">=", 0.75)
    assert curves.parse_target(" shd <= 0.3 ") == ("shd", "<=", 0.3)
    with pytest.raises(InputError, match="unknown metric"):
        curves.parse_target("precison>=0.75")
    with pytest.raises(InputError, match="--target"):
        curves.parse_target("precision=0.75")


def test_samples_to_target_with_its_ci():
    # Values 0.5 or 1 per dataset, target mean >= 0.75, 10 datasets; Wilson intervals of the share
    # of 1s, mapped to 0.5 + 0.5 p: 0/10 -> [0.5, 0.64], 4/10 -> [0.58, 0.84],
    # 6/10 -> [0.66, 0.92], 10/10 -> [0.86, 1].
    def ones(k: int) -> list[float]:
        return [1.0] * k + [0.5] * (10 - k)

    two = synthetic({1: ones(0), 2: ones(10), 3: ones(10)}, universe_params='{"nodes": 2}')
    three = synthetic({1: ones(0), 2: ones(4), 3: ones(6), 4: ones(10)}, universe_params='{"nodes": 3}')
    four = synthetic({n: [0.1] * 10 for n in (1, 2, 3)}, universe_params='{"nodes": 4}')
    out = curves.samples_to_target(pd.concat([two, three, four]), "precision>=0.75", by="nodes")
    got = out.set_index("nodes")
    assert list(got.index) == [2, 3, 4]
    assert got.loc[2, ["n", "ci_low", "ci_high"]].tolist() == [2, 2, 2]
    # the mean first meets 0.75 at n = 3 (0.8); its interval reaches it from n = 2 and holds it
    # whole from n = 4
    assert got.loc[3, ["n", "ci_low", "ci_high"]].tolist() == [3, 2, 4]
    assert np.isnan(got.loc[4, "n"]) and got.loc[4, "ci_low"] == np.inf
    with pytest.raises(InputError, match="unknown metric"):
        curves.samples_to_target(two, "recall>=0.5", by="nodes")
    with pytest.raises(InputError, match="--param edges"):
        curves.samples_to_target(two, "precision>=0.5", by="edges")


def test_first_crossing_interval_holds_its_level_in_a_coverage_simulation():
    """A universe whose curve is known: at sample size n each of 10 datasets scores 1 with
    probability p(n) = 1 - 0.9 exp(-n / 6) and 0.75 otherwise (a paper_precision-like score), so
    the true mean 0.75 + 0.25 p(n) first reaches 0.9 at n* = 5. Over 300 simulated runs the
    nominal 95% interval must contain n* at least 90% of the time (the percentile bootstrap of
    the first n covered 83% here)."""
    rng = np.random.default_rng(11)
    ns = list(range(1, 16))
    p = {n: 1 - 0.9 * np.exp(-n / 6) for n in ns}
    n_star = min(n for n in ns if 0.75 + 0.25 * p[n] >= 0.9)
    assert n_star == 5
    runs_ = 300
    rows = pd.concat([synthetic({n: list(0.75 + 0.25 * (rng.random(10) < p[n])) for n in ns},
                                universe_params=json.dumps({"nodes": 2, "run": k}), learner=f"run{k}")
                      for k in range(runs_)])
    rows["universe_params"] = '{"nodes":2}'
    out = curves.samples_to_target(rows, "precision>=0.9", by="nodes")
    assert len(out) == runs_
    covered = ((out["ci_low"] <= n_star) & (n_star <= out["ci_high"])).mean()
    assert covered >= 0.9


def test_scale_end_to_end(tmp_path):
    out = sweep.scale("paper-scaling", "nodes", [2, 3], "nnz<=1", tmp_path / "s",
                      learners_=[("random", {"density": 0.5})], max_samples=4, datasets=3,
                      backend="serial", progress=False)
    rows = runs.load(tmp_path / "s")
    assert runs.read_manifest(tmp_path / "s")["kind"] == "scale"
    assert sorted(rows.n.unique()) == [1, 2, 3, 4]
    for nodes, row in out.set_index("nodes").iterrows():
        mine = rows[rows.universe_params == json.dumps({"nodes": nodes}, separators=(",", ":"))]
        means = mine.groupby("n")["nnz"].mean()
        # the first n at which the monotone fit of the stored means meets nnz <= 1, inside its bracket
        first = stats.monotone_crossing(means.index.to_numpy(), means.to_numpy(), np.full(len(means), 3.0),
                                        lambda v: v <= 1)
        expected = min(max(first, row["ci_low"]), row["ci_high"]) if math.isfinite(first) else np.nan
        assert row["n"] == expected or (np.isnan(row["n"]) and np.isnan(expected))


# -- standardised data -------------------------------------------------------------------------

def test_standardized_centres_and_scales_each_column():
    X = pd.DataFrame({"a": [1.0, 2.0, 3.0, 6.0], "b": [5.0, 5.0, 5.0, 5.0], "c": [0.0, 10.0, 0.0, 10.0]})
    Z = fitting.standardized(X)
    assert list(Z.columns) == ["a", "b", "c"]
    np.testing.assert_allclose(Z.mean(), 0.0, atol=1e-12)
    np.testing.assert_allclose(Z[["a", "c"]].std(ddof=0), 1.0)
    assert (Z["b"] == 0).all() and Z["c"].tolist() == [-1.0, 1.0, -1.0, 1.0]  # constant: all zeros


def test_standardize_gives_every_learner_standardised_data(tmp_path):
    er = ("er-linear", {"nodes": 5})
    base = dict(universes=[er], learners=[("sortnregress", {})], samples=[40], datasets=4, seed=2,
                sortnregress=True)
    raw = sweep.run(sweep.SweepSpec(**base), tmp_path / "raw", backend="serial", progress=False)
    spec = sweep.SweepSpec(**base, standardize=True)
    std = sweep.run(spec, tmp_path / "std", backend="serial", progress=False)
    assert runs.read_manifest(tmp_path / "raw")["spec"]["standardize"] is False
    assert runs.read_manifest(tmp_path / "std")["spec"]["standardize"] is True
    raw, std = raw.set_index("cell"), std.set_index("cell")
    # the same datasets, and the artefact checks are of the data as sampled
    pd.testing.assert_series_equal(raw["var_sortability"], std["var_sortability"].loc[raw.index])
    truth = universes.get(er[0], **er[1]).true_adjacency()
    for cell in sweep.plan(spec).cells:
        X = fitting.cell_data(cell, spec.seed)
        by_hand = learners.get("sortnregress", standardize=True).fit(X).adjacency_
        np.testing.assert_array_equal(learners.get("sortnregress").fit(fitting.standardized(X)).adjacency_, by_hand)
        shd = metrics.evaluate(truth, by_hand)["shd"]
        assert std.loc[cell.key, "shd"] == shd and std.loc[cell.key, "sortnregress_shd"] == shd
    assert (raw["shd"] != std["shd"].loc[raw.index]).any()  # raw data let sortnregress sort by variance
    assert raw["var_sortability"].mean() > 0.7
    with pytest.raises(InputError, match="--standardize"):
        sweep.SweepSpec(**base, standardize="yes")


def test_stable_from_rests_on_a_plateau_and_brackets_its_answer():
    """Ten 0/1 datasets per n: 0 of 10 at n = 1 ([0, 0.31], the unseen mass), 3 at n = 2
    ([0, 0.65], t clipped to the range and Clopper-Pearson's upper bound), 6 at n = 3 ([0.23, 0.97],
    t) and 9 from n = 4 to 8 ([0.55, 1], Clopper-Pearson's lower bound). The old rule (Wilson's
    intervals: [0, 0.28], [0.11, 0.60], [0.31, 0.83], [0.60, 0.98]) was narrower than measured
    coverage allows (docs/intervals.md)."""
    ones = {1: 0, 2: 3, 3: 6, 4: 9, 5: 9, 6: 9, 7: 9, 8: 9}
    summary = curves.summarise(synthetic({n: [1.0] * k + [0.0] * (10 - k) for n, k in ones.items()}))
    expect = {k: hull([1.0] * k + [0.0] * (10 - k), 0.0, 1.0) for k in (0, 3, 6, 9)}
    assert expect[0] == pytest.approx((0.0, 0.3085), abs=1e-4) and expect[3][1] == pytest.approx(0.6525, abs=1e-4)
    assert expect[9] == pytest.approx((0.5550, 1.0), abs=1e-4)
    got = summary[summary.metric == "precision"].set_index("n")
    for n, k in ones.items():
        assert (got.loc[n, "ci_low"], got.loc[n, "ci_high"]) == pytest.approx(expect[k])
    # plateau: the mean over n = 5..8 (k = 4), 0.9; band 0.9 +- 0.25 = [0.65, 1.15]
    st = curves.stable_from(summary, "precision", 0.25).iloc[0]
    assert st["plateau"] == pytest.approx(0.9)
    assert st["n"] == 4  # 0.6 at n = 3 lies outside the band
    assert st["ci_low"] == 2  # n = 2's interval reaches 0.6525 >= 0.65; n = 1's stops at 0.31
    assert st["ci_high"] == math.inf  # 0.555 < 0.65: ten datasets cannot show the curve inside the band
    # a wider band [0.55, 1.25]: n = 3's mean is inside; n = 2's interval meets it; from n = 4 every
    # interval lies inside it
    st = curves.stable_from(summary, "precision", 0.35).iloc[0]
    assert (st["ci_low"], st["n"], st["ci_high"]) == (2, 3, 4)
    # a noisy last point (6 of 10 at n = 8): anchored on the final mean 0.6, a band of 0.25 would
    # leave only n = 8; the plateau (0.9 * 3 + 0.6) / 4 = 0.825 keeps n = 4..8 and n = 3 inside it
    noisy = curves.summarise(synthetic({n: [1.0] * k + [0.0] * (10 - k) for n, k in {**ones, 8: 6}.items()}))
    st = curves.stable_from(noisy, "precision", 0.25).iloc[0]
    assert st["plateau"] == pytest.approx(0.825) and st["n"] == 3
