"""The learner interface, in the scikit-learn manner.

A learner takes its parameters in ``__init__`` (validated there), ``fit(X)`` returns ``self``,
and learned state ends in ``_``: ``weights_`` (d x d, rows causes, columns effects),
``adjacency_`` (0/1), ``graph_`` (networkx DiGraph on the column names), ``info_`` (FitInfo).

Subclasses implement ``_solve(X, allowed) -> (W, FitInfo)`` on one centred-or-not float array,
and may override ``_solve_many`` to fit a batch of same-shape problems at once (``fit_many``). A
learner whose optimiser takes required edges lists "required" in ``solver_constraints`` and gets
their mask as a third argument, ``_solve(X, allowed, required)``; see ``Learner.constraints``.
The checks of parameters and data are in ``checks``, ``FitInfo`` and the acyclicity rules in
``fit_info`` (both re-exported here).
"""
from __future__ import annotations

import copy
import functools
import inspect
import math
import time
import warnings
from typing import Any, ClassVar, Sequence

import networkx as nx
import numpy as np

from ..errors import InputError
from ..metrics import is_dag
from .checks import check_data, check_finite, check_int, check_number, data_source
from .fit_info import REQUIRED_WEIGHT, FitInfo, NotConvergedWarning, dag_threshold, one_blas_thread

__all__ = ["REQUIRED_WEIGHT", "CONSTRAINT_MODES", "Edge", "FitInfo", "Learner", "NotConvergedWarning",
           "check_data", "check_finite", "check_int", "check_number", "dag_threshold", "one_blas_thread"]

Edge = tuple[str, str]
CONSTRAINT_MODES = ("solver", "posthoc")


@functools.cache
def _param_defaults(cls: type) -> dict[str, Any]:
    """``Learner.param_defaults`` of a class, read from its signatures once (a sweep asks per fit)."""
    out: dict[str, Any] = {}
    for klass in reversed(cls.__mro__):
        init = klass.__dict__.get("__init__")
        if init is None or klass is object:
            continue
        for p in inspect.signature(init).parameters.values():
            if p.kind is p.KEYWORD_ONLY:
                out[p.name] = p.default
    return out


