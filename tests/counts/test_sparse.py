"""SparseCounts against dense xarray counts: every operation gives the same numbers."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import xarray as xr
from conftest import dense_counts  # noqa: E402
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from bayes_featsel.counts import SparseCounts


@settings(max_examples=60, deadline=None)
@given(dense_counts())
def test_round_trip_and_labels(dense):
    sparse = SparseCounts.from_dataarray(dense)
    assert sparse.dims == dense.dims and sparse.sizes == dict(dense.sizes)
    assert sparse.n_observed == int((dense.sum("action") > 0).sum())
    xr.testing.assert_identical(sparse.to_dataarray(), dense)
    assert pickle.loads(pickle.dumps(sparse)) == sparse


@settings(max_examples=60, deadline=None)
@given(dense_counts(), st.data())
def test_named_sums_match_dense(dense, data):
    sparse = SparseCounts.from_dataarray(dense)
    summable = [d for d in dense.dims if d != "action"]
    dims = data.draw(st.lists(st.sampled_from(summable), unique=True))
    xr.testing.assert_equal(sparse.sum(dims).to_dataarray(), dense.sum(dims))


@settings(max_examples=60, deadline=None)
@given(dense_counts(), st.data())
def test_sel_and_transpose_match_dense(dense, data):
    sparse = SparseCounts.from_dataarray(dense)
    dim = data.draw(st.sampled_from([d for d in dense.dims if d != "action"]))
    labels = dense[dim].values.tolist()
    scalar = data.draw(st.sampled_from(labels))
    picked = dense.sel({dim: scalar}, drop=True)  # a scalar label drops the dim
    xr.testing.assert_equal(sparse.sel(**{dim: scalar}).to_dataarray(), picked)
    subset = data.draw(st.lists(st.sampled_from(labels), min_size=1, unique=True))
    xr.testing.assert_equal(sparse.sel(**{dim: subset}).to_dataarray(), dense.sel({dim: subset}))
    features = [d for d in dense.dims if d not in ("task", "action")]
    order = data.draw(st.permutations(features))
    lead = ["task"] if "task" in dense.dims else []
    xr.testing.assert_equal(
        sparse.transpose(*order).to_dataarray(), dense.transpose(*lead, *order, "action")
    )


@settings(max_examples=40, deadline=None)
@given(dense_counts(with_task=False), st.data())
def test_addition_matches_dense(dense, data):
    other = dense.copy(data=data.draw(arrays(np.float64, dense.shape, elements=st.integers(0, 3)
                                             .map(float))))  # fmt: skip
    total = SparseCounts.from_dataarray(dense) + SparseCounts.from_dataarray(other)
    xr.testing.assert_equal(total.to_dataarray(), dense + other)


def test_addition_unites_tasks():
    a = xr.DataArray(np.ones((1, 2, 2)), dims=("task", "x", "action"),
                     coords={"task": [1], "x": ["p", "q"], "action": ["L", "R"]})  # fmt: skip
    b = a.assign_coords(task=[2]) * 3
    both = SparseCounts.from_dataarray(a) + SparseCounts.from_dataarray(b)
    xr.testing.assert_equal(both.to_dataarray(), xr.concat([a, b], dim="task"))
    with pytest.raises(ValueError, match="same features"):
        _ = SparseCounts.from_dataarray(a) + SparseCounts.from_dataarray(a.rename(x="y"))




def test_netcdf_round_trip(tmp_path):
    dense = xr.DataArray(
        np.arange(24.0).reshape(2, 3, 2, 2) % 5, dims=("task", "x", "y", "action"),
        coords={"task": [10, 20], "x": ["a", "b", "c"], "y": [0, 1], "action": ["L", "R"]},
        attrs={"n_policies": 2},
    )  # fmt: skip
    sparse = SparseCounts.from_dataarray(dense)
    sparse.to_netcdf(tmp_path / "c.nc")
    back = SparseCounts.load(tmp_path / "c.nc")
    assert back == sparse and back.attrs["n_policies"] == 2
    xr.testing.assert_identical(back.to_dataarray(), dense)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"codes": np.array([[3]])}, ValueError, "codes of feature 'x' must be in"),
        ({"codes": np.array([[-1]])}, ValueError, "codes of feature 'x'"),
        ({"codes": np.array([[0.5]])}, TypeError, "codes must be integers"),
        ({"rows": np.array([[np.nan, 1.0]])}, ValueError, "NaN or infinite"),
        ({"rows": np.array([[-1.0, 1.0]])}, ValueError, "negative"),
        ({"rows": np.ones((1, 3))}, ValueError, "rows must be"),
        ({"actions": []}, ValueError, "at least one action"),
        ({"values": {"x": []}}, ValueError, "empty"),
    ],
    ids=["code-high", "code-negative", "code-float", "nan", "negative", "shape", "no-action",
         "no-value"],  # fmt: skip
)
def test_bad_input(kwargs, error, match):
    args = {"codes": np.array([[0]]), "rows": np.ones((1, 2)), "values": {"x": ["p", "q", "r"]},
            "actions": ["L", "R"]} | kwargs  # fmt: skip
    with pytest.raises(error, match=match):
        SparseCounts(**args)


def test_unknown_dims_and_labels_are_errors():
    sparse = SparseCounts(np.array([[0, 1]]), np.ones((1, 2)), {"x": [0, 1], "y": ["u", "v"]},
                          ["L", "R"])  # fmt: skip
    with pytest.raises(ValueError, match="unknown dim"):
        sparse.sum("z")
    with pytest.raises(ValueError, match="summing out 'action'"):
        sparse.sum("action")
    with pytest.raises(KeyError, match="not in"):
        sparse.sel(y="w")
    with pytest.raises(ValueError, match="every feature once"):
        sparse.transpose("x")
    with pytest.raises(ValueError, match="no 'task' dim"):
        sparse.task_index()


# --------------------------------------------------------------- the public API on sparse counts
import bayes_featsel as bfs  # noqa: E402
from bayes_featsel.datasets import synthetic_policy  # noqa: E402

METHODS = [
    {"method": "plugin"},
    {"method": "posterior"},
    {"method": "posterior", "prior": 0.1},
    {"method": "evidence"},
    {"method": "evidence", "prior": 2.0},
]


@settings(max_examples=40, deadline=None)
@given(dense_counts())
def test_importance_and_entropy_equal_dense(dense):
    dense = dense.copy()
    dense.values.reshape(-1)[0] += 1.0  # some mass
    sparse = SparseCounts.from_dataarray(dense)
    for kw in METHODS:
        ours = bfs.feature_importance(sparse, **kw)
        theirs = bfs.feature_importance(dense, **kw)
        xr.testing.assert_allclose(ours, theirs, rtol=1e-10, atol=1e-12)
        assert ours.attrs["H_full"] == pytest.approx(theirs.attrs["H_full"], rel=1e-12)
        assert {k: v for k, v in ours.attrs.items() if k != "H_full"} == {
            k: v for k, v in theirs.attrs.items() if k != "H_full"
        }
        assert bfs.select_features(sparse, **kw) == bfs.select_features(dense, **kw)
    for method in ("plugin", "posterior"):
        xr.testing.assert_allclose(
            bfs.conditional_entropy(sparse, method=method),
            bfs.conditional_entropy(dense, method=method), rtol=1e-10, atol=1e-12,
        )  # fmt: skip
    xr.testing.assert_allclose(
        bfs.posterior_entropy(sparse), bfs.posterior_entropy(dense), rtol=1e-10, atol=1e-14
    )
    features = [d for d in dense.dims if d not in ("task", "action")]
    xr.testing.assert_equal(bfs.keep(sparse, features[:1]).to_dataarray(),
                            bfs.keep(dense, features[:1]))  # fmt: skip


def test_posterior_draws_equal_dense_for_the_same_seed():
    obs, opt = synthetic_policy(300, {"x": 3, "y": 2, "z": 4}, ["x", "z"], seed=1)
    dense = bfs.count_actions(obs, opt)
    sparse = bfs.count_actions(obs, opt, sparse=True)
    a = bfs.feature_importance(dense, method="posterior", draws=50, seed=3)
    b = bfs.feature_importance(sparse, method="posterior", draws=50, seed=3)
    xr.testing.assert_allclose(a, b, rtol=1e-10)


def test_count_actions_sparse_equals_dense_and_adds_tasks():
    obs, opt = synthetic_policy(400, {"x": 3, "y": 2, "z": 4}, ["x", "z"], seed=2)
    dense = bfs.count_actions(obs, opt)
    sparse = bfs.count_actions(obs, opt, sparse=True)
    assert isinstance(sparse, SparseCounts) and sparse.attrs["n_policies"] == 1
    xr.testing.assert_identical(sparse.to_dataarray(), dense)
    # per-task counts, and a second policy added into them (Eq. 2 over tasks)
    obs2, opt2 = synthetic_policy(300, {"x": 3, "y": 2, "z": 4}, ["y"], seed=3)
    per_task = bfs.count_actions(obs, opt, task=1, sparse=True)
    per_task = bfs.count_actions(obs2, opt2, counts=per_task, task=2)
    expected = bfs.count_actions(obs2, opt2, counts=bfs.count_actions(obs, opt, task=1), task=2)
    xr.testing.assert_identical(per_task.to_dataarray(), expected.drop_attrs()
                                .assign_attrs(per_task.attrs))  # fmt: skip
    assert per_task.attrs["n_policies"] == expected.attrs["n_policies"] == 2
    with pytest.raises(ValueError, match="counts has a 'task' dim: pass task="):
        bfs.count_actions(obs2, opt2, counts=per_task)


def test_sparse_counts_far_past_any_dense_array():
    """26 features of 4 values: 4^26 * 6 cells (about 2.7e16) would be 200 PB dense."""
    rng = np.random.default_rng(0)
    names = [f"c{j}" for j in range(26)]
    codes = rng.integers(0, 4, size=(2000, 26))
    relevant = codes[:, 0] + 2 * codes[:, 1]
    opt = np.zeros((2000, 6), dtype=bool)
    opt[np.arange(2000), relevant % 6] = True
    obs = xr.DataArray(codes, dims=("state", "feature"), coords={"feature": names},
                       attrs={"values": {f: list(range(4)) for f in names}})  # fmt: skip
    with pytest.raises(bfs.MemoryBudgetError, match="dense counts"):
        bfs.count_actions(obs, opt)
    sparse = bfs.count_actions(obs, opt, sparse=True)
    assert sparse.n_contexts == 4**26 and sparse.rows.sum() == 2000
    imp = bfs.feature_importance(sparse)
    top = imp["delta"].to_series().sort_values(ascending=False).index[:2].tolist()
    assert sorted(top) == ["c0", "c1"]
    assert np.isfinite(bfs.feature_importance(sparse, method="posterior")["delta_sd"]).all()
    with pytest.raises(ValueError, match="joint model puts"):
        bfs.feature_importance(sparse, method="posterior", model="joint")
    with pytest.raises(bfs.MemoryBudgetError):
        sparse.to_dataarray()


@pytest.mark.parametrize("prior", [0.0, 0.5, [1.0, 2.0, 0.0, 1.0]])
def test_prior_table_equals_dense(prior):
    obs, opt = synthetic_policy(300, {"x": 3, "y": 2, "z": 4}, ["x", "z"], seed=5)
    train, test = obs.isel(state=slice(0, 150)), obs.isel(state=slice(150, None))
    dense = bfs.count_actions(train, opt.isel(state=slice(0, 150)), task="t1")
    sparse = bfs.count_actions(train, opt.isel(state=slice(0, 150)), task="t1", sparse=True)
    # the test states include contexts the training states never saw
    ours = bfs.prior_table(sparse, test, prior=prior)
    np.testing.assert_allclose(ours, bfs.prior_table(dense, test, prior=prior), rtol=1e-15)
    np.testing.assert_allclose(ours.sum(axis=1), 1.0, rtol=1e-12)
    kept = bfs.keep(sparse, ["z", "x"])
    np.testing.assert_allclose(
        bfs.prior_table(kept, test, prior=prior),
        bfs.prior_table(bfs.keep(dense, ["z", "x"]), test, prior=prior), rtol=1e-15,
    )  # fmt: skip


def test_lookup_across_two_key_words():
    rng = np.random.default_rng(1)
    cards = [4] * 30 + [1000]  # 60 + 10 bits: two words
    codes = np.column_stack([rng.integers(0, k, 400) for k in cards])
    rows = rng.integers(1, 5, size=(400, 3)).astype(float)
    sparse = SparseCounts(codes, rows, {f"f{j}": list(range(k)) for j, k in enumerate(cards)},
                          ["a", "b", "c"])  # fmt: skip
    unseen = codes[:50].copy()
    unseen[:, -1] = (unseen[:, -1] + 1) % 1000  # differs in the second word only
    looked = sparse.lookup(np.vstack([codes[:50], unseen]))
    expected = {}
    for c, r in zip(map(tuple, codes.tolist()), rows, strict=True):  # a plain loop
        expected[c] = expected.get(c, 0) + r
    for c, got in zip(map(tuple, np.vstack([codes[:50], unseen]).tolist()), looked, strict=True):
        np.testing.assert_array_equal(got, expected.get(c, np.zeros(3)))


@pytest.mark.parametrize("prior", [0.0, 0.5, [1.0, 0.0, 0.0, 2.0]])
def test_action_prior_of_sparse_counts_is_the_dense_theta(prior):
    from bayes_featsel.datasets import synthetic_counts

    counts = synthetic_counts(200, {"x": 3, "y": 5, "z": 2}, ["x"], seed=3)
    counts[{"z": 1}] = 0.0  # contexts with z = 1 are never observed
    sparse = bfs.SparseCounts.from_dataarray(counts)
    dense = bfs.action_prior(counts, prior=prior)
    theta = bfs.action_prior(sparse, prior=prior)
    assert isinstance(theta, bfs.SparseCounts) and theta.dims == sparse.dims
    observed = (counts.sum("action") > 0).values
    np.testing.assert_allclose(
        theta.to_dataarray().transpose(*dense.dims).values[observed],
        dense.values[observed], rtol=1e-15,
    )
    # the θ of every unobserved context (z = "never" here) is the normalised prior
    np.testing.assert_allclose(theta.attrs["unobserved"], dense.isel(z=1).values[0, 0])
    np.testing.assert_allclose(theta.rows.sum(axis=1), 1.0)


# ------------------------------------------------------------------ the one context table




