"""Reports: every section, embedded and written figures, the key findings, learners against
baselines, legends and colorbars, escaping, the comparison with the paper, the visible word count,
determinism, and a report of a tiny real sweep."""
from __future__ import annotations

import base64
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from causalbench_sar import beats, curves, learners, metrics, report, runs, sweep, universes
from causalbench_sar.report import figures
from causalbench_sar.errors import InputError

UNIVERSES = ("paper-2var-independent", "paper-3var-one-parent")
LEARNERS = ("empty", "random", "notears-lasso")
NS = range(1, 6)
REPS = 3
N1_ERROR = "InputError: X: 1 row(s); at least 2 are needed <&>"
SECTIONS = ("Key findings", "How to read this report", "Learners against baselines", "SHD and precision against samples",
            "Learned graph against the truth",
            "The paper&#x27;s view (twin axes)", "Samples to target", "Variable count (Fig 8)",
            "Artefact checks: sortability", "Runtime, convergence and errors", "Run metadata")
FIGURES = len(UNIVERSES) + 5  # curves per universe, baselines, paper view, targets, runtime, the first screen's


def _row(universe: str, params: dict, learner: str, n: int, rep: int) -> dict:
    up = sweep.canonical(params)
    return {"cell": f"{universe}{up}|{learner}{{}}|n={n}|replicate={rep}|restart=0", "universe": universe,
            "universe_params": up, "learner": learner, "learner_params": "{}", "n": n, "replicate": rep,
            "restart": 0, "seed": 1000 * n + rep, "learner_seed": None, "error": ""}


def curve_rows(seed: int = 0) -> list[dict]:
    """Fits as a sweep stores them, made up but scored by the real metrics: every n = 1 fit fails;
    "notears-lasso" adds one random wrong edge below n = 4 and finds the truth from n = 4 (so in
    the independent world it is worse than the empty graph at n = 2-3 and ties it after);
    "random" predicts a random edge set."""
    rng = np.random.default_rng(seed)
    rows = []
    for name in UNIVERSES:
        u = universes.get(name)
        truth = u.true_adjacency()
        d = len(truth)
        for learner in LEARNERS:
            for n in NS:
                for rep in range(REPS):
                    row = _row(name, u.params, learner, n, rep)
                    if n == 1:
                        rows.append({**row, "error": N1_ERROR})
                        continue
                    if learner == "empty":
                        est = np.zeros((d, d))
                    elif learner == "random":
                        est = np.triu(rng.integers(0, 2, (d, d)), 1)
                    else:
                        est = truth.astype(float).copy()
                        if n < 4:
                            i, j = rng.choice(d, 2, replace=False)
                            est[i, j] = 1.0 - truth[i, j]
                    rows.append({**row, **metrics.evaluate(truth, est), "converged": not (learner == "notears-lasso"
                                                                                         and n == 2),
                                 "iterations": int(rng.integers(1, 50)), "h": 0.0,
                                 "dag_threshold": 0.5 if (learner == "notears-lasso" and n == 3) else np.nan,
                                 "seconds": float(rng.uniform(1e-4, 1e-2)), "var_sortability": float(rng.uniform()),
                                 "r2_sortability": float(rng.uniform())})
    return rows


FIRST = {2: 1, 3: 2}  # nodes -> the n from which the made-up scale fits reach precision 1


def scale_rows() -> list[dict]:
    """Made-up Fig 8 fits: paper_precision 1 from n = FIRST[nodes], 0.5 before, in every dataset."""
    rows = []
    for nodes, first in FIRST.items():
        for n in range(1, 9):
            for rep in range(REPS):
                value = 1.0 if n >= first else 0.5
                rows.append({**_row("paper-scaling", {"nodes": nodes}, "notears-lasso", n, rep),
                             "paper_precision": value, "precision": value, "shd": 0.0, "seconds": 0.01,
                             "converged": True, "iterations": 3, "h": 0.0})
    return rows


def write_run(run_dir: Path, kind: str, rows: list[dict], details: dict | None = None, **spec_fields) -> Path:
    """Store rows in ``run_dir`` as a sweep would (manifest included; ``spec_fields`` join its spec)."""
    spec = {"universes": sorted({r["universe"] for r in rows}), "learners": sorted({r["learner"] for r in rows}),
            "samples": sorted({r["n"] for r in rows}), "datasets": REPS, "seed": 0, **spec_fields}
    store = runs.RunStore(run_dir, kind, spec, command=["causalbench", kind, "--universe", "x<y>"],
                          details=details)
    store.write(rows)
    store.finish(cells_run=len(rows))
    return run_dir


@pytest.fixture(scope="module")
def curve_run(tmp_path_factory) -> Path:
    return write_run(tmp_path_factory.mktemp("curve") / "run", "curve", curve_rows())


