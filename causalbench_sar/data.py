"""Seed streams and data files.

Every random draw in the toolkit starts from ``cell_seed(root, *keys)``: a
``numpy.random.SeedSequence`` whose entropy is the run's root seed and whose spawn key is a
stable hash of the cell's keys (universe, parameters, n, replicate, ...). A cell's stream thus
depends only on its own keys, never on which other cells exist or on the order they run in.
"""
from __future__ import annotations

import csv
import functools
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .errors import InputError

SeedLike = int | np.random.SeedSequence | np.random.Generator | None
BYTES_PER_CELL = 32  # a drawn value's footprint while sampling: its array, draws, parent stacks, the frame
MAX_VARIABLES = 10_000  # columns of a table, variables of a universe (a learner's graph is a d x d matrix)


def cell_seed(root: int, *keys: Any) -> np.random.SeedSequence:
    """The seed sequence of one cell: entropy ``root``, spawn key = blake2b(json(keys)) as 4 words."""
    if isinstance(root, bool) or not isinstance(root, (int, np.integer)) or root < 0:
        raise InputError(f"seed {root!r}: expected an integer >= 0")
    blob = json.dumps(keys, sort_keys=True, default=str).encode()
    words = np.frombuffer(hashlib.blake2b(blob, digest_size=16).digest(), dtype=np.uint32)
    return np.random.SeedSequence(entropy=int(root), spawn_key=tuple(int(w) for w in words))


def seed_id(seed: np.random.SeedSequence) -> int:
    """A 63-bit integer that names a seed sequence in result rows."""
    return int(seed.generate_state(1, np.uint64)[0] >> np.uint64(1))


def rng(seed: SeedLike) -> np.random.Generator:
    """A Generator from an int, a SeedSequence or a Generator (returned as it is)."""
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def memory_limit() -> int:
    """The most bytes one table may take: half of this machine's physical memory."""
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2


def check_cells(rows: int, columns: int, where: str) -> None:
    """Raise an InputError naming ``where`` when drawing ``rows`` x ``columns`` values would need
    more than ``memory_limit()`` (at ``BYTES_PER_CELL`` a value), before anything is allocated."""
    need, limit = rows * columns * BYTES_PER_CELL, memory_limit()
    if need > limit:
        raise InputError(f"{where}: {rows} rows x {columns} variables need about {need / 2**30:.3g} GiB, more than "
                         f"the limit of {limit / 2**30:.3g} GiB (half this machine's memory); ask for at most "
                         f"{limit // (columns * BYTES_PER_CELL)} rows")


def stamp(path: str | Path) -> tuple[int, int] | None:
    """A file's version as (size, modification time in ns), or None when it is not a file: the
    key under which a parsed file is cached, so that an edited file is read again."""
    path = Path(path)
    return (path.stat().st_size, path.stat().st_mtime_ns) if path.is_file() else None


def file_digest(path: str | Path) -> str:
    """The SHA-256 of a file's bytes (hex), read once per file version (``stamp``): what
    identifies a data file wherever it lies (``universes.stream_keys``)."""
    return _digest(str(path), stamp(path))


@functools.lru_cache(maxsize=64)
def _digest(path: str, version: tuple[int, int] | None) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _csv_header(path: Path) -> list[str]:
    """A CSV file's header as written (pandas renames a repeated name ``x.1``)."""
    with path.open(newline="", encoding="utf-8") as f:
        return next(csv.reader(f), [])


def _csv_rows(path: Path) -> int:
    """A CSV file's data rows, counted as line ends past the header (a last line without one
    counts too) in 1 MiB blocks, without parsing: an upper bound where a quoted field spans lines."""
    lines, last = 0, b"\n"
    with path.open("rb") as f:
        while block := f.read(1 << 20):
            lines += block.count(b"\n")
            last = block[-1:]
    return max(lines + (last != b"\n") - 1, 0)


def table_shape(path: Path, header: list[str] | None) -> tuple[int, int]:
    """A data file's rows and columns, read from its header and line ends (CSV) or its metadata
    (parquet), without loading it."""
    if header is not None:
        return _csv_rows(path), len(header)
    import pyarrow.parquet as pq

    meta = pq.read_metadata(path)
    return meta.num_rows, meta.num_columns


def check_shape(path: Path, rows: int, columns: int) -> None:
    """Refuse a table of more than ``MAX_VARIABLES`` columns, or one whose values would need more
    than ``memory_limit()`` (``check_cells``), naming the file."""
    if columns > MAX_VARIABLES:
        raise InputError(f"{path}: {columns} columns, more than the limit of {MAX_VARIABLES} variables")
    check_cells(rows, columns, str(path))


TABLE_FORMATS = {"csv": pd.read_csv, "parquet": pd.read_parquet}
"""Data file formats by name; a file's format is its suffix unless declared."""


