"""Orientation scores by hand, the CPDAG-to-CPDAG column, the true PAG and FCI's PAG score, and
the sortability of the artefact-free universe er-iscm."""
from __future__ import annotations

import json

import numpy as np
import pytest

from causalbench_sar import fitting, learners, metrics, orientation, sortability, sweep, universes
from causalbench_sar.orientation import ARROW, CIRCLE, TAIL


def graph(d: int, *edges: tuple[int, int]) -> np.ndarray:
    """A d x d 0/1 matrix with the given i -> j edges (both directions: an undirected edge)."""
    a = np.zeros((d, d), dtype=np.int8)
    for i, j in edges:
        a[i, j] = 1
    return a


TRUTH = graph(4, (0, 2), (1, 2), (2, 3))  # a v-structure 0 -> 2 <- 1, then 2 -> 3


def test_arrowheads_tails_and_vstructures_by_hand():
    # est: 0 -> 2 (right), 2 -> 1 (reversed), 2 -> 3 (right), 0 -> 3 (extra).
    est = graph(4, (0, 2), (2, 1), (2, 3), (0, 3))
    s = orientation.scores(TRUTH, est, "DAG")
    # arrowheads predicted: at 2 (0-2) yes, at 1 (2-1) no, at 3 (2-3) yes, at 3 (0-3) no edge: 2 of 4;
    # true ones: at 2 twice, at 3 once, 2 of 3 found.
    assert s["arrowhead_precision"] == 0.5 and s["arrowhead_recall"] == pytest.approx(2 / 3)
    # tails predicted: at 0 (0-2) yes, at 2 (2-1) no (the truth has an arrowhead there), at 2 (2-3) yes,
    # at 0 (0-3) no edge: 2 of 4; true tails at 0, 1 and 2: 2 of 3.
    assert s["tail_precision"] == 0.5 and s["tail_recall"] == pytest.approx(2 / 3)
    # est has no unshielded collider (3's parents 0 and 2 are adjacent): precision 1 by the
    # zero-denominator convention, recall 0 of the one true v-structure.
    assert s["vstructure_precision"] == 1 and s["vstructure_recall"] == 0
    # 3 -> 2 instead of 2 -> 3: colliders at 2 from 0, 1 and 3, all three pairs unshielded.
    s = orientation.scores(TRUTH, graph(4, (0, 2), (1, 2), (3, 2)), "DAG")
    assert orientation.vstructures(orientation.marks(graph(4, (0, 2), (1, 2), (3, 2)))) == {(0, 1, 2), (0, 3, 2),
                                                                                           (1, 3, 2)}
    assert s["vstructure_precision"] == pytest.approx(1 / 3) and s["vstructure_recall"] == 1
    assert np.isnan(s["pag_shd"])


def test_a_cpdag_output_is_oriented_against_the_truths_cpdag():
    chain = graph(3, (0, 1), (1, 2))
    undirected = graph(3, (0, 1), (1, 0), (1, 2), (2, 1))
    as_cpdag = orientation.scores(chain, undirected, "CPDAG")
    # the chain's CPDAG is undirected: no arrowhead to find or to claim, every tail right
    assert all(as_cpdag[k] == 1 for k in orientation.ORIENTATION)
    # read against the DAG, the same graph misses both arrowheads (and, cyclic, has no CPDAG)
    as_dag = orientation.scores(chain, undirected, "DAG")
    assert as_dag["arrowhead_recall"] == 0 and np.isnan(as_dag["cpdag_shd"])


