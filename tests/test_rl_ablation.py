"""The belief ablation (``rl evaluate``), the statistics of a collection, and the RL CLI."""
from __future__ import annotations

import json

import math

import numpy as np
import pandas as pd
import pytest

from causalbench_sar import stats
from causalbench_sar.errors import InputError
from causalbench_sar.report import tie as tie_report
from causalbench_sar.rl.agents import train
from causalbench_sar.rl.agents import evaluation as evaluation_
from causalbench_sar.rl.agents import spec as spec_
from causalbench_sar.rl.studies import ablation, analysis, checks
from causalbench_sar.rl.world.pool import build_pool
from support import run_cli

SMALL = dict(objects=4, max_steps=60, envs=4, eval_every=400, eval_episodes=8, progress=False)


@pytest.fixture(scope="module")
def oracle_run(tmp_path_factory):
    where = tmp_path_factory.mktemp("abl") / "oracle"
    train.train("paper-3var-two-parents", scenario="sar-camera", agent="oracle", timesteps=400, run_dir=where, **SMALL)
    return where


def test_replaced_beliefs_are_what_they_say():
    pool = build_pool("paper-3var-two-parents", 64, 0)
    p = pool.movable.astype(float)                       # the true AND belief per pool row
    shuffled = ablation.replaced(pool, p, "shuffled")
    table = np.zeros(4)
    table[pool.types] = p
    assert np.array_equal(shuffled, np.roll(table, -1)[pool.types])      # type t shows type t+1's belief
    assert not np.array_equal(shuffled, p)
    assert np.array_equal(ablation.replaced(pool, p, "inverted"), 1 - p)
    assert np.all(ablation.replaced(pool, p, "uniform") == 0.5)
    # an episode's table (sub-envs x types) is replaced along the types
    tables = np.array([[0.1, 0.2, 0.3, 0.4], [0.5, 0.6, 0.7, 0.8]])
    assert np.array_equal(ablation.BELIEFS["shuffled"](tables), tables[:, [1, 2, 3, 0]])


def test_evaluate_run_replaces_the_belief_channel(oracle_run, monkeypatch):
    shown = []
    play = evaluation_.play

    def spy(model, batch, seeds, **kw):
        out = play(model, batch, seeds, **kw)
        s = batch.state                                      # each object slot's belief and movability
        shown.append((s.views[:, 6:, -1].copy(), s.movable.copy()))
        return out

    monkeypatch.setattr(evaluation_, "play", spy)
    true = ablation.evaluate_run(oracle_run, "true", episodes=16)
    inverted = ablation.evaluate_run(oracle_run, "inverted", episodes=16)
    (p_true, movable), (p_inv, movable_again) = shown
    assert np.array_equal(p_true, movable.astype(np.float32))          # the oracle's belief is the truth
    assert np.array_equal(p_inv, 1 - movable_again.astype(np.float32))
    for res in (true, inverted):
        assert 0 <= res["mgr_low"] <= res["mgr"] <= res["mgr_high"] <= 1 and res["episodes"] == 16


def test_evaluate_run_rejects_what_it_cannot_do(tmp_path, oracle_run):
    with pytest.raises(InputError, match="--belief"):
        ablation.evaluate_run(oracle_run, "psychic")
    with pytest.raises(InputError, match="not a run directory"):
        ablation.evaluate_run(tmp_path)
    none = tmp_path / "none"
    train.train("paper-3var-two-parents", scenario="sar-camera", agent="none", timesteps=0, run_dir=none, **SMALL)
    with pytest.raises(InputError, match="no belief channel"):
        ablation.evaluate_run(none, "uniform")


def test_rl_evaluate_cli(oracle_run):
    res = run_cli("rl", "evaluate", str(oracle_run), "--belief", "shuffled", "--episodes", "8", "--json")
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout)
    assert got["belief"] == "shuffled" and got["episodes"] == 8 and 0 <= got["mgr"] <= 1
    res = run_cli("rl", "evaluate", str(oracle_run), "--belief", "nope")
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "--belief" in res.stderr