def write_reproduction(root: Path) -> Path:
    """A curve run and a scale run under ``root``, with a manifest of kind reproduce-discovery."""
    write_run(root / "curves", "curve", curve_rows())
    write_run(root / "fig8", "scale", scale_rows(), {"scale": {"param": "nodes", "target": "paper_precision>=0.75"}})
    runs.write_manifest(root, {"kind": "reproduce-discovery", "command": ["causalbench", "reproduce", "discovery"]})
    return root


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory) -> Path:
    """A directory holding a synthetic paper reproduction."""
    return write_reproduction(tmp_path_factory.mktemp("repro") / "discovery")


@pytest.fixture(scope="module")
def curve_report(curve_run, tmp_path_factory) -> tuple[Path, str]:
    index = report.write_report(curve_run, tmp_path_factory.mktemp("out") / "r", title="Run <b>&</b> 'x'")
    return index, index.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def repro_report(reproduction, tmp_path_factory) -> tuple[Path, str]:
    index = report.write_report(reproduction, tmp_path_factory.mktemp("out") / "repro")
    return index, index.read_text(encoding="utf-8")


def embedded(text: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)]


# -- the page --------------------------------------------------------------------------------

def test_every_section_is_there_and_every_figure_is_embedded_and_written(curve_report):
    index, text = curve_report
    assert index.name == "index.html" and index.exists()
    headings = re.findall(r"<h2>(.*?)</h2>", text)
    assert headings == list(SECTIONS)
    images = embedded(text)
    files = sorted(index.parent.glob("*.png"))
    assert len(images) == len(files) == FIGURES
    assert sorted(images) == sorted(f.read_bytes() for f in files)
    assert all(png.startswith(b"\x89PNG\r\n\x1a\n") for png in images)


def test_page_is_offline_and_fits_a_laptop(curve_report):
    _, text = curve_report
    assert not re.search(r'(src|href)="(?!data:|#)', text)  # nothing fetched: no file, CDN or web link
    assert "<style>" in text and "max-width:1100px" in text and "max-width:100%" in text
    assert '<meta name="viewport"' in text


def test_text_is_escaped(curve_report):
    _, text = curve_report
    assert "Run &lt;b&gt;&amp;&lt;/b&gt; &#x27;x&#x27;" in text and "<b>&</b>" not in text
    assert "needed &lt;&amp;&gt;" in text and "needed <&>" not in text  # the error message
    assert "x&lt;y&gt;" in text and "x<y>" not in text  # the manifest's command line


def test_no_paper_section_in_a_plain_curve_run(curve_report):
    _, text = curve_report
    assert "Against the paper" not in text
    assert "shd and precision against samples for notears-lasso" in text  # twin view, corrected metrics


# -- baselines -------------------------------------------------------------------------------

def _means(metric: str, universe: str) -> pd.DataFrame:
    """Mean metric per learner and n, straight from the rows (failed fits left out)."""
    df = pd.DataFrame(curve_rows())
    df = df[(df["universe"] == universe) & (df["error"] == "")]
    return df.groupby(["learner", "n"])[metric].mean().unstack("learner")


def _baseline_row(table: pd.DataFrame, universe: str, learner: str, baseline: str, metric: str) -> pd.Series:
    mine = table[(table["universe"] == universe) & (table["learner"] == learner) & (table["baseline"] == baseline)
                 & (table["metric"] == metric)]
    assert len(mine) == 1
    return mine.iloc[0]


def test_where_a_learner_loses_to_the_empty_graph_is_tabulated(curve_report):
    _, text = curve_report
    means = _means("precision", "paper-2var-independent")
    worse = means.index[means["notears-lasso"] < means["empty"]].tolist()
    tied = means.index[np.isclose(means["notears-lasso"], means["empty"])].tolist()
    assert worse == [2, 3] and tied == [4, 5]  # the made-up data do what they say
    datasets = report.dataset_table(pd.DataFrame(curve_rows()), report.SUMMARY_METRICS)
    verdicts = beats.verdicts(datasets, ["shd", "precision"], report.is_baseline)
    row = _baseline_row(report.baseline_table(verdicts), "paper-2var-independent", "notears-lasso", "empty",
                        "precision")
    assert (row["beats"], row["ties"], row["worse"], row["worse at n"], row["tied at n"]) == (0, 2, 2, "2–3", "4–5")
    assert "<td>2–3</td><td>4–5</td>" in text  # in the collapsed per-baseline table
    # against every baseline at once: worse than one (empty) at n = 2-3, tied with the best after
    every = report.versus_every_baseline(verdicts).set_index(["U", "L", "metric"])
    cell = every.loc[("paper-2var-independent", "notears-lasso", "precision")]
    assert (cell["beats"], cell["ties"], cell["worse"], cell["compared"]) == (0, 2, 2, 4)
    assert cell["worst baseline"] in {"empty", "random"}


def test_both_random_baselines_are_labelled_for_what_they_know(curve_report):
    _, text = curve_report
    assert f"<dt>random</dt><dd>{report.esc(report.BASELINES['random'])}</dd>" in text
    assert "random-true-density" in report.BASELINES and report.esc(report.BASELINES["random-true-density"]) not in text
    # (the made-up run has no random-true-density: only the baselines in the run are explained)
    assert "whatever the truth" in report.BASELINES["random"]
    assert "knows the true edge count" in report.BASELINES["random-true-density"]


