"""The command line as a user meets it: JSON listings, data files, and one-line errors."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from support import run_cli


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
    assert output["pc"] == output["ges"] == "CPDAG"
    assert {output[name] for name in output if name not in ("pc", "ges")} == {"DAG"}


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
