"""The fair scenarios' worlds: a movability rule drawn per episode from a declared family, the
within-episode posterior against brute force, the shifted correlate, and the push-history
channels every agent sees alike."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats as sps

from causalbench_sar import universes
from causalbench_sar.errors import InputError
from causalbench_sar.mechanisms import FAMILIES, Family
from causalbench_sar.rl.agents import spec as spec_
from causalbench_sar.rl.world.config import ENTRANCE_LETTERS, ROOM_LETTERS
from causalbench_sar.rl.world.env import SearchAndRescueEnv
from causalbench_sar.rl.world.observe import grid_channels
from causalbench_sar.rl.world.pool import build_pool
from causalbench_sar.rl.world.vec_env import SearchAndRescueVecEnv

SITES = dict(view_radius=3, random_sides=True, universe="paper-3var-two-parents", bump_steps=1, mechanisms="and-or",
             push_history=True)
ENTRANCES = [ROOM_LETTERS.index(ch) for ch in ENTRANCE_LETTERS]


def random_steps(venv: SearchAndRescueVecEnv, steps: int, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        venv.step(rng.integers(0, 4, venv.num_envs))


def test_each_episode_draws_its_rule_from_the_declared_family():
    venv = SearchAndRescueVecEnv(512, **SITES, site_flip=0.1)
    venv.reset(seed=0)
    s, family, types = venv.batch.state, venv.cfg.family, venv.cfg.pool.types
    assert family.texts == FAMILIES["and-or"]
    counts = np.bincount(s.rule, minlength=len(family))
    assert sps.chisquare(counts).pvalue > 0.01                   # uniform over the 8 rules
    truth = family.truth[s.rule[:, None], types[s.rows]].astype(bool)
    flipped = truth != s.movable
    # every object follows the episode's rule up to its own flip (rate site_flip), bar the entrance
    # made movable when none was
    assert 0.08 < flipped.mean() < 0.12
    assert s.movable[:, ENTRANCES].any(axis=1).all()
    # at no noise, every object's movability is the rule's
    exact = SearchAndRescueVecEnv(256, **SITES)
    exact.reset(seed=1)
    e = exact.batch.state
    assert np.array_equal(exact.cfg.family.truth[e.rule[:, None], types[e.rows]].astype(bool), e.movable)
    # the rule is drawn per episode: one sub-env's next episodes do not keep it
    rules = {int(e.rule[0])}
    for k in range(12):
        exact.reset(seed=100 + k)
        rules.add(int(exact.batch.state.rule[0]))
    assert len(rules) > 3


def brute_predictive(family: Family, pushes: list[tuple[int, int]]) -> np.ndarray:
    """P(movable | type) after the pushes, by enumerating the rule, every pushed object's flip and
    a new object's flip (the joint, summed)."""
    post, moves = 0.0, np.zeros(family.truth.shape[1])
    for k in range(len(family)):
        for flips in itertools.product((0, 1), repeat=len(pushes)):
            prob = np.prod([family.eps if b else 1 - family.eps for b in flips]) / len(family)
            if all((family.truth[k, c] ^ b) == y for (c, y), b in zip(pushes, flips)):
                post += prob
                moves += prob * family.p[k]
    return moves / post


@pytest.mark.parametrize("flip", [0.0, 0.1])
def test_the_online_belief_channel_is_the_exact_posterior_of_the_episode_s_pushes(flip):
    env = SearchAndRescueEnv(**SITES, site_flip=flip, episode_belief="posterior", num_objects=30)
    chans = grid_channels(env.cfg)
    rng = np.random.default_rng(3)
    checked = 0
    for episode in range(6):
        obs, _ = env.reset(seed=episode)
        pushes: list[tuple[int, int]] = []
        seen_slots: set[int] = set()
        done = False
        while not done:
            s = env.state
            a = int(rng.integers(0, 4))
            front = int(s.robot[0]) + int(env._deltas[a])
            behind = front + int(env._deltas[a])
            slot = int(s.occ[0, front])
            room = slot >= 0 and s.terrain[0, behind] == 0 and s.occ[0, behind] < 0
            obs, _, term, trunc, info = env.step(a)
            done = term or trunc
            if room and slot not in seen_slots:       # a push that told movability, each object once
                seen_slots.add(slot)
                pushes.append((int(env.cfg.pool.types[s.rows[0, slot]]), int(info["object_moved"])))
            if len(pushes) > 7:
                break
        if not pushes:
            continue
        want = brute_predictive(env.cfg.family, pushes)
        grid = obs["grid"].reshape(env.cfg.cells, -1)
        s = env.state
        cells = np.flatnonzero((s.occ[0] >= 0) & s.revealed[0])
        types = env.cfg.pool.types[s.rows[0, s.occ[0, cells]]]
        assert np.allclose(grid[cells, chans.index("belief")], want[types], atol=1e-6)
        checked += 1
    assert checked >= 4


def test_the_oracle_sees_the_episode_s_rule():
    venv = SearchAndRescueVecEnv(16, **SITES, site_flip=0.05, episode_belief="truth")
    venv.reset(seed=2)
    s, family = venv.batch.state, venv.cfg.family
    p = family.p[s.rule[:, None], venv.cfg.pool.types[s.rows]]
    assert np.allclose(s.views[:, 6:, -1], p)
    assert set(np.unique(p).round(6)) <= {0.05, 0.95}


