"""The universe file format: a parsed TOML table checked field by field and built into a
``Universe`` (``build``); every error names the file and the field (see ``universes`` for the format)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from . import cpt
from .errors import InputError
from .universe_model import (DISTRIBUTION_ARGS, DISTRIBUTIONS, KINDS, LOGIC, MAX_LEVELS, MAX_VARIABLES,
                             MECHANISMS, SCALES, SCORED, Mechanism, Universe, Variable)

TOP_FIELDS = ("name", "description", "figure", "reference", "family", "params", "variables")
VARIABLE_FIELDS = ("name", "kind", "levels", "probs", "p", "distribution", "hidden", "mechanism")


def _substitute(value: Any, params: dict[str, Any], where: str) -> Any:
    """Replace ``"$name"`` strings by parameter values, recursively."""
    if isinstance(value, str) and value.startswith("$"):
        if value[1:] not in params:
            raise InputError(f"{where}: refers to unknown parameter {value!r}")
        return params[value[1:]]
    if isinstance(value, dict):
        return {k: _substitute(v, params, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, params, f"{where}[{i}]") for i, v in enumerate(value)]
    return value


def _need(table: dict, key: str, where: str) -> Any:
    if key not in table:
        raise InputError(f"{where}: missing field {key!r}")
    return table[key]


def _table(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"{where}: expected a table, got {value!r}")
    return value


def _known_fields(table: dict, known: tuple[str, ...], where: str, what: str) -> None:
    unknown = [k for k in table if k not in known]
    if unknown:
        raise InputError(f"{where}.{unknown[0]}: not a field of {what}; expected one of {list(known)}")


def _article(word: str) -> str:
    return "an" if word[0] in "aeiou" else "a"


def _number(value: Any, where: str) -> float:
    """A finite real number (a bool is not one), or an InputError naming the field."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _probability(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
        raise InputError(f"{where}: expected a probability in [0, 1], got {value!r}")
    return float(value)


def _distribution(spec: Any, where: str) -> dict:
    if not isinstance(spec, dict) or spec.get("kind") not in DISTRIBUTIONS:
        raise InputError(f"{where}: expected a table with kind one of {list(DISTRIBUTIONS)}")
    args = DISTRIBUTION_ARGS[spec["kind"]]
    _known_fields(spec, ("kind", *args), where, f"{_article(spec['kind'])} {spec['kind']} distribution")
    for key in args:
        if key in spec and _number(spec[key], f"{where}.{key}") < 0 and key in SCALES:
            raise InputError(f"{where}.{key}: expected a number >= 0, got {spec[key]!r}")
    return spec


