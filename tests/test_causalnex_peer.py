"""The CausalNex reference peer: a subprocess worker in .venv-causalnex."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from causalbench_sar.errors import InputError
from causalbench_sar.learners.causalnex_peer import (ENV_VAR, CausalNexLasso, CausalNexNotears,
                                                     CausalNexPeer, default_python)

needs_venv = pytest.mark.skipif(not CausalNexPeer().available(),
                                reason="CausalNex venv .venv-causalnex missing: run make causalnex-venv")
COLUMNS = ["texture", "shape", "movability"]
PAPER = {"w_threshold": 0.8, "beta": 0.01, "max_iter": 50}


def paper_data(n: int, seed: int) -> np.ndarray:
    """The paper's 3-variable one-parent world: binary texture and shape, movability = texture."""
    r = np.random.default_rng(seed)
    texture, shape = r.integers(0, 2, n), r.integers(0, 2, n)
    return np.c_[texture, shape, texture].astype(np.float64)


@pytest.mark.causalnex
@needs_venv
def test_peer_round_trips_and_finds_texture_movability():
    """One worker call: five 3-column datasets, one 2-column (texture, movability), one row."""
    datasets = [paper_data(30, seed) for seed in range(5)] + [paper_data(30, 5)[:, [0, 2]], paper_data(1, 6)]
    fits = CausalNexPeer().fit_many(datasets, None, "from_pandas_lasso", PAPER)
    assert len(fits) == len(datasets)
    for X, fit in zip(datasets, fits):
        W, A = fit["weights"], fit["adjacency"]
        d = X.shape[1]
        assert W.shape == A.shape == (d, d) and np.isfinite(W).all()
        np.testing.assert_array_equal(A, (np.abs(W) >= PAPER["w_threshold"]) & (W != 0))
        if d == 3 and len(X) > 1:  # two identical columns can stall NOTEARS at a symmetric point
            assert A[0, 2] + A[2, 0] == 1  # the texture - movability edge, in one direction
        assert fit["seconds"] > 0 and fit["cpu_seconds"] > 0 and isinstance(fit["converged"], bool)
        assert fit["h"] >= 0


@pytest.mark.causalnex
@needs_venv
def test_notears_learner_through_peer_respects_forbidden_edges():
    frames = [pd.DataFrame(paper_data(30, seed), columns=COLUMNS) for seed in (10, 11)]
    learner = CausalNexNotears(w_threshold=0.5, forbidden_edges=[("texture", "movability")])
    for model in learner.fit_many(frames):
        assert model.weights_[0, 2] == 0
        assert model.columns_ == COLUMNS
        assert model.adjacency_[2, 0] == 1  # the only way left to explain movability by texture


def test_bad_parameters_are_input_errors():
    peer = CausalNexPeer()
    with pytest.raises(InputError, match="method must be one of"):
        peer.fit_many([paper_data(5, 0)], COLUMNS, "from_numpy", {})
    with pytest.raises(InputError, match="needs the parameter 'beta'"):
        peer.fit_many([paper_data(5, 0)], COLUMNS, "from_pandas_lasso", {"max_iter": 5})
    with pytest.raises(InputError, match="from_pandas has no parameter 'beta'"):
        peer.fit_many([paper_data(5, 0)], COLUMNS, "from_pandas", {"beta": 0.1})
    with pytest.raises(InputError, match="threads must be a positive integer"):
        peer.fit_many([paper_data(5, 0)], COLUMNS, "from_pandas", {}, threads=0)
    with pytest.raises(InputError, match="dataset 0 has shape"):
        peer.fit_many([np.zeros((5, 2))], COLUMNS, "from_pandas", {})
    with pytest.raises(InputError, match="causalnex-lasso: max_iter must be a positive integer"):
        CausalNexLasso(max_iter=0)
    with pytest.raises(InputError, match="causalnex-notears: h_tol must be a number"):
        CausalNexNotears(h_tol=-1.0)


def test_python_location_and_missing_venv(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "python"))
    assert default_python() == tmp_path / "python"
    peer = CausalNexPeer()
    assert not peer.available()
    with pytest.raises(InputError, match="make causalnex-venv"):
        peer.fit_many([paper_data(5, 0)], COLUMNS, "from_pandas", {})
    assert peer.fit_many([], COLUMNS, "from_pandas", {}) == []
    monkeypatch.delenv(ENV_VAR)
    assert default_python().parts[-3:] == (".venv-causalnex", "bin", "python")
