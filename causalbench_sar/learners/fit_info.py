"""What a fit reports and the rules every fit shares: ``FitInfo`` and ``NotConvergedWarning``,
BLAS held to one thread during a solve, and the acyclicity of a constrained graph (``dag_threshold``,
``REQUIRED_WEIGHT``). The interface that uses them is ``base.Learner``."""
from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from threadpoolctl import ThreadpoolController

from ..metrics import is_dag


@dataclass
class FitInfo:
    """What a fit reports about itself: iterations, final acyclicity h(W), convergence, time, and
    ``dag_threshold``: the threshold that was raised to make the graph a DAG (NaN when the
    learner's own ``w_threshold`` already gave one; see ``Learner._finish``)."""

    iterations: int = 0
    h: float = 0.0
    converged: bool = True
    seconds: float = 0.0
    dag_threshold: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        """The fields as a plain dict, for result rows."""
        return asdict(self)


_controller: tuple[int, ThreadpoolController] | None = None


def _blas_controller() -> ThreadpoolController:
    """The process's threadpool controller, built again only when a module was imported since.

    Building one rescans the loaded libraries (about 3 ms, reading /proc), far more than a small
    fit; a new BLAS is loaded only by an import, so the count of ``sys.modules`` tells when the
    cached one may be missing a library.
    """
    global _controller
    if _controller is None or _controller[0] != len(sys.modules):
        _controller = (len(sys.modules), ThreadpoolController())
    return _controller[1]


def one_blas_thread() -> Any:
    """A context that holds BLAS to one thread, restoring it on exit; every solve runs in it.

    Our matrices are d x d with small d, where BLAS threads only cost: on the shared 2-core
    machine under load, scipy's expm of a 3 x 3 matrix took 0.4-1.8 ms with two OpenBLAS threads
    and 17-56 us with one, and batched notears-lasso in the paper setting ran 3x faster.
    """
    return _blas_controller().limit(limits=1, user_api="blas")


def dag_threshold(weight: np.ndarray, required: np.ndarray) -> float:
    """The smallest t such that ``required | (weight >= t) & (weight > 0)`` is a DAG.

    ``weight`` holds the |W| of the edges kept so far (0 elsewhere); ``required`` (boolean) must
    be acyclic. Raising t only removes edges, so acyclicity is monotone in t and the answer is
    found by bisection over the distinct positive weights; when even the largest leaves a cycle
    (a cycle of equal weights), t is just above it and only the required edges stay.
    """
    values = np.unique(weight[weight > 0])
    lo, hi = 0, len(values)  # values[hi] would be the answer; hi == len means above them all
    while lo < hi:
        mid = (lo + hi) // 2
        if is_dag(required | (weight >= values[mid])):
            hi = mid
        else:
            lo = mid + 1
    return float(values[lo]) if lo < len(values) else float(np.nextafter(values[-1], np.inf))


REQUIRED_WEIGHT = 1.0
"""What a required edge i -> j adds to A[i, j] inside an acyclicity function of A = W o W (NOTEARS'
tr exp(A) - d, DAGMA's -log det(sI - A) + d log s): A + REQUIRED_WEIGHT * R with R the required
mask is acyclic exactly when W's edges together with the required ones are, so a solver that sees
it cannot end on a path that closes a cycle through a required edge (a reversed twin among them)."""


class NotConvergedWarning(UserWarning):
    """A fit stopped before meeting its tolerance; ``info_.converged`` is False."""
