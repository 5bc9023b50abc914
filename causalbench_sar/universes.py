"""The universe registry: small causal worlds described by TOML files in ``universes/``.

A universe file gives a name, a description, the paper figure it reproduces (if any), default
parameters, and its variables. Each variable has a ``kind`` (binary, categorical or continuous),
``levels`` or a root ``distribution``, may be ``hidden``, and, unless it is a root, a
``mechanism`` from a fixed set:

=================  ===========================================================  ==========
mechanism kind     value                                                        outcome
=================  ===========================================================  ==========
copy, not          the single parent, or 1 - parent                             binary
and, or, xor       logical function of binary parents                           binary
threshold          1[w . parents + bias > threshold]                            binary
logistic           Bernoulli(sigmoid(w . parents + bias))                       binary
linear-gaussian    w . parents + bias + noise (std ``noise``, or a distribution) continuous
cpt                a draw from ``table``'s row for the parents' levels (``cpt``)  binary or categorical
=================  ===========================================================  ==========

Binary outcomes of the logic and scored kinds take ``flip``: the probability the value is
inverted. A ``cpt`` mechanism's ``table`` holds P(value | parents) for every configuration of
its discrete parents (shape and row order in ``cpt``'s docstring). The true DAG is derived
from the mechanisms' parents and is never written twice. A string ``"$name"`` in a field is
replaced by the parameter ``name``. Families whose variable list depends on their parameters
(``paper-scaling``, ``er-linear``) and real data (``sachs``) name a builder in ``family``
(``families.FAMILIES``).

Wherever a universe name goes (``get``, ``from_spec``, every ``--universe``), a path to a
universe file goes too: a name ending in ``.toml`` or holding a ``/``. Such a universe's
``name`` is the file's absolute path, so ``get(u.name)`` finds it again in worker processes
and reports; its random streams are keyed by the name it declares and, for the files a family reads (a
dataset's data), their contents (``seed_name``, ``stream_keys``), so moving the files keeps their data.
"""
from __future__ import annotations

import functools
import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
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
TOP_FIELDS = ("name", "description", "figure", "reference", "family", "params", "variables")
VARIABLE_FIELDS = ("name", "kind", "levels", "probs", "p", "distribution", "hidden", "mechanism")
VALIDATE_ROWS = 20  # rows ``validate_file`` draws, so that errors of sampling show at validation


def universe_dir() -> Path:
    """Where the universe files are: ``universes/`` of a checkout, or the copy inside the wheel."""
    checkout = Path(__file__).resolve().parent.parent / "universes"
    if checkout.is_dir():
        return checkout
    return Path(str(resources.files(__package__) / "_universes"))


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


# -- reading and validating universe files ---------------------------------------------------

def _substitute(value: Any, params: dict[str, Any], where: str) -> Any:
    """Replace ``"$name"`` strings by parameter values, recursively."""
    if isinstance(value, str) and value.startswith("$"):
        if value[1:] not in params:
            raise InputError(f"{where}: refers to unknown parameter {value!r}")
        return params[value[1:]]
    if isinstance(value, dict):
        return {k: _substitute(v, params, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, params, f"{where}[{i}]") for i, v in enumerate(value)]
    return value


def _need(table: dict, key: str, where: str) -> Any:
    if key not in table:
        raise InputError(f"{where}: missing field {key!r}")
    return table[key]


def _table(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"{where}: expected a table, got {value!r}")
    return value


def _known_fields(table: dict, known: tuple[str, ...], where: str, what: str) -> None:
    unknown = [k for k in table if k not in known]
    if unknown:
        raise InputError(f"{where}.{unknown[0]}: not a field of {what}; expected one of {list(known)}")


def _article(word: str) -> str:
    return "an" if word[0] in "aeiou" else "a"