def read_table(path: str | Path, fmt: str = "") -> pd.DataFrame:
    """Read a data file (.csv or .parquet, or the format ``fmt`` of ``TABLE_FORMATS`` whatever
    its suffix) into a DataFrame; other suffixes, a repeated column name, a file without rows, a
    file too large (``check_shape``, before it is read) and a file that does not parse are
    InputErrors. The frame's ``attrs["source"]`` is the path, so that a learner's data errors name
    the file (``learners.base.check_data``)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a directory; expected a .csv or .parquet file")
    if fmt and fmt not in TABLE_FORMATS:
        raise InputError(f"{path}: unknown data format {fmt!r}; expected one of {list(TABLE_FORMATS)}")
    fmt = fmt or path.suffix.lstrip(".")
    if fmt not in TABLE_FORMATS:
        raise InputError(f"{path}: expected a .csv or .parquet file")
    try:
        header = _csv_header(path) if fmt == "csv" else None
        shape = table_shape(path, header)
    except Exception as exc:  # a parser error is bad input, reported in one line
        raise InputError(f"{path}: cannot read: {str(exc).splitlines()[0]}") from None
    check_shape(path, *shape)
    try:
        df = TABLE_FORMATS[fmt](path)
    except Exception as exc:  # a parser error is bad input, reported in one line
        raise InputError(f"{path}: cannot read: {str(exc).splitlines()[0]}") from None
    names = header if header is not None else [str(c) for c in df.columns]
    repeated = [c for i, c in enumerate(names) if c in names[:i]]
    if repeated:
        raise InputError(f"{path}: column {repeated[0]!r} appears more than once; give each column its own name")
    if len(df) == 0:
        raise InputError(f"{path}: has a header but no rows")
    df.attrs["source"] = str(path)
    return df


def write_table(df: pd.DataFrame, path: str | Path) -> Path:
    """Write a DataFrame to .csv or .parquet, by the path's suffix, making missing folders;
    a folder or file that cannot be written is an InputError naming ``--out``."""
    path = Path(path)
    if path.suffix not in (".csv", ".parquet"):
        raise InputError(f"--out {path}: expected a .csv or .parquet file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        df.to_csv(path, index=False) if path.suffix == ".csv" else df.to_parquet(path, index=False)
    except OSError as exc:  # pyarrow's errors are OSErrors too, with the reason in their text
        reason = exc.strerror or " ".join(str(exc).split())
        raise InputError(f"--out {path}: cannot write: {reason}") from None
    return path


def read_square(path: str | Path, threshold: float = 0.0) -> tuple[list[str], np.ndarray]:
    """Read a square adjacency or weight matrix from CSV: its header names the variables, rows
    are causes and columns effects (``m[i, j]`` is the weight of ``i -> j``).

    An optional first column of row names is allowed; it must name the header's variables, and
    the rows are then put in the header's order (rows without names follow the header's order).
    An entry that is not a finite number, and a diagonal entry with ``|w| > threshold`` (a
    self-loop, which no DAG has), are InputErrors naming the file.
    """
    df = read_table(path)
    names = [str(c) for c in df.columns]
    rows = None
    if df.shape[1] == len(df) + 1 and not pd.api.types.is_numeric_dtype(df.iloc[:, 0]):
        rows, names = [str(r) for r in df.iloc[:, 0]], names[1:]
        df = df.iloc[:, 1:]
    if df.shape[0] != df.shape[1]:
        raise InputError(f"{path}: expected a square matrix with a header of variable names, got "
                         f"{df.shape[0]} rows x {df.shape[1]} columns with header {names}")
    if rows is not None:
        if sorted(rows) != sorted(names):
            raise InputError(f"{path}: the first column's row names {rows} are not the header's names {names}")
        df = df.iloc[[rows.index(c) for c in names]]
    try:
        mat = df.to_numpy(dtype=np.float64)
    except ValueError:
        raise InputError(f"{path}: matrix entries must be numbers") from None
    if not np.isfinite(mat).all():
        i, j = np.argwhere(~np.isfinite(mat))[0]
        raise InputError(f"{path}: entry {names[i]} -> {names[j]} is {mat[i, j]}; matrix entries must be finite numbers")
    loops = [(c, w) for c, w in zip(names, np.diag(mat)) if abs(w) > threshold]
    if loops:
        name, w = loops[0]
        raise InputError(f"{path}: self-loop {name} -> {name} (diagonal entry {w:g}); a DAG has no self-loops")
    return names, mat


def read_matrix(path: str | Path, columns: list[str], threshold: float = 0.0) -> np.ndarray:
    """Read a d x d adjacency or weight matrix (``read_square``) whose header holds exactly
    ``columns`` (in any order), returned in ``columns`` order."""
    names, mat = read_square(path, threshold)
    if sorted(names) != sorted(columns):
        raise InputError(f"{path}: expected a {len(columns)}x{len(columns)} matrix with header {columns}, "
                         f"got {len(names)}x{len(names)} with header {names}")
    return reorder(mat, names, columns)


def reorder(mat: np.ndarray, names: list[str], columns: list[str]) -> np.ndarray:
    """A square matrix whose rows and columns are the variables ``names``, put in ``columns``
    order (the same names in any order): ``out[i, j] = mat[names.index(columns[i]), ...]``."""
    order = [list(names).index(c) for c in columns]
    return mat[np.ix_(order, order)]
