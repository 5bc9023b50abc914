"""A universe's model: its variables, their mechanisms and the sampling of data from them.

``Universe`` (variables in a causal order, true graphs, ``sample`` with interventions,
``probability``), ``Variable`` and ``Mechanism`` (the kinds of the module table in ``universes``),
and ``parse_do`` for interventions given on the command line. Files become universes in
``universe_format``; the registry of names is ``universes``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import networkx as nx
import numpy as np
import pandas as pd

from . import cpt, data
from .errors import InputError

KINDS = ("binary", "categorical", "continuous")
LOGIC: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "copy": lambda P: P[:, 0],
    "not": lambda P: 1 - P[:, 0],
    "and": lambda P: P.all(axis=1),
    "or": lambda P: P.any(axis=1),
    "xor": lambda P: P.sum(axis=1) % 2,
}
SCORED = ("threshold", "logistic", "linear-gaussian")
MECHANISMS = (*LOGIC, *SCORED, "cpt")
DISTRIBUTIONS: dict[str, Callable[..., np.ndarray]] = {
    "uniform": lambda r, n, low=0.0, high=1.0: r.uniform(low, high, n),
    "normal": lambda r, n, mean=0.0, std=1.0: r.normal(mean, std, n),
    "exponential": lambda r, n, scale=1.0: r.exponential(scale, n),
    "gumbel": lambda r, n, loc=0.0, scale=1.0: r.gumbel(loc, scale, n),
}
DISTRIBUTION_ARGS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "exponential": ("scale",),
                     "gumbel": ("loc", "scale")}
SCALES = ("std", "scale")  # distribution arguments that must be >= 0
MAX_VARIABLES = data.MAX_VARIABLES  # a universe's variables, hidden ones included (its graph is a d x d matrix)
MAX_LEVELS = MAX_VARIABLES  # a categorical's levels: a learner one-hot encodes them, one column per level


@dataclass
class Mechanism:
    """How a non-root variable is computed from its parents (see the module table)."""

    kind: str
    parents: list[str]
    weights: list[float] = field(default_factory=list)
    bias: float = 0.0
    threshold: float = 0.0
    flip: float = 0.0
    noise: float | dict = 0.0
    table: Any = None  # cpt: P(value | parents), shape (*parent levels, levels) once validated

    def score(self, P: np.ndarray) -> np.ndarray:
        """The linear score w . parents + bias, for the scored kinds."""
        return P @ np.asarray(self.weights, dtype=float) + self.bias

    def p_one(self, P: np.ndarray) -> np.ndarray:
        """P(outcome = 1 | parents) for a binary outcome, flip noise included."""
        if self.kind == "cpt":
            return cpt.probabilities(self.table, P.astype(np.intp))[:, 1]
        if self.kind == "logistic":
            base = 1.0 / (1.0 + np.exp(-self.score(P)))
        elif self.kind == "threshold":
            base = (self.score(P) > self.threshold).astype(float)
        else:
            base = LOGIC[self.kind](P).astype(float)
        return base * (1 - self.flip) + (1 - base) * self.flip


@dataclass
class Variable:
    """One variable of a universe: kind, levels or root distribution, hidden flag, mechanism."""

    name: str
    kind: str
    levels: int | None = None
    probs: list[float] | None = None
    distribution: dict | None = None
    hidden: bool = False
    mechanism: Mechanism | None = None

    @property
    def parents(self) -> list[str]:
        """The variable's direct causes."""
        return self.mechanism.parents if self.mechanism else []


