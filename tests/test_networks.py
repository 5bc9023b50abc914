"""The bnlearn networks as universes: what ships, the tables as the files give them, sampling that
matches the tables and pgmpy's exact marginals, the parse cache, and one-line errors.

The statistical tests share one budget: together they fail by chance in at most 1 run in
10,000 (see ``ALPHA``), and each of their p-values is exact (no large-sample approximation).
"""
from __future__ import annotations

import gzip
import math
import shutil

import numpy as np
import pytest
from scipy import stats

from causalbench_sar import cpt, data, fitting, networks, sweep, universes
from causalbench_sar.errors import InputError

# name -> (nodes, edges), as the bnlearn repository lists them
DISCRETE = {"asia": (8, 8), "cancer": (5, 4), "earthquake": (5, 4), "sachs-discrete": (11, 17), "survey": (6, 6),
            "alarm": (37, 46), "child": (20, 25), "insurance": (27, 52), "water": (32, 66),
            "hailfinder": (56, 66), "hepar2": (70, 123), "win95pts": (76, 112)}
GAUSSIAN = {"ecoli70": (46, 70), "magic-niab": (44, 66), "magic-irri": (64, 102), "arth150": (107, 150)}
ROWS = 100_000
# The familywise false-alarm budget of this module's statistical tests: 1e-4, split equally over
# the 12 networks of test_sampled_conditionals_match_the_tables and the one network of
# test_sampled_marginals_match_exact_inference (13 shares); within a share, Bonferroni over the
# p-values it computes. So P(any of them fails | the sampler is right) <= 13 * (1e-4 / 13) = 1e-4.
ALPHA = 1e-4
SHARES = len(DISCRETE) + 1


