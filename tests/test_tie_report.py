"""The RL collections' report (``report.tie``): its first screen (the key findings beside the
learning curves) on small stored collections, and outcome figures over values a log axis cannot
take."""
from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest

from causalbench_sar.report import tie as tie_report
from causalbench_sar.report.page import figure, visible_words
from causalbench_sar.rl.studies import analysis, tie

TINY = dict(samples=[1], timesteps=400, objects=4, backend="serial", progress=False,
            options={"max_steps": 100, "envs": 4, "eval_every": 200, "eval_episodes": 8})


@pytest.fixture(scope="module")
def one_seed(tmp_path_factory):
    """A stored 1-seed tie collection (oracle, none, learned at n = 1) and its report's HTML."""
    root = tmp_path_factory.mktemp("tie") / "c"
    tie.tie("paper-2var-connected", [("empty", {})], run_dir=root, seeds=1, scenario="sar-blind", **TINY)
    return root, (root / "report" / "index.html").read_text(encoding="utf-8")


def _box(page_html: str) -> str:
    found = re.search(r'<section id="key-findings" class="key">(.*?)</section>', page_html, re.S)
    assert found, "no key-findings box"
    return found.group(1)


def test_the_first_screen_holds_the_key_findings_beside_the_learning_curves(one_seed):
    root, html = one_seed
    first = re.search(r'<div class="first"><div>(.*?)</div><div>(.*?)</div></div>', html, re.S)
    assert first, "no first screen (findings beside a figure)"
    assert html.index('class="first"') < html.index("<nav>")              # before the table of contents
    assert 'id="key-findings"' in first.group(1)
    assert "<img" in first.group(2) and "target MGR" in first.group(2)      # the figure and its caption
    assert (root / "report" / "first.png").read_bytes()[:4] == b"\x89PNG"
    box = _box(html)
    assert "What this collection tests" in box and "sar-blind" in box and "1 seed of 400 timesteps" in box
    assert "not a fair test" in box                                         # sar-blind says what it is


def test_a_one_seed_collection_says_not_testable_and_warns_first(one_seed):
    _, html = one_seed
    box = _box(html)
    words = " ".join(visible_words(box))
    assert "not testable: 1 seed" in words and "no measurable value" not in words
    assert "does not measurably beat" not in words
    if "Warning:" in words:                                                 # 400 timesteps teach nothing
        assert words.index("Warning:") < words.index("not testable: 1 seed")
    rows = tie.load_rows(one_seed[0])
    if rows[analysis.T_TARGET].isna().all():                                # censored, never the budget
        assert "oracle not reached" in words and "none not reached" in words


def _rows(learners: list[str], reached: bool) -> pd.DataFrame:
    """Summary rows of oracle, none and one learned run per learner at n = 4 over 2 seeds; no run
    reached the target unless ``reached``."""
    out = []
    for k in range(2):
        for agent, learner in [("oracle", None), ("none", None), *[("learned", lr) for lr in learners]]:
            out.append({"cell": f"{agent}-{learner}-s{k}", "agent": agent, "algo": "a2c", "learner": learner,
                        "n": 4.0 if learner else math.nan, "seed": k, "shd": 2.0, "belief_error": 0.3,
                        analysis.T_TARGET: 1000.0 * (k + 1) if reached else math.nan, "mgr_auc": 0.1 * (k + 1),
                        "final_mgr": 0.2 + 0.1 * k, "final_mii": 1.0, "target": 0.9})
    return pd.DataFrame(out)


@pytest.mark.parametrize("learners", [["ges"], ["ges", "pc", "notears-linear", "sortnregress"]])
@pytest.mark.parametrize("x", ["n", "shd", "belief_error"])
def test_outcome_figures_draw_when_no_run_reached_the_target(tmp_path, learners, x):
    """Every learned run censored (timesteps to the target all NaN): the n panel's log axis used to
    raise "Data cannot be log-scaled"; now the panel says "not reached by any run"."""
    fig = tie_report.outcome_figure(_rows(learners, reached=False), x, x, binned=x == "belief_error")
    path, _ = figure(fig, tmp_path / "f.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
    first = fig.axes[0]
    assert any(t.get_text() == "not reached by any run" for t in first.texts)
    if x == "n":
        assert first.get_xscale() == "linear" and fig.axes[1].get_xscale() == "log"
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert all(f"Learned, {lr} (mean, 95% CI)" in legend for lr in learners)  # from whichever panel drew them


def test_outcome_figure_keeps_the_log_axis_where_runs_reached_it(tmp_path):
    fig = tie_report.outcome_figure(_rows(["ges", "pc"], reached=True), "n", "n")
    figure(fig, tmp_path / "f.png")
    assert [ax.get_xscale() for ax in fig.axes] == ["log"] * 4 and not fig.axes[0].texts
    assert np.isfinite(fig.axes[0].get_ylim()).all()


def test_the_no_signal_warning_names_a_few_runs_and_counts_the_rest():
    from causalbench_sar.rl.studies import checks
    cells = [f"oracle-s{k}" for k in range(checks.NAMED + 3)]
    assert checks.named(cells) == ", ".join(cells[:checks.NAMED]) + " and 3 more"
    assert checks.named(cells[:2]) == "oracle-s0, oracle-s1"