def _number(value: Any, where: str) -> float:
    """A finite real number (a bool is not one), or an InputError naming the field."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _probability(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
        raise InputError(f"{where}: expected a probability in [0, 1], got {value!r}")
    return float(value)


def _distribution(spec: Any, where: str) -> dict:
    if not isinstance(spec, dict) or spec.get("kind") not in DISTRIBUTIONS:
        raise InputError(f"{where}: expected a table with kind one of {list(DISTRIBUTIONS)}")
    args = DISTRIBUTION_ARGS[spec["kind"]]
    _known_fields(spec, ("kind", *args), where, f"{_article(spec['kind'])} {spec['kind']} distribution")
    for key in args:
        if key in spec and _number(spec[key], f"{where}.{key}") < 0 and key in SCALES:
            raise InputError(f"{where}.{key}: expected a number >= 0, got {spec[key]!r}")
    return spec


def _variable(raw: Any, where: str) -> Variable:
    raw = _table(raw, where)
    name = _need(raw, "name", where)
    if not isinstance(name, str) or not name:
        raise InputError(f"{where}.name: expected a non-empty string, got {name!r}")
    _known_fields(raw, VARIABLE_FIELDS, where, "a variable")
    kind = _need(raw, "kind", where)
    if kind not in KINDS:
        raise InputError(f"{where}.kind: unknown kind {kind!r}; expected one of {list(KINDS)}")
    levels = 2 if kind == "binary" else raw.get("levels")
    if kind == "categorical" and (not isinstance(levels, int) or isinstance(levels, bool) or levels < 2):
        raise InputError(f"{where}.levels: expected an integer >= 2 for a categorical variable, got {levels!r}")
    if kind == "categorical" and levels > MAX_LEVELS:
        raise InputError(f"{where}.levels: {levels} levels, more than the limit of {MAX_LEVELS} (a learner "
                         "one-hot encodes a categorical, one column per level)")
    if kind == "continuous":
        levels = None
    probs = raw.get("probs")
    if probs is not None and not isinstance(probs, list):
        raise InputError(f"{where}.probs: expected a list of probabilities, got {probs!r}")
    if "p" in raw:
        if kind != "binary":
            raise InputError(f"{where}.p: only a binary variable takes p")
        p = _probability(raw["p"], f"{where}.p")
        probs = [1 - p, p]
    if probs is not None:
        probs = [_probability(x, f"{where}.probs[{i}]") for i, x in enumerate(probs)]
        if len(probs) != levels or abs(sum(probs) - 1) > 1e-9:
            raise InputError(f"{where}.probs: expected {levels} probabilities summing to 1, got {probs}")
    dist = _distribution(raw["distribution"], f"{where}.distribution") if "distribution" in raw else None
    mech = None
    if "mechanism" in raw:
        mw = f"{where}.mechanism"
        m = _table(raw["mechanism"], mw)
        mkind = _need(m, "kind", mw)
        if mkind not in MECHANISMS:
            raise InputError(f"{mw}.kind: unknown mechanism {mkind!r}; expected one of {list(MECHANISMS)}")
        _known_fields(m, _mechanism_fields(mkind), mw, f"{_article(mkind)} {mkind} mechanism")
        parents = _need(m, "parents", mw)
        if not isinstance(parents, list) or not all(isinstance(p, str) for p in parents):
            raise InputError(f"{mw}.parents: expected a list of variable names, got {parents!r}")
        if mkind in ("copy", "not") and len(parents) != 1:
            raise InputError(f"{mw}.parents: {mkind} takes exactly one parent, got {parents}")
        if (mkind == "linear-gaussian") != (kind == "continuous"):
            raise InputError(f"{mw}.kind: {mkind} cannot give a {kind} variable")
        weights = m.get("weights", [1.0] * len(parents))
        if not isinstance(weights, list) or len(weights) != len(parents):
            raise InputError(f"{mw}.weights: expected a list of {len(parents)} numbers, one per parent, got {weights!r}")
        weights = [_number(w, f"{mw}.weights[{i}]") for i, w in enumerate(weights)]
        noise = m.get("noise", 0.0)
        if isinstance(noise, dict):
            _distribution(noise, f"{mw}.noise")
        elif isinstance(noise, bool) or not isinstance(noise, (int, float)) or not 0 <= noise < math.inf:
            raise InputError(f"{mw}.noise: expected a scale >= 0 or a distribution table, got {noise!r}")
        mech = Mechanism(kind=mkind, parents=parents, weights=weights, bias=_number(m.get("bias", 0.0), f"{mw}.bias"),
                         threshold=_number(m.get("threshold", 0.0), f"{mw}.threshold"),
                         flip=_probability(m.get("flip", 0.0), f"{mw}.flip"), noise=noise,
                         table=_need(m, "table", mw) if mkind == "cpt" else None)  # checked by _order
    hidden = raw.get("hidden", False)
    if not isinstance(hidden, bool):
        raise InputError(f"{where}.hidden: expected true or false, got {hidden!r}")
    return Variable(name=name, kind=kind, levels=levels, probs=probs, distribution=dist, hidden=hidden,
                    mechanism=mech)


def _mechanism_fields(kind: str) -> tuple[str, ...]:
    """The fields a mechanism of ``kind`` reads; any other field is a mistake worth naming."""
    fields = ("kind", "parents")
    if kind == "cpt":
        return fields + ("table",)
    if kind in SCORED:
        fields += ("weights", "bias")
    if kind == "threshold":
        fields += ("threshold",)
    return fields + (("noise",) if kind == "linear-gaussian" else ("flip",))


def _order(variables: list[Variable], where: str) -> list[str]:
    """Check names, parents and cpt tables (made arrays of their parents' levels by
    ``cpt.check_table``); a topological order of the names (or an error naming the cycle)."""
    by_name: dict[str, Variable] = {}
    for i, v in enumerate(variables):
        if v.name in by_name:
            raise InputError(f"{where}.variables[{i}].name: duplicate name {v.name!r}")
        by_name[v.name] = v
    g = nx.DiGraph()
    g.add_nodes_from(by_name)
    for i, v in enumerate(variables):
        for p in v.parents:
            if p not in by_name:
                raise InputError(f"{where}.variables[{i}].mechanism.parents: unknown variable {p!r}")
            if by_name[p].kind == "continuous" and v.mechanism.kind in LOGIC:
                raise InputError(f"{where}.variables[{i}].mechanism: {v.mechanism.kind} needs binary parents, "
                                 f"{p!r} is continuous")
            g.add_edge(p, v.name)
        if v.mechanism is not None and v.mechanism.kind == "cpt":
            mw = f"{where}.variables[{i}].mechanism"
            continuous = [p for p in v.parents if by_name[p].kind == "continuous"]
            if continuous:
                raise InputError(f"{mw}: cpt needs discrete parents, {continuous[0]!r} is continuous")
            v.mechanism.table = cpt.check_table(v.mechanism.table, [by_name[p].levels for p in v.parents],
                                                v.levels, f"{mw}.table")
    try:
        cycle = nx.find_cycle(g)
        raise InputError(f"{where}.variables: cycle {' -> '.join([e[0] for e in cycle] + [cycle[0][0]])}")
    except nx.NetworkXNoCycle:
        pass
    rank = {name: i for i, name in enumerate(by_name)}
    return list(nx.lexicographical_topological_sort(g, key=rank.get))


def build(raw: dict, params: dict[str, Any] | None = None, where: str = "universe",
          folder: Path | None = None) -> Universe:
    """A Universe from a parsed universe table and parameter overrides, validated. A family's
    file parameters (``families.PATHS``) given as relative paths are read from ``folder``, the
    universe file's folder (by default the working directory)."""
    raw = _table(raw, where)
    for key in ("name", "description"):
        if not isinstance(_need(raw, key, where), str):
            raise InputError(f"{where}.{key}: expected a string, got {raw[key]!r}")
    if not isinstance(raw.get("reference", ""), str):
        raise InputError(f"{where}.reference: expected a string, got {raw['reference']!r}")
    _known_fields(raw, TOP_FIELDS, where, "a universe file")
    defaults = dict(_table(raw.get("params", {}), f"{where}.params"))
    params = dict(params or {})
    for key in params:
        if key not in defaults:
            raise InputError(f"universe {raw['name']}: no parameter {key!r}; expected one of {list(defaults) or 'none'}")
    params = {**defaults, **params}
    raw = dict(raw)
    family = raw.get("family")
    if family is not None:
        from .families import FAMILIES  # the builders import this module's limits

        if family not in FAMILIES:
            raise InputError(f"{where}.family: unknown family {family!r}; expected one of {list(FAMILIES)}")
        raw = {**raw, **FAMILIES[family]({**params, **_file_params(family, params, folder)},
                                          f"universe {raw['name']}")}
    table = raw.pop("table", None)
    table_graph = raw.pop("table_graph", None)
    raw_vars = _substitute(_need(raw, "variables", where), params, f"{where}.variables")
    if not isinstance(raw_vars, list) or not raw_vars:
        raise InputError(f"{where}.variables: expected a non-empty list of variable tables")
    if len(raw_vars) > MAX_VARIABLES:
        raise InputError(f"{where}.variables: {len(raw_vars)} variables, more than the limit of {MAX_VARIABLES}")
    variables = [_variable(v, f"{where}.variables[{i}]") for i, v in enumerate(raw_vars)]
    if all(v.hidden for v in variables):
        raise InputError(f"{where}.variables: every variable is hidden; a universe needs at least one observed "
                         "variable (its data has one column per observed variable)")
    order = _order(variables, where) if table_graph is None else [v.name for v in variables]
    return Universe(name=raw["name"], description=raw["description"], variables=variables, params=params,
                    figure=raw.get("figure"), reference=raw.get("reference", ""), source=where, table=table,
                    table_graph=table_graph, order=order, has_truth=table is None or table_graph is not None)


