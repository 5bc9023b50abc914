"""Dataset universes (issue 18, item 2): a user's data with its truth in any format, matched by
column name, subsampled without replacement, and every bad file a one-line error with no run
directory left behind."""
from __future__ import annotations

import gzip
import io
import json
from pathlib import Path

import networkx as nx
import numpy as np
import pandas as pd
import pytest

from causalbench_sar import data, graphfiles, runs, universes
from causalbench_sar.errors import InputError
from support import run_cli

NAMES = ["a", "b", "c", "d", "e"]
EDGES = [("a", "b"), ("b", "c"), ("a", "c"), ("d", "e"), ("c", "e")]


def chain_data(n: int = 200, seed: int = 0) -> pd.DataFrame:
    """Linear-Gaussian data on EDGES, its columns in an order unlike the truth files'."""
    r = np.random.default_rng(seed)
    a, d = r.normal(size=n), r.normal(size=n)
    b = 1.5 * a + r.normal(size=n)
    c = b - a + r.normal(size=n)
    e = d + 0.8 * c + r.normal(size=n)
    return pd.DataFrame({"e": e, "c": c, "a": a, "d": d, "b": b})


def bif_text(nodes: list[str], edges: list[tuple[str, str]]) -> str:
    """A BIF network of binary nodes on ``edges`` (uniform tables)."""
    out = ["network unknown {\n}\n"]
    out += [f"variable {v} {{\n  type discrete [ 2 ] {{ no, yes }};\n}}\n" for v in nodes]
    for v in nodes:
        parents = [a for a, b in edges if b == v]
        if not parents:
            out.append(f"probability ( {v} ) {{\n  table 0.5, 0.5;\n}}\n")
            continue
        rows = "".join(f"  ({', '.join(states)}) 0.5, 0.5;\n"
                       for states in np.array(np.meshgrid(*[["no", "yes"]] * len(parents))).T.reshape(-1, len(parents)))
        out.append(f"probability ( {v} | {', '.join(parents)} ) {{\n{rows}}}\n")
    return "".join(out)


def write_truth(folder: Path, fmt: str, nodes: list[str] = NAMES, edges: list[tuple[str, str]] = EDGES) -> Path:
    """The graph (nodes, edges) written as a truth file of format ``fmt``, nodes in reverse order."""
    nodes = list(reversed(nodes))
    g = nx.DiGraph()
    g.add_nodes_from(nodes)
    g.add_edges_from(edges)
    if fmt == "adjacency":
        path = folder / "truth-adj.csv"
        pd.DataFrame(nx.to_numpy_array(g, nodelist=nodes, dtype=int), columns=nodes).to_csv(path, index=False)
    elif fmt == "adjacency-rownames":  # rows named, and in another order than the header
        path = folder / "truth-adj-rows.csv"
        m = pd.DataFrame(nx.to_numpy_array(g, nodelist=nodes, dtype=int), columns=nodes, index=nodes)
        m.loc[sorted(nodes)].rename_axis("cause").reset_index().to_csv(path, index=False)
    elif fmt == "edges":
        path = folder / "truth-edges.csv"
        pd.DataFrame(edges[::-1], columns=["from", "to"]).assign(weight=1.0).to_csv(path, index=False)
    elif fmt == "gml":
        path = folder / "truth.gml"
        nx.write_gml(g, path)
    elif fmt == "dot":
        path = folder / "truth.dot"
        path.write_text("digraph truth {\n" + "".join(f'  "{v}";\n' for v in nodes)
                        + "".join(f'  "{a}" -> "{b}";\n' for a, b in edges) + "}\n")
    elif fmt == "bif":
        path = folder / "truth.bif"
        path.write_text(bif_text(nodes, edges))
    elif fmt == "bif.gz":
        path = folder / "truth.bif.gz"
        path.write_bytes(gzip.compress(bif_text(nodes, edges).encode()))
    return path


