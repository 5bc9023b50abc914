"""Worker that fits CausalNex NOTEARS on a batch of datasets; run by ``causalnex_peer``.

It runs in the CausalNex venv (numpy 1.23, pandas 1.5), so it imports only the standard library,
numpy, pandas and causalnex, never causalbench_sar. Usage::

    python _causalnex_worker.py DIR

``DIR/request.json`` holds ``{"method": "from_pandas_lasso" | "from_pandas", "columns":
[[names of dataset 0], ...], "params": {...}}`` and ``DIR/data.npz`` the datasets ``x0, x1, ...``
(n_k x d_k). The worker writes ``DIR/result.npz``: ``weights{k}`` (d_k x d_k, rows causes),
``adjacency{k}`` (0/1), ``seconds`` and ``cpu_seconds`` (wall and process CPU time of each
CausalNex call alone) and ``converged`` (False where CausalNex warned "Failed to converge").

Each fit calls CausalNex with ``w_threshold=0`` so that every non-zero weight reaches the
StructureModel, then applies the requested threshold with CausalNex's own rule: CausalNex
thresholds only once, after optimising, dropping ``|w| < t`` in ``from_pandas_lasso`` and
``|w| <= t`` in ``from_pandas``, so the adjacency is the one the thresholded call returns.
"""
import json
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd


def fit_one(fit: Callable, X: np.ndarray, columns: list[str], params: dict[str, Any],
            lasso: bool) -> tuple[np.ndarray, np.ndarray, float, float, bool]:
    """Fit one dataset; return (weights, adjacency, wall seconds, CPU seconds, converged)."""
    df = pd.DataFrame(X, columns=columns)
    kwargs = {k: v for k, v in params.items() if k != "w_threshold"}
    if kwargs.get("tabu_edges"):
        kwargs["tabu_edges"] = [tuple(edge) for edge in kwargs["tabu_edges"]]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        start, cpu = time.perf_counter(), time.process_time()
        model = fit(df, w_threshold=0.0, **kwargs)
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    converged = not any("Failed to converge" in str(w.message) for w in caught)
    index = {c: i for i, c in enumerate(columns)}
    d = len(columns)
    W = np.zeros((d, d))
    for u, v, w in model.edges(data="weight"):
        W[index[u], index[v]] = w
    t = params.get("w_threshold", 0.0)
    kept = np.abs(W) >= t if lasso else np.abs(W) > t
    adjacency = (kept & (W != 0)).astype(np.int8)
    return W, adjacency, seconds, cpu, converged


def main(directory: str) -> None:
    """Read the request in ``directory``, fit every dataset, write ``result.npz``."""
    from causalnex.structure.notears import from_pandas, from_pandas_lasso

    folder = Path(directory)
    request = json.loads((folder / "request.json").read_text())
    method = request["method"]
    fit = {"from_pandas_lasso": from_pandas_lasso, "from_pandas": from_pandas}[method]
    with np.load(folder / "data.npz") as archive:
        datasets = [archive[f"x{k}"] for k in range(len(archive.files))]
    lasso = method == "from_pandas_lasso"
    results = [fit_one(fit, X, names, request["params"], lasso)
               for X, names in zip(datasets, request["columns"])]
    arrays = {}
    for k, (W, adjacency, *_) in enumerate(results):
        arrays[f"weights{k}"], arrays[f"adjacency{k}"] = W, adjacency
    np.savez(folder / "result.npz", **arrays,
             seconds=np.array([r[2] for r in results], dtype=np.float64),
             cpu_seconds=np.array([r[3] for r in results], dtype=np.float64),
             converged=np.array([r[4] for r in results], dtype=bool))


if __name__ == "__main__":
    main(sys.argv[1])