def _variable(raw: Any, where: str) -> Variable:
    raw = _table(raw, where)
    name = _need(raw, "name", where)
    if not isinstance(name, str) or not name:
        raise InputError(f"{where}.name: expected a non-empty string, got {name!r}")
    _known_fields(raw, VARIABLE_FIELDS, where, "a variable")
    kind = _need(raw, "kind", where)
    if kind not in KINDS:
        raise InputError(f"{where}.kind: unknown kind {kind!r}; expected one of {list(KINDS)}")
    levels = 2 if kind == "binary" else raw.get("levels")
    if kind == "categorical" and (not isinstance(levels, int) or isinstance(levels, bool) or levels < 2):
        raise InputError(f"{where}.levels: expected an integer >= 2 for a categorical variable, got {levels!r}")
    if kind == "categorical" and levels > MAX_LEVELS:
        raise InputError(f"{where}.levels: {levels} levels, more than the limit of {MAX_LEVELS} (a learner "
                         "one-hot encodes a categorical, one column per level)")
    if kind == "continuous":
        levels = None
    probs = raw.get("probs")
    if probs is not None and not isinstance(probs, list):
        raise InputError(f"{where}.probs: expected a list of probabilities, got {probs!r}")
    if "p" in raw:
        if kind != "binary":
            raise InputError(f"{where}.p: only a binary variable takes p")
        p = _probability(raw["p"], f"{where}.p")
        probs = [1 - p, p]
    if probs is not None:
        probs = [_probability(x, f"{where}.probs[{i}]") for i, x in enumerate(probs)]
        if len(probs) != levels or abs(sum(probs) - 1) > 1e-9:
            raise InputError(f"{where}.probs: expected {levels} probabilities summing to 1, got {probs}")
    dist = _distribution(raw["distribution"], f"{where}.distribution") if "distribution" in raw else None
    mech = None
    if "mechanism" in raw:
        mw = f"{where}.mechanism"
        m = _table(raw["mechanism"], mw)
        mkind = _need(m, "kind", mw)
        if mkind not in MECHANISMS:
            raise InputError(f"{mw}.kind: unknown mechanism {mkind!r}; expected one of {list(MECHANISMS)}")
        _known_fields(m, _mechanism_fields(mkind), mw, f"{_article(mkind)} {mkind} mechanism")
        parents = _need(m, "parents", mw)
        if not isinstance(parents, list) or not all(isinstance(p, str) for p in parents):
            raise InputError(f"{mw}.parents: expected a list of variable names, got {parents!r}")
        if mkind in ("copy", "not") and len(parents) != 1:
            raise InputError(f"{mw}.parents: {mkind} takes exactly one parent, got {parents}")
        if (mkind == "linear-gaussian") != (kind == "continuous"):
            raise InputError(f"{mw}.kind: {mkind} cannot give a {kind} variable")
        weights = m.get("weights", [1.0] * len(parents))
        if not isinstance(weights, list) or len(weights) != len(parents):
            raise InputError(f"{mw}.weights: expected a list of {len(parents)} numbers, one per parent, got {weights!r}")
        weights = [_number(w, f"{mw}.weights[{i}]") for i, w in enumerate(weights)]
        noise = m.get("noise", 0.0)
        if isinstance(noise, dict):
            _distribution(noise, f"{mw}.noise")
        elif isinstance(noise, bool) or not isinstance(noise, (int, float)) or not 0 <= noise < math.inf:
            raise InputError(f"{mw}.noise: expected a scale >= 0 or a distribution table, got {noise!r}")
        mech = Mechanism(kind=mkind, parents=parents, weights=weights, bias=_number(m.get("bias", 0.0), f"{mw}.bias"),
                         threshold=_number(m.get("threshold", 0.0), f"{mw}.threshold"),
                         flip=_probability(m.get("flip", 0.0), f"{mw}.flip"), noise=noise,
                         table=_need(m, "table", mw) if mkind == "cpt" else None)  # checked by _order
    hidden = raw.get("hidden", False)
    if not isinstance(hidden, bool):
        raise InputError(f"{where}.hidden: expected true or false, got {hidden!r}")
    return Variable(name=name, kind=kind, levels=levels, probs=probs, distribution=dist, hidden=hidden,
                    mechanism=mech)


def _mechanism_fields(kind: str) -> tuple[str, ...]:
    """The fields a mechanism of ``kind`` reads; any other field is a mistake worth naming."""
    fields = ("kind", "parents")
    if kind == "cpt":
        return fields + ("table",)
    if kind in SCORED:
        fields += ("weights", "bias")
    if kind == "threshold":
        fields += ("threshold",)
    return fields + (("noise",) if kind == "linear-gaussian" else ("flip",))


