"""runs export (CSV, parquet, JSON read back against runs.load) and the report's diff plot."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from support import run_cli

from causalbench_sar import export, orientation, runs, sweep, universes
from causalbench_sar.errors import InputError
from causalbench_sar.report import diff

pytestmark = [pytest.mark.filterwarnings("ignore::causalbench_sar.sweep.RepeatedRestartWarning")]

UNIVERSE = "paper-3var-two-parents"


@pytest.fixture(scope="module")
def curve_run(tmp_path_factory):
    """A small curve run: pc (a CPDAG learner) fails at n = 1 (NaN metrics, an error), random and
    empty succeed everywhere."""
    where = tmp_path_factory.mktemp("export") / "curve"
    spec = sweep.SweepSpec(universes=[(UNIVERSE, {})], learners=[("pc", {}), ("random", {}), ("empty", {})],
                           samples=[1, 40], datasets=2, seed=5)
    sweep.run(spec, where, backend="serial", progress=False)
    return where


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    return df.sort_values("cell").reset_index(drop=True)


@pytest.mark.parametrize("fmt", sorted(export.FORMATS))
def test_an_export_reads_back_as_runs_load(curve_run, tmp_path, fmt):
    path, written = export.write(curve_run, tmp_path / f"rows.{fmt}", fmt=fmt, graphs=True)
    back = _comparable(export.read(path)).drop(columns="nodes")
    loaded = _comparable(runs.load(curve_run))
    loaded["edges"] = loaded["edges"].fillna("")  # a failed fit's graph: "" in the export
    assert len(written) == len(loaded) == len(back)
    assert list(back.columns[:2]) == ["store", "store_kind"] and set(back["store_kind"]) == {"curve"}
    assert list(back.columns[2:]) == list(loaded.columns)
    assert list(export.read(export.write(curve_run, tmp_path / f"plain.{fmt}", fmt=fmt)[0]).columns[2:]) == [
        c for c in loaded.columns if c != "edges"]  # the graphs only with --graphs
    failed = loaded["error"] != ""
    assert failed.any() and loaded.loc[failed, "shd"].isna().all()  # the NaNs to preserve are there
    pd.testing.assert_frame_equal(back.drop(columns=["store", "store_kind"]), loaded, check_dtype=False)
    for column in loaded.columns:  # the types that matter: numbers stay numbers, seeds exact integers
        assert back[column].dtype.kind == loaded[column].dtype.kind or (
            pd.api.types.is_string_dtype(back[column]) and pd.api.types.is_string_dtype(loaded[column])), column
    assert back["seed"].dtype == np.int64 and back["seed"].tolist() == loaded["seed"].tolist()
    assert back["converged"].dtype == "boolean" and back["converged"].isna().tolist() == failed.tolist()
    assert back["error"].tolist() == loaded["error"].tolist()  # "" for a fit that succeeded, not NaN


def test_orientation_scores_are_in_the_export_of_a_curve_run(curve_run, tmp_path):
    back = export.read(export.write(curve_run, tmp_path / "rows.csv")[0])
    for column in ("arrowhead_precision", "arrowhead_recall", "vstructure_precision", "vstructure_recall"):
        assert column in back.columns
    ok = back["error"] == ""
    assert back.loc[ok, list(orientation.ORIENTATION)].notna().all().all()
    assert back.loc[~ok, list(orientation.ORIENTATION)].isna().all().all()


def test_graphs_read_back_as_each_fits_adjacency(curve_run, tmp_path):
    back = export.read(export.write(curve_run, tmp_path / "g.json", fmt="json", graphs=True)[0])
    loaded = runs.load(curve_run).set_index("cell")
    names = universes.get(UNIVERSE).observed
    assert (back["nodes"] == json.dumps(names)).all()
    for row in back.itertuples():
        matrix = export.adjacency(row.edges, row.nodes)
        assert list(matrix.index) == names == list(matrix.columns)
        if row.error:
            assert row.edges == "" and matrix.to_numpy().sum() == 0
        else:
            stored = {tuple(e) for e in json.loads(loaded.loc[row.cell, "edges"])}
            assert {(a, b) for a in names for b in names if matrix.loc[a, b]} == stored
    assert (back["learner"] == "pc").any()


def test_every_store_below_a_folder_and_other_kinds(curve_run, tmp_path):
    root = tmp_path / "many"
    store = runs.RunStore(root / "rl-run", "rl", {"seed": 0})
    store.write([{"cell": "a", "universe": "u", "universe_params": "{}", "learner": "ppo", "learner_params": "{}",
                  "n": 0, "replicate": 0, "restart": 0, "error": "", "timesteps": 100, "reward": 1.5}])
    store.finish()
    sweep.run(sweep.SweepSpec(universes=[(UNIVERSE, {})], learners=[("empty", {})], samples=[5], datasets=1),
              root / "curves", backend="serial", progress=False)
    df = export.table(root)
    assert df.groupby("store")["store_kind"].first().to_dict() == {"curves": "curve", "rl-run": "rl"}
    assert df.loc[df["store"] == "rl-run", "reward"].tolist() == [1.5]
    assert df.loc[df["store"] == "curves", "arrowhead_precision"].notna().all()
    with pytest.raises(InputError, match=r"^--graphs: .* holds no sweep"):
        export.table(root / "rl-run", graphs=True)


@pytest.mark.parametrize("args, needle", [
    (["runs", "export", "{tmp}"], "not a run directory (no results.sqlite"),
    (["runs", "export", "{run}", "--format", "xml"], "--format xml: expected one of csv, parquet, json"),
    (["runs", "export", "{run}", "--out", "{tmp}/no/such/folder/x.csv"], "cannot write"),
])
def test_bad_export_input_is_one_line_exit_2(curve_run, tmp_path, args, needle):
    res = run_cli(*[a.format(tmp=tmp_path, run=curve_run) for a in args])
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and needle in lines[0], res.stderr
    assert not list(tmp_path.rglob("*.csv"))


def test_graph_diff_by_hand():
    # truth: a->b, b->c, a->d, c->e; learned: b->a (reversed), b-c (undirected), c->e (correct),
    # d->e (extra), a-e undirected with no true edge (one extra), a->d not joined (missing)
    a, b, c, d, e = range(5)
    truth = np.zeros((5, 5), int)
    for i, j in [(a, b), (b, c), (a, d), (c, e)]:
        truth[i, j] = 1
    learned = np.zeros((5, 5), int)
    for i, j in [(b, a), (b, c), (c, b), (c, e), (d, e), (a, e), (e, a)]:
        learned[i, j] = 1
    assert diff.graph_diff(truth, learned) == {"correct": {(c, e)}, "reversed": {(b, a)}, "undirected": {(b, c)},
                                               "extra": {(d, e), (a, e)}, "missing": {(a, d)}}
    names = list("abcde")
    fig = diff.diff_figure(truth, learned, names, "by hand")
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert [t.split(": ")[-1] for t in legend] == ["1", "1", "2", "1", "1"]
    assert [t.split(" (")[0] for t in legend] == list(diff.KINDS)


def test_diff_cells_parse_from_the_right():
    assert diff.parse_cells(["u:/x/my.py:Cls:30:2", "u:l:5,v:l:7:1"]) == [
        diff.Cell("u", "/x/my.py:Cls", 30, 2), diff.Cell("u", "l", 5, 0), diff.Cell("v", "l", 7, 1)]
    with pytest.raises(InputError, match=r"^--diff u:l: expected UNIVERSE:LEARNER:N\[:REPLICATE\]"):
        diff.parse_cells(["u:l"])


def test_default_cell_is_the_lowest_mean_shd_at_the_largest_n():
    rows = pd.DataFrame([(L, n, r, shd) for L, n, shds in [("x", 50, [1, 1]), ("y", 50, [0, 3]), ("z", 50, [0, 1]),
                                                            ("z", 10, [0, 0]), ("empty", 50, [0, 0])]
                         for r, shd in enumerate(shds)], columns=["learner", "n", "replicate", "shd"])
    rows = rows.assign(universe="u", universe_params="{}", learner_params="{}", restart=0, error="")
    assert diff.default_cells(rows) == [diff.Cell("u", "z", 50, 0)]


def test_report_draws_the_chosen_diff_and_refuses_a_cell_not_in_the_run(curve_run, tmp_path):
    from causalbench_sar import report

    with pytest.raises(InputError, match=rf"^--diff {UNIVERSE}:pc:41:0: no such cell in .* \(it has n \[1, 40\]"):
        report.write_report(curve_run, tmp_path / "bad", diff=[f"{UNIVERSE}:pc:41"])
    assert not (tmp_path / "bad").exists()
    index = report.write_report(curve_run, tmp_path / "rep", diff=[f"{UNIVERSE}:pc:40:1,{UNIVERSE}:pc:1"])
    assert [p.name for p in sorted((tmp_path / "rep").glob("diff-*.png"))] == [f"diff-1-{UNIVERSE}-pc-40-1.png"]
    html = index.read_text()
    assert f"{UNIVERSE}:pc:1:0: no diff plot, the fit failed" in html
    res = run_cli("report", str(curve_run), "--out", str(tmp_path / "cli"), "--diff", f"{UNIVERSE}:nope:40")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "no such cell" in res.stderr


def test_a_universe_without_a_truth_exports_nan_orientation_and_gets_no_diff_plot(tmp_path):
    from causalbench_sar import report

    rng = np.random.default_rng(3)
    pd.DataFrame(rng.normal(size=(30, 3)), columns=["a", "b", "c"]).to_csv(tmp_path / "data.csv", index=False)
    (tmp_path / "u.toml").write_text('name = "mine"\ndescription = "no truth"\nfamily = "dataset"\n[params]\n'
                                     'data = "data.csv"\n')
    spec = sweep.SweepSpec(universes=[(str(tmp_path / "u.toml"), {})], learners=[("random", {})], samples=[20],
                           datasets=2)
    sweep.run(spec, tmp_path / "run", backend="serial", progress=False)
    df = export.table(tmp_path / "run", graphs=True)
    assert df[list(orientation.ORIENTATION)].isna().all().all() and (df["edges"] != "").all()
    universe = df["universe"].iloc[0]
    text = report.write_report(tmp_path / "run", tmp_path / "rep", diff=[f"{universe}:random:20"]).read_text()
    assert f"{universe}:random:20:0: no diff plot, the universe has no truth" in text
    text = report.write_report(tmp_path / "run", tmp_path / "rep2").read_text()
    assert f"{universe}: no diff plot, no fit in it has a score against a truth" in text
    assert not list((tmp_path / "rep").glob("diff-*.png")) + list((tmp_path / "rep2").glob("diff-*.png"))
