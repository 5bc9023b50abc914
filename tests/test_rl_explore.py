"""The online agent's exploration bonus: what it pays, what it learns from, what it leaves alone;
its settings, a run with it, the online mind's pushes to knowledge, and tie's online arms."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from causalbench_sar import runs
from causalbench_sar.errors import InputError
from causalbench_sar.rl.agents import train
from causalbench_sar.rl.agents import spec as spec_
from causalbench_sar.rl.agents.explore import ExplorationBonus
from causalbench_sar.rl.studies import ablation, analysis, tie
from causalbench_sar.rl.world.vec_env import SARBatch, SearchAndRescueVecEnv

WORLD = dict(universe="paper-3var-two-parents", num_objects=18, view_radius=3, random_sides=True, max_steps=200)
TINY = dict(universe="paper-2var-connected", objects=6, envs=8, eval_every=1600, eval_episodes=4, max_steps=200)


def _pair(strategy: str, bonus: float = 0.5, n: int = 16) -> tuple[SearchAndRescueVecEnv, ExplorationBonus]:
    plain, wrapped = SearchAndRescueVecEnv(n, **WORLD), ExplorationBonus(SearchAndRescueVecEnv(n, **WORLD), strategy, bonus)
    plain.seed(3)
    wrapped.seed(3)
    plain.reset()
    wrapped.reset()
    return plain, wrapped


def _step(env, actions):
    env.step_async(actions)
    return env.step_wait()


@pytest.mark.parametrize("strategy", ["balanced", "uncertainty", "info-gain"])
def test_the_bonus_pays_picks_only_and_changes_nothing_else(strategy):
    plain, wrapped = _pair(strategy)
    rng = np.random.default_rng(0)
    paid_envs, evidence = 0, []
    for _ in range(300):
        a = rng.integers(0, 4, plain.num_envs)
        scores = wrapped.score(wrapped.posterior).copy()
        o1, r1, d1, i1 = _step(plain, a)
        o2, r2, d2, i2 = _step(wrapped, a)
        ids, rows, _ = wrapped.batch.evidence()
        assert np.array_equal(d1, d2) and all(np.array_equal(o1[k], o2[k]) for k in o1)
        assert [i.get("goal_reached") for i in i1] == [i.get("goal_reached") for i in i2]
        extra = r2 - r1
        paid = np.flatnonzero(extra > 0)
        assert (extra >= 0).all() and set(paid) <= set(ids[~d2[ids]])  # only evidence bumps of running episodes
        configs = dict(zip(ids, wrapped.batch.pool.types[rows]))
        evidence += [(configs[i], m) for i, m in zip(ids, wrapped.batch.evidence()[2])]
        for i in paid:
            assert extra[i] == pytest.approx(0.5 * scores[configs[i]], rel=1e-6)
        paid_envs += len(paid)
    assert wrapped.rewarded == paid_envs and wrapped.paid > 0
    c, m = np.array(evidence).T
    q = len(wrapped.posterior.configs)
    assert np.array_equal(wrapped.posterior.tried, np.bincount(c, minlength=q))  # every evidence bump, paid or not
    assert np.array_equal(wrapped.posterior.moved, np.bincount(c, weights=m, minlength=q))
    assert len(c) > wrapped.rewarded


def test_before_any_push_uncertainty_pays_the_whole_bonus_and_info_gain_nothing():
    for strategy, first in (("uncertainty", 0.5), ("info-gain", 0.0)):
        plain, wrapped = _pair(strategy)
        rng = np.random.default_rng(1)
        while True:
            a = rng.integers(0, 4, plain.num_envs)
            _, r1, _, _ = _step(plain, a)
            _, r2, dones, _ = _step(wrapped, a)
            ids, _, _ = wrapped.batch.evidence()
            if ids.size and not dones[ids].all():
                break
        running = ids[~dones[ids]]
        # the first evidence: every configuration scores the same, so each one in view is a pick
        assert (r2 - r1)[running] == pytest.approx(np.full(len(running), first))


def test_a_run_records_the_bonus_and_a_resumed_one_keeps_its_posterior(tmp_path):
    kw = dict(**TINY, agent="online", learner="ges", explore="uncertainty", explore_bonus=0.2, online_every=4,
              progress=False)
    first = train.train(**kw, timesteps=3200, run_dir=tmp_path / "run").curve
    assert first["bonus_paid"].iloc[-1] > 0 and 0 < first["bonus_pushes"].iloc[-1] <= first["mind_rows"].iloc[-1]
    resumed = train.train(**kw, timesteps=4800, run_dir=tmp_path / "run").curve
    assert resumed["timesteps"].iloc[-1] == 4800
    # the resumed posterior starts from the mind's record, so its scores are already low; a fresh
    # one would pay what the first 1600 timesteps paid
    paid_after_resume = resumed["bonus_paid"].iloc[-1]
    paid_fresh = first.loc[first["timesteps"] == 1600, "bonus_paid"].iloc[0]
    assert paid_after_resume < paid_fresh / 3


@pytest.mark.parametrize("settings, match", [
    (dict(agent="oracle", explore="uncertainty"), "only the online agent"),
    (dict(agent="online", learner="ges", explore="random"), "expected one of balanced"),
    (dict(agent="online", learner="ges", explore="uncertainty", explore_bonus=0), "explore-bonus"),
    (dict(agent="online", learner="ges", explore_bonus=2.0), "give it with --explore"),
])
def test_bad_exploration_settings_are_one_line_errors(settings, match):
    with pytest.raises(InputError, match=match):
        spec_.make_spec("paper-2var-connected", **settings)


def test_a_continuous_world_has_no_bonus_and_leaves_no_folder(tmp_path):
    with pytest.raises(InputError, match="discrete features"):
        ExplorationBonus(SearchAndRescueVecEnv(2, universe="sar-continuous"), "uncertainty", 1.0)
    with pytest.raises(InputError, match="discrete features"):
        train.train("sar-continuous", agent="online", learner="ges", explore="balanced", timesteps=100,
                    run_dir=tmp_path / "run", progress=False)
    with pytest.raises(InputError, match="discrete features"):  # tie checks before any run starts
        tie.tie("sar-continuous", scenario="sar-blind", run_dir=tmp_path / "tie", samples=[], explore=["balanced"])
    with pytest.raises(InputError, match="continuous features; rules need discrete"):  # sar-sites: no rule either
        tie.tie("sar-continuous", run_dir=tmp_path / "tie", samples=[])
    assert not (tmp_path / "run").exists() and not (tmp_path / "tie").exists()


def test_specs_without_a_bonus_keep_their_old_identity():
    plain = spec_.make_spec("paper-2var-connected", agent="online", learner="ges")
    assert "explore" not in plain.to_dict() and "explore_bonus" not in plain.to_dict()
    bonus = spec_.make_spec("paper-2var-connected", agent="online", learner="ges", explore="info-gain")
    assert spec_.RLSpec.from_dict(bonus.to_dict()) == bonus and spec_.RLSpec.from_dict(plain.to_dict()) == plain


def test_pushes_to_belief_is_where_the_refitted_mind_stays_right(tmp_path):
    # the "empty" learner with texture -> movability required, flip 0: the belief of texture t after
    # n_t pushes is off the truth (0 or 1) by 1 / (2 + n_t), so the belief error over the pool rows
    # is sum_t w_t / (2 + n_t), w_t the pool's share of texture t
    train.train(**TINY, agent="online", learner="empty", learner_params={"required_edges": [["texture", "movability"]]},
                online_every=4, timesteps=8000, run_dir=tmp_path / "run", progress=False)
    n = ablation.pushes_to_belief(tmp_path / "run")
    with np.load(tmp_path / "run" / train.MIND) as saved:
        texture = saved["features"][:, 0].astype(int)
    spec = spec_.RLSpec.from_dict(runs.read_manifest(tmp_path / "run")["spec"])
    types = SARBatch(1, **spec.env_options()).pool.types
    share = np.bincount(types, minlength=2) / len(types)

    def error(k: int) -> float:
        return float((share / (2 + np.bincount(texture[:k], minlength=2))).sum())

    grid = sorted({*range(8, min(len(texture), 256) + 1, 8), *(2 ** k for k in range(9, len(texture).bit_length())),
                   len(texture)})
    assert n in grid
    later = [k for k in grid if k >= n]
    assert all(error(k) < 0.05 for k in later)
    assert n == grid[0] or error(grid[grid.index(n) - 1]) >= 0.05
    assert np.isnan(ablation.pushes_to_belief(tmp_path / "run", threshold=0.0))
    train.train(**TINY, agent="oracle", timesteps=800, run_dir=tmp_path / "oracle", progress=False)
    assert np.isnan(ablation.pushes_to_belief(tmp_path / "oracle"))


def test_tie_trains_one_online_arm_per_bonus_and_reports_them(tmp_path):
    rows = tie.tie("paper-2var-connected", [("ges", {})], scenario="sar-blind", run_dir=tmp_path / "tie", samples=[],
                   seeds=2, timesteps=800, objects=6, online=True, explore=["uncertainty", "balanced"],
                   options={"max_steps": 200, "envs": 4, "eval_every": 800, "eval_episodes": 8, "online_every": 2},
                   backend="serial", progress=False)
    assert sorted(rows["cell"]) == sorted(f"{a}-s{k}" for a in ("oracle", "none", "online", "online-uncertainty",
                                                               "online-balanced") for k in (0, 1))
    arms = analysis.arm(rows)
    assert set(arms) == {"oracle", "none", "online", "online+uncertainty", "online+balanced"}
    bonus = rows[rows["explore"].map(lambda s: isinstance(s, str))]
    assert set(bonus["agent"]) == {"online"} and rows.loc[rows["agent"] != "online", "pushes_to_belief"].isna().all()
    for _, r in rows[rows["agent"] == "online"].iterrows():  # 800 timesteps are too few to know: NaN both ways
        np.testing.assert_equal(r["pushes_to_belief"], ablation.pushes_to_belief(tmp_path / "tie" / "runs" / r["run"]))
    assert runs.read_manifest(tmp_path / "tie" / "runs" / "online-balanced-s1")["spec"]["explore"] == "balanced"
    table = analysis.online(rows).set_index("arm")
    assert list(table.index) == ["online", "online+balanced", "online+uncertainty"]
    assert (table["runs"] == 2).all() and table.at["online", "final_mgr: - online"] == "–"
    html = (tmp_path / "tie" / "report" / "index.html").read_text()
    assert "Online + uncertainty bonus" in html and "how soon it knows" in html
    with pytest.raises(InputError, match="each strategy once"):
        tie.tie("paper-2var-connected", scenario="sar-blind", run_dir=tmp_path / "t2", explore=["balanced", "balanced"])
    with pytest.raises(InputError, match="--explore"):
        tie.tie("paper-2var-connected", scenario="sar-blind", run_dir=tmp_path / "t2", explore=["random"])
    assert not (tmp_path / "t2").exists()


def test_a_column_typed_by_an_empty_first_value_keeps_later_text(tmp_path):
    store = runs.RunStore(tmp_path / "r", "test", {"a": 1})
    store.write([{"cell": "a", "explore": None, "score": 1.0}])
    store.write([{"cell": "b", "explore": "balanced", "score": None}])
    store.finish()
    rows = runs.load(tmp_path / "r").set_index("cell")
    assert rows.at["b", "explore"] == "balanced" and pd.isna(rows.at["a", "explore"])
    assert rows["score"].dtype == float and pd.isna(rows.at["b", "score"])
