"""The paper reproduction (`causalbench reproduce discovery`) end to end on a small budget."""
from __future__ import annotations

import pytest

from causalbench_sar import report, reproduce, runs


def test_specs_follow_the_paper_settings():
    specs = reproduce.discovery_specs()
    curves, scale = specs["curves"], specs["scale"]
    assert [u for u, _ in curves.universes] == list(reproduce.PAPER_UNIVERSES)
    assert ("notears-lasso", {"w_threshold": 0.8, "beta": 0.01, "max_iter": 50}) in curves.learners
    assert ("sortnregress", {}) in curves.learners  # the artefact baseline, beside the learners
    assert curves.samples == list(range(1, 31)) and curves.datasets == 10
    assert [p["nodes"] for _, p in scale.universes] == list(range(2, 10)) and scale.samples == list(range(1, 30))
    assert not curves.standardize and not scale.standardize  # the paper fitted raw data
    assert all(s.standardize for s in reproduce.discovery_specs(standardize=True).values())


@pytest.mark.slow
def test_small_reproduction_runs_and_reports_against_the_paper(tmp_path):
    root = reproduce.discovery(tmp_path / "run", datasets=1, max_nodes=3, jobs=1, progress=False)
    assert runs.read_manifest(root)["kind"] == "reproduce-discovery"
    curves = runs.load(root / "curves")
    assert set(curves["learner"]) == {"notears-lasso", "notears-linear", "sortnregress", "empty", "random",
                                      "random-true-density"}
    # the paper's learner accepts one row, as CausalNex does, so n = 1 is scored
    lasso_n1 = curves[(curves.learner == "notears-lasso") & (curves.n == 1)]
    assert len(lasso_n1) == 5 and (lasso_n1["error"] == "").all()
    index = report.write_report(root, tmp_path / "report")
    text = index.read_text()
    assert "Against the paper" in text and "Variable count (Fig 8)" in text
