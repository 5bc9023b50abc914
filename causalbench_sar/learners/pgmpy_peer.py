"""Hill climbing from pgmpy as a peer: "hc" (``pgmpy.causal_discovery.HillClimbSearch``).

pgmpy is the project's BIF reader (``networks``) and a dependency; it is imported inside the fit,
so listing the bank does not import it. The search runs on the non-constant columns (the shared
peer base, ``causallearn_peer._CausalLearnPeer``) and returns the CPDAG of the DAG it finds
(``output = "CPDAG"``, undirected edges both ways): its scores are score-equivalent, so a DAG's
orientations within its equivalence class are arbitrary and are not scored.
"""
from __future__ import annotations

import warnings
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from ..errors import InputError
from .base import check_int, check_number
from .causallearn_peer import _CausalLearnPeer

SCORES = ("bdeu", "bic-d", "bic-g")  # discrete BDeu and BIC, linear-Gaussian BIC
DISCRETE_SCORES = ("bdeu", "bic-d")
MAX_STATES = 64  # distinct values a column may have under a discrete score (more: it is not discrete data)


class HillClimb(_CausalLearnPeer):
    """Greedy hill climbing over DAGs with a tabu list (Koller and Friedman 2009, section 18.4.3;
    bnlearn's ``hc``/``tabu``), by pgmpy.

    From the empty graph, apply the single edge addition, deletion or reversal that raises the
    decomposable score most, keeping the last ``tabu_length`` changes from being undone, until
    no change raises it by ``epsilon`` or ``max_iter`` changes are made; ``max_indegree`` caps
    the parents of a node (None: no cap). Scores: ``bdeu`` (Heckerman, Geiger and Chickering
    1995: the marginal likelihood under a Dirichlet prior of ``equivalent_sample_size`` spread
    uniformly over each node's r_i * q_i cells), ``bic-d`` (log-likelihood - (log n / 2) * free
    parameters, discrete; the default, as bnlearn's) and ``bic-g`` (linear-Gaussian).

    Discrete scores read each column's distinct values as its levels (in sorted order, so
    standardised codes work too). ``levels`` declares a column's number of levels (a sweep fills
    it in from the universe), so a level that a small sample never shows still counts in BDeu's
    r_i and in BIC's parameter count; without it a column has the levels its data show.

    Forbidden edges go to pgmpy's ``ExpertKnowledge``; required edges need
    ``constraints=posthoc`` (added after the search, as for ges).

    pgmpy's search iterates sets of nodes, so with str node names its ties break by the process's
    hash seed (``PYTHONHASHSEED``): on asia at n = 2000, seeds 0 and 4 gave different graphs. The
    discrete scores therefore name nodes by position (ints hash alike in every process). ``bic-g``
    cannot: pgmpy's Gaussian score builds formulas from the names, so its ties may still follow
    the hash seed.
    """

    name: ClassVar[str] = "hc"
    description: ClassVar[str] = "hill climbing with a tabu list, BDeu/BIC, CPDAG, undirected edges both ways (pgmpy)"
    package: ClassVar[str] = "pgmpy"
    entry: ClassVar[tuple[str, str]] = ("pgmpy.causal_discovery", "HillClimbSearch")
    from_truth: ClassVar[tuple[str, ...]] = ("levels",)
    solver_constraints: ClassVar[frozenset[str]] = frozenset({"forbidden"})
    cannot_take: ClassVar[str] = "pgmpy's hill climbing is given forbidden edges only"

    def __init__(self, *, score: str = "bic-d", equivalent_sample_size: float = 10.0,
                 max_indegree: int | None = None, tabu_length: int = 100, epsilon: float = 1e-4,
                 max_iter: int = 1_000_000, levels: dict[str, int] | None = None, w_threshold: float = 0.0,
                 **common: Any) -> None:
        super().__init__(w_threshold=w_threshold, **common)
        if score not in SCORES:
            raise InputError(f"hc: score must be one of {', '.join(SCORES)}, got {score!r}")
        check_number("hc", "equivalent_sample_size", equivalent_sample_size, strict=True)
        if max_indegree is not None:
            check_int("hc", "max_indegree", max_indegree, 0)
        check_int("hc", "tabu_length", tabu_length, 0)
        check_number("hc", "epsilon", epsilon)
        check_int("hc", "max_iter", max_iter)
        if levels is not None and (not isinstance(levels, dict) or not all(
                isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in levels.values())):
            raise InputError(f"hc: levels must map column names to numbers of levels >= 1, got {levels!r}")
        self.score, self.equivalent_sample_size = score, float(equivalent_sample_size)
        self.max_indegree, self.tabu_length, self.epsilon, self.max_iter = max_indegree, tabu_length, epsilon, max_iter
        self.levels = levels

    def _prepare(self, X):
        arr, columns = super()._prepare(X)
        unknown = sorted(set(self.levels or {}) - set(columns))
        if unknown:
            raise InputError(f"hc: levels names {unknown[0]!r}, not a column of {columns}")
        self._declared = [(self.levels or {}).get(c, 0) for c in columns]
        return arr, columns

    def _frame(self, X: np.ndarray, columns: np.ndarray) -> tuple[pd.DataFrame, dict[str, list[int]] | None]:
        """The data as pgmpy takes it: categorical codes 0..r-1 per column under a discrete score,
        with r = max(declared levels, distinct values), and those state names; floats otherwise."""
        if self.score not in DISCRETE_SCORES:  # pgmpy's Gaussian score writes formulas: it needs str names
            return pd.DataFrame(X, columns=[f"X{i}" for i in range(X.shape[1])]), None
        names = list(range(X.shape[1]))  # ints: pgmpy iterates sets of nodes, and str hashes vary by process
        frame, states = {}, {}
        for j, name in enumerate(names):
            values, codes = np.unique(X[:, j], return_inverse=True)
            if len(values) > MAX_STATES:
                raise InputError(f"hc: score {self.score} needs discrete columns; column {int(columns[j])} has "
                                 f"{len(values)} distinct values (more than {MAX_STATES})")
            states[name] = list(range(max(len(values), self._declared[int(columns[j])])))
            frame[name] = pd.Categorical(codes, categories=states[name])
        return pd.DataFrame(frame), states

    def _search(self, X: np.ndarray, allowed: np.ndarray, required: np.ndarray,
                columns: np.ndarray) -> tuple[np.ndarray, int]:
        search = self._search_function()
        from pgmpy import structure_score
        from pgmpy.causal_discovery import ExpertKnowledge

        frame, states = self._frame(X, columns)
        names = list(frame.columns)
        if self.score == "bdeu":
            score = structure_score.BDeu(frame, equivalent_sample_size=self.equivalent_sample_size,
                                         state_names=states)
        elif self.score == "bic-d":
            score = structure_score.BIC(frame, state_names=states)
        else:
            score = structure_score.BICGauss(frame)
        forbidden = [(names[i], names[j]) for i, j in zip(*np.nonzero(~allowed)) if i != j]
        knowledge = ExpertKnowledge(forbidden_edges=forbidden)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fitted = search(scoring_method=score, tabu_length=self.tabu_length, max_indegree=self.max_indegree,
                            expert_knowledge=knowledge, return_type="pdag", epsilon=self.epsilon,
                            max_iter=self.max_iter, show_progress=False).fit(frame)
        return fitted.adjacency_matrix_.loc[names, names].to_numpy(dtype=np.float64), 0