def test_colour_is_a_child_of_the_causes_and_is_decoupled_in_the_shifted_world():
    u = universes.get("sar-shift")
    assert sorted(u.variable("colour").parents) == ["shape", "texture"]
    assert sorted(u.variable("movability").parents) == ["shape", "texture"]
    truth = u.true_adjacency()
    order = u.observed
    assert truth[order.index("colour"), order.index("movability")] == 0          # colour causes nothing
    train, shifted = build_pool("sar-shift", 8192, 0), build_pool("sar-shift", 8192, 0, decouple=("colour",))
    c = train.names.index("colour")
    t, sh = train.names.index("texture"), train.names.index("shape")
    agree = (train.features[:, c] == train.movable).mean()
    assert 0.93 < agree < 0.97                                   # a 95% predictor in training
    # shifted: the same objects and movability, colour's marginal kept, its tie to the causes cut
    assert np.array_equal(shifted.movable, train.movable)
    assert np.array_equal(np.delete(shifted.features, c, 1), np.delete(train.features, c, 1))
    assert shifted.features[:, c].sum() == train.features[:, c].sum()
    table = np.histogram2d(shifted.features[:, c], shifted.features[:, t] * shifted.features[:, sh], 2)[0]
    assert sps.chi2_contingency(table).pvalue > 0.01
    assert abs((shifted.features[:, c] == shifted.movable).mean() - agree) > 0.3
    with pytest.raises(InputError, match="causes movability"):
        build_pool("sar-shift", 64, 0, decouple=("texture",))


def test_the_shifted_world_is_the_scenario_s_second_evaluation_world():
    spec = spec_.make_spec("sar-shift", "sar-shift", agent="none")
    assert spec.shift == ("colour",) and spec.env_options(shifted=True)["decouple"] == ("colour",)
    assert "decouple" not in spec.env_options()


def test_the_push_history_is_the_same_for_every_agent():
    obs_by_agent = {}
    for agent in ("oracle", "online", "none"):
        spec = spec_.make_spec("paper-3var-two-parents", "sar-sites", agent=agent)
        venv = SearchAndRescueVecEnv(8, **spec.env_options())
        venv.reset(seed=5)
        rng = np.random.default_rng(0)
        history = []
        chans = grid_channels(venv.cfg)
        keep = [i for i, ch in enumerate(chans) if ch != "belief"]
        for _ in range(400):
            obs, *_ = venv.step(rng.integers(0, 4, 8))
            history.append(obs["grid"][..., keep].copy())
        obs_by_agent[agent] = (np.stack(history), [chans[i] for i in keep])
    (oracle, names), (online, _), (none, none_names) = obs_by_agent.values()
    assert names == none_names and {"pushed:moved", "pushed:stuck"} <= set(names)
    assert np.array_equal(oracle, online) and np.array_equal(oracle, none)       # all but the belief, every step
    moved = names.index("pushed:moved")
    assert oracle[..., moved].sum() > 0


def test_site_options_are_checked():
    with pytest.raises(InputError, match="random_sides"):
        SearchAndRescueEnv(mechanisms="and-or", universe="paper-3var-two-parents")
    with pytest.raises(InputError, match="needs mechanisms"):
        SearchAndRescueEnv(episode_belief="posterior", universe="paper-3var-two-parents")
    with pytest.raises(InputError, match="site_flip"):
        SearchAndRescueEnv(site_flip=0.1, universe="paper-3var-two-parents")
    with pytest.raises(InputError, match="learned"):
        spec_.make_spec("paper-3var-two-parents", "sar-sites", agent="learned", learner="ges", discovery_samples=8)
    with pytest.raises(InputError, match="exact posterior"):
        spec_.make_spec("paper-3var-two-parents", "sar-sites", agent="online", learner="ges")


def test_a_transplant_gives_the_trained_oracle_the_learned_agent_s_belief(tmp_path):
    from causalbench_sar import data
    from causalbench_sar.rl.agents import mind
    from causalbench_sar.rl.studies import ablation, analysis, tie, transplant

    root = tmp_path / "shift"
    tie.tie(run_dir=root, scenario="sar-shift", seeds=1, samples=[], timesteps=400, objects=4, backend="serial",
            progress=False, report=False,
            options={"max_steps": 60, "envs": 4, "eval_every": 400, "eval_episodes": 8})
    rows = transplant.transplant(root, [("empty", {}), ("ges", {})], [4, 64], backend="serial", progress=False)
    assert sorted(rows["cell"]) == sorted(f"oracle-s0-{lr}-n{n}" for lr in ("empty", "ges") for n in (4, 64))
    empty = rows[rows["learner"] == "empty"]
    assert (empty["shd_into"] == 2).all() and (empty["parents"] == "").all()   # no parent: both true ones missed
    # the belief given is the learned agent's of that seed, and its evaluation is play_with's on the same episodes
    ges = rows[(rows["learner"] == "ges") & (rows["n"] == 64)].iloc[0]
    found = mind.learned_belief("sar-shift", "ges", 64, data.cell_seed(0, "discovery", 64))
    assert ges["parents"] == ",".join(found.belief.parents) and ges["shd_into"] == found.scores["shd_into"]
    spec, model, _ = ablation.load_run(root / "runs" / "oracle-s0")
    played = ablation.play_with(spec, model, found.belief, spec.eval_episodes, shifted=True)
    assert ges["final_shift_mgr"] == played["goal_reached"].mean()
    assert ges["shift_drop"] == pytest.approx(ges["final_mgr"] - ges["final_shift_mgr"])
    assert len(analysis.slopes(rows, agent="transplant"))
    again = transplant.transplant(root, [("empty", {}), ("ges", {})], [4, 64], backend="serial", progress=False)
    assert len(again) == len(rows)                                             # resumes: nothing to redo
