"""The command line as a user meets it: JSON listings, data files, and one-line errors."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from support import ROOT, run_cli


def test_universes_list_json_lists_every_universe():
    res = run_cli("universes", "list", "--json")
    assert res.returncode == 0, res.stderr
    names = {u["name"] for u in json.loads(res.stdout)}
    for name in ["paper-2var-connected", "paper-3var-two-parents", "paper-scaling", "sar-xor", "sar-or",
                 "sar-confounded", "sar-continuous", "sar-large", "er-linear", "sachs"]:
        assert name in names


def test_universes_show_json_gives_true_edges():
    res = run_cli("universes", "show", "paper-3var-two-parents", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["true_edges"] == [["texture", "movability"], ["shape", "movability"]]


def test_learners_list_declares_each_output_graph():
    res = run_cli("learners", "list", "--json")
    assert res.returncode == 0, res.stderr
    output = {r["name"]: r["output"] for r in json.loads(res.stdout)}
    assert output["pc"] == output["ges"] == output["hc"] == "CPDAG" and output["fci"] == "PAG"
    assert {output[name] for name in output if name not in ("pc", "ges", "hc", "fci")} == {"DAG"}


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_generate_writes_data_with_the_universe_dependence(tmp_path, suffix):
    out = tmp_path / f"d{suffix}"
    res = run_cli("generate", "paper-2var-connected", "--samples", "200", "--seed", "3", "--out", str(out))
    assert res.returncode == 0, res.stderr
    df = pd.read_csv(out) if suffix == ".csv" else pd.read_parquet(out)
    assert list(df.columns) == ["texture", "movability"] and len(df) == 200
    assert (df.texture == df.movability).all()


def test_generate_with_flip_and_do(tmp_path):
    out = tmp_path / "d.csv"
    res = run_cli("generate", "paper-3var-one-parent:flip=0.25", "-n", "4000", "--do", "shape=1", "--out", str(out))
    assert res.returncode == 0, res.stderr
    df = pd.read_csv(out)
    assert (df["shape"] == 1).all() and (df["_do"] == "shape=1").all()
    assert 0.70 < (df.texture == df.movability).mean() < 0.80


def test_generate_is_reproducible_by_seed():
    a = run_cli("generate", "sar-continuous", "-n", "5", "--seed", "7").stdout
    b = run_cli("generate", "sar-continuous", "-n", "5", "--seed", "7").stdout
    c = run_cli("generate", "sar-continuous", "-n", "5", "--seed", "8").stdout
    assert a == b != c


BAD_USAGE = [
    (["generate", "nope", "-n", "3"], "unknown universe 'nope'"),
    (["generate", "paper-2var-connected:bogus=1", "-n", "3"], "no parameter 'bogus'"),
    (["generate", "paper-2var-connected", "--samples", "x"], "--samples"),
    (["generate", "paper-2var-connected", "--samples", "0"], "--samples"),
    (["generate", "paper-2var-connected", "-n", "3", "--do", "texture=5"], "--do texture=5"),
    (["generate", "paper-2var-connected", "-n", "3", "--do", "texture"], "--do: expected key=value"),
    (["generate", "paper-2var-connected", "-n", "3", "--out", "x.xlsx"], "--out x.xlsx"),
    (["generate", "sachs", "-n", "100000"], "7466"),
    (["generate", "paper-2var-connected"], "Missing option '--samples'"),
    (["generate", "paper-2var-connected", "--nope", "1"], "No such option"),
    (["universes", "validate", "/no/such/file.toml"], "/no/such/file.toml: no such file"),
]


@pytest.mark.parametrize("args,needle", BAD_USAGE)
def test_bad_flags_give_one_line_and_exit_2(args, needle):
    res = run_cli(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert needle in lines[0] and "Traceback" not in res.stderr


def test_validate_bad_file_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\ndescription = "x"\n[[variables]]\nname = "a"\nkind = "binary"\n'
                    'mechanism = { kind = "copy", parents = ["ghost"] }\n')
    res = run_cli("universes", "validate", str(path))
    assert res.returncode == 2
    assert res.stderr.strip() == f"causalbench: error: {path}.variables[0].mechanism.parents: unknown variable 'ghost'"


def test_every_command_has_help():
    for args in (["--help"], ["universes", "--help"], ["universes", "list", "--help"], ["generate", "--help"]):
        res = run_cli(*args)
        assert res.returncode == 0 and "Usage" in res.stdout


def test_curve_and_scale_standardize_is_in_the_manifest_and_the_report_header(tmp_path):
    for flags, kind in (([], "raw (unstandardised) data"), (["--standardize"], "standardised")):
        run_dir = tmp_path / f"curve{len(flags)}"
        res = run_cli("curve", "-u", "paper-2var-connected", "-l", "empty", "--samples", "2", "--datasets", "1",
                      "--jobs", "1", "--run-dir", str(run_dir), "--no-report", *flags)
        assert res.returncode == 0, res.stderr
        assert json.loads((run_dir / "manifest.json").read_text())["spec"]["standardize"] is bool(flags)
        res = run_cli("report", str(run_dir), "--out", str(tmp_path / f"report{len(flags)}"))
        assert res.returncode == 0, res.stderr
        assert f"Data: {kind}" in (tmp_path / f"report{len(flags)}" / "index.html").read_text()
    run_dir = tmp_path / "scale"
    res = run_cli("scale", "--param", "nodes=2", "-l", "empty", "--max-samples", "2", "--datasets", "1",
                  "--jobs", "1", "--run-dir", str(run_dir), "--standardize")
    assert res.returncode == 0, res.stderr
    assert json.loads((run_dir / "manifest.json").read_text())["spec"]["standardize"] is True


# -- the store, the learner grammar and the terminal -----------------------------------------

def one_line_error(res, code: int = 2) -> str:
    """The single stderr line of a failed command (progress lines aside), with no traceback."""
    assert res.returncode == code, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    errors = [line for line in res.stderr.splitlines() if line.startswith("causalbench: ")]
    assert len(errors) == 1, res.stderr
    return errors[0]


def small_curve(run_dir, *extra: str, learner: str = "empty"):
    return run_cli("curve", "-u", "paper-2var-connected", "-l", learner, "--samples", "4", "--datasets", "2",
                   "--jobs", "1", "--run-dir", str(run_dir), *extra)


@pytest.mark.parametrize("learner,needle", [
    ("notears-linear:w_threshold=nan", "w_threshold must be a finite number, got nan"),
    ("notears-linear:standardize=maybe", "standardize: expected true or false (also yes/no, 1/0), got 'maybe'"),
    ("notears-linear:forbidden_edges=foo", "forbidden_edges: expected edges FROM->TO separated by ';'"),
])
def test_curve_checks_learner_parameters_before_any_cell(tmp_path, learner, needle):
    line = one_line_error(small_curve(tmp_path / "r", "--no-report", learner=learner))
    assert needle in line
    assert not (tmp_path / "r").exists()


def run_with(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    """``causalbench ARGS`` with extra environment variables (such as a narrow terminal)."""
    return subprocess.run([sys.executable, str(ROOT / "cli.py"), *args], capture_output=True, text=True,
                          env={**os.environ, "COLUMNS": "200", **env}, timeout=600)


def test_curve_checks_peer_availability_before_any_cell(tmp_path):
    res = run_with({"CAUSALBENCH_CAUSALNEX_PYTHON": str(tmp_path / "none")}, "curve", "-u", "paper-2var-connected",
                   "-l", "causalnex-lasso", "--samples", "2", "--datasets", "1", "--run-dir", str(tmp_path / "r"))
    assert "cannot import causalnex; run make causalnex-venv" in one_line_error(res)
    assert not (tmp_path / "r").exists()


def test_a_sweep_whose_every_fit_fails_exits_1_and_writes_no_report(tmp_path):
    res = run_cli("curve", "-u", "paper-2var-connected", "-l", "notears-linear", "--samples", "1", "--datasets",
                  "3", "--jobs", "1", "--run-dir", str(tmp_path / "fail"))
    line = one_line_error(res, code=1)
    assert line == f"causalbench: error: every one of the 3 fits in {tmp_path / 'fail'} failed; no report written"
    assert res.stdout.strip() == (f"3 fits stored in {tmp_path / 'fail'}, 3 failed (notears-linear at n = 1: "
                                  "InputError: X: 1 row(s); at least 2 are needed (3 fits))")
    assert not (tmp_path / "fail" / "report").exists()
    line = one_line_error(run_cli("report", str(tmp_path / "fail")))
    assert "every one of the 3 stored fits failed, so no report was written" in line


def test_a_sweep_says_how_many_fits_failed_why_and_at_which_n(tmp_path):
    res = run_cli("curve", "-u", "paper-2var-connected", "-l", "notears-linear,empty", "--samples", "1,3",
                  "--datasets", "2", "--jobs", "1", "--run-dir", str(tmp_path / "r"), "--no-report")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == (f"8 fits stored in {tmp_path / 'r'}, 2 failed (notears-linear at n = 1: "
                                  "InputError: X: 1 row(s); at least 2 are needed (2 fits))")
    assert res.stderr.splitlines()[-1].startswith(f"curve {tmp_path / 'r'}: 8/8 cells (100%), ")  # off a TTY


@pytest.mark.parametrize("damage", [b"", b"SQLite format 3\x00" + b"\x00" * 50, b"garbage " * 100])
def test_report_and_resume_on_a_corrupt_store_say_so_in_one_line(tmp_path, damage):
    from causalbench_sar import runs

    run_dir = tmp_path / "r"
    assert small_curve(run_dir, "--no-report").returncode == 0
    for suffix in ("-wal", "-shm"):
        (run_dir / f"{runs.RESULTS}{suffix}").unlink(missing_ok=True)
    (run_dir / runs.RESULTS).write_bytes(damage)
    line = one_line_error(run_cli("report", str(run_dir)))
    assert line.startswith(f"causalbench: error: {run_dir / runs.RESULTS} is ") and "nothing was read" in line
    line = one_line_error(small_curve(run_dir, "--no-report"))
    assert "nothing was recomputed" in line and "--force" in line
    assert (run_dir / runs.RESULTS).read_bytes() == damage and not (run_dir / "report").exists()
    res = small_curve(run_dir, "--no-report", "--force")
    assert res.returncode == 0 and res.stdout.startswith(f"2 fits stored in {run_dir}, none failed")


def test_report_of_an_rl_run_or_of_no_cells_is_one_line(tmp_path):
    from causalbench_sar import runs

    rl = tmp_path / "rl-oracle"
    runs.RunStore(rl, "rl", {"agent": "oracle"}).finish()
    line = one_line_error(run_cli("report", str(rl)))
    assert "a single RL training run (kind 'rl')" in line and f"causalbench rl evaluate {rl}" in line
    empty = tmp_path / "empty"
    runs.RunStore(empty, "curve", {"seed": 0}).finish()
    assert "no cell stored yet (0 fits)" in one_line_error(run_cli("report", str(empty)))
    assert not (empty / "report").exists() and not (rl / "report").exists()
    assert "no such run directory" in one_line_error(run_cli("report", str(tmp_path / "nope")))


def test_report_out_writes_only_where_no_other_file_is_overwritten(tmp_path):
    run_dir = tmp_path / "r"
    res = small_curve(run_dir)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[-1] == f"report: {run_dir / 'report' / 'index.html'}"  # RUN_DIR/report
    a_file = tmp_path / "file.html"
    a_file.write_text("mine")
    assert "is a file; expected a folder" in one_line_error(run_cli("report", str(run_dir), "--out", str(a_file)))
    other = tmp_path / "other"
    other.mkdir()
    (other / "index.html").write_text("not a report")
    line = one_line_error(run_cli("report", str(run_dir), "--out", str(other)))
    assert "holds files that no report wrote (index.html)" in line
    assert (other / "index.html").read_text() == "not a report" and a_file.read_text() == "mine"
    fresh = tmp_path / "fresh"
    for _ in range(2):  # a new folder, then the same folder again: a report wrote it before
        res = run_cli("report", str(run_dir), "--out", str(fresh))
        assert res.returncode == 0, res.stderr
        assert res.stdout.strip() == f"report: {fresh / 'index.html'}"
    assert run_cli("report", str(run_dir)).returncode == 0  # the run's own report folder, again


def test_runs_list_integers_missing_values_corrupt_runs_and_full_names(tmp_path):
    from causalbench_sar import runs

    assert "--root /nonexistent: no such folder" in one_line_error(run_cli("runs", "list", "--root", "/nonexistent"))
    name = "a-rather-long-run-directory-[/b]-name-that-must-never-be-cut-short"  # and is not rich markup
    assert small_curve(tmp_path / name, "--no-report").returncode == 0
    runs.RunStore(tmp_path / "bare", "curve", {"seed": 0}).finish()  # no expected cells
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / runs.MANIFEST).write_text("{")
    res = run_with({"COLUMNS": "80"}, "runs", "list", "--root", str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert "…" not in res.stdout and "nan" not in res.stdout and ".0 " not in res.stdout
    assert str(tmp_path / name) in res.stdout  # whole, on one line, off a terminal
    assert "corrupt" in res.stdout or "unreadab" in res.stdout
    listed = json.loads(run_cli("runs", "list", "--root", str(tmp_path), "--json").stdout)
    by_dir = {r["run_dir"]: r for r in listed}
    assert by_dir[str(tmp_path / name)]["expected_cells"] == 2 and by_dir[str(tmp_path / "bare")]["expected_cells"] is None
    assert by_dir[str(tmp_path / "broken")]["problem"] == "manifest.json unreadable"
    wide = run_cli("runs", "list", "--root", str(tmp_path)).stdout
    row = next(line for line in wide.splitlines() if "bare" in line)
    assert "│ -" in row and " 0 " in row


def test_tables_fold_names_instead_of_cutting_them():
    res = run_with({"COLUMNS": "60"}, "learners", "list")
    assert res.returncode == 0 and "…" not in res.stdout


def test_fit_takes_the_learner_grammar_and_writes_the_matrix_metrics_reads(tmp_path):
    data_file = tmp_path / "d.csv"
    assert run_cli("generate", "paper-3var-two-parents", "-n", "40", "--out", str(data_file)).returncode == 0
    matrix = tmp_path / "W.csv"
    res = run_cli("fit", str(data_file), "-l", "notears-linear:required_edges=texture->movability;shape->movability,"
                  "forbidden_edges=movability->texture", "--out", str(matrix), "--json")
    assert res.returncode == 0, res.stderr
    fitted = json.loads(res.stdout)
    kept = {(e["from"], e["to"]) for e in fitted["edges"]}
    assert {("texture", "movability"), ("shape", "movability")} <= kept and ("movability", "texture") not in kept
    assert fitted["params"]["required_edges"] == [["texture", "movability"], ["shape", "movability"]]
    W = pd.read_csv(matrix, index_col=0)
    assert {(a, b) for a in W.index for b in W.columns if W.loc[a, b] != 0} == kept
    scores = json.loads(run_cli("metrics", "--truth", "paper-3var-two-parents", "--pred", str(matrix),
                                "--json").stdout)
    assert scores["nnz"] == len(kept) and scores["recall"] == 1.0
    # the table lists the kept edges only, each with a weight that does not read as zero
    res = run_cli("fit", str(data_file), "-l", "empty:required_edges=texture->movability")
    assert res.returncode == 0, res.stderr
    assert "1 edge(s) kept by empty" in res.stdout and "│ shape" not in res.stdout
    # -p is a deprecated alias of -l NAME:k=v
    res = run_cli("fit", str(data_file), "-l", "empty", "-p", "required_edges=shape->movability", "--json")
    assert res.returncode == 0 and [(e["from"], e["to"]) for e in json.loads(res.stdout)["edges"]] == [
        ("shape", "movability")]
    assert "deprecated" in res.stderr
    line = one_line_error(run_cli("fit", str(data_file), "-l", "empty:required_edges=shape"))
    assert "required_edges: expected edges FROM->TO" in line


def test_report_of_an_active_run_writes_its_own_report_in_run_dir_report(tmp_path):
    run_dir = tmp_path / "act"
    res = run_cli("active", "-s", "random", "--pushes", "5", "--datasets", "2", "-j", "1", "--run-dir", str(run_dir),
                  "--no-report")
    assert res.returncode == 0, res.stderr
    res = run_cli("report", str(run_dir))
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == f"report: {run_dir / 'report' / 'index.html'}"
    assert "pushes" in (run_dir / "report" / "index.html").read_text().lower()


# -- --json is strict JSON --------------------------------------------------------------------

def _refuse(constant: str):
    raise ValueError(f"not JSON: {constant}")


def _cyclic_prediction(tmp_path):
    """A predicted graph with a cycle (its SID is undefined, NaN)."""
    path = tmp_path / "cyclic.csv"
    path.write_text("texture,shape,movability\n0,1,0\n1,0,0\n0,0,0\n")
    return path


def _data(tmp_path):
    """50 rows of paper-3var-two-parents as a CSV file."""
    from causalbench_sar import universes

    path = tmp_path / "data.csv"
    universes.get("paper-3var-two-parents").sample(50, 0).to_csv(path, index=False)
    return path


JSON_CASES = {  # each command's --json in a small case whose result holds a NaN or an infinite bound
    "scale": lambda tmp: ("scale", "--param", "nodes=2", "-l", "empty", "--max-samples", "2", "--datasets", "1",
                          "--backend", "serial", "--run-dir", str(tmp / "run")),  # one dataset: ci_high = inf
    "metrics": lambda tmp: ("metrics", "--truth", "paper-3var-two-parents", "--pred", str(_cyclic_prediction(tmp))),
    "fit": lambda tmp: ("fit", str(_data(tmp)), "-l", "empty", "--truth", "paper-3var-two-parents"),  # pag_shd: NaN
    "universes sortability": lambda tmp: ("universes", "sortability", "paper-3var-two-parents", "-n", "20",
                                          "--graphs", "1"),  # one graph: no t interval
    "active": lambda tmp: ("active", "-s", "random", "--pushes", "5", "--datasets", "1", "--pool", "6",
                           "--backend", "serial", "--run-dir", str(tmp / "run"), "--no-report"),  # never reached: inf
}


@pytest.mark.parametrize("command", list(JSON_CASES))
def test_json_output_prints_null_for_non_finite_numbers(tmp_path, command):
    """Every --json goes through cli.common._emit: NaN and infinities print as null, which
    json.loads in strict mode (and jq) accept, where NaN and Infinity are refused."""
    res = run_cli(*JSON_CASES[command](tmp_path), "--json")
    assert res.returncode == 0, res.stderr
    assert "NaN" not in res.stdout and "Infinity" not in res.stdout
    parsed = json.loads(res.stdout, parse_constant=_refuse)
    values = parsed if isinstance(parsed, list) else [parsed]
    assert any(v is None for row in values for v in _leaves(row)), "the case must hold a non-finite value"


def _leaves(x):
    if isinstance(x, dict):
        for v in x.values():
            yield from _leaves(v)
    elif isinstance(x, list):
        for v in x:
            yield from _leaves(v)
    else:
        yield x
