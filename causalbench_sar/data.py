"""Seed streams and data files.

Every random draw in the toolkit starts from ``cell_seed(root, *keys)``: a
``numpy.random.SeedSequence`` whose entropy is the run's root seed and whose spawn key is a
stable hash of the cell's keys (universe, parameters, n, replicate, ...). A cell's stream thus
depends only on its own keys, never on which other cells exist or on the order they run in.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .errors import InputError

SeedLike = int | np.random.SeedSequence | np.random.Generator | None


def cell_seed(root: int, *keys: Any) -> np.random.SeedSequence:
    """The seed sequence of one cell: entropy ``root``, spawn key = blake2b(json(keys)) as 4 words."""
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


def read_table(path: str | Path) -> pd.DataFrame:
    """Read a data file (.csv or .parquet) into a DataFrame; other suffixes are an InputError."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    readers = {".csv": pd.read_csv, ".parquet": pd.read_parquet}
    if path.suffix not in readers:
        raise InputError(f"{path}: expected a .csv or .parquet file")
    try:
        return readers[path.suffix](path)
    except Exception as exc:  # a parser error is bad input, reported in one line
        raise InputError(f"{path}: cannot read: {str(exc).splitlines()[0]}") from None


def write_table(df: pd.DataFrame, path: str | Path) -> Path:
    """Write a DataFrame to .csv or .parquet, by the path's suffix."""
    path = Path(path)
    if path.suffix not in (".csv", ".parquet"):
        raise InputError(f"--out {path}: expected a .csv or .parquet file")
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False) if path.suffix == ".csv" else df.to_parquet(path, index=False)
    return path


def read_matrix(path: str | Path, columns: list[str]) -> np.ndarray:
    """Read a d x d adjacency or weight matrix from CSV with a header of column names.

    The header must hold exactly ``columns`` (in any order); rows follow the header's order and
    the matrix is returned in ``columns`` order. An optional first column of row names is allowed.
    """
    df = read_table(path)
    if df.shape[1] == len(columns) + 1 and not pd.api.types.is_numeric_dtype(df.iloc[:, 0]):
        df = df.set_index(df.columns[0])
    if sorted(map(str, df.columns)) != sorted(columns) or len(df) != len(columns):
        raise InputError(f"{path}: expected a {len(columns)}x{len(columns)} matrix with header {columns}, "
                         f"got {df.shape[0]}x{df.shape[1]} with header {list(map(str, df.columns))}")
    order = [list(map(str, df.columns)).index(c) for c in columns]
    try:
        mat = df.to_numpy(dtype=np.float64)
    except ValueError:
        raise InputError(f"{path}: matrix entries must be numbers") from None
    return mat[np.ix_(order, order)]