def test_points_with_failed_fits_are_marked_and_left_out(curve_report):
    _, text = curve_report
    # every n = 1 fit of the made-up rows fails: 0 of 3 datasets there
    assert "<summary>Points with failed fits (6 curves)</summary>" in text
    assert report.esc("notears-lasso in paper-2var-independent: datasets fitted n = 1: 0 of 3. Drawn hollow "
                      "and left out of first n and stable n: n = 1.") in text
    assert report.esc(report.LEFT_OUT) in text and report.esc("n = 1 (0 of 3 datasets fitted)") in text


def test_findings_follow_the_data():
    """Turn the learner into the truth everywhere: it still never beats the empty graph on
    precision (1 is the best an empty prediction can get), and it beats it on SHD in the world
    with an edge."""
    rows = pd.DataFrame(curve_rows())
    lasso, empty = rows["learner"] == "notears-lasso", rows["learner"] == "empty"
    for col in ("shd", "precision"):
        rows.loc[lasso & (rows["universe"] == "paper-3var-one-parent"), col] = 0.0 if col == "shd" else 1.0
    datasets = report.dataset_table(rows, ("shd", "precision"))
    table = report.baseline_table(beats.verdicts(datasets, ["shd", "precision"], report.is_baseline))
    precision = _baseline_row(table, "paper-3var-one-parent", "notears-lasso", "empty", "precision")
    assert (precision["beats"], precision["ties"], precision["tied at n"]) == (0, 4, "2–5")
    shd = _baseline_row(table, "paper-3var-one-parent", "notears-lasso", "empty", "shd")
    assert (shd["beats"], shd["worse at n"], shd["tied at n"]) == (4, "–", "–")
    assert rows.loc[empty, "precision"].dropna().eq(1).all()


def test_empty_graph_high_scores_are_flagged(curve_report):
    _, text = curve_report
    assert ("The empty graph (no edges at all) scores precision 1 in paper-2var-independent, 1 in "
            "paper-3var-one-parent") in text
    assert "is credit to it only where it beats the empty graph" in text
    # paper_precision of the empty graph: 1 when the truth is empty too, (1 + 2/9)/2 with one edge
    assert f"scores paper_precision 1 in paper-2var-independent, {(1 + 2 / 9) / 2:.2f} in paper-3var-one-parent" in text
    assert "In paper-2var-independent the true graph has no edges" in text


def _with_sortability(rows: list[dict], var: dict[str, float], r2: dict[str, float]) -> list[dict]:
    """Rows whose var- and R^2-sortability are ``var[universe] + 0.01 * replicate`` (and r2 alike):
    the same for every learner on a dataset, as a sweep stores them."""
    return [{**r, "var_sortability": var[r["universe"]] + 0.01 * r["replicate"],
             "r2_sortability": r2[r["universe"]] + 0.01 * r["replicate"]} for r in rows]


def test_sortability_is_summarised_per_universe_and_warns_above_0_9(tmp_path):
    rows = _with_sortability(curve_rows(), {"paper-2var-independent": np.nan, "paper-3var-one-parent": 0.94},
                             {"paper-2var-independent": np.nan, "paper-3var-one-parent": 0.6})
    table = report.sortability_table(pd.DataFrame(rows)).set_index("U")
    one = table.loc["paper-3var-one-parent"]
    # at the largest n only (never averaged over n), one value per dataset there (3 replicates),
    # not per fit: 0.94 + mean(0, 0.01, 0.02). (Before: averaged over every n, len(NS) * REPS.)
    assert one["n"] == max(NS) and one["datasets"] == REPS and one["var_sortability datasets"] == REPS
    assert one["var_sortability"] == pytest.approx(0.95) and one["r2_sortability"] == pytest.approx(0.61)
    assert np.isnan(table.loc["paper-2var-independent", "var_sortability"])  # the truth has no edge
    lines = report.sortability_warnings(table.reset_index())
    assert len(lines) == 1 and lines[0].startswith(f"paper-3var-one-parent: var-sortability 0.95 > 0.90 at n = {max(NS)}")
    text = report.write_report(write_run(tmp_path / "run", "curve", rows), tmp_path / "out").read_text()
    assert report.esc(lines[0]) in text and "This run has no sortnregress baseline" in text
    calm = _with_sortability(curve_rows(), {"paper-2var-independent": 0.5, "paper-3var-one-parent": 0.5},
                             {"paper-2var-independent": 0.95, "paper-3var-one-parent": 0.5})
    lines = report.sortability_warnings(report.sortability_table(pd.DataFrame(calm)))
    assert len(lines) == 1 and lines[0].startswith(f"paper-2var-independent: R^2-sortability 0.96 > 0.90 at n = {max(NS)}")