@dataclass
class Universe:
    """A causal world: variables (in file order), their true graph, and a seeded sampler."""

    name: str
    description: str
    variables: list[Variable]
    params: dict[str, Any] = field(default_factory=dict)
    figure: str | None = None
    reference: str = ""  # where the world comes from (a publication, a repository), as its file states
    source: str = ""
    table: pd.DataFrame | None = None  # real data (sachs): sampling draws its rows
    table_graph: np.ndarray | None = None
    order: list[str] = field(default_factory=list)  # a topological order of all variables
    has_truth: bool = True  # False for real data given without a truth: nothing can be scored

    @property
    def observed(self) -> list[str]:
        """The observed column names, in file order."""
        return [v.name for v in self.variables if not v.hidden]

    @property
    def data_kind(self) -> str:
        """What the observed columns are: "discrete" (binary and categorical only), "Gaussian"
        (continuous, every mechanism linear-gaussian with normal noise, every root normal),
        "continuous" (other continuous worlds) or "mixed"."""
        shown = [v for v in self.variables if not v.hidden]
        if all(v.kind != "continuous" for v in shown):
            return "discrete"
        if any(v.kind != "continuous" for v in shown):
            return "mixed"
        def normal(spec: Any) -> bool:
            return isinstance(spec, (int, float)) or (isinstance(spec, dict) and spec.get("kind") == "normal")

        gaussian = all(v.mechanism.kind == "linear-gaussian" and normal(v.mechanism.noise) if v.mechanism
                       else normal(v.distribution) for v in self.variables)
        return "Gaussian" if gaussian and self.table is None else "continuous"

    @property
    def kinds(self) -> dict[str, str]:
        """Observed column -> binary | categorical | continuous."""
        return {v.name: v.kind for v in self.variables if not v.hidden}

    @property
    def levels(self) -> dict[str, int | None]:
        """Observed column -> number of levels (None for continuous)."""
        return {v.name: v.levels for v in self.variables if not v.hidden}

    def variable(self, name: str) -> Variable:
        """The variable called ``name``, or an InputError naming the universe."""
        for v in self.variables:
            if v.name == name:
                return v
        raise InputError(f"universe {self.name}: no variable {name!r}; expected one of {self.observed}")

    def full_adjacency(self) -> np.ndarray:
        """The DAG over all variables, hidden ones included, in ``self.variables`` order; an
        InputError for data without a truth (``has_truth``)."""
        if not self.has_truth:
            raise InputError(f"universe {self.name}: its data has no truth (the file names no truth graph), "
                             f"so there is nothing to score against; give one as [params] truth")
        if self.table_graph is not None:
            return self.table_graph.copy()
        index = {v.name: i for i, v in enumerate(self.variables)}
        adj = np.zeros((len(index), len(index)), dtype=np.int8)
        for v in self.variables:
            for p in v.parents:
                adj[index[p], index[v.name]] = 1
        return adj

    def true_adjacency(self) -> np.ndarray:
        """The true DAG over the observed columns, hidden variables marginalised out.

        ``i -> j`` when observed i causes observed j directly, or through a directed path whose
        inner nodes are all hidden. A hidden common cause adds no directed edge.
        """
        full = self.full_adjacency()
        hidden = [i for i, v in enumerate(self.variables) if v.hidden]
        reach = full.astype(bool)
        for h in hidden:  # paths through hidden nodes only, one hidden node at a time
            reach |= np.outer(reach[:, h], reach[h, :])
        keep = [i for i, v in enumerate(self.variables) if not v.hidden]
        out = reach[np.ix_(keep, keep)].astype(np.int8)
        np.fill_diagonal(out, 0)
        return out

    def hidden_confounders(self) -> dict[str, list[str]]:
        """Each hidden variable that is a common cause of two or more observed ones, with them.

        Hidden H confounds observed X and Y when directed paths H -> ... -> X and H -> ... -> Y
        have only hidden inner nodes: then X and Y share a cause that ``true_adjacency`` does not
        show, and p(y | do(x)) differs from what adjusting for X's parents in that graph gives.
        """
        full = self.full_adjacency().astype(bool)
        hidden = [i for i, v in enumerate(self.variables) if v.hidden]
        via_hidden = full.copy()
        for h in hidden:  # reach through hidden inner nodes only, one hidden node at a time
            via_hidden |= np.outer(via_hidden[:, h], via_hidden[h, :])
        out = {}
        for h in hidden:
            children = [v.name for j, v in enumerate(self.variables) if not v.hidden and via_hidden[h, j]]
            if len(children) >= 2:
                out[self.variables[h].name] = children
        return out

    def true_graph(self) -> nx.DiGraph:
        """The true DAG over the observed columns as a networkx DiGraph."""
        adj, names = self.true_adjacency(), self.observed
        g = nx.DiGraph()
        g.add_nodes_from(names)
        g.add_edges_from((names[i], names[j]) for i, j in zip(*np.nonzero(adj)))
        return g

    def sample(self, n: int, seed: data.SeedLike = None, do: dict[str, float] | None = None) -> pd.DataFrame:
        """Draw n rows of the observed columns, optionally under the intervention ``do``.

        Variables are drawn in topological order; ``do={"texture": 1}`` sets texture to 1 in
        every row and ignores its mechanism, as the robot does by choosing the object it
        pushes. Rows drawn under an intervention carry the mark column ``_do`` ("texture=1").
        """
        self.check_samples(n)
        r = data.rng(seed)
        do = dict(do or {})
        for name, value in do.items():
            self._check_do(name, value)
        if self.table is not None:
            if do:
                raise InputError(f"universe {self.name}: real data cannot be sampled under do()")
            return self.table.iloc[np.sort(r.choice(len(self.table), n, replace=False))].reset_index(drop=True)
        values: dict[str, np.ndarray] = {}
        for name in self.order:
            v = self.variable(name)
            values[name] = np.full(n, do[name]) if name in do else _draw(v, values, r, n)
        df = pd.DataFrame({v.name: values[v.name].astype(np.float64 if v.kind == "continuous" else np.int64)
                           for v in self.variables if not v.hidden})
        if do:
            df["_do"] = ",".join(f"{k}={v:g}" for k, v in do.items())
        return df

    def check_samples(self, n: Any, where: str = "samples") -> None:
        """Raise an InputError naming ``where`` unless n rows can be drawn: a positive integer,
        within a real data table's rows, and within the memory limit of ``data.check_cells``."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError(f"universe {self.name}: {where} must be a positive integer, got {n!r}")
        if self.table is not None and n > len(self.table):
            raise InputError(f"universe {self.name}: {where} {n}: asked for {n} rows, the data has {len(self.table)}")
        data.check_cells(int(n), len(self.variables), f"universe {self.name}: {where} {n}")

    def _check_do(self, name: str, value: float) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not np.isfinite(value):
            raise InputError(f"--do {name}={value}: expected a finite number")
        v = self.variable(name)
        if v.hidden:
            raise InputError(f"--do {name}: {name!r} is hidden; only observed variables can be set")
        if v.kind != "continuous" and (value != int(value) or not 0 <= value < v.levels):
            raise InputError(f"--do {name}={value:g}: expected a level in 0..{v.levels - 1}")

    def probability(self, target: str, rows: pd.DataFrame) -> np.ndarray:
        """P(target = 1 | the row's other observed values), under the true mechanism.

        When every parent of ``target`` is observed this is the mechanism's own P(1 | parents).
        Otherwise (a hidden parent) it is estimated once from 200,000 seeded draws, as the
        frequency of target = 1 within each combination of the other observed discrete values.
        """
        v = self.variable(target)
        if v.kind != "binary" or v.mechanism is None:
            raise InputError(f"universe {self.name}: {target!r} is not a binary variable with a mechanism")
        hidden = {u.name for u in self.variables if u.hidden}
        if not set(v.parents) & hidden:
            return v.mechanism.p_one(rows[v.parents].to_numpy(dtype=float))
        cond = [c for c in self.observed if c != target]
        if any(self.kinds[c] == "continuous" for c in cond):
            raise InputError(f"universe {self.name}: P({target} | ...) with a hidden parent needs discrete features")
        big = self.sample(200_000, np.random.SeedSequence(0))
        table = big.groupby(cond)[target].mean()
        keys = pd.MultiIndex.from_frame(rows[cond]) if len(cond) > 1 else rows[cond[0]]
        return table.reindex(keys).fillna(0.5).to_numpy()


def parse_do(text: str, where: str = "--do") -> dict[str, float]:
    """Parse interventions ``VAR=VALUE[,VAR=VALUE]``: each variable once, each value a finite
    number (the universe checks names and levels when it samples)."""
    out: dict[str, float] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, value = (part.strip() for part in item.partition("="))
        if not sep or not name:
            raise InputError(f"{where}: expected key=value, got {item!r}")
        if name in out:
            raise InputError(f"{where}: {name!r} is set twice; give each variable once")
        try:
            number = float(value)
        except ValueError:
            raise InputError(f"{where} {item}: expected a number, got {value!r}") from None
        if not np.isfinite(number):
            raise InputError(f"{where} {item}: expected a finite number")
        out[name] = number
    return out


def _draw(v: Variable, values: dict[str, np.ndarray], r: np.random.Generator, n: int) -> np.ndarray:
    """Draw one variable given the values of its parents already drawn."""
    m = v.mechanism
    if m is None:
        if v.kind == "continuous":
            d = dict(v.distribution or {"kind": "uniform"})
            return DISTRIBUTIONS[d.pop("kind")](r, n, **d)
        if v.probs is None:
            return r.integers(0, v.levels, n)
        return r.choice(v.levels, size=n, p=v.probs)
    P = np.column_stack([values[p] for p in m.parents]).astype(float) if m.parents else np.zeros((n, 0))
    if v.kind == "continuous":
        noise = m.noise
        if isinstance(noise, dict):
            d = dict(noise)
            eps = DISTRIBUTIONS[d.pop("kind")](r, n, **d)
        else:
            eps = r.normal(0.0, float(noise), n) if noise else np.zeros(n)
        return m.score(P) + eps
    if m.kind == "cpt":
        return cpt.draw(m.table, P.astype(np.intp), r)
    if m.kind == "logistic":
        out = (r.random(n) < 1.0 / (1.0 + np.exp(-m.score(P)))).astype(np.int64)
    elif m.kind == "threshold":
        out = (m.score(P) > m.threshold).astype(np.int64)
    else:
        out = LOGIC[m.kind](P).astype(np.int64)
    if m.flip:
        out = out ^ (r.random(n) < m.flip)
    return out
