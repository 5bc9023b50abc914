"""Measure the ratios that ``rl.studies.plan`` turns a calibration into a run's cost with.

Runs a 1-seed ``tie`` of a scenario (default: the default ``tie``) serially in this process,
timing by CPU every evaluation during training, the ablation and the whole run, then calibrates
each agent as the plan does. Prints, per agent, the ratios beside the constants in use:

- run overhead: the run's CPU outside its evaluations over its timesteps at the calibrated rate;
- trained evaluation: the mean evaluation CPU during training over the untrained policy's;
- ablation evaluation: one ablation evaluation's CPU over the untrained policy's;
- and the plan's estimate of the run against its CPU.

    .venv/bin/python tests/benchmarks/rl_plan_costs.py [--scenario sar-sites] [--run-dir DIR]

About 4 CPU min for sar-sites. A measurement, not a gate: the machine is shared.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from typing import Any

from causalbench_sar.rl.agents import train as train_
from causalbench_sar.rl.studies import plan, tie as tie_
from causalbench_sar.rl.studies.run import RunTask, run_task

COST: dict[str, float] = {}


def timed_evaluate(*args: Any, **kwargs: Any) -> Any:
    """``evaluation.evaluate`` that adds its CPU seconds and count to ``COST``."""
    cpu = time.process_time()
    out = EVALUATE(*args, **kwargs)
    COST["eval_cpu"] = COST.get("eval_cpu", 0.0) + time.process_time() - cpu
    COST["evals"] = COST.get("evals", 0) + 1
    return out


def measured_task(task: RunTask) -> dict[str, Any]:
    """``run_task`` that prints the run's cost ratios against a fresh calibration."""
    COST.clear()
    row = run_task(task)
    rate = plan.calibrate(task.options)
    untrained = rate.evaluation_cpu / plan.TRAINED_EVALUATION / (2 if plan._spec(task.options).shift else 1)
    evals = COST["evals"]
    outside = row["cpu_seconds"] - COST["eval_cpu"]
    pure = task.options["timesteps"] / (rate.timesteps_per_cpu * plan.RUN_OVERHEAD)
    ablation = row.get("ablation_cpu_seconds")
    estimate, _ = plan.estimate([(task.options, 0)], plan.pd.DataFrame(), 1)
    actual = row["cpu_seconds"] + (ablation or 0.0)
    print(f"{task.options['agent']:>7}: run overhead {outside / pure:.2f} (constant {plan.RUN_OVERHEAD}); "
          f"trained evaluation {COST['eval_cpu'] / evals / untrained:.2f} over {evals} evaluations "
          f"(constant {plan.TRAINED_EVALUATION}); "
          + (f"ablation evaluation {ablation / len(plan.ablation_.BELIEFS) / untrained:.2f} "
             f"(constant {plan.ABLATION_EVALUATION}); " if ablation else "")
          + f"untrained evaluation {untrained:.1f} CPU s; run {actual:.0f} CPU s, "
          f"estimated {estimate * rate.share:.0f} CPU s", flush=True)
    return row


EVALUATE = train_.evaluate


def main() -> None:
    """Parse the flags and run the 1-seed tie with the measuring hooks."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="sar-sites")
    parser.add_argument("--run-dir", default=None)
    args = parser.parse_args()
    train_.evaluate = timed_evaluate
    tie_.run_task = measured_task
    run_dir = args.run_dir or tempfile.mkdtemp(prefix="rl-plan-costs-")
    tie_.tie(scenario=args.scenario, run_dir=run_dir, seeds=1, backend="serial", progress=False, report=False,
             announce=lambda note: print("plan:", note, flush=True))


if __name__ == "__main__":
    main()
