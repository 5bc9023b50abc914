"""A2C training: curve rows and checkpoints, resume, seeds, early stopping, the online mind,
interruption, bad input; the tie collection and its report."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
import torch as th

from causalbench_sar import runs
from causalbench_sar.errors import InputError, Interrupted
from causalbench_sar.rl.agents import train
from causalbench_sar.rl.agents import evaluation as evaluation_
from causalbench_sar.rl.agents import policy as policy_
from causalbench_sar.rl.agents import spec as spec_
from causalbench_sar.rl.studies import analysis, tie
from causalbench_sar.rl.world.observe import grid_channels
from causalbench_sar.rl.world.vec_env import SearchAndRescueVecEnv
from support import ROOT, run_cli, stored

TINY = dict(universe="paper-2var-connected", objects=6, envs=8, eval_every=1600, eval_episodes=4, max_steps=200)
CURVE = ["timesteps", "mgr", "mtt", "mmi", "mii"]


def test_tiny_run_writes_curve_and_model(tmp_path):
    r = train.train(**TINY, agent="oracle", timesteps=3000, run_dir=tmp_path / "run", progress=False)
    c = r.curve
    assert c["timesteps"].iloc[0] == 0 and c["timesteps"].is_monotonic_increasing
    assert c["timesteps"].iloc[-1] == 3200           # whole rollouts: 4 of 8 envs x 100 steps
    assert c["mgr"].between(0, 1).all() and c["mtt"].between(0, 1).all() and (c[["mmi", "mii"]] >= 0).all().all()
    assert (tmp_path / "run" / train.MODEL).exists()
    manifest = runs.read_manifest(tmp_path / "run")
    assert manifest["kind"] == "rl" and manifest["spec"]["agent"] == "oracle"
    assert manifest["belief"] == "true mechanism"
    pd.testing.assert_frame_equal(evaluation_.load_curve(tmp_path / "run")[CURVE], c[CURVE])
    assert r.summary["final_mgr"] == c["mgr"].iloc[-1] and r.summary["timesteps"] == 3200


def test_a_run_reports_progress_off_a_terminal(tmp_path, capsys):
    train.train(**TINY, agent="none", timesteps=600, run_dir=tmp_path / "run", progress=None)
    last = capsys.readouterr().err.strip().splitlines()[-1]      # pytest's stderr is not a terminal
    assert last.startswith("rl: 600/600 timesteps (100%)")


def test_same_seed_same_curve_and_resume_keeps_rows(tmp_path):
    a = train.train(**TINY, agent="none", timesteps=2400, seed=3, run_dir=tmp_path / "a", progress=False)
    b = train.train(**TINY, agent="none", timesteps=2400, seed=3, run_dir=tmp_path / "b", progress=False)
    pd.testing.assert_frame_equal(a.curve[CURVE], b.curve[CURVE])
    longer = train.train(**TINY, agent="none", timesteps=4800, seed=3, run_dir=tmp_path / "a", progress=False)
    assert longer.curve["timesteps"].iloc[-1] >= 4800
    pd.testing.assert_frame_equal(longer.curve[CURVE].iloc[:len(a.curve)], a.curve[CURVE])
    again = train.train(**TINY, agent="none", timesteps=4800, seed=3, run_dir=tmp_path / "a", progress=False)
    pd.testing.assert_frame_equal(again.curve[CURVE], longer.curve[CURVE])
    assert again.summary["fps"] == longer.curve["fps"].iloc[-1] > 0  # it trained nothing: the stored rate
    with pytest.raises(InputError, match="different run"):
        train.train(**TINY, agent="none", timesteps=4800, seed=4, run_dir=tmp_path / "a", progress=False)


@pytest.mark.parametrize("algo", ["a2c", "recurrent-ppo"])
def test_a_saved_model_loads_with_its_policy_and_optimiser(tmp_path, algo):
    r = train.train(**TINY, agent="none", algo=algo, timesteps=800, run_dir=tmp_path / algo, progress=False)
    spec = spec_.RLSpec.from_dict(runs.read_manifest(r.run_dir)["spec"])
    model = policy_.load_model(spec, r.run_dir / train.MODEL)
    assert type(model.policy.optimizer) is th.optim.RMSprop
    assert model.policy.optimizer.defaults["eps"] == spec.hyperparameters["rms_prop_eps"]
    assert type(model.policy.features_extractor) is policy_.GridExtractor
    assert hasattr(model.policy, "lstm_actor") == (algo == "recurrent-ppo")


def test_a_model_saved_by_older_code_is_a_one_line_error(tmp_path):
    from causalbench_sar.rl.studies import ablation

    r = train.train(**TINY, agent="oracle", timesteps=800, run_dir=tmp_path / "run", progress=False)
    manifest = json.loads((r.run_dir / runs.MANIFEST).read_text())
    manifest["spec"]["hidden"] = 32                                            # the policy this code would build
    (r.run_dir / runs.MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(InputError, match="saved model does not fit the policy") as err:
        ablation.load_run(r.run_dir)
    assert "\n" not in str(err.value) and str(r.run_dir) in str(err.value)


@pytest.mark.parametrize("algo", ["a2c", "recurrent-ppo"])
def test_training_does_not_depend_on_the_process_default_dtype(tmp_path, algo):
    # an import elsewhere (gCastle's castle.algorithms) sets float64 for the whole process
    a = train.train(**TINY, agent="none", algo=algo, timesteps=1600, seed=2, run_dir=tmp_path / "a", progress=False)
    old = th.get_default_dtype()
    th.set_default_dtype(th.float64)
    try:
        b = train.train(**TINY, agent="none", algo=algo, timesteps=1600, seed=2, run_dir=tmp_path / "b", progress=False)
        longer = train.train(**TINY, agent="none", algo=algo, timesteps=2400, seed=2, run_dir=tmp_path / "b",
                             progress=False)                                   # resumes from the saved model
        spec = spec_.RLSpec.from_dict(runs.read_manifest(b.run_dir)["spec"])
        model = policy_.load_model(spec, b.run_dir / train.MODEL)
        assert th.get_default_dtype() == th.float64                            # the process's default is restored
    finally:
        th.set_default_dtype(old)
    assert all(p.dtype == th.float32 for p in model.policy.parameters())
    pd.testing.assert_frame_equal(a.curve[CURVE], b.curve[CURVE].iloc[:len(a.curve)])
    assert len(longer.curve) > len(a.curve)


def test_early_stopping_counts_evaluations(tmp_path):
    r = train.train(**TINY, agent="oracle", timesteps=50_000, stop_mgr=0.0, stop_after=3,
                    run_dir=tmp_path / "run", progress=False)
    assert len(r.curve) == 3 and r.summary["stopped_early"]
    assert r.curve["timesteps"].iloc[-1] < 50_000


def test_interrupted_run_keeps_its_curve(tmp_path, monkeypatch):
    real, calls = evaluation_.evaluate, []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(train, "evaluate", flaky)
    with pytest.raises(Interrupted, match=r"^interrupted: 2 evaluations stored in .*run; rerun the same command"):
        train.train(**TINY, agent="oracle", timesteps=8000, run_dir=tmp_path / "run", progress=False)
    kept = evaluation_.load_curve(tmp_path / "run")
    assert list(kept["timesteps"]) == [0, 1600]
    monkeypatch.setattr(train, "evaluate", real)
    r = train.train(**TINY, agent="oracle", timesteps=8000, run_dir=tmp_path / "run", progress=False)
    pd.testing.assert_frame_equal(r.curve[CURVE].iloc[:2], kept[CURVE])
    assert r.curve["timesteps"].iloc[-1] >= 8000


@pytest.mark.slow
def test_ctrl_c_in_an_rl_run_is_one_line_and_the_same_command_resumes(tmp_path):
    """``causalbench rl`` started with SIGINT at its default (as under a terminal; a background CI
    shell hands it down ignored), then SIGINT to its process group once it has checkpointed after
    training (two evaluations stored): the sweeps' one line, exit 130, no traceback; the same
    command then resumes from the checkpoint, keeping the stored rows, to the end of its budget."""
    run_dir = tmp_path / "run"
    command = ["rl", "--scenario", "paper", "--agent", "oracle", "--objects", "6", "--envs", "8",
               "--eval-every", "1600", "--timesteps", "16000", "--run-dir", str(run_dir)]
    proc = subprocess.Popen([sys.executable, str(ROOT / "cli.py"), *command], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, start_new_session=True,
                            env={**os.environ, "COLUMNS": "200"},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 300
    while stored(run_dir) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    lines = [line for line in err.splitlines() if not line.startswith("rl: ")]  # progress lines
    assert len(lines) == 1, err
    match = re.fullmatch(r"causalbench: interrupted: (\d+) evaluations stored in .*run; "
                         r"rerun the same command to resume", lines[0])
    assert match, lines[0]
    kept = evaluation_.load_curve(run_dir)
    assert int(match.group(1)) == len(kept) >= 2 and kept["timesteps"].max() < 16000
    res = run_cli(*command)
    assert res.returncode == 0, res.stderr
    curve = evaluation_.load_curve(run_dir)
    pd.testing.assert_frame_equal(curve[CURVE].iloc[:len(kept)], kept[CURVE])  # resumed, not started again
    assert curve["timesteps"].iloc[-1] >= 16000
    assert len(runs.read_manifest(run_dir)["history"]) == 2


@pytest.mark.slow
def test_killed_run_keeps_its_curve(tmp_path):
    code = ("from causalbench_sar.rl.agents import train; "
            f"train.train(**{TINY!r}, agent='oracle', timesteps=10**7, run_dir={str(tmp_path / 'run')!r}, "
            "progress=False)")
    proc = subprocess.Popen([sys.executable, "-c", code])
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            if (tmp_path / "run" / runs.RESULTS).exists() and len(runs.load(tmp_path / "run")) >= 3:
                break
            time.sleep(0.5)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    curve = evaluation_.load_curve(tmp_path / "run")
    assert len(curve) >= 3 and curve["timesteps"].iloc[0] == 0
    assert (tmp_path / "run" / train.MODEL).exists()


def test_online_mind_updates_the_belief(tmp_path):
    r = train.train(**TINY, agent="online", learner="empty",
                    learner_params={"required_edges": [["texture", "movability"]]}, online_every=4,
                    timesteps=8000, run_dir=tmp_path / "run", progress=False)
    last = r.curve.iloc[-1]
    assert last["mind_fits"] >= 1 and last["mind_rows"] > 0 and last["parents"] == "texture"
    with np.load(tmp_path / "run" / train.MIND) as saved:
        texture, moved = saved["features"][:, 0], saved["moved"]
    # flip 0: texture is movability; blocked pushes are left out, so every record is exact
    assert len(moved) == last["mind_rows"] and np.array_equal(moved, texture == 1)
    assert moved.any() and not moved.all()


def test_learned_agent_records_its_discovery(tmp_path):
    r = train.train(**TINY, agent="learned", learner="empty", discovery_samples=8, timesteps=800,
                    run_dir=tmp_path / "run", progress=False)
    found = r.details["discovery"]
    assert found["order"] == ["texture", "movability"] and found["scores"]["shd"] == 1
    assert r.details["belief"]["parents"] == [] and len(r.details["belief"]["p_movable"]) == 1


@pytest.mark.parametrize("show", [False, True])
def test_policy_is_blind_to_features_unless_shown(show):
    spec = spec_.RLSpec(universe="paper-3var-one-parent", objects=6, agent="oracle", show_features=show)
    venv = SearchAndRescueVecEnv(4, **spec.env_options())
    model = policy_.make_model(spec, venv, 0)
    obs = venv.reset(seed=0)
    other = {k: v.copy() for k, v in obs.items()}
    channels = grid_channels(venv.cfg)
    feats = [i for i, c in enumerate(channels) if c.startswith("feature:")]
    assert feats and channels[-1] == "belief"
    other["grid"][..., feats] = np.random.default_rng(0).random(other["grid"][..., feats].shape)
    p, q = policy_.action_probs(model.policy, obs), policy_.action_probs(model.policy, other)
    assert np.allclose(p, q) != show
    tensor, _ = model.policy.obs_to_tensor(obs)
    assert np.allclose(p, model.policy.get_distribution(tensor).distribution.probs.detach().numpy(), atol=1e-6)


@pytest.mark.parametrize("change, match", [
    (dict(universe="no-such-world"), "unknown universe"),
    (dict(objects=500), "num_objects"),
    (dict(universe="paper-scaling"), "movability"),
    (dict(timesteps=-1), "timesteps"),
    (dict(agent="psychic"), "agent"),
    (dict(agent="learned", learner="empty"), "discovery-samples"),
    (dict(agent="oracle", learner="empty"), "learner"),
    (dict(agent="online"), "learner"),
    (dict(agent="learned", learner="no-such-learner", discovery_samples=4), "unknown learner"),
    (dict(envs=0), "envs"),
    (dict(observation="paper"), "observation"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, change, match):
    options = {**TINY, "agent": "oracle", "timesteps": 100, **change}
    with pytest.raises(InputError, match=match) as err:
        train.train(**options, run_dir=tmp_path / "run", progress=False)
    assert "\n" not in str(err.value)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_tie_writes_rows_checks_and_a_report(tmp_path):
    kwargs = dict(run_dir=tmp_path / "tie", samples=[1, 8], seeds=2, timesteps=800, objects=6,
                  options={"max_steps": 200, "envs": 4, "eval_every": 800, "eval_episodes": 16}, backend="serial",
                  progress=False)
    notes = []
    rows = tie.tie("paper-2var-connected", [("empty", {})], announce=notes.append, scenario="sar-blind", **kwargs)
    assert len(notes) == 1 and "8 RL runs to do" in notes[0] and "min" in notes[0] and "stored" not in notes[0]
    assert "load" in notes[0] and "calibrated" in notes[0]            # the plan measured its rate here
    assert sorted(rows["cell"]) == sorted(f"{a}-s{k}" for a in ("learned-n1", "learned-n8", "none", "oracle")
                                          for k in (0, 1))
    learned = rows[rows["agent"] == "learned"]
    assert (learned["shd"] == 1).all() and (rows.loc[rows["agent"] == "oracle", "shd"] == 0).all()
    assert rows["final_mgr"].between(0, 1).all() and rows["mgr_auc"].between(0, 1).all()
    # the belief ablation ran for every agent with a belief, on the run's evaluation episodes
    with_belief = rows["agent"] != "none"
    assert rows.loc[with_belief, "ablation_shuffled_mgr"].between(0, 1).all()
    assert rows.loc[~with_belief, "ablation_true_mgr"].isna().all()
    html = (tmp_path / "tie" / "report" / "index.html").read_text()
    # 800 timesteps teach nothing: the report says so before anything else
    assert html.index("Checks") < html.index("RL outcome against discovery quality")
    assert "Warning: 8 of 8 runs end within noise of their untrained policy" in html and "class=\"note\"" in html
    assert "not testable: 2 seeds" in html and "no measurable value" not in html
    for part in ("Tables I", "episode.png", "outcome-vs-shd.png", "Spearman"):
        assert part in html or (tmp_path / "tie" / "report" / part).exists()
    assert (tmp_path / "tie" / "report" / "episode.png").read_bytes()[:4] == b"\x89PNG"
    again = tie.tie("paper-2var-connected", [("empty", {})], announce=notes.append, scenario="sar-blind",
                    **kwargs)  # resumes: nothing to run
    pd.testing.assert_frame_equal(again, rows)


def test_a_one_seed_tie_in_unknown_sites_says_what_it_cannot_test(tmp_path):
    notes = []
    kwargs = dict(run_dir=tmp_path / "tie", seeds=1, timesteps=400, objects=4, backend="serial", progress=False,
                  options={"max_steps": 100, "envs": 4, "eval_every": 400, "eval_episodes": 8}, announce=notes.append)
    rows = tie.tie(**kwargs)
    assert sorted(analysis.arm(rows)) == ["none", "online", "oracle"]                   # the default arms
    assert "3 RL runs to do" in notes[0]
    html = (tmp_path / "tie" / "report" / "index.html").read_text()
    assert "not testable: 1 seed" in html
    assert "no measurable value" not in html and "does not measurably beat" not in html   # (the ablation of one
    # model is tested over its evaluation episodes, so it may say that the policy does not measurably use its belief)
    assert html.index("Warning:") < html.index("not testable: 1 seed")        # the no-signal warning first
    tie.tie(**kwargs)                                                          # resumes: nothing to run
    assert notes[1].startswith("0 RL runs to do") and "3 stored runs skipped" in notes[1], notes[1]
    manifest = runs.read_manifest(tmp_path / "tie")
    assert manifest["history"][-1]["runs_run"] == 0
    assert json.dumps(manifest["spec"])


@pytest.mark.slow
def test_reproduce_rl_tiny_budget(tmp_path):
    rows = tie.reproduce_rl(tmp_path / "rep", tables=["III"], timesteps=0, envs=2, eval_episodes=2,
                            backend="serial", progress=False)
    assert sorted(rows["cell"]) == ["tableIII-none-o18-s0", "tableIII-oracle-o18-s0"]
    html = (tmp_path / "rep" / "report" / "index.html").read_text()
    assert "MGR (paper)" in html and "0.90" in html and "Budget" in html


def test_collection_bad_input(tmp_path):
    with pytest.raises(InputError, match="samples"):
        tie.tie("paper-2var-connected", [("empty", {})], scenario="sar-blind", run_dir=tmp_path / "t", samples=[0])
    with pytest.raises(InputError, match="learner"):
        tie.tie("paper-2var-connected", [("nope", {})], scenario="sar-blind", run_dir=tmp_path / "t")
    with pytest.raises(InputError, match="budget"):
        tie.reproduce_rl(tmp_path / "r", budget="huge")
    with pytest.raises(InputError, match="option"):
        tie.tie("paper-2var-connected", [("empty", {})], scenario="sar-blind", run_dir=tmp_path / "t",
                options={"colour": "red"})
    with pytest.raises(InputError, match="num_objects"):
        tie.tie("paper-2var-connected", [("empty", {})], scenario="sar-blind", run_dir=tmp_path / "t", objects=999)
    with pytest.raises(InputError, match="tables"):
        tie.reproduce_rl(tmp_path / "r", tables=["IV"])
    assert not (tmp_path / "t").exists() and not (tmp_path / "r").exists()


@pytest.mark.slow
def test_tie_gives_the_same_rows_on_dask(tmp_path):
    kwargs = dict(samples=[2], seeds=1, timesteps=600, objects=4, online=True,
                  options={"max_steps": 80, "envs": 2, "eval_every": 300, "eval_episodes": 4, "online_every": 2},
                  progress=False, report=False)
    serial = tie.tie("paper-3var-one-parent", [("notears-lasso", {"w_threshold": 0.3})], scenario="sar-blind",
                     run_dir=tmp_path / "s", backend="serial", **kwargs)
    dask = tie.tie("paper-3var-one-parent", [("notears-lasso", {"w_threshold": 0.3})], scenario="sar-blind",
                   run_dir=tmp_path / "d", backend="dask", jobs=2, **kwargs)
    timing = [c for c in serial.columns if c in ("seconds", "fps") or c.startswith("seconds_to") or c.endswith("cpu_seconds")]
    key = serial.drop(columns=timing).sort_values("cell").reset_index(drop=True)
    assert "online-s0" in set(key["cell"]) and key.loc[key["cell"] == "online-s0", "shd"].notna().all()
    pd.testing.assert_frame_equal(key, dask.drop(columns=timing).sort_values("cell").reset_index(drop=True))


def test_a_collection_reports_progress_off_a_terminal(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(tie.executor, "run_tasks", lambda fn, tasks, **kw: iter(()))
    tie.reproduce_rl(tmp_path / "r", budget="small", tables=["I"], progress=None, report=False)
    err = capsys.readouterr().err                      # pytest's stderr is not a terminal
    assert "reproduce-rl" in err and "A2C runs" in err


@pytest.mark.parametrize("budget, backend", [("paper", "dask"), ("medium", "local"), ("small", "local")])
def test_reproduce_rl_budgets_pick_their_backend(tmp_path, monkeypatch, budget, backend):
    seen = {}

    def fake(fn, tasks, *, backend, jobs=None, scheduler=None):
        seen["backend"], seen["timesteps"] = backend, {t.options["timesteps"] for t in tasks}
        seen["scenario"] = {t.options["scenario"] for t in tasks}
        return iter(())

    monkeypatch.setattr(tie.executor, "run_tasks", fake)
    tie.reproduce_rl(tmp_path / "r", budget=budget, tables=["I", "II"], progress=False, report=False)
    assert seen["backend"] == backend and seen["scenario"] == {"paper"}
    assert seen["timesteps"] == {tie.BUDGETS[budget]["timesteps"]["I"]}


def test_more_seeds_extend_a_collection(tmp_path):
    kwargs = dict(run_dir=tmp_path / "t", samples=[], objects=4, timesteps=0, backend="serial", progress=False,
                  report=False, options={"max_steps": 20, "envs": 2, "eval_episodes": 2})
    first = tie.tie("paper-2var-connected", scenario="sar-blind", **kwargs, seeds=1)
    more = tie.tie("paper-2var-connected", scenario="sar-blind", **kwargs, seeds=2)
    assert sorted(first["cell"]) == ["none-s0", "oracle-s0"]
    assert sorted(more["cell"]) == ["none-s0", "none-s1", "oracle-s0", "oracle-s1"]
    assert runs.read_manifest(tmp_path / "t")["history"][-1]["runs_run"] == 2
    with pytest.raises(InputError, match="different run"):
        tie.tie("paper-2var-connected", scenario="sar-blind", **{**kwargs, "objects": 5}, seeds=2)


def test_the_plan_counts_only_the_timesteps_a_checkpointed_run_still_needs(tmp_path):
    train.train(**TINY, agent="oracle", timesteps=800, run_dir=tmp_path / "runs" / "a", progress=False)
    options = {**TINY, "timesteps": 2400, "scenario": "paper", "agent": "oracle"}
    tasks = [tie.RunTask(k, str(tmp_path / "runs" / k), {}, options) for k in "ab"]
    note = tie.plan_note(tasks, 1, "local")
    assert note.startswith("2 RL runs to do (1 resumed from a checkpoint), 4,000 timesteps in all")  # 1,600 + 2,400