def _order(variables: list[Variable], where: str) -> list[str]:
    """Check names, parents and cpt tables (made arrays of their parents' levels by
    ``cpt.check_table``); a topological order of the names (or an error naming the cycle)."""
    by_name: dict[str, Variable] = {}
    for i, v in enumerate(variables):
        if v.name in by_name:
            raise InputError(f"{where}.variables[{i}].name: duplicate name {v.name!r}")
        by_name[v.name] = v
    g = nx.DiGraph()
    g.add_nodes_from(by_name)
    for i, v in enumerate(variables):
        for p in v.parents:
            if p not in by_name:
                raise InputError(f"{where}.variables[{i}].mechanism.parents: unknown variable {p!r}")
            if by_name[p].kind == "continuous" and v.mechanism.kind in LOGIC:
                raise InputError(f"{where}.variables[{i}].mechanism: {v.mechanism.kind} needs binary parents, "
                                 f"{p!r} is continuous")
            g.add_edge(p, v.name)
        if v.mechanism is not None and v.mechanism.kind == "cpt":
            mw = f"{where}.variables[{i}].mechanism"
            continuous = [p for p in v.parents if by_name[p].kind == "continuous"]
            if continuous:
                raise InputError(f"{mw}: cpt needs discrete parents, {continuous[0]!r} is continuous")
            v.mechanism.table = cpt.check_table(v.mechanism.table, [by_name[p].levels for p in v.parents],
                                                v.levels, f"{mw}.table")
    try:
        cycle = nx.find_cycle(g)
        raise InputError(f"{where}.variables: cycle {' -> '.join([e[0] for e in cycle] + [cycle[0][0]])}")
    except nx.NetworkXNoCycle:
        pass
    rank = {name: i for i, name in enumerate(by_name)}
    return list(nx.lexicographical_topological_sort(g, key=rank.get))


def file_params(family: str, params: dict[str, Any], folder: Path | None) -> dict[str, str]:
    """The parameters naming files that ``family`` reads (``families.PATHS``), each as the path
    it is read from: a relative one from ``folder`` (by default the working directory)."""
    from .families import PATHS

    names = PATHS[family](params) if family in PATHS else ()
    return {k: str(Path(folder or ".") / Path(v).expanduser()) for k, v in params.items()
            if k in names and isinstance(v, str) and v}


def build(raw: dict, params: dict[str, Any] | None = None, where: str = "universe",
          folder: Path | None = None) -> Universe:
    """A Universe from a parsed universe table and parameter overrides, validated. A family's
    file parameters (``families.PATHS``) given as relative paths are read from ``folder``, the
    universe file's folder (by default the working directory)."""
    raw = _table(raw, where)
    for key in ("name", "description"):
        if not isinstance(_need(raw, key, where), str):
            raise InputError(f"{where}.{key}: expected a string, got {raw[key]!r}")
    if not isinstance(raw.get("reference", ""), str):
        raise InputError(f"{where}.reference: expected a string, got {raw['reference']!r}")
    _known_fields(raw, TOP_FIELDS, where, "a universe file")
    defaults = dict(_table(raw.get("params", {}), f"{where}.params"))
    params = dict(params or {})
    for key in params:
        if key not in defaults:
            raise InputError(f"universe {raw['name']}: no parameter {key!r}; expected one of {list(defaults) or 'none'}")
    params = {**defaults, **params}
    raw = dict(raw)
    family = raw.get("family")
    if family is not None:
        from .families import FAMILIES  # the builders import this module's limits

        if family not in FAMILIES:
            raise InputError(f"{where}.family: unknown family {family!r}; expected one of {list(FAMILIES)}")
        raw = {**raw, **FAMILIES[family]({**params, **file_params(family, params, folder)},
                                          f"universe {raw['name']}")}
    table = raw.pop("table", None)
    table_graph = raw.pop("table_graph", None)
    raw_vars = _substitute(_need(raw, "variables", where), params, f"{where}.variables")
    if not isinstance(raw_vars, list) or not raw_vars:
        raise InputError(f"{where}.variables: expected a non-empty list of variable tables")
    if len(raw_vars) > MAX_VARIABLES:
        raise InputError(f"{where}.variables: {len(raw_vars)} variables, more than the limit of {MAX_VARIABLES}")
    variables = [_variable(v, f"{where}.variables[{i}]") for i, v in enumerate(raw_vars)]
    if all(v.hidden for v in variables):
        raise InputError(f"{where}.variables: every variable is hidden; a universe needs at least one observed "
                         "variable (its data has one column per observed variable)")
    order = _order(variables, where) if table_graph is None else [v.name for v in variables]
    return Universe(name=raw["name"], description=raw["description"], variables=variables, params=params,
                    figure=raw.get("figure"), reference=raw.get("reference", ""), source=where, table=table,
                    table_graph=table_graph, order=order, has_truth=table is None or table_graph is not None)