def test_the_header_says_whether_the_learners_saw_raw_or_standardised_data(curve_report, tmp_path):
    _, text = curve_report
    first = re.search(r"<h2>How to read this report</h2><p>(.*?)</p>", text).group(1)
    assert first.startswith("Data: raw (unstandardised) data")
    rows = _with_sortability(curve_rows(), {"paper-2var-independent": np.nan, "paper-3var-one-parent": 0.94},
                             {"paper-2var-independent": np.nan, "paper-3var-one-parent": 0.6})
    run = write_run(tmp_path / "std", "curve", rows, standardize=True)
    text = report.write_report(run, tmp_path / "out").read_text()
    assert re.search(r"<h2>How to read this report</h2><p>(.*?)</p>", text).group(1).startswith("Data: standardised")
    assert "The learners saw standardised data (every variance 1), so they could not use it." in text
    write_run(tmp_path / "both" / "raw", "curve", curve_rows())
    write_run(tmp_path / "both" / "std", "curve", curve_rows(), standardize=True)
    mixed = report.standardization(report.collect(tmp_path / "both").manifests)
    assert mixed[0].startswith("Data: mixed: the runs std standardised") and mixed[1] is False


def _sortnregress_truth(rows: list[dict]) -> list[dict]:
    """sortnregress fits beside the made-up ones: the truth itself at every n >= 2."""
    out = []
    for r in rows:
        if r["learner"] != "empty":
            continue
        truth = universes.get(r["universe"]).true_adjacency()
        fit = {} if r["error"] else metrics.evaluate(truth, truth.astype(float))
        out.append({**r, **fit, "learner": "sortnregress", "cell": r["cell"].replace("|empty", "|sortnregress")})
    return rows + out


def test_learners_are_compared_with_sortnregress(tmp_path):
    rows = _sortnregress_truth(curve_rows())
    summary = report.summary_table(pd.DataFrame(rows), ("shd", "precision"))
    assert report.learner_order(summary)[-1] == "sortnregress"  # drawn with the baselines
    table = report.baseline_table(beats.verdicts(report.dataset_table(pd.DataFrame(rows), ("shd", "precision")),
                                                 ["shd"], report.is_baseline))
    row = _baseline_row(table, "paper-3var-one-parent", "notears-lasso", "sortnregress", "shd")
    assert (row["worse at n"], row["tied at n"]) == ("2–3", "4–5")
    text = report.write_report(write_run(tmp_path / "run", "curve", rows), tmp_path / "out").read_text()
    assert "(sortnregress run beside the learners here)" in text and "exploits var-sortability" in text


def test_the_sortnregress_artefact_columns_of_a_sweep_become_its_curve():
    rows = pd.DataFrame(curve_rows())
    truth_fit = {m: v for m, v in metrics.evaluate(np.zeros((2, 2)), np.zeros((2, 2))).items()}
    rows["sortnregress_shd"] = np.where(rows["universe"] == "paper-2var-independent", truth_fit["shd"], 2.0)
    rows.loc[rows["n"] == 1, "sortnregress_shd"] = np.nan  # no fit at n = 1
    summary = report.summary_table(rows, ("shd",))
    mine = summary[(summary["L"] == "sortnregress") & (summary["metric"] == "shd")].set_index(["U", "n"])
    assert mine.loc[("paper-3var-one-parent", 3), "mean"] == 2.0
    assert mine.loc[("paper-3var-one-parent", 3), "datasets"] == REPS  # one row per dataset, not per fit
    assert mine.loc[("paper-2var-independent", 1), "successes"] == 0
    fitted = pd.DataFrame(_sortnregress_truth(curve_rows()))
    assert len(report.sortnregress_rows(fitted.assign(sortnregress_shd=0.0), ["shd"])) == 0  # fitted: no copy


def test_empty_baseline_is_computed_when_the_run_has_none():
    rows = pd.DataFrame([r for r in curve_rows() if r["learner"] != "empty"])
    summary = report.summary_table(rows, ("shd", "precision"))
    empty = summary[(summary["learner"] == "empty") & (summary["universe"] == "paper-3var-one-parent")]
    assert set(empty["n"]) == set(NS)
    assert empty.loc[empty["metric"] == "shd", "mean"].eq(1).all()  # the one true edge is missed


# -- runtime, metadata -----------------------------------------------------------------------

def test_runtime_table_counts_failures_and_non_convergence(curve_report):
    _, text = curve_report
    rows = pd.DataFrame(curve_rows())
    for learner in LEARNERS:
        mine = rows[rows["learner"] == learner]
        failed = int((mine["error"] != "").sum())
        not_conv = int((mine["converged"] == False).sum())  # noqa: E712
        raised = len(UNIVERSES) * REPS if learner == "notears-lasso" else 0  # the made-up cyclic fits at n = 3
        median = float(mine["seconds"].median())
        cells = (f'<td>{learner}</td><td class="num">{len(mine)}</td><td class="num">{failed}</td>'
                 f'<td class="num">{not_conv}</td><td class="num">{raised}</td><td class="num">{median:.4f}</td>')
        assert cells in text
    failed = sum(r["error"] != "" for r in curve_rows())
    assert f"<summary>Errors ({failed} failed fits)</summary>" in text


def test_metadata_shows_the_manifest(curve_run, curve_report):
    _, text = curve_report
    manifest = runs.read_manifest(curve_run)
    assert "causalbench curve --universe" in text
    if manifest.get("git"):
        assert manifest["git"]["commit"] in text
    assert f"numpy {manifest['versions']['numpy']}" in text


