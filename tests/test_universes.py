"""The universe registry: shipped worlds, their data, families, interventions and validation."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from causalbench_sar import data, sweep, universes
from causalbench_sar.errors import InputError

PAPER = ["paper-2var-connected", "paper-2var-independent", "paper-3var-one-parent",
         "paper-3var-two-parents", "paper-3var-independent"]
SHIPPED = PAPER + ["paper-scaling", "sar-xor", "sar-or", "sar-confounded", "sar-continuous",
                   "sar-large", "er-linear", "sachs"]


def test_registry_ships_every_named_universe():
    assert set(SHIPPED) <= set(universes.names())


@pytest.mark.parametrize("name", [n for n in SHIPPED if n != "sachs"])
def test_sample_columns_match_the_universe(name):
    u = universes.get(name)
    df = u.sample(50, 0)
    assert list(df.columns) == u.observed
    assert u.true_adjacency().shape == (len(u.observed), len(u.observed))
    for col, kind in u.kinds.items():
        if kind == "binary":
            assert set(df[col].unique()) <= {0, 1}


def test_paper_columns_are_named_as_the_paper():
    assert universes.get("paper-2var-connected").observed == ["texture", "movability"]
    assert universes.get("paper-3var-one-parent").observed == ["texture", "shape", "movability"]


def test_movability_equals_texture_without_noise():
    df = universes.get("paper-2var-connected").sample(2000, 1)
    assert (df.movability == df.texture).all()
    assert 0.4 < df.texture.mean() < 0.6


@pytest.mark.parametrize("flip", [0.1, 0.3])
def test_flip_makes_movability_match_texture_at_one_minus_p(flip):
    n = 40_000
    df = universes.get("paper-2var-connected", flip=flip).sample(n, 2)
    rate = (df.movability == df.texture).mean()
    assert abs(rate - (1 - flip)) < 4 * np.sqrt(flip * (1 - flip) / n)


def test_two_parents_is_logical_and():
    df = universes.get("paper-3var-two-parents").sample(1000, 3)
    assert (df.movability == (df.texture & df["shape"])).all()
    assert universes.get("paper-3var-two-parents").true_adjacency().tolist() == [[0, 0, 1], [0, 0, 1], [0, 0, 0]]


@pytest.mark.parametrize("name", ["paper-2var-independent", "paper-3var-independent"])
def test_independent_worlds_have_no_edges_and_no_dependence(name):
    u = universes.get(name)
    assert u.true_adjacency().sum() == 0
    corr = u.sample(20_000, 4).corr().to_numpy()
    assert np.abs(corr[np.triu_indices_from(corr, 1)]).max() < 0.04


def test_xor_hides_each_edge_from_correlation():
    df = universes.get("sar-xor").sample(20_000, 5)
    assert (df.movability == (df.texture ^ df["shape"])).all()
    assert abs(np.corrcoef(df.texture, df.movability)[0, 1]) < 0.04


def test_scaling_family_takes_nodes():
    u = universes.get("paper-scaling", nodes=5)
    assert u.observed == [f"Node_{i}" for i in range(5)]
    adj = u.true_adjacency()
    assert adj.sum() == 1 and adj[0, 1] == 1
    df = u.sample(500, 6)
    diff = df.Node_1 - df.Node_0
    assert diff.min() >= 0 and diff.max() <= 1 and df.Node_0.between(0, 1).all()
    with pytest.raises(InputError, match="nodes"):
        universes.get("paper-scaling", nodes=1)


def test_confounder_is_hidden_and_adds_no_edge():
    u = universes.get("sar-confounded")
    df = u.sample(20_000, 7)
    assert "material" not in df.columns
    assert u.true_adjacency().sum() == 0
    assert np.corrcoef(df.texture, df.movability)[0, 1] > 0.5


def test_hidden_chain_is_marginalised_to_a_direct_edge():
    raw = {"name": "chain", "description": "a -> h -> b with h hidden",
           "variables": [{"name": "a", "kind": "binary"},
                         {"name": "h", "kind": "binary", "hidden": True, "mechanism": {"kind": "copy", "parents": ["a"]}},
                         {"name": "b", "kind": "binary", "mechanism": {"kind": "not", "parents": ["h"]}}]}
    u = universes.build(raw)
    assert u.observed == ["a", "b"]
    assert u.true_adjacency().tolist() == [[0, 1], [0, 0]]


def test_continuous_threshold_mechanism():
    u = universes.get("sar-continuous")
    df = u.sample(2000, 8)
    assert ((1.5 * df.roughness + df.mass < 2.0) == df.movability.astype(bool)).all()


def test_large_world_has_few_causes_many_distractors():
    u = universes.get("sar-large")
    assert len(u.observed) >= 9
    adj = u.true_adjacency()
    mov = u.observed.index("movability")
    assert 1 <= adj[:, mov].sum() <= 4 and adj.sum() == adj[:, mov].sum()


@pytest.mark.parametrize("graph,noise", [("ER", "gauss"), ("SF", "exp"), ("ER", "gumbel")])
def test_er_linear_family(graph, noise):
    u = universes.get("er-linear", nodes=12, edges_per_node=2, graph=graph, noise=noise)
    adj = u.true_adjacency()
    assert adj.shape == (12, 12)
    assert abs(adj.sum() - 24) <= 4
    import networkx as nx
    assert nx.is_directed_acyclic_graph(u.true_graph())
    weights = [w for v in u.variables if v.mechanism for w in v.mechanism.weights]
    assert all(0.5 <= abs(w) <= 2.0 for w in weights)
    assert u.sample(100, 0).shape == (100, 12)


def test_er_linear_graph_seed_changes_graph_not_data_seed():
    a = universes.get("er-linear", graph_seed=0).true_adjacency()
    b = universes.get("er-linear", graph_seed=1).true_adjacency()
    assert not np.array_equal(a, b)
    assert np.array_equal(a, universes.get("er-linear", graph_seed=0).true_adjacency())


def test_sachs_draws_real_rows_without_replacement():
    u = universes.get("sachs")
    assert len(u.observed) == 11 and u.true_adjacency().sum() == 18
    # Drawing every row without replacement gives each row of the table exactly once (the table
    # has repeated rows of its own, so compare row counts); with replacement about 37% would be
    # missing and others repeated.
    every = u.sample(len(u.table), 0)
    counts = every.value_counts().sort_index()
    pd.testing.assert_series_equal(counts, u.table[every.columns].value_counts().sort_index())
    assert u.sample(500, 0).merge(u.table, how="left", indicator=True)["_merge"].eq("both").all()
    with pytest.raises(InputError, match="7466"):
        u.sample(10_000, 0)


def test_interventions_set_the_value_and_mark_rows():
    u = universes.get("paper-3var-two-parents")
    df = u.sample(500, 9, do={"texture": 0})
    assert (df.texture == 0).all() and (df.movability == 0).all()
    assert (df["_do"] == "texture=0").all()
    df1 = u.sample(500, 9, do={"texture": 1})
    assert (df1.movability == df1["shape"]).all()
    with pytest.raises(InputError, match="level"):
        u.sample(5, 0, do={"texture": 2})
    with pytest.raises(InputError, match="no variable"):
        u.sample(5, 0, do={"colour": 1})


def test_same_seed_same_data_and_cells_are_independent():
    u = universes.get("paper-3var-one-parent", flip=0.2)
    s1 = data.cell_seed(0, u.name, u.params, 10, 3)
    s2 = data.cell_seed(0, u.name, u.params, 10, 3)
    assert u.sample(10, s1).equals(u.sample(10, s2))
    other = data.cell_seed(0, u.name, u.params, 10, 4)
    assert not u.sample(30, s1).equals(u.sample(30, other))
    assert data.seed_id(s1) == data.seed_id(s2) != data.seed_id(other)


def test_probability_follows_the_mechanism():
    u = universes.get("paper-3var-two-parents", flip=0.1)
    rows = u.sample(8, 0)
    p = u.probability("movability", rows)
    expected = np.where(rows.texture & rows["shape"], 0.9, 0.1)
    assert np.allclose(p, expected)


def test_probability_with_a_hidden_parent_is_estimated_from_features():
    u = universes.get("sar-confounded")
    rows = u.sample(50, 1)
    p = u.probability("movability", rows)
    # P(mov=1 | texture=1) = (0.9*0.9 + 0.1*0.1) / (0.9 + 0.1) * ... = 0.82 with both flips 0.1
    assert np.allclose(p[rows.texture == 1], 0.82, atol=0.01)
    assert np.allclose(p[rows.texture == 0], 0.18, atol=0.01)


def test_unknown_universe_and_parameter():
    with pytest.raises(InputError, match="unknown universe"):
        universes.get("paper-4var")
    with pytest.raises(InputError, match="no parameter 'bogus'"):
        universes.get("paper-2var-connected", bogus=1)
    with pytest.raises(InputError, match="probability"):
        universes.get("paper-2var-connected", flip=1.5)


BAD_FILES = {
    "unknown_parent": ('[[variables]]\nname = "a"\nkind = "binary"\n[[variables]]\nname = "b"\nkind = "binary"\n'
                       'mechanism = { kind = "copy", parents = ["c"] }\n', r"variables\[1\]\.mechanism\.parents: unknown variable 'c'"),
    "cycle": ('[[variables]]\nname = "a"\nkind = "binary"\nmechanism = { kind = "copy", parents = ["b"] }\n'
              '[[variables]]\nname = "b"\nkind = "binary"\nmechanism = { kind = "copy", parents = ["a"] }\n', r"variables: cycle a -> b -> a"),
    "level": ('[[variables]]\nname = "a"\nkind = "categorical"\nlevels = 3\nprobs = [0.5, 0.5]\n', r"variables\[0\]\.probs: expected 3 probabilities"),
    "probability": ('[[variables]]\nname = "a"\nkind = "binary"\np = 1.2\n', r"variables\[0\]\.p: expected a probability in \[0, 1\]"),
    "duplicate": ('[[variables]]\nname = "a"\nkind = "binary"\n[[variables]]\nname = "a"\nkind = "binary"\n', r"variables\[1\]\.name: duplicate name 'a'"),
    "unknown_kind": ('[[variables]]\nname = "a"\nkind = "ternary"\n', r"variables\[0\]\.kind: unknown kind 'ternary'"),
    "unknown_mechanism": ('[[variables]]\nname = "a"\nkind = "binary"\n[[variables]]\nname = "b"\nkind = "binary"\n'
                          'mechanism = { kind = "nand", parents = ["a"] }\n', r"variables\[1\]\.mechanism\.kind: unknown mechanism 'nand'"),
    "missing_field": ('[[variables]]\nkind = "binary"\n', r"variables\[0\]: missing field 'name'"),
    "flip": ('[[variables]]\nname = "a"\nkind = "binary"\n[[variables]]\nname = "b"\nkind = "binary"\n'
             'mechanism = { kind = "copy", parents = ["a"], flip = -0.1 }\n', r"variables\[1\]\.mechanism\.flip: expected a probability"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_universe_file_names_file_and_field(tmp_path, case):
    body, pattern = BAD_FILES[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(f'name = "bad"\ndescription = "bad"\n{body}')
    with pytest.raises(InputError, match=pattern) as err:
        universes.load_file(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_missing_description_and_bad_toml(tmp_path):
    p = tmp_path / "nodesc.toml"
    p.write_text('name = "x"\n[[variables]]\nname = "a"\nkind = "binary"\n')
    with pytest.raises(InputError, match="missing field 'description'"):
        universes.load_file(p)
    q = tmp_path / "broken.toml"
    q.write_text("name = \n")
    with pytest.raises(InputError, match="not valid TOML"):
        universes.load_file(q)


def test_shipped_files_all_validate():
    for path in universes.universe_dir().glob("*.toml"):
        assert universes.validate_file(path).name  # every field checked, and a sample drawn


def test_a_misspelt_field_is_named_not_ignored(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text('name = "t"\ndescription = "x"\n[[variables]]\nname = "a"\nkind = "binary"\n'
                    '[[variables]]\nname = "b"\nkind = "binary"\nmechansim = { kind = "copy", parents = ["a"] }\n')
    with pytest.raises(InputError, match=r"variables\[1\]\.mechansim: not a field of a variable"):
        universes.load_file(path)


def test_parse_do_reads_numbers_once_each():
    assert universes.parse_do("shape=1, texture=0") == {"shape": 1.0, "texture": 0.0}
    for text, message in [("shape=1,shape=0", "set twice"), ("shape=x", "expected a number"),
                          ("shape=-inf", "finite"), ("shape", "expected key=value")]:
        with pytest.raises(InputError, match=message):
            universes.parse_do(text)
    with pytest.raises(InputError, match="finite"):  # the Python API checks too
        universes.get("paper-3var-one-parent").sample(3, 0, do={"shape": float("nan")})


def test_a_universe_file_is_found_by_its_absolute_name(tmp_path, monkeypatch):
    (tmp_path / "w.toml").write_text('name = "w"\ndescription = "x"\n[params]\np = 0.5\n[[variables]]\n'
                                     'name = "a"\nkind = "binary"\np = "$p"\n')
    monkeypatch.chdir(tmp_path)
    assert universes.absolute_spec("./w.toml:p=0.2") == f"{tmp_path / 'w.toml'}:p=0.2"
    assert universes.absolute_spec("paper-2var-connected:flip=0.1") == "paper-2var-connected:flip=0.1"
    u = universes.from_spec("w.toml:p=0.2")
    assert u.name == str(tmp_path / "w.toml") and u.params == {"p": 0.2}
    monkeypatch.chdir("/")
    assert universes.get(u.name, p=0.2).sample(5, 1).equals(u.sample(5, 1))


def test_a_moved_or_copied_universe_file_draws_the_same_data(tmp_path):
    text = Path(universes._files()["paper-3var-two-parents"]).read_text()
    for folder in ("a", "b/c"):
        (tmp_path / folder).mkdir(parents=True)
        (tmp_path / folder / "world.toml").write_text(text)
    drawn = []
    for where in ("a/world.toml", "b/c/world.toml", "paper-3var-two-parents"):
        name = str(tmp_path / where) if where.endswith(".toml") else where
        assert universes.seed_name(name) == "paper-3var-two-parents"
        cells = [sweep.Cell(name, "{}", "empty", "{}", 6, k, 0) for k in range(3)]
        drawn.append([universes.get(name).sample(6, c.data_seed(4)) for c in cells])
    for other in drawn[1:]:
        assert all(x.equals(y) for x, y in zip(drawn[0], other))


def test_sizes_are_checked_before_allocating(monkeypatch):
    u = universes.get("paper-2var-connected")
    monkeypatch.setattr(data, "memory_limit", lambda: 64 * 1000)  # room for 1000 rows of 2 variables
    assert len(u.sample(1000, 0)) == 1000
    with pytest.raises(InputError, match="1001 rows x 2 variables need about .* ask for at most 1000 rows"):
        u.sample(1001, 0)
    with pytest.raises(InputError, match="nodes must be an integer in 2..10000"):
        universes.get("paper-scaling", nodes=10_001)


def test_hidden_confounders_are_the_hidden_common_causes_of_observed_variables():
    assert universes.get("sar-confounded").hidden_confounders() == {"material": ["texture", "movability"]}
    assert all(not universes.get(name).hidden_confounders()
               for name in ("paper-3var-one-parent", "sar-xor", "sar-continuous"))


def test_sar_continuous_description_states_the_rule_its_data_follow():
    # the rule checked on data in test_continuous_threshold_mechanism; the file sets threshold -2
    # on the score -1.5*roughness - mass, which the description must not call "below a threshold"
    assert "1.5*roughness + mass < 2" in universes.get("sar-continuous").description


def test_family_parameters_of_the_wrong_type_are_named():
    for name, params, message in [("sachs", {"reverse": 5}, "reverse must be a list of edges"),
                                  ("sachs", {"dataset": "foo"}, "dataset must be one of"),
                                  ("er-linear", {"graph_seed": -1}, "graph_seed must be an integer >= 0"),
                                  ("er-linear", {"edges_per_node": True}, "edges_per_node must be a number > 0")]:
        with pytest.raises(InputError, match=message):
            universes.get(name, **params)
