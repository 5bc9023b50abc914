"""The plan's arithmetic (``rl.studies.plan``): a calibrated rate becomes a run's CPU cost with
its evaluations (two a checkpoint under a shift) and ablation, resumed runs pay only what is
left, and a serial collection runs on one worker."""
from __future__ import annotations

import pandas as pd
import pytest

from causalbench_sar.rl.studies import plan
from causalbench_sar.rl.studies.run import RunTask
from causalbench_sar.rl.world.scenarios import get

SITES = get("sar-sites").universe
SHIFT = get("sar-shift").universe


def fake_calibrate(options):
    """10,000 timesteps per CPU s, 2 CPU s an evaluation, 8 for an ablation, half a core."""
    return plan.Rate(10_000.0, 2.0, 0.0 if options["agent"] == "none" else 8.0, 0.5, "calibrated")


@pytest.fixture
def calibrated(monkeypatch):
    monkeypatch.setattr(plan, "calibrate", fake_calibrate)


def options(agent: str, scenario: str = "sar-sites") -> dict:
    return {"universe": SITES if scenario == "sar-sites" else SHIFT, "scenario": scenario, "agent": agent,
            "seed": 0, "timesteps": 500_000, "eval_every": 50_000}


def test_a_run_costs_its_training_its_evaluations_and_its_ablation(calibrated):
    # oracle from scratch: 50 s of training, 12 evaluations (at 0, every 50k, at the end) of 2 s, 8 s ablation
    # none resumed at 250k: 25 s, 6 evaluations, no ablation; 119 CPU s at half a core on 2 workers
    wall, how = plan.estimate([(options("oracle"), 0), (options("none"), 250_000)], pd.DataFrame(), 2)
    assert wall == pytest.approx((50 + 24 + 8 + 25 + 12) / 0.5 / 2)
    assert "2 CPU min at a measured share of 0.50" in how and "calibrated" in how


def test_a_calibration_is_scaled_to_a_run_by_the_measured_ratios():
    # 12,000 pure timesteps per CPU s, 4 CPU s for the untrained policy's evaluation
    sites, shift, none = (plan.scaled(plan._spec(options(a, sc)), 12_000.0, 4.0, 0.9)
                          for a, sc in (("oracle", "sar-sites"), ("oracle", "sar-shift"), ("none", "sar-sites")))
    assert sites.timesteps_per_cpu == pytest.approx(12_000 / plan.RUN_OVERHEAD) and sites.share == 0.9
    assert sites.evaluation_cpu == pytest.approx(4 * plan.TRAINED_EVALUATION)
    assert shift.evaluation_cpu == pytest.approx(2 * sites.evaluation_cpu)  # the shifted world is evaluated too
    assert sites.ablation_cpu == pytest.approx(4 * plan.ABLATION_EVALUATION * len(plan.ablation_.BELIEFS))
    assert none.ablation_cpu == 0.0  # no belief to ablate


def test_the_calibration_measures_this_machine():
    rate = plan.calibrate({**options("oracle"), "eval_episodes": 8, "envs": 2})
    assert rate.source == "calibrated" and 0 < rate.share <= 1 and 0 < rate.timesteps_per_cpu < 1e6
    assert rate.evaluation_cpu > 0 and rate.ablation_cpu > rate.evaluation_cpu


def test_a_serial_collection_is_planned_on_one_worker(calibrated, tmp_path):
    tasks = [RunTask(f"none-s{k}", str(tmp_path / f"none-s{k}"), {"agent": "none"}, options("none")) for k in (0, 1)]
    serial, local = (plan.plan_note(tasks, None, backend) for backend in ("serial", "local"))
    assert "on 1 worker (serial)" in serial and "local worker(s)" in local
    assert "estimated 5 min" in serial  # 2 x (50 + 24) CPU s at half a core, one after the other