# -- the paper reproduction ------------------------------------------------------------------

def test_reproduction_report_has_the_paper_sections(repro_report):
    index, text = repro_report
    headings = re.findall(r"<h2>(.*?)</h2>", text)
    assert "Against the paper" in headings and headings[-2:] == list(SECTIONS[-2:])
    assert (index.parent / "scale.png").exists()
    assert "shd_skeleton and paper_precision against samples for notears-lasso" in text
    assert len(embedded(text)) == len(list(index.parent.glob("*.png")))
    assert "Source of the paper&#x27;s numbers: Paper Section IV.C" in text


def test_paper_verdicts_are_computed(reproduction):
    found = report.collect(reproduction)
    summary = report.summary_table(found.curves, report.SUMMARY_METRICS)
    paper = report.paper_dict(report.PAPER_DISCOVERY)
    table = report.paper_comparison(summary, found.scale, found.curves, paper)
    fig8 = table[table["where"].str.startswith("scale")].set_index("where")["verdict"]
    assert fig8["scale: paper-scaling nodes=2"] == "agrees"  # ours 1, the paper 1
    # ours 2, the paper 4: with 3 datasets, 3 of 3 at precision 1 leave Wilson's lower bound at
    # 0.72 < 0.75, so no n surely meets the target and the CI [2, inf] holds the paper's 4
    assert fig8["scale: paper-scaling nodes=3"] == "consistent: the paper's value lies inside our 95% CI"
    changed = report.paper_comparison(summary, found.scale, found.curves, {**paper, "first_n": {3: 2}})
    assert changed.loc[changed["where"] == "scale: paper-scaling nodes=3", "verdict"].item() == "agrees"
    curves_first = table[table["where"] == "paper-2var-independent"]
    assert "no fit at n = 1 in our run" in curves_first["ours"].item()  # every n = 1 fit failed
    assert set(table.loc[table["claim"].str.startswith("stable from n"), "where"]) == {
        f"{u} (notears-lasso)" for u in UNIVERSES}


def test_paper_verdicts_say_where_the_empty_graph_meets_the_claim_too(tmp_path):
    # the empty graph's paper_precision in two variables with one true edge is (1 + 2/4) / 2 = 0.75
    # at every n, the paper's target: it "reaches" it at n = 1, as the paper says learning does
    empty_scale = [{**_row("paper-scaling", {"nodes": 2}, "empty", n, rep), "paper_precision": 0.75,
                    "precision": 1.0, "shd": 1.0, "seconds": 0.0, "converged": True, "iterations": 0, "h": 0.0}
                   for n in range(1, 9) for rep in range(REPS)]
    root = tmp_path / "discovery"
    write_run(root / "curves", "curve", curve_rows())
    write_run(root / "fig8", "scale", scale_rows() + empty_scale,
              {"scale": {"param": "nodes", "target": "paper_precision>=0.75"}})
    runs.write_manifest(root, {"kind": "reproduce-discovery"})
    found = report.collect(root)
    summary = report.summary_table(found.curves, report.SUMMARY_METRICS)
    paper = {**report.paper_dict(report.PAPER_DISCOVERY), "stable_n": {2: 4}, "stable_precision": {2: 1.0},
             "stable_shd": {}}
    table = report.paper_comparison(summary, found.scale, found.curves, paper).set_index(["claim", "where"])
    fig8 = table.loc[("first n with mean paper_precision >= 0.75, 2 variables", "scale: paper-scaling nodes=2")]
    assert fig8["verdict"] == ("agrees, but the empty graph also reaches paper_precision >= 0.75 at n = 1 here: "
                               "the claim does not show learning")
    assert fig8[report.EMPTY_COLUMN].startswith("1 [1, ") and fig8[report.EMPTY_COLUMN].endswith(": agrees")
    # nodes = 3: the run has no empty graph there, so nothing is said of it
    three = table.loc[("first n with mean paper_precision >= 0.75, 3 variables", "scale: paper-scaling nodes=3")]
    assert "empty graph" not in three["verdict"] and three[report.EMPTY_COLUMN] == "not in this run"
    # at n = 4 notears-lasso finds the truth of the independent world: precision 1, as the empty graph
    value = table.loc[("paper_precision at the stable point, 2 variables", "paper-2var-independent (notears-lasso)")]
    assert value["verdict"] == ("agrees, but the empty graph also scores 1 here: the claim does not show learning")
    # where ours differs, the empty graph's agreement changes nothing
    first = table.loc[("first n with mean paper_precision >= 0.75, 2 variables", "paper-2var-independent")]
    assert first["verdict"].startswith("differs") and first[report.EMPTY_COLUMN].startswith("2: differs")
    text = report.write_report(root, tmp_path / "out", paper=paper).read_text()
    assert re.search(r"Against the paper \(Section IV.C\): \d+ of \d+ claims met \(2 of them by the empty graph too",
                     text)
    # ten datasets that all score (1 + 2/9) / 2 have a std of 1.2e-16 by rounding, not 0: that is
    # no variability, so the empty graph does not meet "more variable with 3 variables"
    ten = [{**r, "replicate": rep, "cell": r["cell"].replace("replicate=0", f"replicate={rep}")}
           for r in curve_rows() if r["replicate"] == 0 for rep in range(10)]
    found = report.collect(write_run(tmp_path / "ten", "curve", ten))
    summary = report.summary_table(found.curves, report.SUMMARY_METRICS)
    empty3 = summary[(summary["L"] == "empty") & (summary["metric"] == "paper_precision")
                     & (summary["U"] == "paper-3var-one-parent") & (summary["n"] > 1)]
    assert (empty3["std"] > 0).all()  # the rounding the rule must not take for variability
    spread = report.paper_comparison(summary, found.scale, found.curves, paper)
    spread = spread[spread["claim"].str.startswith("standard deviation")].iloc[0]
    assert spread[report.EMPTY_COLUMN].endswith("differs: ours is not higher")


