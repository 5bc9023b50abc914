"""The diff plot: one fit's learned graph beside its universe's true graph, with the missing,
extra and reversed edges marked (as benchpress and gCastle draw it).

A cell is ``UNIVERSE:LEARNER:N[:REPLICATE]`` (the stored universe and learner names; replicate 0
and restart 0 by default); a learner name may hold colons (a plug-in ``FILE.py:CLASS``), so the
trailing integers are read as n and the replicate and the first part as the universe. Without a
choice, one cell per universe with a truth: the learner (baselines aside) with the lowest mean
SHD over the datasets fitted at the largest n where any learner fitted one, replicate 0 (the
first in the report's learner order on a tie).

Edges are compared with the true DAG, by variable pair:

- a learned directed ``i -> j``: **correct** when the truth has ``i -> j``, **reversed** when it
  has ``j -> i``, **extra** when the truth joins neither way;
- a learned undirected ``i - j`` (a CPDAG's edge: both directions in the stored graph):
  **undirected** when the truth joins the pair (the adjacency is right, its direction left
  open), **extra** (counted once) when it does not;
- a true ``i -> j`` whose pair the learned graph does not join: **missing**.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import networkx as nx
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .. import stability
from ..errors import InputError
from .labels import is_baseline, label, learner_order, universe_of
from .page import details, embed, p, slug

KINDS = ("correct", "reversed", "extra", "undirected", "missing")
MARKS = {  # kind: (colour, line style, legend text); colour-blind safe, and told apart by style too
    "correct": ("#333333", "solid", "correct (in the truth, same direction)"),
    "reversed": ("#0072B2", "dashdot", "reversed (the truth has it the other way)"),
    "extra": ("#D55E00", "solid", "extra (the truth joins neither way)"),
    "undirected": ("#009E73", "dotted", "undirected (CPDAG edge on a true adjacency)"),
    "missing": ("#E69F00", "dashed", "missing (in the truth, not learned)"),
}


@dataclass(frozen=True)
class Cell:
    """A chosen fit: universe, learner, n and replicate (restart 0)."""

    universe: str
    learner: str
    n: int
    replicate: int = 0

    def __str__(self) -> str:
        return f"{self.universe}:{self.learner}:{self.n}:{self.replicate}"


def parse_cells(specs: Sequence[str]) -> list[Cell]:
    """The cells of ``--diff`` values (each repeatable and comma-separated), one-line errors."""
    cells = []
    for spec in (s.strip() for text in ([specs] if isinstance(specs, str) else specs) for s in text.split(",")
                 if s.strip()):
        parts = spec.split(":")
        ints = 0
        while ints < 2 and len(parts) - ints > 2 and parts[-1 - ints].strip().isdigit():
            ints += 1
        if ints == 0 or len(parts) - ints < 2:
            raise InputError(f"--diff {spec}: expected UNIVERSE:LEARNER:N[:REPLICATE] (n and replicate integers)")
        numbers = [int(x) for x in parts[len(parts) - ints:]]
        cells.append(Cell(parts[0], ":".join(parts[1:len(parts) - ints]), *numbers))
    return cells


def graph_diff(truth: np.ndarray, learned: np.ndarray) -> dict[str, set[tuple[int, int]]]:
    """The pairs of each kind (``KINDS``; the module docstring's rule) of a learned 0/1 graph against
    the true DAG, as ``(i, j)`` index pairs: directed kinds as learned (``reversed`` holds the
    learned direction, ``missing`` the true one), ``undirected`` and an undirected ``extra`` with
    ``i < j``."""
    t, a = np.asarray(truth) != 0, np.asarray(learned) != 0
    np.fill_diagonal(a, False)
    out: dict[str, set[tuple[int, int]]] = {k: set() for k in KINDS}
    for i, j in zip(*np.nonzero(a)):
        i, j = int(i), int(j)
        if a[j, i]:  # undirected: once, with i < j
            if i < j:
                out["undirected" if t[i, j] or t[j, i] else "extra"].add((i, j))
        else:
            out["correct" if t[i, j] else "reversed" if t[j, i] else "extra"].add((i, j))
    out["missing"] = {(int(i), int(j)) for i, j in zip(*np.nonzero(t)) if not (a[i, j] or a[j, i])}
    return out


def learned_matrix(edges: str, names: Sequence[str]) -> np.ndarray:
    """A stored graph (``stability.edge_text``) as a 0/1 matrix over ``names``."""
    index = {n: k for k, n in enumerate(names)}
    out = np.zeros((len(names), len(names)), dtype=np.int8)
    for a, b in stability.edges_of(edges):
        out[index[a], index[b]] = 1
    return out


def _draw(ax, g: nx.DiGraph, pos, pairs: set[tuple[int, int]], names: Sequence[str], kind: str,
          undirected: np.ndarray, size: int) -> None:
    """Draw the pairs of one kind, an undirected learned edge without an arrowhead."""
    colour, style, _ = MARKS[kind]
    for flat in (False, True):
        edges = [(names[i], names[j]) for i, j in sorted(pairs) if bool(undirected[i, j]) == flat]
        if edges:
            nx.draw_networkx_edges(g, pos, edgelist=edges, ax=ax, edge_color=colour, style=style, width=1.6,
                                   arrows=True, arrowstyle="-" if flat else "-|>", arrowsize=12, node_size=size)


def counts_text(kinds: dict[str, set[tuple[int, int]]]) -> str:
    """The number of pairs of each kind, in words."""
    return ", ".join(f"{k} {len(kinds[k])}" for k in KINDS)


def diff_figure(truth: np.ndarray, learned: np.ndarray, names: Sequence[str], title: str) -> Figure:
    """The truth (left) and the learned graph (right) with the same node positions (Kamada-Kawai
    on the union of both skeletons); the true edges the learner missed drawn in both panels, every
    mark named in the legend with its count (``graph_diff``)."""
    truth, learned = np.asarray(truth) != 0, np.asarray(learned) != 0
    kinds = graph_diff(truth, learned)
    undirected = learned & learned.T
    g = nx.DiGraph()
    g.add_nodes_from(names)
    g.add_edges_from((names[i], names[j]) for i, j in zip(*np.nonzero(truth | learned)) if i != j)
    pos = nx.kamada_kawai_layout(g.to_undirected()) if len(names) > 1 else {names[0]: (0.0, 0.0)}
    d = len(names)
    size, font = (600, 9) if d <= 12 else (300, 7) if d <= 25 else (200, 6)
    side = 5.0 if d <= 12 else 7.5
    fig = Figure(figsize=(2 * side, side + 1.3))
    axes = fig.subplots(1, 2)
    true_pairs = {(int(i), int(j)) for i, j in zip(*np.nonzero(truth))}
    none = np.zeros_like(truth)
    for ax, panel in zip(axes, ("truth", "learned")):
        nx.draw_networkx_nodes(g, pos, ax=ax, node_size=size, node_color="#F2F2F2", edgecolors="#555555")
        nx.draw_networkx_labels(g, pos, ax=ax, font_size=font)
        if panel == "truth":
            _draw(ax, g, pos, true_pairs - kinds["missing"], names, "correct", none, size)
        else:
            for kind in ("correct", "reversed", "extra", "undirected"):
                _draw(ax, g, pos, kinds[kind], names, kind, undirected, size)
        _draw(ax, g, pos, kinds["missing"], names, "missing", none, size)
        ax.set_title(f"{'true graph' if panel == 'truth' else 'learned graph'} ({d} variables)", fontsize=10)
        ax.set_axis_off()
    handles = [Line2D([], [], color=MARKS[k][0], linestyle=MARKS[k][1], linewidth=1.6,
                      label=f"{MARKS[k][2]}: {len(kinds[k])}") for k in KINDS]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.subplots_adjust(left=0.02, right=0.98, top=0.88, bottom=0.16, wspace=0.05)
    return fig


def default_cells(rows: pd.DataFrame) -> list[Cell]:
    """One cell per universe (the module docstring's rule): the non-baseline learner with the lowest
    mean ``shd`` at the largest n with a fitted dataset, replicate 0."""
    scored = (rows["error"] == "") & rows["shd"].notna() if "shd" in rows else pd.Series(False, index=rows.index)
    ok = rows.loc[scored & ~rows["learner"].map(is_baseline).astype(bool)]
    order = {L: k for k, L in enumerate(learner_order(label(rows)))}
    cells = []
    for u, g in ok.groupby("universe", sort=False):
        top = g[g["n"] == g["n"].max()]
        means = top.assign(L=label(top)["L"]).groupby(["learner", "L"])["shd"].mean().reset_index()
        means = means.assign(rank=means["L"].map(order)).sort_values(["shd", "rank"], kind="stable")
        best = means.iloc[0]["learner"]
        replicates = sorted(top.loc[top["learner"] == best, "replicate"])
        cells.append(Cell(str(u), str(best), int(top["n"].iloc[0]), 0 if 0 in replicates else int(replicates[0])))
    return cells


def resolve(rows: pd.DataFrame, cells: Sequence[Cell], run_dir: Path) -> list[pd.Series]:
    """The stored row of each cell (restart 0; its first learner-parameter setting); a cell the run
    does not hold is a one-line InputError naming what the run has."""
    found = []
    for cell in cells:
        hit = rows[(rows["universe"] == cell.universe) & (rows["learner"] == cell.learner) & (rows["n"] == cell.n)
                   & (rows["replicate"] == cell.replicate) & (rows["restart"] == 0)]
        if not len(hit):
            mine = rows["universe"] == cell.universe
            same = mine & (rows["learner"] == cell.learner)
            what = (f"universes {sorted(set(rows['universe']))}" if not mine.any() else
                    f"learners {sorted(set(rows.loc[mine, 'learner']))} there" if not same.any() else
                    f"n {sorted(set(rows.loc[same, 'n'].astype(int)))} and replicates "
                    f"0-{int(rows.loc[same, 'replicate'].max())} there")
            raise InputError(f"--diff {cell}: no such cell in {run_dir} (it has {what})")
        found.append(hit.iloc[0])
    return found


def diff_section(rows: pd.DataFrame, chosen: Sequence[Cell], out: Path, run_dir: Path,
                 pool: pd.DataFrame | None = None) -> str:
    """The report's section: a diff plot per chosen cell of ``rows`` (``chosen``, or when empty
    ``default_cells`` of ``pool``, by default ``rows``: a report passes its curve rows, so that a scale
    run's universes do not add a plot each), or a sentence per cell that cannot have one (no truth, a
    failed fit, no stored graph)."""
    pool = rows if pool is None else pool
    defaults = default_cells(pool)
    picked = resolve(rows, chosen or defaults, run_dir)
    how = ("Each chosen fit's learned graph (right) beside its universe's true DAG (left), at the same node "
           "positions. A learned directed edge is correct, reversed or extra; a CPDAG's undirected edge (drawn "
           "without an arrowhead) counts as undirected when the truth joins the pair either way, else as one "
           "extra edge; a true edge whose pair the learner did not join is missing (dashed, in both panels). "
           + ("Chosen with --diff." if chosen else "Chosen per universe: the learner with the lowest mean SHD at "
              "the largest n, replicate 0; choose others with report --diff UNIVERSE:LEARNER:N[:REPLICATE]."))
    parts = [p("A fit's learned graph (right) beside its universe's true DAG (left): missing, extra, reversed and "
               "undirected edges marked."), details("How the edges are marked and the fits chosen", p(how))]
    if not chosen:
        parts += [p(f"{u}: no diff plot, no fit in it has a score against a truth (a universe without a truth, or "
                    "every fit failed).", "note")
                  for u in dict.fromkeys(pool["universe"]) if u not in {c.universe for c in defaults}]
    for k, row in enumerate(picked, 1):
        cell = f"{row['universe']}:{row['learner']}:{int(row['n'])}:{int(row['replicate'])}"
        u = universe_of(row["universe"], row["universe_params"])
        if u is None or not u.has_truth:
            parts.append(p(f"{cell}: no diff plot, the universe has no truth to compare with.", "note"))
            continue
        if row["error"] or not isinstance(row.get("edges"), str):
            parts.append(p(f"{cell}: no diff plot, " + (f"the fit failed ({row['error']})." if row["error"] else
                                                         "the run stores no learned graph for it."), "note"))
            continue
        names = u.observed
        L = label(row.to_frame().T)["L"].iloc[0]
        title = f"{row['universe']}: {L} at n = {int(row['n'])}, replicate {int(row['replicate'])}, against the truth"
        truth, learned = u.true_adjacency(), learned_matrix(row["edges"], names)
        fig = diff_figure(truth, learned, names, title)
        parts.append(embed(fig, out, f"diff-{k}-{slug(cell)}", f"learned graph against the truth: {cell}",
                           f"{title}: {counts_text(graph_diff(truth, learned))}."))
    return "".join(parts)
