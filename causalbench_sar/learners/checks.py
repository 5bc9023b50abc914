"""The checks a learner makes of what it is given: its parameters (``check_int``,
``check_number``) and its data (``check_data``, ``check_finite``), each refusal one line naming
the data or the learner and the field."""
from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..errors import InputError, expect_int


def check_int(learner: str, key: str, value: Any, minimum: int = 1) -> None:
    """Raise a one-line InputError unless ``value`` is an integer (a bool is not) >= ``minimum``."""
    expect_int(f"{learner}: {key}", value, minimum)


def check_number(learner: str, key: str, value: Any, minimum: float = 0.0, *, strict: bool = False) -> None:
    """Raise a one-line InputError unless ``value`` is a real number >= ``minimum`` (> when
    ``strict``); NaN and bools fail."""
    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.number))
    if not (ok and (value > minimum if strict else value >= minimum)):
        raise InputError(f"{learner}: {key} must be a number {'>' if strict else '>='} {minimum:g}, got {value!r}")


def check_data(X: Any, name: str = "X", min_rows: int = 2) -> tuple[np.ndarray, list[str]]:
    """Turn a DataFrame or array into a float64 array and column names, or raise InputError.

    Rejected, each with one line that names the data (``name``, or the file a frame was read from:
    its ``attrs["source"]``, ``data.read_table``) and the column: non-numeric columns, NaN or
    infinite values (with the row), values whose squares overflow (``check_finite``), fewer than
    ``min_rows`` rows, and fewer than one column. Columns whose name starts with ``_`` (such as the
    ``_do`` intervention mark) are dropped first.
    """
    name = data_source(X, name)
    if isinstance(X, pd.DataFrame):
        marked = [str(c).startswith("_") for c in X.columns]
        if any(marked):
            X = X.loc[:, [not m for m in marked]]
        bad = [str(c) for c, dtype in zip(X.columns, X.dtypes) if not pd.api.types.is_numeric_dtype(dtype)
               and not pd.api.types.is_bool_dtype(dtype)]
        if bad:
            column = X[bad[0]]
            row = int(np.argmax(pd.to_numeric(column, errors="coerce").isna() & column.notna()))
            raise InputError(f"{name}: column {bad[0]!r}, row {row + 1}: {column.iloc[row]!r} is not a number")
        columns = [str(c) for c in X.columns]
        arr = X.to_numpy(dtype=np.float64)
    else:
        try:
            arr = np.asarray(X, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{name}: expected a numeric array or DataFrame") from None
        if arr.ndim != 2:
            raise InputError(f"{name}: expected a 2-D array, got {arr.ndim}-D")
        columns = [f"X{i}" for i in range(arr.shape[1])]
    if arr.shape[1] < 1:
        raise InputError(f"{name}: no columns")
    if arr.shape[0] < min_rows:
        raise InputError(f"{name}: {arr.shape[0]} row(s); at least {min_rows} are needed")
    check_finite(arr, columns, name)
    return arr, columns


def data_source(X: Any, default: str = "X") -> str:
    """What a data error calls ``X``: the file a frame was read from (``data.read_table``), else ``default``."""
    return X.attrs.get("source", default) if isinstance(X, pd.DataFrame) else default


def check_finite(arr: np.ndarray, columns: list[str], name: str) -> None:
    """Raise an InputError naming the column and row of the first NaN or infinite value, or the
    column whose sum of squares overflows float64 (|x| near 1e154 or above: every learner's loss
    or covariance squares the data, and an inf there ends a fit as "converged" on nothing)."""
    finite = np.isfinite(arr)
    if not finite.all():
        row, col = np.argwhere(~finite)[0]
        raise InputError(f"{name}: column {columns[col]!r}, row {row + 1}: {arr[row, col]}; expected finite "
                         "numbers")
    with np.errstate(over="ignore"):
        squares = np.einsum("ij,ij->j", arr, arr)
    if not np.isfinite(squares).all():
        col = int(np.argmax(~np.isfinite(squares)))
        raise InputError(f"{name}: column {columns[col]!r}: values up to {np.abs(arr[:, col]).max():.3g} overflow "
                         "float64 when squared; rescale the column")