def test_scenario_defaults_and_overrides():
    camera = spec_.make_spec("paper-3var-two-parents", "sar-camera")
    assert camera.view_radius == 3 and camera.random_sides and camera.show_features and camera.eval_episodes == 256
    assert camera.hyperparameters["n_steps"] == 16 and camera.hyperparameters["gamma"] == 0.995
    mine = spec_.make_spec("paper-3var-two-parents", "sar-camera", envs=8, immovable_penalty=None)
    assert mine.envs == 8 and mine.immovable_penalty == camera.immovable_penalty
    paper = spec_.make_spec("paper-2var-connected")
    assert paper.view_radius == 0 and not paper.random_sides and paper.hyperparameters == spec_.A2C_PAPER
    with pytest.raises(InputError, match="scenario"):
        spec_.make_spec("paper-2var-connected", "moon")
    with pytest.raises(InputError, match="colour"):
        spec_.make_spec("paper-2var-connected", colour="red")
    with pytest.raises(InputError, match="a2c"):
        spec_.make_spec("paper-2var-connected", a2c={"n_steps": -1})


def test_summary_auc_time_to_target_and_final_means():
    curve = pd.DataFrame({"timesteps": [0, 100, 200, 300], "mgr": [0.0, 1.0, 1.0, 0.7], "mtt": [0.5, 0.5, 0.2, 0.2],
                          "mmi": 1.0, "mii": [2.0, 2.0, 4.0, 6.0], "seconds": [0.0, 5.0, 9.0, 12.0]})
    s = evaluation_.summarise_curve(curve, budget=400, target=0.8)
    assert s["mgr_auc"] == pytest.approx((50 + 100 + 85 + 70) / 400)      # last MGR carried to the budget
    # the mean of the last 3 evaluations first reaches 0.8 at 300: (0 + 1 + 1) / 3 < 0.8 <= (1 + 1 + 0.7) / 3
    assert s["timesteps_to_target"] == 300 and s["seconds_to_target"] == 12.0 and s["target"] == 0.8
    assert s["initial_mgr"] == 0.0 and s["final_mgr"] == pytest.approx(0.9) and s["final_mii"] == pytest.approx(4.0)
    never = evaluation_.summarise_curve(curve, budget=400, target=0.95)
    assert math.isnan(never["timesteps_to_target"])                        # not reached, never the budget


def _rows(oracle_t90, none_t90):
    rows = [{"cell": f"{a}-s{k}", "agent": a, "algo": "a2c", "n": np.nan, "seed": k, "timesteps": 1000,
             "seconds": 10.0, "timesteps_to_target": t, "seconds_to_target": t / 100, "target": 0.9,
             "mgr_auc": 1 - (1000 if np.isnan(t) else t) / 1000, "final_mgr": 0.9, "final_mtt": 0.2,
             "final_mii": 3.0, "initial_mgr": 0.2}
            for a, ts in (("oracle", oracle_t90), ("none", none_t90)) for k, t in enumerate(ts)]
    return pd.DataFrame(rows)


def test_causal_value_is_paired_by_seed():
    # the none agent is slower by 100 +- 10 on every seed, though seeds differ by hundreds
    rows = _rows([200, 500, 300, 700, 400], [310, 590, 410, 800, 505])
    v = analysis.causal_value(rows).set_index("column")
    assert v.loc["timesteps_to_target", "verdict"] == "oracle better"
    assert v.loc["timesteps_to_target", "high"] < 0 and v.loc["final_mgr", "verdict"] == "no significant difference"
    red = analysis.time_reduction(rows)
    assert 0.1 < red[0] < 0.4 and red[1] > 0 and red[3] == 5
    tied = analysis.causal_value(_rows([200, 500, 300, 700, 400], [210, 480, 320, 690, 400])).set_index("column")
    assert tied.loc["timesteps_to_target", "verdict"] == "no significant difference"
    assert v.loc["seconds_to_target", "verdict"].startswith("not judged")  # wall time follows the load


def test_the_learning_time_reduction_is_not_estimated_from_mostly_censored_runs():
    rows = _rows([400, np.nan, np.nan, np.nan, 600], [np.nan] * 5)  # 8 of 10 never reach 0.9
    _, lines = checks.check_lines(rows, 32)
    assert any("not estimable at this budget, since 8 of 10 oracle and none runs never reached MGR 0.9" in line
               for line in lines)
    rows = _rows([200, 500, 300, 700, 400], [310, 590, 410, np.nan, 505])
    line = checks.reduction_line(rows, "none")
    assert "fewer timesteps than none" in line and "over the 4 seeds where both reached it" in line
    red, lo, hi, _ = analysis.time_reduction(rows, "oracle", "none")  # the interval is the reduction's own
    assert f"'over 24.5%'): {100 * red:.1f}% (95% CI {100 * lo:.1f}% to {100 * hi:.1f}%): the oracle" in line
    assert "not testable" in checks.reduction_line(_rows([200, 300], [310, 400]), "none")


