"""The figures of the RL collections' report (``report.tie``): outcomes against the learned graph's
SHD, belief error or n (``outcome_figure``), learning curves (``curves_figure``), and a PNG strip of
one episode (``episode_strip``); the evaluation curves of a collection's runs read back (``run_curves``)."""
from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from .. import runs, stats
from ..errors import InputError
from ..rl.agents import evaluation as evaluation_
from ..rl.agents import policy as policy_
from ..rl.agents import spec as spec_
from ..rl.agents import train as train_
from ..rl.studies import analysis
from .figures import band
from .page import img, png_uri, style

OUTCOMES = ((analysis.T_TARGET, "timesteps to the target MGR (lower is better)"),
            ("mgr_auc", "MGR learning-curve AUC (higher is better)"),
            ("final_mgr", "final MGR (higher is better)"),
            ("final_mii", "final MII (lower is better)"))
LABELS = {"oracle": "Causal (oracle)", "none": "Non-causal (none)", "learned": "Learned", "online": "Online"}


def run_curves(rows: pd.DataFrame, root: Path) -> pd.DataFrame:
    parts = []
    for _, r in rows.iterrows():
        path = root / "runs" / r["run"]
        if (path / runs.RESULTS).exists():
            c = evaluation_.load_curve(path)[["timesteps", "mgr", "mtt", "mmi", "mii"]]
            parts.append(c.assign(cell=r["cell"], agent=r["agent"], n=r["n"], seed=r["seed"], objects=r["objects"],
                                  table=r.get("table"), algo=r.get("algo"), explore=r.get("explore"),
                                  learner=r.get("learner")))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def label_of(row: Mapping[str, Any]) -> str:
    if row["agent"] == "learned":
        return f"Learned (n={int(row['n'])})"
    if isinstance(row.get("explore"), str):
        return f"Online + {row['explore']} bonus"
    if row.get("algo") in analysis.RECURRENT:
        return f"{LABELS[row['agent']]}, {analysis.RECURRENT[row['algo']].upper()}"
    return LABELS[row["agent"]]


def _bounds(ax: Any, rows: pd.DataFrame, metric: str) -> None:
    for agent, colour in (("oracle", "tab:green"), ("none", "tab:red")):
        vals = rows.loc[analysis.arm(rows) == agent, metric].astype(float)
        if len(vals):
            m, lo, hi = stats.t_interval(vals)
            ax.axhline(m, color=colour, ls="--", lw=1.4, label=f"{LABELS[agent]} (mean, 95% CI band)")
            if math.isfinite(lo):
                ax.axhspan(lo, hi, color=colour, alpha=0.12, lw=0)


def outcome_figure(rows: pd.DataFrame, x: str, xlabel: str, binned: bool = False) -> Figure:
    """Timesteps to MGR >= 0.9, MGR AUC, final MGR and final MII of the learned runs against ``x`` (SHD or
    n): each run a dot, the mean per ``x`` with its 95% t interval over runs; the oracle and
    none agents as dashed lines with their 95% bands. Online runs (no fixed n) show on the SHD
    axis only if they carry one."""
    data = analysis.with_arms(rows)
    learned = data[data["agent"] == "learned"].dropna(subset=[x])
    if binned and len(learned):
        edges = np.unique(np.quantile(learned[x], np.linspace(0, 1, 5)))
        centre = (edges[1:] + edges[:-1]) / 2 if len(edges) > 1 else edges
        at = np.clip(np.searchsorted(edges, learned[x], side="right") - 1, 0, len(centre) - 1)
        learned = learned.assign(**{x: centre[at]})
    names = sorted(learned["learner"].fillna("–").unique())
    colours = dict(zip(names, sns.color_palette(n_colors=max(len(names), 1))))
    with style():
        fig = Figure(figsize=(4.6 * len(OUTCOMES), 3.6))
        axes = fig.subplots(1, len(OUTCOMES), squeeze=False)[0]
        legend: dict[str, Any] = {}
        for ax, (metric, title) in zip(axes, OUTCOMES):
            _bounds(ax, data, metric)
            shown = learned.dropna(subset=[metric])  # a run that did not reach the target has no value: left out
            for lname, part in shown.groupby(shown["learner"].fillna("–")):
                colour = colours[lname]
                ax.scatter(part[x], part[metric], s=14, color=colour, alpha=0.45, lw=0)
                g = part.groupby(x)[metric].apply(lambda v: stats.t_interval(v)).apply(pd.Series)
                g.columns = ["mean", "low", "high"]
                yerr = np.vstack([g["mean"] - g["low"], g["high"] - g["mean"]]).clip(min=0)
                ax.errorbar(g.index, g["mean"], yerr=np.nan_to_num(yerr), color=colour, marker="o", ms=4, capsize=3,
                            label=f"Learned, {lname} (mean, 95% CI)")
            online = data[data["agent"] == "online"].dropna(subset=[x, metric]) if x in data else data.iloc[:0]
            if len(online):
                ax.scatter(online[x], online[metric], s=28, marker="^", color="tab:purple",
                           label="Online (each run at its last graph's SHD)")
            if shown.empty and online.empty:
                ax.text(0.5, 0.5, "not reached by any run" if metric == analysis.T_TARGET else "no values",
                        transform=ax.transAxes, ha="center", va="center", color="0.35")
            ax.set_xlabel(xlabel)
            ax.set_title(title, fontsize=10)
            if x == "n" and (shown[x] > 0).any():  # a log axis needs a positive value drawn on it
                ax.set_xscale("log", base=2)
            for handle, label in zip(*ax.get_legend_handles_labels()):
                legend.setdefault(label, handle)
        fig.legend(list(legend.values()), list(legend), loc="lower center", ncol=3, frameon=False,
                   bbox_to_anchor=(0.5, -0.02))
        fig.tight_layout(rect=(0, 0.12, 1, 1))
    return fig


