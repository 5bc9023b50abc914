"""``runs export``: every stored row of a run, or of every run below a folder, as one table in a
file (CSV, parquet or JSON) that reads back with the types ``runs.load`` gives.

One row per stored cell: for a sweep (curve, scale, the sweeps of a reproduction) one fit, with
its keys (universe and its parameters, learner and its parameters, n, replicate, restart), its
seeds (``seed`` of the dataset, ``learner_seed``), fit info (converged, iterations, h, seconds,
dag_threshold), ``error`` ("" for a fit that succeeded) and every metric, the orientation scores
(``orientation.ORIENTATION``: arrowhead, tail and v-structure precision and recall) always among
them (NaN where a universe has no truth or the fit failed). Other stores (RL, tie, active runs)
give their own rows as stored. Two columns come first: ``store`` (the store's folder relative to
the folder exported, "." for itself) and ``store_kind`` (its manifest's kind).

With ``graphs`` each sweep row also carries its learned graph: ``edges``, the JSON list
``[["cause", "effect"], ...]`` stored at fit time (``stability.edge_text``; a CPDAG's undirected
edge appears in both directions; empty for a failed fit), and ``nodes``, the JSON list of the
universe's observed variables (the graph's rows and columns in order; empty where the universe
cannot be rebuilt here). ``adjacency`` turns the two back into a matrix.

Missing values: CSV writes ``NaN`` (an empty field is an empty text, as ``error`` of a fit that
succeeded); JSON is pandas' table orient (a Table Schema of the column types, then the records,
missing values as null); parquet keeps pandas' types itself. ``read`` reads any of the three back.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from . import orientation, runs, stability
from .errors import InputError

SWEEP_KINDS = ("curve", "scale")
"""Manifest kinds whose rows are fits of a sweep (they carry graphs and orientation scores)."""
NA = "NaN"
"""How a CSV export writes a missing value."""


def _csv(df: pd.DataFrame, buffer: io.BytesIO) -> None:
    buffer.write(df.to_csv(index=False, na_rep=NA).encode())


def _json(df: pd.DataFrame, buffer: io.BytesIO) -> None:
    buffer.write(df.to_json(orient="table", index=False, indent=1).encode())


def _parquet(df: pd.DataFrame, buffer: io.BytesIO) -> None:
    df.to_parquet(buffer, index=False)


def _read_csv(path: Path) -> pd.DataFrame:
    df = pd.read_csv(path, keep_default_na=False, na_values=[NA])
    if "converged" in df:
        df["converged"] = df["converged"].astype("boolean")
    return df


FORMATS: dict[str, tuple[Callable[[pd.DataFrame, io.BytesIO], None], Callable[[Path], pd.DataFrame]]] = {
    "csv": (_csv, _read_csv),
    "parquet": (_parquet, pd.read_parquet),
    "json": (_json, lambda path: pd.read_json(path, orient="table")),
}
"""Each format's writer (into a buffer) and reader."""


def _format(name: str) -> str:
    if name not in FORMATS:
        raise InputError(f"--format {name}: expected one of {', '.join(FORMATS)}")
    return name


def _stores(root: Path) -> list[Path]:
    """The folders at or below ``root`` that hold a results store, in path order."""
    if not root.is_dir():
        raise InputError(f"{root}: not a run directory (no such folder)")
    found = sorted(p.parent for p in root.glob(f"**/{runs.RESULTS}"))
    if not found:
        raise InputError(f"{root}: not a run directory (no {runs.RESULTS} in it or below it)")
    return found


def _nodes(rows: pd.DataFrame) -> pd.Series:
    """Per row, the JSON list of its universe's observed variables ("" where it cannot be built)."""
    from .report.labels import universe_of

    keys = rows[["universe", "universe_params"]].drop_duplicates()
    names = {}
    for u, up in keys.itertuples(index=False):
        built = universe_of(u, up)
        names[(u, up)] = json.dumps(built.observed) if built is not None else ""
    return pd.Series([names[k] for k in zip(rows["universe"], rows["universe_params"])], index=rows.index,
                     dtype="str")


def table(run_dir: str | os.PathLike[str], *, graphs: bool = False) -> pd.DataFrame:
    """Every stored row at or below ``run_dir`` (see the module docstring): ``runs.load`` of each
    store with ``store`` and ``store_kind`` first, a sweep's rows with every orientation column, and with
    ``graphs`` its ``edges`` and ``nodes`` (without, ``edges`` is left out). A folder holding no
    store is an InputError, and so is ``graphs`` for a run with no sweep rows (no graphs stored)."""
    root = Path(run_dir)
    parts = []
    for path in _stores(root):
        kind = runs.read_manifest(path).get("kind", "") if (path / runs.MANIFEST).exists() else ""
        rows = runs.load(path)
        if kind in SWEEP_KINDS:
            rows = rows.assign(**{c: float("nan") for c in orientation.ORIENTATION if c not in rows})
            if graphs:
                rows = rows.assign(edges=rows["edges"].fillna("") if "edges" in rows else "", nodes=_nodes(rows))
        rows.insert(0, "store", str(path.relative_to(root)))
        rows.insert(1, "store_kind", str(kind))
        parts.append(rows)
    df = pd.concat(parts, ignore_index=True)
    if graphs and not df["store_kind"].isin(SWEEP_KINDS).any():
        raise InputError(f"--graphs: {root} holds no sweep (curve, scale, reproduce discovery), so no learned "
                         "graphs; export it without --graphs")
    if not graphs and "edges" in df:
        df = df.drop(columns="edges")
    return df


def write(run_dir: str | os.PathLike[str], out: str | os.PathLike[str] | None = None, *, fmt: str = "csv",
          graphs: bool = False) -> tuple[Path, pd.DataFrame]:
    """Export ``table(run_dir, graphs=graphs)`` to ``out`` (default ``RUN_DIR/export.FORMAT``) in
    format ``fmt`` (``FORMATS``); return the path and the table. The file is written whole or not at
    all (a temporary file renamed over it); a folder or an unwritable path is an InputError naming
    ``--out``."""
    writer = FORMATS[_format(fmt)][0]
    target = Path(out) if out is not None else Path(run_dir) / f"export.{fmt}"
    if target.is_dir():
        raise InputError(f"--out {target}: is a folder; expected a file path")
    df = table(run_dir, graphs=graphs)
    buffer = io.BytesIO()
    writer(df, buffer)
    tmp = target.with_name(f".{target.name}.tmp")
    try:
        tmp.write_bytes(buffer.getvalue())
        os.replace(tmp, target)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise InputError(f"--out {target}: cannot write: {exc.strerror or exc}") from None
    return target, df


def read(path: str | os.PathLike[str], fmt: str | None = None) -> pd.DataFrame:
    """An exported table read back with the types it was written with (``fmt`` defaults to the
    file's suffix)."""
    path = Path(path)
    return FORMATS[_format(fmt or path.suffix.lstrip("."))][1](path)


def adjacency(edges: str, nodes: str) -> pd.DataFrame:
    """The 0/1 matrix of an exported graph: rows are causes, columns effects, in ``nodes`` order
    (an undirected edge is 1 both ways)."""
    names = json.loads(nodes)
    out = pd.DataFrame(0, index=names, columns=names)
    for a, b in stability.edges_of(edges) if edges else []:
        out.loc[a, b] = 1
    return out