def test_not_reached_is_left_out_never_counted_as_the_budget():
    rows = _rows([200, 300, 250, 220], [400, np.nan, 500, 450])
    v = analysis.causal_value(rows).set_index("column").loc["timesteps_to_target"]
    assert v["seeds"] == 3 and v["diff"] == pytest.approx(-(200 + 250 + 230) / 3)
    assert "(1 of 4 not reached)" in v["none"] and "1 pairs not reached, left out" in v["oracle - none"]
    assert analysis.causal_value(_rows([200, 300], [np.nan, np.nan])).set_index("column").loc[
        "timesteps_to_target", "none"] == "not reached"


def test_one_seed_says_not_testable_never_no_value():
    rows = _rows([200], [300])
    warning, lines = checks.check_lines(rows, 256)
    text = " ".join(lines)
    assert "not testable: 1 seed" in text and "no measurable value" not in text and "does not measurably" not in text
    assert analysis.causal_value(rows).set_index("column").loc["final_mgr", "verdict"] == "not testable: 1 seed"
    assert analysis.causal_value(_rows([200, 250], [300, 330])).set_index("column").loc[
        "mgr_auc", "verdict"] == "not testable: 2 seeds"
    # an interval that is NaN (agreeing seeds still give one; a missing arm gives none) is not testable either
    assert analysis.untestable(5, (float("nan"), float("nan"))) == "not testable: 5 seeds"


def test_the_no_signal_warning_comes_before_the_verdicts():
    rows = _rows([200, 300, 250], [310, 400, 330]).assign(final_mgr=[0.9, 0.9, 0.9, 0.2, 0.9, 0.9])
    warning, lines = checks.check_lines(rows, 256)
    assert warning.startswith("Warning: 1 of 6 runs") and "none-s0" in warning and "void" in warning
    html = tie_report.checks_section(rows, {"eval_episodes": 256})
    assert html.index("Warning: 1 of 6 runs") < html.index("oracle")


def test_the_best_model_free_arm_is_the_baseline():
    rows = _rows([200, 300, 250], [310, 400, 330])
    lstm = rows[rows["agent"] == "none"].assign(algo="recurrent-ppo", mgr_auc=0.95,
                                                cell=lambda d: d["cell"].str.replace("none", "none-lstm"))
    rows = pd.concat([rows, lstm], ignore_index=True)
    assert analysis.model_free(rows) == "none/lstm"
    v = analysis.causal_value(rows)
    assert "none/lstm" in v.columns and v.set_index("column").loc["mgr_auc", "verdict"] == "oracle worse"
    assert checks.check_lines(rows, 256)[1][0].startswith("The best model-free arm is none/lstm")


def test_single_model_ablation_uses_its_episodes():
    rows = _rows([200], [300])
    one = {"ablation_true_mgr": 0.9, "ablation_true_mgr_low": 0.86, "ablation_true_mgr_high": 0.93,
           "ablation_true_mii": 10.0, "ablation_true_mii_low": 9.0, "ablation_true_mii_high": 11.0}
    for b in ("uniform", "inverted", "shuffled"):
        one.update({f"ablation_{b}_mgr": 0.8, f"ablation_{b}_mgr_low": 0.75, f"ablation_{b}_mgr_high": 0.85,
                    f"ablation_{b}_mii": 20.0, f"ablation_{b}_mii_low": 18.0, f"ablation_{b}_mii_high": 22.0,
                    f"ablation_{b}_dmgr": -0.1, f"ablation_{b}_dmgr_low": -0.15, f"ablation_{b}_dmgr_high": -0.05,
                    f"ablation_{b}_dmii": 10.0, f"ablation_{b}_dmii_low": 8.0, f"ablation_{b}_dmii_high": 12.0})
    for k, v in one.items():
        rows.loc[rows["agent"] == "oracle", k] = v
    abl = analysis.ablation(rows).set_index("belief")
    assert abl.loc["inverted", "verdict"].startswith("worse than true on MGR and MII (one model")
    assert abl.loc["true", "MGR"] == "0.9 [0.86, 0.93]"
    assert "uses its belief" in checks.ablation_line(rows)


