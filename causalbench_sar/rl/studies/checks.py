"""The built-in checks of a ``tie`` collection in plain words: what the report says first.

``check_lines`` gives them in the order a reader needs them: the warning about runs that
learned nothing measurable comes before any verdict it overrides; then the value of causal
knowledge (the oracle, and the online agent, against the best model-free arm), the learning-time
reduction in the paper's form, the cost of the shift, and the belief ablation. A check that
cannot be tested says "not testable: N seeds" (``analysis.untestable``), never that there is no
value.
"""
from __future__ import annotations

import math

import pandas as pd

from . import analysis


def signal_warning(rows: pd.DataFrame, episodes: int) -> str:
    """The warning counting the runs whose final MGR is within noise of their untrained policy's
    (``analysis.no_signal``) and naming the first ``NAMED`` of them, or ""."""
    flat = analysis.no_signal(rows, episodes)
    if not len(flat):
        return ""
    return (f"Warning: {len(flat)} of {len(rows)} runs end within noise of their untrained policy (final MGR not "
            "significantly above the MGR at 0 timesteps, two-proportion z test at 95%): "
            + named(flat["cell"].astype(str).tolist()) + ". Their outcomes say nothing about causal knowledge or "
            "discovery quality, and every verdict below that uses them is void; train longer.")


NAMED = 6
"""How many runs a warning names before it counts the rest."""


def named(cells: list[str]) -> str:
    """The first ``NAMED`` cells, then how many more there are."""
    more = len(cells) - NAMED
    return ", ".join(cells[:NAMED]) + (f" and {more} more" if more > 0 else "")


def value_line(rows: pd.DataFrame, a: str, base: str) -> str:
    """Whether arm ``a`` beats the model-free arm ``base`` on the headline outcomes (Bonferroni,
    familywise 95%), or why that cannot be tested."""
    blocked = analysis.headline_testable(rows, a, base)
    if blocked:
        return f"{a} against {base}: {blocked}, so whether causal knowledge pays is not tested here."
    won = analysis.pays(rows, a, base)
    if won:
        return (f"{a} beats {base} on {' and '.join(won)} (the paired interval over seeds, Bonferroni-adjusted to "
                "95% over timesteps to the target, AUC and final MGR, excludes 0).")
    return (f"{a} does not measurably beat {base}: on timesteps to the target, MGR AUC and final MGR the paired "
            "intervals over seeds, Bonferroni-adjusted to 95% over the three, include 0 or favour the baseline.")


def reduction_line(rows: pd.DataFrame, base: str) -> str:
    """The paper's learning-time reduction of the oracle against ``base``, over the seeds where
    both reached the target; "not estimable" when more than half the runs did not."""
    data = analysis.with_arms(rows)
    pair = data[data["arm"].isin(["oracle", base])]
    if analysis.T_TARGET not in pair or pair.empty:
        return "Learning-time reduction: not estimable (no timesteps to the target stored)."
    target = float(pair["target"].iloc[0]) if "target" in pair else math.nan
    reached = pair[analysis.T_TARGET].notna()
    if not reached.any():
        return f"Learning-time reduction: not estimable, since no oracle or {base} run reached MGR {target:g}."
    if 2 * reached.sum() < len(reached):
        return (f"Learning-time reduction (the paper's headline form): not estimable at this budget, since "
                f"{int((~reached).sum())} of {len(reached)} oracle and {base} runs never reached MGR {target:g}; "
                "their timesteps are not values, and an interval over the rest would be spuriously narrow.")
    red, lo, hi, seeds = analysis.time_reduction(rows, "oracle", base)
    blocked = analysis.untestable(seeds, (lo, hi))
    return (f"Learning-time reduction (the paper's headline form, 'over 24.5%'): {100 * red:.1f}%"
            + (f" ({blocked})" if blocked else f" (95% CI {100 * lo:.1f}% to {100 * hi:.1f}%)")
            + f": the oracle reaches MGR {target:g} in {abs(100 * red):.1f}% {'fewer' if red >= 0 else 'more'} "
            f"timesteps than {base}, over the {seeds} seeds where both reached it; {int((~reached).sum())} of "
            f"{len(reached)} runs never did and are left out.")


def shift_line(rows: pd.DataFrame, base: str) -> str:
    """The drop of final MGR from the training world to the shifted one, oracle against ``base``,
    or "" without a shifted world."""
    value = analysis.causal_value(rows, "oracle", base, outcomes=("shift_drop",))
    if not len(value):
        return ""
    r = value.iloc[0]
    return (f"Under the shift, final MGR drops by {r['oracle']} for the oracle and {r[base]} for {base}; oracle - "
            f"{base}: {r[f'oracle - {base}']} ({r['verdict']}).")


def ablation_line(rows: pd.DataFrame) -> str:
    """Whether the trained oracle does worse with its belief replaced, or ""."""
    abl = analysis.ablation(rows)
    if not len(abl):
        return ""
    verdicts = abl["verdict"].fillna("") if "verdict" in abl else pd.Series(dtype=str)
    if all(v.startswith("not testable") for v in verdicts if v):
        return f"Belief ablation: {next(v for v in verdicts if v)}."
    worse = [f"{b} ({v.removeprefix('worse than true on ').split(' (')[0]})" for b, v in zip(abl["belief"], verdicts)
             if v.startswith("worse")]
    if worse:
        return ("Belief ablation: the trained oracle does worse with its belief " + ", ".join(worse)
                + " than with the true one, so the policy uses its belief.")
    return ("Belief ablation: no replaced belief makes the trained oracle measurably worse, so the policy does not "
            "measurably use its belief.")


def check_lines(rows: pd.DataFrame, episodes: int) -> tuple[str, list[str]]:
    """The no-signal warning ("" if none) and the checks' sentences, in reading order: the value
    of causal knowledge (oracle, then online, against the best model-free arm), the learning-time
    reduction, the shift, the belief ablation."""
    base = analysis.model_free(rows)
    arms = set(analysis.arm(rows))
    lines = []
    if len([a for a in arms if a.startswith("none")]) > 1:
        lines.append(f"The best model-free arm is {base} (the higher mean MGR AUC; chosen on these runs, which "
                     "favours the baseline).")
    lines.append(value_line(rows, "oracle", base))
    if "online" in arms:
        lines.append(value_line(rows, "online", base))
    lines.append(reduction_line(rows, base))
    lines += [line for line in (shift_line(rows, base), ablation_line(rows)) if line]
    return signal_warning(rows, episodes), lines