class Learner:
    """Base class of every structure learner in the bank, and the contract of a plug-in learner.

    A plug-in (``-l ./file.py:Class``, ``-l module:Class``, an entry point of the group
    ``causalbench_sar.learners``; see ``learners.plugins``) is either

    - a subclass of this class: parameters are keyword-only ``__init__`` arguments passed on to
      ``super().__init__`` for the four shared ones, and it implements ``_solve(X, allowed) ->
      (W, FitInfo)`` (X an n x d float array, ``allowed`` the d x d mask of edges it may use, W
      d x d with rows causes); the graph is ``|W| >= w_threshold``, made a DAG as the bank's are;
    - or a plain class whose ``fit(X)`` (X a DataFrame of float64 columns named as the data's
      variables) sets ``adjacency_`` (d x d, 0/1, rows causes, columns effects, in the order of
      X's columns; a DataFrame or networkx graph on the variable names is also read) and
      optionally ``weights_`` (d x d, finite, used to rank edges for AUPR and by
      ``w_threshold``, default 0 for plain classes: keep every edge). ``adapter.PlainAdapter``
      wraps it, with the shared parameters applied to its output.

    For both: every ``__init__`` parameter has a default, whose type fixes how ``:k=v`` text is
    read (as for the bank); the output is declared by the class attribute ``output = "DAG"``
    (the default; a cyclic output is then a failed fit, not a repaired one, for a plain class)
    or ``"CPDAG"`` (undirected edges as both directions, scored by the CPDAG rule); a parameter
    ``seed`` or ``random_state`` gets the sweep's learner seed per cell, and two fits with the
    same seed must agree (``causalbench learners check`` runs these checks). Optional class
    attributes: ``description``, ``deterministic`` (default: False when it has a seed
    parameter), ``min_rows``, ``rejects_constant``, and a classmethod ``unavailable()``.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    # Whether repeated fits on the same data give the same result (restarts are then repeats).
    deterministic: ClassVar[bool] = True
    # Whether a constant column is a data error (it is for score-based learners that divide by
    # its variance; the paper's tiny samples often have one, so most learners accept it).
    rejects_constant: ClassVar[bool] = False
    # How many d x d float64 arrays a fit of d variables holds at its peak (W, |W|, the masks and
    # the graph here; a solver's work space in a subclass): ``check_size`` refuses a d whose
    # arrays would not fit in ``data.memory_limit()`` before the fit starts.
    square_arrays: ClassVar[int] = 4
    # A learner with one MLP per variable (a ``hidden`` parameter): how many d x d x hidden float64
    # arrays its fit holds at its peak (its first layers, their Adam or L-BFGS state and gradients),
    # in place of ``square_arrays``; 0 for the others.
    hidden_arrays: ClassVar[int] = 0
    # The fewest rows a fit accepts. One row says nothing about dependence, so it is an error,
    # except for learners that reproduce a reference that accepts it (the paper's sweeps start
    # at n = 1) and for the baselines compared with them.
    min_rows: ClassVar[int] = 2
    # Parameters that a sweep fills in from the true graph when they are left None (a baseline
    # such as ``random-true-density`` takes the truth's edge density, ``hc`` the columns' levels;
    # see ``fitting.FROM_TRUTH``).
    from_truth: ClassVar[tuple[str, ...]] = ()
    # What ``adjacency_`` is: "DAG" (made acyclic by ``_finish``), "CPDAG" (an equivalence
    # class, undirected edges as both directions, scored by the CPDAG rule of metrics.evaluate),
    # or "PAG" (a partial ancestral graph; its endpoint marks in ``marks_``, see orientation.py).
    output: ClassVar[str] = "DAG"
    # The parameter a sweep sets to the per-cell learner seed (when not ``deterministic``).
    seed_param: ClassVar[str] = "seed"
    # Where the class comes from, for ``learners list`` (a plug-in's file, module or distribution).
    source: ClassVar[str] = "bank"
    # The constraints the optimiser itself takes ("forbidden", "required"); with the default
    # ``constraints="solver"`` any other is refused, in one line ending with ``cannot_take``.
    solver_constraints: ClassVar[frozenset[str]] = frozenset()
    cannot_take: ClassVar[str] = "its fit takes no constraints"

    def __init__(self, *, w_threshold: float = 0.3, standardize: bool = False,
                 forbidden_edges: Sequence[Edge] | None = None,
                 required_edges: Sequence[Edge] | None = None, constraints: str = "solver") -> None:
        """``constraints`` says where forbidden and required edges act: "solver" (the default) hands
        them to the optimiser, and refuses any that it cannot take (``solver_constraints``);
        "posthoc" fits without them, then drops the forbidden edges and adds the required ones
        (``_finish``), for every learner."""
        self.w_threshold = w_threshold
        self.standardize = standardize
        self.forbidden_edges = list(forbidden_edges or [])
        self.required_edges = list(required_edges or [])
        self.constraints = constraints
        check_number(self.name, "w_threshold", w_threshold)
        if constraints not in CONSTRAINT_MODES:
            raise InputError(f"{self.name}: constraints must be one of {', '.join(CONSTRAINT_MODES)}, "
                             f"got {constraints!r}")
        for kind, edges in (("forbidden", self.forbidden_edges), ("required", self.required_edges)):
            if constraints == "solver" and edges and kind not in self.solver_constraints:
                raise InputError(f"{self.name}: {kind}_edges cannot reach its solver ({self.cannot_take}); "
                                 "give constraints=posthoc to apply them after the fit")

    @classmethod
    def unavailable(cls) -> str:
        """Why this learner cannot run here (a missing optional package or venv), or "" when it can.

        A sweep asks before any cell runs, so that a missing peer is one error, not a failed row
        per cell."""
        return ""

    # -- parameters, as scikit-learn does them -------------------------------------------
    @classmethod
    def param_defaults(cls) -> dict[str, Any]:
        """Every constructor parameter and its default, across the class hierarchy."""
        return dict(_param_defaults(cls))

    def get_params(self) -> dict[str, Any]:
        """The current parameters, by name."""
        return {k: getattr(self, k) for k in self.param_defaults()}

    def __repr__(self) -> str:
        changed = {k: v for k, v in self.get_params().items() if v != self.param_defaults()[k]}
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in changed.items())})"

    # -- fitting --------------------------------------------------------------------------
    def _solve(self, X: np.ndarray, *masks: np.ndarray) -> tuple[np.ndarray, FitInfo]:
        """Estimate W from one data array; ``masks`` are ``allowed`` (``allowed[i, j]`` is False
        where i -> j is barred) and, when "required" is in ``solver_constraints``, ``required``."""
        raise NotImplementedError

    def _solve_many(self, Xs: list[np.ndarray], *masks: np.ndarray) -> list[tuple[np.ndarray, FitInfo]]:
        """Estimate W for many same-shape arrays; by default one at a time."""
        return [self._solve(X, *masks) for X in Xs]

    def _allowed(self, columns: list[str]) -> np.ndarray:
        """The d x d mask of edges the optimiser may use: no self-loops, no forbidden edges."""
        index = {c: i for i, c in enumerate(columns)}
        allowed = ~np.eye(len(columns), dtype=bool)
        for kind, edges in (("forbidden_edges", self.forbidden_edges),
                            ("required_edges", self.required_edges)):
            for a, b in edges:
                if a not in index or b not in index:
                    raise InputError(f"{self.name}: {kind} names {a!r}->{b!r}, not a column of {columns}")
        for a, b in self.forbidden_edges:
            allowed[index[a], index[b]] = False
        required = self._required(columns)
        if (required & ~allowed).any():
            i, j = np.argwhere(required & ~allowed)[0]
            raise InputError(f"{self.name}: {columns[i]!r}->{columns[j]!r} is both required and forbidden "
                             "(or a self-loop)")
        if self.output == "DAG" and not is_dag(required):
            raise InputError(f"{self.name}: required_edges form a cycle, so no DAG can hold them all")
        return allowed

    def _required(self, columns: list[str]) -> np.ndarray:
        """The d x d mask of required edges (names checked by ``_allowed``)."""
        index = {c: i for i, c in enumerate(columns)}
        required = np.zeros((len(columns), len(columns)), dtype=bool)
        for a, b in self.required_edges:
            required[index[a], index[b]] = True
        return required

    def _solver_masks(self, columns: list[str]) -> tuple[np.ndarray, ...]:
        """What ``_solve`` gets besides X: ``(allowed,)``, and the required mask too for a learner
        whose optimiser takes required edges; with ``constraints="posthoc"`` no constraint at all
        (only the diagonal barred, nothing required)."""
        allowed, required = self._allowed(columns), self._required(columns)
        if self.constraints == "posthoc":
            allowed, required = ~np.eye(len(columns), dtype=bool), np.zeros_like(required)
        return (allowed, required) if "required" in self.solver_constraints else (allowed,)

    def work_arrays(self, d: int) -> tuple[int, tuple[int, ...]]:
        """How many float64 arrays, and of which shape, a fit of ``d`` variables holds at its peak:
        ``square_arrays`` d x d ones, or ``hidden_arrays`` d x d x hidden ones for an MLP learner."""
        if self.hidden_arrays:
            return self.hidden_arrays, (d, d, int(getattr(self, "hidden")))
        return self.square_arrays, (d, d)

    def work_bytes(self, d: int) -> int:
        """The bytes of ``work_arrays(d)``: count x 8 x the product of the shape."""
        count, shape = self.work_arrays(d)
        return count * 8 * math.prod(shape)

    def check_size(self, d: int, where: str = "X") -> None:
        """Refuse ``d`` variables when the fit's work space (``work_bytes``) needs more than
        ``data.memory_limit()``, before it is allocated: an InputError naming ``where`` and the
        largest d that fits (found by bisection, the work space growing with d)."""
        from .. import data

        need, limit = self.work_bytes(d), data.memory_limit()
        if need > limit:
            low, high = 0, d  # work_bytes(low) <= limit < work_bytes(high)
            while high - low > 1:
                mid = (low + high) // 2
                low, high = (mid, high) if self.work_bytes(mid) <= limit else (low, mid)
            count, shape = self.work_arrays(d)
            kind = "matrices" if len(shape) == 2 else "arrays"
            raise InputError(f"{where}: {d} variables; {self.name} holds about {count} {' x '.join(map(str, shape))} "
                             f"{kind}, {need / 2**30:.3g} GiB, more than the limit of {limit / 2**30:.3g} GiB (half "
                             f"this machine's memory); it takes at most {low} variables")

    def _prepare(self, X: Any) -> tuple[np.ndarray, list[str]]:
        arr, columns = check_data(X, min_rows=self.min_rows)
        self.check_size(len(columns), data_source(X))
        sd = arr.std(axis=0)
        if self.rejects_constant and np.any(sd == 0):
            raise InputError(f"{data_source(X)}: column {columns[int(np.argmax(sd == 0))]!r} is constant")
        if self.standardize:
            arr = (arr - arr.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
        return arr, columns

    def _finish(self, W: np.ndarray, info: FitInfo, columns: list[str]) -> "Learner":
        """Set the learned attributes from W: threshold, add required edges, make a DAG, build
        the graph.

        The edges are the allowed entries with ``W != 0`` and ``|W| >= w_threshold`` (the rule of
        NOTEARS, CausalNex and DAGMA, which zero ``|W| < w_threshold``), plus the required ones.
        For a DAG learner whose graph still has a cycle, the threshold is raised to the smallest
        t for which ``required + {|W| >= t}`` is acyclic, as GOLEM's and DAGMA's reference code do
        (they drop the weakest edge until the graph is a DAG; here edges of equal |W| go
        together), and t is recorded in ``info_.dag_threshold``.
        """
        fitted = copy.copy(self)
        W = np.asarray(W, dtype=np.float64)
        allowed = self._allowed(columns)
        required = self._required(columns)
        weight = np.abs(W)
        kept = (W != 0) & (weight >= self.w_threshold) & allowed
        if self.output == "DAG" and not is_dag(kept | required):
            info.dag_threshold = dag_threshold(np.where(kept, weight, 0.0), required)
            kept &= weight >= info.dag_threshold
        adjacency = (kept | required).astype(np.int8)
        fitted.weights_ = W
        fitted.adjacency_ = adjacency
        fitted.columns_ = list(columns)
        fitted.info_ = info
        graph = nx.DiGraph()
        graph.add_nodes_from(columns)
        for i, j in zip(*np.nonzero(adjacency)):
            graph.add_edge(columns[i], columns[j], weight=float(W[i, j]))
        fitted.graph_ = graph
        if not info.converged:
            warnings.warn(f"{self.name} did not converge (h={info.h:.2e} after {info.iterations} iterations)",
                          NotConvergedWarning, stacklevel=3)
        return fitted

    def fit(self, X: Any) -> "Learner":
        """Learn a graph from X (rows samples, columns variables) and return self."""
        arr, columns = self._prepare(X)
        start = time.perf_counter()
        with one_blas_thread():
            W, info = self._solve(arr, *self._solver_masks(columns))
        info.seconds = time.perf_counter() - start
        fitted = self._finish(W, info, columns)
        self.__dict__.update(fitted.__dict__)
        return self

    def fit_many(self, Xs: Sequence[Any]) -> list["Learner"]:
        """Fit many datasets of one shape at once; returns one fitted copy per dataset, in order.

        ``info_.seconds`` of each copy is the batch's time divided by its size.
        """
        if not Xs:
            return []
        prepared = [self._prepare(X) for X in Xs]
        columns = prepared[0][1]
        shapes = {p[0].shape for p in prepared}
        if len(shapes) > 1:
            raise InputError(f"{self.name}.fit_many: datasets differ in shape: {sorted(shapes)}")
        start = time.perf_counter()
        with one_blas_thread():
            results = self._solve_many([p[0] for p in prepared], *self._solver_masks(columns))
        per_fit = (time.perf_counter() - start) / len(Xs)
        out = []
        for (W, info), (_, cols) in zip(results, prepared):
            info.seconds = per_fit
            out.append(self._finish(W, info, cols))
        return out
