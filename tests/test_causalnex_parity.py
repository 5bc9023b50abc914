"""Parity with the paper's learner: our notears-lasso against CausalNex from_pandas_lasso.

200 datasets from the five paper worlds (40 each, n cycling through 1..30, or 2..30 while
notears-lasso's ``min_rows`` is 2) are fitted by both with the paper's parameters, CausalNex in
one worker call.

Where two columns are identical (always so for movability = texture without flips) the problem
is symmetric under swapping them: from W = 0 exact arithmetic keeps w_ij = w_ji, and only
rounding decides whether and which way an optimiser leaves that saddle. CausalNex does not agree
with itself there: refitted with the columns in reverse order, it returned the same graph on only
33 of the 80 datasets of the two worlds with movability = texture (and on all 112 well-posed
ones). Exact parity is therefore required on the well-posed datasets (no two columns equal). On
the symmetric ones what can match is how often the saddle is left at all (notears-lasso starts
from an asymmetry of rounding size for that; see learners/notears.py): the number of twin-column
datasets where the texture-movability edge is found, either way, must lie between half and one
and a half times CausalNex's. Which datasets leave the saddle is chaotic in the size of the
asymmetry (32 to 66 of these 96 for sizes of 1 to 5 units of rounding), so the band is wide; it
fails when the saddle is never left (3 of 96 without the tie-break) or nearly always.
"""
from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

from causalbench_sar import data, universes
from causalbench_sar.learners import NotConvergedWarning, get
from causalbench_sar.learners.causalnex_peer import CausalNexPeer

PAPER = {"w_threshold": 0.8, "beta": 0.01, "max_iter": 50}
WORLDS = ("paper-2var-connected", "paper-2var-independent", "paper-3var-one-parent",
          "paper-3var-two-parents", "paper-3var-independent")
PER_WORLD = 40


def paper_datasets(min_rows: int) -> list[tuple[str, np.ndarray]]:
    """(world, data) pairs: 40 per world, the k-th with n cycling through min_rows..30."""
    out = []
    for world in WORLDS:
        u = universes.get(world)
        for k in range(PER_WORLD):
            n = min_rows + k % (31 - min_rows)
            frame = u.sample(n, seed=data.cell_seed(42, "parity", world, k))
            out.append((world, frame.to_numpy(dtype=np.float64)))
    return out


def has_twin_columns(X: np.ndarray) -> bool:
    """Whether two columns of X are identical (the symmetric, rounding-decided case)."""
    d = X.shape[1]
    return any(np.array_equal(X[:, i], X[:, j]) for i in range(d) for j in range(i + 1, d))


def edge_found(A: np.ndarray) -> bool:
    """Whether the first and last columns (texture and movability) are joined either way."""
    return bool(A[0, -1] or A[-1, 0])


@pytest.mark.slow
@pytest.mark.causalnex
@pytest.mark.filterwarnings("ignore", category=NotConvergedWarning)
@pytest.mark.skipif(not CausalNexPeer().available(),
                    reason="CausalNex venv .venv-causalnex missing: run make causalnex-venv")
def test_notears_lasso_matches_causalnex_on_paper_worlds():
    learner = get("notears-lasso", **PAPER)
    cases = paper_datasets(learner.min_rows)
    theirs = [f["adjacency"] for f in
              CausalNexPeer().fit_many([X for _, X in cases], None, "from_pandas_lasso", PAPER)]

    # Ours, batched: fit_many takes datasets of one shape, so group by (world, n).
    groups: dict[tuple[str, int], list[int]] = defaultdict(list)
    for i, (world, X) in enumerate(cases):
        groups[(world, X.shape[0])].append(i)
    ours: list[np.ndarray] = [np.empty(0)] * len(cases)
    for indices in groups.values():
        for i, model in zip(indices, learner.fit_many([cases[i][1] for i in indices])):
            ours[i] = model.adjacency_

    same = np.array([np.array_equal(a, t) for a, t in zip(ours, theirs)])
    twin = np.array([has_twin_columns(X) for _, X in cases])
    found = {who: sum(edge_found(A) for A, t in zip(graphs, twin) if t)
             for who, graphs in (("ours", ours), ("CausalNex", theirs))}
    print(f"\nnotears-lasso vs CausalNex from_pandas_lasso, identical graphs: "
          f"{same.sum()}/{same.size} datasets ({same.mean():.1%}); "
          f"well-posed {same[~twin].sum()}/{(~twin).sum()} ({same[~twin].mean():.1%}); "
          f"twin-column {same[twin].sum()}/{twin.sum()}, texture-movability edge found there by "
          f"ours {found['ours']} and CausalNex {found['CausalNex']}")
    assert (~twin).sum() >= 100  # the gate below must rest on enough datasets
    assert same[~twin].mean() >= 0.95
    assert 0.5 * found["CausalNex"] <= found["ours"] <= 1.5 * found["CausalNex"]