def universe_file(folder: Path, data_file: str = "data.csv", truth: str | None = None, name: str = "my-data",
                  extra: str = "") -> Path:
    """A dataset universe file in ``folder`` naming its files relative to itself."""
    lines = [f'name = "{name}"', 'description = "test data"', 'family = "dataset"', "[params]",
             f"data = {json.dumps(data_file)}"]
    if truth is not None:
        lines.append(f"truth = {json.dumps(truth)}")
    path = folder / "universe.toml"
    path.write_text("\n".join(lines) + "\n" + extra)
    return path


@pytest.fixture
def folder(tmp_path):
    chain_data().to_csv(tmp_path / "data.csv", index=False)
    return tmp_path


FORMATS = ["adjacency", "adjacency-rownames", "edges", "gml", "dot", "bif", "bif.gz"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_each_truth_format_round_trips_to_the_same_adjacency(folder, fmt):
    truth = write_truth(folder, fmt)
    u = universes.get(str(universe_file(folder, truth=truth.name)))
    columns = list(chain_data().columns)
    assert u.observed == columns  # the data's order, whatever the truth's
    expected = np.zeros((5, 5), dtype=np.int8)
    for a, b in EDGES:
        expected[columns.index(a), columns.index(b)] = 1
    np.testing.assert_array_equal(u.true_adjacency(), expected)


def test_the_format_is_taken_from_the_extension_unless_declared(folder):
    src = write_truth(folder, "gml")
    renamed = folder / "truth.graph"
    renamed.write_text(src.read_text())
    with pytest.raises(InputError, match="cannot tell the truth format from the extension"):
        universes.get(str(universe_file(folder, truth="truth.graph")))
    u = universes.get(str(universe_file(folder, truth="truth.graph", extra='truth_format = "gml"\n')))
    assert int(u.true_adjacency().sum()) == len(EDGES)
    assert graphfiles.format_of(write_truth(folder, "edges")) == "edges"
    assert graphfiles.format_of(write_truth(folder, "adjacency")) == "adjacency"


def test_an_edge_list_leaves_unnamed_columns_isolated(folder):
    (folder / "few.csv").write_text("from,to\na,b\n")
    u = universes.get(str(universe_file(folder, truth="few.csv")))
    assert u.true_graph().number_of_edges() == 1 and set(u.true_graph().nodes) == set(NAMES)


def test_paths_are_read_from_the_universe_file_s_folder_and_kept_as_written(folder, monkeypatch, tmp_path_factory):
    write_truth(folder, "edges")
    path = universe_file(folder, truth="truth-edges.csv")
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    u = universes.get(str(path))
    assert u.params["data"] == "data.csv" and u.params["truth"] == "truth-edges.csv"
    assert int(u.true_adjacency().sum()) == len(EDGES)


def test_no_truth_is_allowed_and_scores_are_refused(folder):
    u = universes.get(str(universe_file(folder)))
    assert not u.has_truth and u.observed == list(chain_data().columns)
    with pytest.raises(InputError, match="has no truth"):
        u.true_adjacency()
    assert universes.validate_file(universe_file(folder)).has_truth is False


def test_declared_levels_code_discrete_columns(tmp_path):
    pd.DataFrame({"smoker": ["no", "yes", "yes", "no"], "stage": [0, 2, 1, 2], "x": [0.1, 0.2, 0.3, 0.4]}).to_csv(
        tmp_path / "data.csv", index=False)
    extra = 'levels = { smoker = ["no", "yes"], stage = 3 }\n'
    u = universes.get(str(universe_file(tmp_path, extra=extra)))
    assert u.kinds == {"smoker": "binary", "stage": "categorical", "x": "continuous"}
    assert u.levels == {"smoker": 2, "stage": 3, "x": None}
    rows = u.sample(4, 0).sort_values("x")
    assert rows["smoker"].tolist() == [0, 1, 1, 0] and rows["stage"].tolist() == [0, 2, 1, 2]
    assert rows["smoker"].dtype == np.int64 and rows["x"].dtype == np.float64


def test_subsamples_are_distinct_rows_seeded_per_cell(folder):
    u = universes.get(str(universe_file(folder)))
    table = chain_data()
    rows = u.sample(150, data.cell_seed(0, "data", "my-data", "{}", 150, 0))
    assert len(rows.drop_duplicates()) == 150
    assert rows.merge(table, how="inner").shape[0] == 150  # every drawn row is a row of the file
    again = u.sample(150, data.cell_seed(0, "data", "my-data", "{}", 150, 0))
    other = u.sample(150, data.cell_seed(0, "data", "my-data", "{}", 150, 1))
    pd.testing.assert_frame_equal(rows, again)
    assert not rows.equals(other)
    with pytest.raises(InputError, match=r"--samples 201: asked for 201 rows, the data has 200"):
        u.check_samples(201, "--samples")


def test_a_sweep_on_a_dataset_does_not_depend_on_workers(folder, tmp_path):
    from causalbench_sar import sweep

    write_truth(folder, "edges")
    spec = sweep.SweepSpec(universes=[(str(universe_file(folder, truth="truth-edges.csv")), {})],
                           learners=[("ges", {}), ("sortnregress", {})], samples=[30, 80], datasets=3)
    one = sweep.run(spec, tmp_path / "one", backend="serial", progress=False)
    two = sweep.run(spec, tmp_path / "two", backend="local", jobs=2, progress=False)
    cols = ["cell", "seed", "shd", "precision", "recall"]
    pd.testing.assert_frame_equal(one[cols].sort_values("cell").reset_index(drop=True),
                                  two[cols].sort_values("cell").reset_index(drop=True))
    assert one["error"].fillna("").eq("").all() and one["shd"].notna().all()


# -- through the CLI ------------------------------------------------------------------------------

def one_line_error(res) -> str:
    """The one stderr line of a failed command (exit 2, no traceback)."""
    assert res.returncode == 2, (res.returncode, res.stdout[-2000:], res.stderr[-2000:])
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("causalbench: error: "), res.stderr
    return lines[0]


@pytest.mark.parametrize("fmt", ["adjacency", "edges", "gml", "dot", "bif"])
def test_curve_and_metrics_run_on_a_dataset_in_each_truth_format(folder, fmt):
    truth = write_truth(folder, fmt)
    spec = str(universe_file(folder, truth=truth.name))
    run_dir = folder / "run"
    res = run_cli("curve", "-u", spec, "-l", "sortnregress", "--samples", "50,200", "--datasets", "2",
                  "--run-dir", str(run_dir), "--backend", "serial", "--no-report")
    assert res.returncode == 0, res.stderr
    rows = runs.load(run_dir)
    assert len(rows) == 4 and rows["shd"].notna().all()
    # the truth itself, its columns in another order than the data's, scores perfectly
    pred = write_truth(folder, "adjacency")
    res = run_cli("metrics", "--truth", spec, "--pred", str(pred), "--json")
    assert res.returncode == 0, res.stderr
    scores = json.loads(res.stdout)
    assert scores["shd"] == 0 and scores["f1"] == 1



def test_parquet_data_reads_as_the_same_csv_and_runs_a_curve(folder):
    """The same table as CSV and as parquet: the same universe (values, kinds, truth), and a curve
    on the parquet file scores every fit. (The streams are keyed by the files' bytes, which
    differ, so the two files' subsamples are not the same draws.)"""
    chain_data().to_parquet(folder / "data.parquet", index=False)
    truth = write_truth(folder, "edges").name
    csv_u, parquet_u = (universes.get(str(universe_file(folder, data_file=f, truth=truth)))
                        for f in ("data.csv", "data.parquet"))
    pd.testing.assert_frame_equal(csv_u.table, parquet_u.table)
    assert csv_u.kinds == parquet_u.kinds and (csv_u.true_adjacency() == parquet_u.true_adjacency()).all()
    run_dir = folder / "run"
    res = run_cli("curve", "-u", str(universe_file(folder, data_file="data.parquet", truth=truth)), "-l",
                  "sortnregress", "--samples", "30,120", "--datasets", "2", "--run-dir", str(run_dir),
                  "--backend", "serial", "--no-report")
    assert res.returncode == 0, res.stderr
    rows = runs.load(run_dir)
    assert len(rows) == 4 and rows["shd"].notna().all()

def test_a_shuffled_truth_gives_the_same_scores(folder, tmp_path):
    """benchpress#92: the truth's column order must not matter."""
    straight = folder / "straight.csv"
    g = nx.DiGraph(EDGES)
    pd.DataFrame(nx.to_numpy_array(g, nodelist=list(chain_data().columns), dtype=int),
                 columns=list(chain_data().columns)).to_csv(straight, index=False)
    shuffled = write_truth(folder, "adjacency")  # reversed order
    pred = folder / "pred.csv"
    pd.DataFrame(np.triu(np.ones((5, 5)), 1), columns=NAMES).to_csv(pred, index=False)
    out = []
    for truth in (straight, shuffled):
        res = run_cli("metrics", "--truth", str(universe_file(folder, truth=truth.name)), "--pred", str(pred), "--json")
        assert res.returncode == 0, res.stderr
        out.append(json.loads(res.stdout))
    assert out[0] == out[1] and out[0]["shd"] > 0



def test_fit_scores_against_a_dataset_universe_as_metrics_does(folder):
    """fit --truth: the data's columns (e, c, a, d, b) matched to the truth's by name, the same
    scores as metrics on the matrix fit writes; a column the truth lacks is one line, before the fit."""
    spec = str(universe_file(folder, truth=write_truth(folder, "gml").name))
    pred = folder / "W.csv"
    res = run_cli("fit", str(folder / "data.csv"), "-l", "sortnregress", "--truth", spec, "--out", str(pred), "--json")
    assert res.returncode == 0, res.stderr
    fitted = json.loads(res.stdout)["scores"]
    res = run_cli("metrics", "--truth", spec, "--pred", str(pred), "--json")
    assert res.returncode == 0, res.stderr
    scored = json.loads(res.stdout)
    for key in ("shd", "shd_cdt", "precision", "recall", "f1", "sid"):
        assert fitted[key] == scored[key], key
    chain_data().drop(columns="b").to_csv(folder / "four.csv", index=False)
    line = one_line_error(run_cli("fit", str(folder / "four.csv"), "-l", "sortnregress", "--truth", spec))
    assert line.endswith(f"--truth {spec} names 'b', not a column of {folder / 'four.csv'}"), line
    line = one_line_error(run_cli("fit", str(folder / "data.csv"), "-l", "sortnregress", "--truth",
                                  str(universe_file(folder))))
    assert "its data has no truth" in line, line


def test_generate_draws_distinct_rows_of_the_file_and_refuses_more(folder):
    spec = str(universe_file(folder))
    res = run_cli("generate", spec, "--samples", "120", "--seed", "3")
    assert res.returncode == 0, res.stderr
    drawn = pd.read_csv(io.StringIO(res.stdout))
    assert list(drawn.columns) == list(chain_data().columns) and len(drawn.drop_duplicates()) == 120
    assert drawn.merge(chain_data(), how="inner").shape[0] == 120
    line = one_line_error(run_cli("generate", spec, "--samples", "201"))
    assert line.endswith("--samples 201: asked for 201 rows, the data has 200"), line



def test_the_same_data_draws_the_same_rows_and_fits_wherever_it_lies(folder, tmp_path_factory):
    """The streams are keyed by the universe's name and its files' contents (docs/data.md): the
    same universe and data copied to another folder, its data file renamed, or the command run
    from elsewhere, give the same rows and the same fits; an edited data file gives other rows."""
    import shutil

    write_truth(folder, "edges")
    moved, renamed, edited = (shutil.copytree(folder, tmp_path_factory.mktemp(k) / "copy")
                              for k in ("moved", "renamed", "edited"))
    (renamed / "data.csv").rename(renamed / "rows.csv")
    changed = chain_data()
    changed.loc[0, "a"] += 1.0
    changed.to_csv(edited / "data.csv", index=False)
    places = {"first": (folder, "data.csv"), "moved": (moved, "data.csv"), "renamed": (renamed, "rows.csv"),
              "edited": (edited, "data.csv")}
    specs = {k: str(universe_file(where, data_file=f, truth="truth-edges.csv")) for k, (where, f) in places.items()}
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    drawn = {k: run_cli("generate", spec, "--samples", "50", cwd=elsewhere).stdout for k, spec in specs.items()}
    assert drawn["first"].startswith("e,c,a,d,b\n") and len(drawn["first"].splitlines()) == 51
    assert drawn["moved"] == drawn["first"] and drawn["renamed"] == drawn["first"]
    assert drawn["edited"] != drawn["first"]
    fits = {}
    for k in ("first", "renamed", "edited"):
        res = run_cli("curve", "-u", specs[k], "-l", "sortnregress", "--samples", "30,120", "--datasets", "2",
                      "--run-dir", str(elsewhere / k), "--backend", "serial", "--no-report", cwd=elsewhere)
        assert res.returncode == 0, res.stderr
        fits[k] = runs.load(elsewhere / k).sort_values(["n", "replicate"])[["seed", "shd", "precision", "recall"]]
    pd.testing.assert_frame_equal(fits["first"].reset_index(drop=True), fits["renamed"].reset_index(drop=True))
    assert not fits["edited"]["seed"].reset_index(drop=True).equals(fits["first"]["seed"].reset_index(drop=True))


def test_scale_refuses_a_dataset_universe_in_one_line(folder):
    spec = str(universe_file(folder, truth=write_truth(folder, "edges").name))
    line = one_line_error(run_cli("scale", "-u", spec, "--param", "nodes=2:3", "-l", "sortnregress",
                                  "--max-samples", "20", "--run-dir", str(folder / "run")))
    assert "a table of 200 real rows has no parameter for scale to vary" in line and f"run curve -u {spec}" in line
    assert not (folder / "run").exists()

def bad_case(folder: Path, case: str) -> tuple[str, str]:
    """Set up one bad input in ``folder``; the universe spec and the text its error must hold."""
    d = str(folder / "data.csv")
    if case == "missing data":
        return str(universe_file(folder, data_file="nope.csv")), f"{folder / 'nope.csv'}: no such file"
    if case == "unreadable data":
        (folder / "junk.parquet").write_bytes(b"\x00\x01 not parquet at all")
        return str(universe_file(folder, data_file="junk.parquet")), f"{folder / 'junk.parquet'}: cannot read"
    if case == "missing truth":
        return str(universe_file(folder, truth="nope.gml")), f"{folder / 'nope.gml'}: no such file"
    if case == "truth node not in data":
        write_truth(folder, "gml", NAMES + ["zeta"])
        return (str(universe_file(folder, truth="truth.gml")),
                f"truth and data do not match by name: {folder / 'truth.gml'} names 'zeta', not a column of {d}")
    if case == "data column not in truth":
        write_truth(folder, "adjacency", NAMES[:4], [e for e in EDGES if "e" not in e])
        return (str(universe_file(folder, truth="truth-adj.csv")),
                f"{d} has column 'e', not a node of {folder / 'truth-adj.csv'}")
    if case == "duplicate columns":
        (folder / "dup.csv").write_text("a,b,a\n1,2,3\n4,5,6\n")
        return str(universe_file(folder, data_file="dup.csv")), "column 'a' appears more than once"
    if case == "non-numeric":
        chain_data().assign(b=["x"] + [1.0] * 199).to_csv(folder / "text.csv", index=False)
        return (str(universe_file(folder, data_file="text.csv")),
                f"{folder / 'text.csv'}: column 'b' holds 'x' in row 1, not a number")
    if case == "nan":
        chain_data().assign(c=[1.0] * 9 + [np.nan] + [1.0] * 190).to_csv(folder / "nan.csv", index=False)
        return (str(universe_file(folder, data_file="nan.csv")),
                f"{folder / 'nan.csv'}: column 'c' has a missing value in row 10")
    if case == "inf":
        chain_data().assign(a=[1.0] * 4 + [np.inf] + [1.0] * 195).to_csv(folder / "inf.csv", index=False)
        return (str(universe_file(folder, data_file="inf.csv")),
                f"{folder / 'inf.csv'}: column 'a' holds inf in row 5; expected finite numbers")
    if case == "cyclic truth":
        write_truth(folder, "edges", NAMES, EDGES + [("e", "a")])
        return str(universe_file(folder, truth="truth-edges.csv")), "the truth has a cycle"
    if case == "edge list with an unknown node":
        (folder / "edges.csv").write_text("from,to\na,b\nb,omega\n")
        return (str(universe_file(folder, truth="edges.csv")),
                f"{folder / 'edges.csv'} names 'omega', not a column of {d}")
    if case == "truth that does not parse":
        (folder / "bad.gml").write_text("graph [ node [ id 0 label ")
        return str(universe_file(folder, truth="bad.gml")), f"{folder / 'bad.gml'}: does not parse as GML"
    if case == "dot that does not parse":
        (folder / "bad.dot").write_text("digraph { a -> ; }}}")
        return str(universe_file(folder, truth="bad.dot")), f"{folder / 'bad.dot'}: does not parse as DOT"
    if case == "bif that does not parse":
        (folder / "bad.bif").write_text("this is not a network\n")
        return str(universe_file(folder, truth="bad.bif")), f"{folder / 'bad.bif'}: not a BIF file"
    if case == "undirected truth":
        (folder / "und.dot").write_text("graph { a -- b; }\n")
        return str(universe_file(folder, truth="und.dot")), "the DOT graph is undirected"
    if case == "bad level":
        extra = "levels = { a = 2 }\n"
        return str(universe_file(folder, extra=extra)), f"{d}: column 'a' holds"
    raise AssertionError(case)


BAD = ["missing data", "unreadable data", "missing truth", "truth node not in data", "data column not in truth",
       "duplicate columns", "non-numeric", "nan", "inf", "cyclic truth", "edge list with an unknown node",
       "truth that does not parse", "dot that does not parse", "bif that does not parse", "undirected truth",
       "bad level"]


@pytest.mark.parametrize("case", BAD)
def test_bad_data_is_one_line_and_leaves_no_run(folder, case):
    spec, needle = bad_case(folder, case)
    run_dir = folder / "run"
    line = one_line_error(run_cli("curve", "-u", spec, "-l", "sortnregress", "--samples", "20", "--datasets", "2",
                                  "--run-dir", str(run_dir)))
    assert needle in line, line
    assert not run_dir.exists()


def test_a_sample_size_above_the_rows_is_refused_before_anything_runs(folder):
    run_dir = folder / "run"
    line = one_line_error(run_cli("curve", "-u", str(universe_file(folder)), "-l", "sortnregress",
                                  "--samples", "50,500", "--run-dir", str(run_dir)))
    assert line.endswith("--samples 500: asked for 500 rows, the data has 200")
    assert not run_dir.exists()


def test_write_universe_names_files_relative_to_itself_and_validates(folder):
    from causalbench_sar import datasets

    pd.DataFrame({"x": [0.5, 1.5, 2.5, 3.5], "g": ["hi", "lo", "lo", "hi"], "k": [0, 2, 1, 2]}).to_csv(
        folder / "mixed.csv", index=False)
    (folder / "t.csv").write_text("from,to\nk,x\ng,x\n")
    out = datasets.write_universe(folder / "sub" / "mine.toml", folder / "mixed.csv", folder / "t.csv",
                                  discrete=["g", "k"])
    text = out.read_text()
    assert 'data = "../mixed.csv"' in text and 'truth = "../t.csv"' in text
    assert 'levels = { "g" = ["hi", "lo"], "k" = 3 }' in text
    u = universes.get(str(out))
    assert u.name == str(out) and u.kinds == {"x": "continuous", "g": "binary", "k": "categorical"}
    assert int(u.true_adjacency().sum()) == 2
    with pytest.raises(InputError, match="exists; choose another name"):
        datasets.write_universe(out, folder / "mixed.csv")
    with pytest.raises(InputError, match="names 'omega', not a column"):
        (folder / "bad.csv").write_text("from,to\nk,omega\n")
        datasets.write_universe(folder / "bad.toml", folder / "mixed.csv", folder / "bad.csv", discrete=["g"])
    assert not (folder / "bad.toml").exists()  # a file that does not validate is not left behind


@pytest.mark.parametrize("command", [["rl", "--timesteps", "100"], ["tie", "--seeds", "1", "--samples", "8"]])
def test_rl_and_tie_refuse_a_dataset_universe_clearly(tmp_path, command):
    r = np.random.default_rng(1)
    t = r.integers(0, 2, 300)
    pd.DataFrame({"texture": t, "movability": t}).to_csv(tmp_path / "sar.csv", index=False)
    path = universe_file(tmp_path, data_file="sar.csv", extra="levels = { texture = 2, movability = 2 }\n")
    line = one_line_error(run_cli(*command, "-u", str(path), "--run-dir", str(tmp_path / "run")))
    assert "is a table of 300 real rows: the RL world needs a universe it can simulate" in line
    assert not (tmp_path / "run").exists()



def test_active_refuses_a_dataset_universe_in_one_line(tmp_path):
    """Active discovery pushes objects whose movability it draws from a mechanism: a table with a
    truth is refused in one line, before a run directory is made."""
    r = np.random.default_rng(1)
    t, s = r.integers(0, 2, 300), r.integers(0, 2, 300)
    pd.DataFrame({"texture": t, "shape": s, "movability": t & s}).to_csv(tmp_path / "sar.csv", index=False)
    (tmp_path / "truth.csv").write_text("from,to\ntexture,movability\nshape,movability\n")
    path = universe_file(tmp_path, data_file="sar.csv", truth="truth.csv",
                         extra="levels = { texture = 2, shape = 2, movability = 2 }\n")
    line = one_line_error(run_cli("active", "-u", str(path), "--datasets", "2", "--pushes", "10", "--pool", "6",
                                  "-s", "random", "--run-dir", str(tmp_path / "run")))
    assert "'movability' is not a binary variable with a mechanism" in line, line
    assert not (tmp_path / "run").exists()

# -- data without a truth ---------------------------------------------------------------------------

def test_a_no_truth_curve_stores_graphs_times_and_edge_frequencies(folder):
    from causalbench_sar import stability
    from causalbench_sar.report import visible_words

    spec = str(universe_file(folder))  # no truth
    run_dir = folder / "run"
    res = run_cli("curve", "-u", spec, "-l", "ges,sortnregress", "--samples", "40,200", "--datasets", "3",
                  "--run-dir", str(run_dir), "--backend", "serial")
    assert res.returncode == 0, res.stderr
    rows = runs.load(run_dir)
    assert len(rows) == 12 and rows["error"].eq("").all()
    assert not {"shd", "precision", "var_sortability"} & set(rows.columns)  # no scores without a truth
    assert rows["seconds"].notna().all() and rows["edges"].notna().all()
    at_all = rows[rows["n"] == 200]  # every replicate is the whole table: each learner finds one graph
    assert at_all.groupby("learner")["edges"].nunique().eq(1).all()
    points = stability.instability(rows)
    assert len(points) == 4 and points.loc[points["n"] == 200, "instability"].eq(0).all()
    freq = stability.edge_frequencies(rows)
    assert freq["frequency"].between(0, 1).all() and (freq["fits"] == 3).all()
    text = " ".join(visible_words((run_dir / "report" / "index.html").read_text()))
    assert "This run has no truth" in text[:200], text[:200]  # said on the first screen
    assert "Graphs without a truth" in text and "Key findings" not in text


@pytest.mark.parametrize("learner,needle", [
    ("random-true-density", "--learner random-true-density: its density comes from the true graph"),
    ("ges --sortnregress", "--sortnregress scores a baseline against the true graph"),
])
def test_a_no_truth_sweep_refuses_what_needs_a_truth(folder, learner, needle):
    name, *flags = learner.split()
    line = one_line_error(run_cli("curve", "-u", str(universe_file(folder)), "-l", name, *flags, "--samples", "40",
                                  "--run-dir", str(folder / "run")))
    assert needle in line
    assert not (folder / "run").exists()


def test_metrics_refuses_a_universe_without_a_truth(folder):
    pred = write_truth(folder, "adjacency")
    line = one_line_error(run_cli("metrics", "--truth", str(universe_file(folder)), "--pred", str(pred)))
    assert "has no truth" in line


# -- universes import -------------------------------------------------------------------------------

def test_universes_import_writes_and_validates(folder):
    truth = write_truth(folder, "dot")
    out = folder / "made" / "mine.toml"
    res = run_cli("universes", "import", str(folder / "data.csv"), "--truth", str(truth), "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert f"{out}: ok (mine, 5 variables, 200 rows, 5 true edges)" in res.stdout
    shown = run_cli("universes", "show", str(out), "--json")
    summary = json.loads(shown.stdout)
    assert summary["rows"] == 200 and sorted(map(tuple, summary["true_edges"])) == sorted(EDGES)
    again = one_line_error(run_cli("universes", "import", str(folder / "data.csv"), "--out", str(out)))
    assert "exists; choose another name" in again
    (folder / "cyc.csv").write_text("from,to\na,b\nb,a\n")
    bad = folder / "bad.toml"
    line = one_line_error(run_cli("universes", "import", str(folder / "data.csv"), "--truth",
                                  str(folder / "cyc.csv"), "--out", str(bad)))
    assert "the truth has a cycle" in line and not bad.exists()


# -- the documentation's example ----------------------------------------------------------------------

@pytest.mark.slow
def test_the_data_page_s_first_example_runs_as_pasted(tmp_path):
    """docs/data.md's first sh block, run by bash -e in an empty folder: the universe it imports
    validates, the curve stores its 45 fits, and fit --truth scores GES's class of the triangle."""
    import os
    import re
    import subprocess
    import sys

    from support import ROOT

    page = (ROOT / "docs" / "data.md").read_text(encoding="utf-8")
    body = re.search(r"^```sh\n(.*?)^```$", page, re.M | re.S).group(1)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", "COLUMNS": "200"}
    done = subprocess.run(["bash", "-ec", body], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "mine.toml: ok (mine, 3 variables, 2000 rows, 3 true edges)" in done.stdout
    rows = runs.load(tmp_path / "runs" / "mine")
    assert len(rows) == 45 and rows["error"].eq("").all() and rows["shd"].notna().all()
    assert (tmp_path / "runs" / "mine" / "report" / "index.html").exists()
    assert re.search(r"against mine\.toml: shd=0, ", done.stdout), done.stdout[-2000:]