def first_arms(curves: pd.DataFrame) -> pd.DataFrame:
    """The curves the first screen shows: every arm but the learned one, and the learned agent at
    its largest n per learner (labelled with the learner when there are several)."""
    learned = curves[curves["agent"] == "learned"]
    if learned.empty:
        return curves
    top = learned.groupby(learned["learner"].fillna("–"))["n"].transform("max") == learned["n"]
    keep = learned[top]
    if keep["learner"].nunique() > 1:
        keep = keep.assign(label=[f"Learned, {lr} (n={int(n)})" for lr, n in zip(keep["learner"], keep["n"])])
    return pd.concat([curves[curves["agent"] != "learned"], keep], ignore_index=True)


def first_figure(curves: pd.DataFrame, target: float) -> Figure:
    """The first screen's figure: evaluation MGR against timesteps, one line per arm (``first_arms``)
    with the mean over seeds and its 95% t band (``stats.t_interval`` per evaluation; a run that
    stopped early keeps its last evaluation), drawn by the discovery report's ``figures.band``; the
    target MGR as a dotted line."""
    with style():
        fig = Figure(figsize=(6.2, 3.9))
        ax = fig.subplots()
        for (label, g), colour in zip(curves.groupby("label", sort=True), sns.color_palette(n_colors=12)):
            wide = g.pivot_table(index="timesteps", columns="cell", values="mgr").sort_index().ffill()
            ci = np.array([stats.t_interval(row.dropna().to_numpy()) for _, row in wide.iterrows()]).reshape(-1, 3)
            seeds = g["cell"].nunique()
            curve = pd.DataFrame({"n": wide.index, "mean": ci[:, 0], "ci_low": ci[:, 1], "ci_high": ci[:, 2]})
            band(ax, curve, colour, f"{label} ({seeds} seed{'s' * (seeds != 1)})")
        ax.axhline(target, color="0.25", ls=":", lw=1.4, label=f"target MGR {target:g}")
        ax.set_xlabel("training timesteps")
        ax.set_ylabel("evaluation MGR (share reaching the goal)")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title("Learning curves: mean over seeds, 95% band", fontsize=10)
        ax.legend(fontsize=7, frameon=False, loc="best")
        fig.tight_layout()
    return fig


def curves_figure(curves: pd.DataFrame, panels: Sequence[tuple[str, pd.DataFrame]]) -> Figure:
    """Evaluation MGR against timesteps, one panel per group, one line per agent (mean over seeds)."""
    with style():
        fig = Figure(figsize=(4.6 * len(panels), 3.4))
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        for ax, (title, part) in zip(axes, panels):
            for label, g in part.groupby("label", sort=True):
                mean = g.groupby("timesteps")["mgr"].mean()
                ax.plot(mean.index, mean.values, lw=1.5, label=label)
            ax.set_xlabel("timesteps")
            ax.set_ylabel("evaluation MGR")
            ax.set_ylim(-0.02, 1.02)
            ax.set_title(title, fontsize=10)
            ax.legend(fontsize=7, frameon=False)
        fig.tight_layout()
    return fig


def episode_strip(run_dir: str | Path, out: str | Path, frames: int = 20, seed: int = evaluation_.EVAL_SEED0) -> Path:
    """A PNG strip of one episode played by the trained model of an RL run directory: the
    policy's sampled actions (numpy stream ``seed``), ``frames`` frames evenly spaced in time."""
    from ..rl.world.env import SearchAndRescueEnv
    from ..rl.world.pictures import save_strip_png

    run_dir = Path(run_dir)
    manifest = runs.read_manifest(run_dir)
    spec = spec_.RLSpec.from_dict(manifest["spec"])
    belief, _ = train_.build_belief(spec)
    env = SearchAndRescueEnv(render_mode="rgb_array", belief=belief, **spec.env_options())
    model = policy_.load_model(spec, run_dir / train_.MODEL)
    actor = policy_.Actor(model.policy, 1)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    shots = [env.render()]
    done = False
    while not done:
        probs = actor(obs[None] if isinstance(obs, np.ndarray) else {k: v[None] for k, v in obs.items()})[0]
        action = min(int((probs.cumsum() < rng.random()).sum()), len(probs) - 1)
        obs, _, term, trunc, _ = env.step(action)
        shots.append(env.render())
        done = term or trunc
    pick = np.unique(np.linspace(0, len(shots) - 1, min(frames, len(shots))).astype(int))
    return save_strip_png([shots[i] for i in pick], out, columns=10)


def strip_section(rows: pd.DataFrame, root: Path, out: Path) -> str:
    pick = rows[rows["agent"] == "oracle"]
    if pick.empty:
        pick = rows
    skipped = ""
    for _, r in pick.iterrows():
        path = root / "runs" / r["run"]
        if (path / train_.MODEL).exists():
            try:
                png = episode_strip(path, out / "episode.png")
            except InputError as exc:  # a model saved by older code: the rows stand, the picture cannot
                skipped = f"<p>No episode shown: {html.escape(str(exc))}</p>"
                continue
            return img(png_uri(png), "frames of one episode",
                       f"One evaluation episode (seed {evaluation_.EVAL_SEED0}) of run {r['run']}, frames evenly "
                       "spaced in time: red movable, blue immovable objects, yellow robot, green goal; "
                       "cells the robot has not revealed are darker.")
    return skipped or "<p>No trained model found.</p>"