def binomial_pvalues(counts: np.ndarray, totals: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Two-sided exact binomial p-values of counts ~ Bin(totals, p): twice the smaller tail,
    capped at 1 (conservative: P(p-value <= a) <= a for every a, with no approximation)."""
    lower = stats.binom.cdf(counts, totals, p)
    upper = stats.binom.sf(counts - 1, totals, p)
    return np.minimum(1.0, 2 * np.minimum(lower, upper))


def conditional_pvalues(u: universes.Universe, df) -> np.ndarray:
    """One exact p-value per (node, parent configuration seen, level with 0 < p < 1): the count of
    the level among the rows with that configuration against Bin(rows, P(level | configuration)).
    Levels of probability 0 or 1 are checked exactly (never drawn / always drawn)."""
    out = []
    for v in u.variables:
        table = v.mechanism.table if v.mechanism else np.asarray(v.probs)
        k = table.shape[-1]
        parents = df[v.parents].to_numpy(dtype=np.intp) if v.parents else np.zeros((len(df), 0), np.intp)
        row = cpt.rows(table, parents)
        counts = np.bincount(row * k + df[v.name].to_numpy(), minlength=table.size).reshape(-1, k)
        totals = np.broadcast_to(counts.sum(axis=1, keepdims=True), counts.shape)
        p = table.reshape(-1, k)
        seen = totals > 0
        assert not counts[seen & (p == 0)].any(), f"{v.name}: a level of probability 0 was drawn"
        assert (counts == totals)[seen & (p == 1)].all(), f"{v.name}: a level of probability 1 was not drawn"
        test = seen & (p > 0) & (p < 1)
        out.append(binomial_pvalues(counts[test], totals[test], p[test]))
    return np.concatenate(out)


def test_registry_ships_the_networks_with_their_published_sizes():
    for name, (nodes, edges) in {**DISCRETE, **GAUSSIAN}.items():
        u = universes.get(name)
        assert (len(u.observed), int(u.true_adjacency().sum())) == (nodes, edges), name
        assert u.data_kind == ("Gaussian" if name in GAUSSIAN else "discrete"), name
        assert u.reference, name
    assert universes.get("sachs").observed != [], "the real-data sachs universe is still there"


def test_tables_are_the_files_tables_in_parent_order():
    """asia's dysp | bronc, either: the file's row (no, yes) is 0.7, 0.3 (states yes, no)."""
    u = universes.get("asia")
    dysp = u.variable("dysp").mechanism
    code = {"yes": 0, "no": 1}
    at = tuple(code[{"bronc": "no", "either": "yes"}[p]] for p in dysp.parents)
    assert dysp.table[at].tolist() == pytest.approx([0.7, 0.3])
    assert u.variable("asia").probs == pytest.approx([0.01, 0.99])
    either = u.variable("either").mechanism  # a logical OR of lung and tub
    assert either.table[..., 0].tolist() == [[1.0, 1.0], [1.0, 0.0]]


@pytest.mark.slow
@pytest.mark.parametrize("name", list(DISCRETE))
def test_sampled_conditionals_match_the_tables(name):
    """Every node's level counts within every parent configuration of 100,000 rows against its
    table, by exact binomial tests at the Bonferroni threshold ALPHA / SHARES / (tests made)."""
    u = universes.get(name)
    df = u.sample(ROWS, data.cell_seed(0, "test-networks", name))
    p = conditional_pvalues(u, df)
    assert len(p) > 0
    threshold = ALPHA / SHARES / len(p)
    assert p.min() > threshold, f"{name}: smallest p {p.min():.3g} of {len(p)} tests, threshold {threshold:.3g}"


def test_the_conditional_test_rejects_a_sampler_with_parents_swapped():
    """The test above can fail: asia sampled with dysp's two parents read in the wrong order."""
    u = universes.get("asia")
    dysp = u.variable("dysp").mechanism
    right = dysp.table.copy()
    dysp.table = np.swapaxes(right, 0, 1)  # the sampler now reads P(dysp | either, bronc)
    df = u.sample(ROWS, 1)
    dysp.table = right
    p = conditional_pvalues(u, df)
    assert p.min() < ALPHA / SHARES / len(p)


@pytest.mark.slow
def test_sampled_marginals_match_exact_inference():
    """alarm's one-node marginals from 100,000 rows against pgmpy's variable elimination on the
    BIF file read independently of the universe (exact binomial tests, Bonferroni over them)."""
    pytest.importorskip("pgmpy")
    from pgmpy.inference import VariableElimination
    from pgmpy.readwrite import BIFReader

    text = gzip.decompress(networks.shipped()["alarm"].read_bytes()).decode()
    with networks._quiet():
        model = BIFReader(string=text).get_model()
        exact = VariableElimination(model)
        marginals = {v: exact.query([v], show_progress=False) for v in model.nodes()}
    u = universes.get("alarm")
    df = u.sample(ROWS, data.cell_seed(0, "test-networks-marginals"))
    counts, probs = [], []
    for v, factor in marginals.items():
        states = networks.read(networks.shipped()["alarm"]).states[list(u.observed).index(v)]
        p = np.array([factor.get_value(**{v: s}) for s in states])
        counts.append(np.bincount(df[v].to_numpy(), minlength=len(states)))
        probs.append(p)
    counts, probs = np.concatenate(counts), np.concatenate(probs)
    test = (probs > 0) & (probs < 1)
    pvalues = binomial_pvalues(counts[test], np.full(test.sum(), ROWS), probs[test])
    assert pvalues.min() > ALPHA / SHARES / len(pvalues)


def test_gaussian_networks_are_the_files_coefficients():
    u = universes.get("ecoli70")  # aceB = 0.1324 + 1.0464 icdA + N(0, 0.0853)
    m = u.variable("aceB").mechanism
    assert (m.kind, m.parents, m.weights, m.bias, m.noise) == ("linear-gaussian", ["icdA"], [1.0464], 0.1324,
                                                               pytest.approx(math.sqrt(0.0853)))
    assert u.variable("b1191").distribution == {"kind": "normal", "mean": 1.273, "std": pytest.approx(math.sqrt(0.6086))}


def test_same_seed_same_rows_and_interventions_hold():
    u = universes.get("alarm")
    a, b = u.sample(500, 7), u.sample(500, 7)
    assert a.equals(b)
    assert not a.equals(u.sample(500, 8))
    done = u.sample(2000, 3, do={"HYPOVOLEMIA": 0})
    assert (done["HYPOVOLEMIA"] == 0).all() and done["_do"].iloc[0] == "HYPOVOLEMIA=0"
    assert set(u.sample(2000, 3).dtypes.astype(str)) == {"int64"}
    assert u.levels["CVP"] == 3 and u.kinds["HISTORY"] == "binary"


def test_parsed_files_are_cached_by_their_hash(tmp_path, monkeypatch):
    monkeypatch.setenv("CAUSALBENCH_CACHE", str(tmp_path / "cache"))
    bif = tmp_path / "asia.bif.gz"
    shutil.copy(networks.shipped()["asia"], bif)
    first = networks.read(bif)
    assert len(list((tmp_path / "cache" / "networks").glob("*.npz"))) == 1
    networks._read.cache_clear()

    def no_parse(*args):
        raise AssertionError("parsed again although the file is cached")

    monkeypatch.setattr(networks, "read_bif", no_parse)
    again = networks.read(bif)
    assert again.nodes == first.nodes and again.states == first.states and again.parents == first.parents
    assert all(np.array_equal(a, b) for a, b in zip(again.tables, first.tables))
    monkeypatch.undo()
    monkeypatch.setenv("CAUSALBENCH_CACHE", str(tmp_path / "cache"))
    next((tmp_path / "cache" / "networks").glob("*.npz")).write_bytes(b"damaged")
    networks._read.cache_clear()
    assert networks.read(bif).nodes == first.nodes  # a damaged entry is parsed again
    text = gzip.decompress(bif.read_bytes()).replace(b"0.01, 0.99", b"0.02, 0.98", 1)
    bif.write_bytes(gzip.compress(text))  # an edited file has another hash: parsed again
    assert networks.read(bif).tables[0].tolist() == [0.02, 0.98]


def test_a_universe_file_can_name_a_users_network(tmp_path):
    shutil.copy(networks.shipped()["cancer"], tmp_path / "mine.bif.gz")
    path = tmp_path / "mine.toml"
    path.write_text(f'name = "mine"\ndescription = "d"\nfamily = "network"\n\n[params]\n'
                    f'network = "{tmp_path / "mine.bif.gz"}"\n')
    u = universes.validate_file(path)
    assert len(u.observed) == 5 and int(u.true_adjacency().sum()) == 4


def test_a_relative_network_file_is_read_from_the_universe_files_folder(tmp_path, monkeypatch):
    (tmp_path / "mine").mkdir()
    shutil.copy(networks.shipped()["cancer"], tmp_path / "mine" / "cancer.bif.gz")
    path = tmp_path / "mine" / "mine.toml"
    path.write_text('name = "mine"\ndescription = "d"\nfamily = "network"\n\n[params]\nnetwork = "cancer.bif.gz"\n')
    monkeypatch.chdir(tmp_path)  # not the universe file's folder
    u = universes.get(str(path))
    assert len(u.observed) == 5 and int(u.true_adjacency().sum()) == 4
    # the file's bytes, not its path, key the streams, as for a dataset
    assert universes.stream_keys(str(path), {"network": "cancer.bif.gz"})[1]["network"].startswith("sha256:")


@pytest.mark.parametrize("network, message", [
    ("nope", "unknown network 'nope'; expected one of"),
    ("missing.bif", r"parameter network '\S*missing.bif': no such file"),
])
def test_unknown_networks_are_one_line_errors(network, message):
    with pytest.raises(InputError, match=message) as err:
        universes.get("alarm", network=network)
    assert "\n" not in str(err.value)


def test_a_broken_bif_file_is_a_one_line_error(tmp_path):
    bad = tmp_path / "bad.bif"
    bad.write_text("network x {\n}\nvariable a {\n  type discrete [ 2 ] { y, n };\n}\n"
                   "probability ( a ) {\n  table 0.5, 0.2;\n}\n")
    with pytest.raises(InputError, match=r"bad.bif: node 'a': a row of its table sums to 1 \+- 0.3") as err:
        networks.read(bad)
    assert "\n" not in str(err.value)
    for text, message in [("this is not BIF {", "it declares no variable"),
                          ("network x {\n}\nvariable a {\n  type discrete [ 2 ] { y, n };\n}\n",
                           "variable 'a' has no probability block"),
                          ("network x {\n}\nvariable a {\n  type discrete [ 2 ] { y, n };\n}\n"
                           "probability ( a ) {\n  table 0.5, 0.2, 0.3;\n}\n", "not a valid BIF file: ValueError")]:
        bad.write_text(text)
        with pytest.raises(InputError, match=f"bad.bif: .*{message}") as err:
            networks.read(bad)
        assert "\n" not in str(err.value)


def _world(table, parent_kind="binary"):
    return {"name": "t", "description": "d", "variables": [
        {"name": "a", "kind": parent_kind},
        {"name": "b", "kind": "categorical", "levels": 3, "mechanism": {"kind": "cpt", "parents": ["a"], "table": table}}]}


@pytest.mark.parametrize("table, message", [
    ([[0.2, 0.8, 0.0]], r"table: expected 2 rows of 3 probabilities \(or shape \[2, 3\]\).*got shape \[1, 3\]"),
    ([[0.2, 0.8, 0.0], [0.5, 0.4, 0.0]], r"table: row 1 sums to 0.9; each row must sum to 1"),
    ([[0.2, 0.8, 0.0], [1.5, -0.5, 0.0]], r"table: probabilities must be finite numbers >= 0"),
    ([[0.2, 0.8, 0.0], ["x", 1, 0]], r"table: expected a table of probabilities"),
])
def test_bad_cpt_tables_are_one_line_errors(table, message):
    with pytest.raises(InputError, match=r"universe.variables\[1\].mechanism." + message):
        universes.build(_world(table))


def test_a_cpt_needs_discrete_parents_and_a_table():
    with pytest.raises(InputError, match="cpt needs discrete parents, 'a' is continuous"):
        universes.build(_world([[1, 0, 0]] * 2, parent_kind="continuous"))
    world = _world(None)
    del world["variables"][1]["mechanism"]["table"]
    with pytest.raises(InputError, match=r"mechanism: missing field 'table'"):
        universes.build(world)


def test_data_kind_names_what_the_columns_are():
    assert universes.get("paper-3var-one-parent").data_kind == "discrete"
    assert universes.get("er-linear").data_kind == "Gaussian"
    assert universes.get("er-linear", noise="gumbel").data_kind == "continuous"
    assert universes.get("sar-continuous").data_kind in ("continuous", "mixed")


def test_reference_must_be_text():
    world = {**_world([[1, 0, 0]] * 2), "reference": 3}
    with pytest.raises(InputError, match="universe.reference: expected a string, got 3"):
        universes.build(world)
    assert universes.build({**world, "reference": "me (2026)"}).reference == "me (2026)"


@pytest.mark.slow
def test_discrete_and_continuous_learners_score_on_a_network():
    """One sweep cell per learner on asia: the discrete tests and scores on the codes, a
    continuous learner on the standardised data; every fit is stored with its time."""
    discrete = sweep.SweepSpec(universes=[("asia", {})], samples=[300], datasets=1,
                               learners=[("pc", {"indep_test": "gsq"}), ("pc", {"indep_test": "chisq"}),
                                         ("ges", {"score_func": "local_score_BDeu"}), ("hc", {})])
    continuous = sweep.SweepSpec(universes=[("asia", {})], samples=[300], datasets=1, standardize=True,
                                 learners=[("notears-linear", {})])
    for spec in (discrete, continuous):
        rows = [r for task in sweep.plan(spec).tasks for r in fitting.run_task(task)]
        assert len(rows) == len(spec.learners)
        for row in rows:
            assert row["error"] == "", row
            assert row["seconds"] > 0 and 0 <= row["shd"] <= 8 * 7 / 2


def test_universes_list_shows_each_networks_size_kind_and_source():
    import json

    from support import run_cli

    res = run_cli("universes", "list", "--json")
    assert res.returncode == 0, res.stderr
    listed = {u["name"]: u for u in json.loads(res.stdout)}
    for name, (nodes, edges) in {**DISCRETE, **GAUSSIAN}.items():
        u = listed[name]
        assert (u["nodes"], u["edges"]) == (nodes, edges), name
        assert u["kind"] == ("Gaussian" if name in GAUSSIAN else "discrete")
        assert u["source"].startswith("bnlearn repository; ")
    assert listed["sachs"]["kind"] == "continuous" and listed["sachs"]["source"] == ""