def test_stable_point_is_bracketed_and_the_paper_comparison_uses_the_bracket(tmp_path):
    """notears-lasso in paper-2var-connected, 10 datasets at n = 1..12: skeleton SHD 1 and
    paper_precision 0.5 in every dataset up to n = 3, then 0 and 1 in 9 of 10 datasets (1 and 0.5
    in the tenth). Plateau (the mean of n = 8..12): SHD 0.1, precision 0.95. From n = 4 every
    mean lies inside its band and every interval meets it, but no interval fits inside it
    (Wilson for 1 of 10 reaches 0.40 > 0.1 + 0.25; for 9 of 10, 0.80 < 0.95 - 0.05): stable from
    n = 4, bracket [4, inf]."""
    rows = []
    for n in range(1, 13):
        for rep in range(10):
            good = n >= 4 and rep < 9
            rows.append({**_row("paper-2var-connected", {}, "notears-lasso", n, rep),
                         "shd_skeleton": 0.0 if good else 1.0, "paper_precision": 1.0 if good else 0.5,
                         "shd": 0.0, "precision": 1.0, "seconds": 0.01, "converged": True, "iterations": 1,
                         "h": 0.0})
    run = write_run(tmp_path / "run", "curve", rows)
    summary = report.summary_table(report.collect(run).curves, report.SUMMARY_METRICS)
    st = curves.stable_from(summary[summary["learner"] == "notears-lasso"], "shd_skeleton", 0.25).iloc[0]
    assert (st["plateau"], st["n"], st["ci_low"], st["ci_high"]) == (pytest.approx(0.1), 4, 4, np.inf)
    paper = {**report.paper_dict(report.PAPER_DISCOVERY), "stable_n": {2: 8}, "stable_shd": {},
             "stable_precision": {}}
    found = report.collect(run)
    table = report.paper_comparison(summary, found.scale, found.curves, paper)
    row = table[table["claim"].str.startswith("stable from n")].iloc[0]
    # 4 is more than 2 samples from the paper's 8, but 8 lies inside our bracket [4, inf]
    assert row["ours"] == "4 [4, inf]" and row["verdict"] == "consistent: the paper's value lies inside our 95% CI"
    assert "of their plateaus" in row["claim"]
    text = report.write_report(run, tmp_path / "out").read_text()
    assert "plateau is the mean of the curve over its last 5 sampled sizes" in text
    assert report.esc("stable from n: shd (±0.25): 95% bracket") in text


def test_paper_mode_can_be_forced_and_checked(curve_run, tmp_path):
    text = report.write_report(curve_run, tmp_path / "p", paper=True).read_text(encoding="utf-8")
    assert "Against the paper" in text
    with pytest.raises(InputError, match="paper: missing"):
        report.write_report(curve_run, tmp_path / "q", paper={"learner": "x"})


# -- the first screen, the word count, legends and colorbars ----------------------------------

def test_report_opens_with_at_most_ten_key_findings(repro_report):
    _, text = repro_report
    body = text[text.index("<body>"):]
    assert body.index('<section id="key-findings"') < body.index("<nav>")  # above the contents
    lead = re.search(r'<section id="key-findings".*?</section>', text).group(0)
    lines = re.findall(r"<li>(.*?)</li>", lead)
    assert 3 <= len(lines) <= report.MAX_FINDINGS == 10
    failed = sum(r["error"] != "" for r in curve_rows())
    assert lines[0].startswith(f"{len(curve_rows()) + len(scale_rows()):,} fits ({failed} failed): 1 learner and "
                               "2 baselines on 2 universes, n = 1–5, 3 datasets per n; Fig 8 over nodes = 2–3")
    assert any(x.startswith("Against the paper (Section IV.C): ") for x in lines)
    assert any(x.startswith("notears-lasso beats every baseline at most sampled n in ") for x in lines)
    assert any(x.startswith("Failed fits: ") and "notears-lasso 6 (n = 1)" in x for x in lines)