def test_cpdag_column_is_metrics_cpdag_scoring():
    chain, reverse = graph(3, (0, 1), (1, 2)), graph(3, (2, 1), (1, 0))
    # Markov equivalent: wrong by directed SHD, right as an equivalence class
    assert metrics.evaluate(chain, reverse)["shd"] == 2
    assert orientation.cpdag_scores(chain, reverse, "DAG")["cpdag_shd"] == 0
    r = np.random.default_rng(0)
    for _ in range(50):
        d = int(r.integers(2, 7))
        order, order2 = r.permutation(d), r.permutation(d)
        truth = np.triu(r.random((d, d)) < 0.4, 1)[np.ix_(order, order)].astype(np.int8)
        est = np.triu(r.random((d, d)) < 0.4, 1)[np.ix_(order2, order2)].astype(np.int8)
        got = orientation.cpdag_scores(truth, est, "DAG")
        want = metrics.evaluate(truth, metrics.cpdag(est), as_cpdag=True, with_sid=False)
        assert got == {f"cpdag_{m}": want[m] for m in orientation.CPDAG_METRICS}
        # a CPDAG output is scored as it is: its CPDAG column is its own CPDAG-rule score
        cp = metrics.cpdag(est)
        assert orientation.cpdag_scores(truth, cp, "CPDAG")["cpdag_shd"] == metrics.evaluate(truth, cp,
                                                                                            as_cpdag=True)["shd"]


CONFOUNDED_TOML = """
name = "test-latent-pag"
description = "A -> B <- H -> C <- D with H hidden: the PAG is A o-> B <-> C <-o D."

[[variables]]
name = "A"
kind = "continuous"
distribution = { kind = "normal" }

[[variables]]
name = "H"
kind = "continuous"
hidden = true
distribution = { kind = "normal" }

[[variables]]
name = "D"
kind = "continuous"
distribution = { kind = "normal" }

[[variables]]
name = "B"
kind = "continuous"
mechanism = { kind = "linear-gaussian", parents = ["A", "H"], weights = [1.0, 1.0], noise = 0.5 }

[[variables]]
name = "C"
kind = "continuous"
mechanism = { kind = "linear-gaussian", parents = ["H", "D"], weights = [1.0, 1.0], noise = 0.5 }
"""


@pytest.fixture
def latent(tmp_path):
    path = tmp_path / "latent.toml"
    path.write_text(CONFOUNDED_TOML)
    return universes.get(str(path))


def pag(observed: list[str], *edges: tuple[str, int, int, str]) -> np.ndarray:
    """Marks from edges (a, mark at a, mark at b, b)."""
    m = np.zeros((len(observed), len(observed)), dtype=np.int8)
    for a, at_a, at_b, b in edges:
        i, j = observed.index(a), observed.index(b)
        m[i, j], m[j, i] = at_b, at_a
    return m


def test_true_pag_of_a_hidden_common_cause(latent):
    obs = latent.observed  # A, D, B, C
    want = pag(obs, ("A", CIRCLE, ARROW, "B"), ("B", ARROW, ARROW, "C"), ("D", CIRCLE, ARROW, "C"))
    np.testing.assert_array_equal(fitting.true_pag(latent), want)
    # sar-confounded: hidden material -> texture, movability; the PAG is texture o-o movability
    u = universes.get("sar-confounded")
    np.testing.assert_array_equal(fitting.true_pag(u), pag(u.observed, ("texture", CIRCLE, CIRCLE, "movability")))
    # its observed-variable DAG (the "truth" of the DAG metrics) has no edge at all
    assert not u.true_adjacency().any()


def test_pag_scores_by_hand(latent):
    obs = latent.observed
    true = fitting.true_pag(latent)
    # A --> B <-> C o-o D: the tail at A is wrong (a circle), C o-o D misses the arrowhead at C
    est = pag(obs, ("A", TAIL, ARROW, "B"), ("B", ARROW, ARROW, "C"), ("C", CIRCLE, CIRCLE, "D"))
    s = orientation.orientation_scores(est, true)
    assert s["arrowhead_precision"] == 1 and s["arrowhead_recall"] == 0.75  # 3 of the 4 true arrowheads
    assert s["tail_precision"] == 0 and s["tail_recall"] == 1  # one tail claimed, none true
    assert s["vstructure_precision"] == 1 and s["vstructure_recall"] == 0.5  # B's collider, not C's
    assert orientation.pag_shd(est, true) == 2  # the pairs A-B and C-D


