"""The online selector over sparse counts (past DENSE_MAX_CELLS): the same as dense."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel import io
from bayes_featsel.datasets import synthetic_policy
from bayes_featsel.online import checkpoint
from bayes_featsel.online import selector as online

CARD = {"f0": 3, "f1": 4, "f2": 2, "f3": 5}


def fit(rule, n_tasks=4, **kwargs):
    sel = bfs.OnlineFeatureSelector(rule=rule, **kwargs)
    for t in range(n_tasks):
        obs, opt = synthetic_policy(600, CARD, ["f0", "f1"], seed=30 + t)
        sel.partial_fit(obs, opt)
    return sel, obs


@pytest.mark.parametrize("rule", ["mean", "evidence", "bayes"])
def test_sparse_selector_equals_dense(monkeypatch, rule):
    dense, obs = fit(rule)
    monkeypatch.setattr(online, "DENSE_MAX_CELLS", 0)  # every table sparse
    sparse, _ = fit(rule)
    assert isinstance(dense.counts_, xr.DataArray)
    assert isinstance(sparse.counts_, bfs.SparseCounts)
    np.testing.assert_array_equal(sparse.counts_.to_dataarray().values, dense.counts_.values)
    for var in ("selected", "n_configurations", "criterion_name"):
        np.testing.assert_array_equal(sparse.history_[var].values, dense.history_[var].values)
    np.testing.assert_allclose(sparse.history_["delta"].values, dense.history_["delta"].values,
                               rtol=1e-10, atol=1e-13)  # fmt: skip
    np.testing.assert_allclose(sparse.prior_table(obs), dense.prior_table(obs), rtol=1e-12)


def test_sparse_selector_round_trip(monkeypatch, tmp_path):
    monkeypatch.setattr(online, "DENSE_MAX_CELLS", 0)
    sel, obs = fit("bayes")
    path = tmp_path / "sel.nc"
    sel.save(path)
    back = bfs.OnlineFeatureSelector.load(path)
    assert isinstance(back.counts_, bfs.SparseCounts)
    assert back.counts_ == sel.counts_ and back.selected_ == sel.selected_
    np.testing.assert_array_equal(back.prior_table(obs), sel.prior_table(obs))
    # it goes on from the file as it would have in memory
    more = synthetic_policy(600, CARD, ["f0", "f1"], seed=99)
    assert back.partial_fit(*more).selected_ == sel.partial_fit(*more).selected_


def test_a_corrupt_sparse_counts_group_is_refused(monkeypatch, tmp_path):
    monkeypatch.setattr(online, "DENSE_MAX_CELLS", 0)
    sel, _ = fit("mean", n_tasks=2)
    groups = sel.to_groups()
    bad = groups["selector/counts"].copy()
    bad["rows"] = bad["rows"] * 2  # no longer the sum of the per-task counts
    groups["selector/counts"] = bad
    path = tmp_path / "bad.nc"
    io.save_groups(path, groups, format_name=checkpoint.FORMAT,
                   format_version=checkpoint.FORMAT_VERSION)  # fmt: skip
    with pytest.raises(ValueError, match="do not sum to the counts"):
        bfs.OnlineFeatureSelector.load(path)


def test_26_features_need_no_dense_tensor():
    # 4^26 · 4 cells could not be allocated: the selector keeps the observed contexts only
    card = {f"f{i}": 4 for i in range(26)}
    sel = bfs.OnlineFeatureSelector(rule="evidence")
    for t in range(2):
        obs, opt = synthetic_policy(300, card, ["f0"], seed=t)
        sel.partial_fit(obs, opt)
    assert isinstance(sel.counts_, bfs.SparseCounts)
    assert int(sel.history_["n_configurations"].isel(task=-1)) == 4 ** len(sel.selected_)
    assert float(sel.history_["storage_fraction"].isel(task=-1)) == pytest.approx(
        4.0 ** (len(sel.selected_) - 26)
    )
    assert sel.prior_table(obs).shape == (300, 4)
