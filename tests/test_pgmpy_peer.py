"""Hill climbing from pgmpy ("hc"): what it finds, declared levels, the sweep filling them in,
forbidden edges, and one-line errors."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from causalbench_sar import fitting, learners, metrics, sweep, universes
from causalbench_sar.errors import InputError

pytest.importorskip("pgmpy")

CHAIN = {"name": "chain", "description": "a -> b -> c -> d, b with 3 levels", "variables": [
    {"name": "a", "kind": "binary", "p": 0.4},
    {"name": "b", "kind": "categorical", "levels": 3, "mechanism": {"kind": "cpt", "parents": ["a"], "table": [
        [0.8, 0.1, 0.1], [0.1, 0.2, 0.7]]}},
    {"name": "c", "kind": "binary", "mechanism": {"kind": "cpt", "parents": ["b"], "table": [
        [0.9, 0.1], [0.5, 0.5], [0.15, 0.85]]}},
    {"name": "d", "kind": "binary", "mechanism": {"kind": "cpt", "parents": ["c"], "table": [[0.85, 0.15], [0.2, 0.8]]}},
]}


@pytest.mark.parametrize("score", ["bic-d", "bdeu"])
def test_hc_finds_a_chain_and_leaves_it_undirected(score):
    """A chain's equivalence class orients nothing: each edge comes back both ways."""
    u = universes.build(CHAIN)
    fitted = learners.get("hc", score=score).fit(u.sample(3000, 0))
    assert fitted.output == "CPDAG"
    truth = u.true_adjacency()
    assert fitted.adjacency_.tolist() == (truth | truth.T).tolist()
    assert metrics.evaluate(truth, fitted.adjacency_, as_cpdag=True)["shd"] == 0


def test_hc_is_pgmpys_search_on_the_same_data_whatever_the_column_order():
    from pgmpy.causal_discovery import HillClimbSearch
    from pgmpy.structure_score import BDeu

    u = universes.get("asia")
    df = u.sample(2000, 3)[["xray", "asia", "dysp", "smoke", "tub", "bronc", "lung", "either"]]
    ours = learners.get("hc", score="bdeu", equivalent_sample_size=5.0, levels=u.levels).fit(df)
    # pgmpy named by position, as hc names its nodes: with str names its search follows the
    # process's hash seed (it iterates sets of nodes), so there would be no one graph to match
    states = {j: [0, 1] for j in range(df.shape[1])}
    frame = pd.DataFrame({j: pd.Categorical(df.iloc[:, j], categories=states[j]) for j in range(df.shape[1])})
    theirs = HillClimbSearch(scoring_method=BDeu(frame, equivalent_sample_size=5.0, state_names=states),
                             return_type="pdag", show_progress=False).fit(frame)
    assert ours.adjacency_.tolist() == theirs.adjacency_matrix_.loc[list(states), list(states)].to_numpy().tolist()
    shuffled = learners.get("hc", score="bdeu", equivalent_sample_size=5.0, levels=u.levels).fit(df[df.columns[::-1]])
    assert shuffled.adjacency_[::-1, ::-1].tolist() == ours.adjacency_.tolist()


def test_hc_gives_the_same_graph_whatever_the_process_hash_seed():
    """Hash seeds 0 and 4 gave asia's hc different graphs when its nodes were named by strings."""
    code = ("from causalbench_sar import learners, universes; u = universes.get('asia'); "
            "print(learners.get('hc', score='bdeu', equivalent_sample_size=5.0, levels=u.levels)"
            ".fit(u.sample(2000, 3)[['xray', 'asia', 'dysp', 'smoke', 'tub', 'bronc', 'lung', 'either']])"
            ".adjacency_.tolist())")
    out = {subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONHASHSEED": seed},
                          capture_output=True, text=True, check=True).stdout for seed in ("0", "4")}
    assert len(out) == 1


def test_standardised_codes_give_the_same_graph():
    df = universes.get("asia").sample(2000, 1)
    z = (df - df.mean()) / df.std(ddof=0)
    assert learners.get("hc").fit(df).adjacency_.tolist() == learners.get("hc").fit(z).adjacency_.tolist()


def test_declared_levels_count_a_level_the_data_never_show():
    df = pd.DataFrame({"x": [0, 1] * 50, "y": [0, 1, 1, 0] * 25})
    hc = learners.get("hc", levels={"x": 3})
    arr, columns = hc._prepare(df)
    _, states = hc._frame(arr, np.arange(2))
    assert states == {0: [0, 1, 2], 1: [0, 1]}
    with pytest.raises(InputError, match="hc: levels names 'z', not a column of"):
        learners.get("hc", levels={"z": 2}).fit(df)


def test_a_sweep_declares_the_universes_levels(monkeypatch):
    seen = []
    original = learners.get

    def spy(name, **params):
        if name == "hc":
            seen.append(params.get("levels"))
        return original(name, **params)

    monkeypatch.setattr(learners, "get", spy)
    spec = sweep.SweepSpec(universes=[("asia", {})], learners=[("hc", {})], samples=[50], datasets=1)
    (task,) = sweep.plan(spec).tasks
    (row,) = fitting.run_task(task)
    assert row["error"] == ""
    assert seen[-1] == universes.get("asia").levels  # the fit itself (earlier calls check the spec)


def test_forbidden_edges_are_kept_out():
    u = universes.build(CHAIN)
    fitted = learners.get("hc", forbidden_edges="c->d;d->c").fit(u.sample(3000, 0))
    index = u.observed.index
    assert fitted.adjacency_[index("c"), index("d")] == 0 and fitted.adjacency_[index("d"), index("c")] == 0
    assert fitted.adjacency_[index("a"), index("b")] == 1


def test_gaussian_bic_runs_on_continuous_data():
    u = universes.get("er-linear", nodes=5, edges_per_node=1)
    fitted = learners.get("hc", score="bic-g").fit(u.sample(2000, 0))
    truth = u.true_adjacency().astype(bool)
    found = fitted.adjacency_.astype(bool)
    assert (found | found.T)[truth].all()  # every true edge's pair is joined (greedy may add one more)
    assert found.sum() < found.size - len(found)  # and it is not the complete graph


@pytest.mark.parametrize("params, data, message", [
    ({"score": "k3"}, None, "hc: score must be one of bdeu, bic-d, bic-g, got 'k3'"),
    ({"equivalent_sample_size": 0.0}, None, "hc: equivalent_sample_size must be a number > 0"),
    ({"levels": {"x": 0}}, None, "hc: levels must map column names to numbers of levels >= 1"),
    ({}, "continuous", "hc: score bic-d needs discrete columns; column 0 has 500 distinct values"),
])
def test_bad_hc_input_is_one_line(params, data, message):
    with pytest.raises(InputError, match=message) as err:
        learner = learners.get("hc", **params)
        learner.fit(pd.DataFrame(np.random.default_rng(0).normal(size=(500, 2)), columns=["x", "y"]))
    assert "\n" not in str(err.value)