def test_visible_words_leave_out_closed_details_scripts_and_styles():
    page = ("<html><head><title>a b</title><style>p{}</style></head><body><h1>one two</h1>"
            "<details><summary>three four</summary><p>hidden words here</p><details><summary>inner</summary>"
            "</details></details><details open><summary>five</summary>six</details><script>var x = 1;</script>"
            "<img src=\"data:,\" alt=\"not seen\"><p>seven &amp; eight</p></body></html>")
    assert report.visible_words(page) == ["one", "two", "three", "four", "five", "six", "seven", "&", "eight"]


def test_reproduction_report_stays_under_2500_visible_words(repro_report):
    _, text = repro_report
    words = report.visible_words(text)
    opened = report.visible_words(text.replace("<details>", "<details open>"))
    assert 300 < len(words) < 2500
    assert len(opened) > 2 * len(words)  # the long tables and the metadata sit collapsed
    assert text.count("<details>") >= 8
    for metric in ("shd", "precision", "shd_skeleton", "paper_precision"):  # each explained once
        assert text.count(report.esc(report.METRIC_WHAT[metric])) == 1


def test_each_fig8_row_names_the_target_it_tests(tmp_path):
    root = tmp_path / "discovery"
    write_run(root / "curves", "curve", curve_rows())
    write_run(root / "fig8", "scale", scale_rows(),
              {"scale": {"param": "nodes", "target": ["paper_precision>=0.75", "paper_precision>=0.9"]}})
    runs.write_manifest(root, {"kind": "reproduce-discovery"})
    found = report.collect(root)
    summary = report.summary_table(found.curves, report.SUMMARY_METRICS)
    paper = report.paper_dict(report.PAPER_DISCOVERY)
    table = report.paper_comparison(summary, found.scale, found.curves, paper)
    fig8 = table[table["where"].str.startswith("scale")]
    assert len(fig8) == 4 and {c.split(", ")[0][-4:] for c in fig8["claim"]} == {"0.75", "0.90"}
    for claim, ours in zip(fig8["claim"], fig8["ours"]):
        assert re.search(r"\((paper_precision >= 0\.\d+)\)", ours).group(1) in claim
    # Fig 8's legend names, in every panel, the target of the paper's text and of its script
    labels = [x.get_text() for x in figures.scale_figure(found.scale, 8.0, paper).legends[0].get_texts()]
    assert "paper's stated n (text: >= 0.75; its script: >= 0.90)" in labels
    assert not any("precision >= 0.75" in x for x in labels)


def test_every_mark_has_a_legend_entry_and_colours_have_a_colorbar():
    summary = report.summary_table(pd.DataFrame(curve_rows()), report.SUMMARY_METRICS)
    labels = [x.get_text() for x in
              figures.curves_figure(summary, "paper-3var-one-parent", ["shd", "precision"]).legends[0].get_texts()]
    assert set(LEARNERS) <= set(labels)
    assert any(x.startswith("x: a fit failed") for x in labels) and any(x.startswith("hollow: ") for x in labels)
    # notears-lasso has SHD 1 on every dataset at n = 2-3 (one wrong edge) and 0 from n = 4: diamonds there
    assert any(x.startswith("diamond: every dataset agreed") for x in labels)
    # a learner drawn in a later panel only (a CPDAG learner on cpdag_shd) is named too
    only_second = summary[(summary["L"] != "notears-lasso") | (summary["metric"] == "precision")]
    labels = [x.get_text() for x in
              figures.curves_figure(only_second, "paper-3var-one-parent", ["shd", "precision"]).legends[0].get_texts()]
    assert "notears-lasso" in labels
    fig = figures.curves_figure(summary, "paper-3var-one-parent", ["shd"])
    diamonds = [line for line in fig.axes[0].get_lines() if line.get_marker() == "D"]
    lasso = summary[(summary["U"] == "paper-3var-one-parent") & (summary["L"] == "notears-lasso")
                    & (summary["metric"] == "shd")]
    assert sorted(lasso.loc[lasso["degenerate"], "n"]) == [2, 3, 4, 5]
    assert any(list(line.get_xdata()) == [2, 3, 4, 5] for line in diamonds)
    # samples to target: a colorbar per panel, and the stable panel coloured by the plateau itself
    _, panels = report.targets_tables(summary, [report.TARGET], ["shd"])
    fig = figures.targets_figure(panels)
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    heat = [ax for ax in fig.axes if ax.get_label() != "<colorbar>" and ax.get_visible()]
    assert len(bars) == len(heat) == len(panels) == 2
    assert bars[1].get_ylabel() == "colour: plateau shd (lower is better)"
    plateau = panels[1][2].to_numpy(dtype=float)
    drawn = np.ma.filled(heat[1].collections[0].get_array(), np.nan).reshape(plateau.shape)
    shown = ~np.isnan(drawn)
    assert shown.any() and np.allclose(drawn[shown], plateau[shown])
    empty = panels[1][2].loc["empty"]  # stable at once in both worlds, at SHD 0 and at the wrong SHD 1
    assert list(panels[1][1].loc["empty"]) == [2, 2] and list(empty) == [0, 1]
    # learners against baselines: one colorbar for the beats/ties/worse heatmaps
    grid = pd.DataFrame([[0.5]], index=["notears-lasso"], columns=["shd"])
    fig = figures.verdicts_figure([("u", grid, pd.DataFrame([["3/1/0"]], index=grid.index, columns=grid.columns))])
    assert [ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>"] == [
        "(n beaten - n worse) / n compared"]