def test_fci_recovers_the_pag_and_a_sweep_scores_it_there(latent, tmp_path):
    X = latent.sample(3000, 0)
    fitted = learners.get("fci").fit(X)
    assert fitted.output == "PAG"
    np.testing.assert_array_equal(fitted.marks_, fitting.true_pag(latent))
    # its adjacency reads o-> as a directed edge and <-> as both directions
    np.testing.assert_array_equal(fitted.adjacency_, orientation.pag_adjacency(fitted.marks_))
    spec = sweep.SweepSpec(universes=[(latent.name, {})], learners=[("fci", {}), ("pc", {})], samples=[3000],
                           datasets=1)
    rows = sweep.run(spec, tmp_path / "run", progress=False).set_index("learner")
    assert rows.loc["fci", "pag_shd"] == 0 and rows.loc["fci", "arrowhead_recall"] == 1
    assert rows.loc["fci", "tail_precision"] == 1 and np.isnan(rows.loc["pc", "pag_shd"])
    # the observed-variable DAG has A -> B, D -> C and no B - C edge, so the DAG-side scores
    # count the confounded pair as an extra edge; the PAG scores do not
    assert rows.loc["fci", "cpdag_shd"] >= 1


def test_sweep_rows_carry_the_cpdag_and_orientation_columns(tmp_path):
    spec = sweep.SweepSpec(universes=[("er-iscm", {"nodes": 6})], learners=[("notears-linear", {}), ("pc", {})],
                           samples=[300], datasets=2)
    rows = sweep.run(spec, tmp_path / "run", progress=False)
    assert set(orientation.COLUMNS) <= set(rows.columns)
    u = universes.get("er-iscm", nodes=6)
    for r in rows.itertuples():
        cell = sweep.Cell(r.universe, r.universe_params, r.learner, r.learner_params, r.n, r.replicate, r.restart)
        fitted = learners.get(r.learner, **json.loads(r.learner_params)).fit(fitting.cell_data(cell, 0))
        want = orientation.scores(u.true_adjacency(), fitted.adjacency_, fitted.output)
        assert {k: getattr(r, k) for k in orientation.ORIENTATION + orientation.CPDAG_COLUMNS} == pytest.approx(
            {k: want[k] for k in orientation.ORIENTATION + orientation.CPDAG_COLUMNS})
    pc = rows[rows["learner"] == "pc"]
    # pc's own scores already follow the CPDAG rule: its CPDAG column repeats them
    assert (pc["cpdag_shd"] == pc["shd"]).all() and (pc["cpdag_precision"] == pc["precision"]).all()


def test_iscm_has_unit_variances_and_raw_weights_scaled():
    u, raw = universes.get("er-iscm", nodes=8), universes.get("er-linear", nodes=8)
    np.testing.assert_array_equal(u.true_adjacency(), raw.true_adjacency())
    X = u.sample(200_000, 1)
    np.testing.assert_allclose(X.var().to_numpy(), 1.0, atol=0.02)
    for v, w in zip(u.variables, raw.variables):
        if v.mechanism:  # the same signs, the same ratios between a node's weights
            ratio = np.asarray(v.mechanism.weights) / np.asarray(w.mechanism.weights)
            np.testing.assert_allclose(ratio, ratio[0])
            assert ratio[0] > 0


def test_iscm_sortability_is_near_a_half_and_raw_is_not():
    """The artefact-free default: both sortabilities' 95% intervals over 50 graphs include 0.5
    (ER2, d = 20, n = 1000, seed 0: the measurement docs/discovery.md reports), where the raw
    design's var-sortability sits above 0.9. (The first 20 graphs alone give R^2-sortability
    0.42 [0.35, 0.48]: at d = 10 and 20 the iSCM's R^2-sortability is 0.44-0.48, a little below
    chance, never above it.)"""
    table = sortability.summary(sortability.over_graphs("er-iscm", {"nodes": 20}, [1000], 50, seed=0))
    assert table["covers_half"].all(), table
    raw = sortability.summary(sortability.over_graphs("er-linear", {"nodes": 20}, [1000], 20, seed=0))
    assert raw.set_index("score").loc["var_sortability", "ci_low"] > 0.9
    assert raw.set_index("score").loc["r2_sortability", "ci_low"] > 0.75
