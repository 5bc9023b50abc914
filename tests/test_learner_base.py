"""The shared learner plumbing in learners/base.py: the one-BLAS-thread context and check_data."""
import numpy as np
import pandas as pd
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from causalbench_sar.errors import InputError
from causalbench_sar.learners.base import check_data, one_blas_thread


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_one_blas_thread_limits_blas_and_restores_the_previous_limits():
    assert _blas_threads(), "no BLAS library is loaded, so the test would check nothing"
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        for _ in range(2):  # the second time through uses the cached controller
            with one_blas_thread():
                assert set(_blas_threads()) == {1}
            assert _blas_threads() == before


def test_check_data_drops_underscore_columns_and_keeps_the_rest_in_order():
    df = pd.DataFrame({"b": [1.0, 2.0, 3.0], "_do": ["x", "x", "x"], "a": [1, 0, 1],
                       "c": [True, False, True]})
    arr, columns = check_data(df)
    assert columns == ["b", "a", "c"]
    np.testing.assert_array_equal(arr, df[["b", "a", "c"]].to_numpy(dtype=np.float64))
    assert arr.dtype == np.float64


def test_check_data_matches_the_plain_selection_on_random_frames():
    rng = np.random.default_rng(0)
    for _ in range(20):
        n, d = int(rng.integers(1, 8)), int(rng.integers(1, 6))
        df = pd.DataFrame(rng.normal(size=(n, d)), columns=[f"X{i}" for i in range(d)])
        arr, columns = check_data(df, min_rows=1)
        assert columns == list(df.columns)
        np.testing.assert_array_equal(arr, df.to_numpy())


@pytest.mark.parametrize("frame, message", [
    (pd.DataFrame({"a": [1.0, 2.0], "b": ["x", "y"]}), "column 'b' is not numeric"),
    (pd.DataFrame({"a": [1.0, np.nan]}), "NaN or infinite"),
    (pd.DataFrame({"a": [1.0]}), "1 row(s)"),
    (pd.DataFrame({"_do": ["x", "y"]}), "no columns"),
])
def test_check_data_rejects_bad_frames(frame, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        check_data(frame)