def test_twin_view_keeps_shd_1_off_the_precision_1_line_and_marks_the_empty_graph():
    summary = report.summary_table(pd.DataFrame(curve_rows()), report.SUMMARY_METRICS)
    fig = figures.twin_figure(summary, ["paper-3var-one-parent"], "notears-lasso", "shd", "precision")
    left = fig.axes[0]
    assert left.get_ylim()[1] >= 1.25  # the empty graph's SHD 1 sits below the top, where precision 1 is
    marks = {line.get_label(): line.get_marker() for ax in fig.axes for line in ax.get_lines()}
    assert marks["empty: shd"] == marks["empty: precision"] == "s"
    assert (marks["notears-lasso: shd"], marks["notears-lasso: precision"]) == ("o", "^")


# -- helpers, extra sections, determinism, bad input -----------------------------------------

def test_template_helpers_escape_and_embed(tmp_path):
    fig = Figure(figsize=(2, 2))
    fig.subplots().plot([0, 1], [1, 0])
    path, uri = report.figure(fig, tmp_path / "f.png")
    assert base64.b64decode(uri.split(",", 1)[1]) == path.read_bytes()
    html = report.page("a<b", [("x & y", report.img(uri, "alt \"q\"", "cap <i>"))])
    assert "<title>a&lt;b</title>" in html and "<h2>x &amp; y</h2>" in html
    assert 'alt="alt &quot;q&quot;"' in html and "cap &lt;i&gt;" in html
    assert report.ranges([2, 3, 4, 8], range(1, 11)) == "2–4, 8"
    assert report.ranges([10, 20, 50], [10, 20, 50]) == "10–50"


def test_extra_sections_reuse_the_page(curve_run, tmp_path):
    fig = Figure(figsize=(2, 2))
    fig.subplots().bar([0, 1], [1, 2])
    png, _ = report.figure(fig, tmp_path / "tie.png")
    index = report.write_report(curve_run, tmp_path / "r", sections=[("RL tie", "<p>tie table</p>"),
                                                                      ("Episode strip", png)])
    text = index.read_text(encoding="utf-8")
    assert re.findall(r"<h2>(.*?)</h2>", text)[-2:] == ["RL tie", "Episode strip"]
    assert "<p>tie table</p>" in text and png.read_bytes() in embedded(text)


def test_same_run_same_report(curve_run, tmp_path):
    a = report.write_report(curve_run, tmp_path / "a").read_bytes()
    b = report.write_report(curve_run, tmp_path / "b").read_bytes()
    assert a == b


def test_bad_input(tmp_path):
    with pytest.raises(InputError, match="no run found"):
        report.write_report(tmp_path, tmp_path / "out")
    with pytest.raises(InputError, match="samples_to_target"):
        report.scale_table(pd.DataFrame({"universe": ["u"], "n": [1]}))


# -- a tiny real sweep -----------------------------------------------------------------------

def _main_learner() -> str:
    try:
        learners.learner_class("notears-lasso")
        return "notears-lasso"
    except (InputError, KeyError, ImportError, AttributeError):
        return "sortnregress"


def test_report_of_a_tiny_real_sweep(tmp_path):
    main = _main_learner()
    spec = sweep.SweepSpec(universes=list(UNIVERSES), learners=["empty", "random", main],
                           samples=list(NS), datasets=REPS, seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = sweep.run(spec, tmp_path / "run", backend="serial", progress=False)
    index = report.write_report(tmp_path / "run", tmp_path / "out")
    text = index.read_text(encoding="utf-8")
    assert re.findall(r"<h2>(.*?)</h2>", text) == list(SECTIONS)
    diffs = len(UNIVERSES)  # a real sweep stores its graphs: one diff plot per universe
    assert len(embedded(text)) == len(list(index.parent.glob("*.png"))) == FIGURES + diffs
    assert len(list(index.parent.glob("diff-*.png"))) == diffs
    assert f"Learners, then baselines: {main}, empty, random." in text
    assert json.dumps(int(rows["n"].max())) in text


def test_the_first_screen_draws_a_learner_scored_on_its_metric(tmp_path):
    """A CPDAG learner (scored on the CPDAG only: no DAG shd) seen first is not the first screen's
    learner, whose figure would then hold the empty graph alone; the next learner with shd is."""
    rows = [r for r in curve_rows() if r["learner"] != "random"]
    cpdag = [{**r, "learner": "ges", "cell": r["cell"].replace("notears-lasso", "ges"), "shd": np.nan,
              "precision": np.nan} for r in rows if r["learner"] == "notears-lasso"]
    index = report.write_report(write_run(tmp_path / "run", "curve", cpdag + rows), tmp_path / "r")
    first = re.search(r'<section id="key-findings".*?</figure>', index.read_text(encoding="utf-8"), re.S).group(0)
    assert "for notears-lasso in" in first and "for ges in" not in first