def _file_params(family: str, params: dict[str, Any], folder: Path | None) -> dict[str, str]:
    """The parameters naming files that ``family`` reads (``families.PATHS``), each as the path
    it is read from: a relative one from ``folder`` (by default the working directory)."""
    from .families import PATHS

    return {k: str(Path(folder or ".") / Path(v).expanduser()) for k, v in params.items()
            if k in PATHS.get(family, ()) and isinstance(v, str) and v}


def is_file_name(name: str) -> bool:
    """Whether a universe name is a path to a universe file (it ends in .toml or holds a /)."""
    return name.endswith(".toml") or "/" in name


def absolute_spec(spec: str) -> str:
    """A spec ``NAME[:k=v,...]`` whose name, when it is a universe file, is made an absolute
    path (so that a run resumed, reported or evaluated from another folder finds the file);
    other specs come back as they are."""
    name, sep, rest = spec.partition(":")
    if not is_file_name(name.strip()):
        return spec
    return str(Path(name.strip()).expanduser().resolve()) + sep + rest


def load_file(path: str | Path, **params: Any) -> Universe:
    """Read and validate one universe file; every error names the file and the field."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory; expected a universe .toml file") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file; expected a universe .toml file (UTF-8 TOML)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    return build(raw, params, where=str(path), folder=path.parent)


def validate_file(path: str | Path, **params: Any) -> Universe:
    """Read a universe file as ``load_file`` does, then draw a few rows and compute its true
    graph, so that a value only sampling would trip over is reported now, naming the file."""
    u = load_file(path, **params)
    try:
        u.sample(min(VALIDATE_ROWS, len(u.table)) if u.table is not None else VALIDATE_ROWS, 0)
        if u.has_truth:
            u.true_adjacency()
    except InputError:
        raise
    except (TypeError, ValueError, ArithmeticError) as exc:
        raise InputError(f"{path}: drawing {VALIDATE_ROWS} rows failed: {type(exc).__name__}: "
                         f"{' '.join(str(exc).split())}") from None
    return u


@functools.lru_cache(maxsize=1)
def _files() -> dict[str, Path]:
    out = {}
    for path in sorted(universe_dir().glob("*.toml")):
        out[tomllib.loads(path.read_text()).get("name", path.stem)] = path
    return out


def names() -> list[str]:
    """Every universe name in the registry."""
    return list(_files())


def get(name: str, **params: Any) -> Universe:
    """A universe by name with parameter overrides (``get("paper-2var-connected", flip=0.1)``),
    or from a universe file (``get("./my-world.toml", flip=0.1)``), named by its absolute path."""
    if is_file_name(name):
        u = load_file(absolute_spec(name), **params)
        u.name = absolute_spec(name)
        return u
    if name not in _files():
        raise InputError(f"unknown universe {name!r}; expected one of: {', '.join(_files())}, "
                         f"or a path to a universe .toml file")
    return load_file(_files()[name], **params)


@functools.lru_cache(maxsize=64)
def _declared(name: str) -> tuple[str, str | None, Path | None]:
    """A universe's declared name, family and folder (None for a name outside the registry)."""
    path = Path(name) if is_file_name(name) else _files().get(name)
    if path is None:
        return name, None, None
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    return str(_need(raw, "name", name)) if is_file_name(name) else name, raw.get("family"), path.parent