def test_pays_judges_three_outcomes_at_a_familywise_level():
    rows = _rows([500] * 5, [500] * 5)                    # same learning speed on every seed
    oracle = rows["agent"] == "oracle"
    rows.loc[oracle, "final_mgr"] = [0.89, 0.88, 0.89, 0.88, 0.89]
    rows.loc[~oracle, "final_mgr"] = [0.84, 0.83, 0.85, 0.84, 0.80]
    assert analysis.pays(rows) == ["final MGR"]
    # a gap significant at 95% alone (t = 3.3 on 4 df) but not at the Bonferroni level 98.3%
    rows.loc[oracle, "final_mgr"] = 0.85 + np.array([0.5, 2, 3, 0.5, 2]) / 100
    rows.loc[~oracle, "final_mgr"] = 0.85
    assert analysis.causal_value(rows).set_index("column").loc["final_mgr", "verdict"] == "oracle better"
    assert analysis.pays(rows) == []


def test_within_seed_slopes_see_through_seed_effects():
    # final MGR = a large seed effect + 0.01 per doubling of n + small noise: pooled ranks blur it
    rng = np.random.default_rng(0)
    rows = pd.DataFrame([{"agent": "learned", "seed": k, "n": n, "timesteps": 1000, "shd": 0.0, "timesteps_to_target": 500,
                          "final_mgr": 0.6 + 0.05 * k % 0.3 + 0.01 * np.log2(n) + rng.normal(0, 0.002)}
                         for k in range(8) for n in (2, 8, 32)])
    s = analysis.slopes(rows).set_index(["x", "outcome"])
    got = s.loc[("log2 of discovery samples n", "final MGR")]
    assert got["low"] > 0 and got["slope"] == pytest.approx(0.01, abs=0.002) and got["seeds"] == 8
    assert math.isnan(s.loc[("SHD of the learned graph", "final MGR"), "low"])   # SHD constant: no slope
    pooled = analysis.trends(rows).set_index(["x", "outcome"]).loc[("log2 of discovery samples n", "final MGR")]
    assert pooled["low"] < 0 < pooled["high"]


def test_no_signal_flags_runs_within_noise():
    rows = _rows([200, 300], [400, 500]).assign(final_mgr=[0.9, 0.25, 0.9, 0.1])
    flagged = analysis.no_signal(rows, episodes=256)
    assert list(flagged["cell"]) == ["oracle-s1", "none-s1"]


def test_t_interval_holds_its_level():
    rng = np.random.default_rng(0)
    covered = np.mean([(lambda m, lo, hi: lo <= 0 <= hi)(*stats.t_interval(rng.normal(0, 1, 5)))
                       for _ in range(2000)])
    assert 0.93 < covered < 0.97
    p, lo, hi = stats.proportion_interval(256, 256)
    assert p == 1 and hi == pytest.approx(1) and lo < 0.99


def test_spearman_interval():
    x = np.arange(20.0)
    rho, lo, hi = stats.spearman(x, -x + np.random.default_rng(0).normal(0, 3, 20))
    assert rho < -0.7 and lo < rho < hi < 0
    assert np.isnan(stats.spearman([1, 1, 1], [1, 2, 3])[0])


def test_belief_error_is_zero_for_the_oracle_and_one_half_for_no_knowledge(oracle_run, tmp_path):
    assert ablation.belief_error(oracle_run) == 0.0
    learned = tmp_path / "learned"
    train.train("paper-3var-two-parents", scenario="sar-camera", agent="learned", learner="empty",
                discovery_samples=1, timesteps=0, run_dir=learned, **SMALL)
    # the empty graph on one row: one configuration, belief (1 + m) / 3, against a 0/1 truth
    m = ablation.load_run(learned, model=False)[2].moved[0]
    pool = build_pool("paper-3var-two-parents", 8192, 0)
    p = (1 + m) / 3
    assert ablation.belief_error(learned) == pytest.approx(np.abs(p - pool.movable).mean(), rel=1e-6)
