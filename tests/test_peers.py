"""The peers table (``causalbench_sar.peers``): same data for all, missing peers listed."""
from __future__ import annotations

import math

import pytest

from causalbench_sar import peers
from causalbench_sar.errors import InputError
from causalbench_sar.learners.causalnex_peer import CausalNexPeer


def test_peers_table_lists_unavailable_peers(tmp_path, monkeypatch):
    monkeypatch.delenv(peers.NOTEARS_REF_ENV, raising=False)
    monkeypatch.setattr(CausalNexPeer, "available", lambda self: False)
    path = peers.write(tmp_path, settings=["paper"], counts={"paper": 2})
    table = peers.compare(["paper"], {"paper": 2})
    assert path.read_text().count("not available") == 2
    ok = table[table["status"] == "ok"]
    assert list(ok["participant"]) == ["ours (notears-lasso)", "sortnregress"]
    assert ok["vs_ours"].iloc[0] == 1.0 and (ok["fits"] == 2).all()
    assert all(0 <= s <= 6 for s in ok["mean_shd"])  # 3 variables: 3 pairs (a loose bound)
    assert table[table["status"] != "ok"]["seconds_per_fit"].map(math.isnan).all()


def test_notears_reference_must_be_outside_the_repo(tmp_path, monkeypatch):
    monkeypatch.setenv(peers.NOTEARS_REF_ENV, str(peers.REPO))
    assert peers.notears_reference() is None
    (tmp_path / "notears").mkdir()
    (tmp_path / "notears" / "linear.py").write_text("def notears_linear(X, *a, **k):\n    return X[:0]\n")
    monkeypatch.setenv(peers.NOTEARS_REF_ENV, str(tmp_path))
    assert peers.notears_reference().notears_linear is not None


def test_unknown_setting_is_an_input_error():
    with pytest.raises(InputError, match="--setting"):
        peers.compare(["nope"])