def seed_name(name: str) -> str:
    """The name a universe's random streams are keyed by (``data.cell_seed``): a registry name as it
    is, and for a universe file the ``name`` it declares, not its path, so that moving or copying
    the file keeps its data (and a copy of a registry file draws the registry world's data)."""
    return _declared(name)[0]


def stream_keys(name: str, params: dict[str, Any] | str) -> tuple[str, dict[str, Any] | str]:
    """The keys a universe's random streams are drawn by, ``data.cell_seed(root, tag,
    *stream_keys(name, params), ...)``: its ``seed_name`` and its resolved parameters (a dict, or
    their JSON text), in which every file the family reads (``families.PATHS``: a dataset's data
    and truth) is named by the SHA-256 of its bytes (``data.file_digest``) instead of its path.
    The data, not where it lies, fixes the streams: moving, renaming or copying the files (with
    their universe file or apart, run from any folder) keeps every subsample and fit, and an
    edited data file draws new ones. The declared name stays a key, as for every universe, so two
    universes over one file draw independent streams. Parameters naming no file come back as they
    are (so other universes keep their streams)."""
    declared, family, folder = _declared(name)
    values = json.loads(params) if isinstance(params, str) else params
    files = _file_params(family, values, folder) if family is not None else {}
    if not files:
        return declared, params
    return declared, {**values, **{k: "sha256:" + data.file_digest(p) for k, p in files.items()}}


def from_spec(spec: str) -> Universe:
    """A universe from a command-line spec ``NAME:key=value,...``."""
    from .params import parse_spec

    name, params = parse_spec(spec)
    return get(name, **params)
