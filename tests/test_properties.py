"""Property tests: figures do not depend on dim order or label order; slices commute."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes, arrays

import bayes_featsel as bfs

METHODS = [
    {"method": "plugin"},
    {"method": "posterior"},
    {"method": "posterior", "model": "joint"},
    {"method": "evidence"},
]


@st.composite
def count_tensors(draw) -> xr.DataArray:
    """α over 1–3 feature dims of 1–3 values each and 2–4 actions, drawn cell by cell.

    The array itself is drawn (not a seed for a generator), so a failure shrinks to a small
    tensor of small counts: fewer dims, shorter sides, zeros.
    """
    features = draw(array_shapes(min_dims=1, max_dims=3, min_side=1, max_side=3))
    n_actions = draw(st.integers(2, 4))
    # about half the cells empty (the empty-context paths), the rest small whole counts
    cell = st.one_of(st.just(0.0), st.integers(1, 20).map(float))
    values = draw(arrays(np.float64, (*features, n_actions), elements=cell))
    values.flat[0] += 1  # some mass
    dims = [f"f{i}" for i in range(len(features))] + ["action"]
    coords = {d: [f"{d}_{k}" for k in range(n)] for d, n in zip(dims, values.shape, strict=True)}
    return xr.DataArray(values, dims=dims, coords=coords)


def feature_dims(counts: xr.DataArray) -> list[str]:
    return [d for d in counts.dims if d != "action"]


def figures(counts: xr.DataArray) -> dict:
    out = {}
    for kw in METHODS:
        imp = bfs.feature_importance(counts, **kw)
        key = "/".join(kw.values())
        out[key] = imp["delta"].sortby("feature")
        if "delta_sd" in imp:
            out[key + "/sd"] = imp["delta_sd"].sortby("feature")
        out[key + "/H"] = imp.attrs["H_full"]
    out["H_post_var"] = float(bfs.posterior_entropy(counts)["var"])
    out["H_joint_var"] = float(bfs.posterior_entropy(counts, model="joint")["var"])
    return out


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_allclose(np.asarray(a[k]), np.asarray(b[k]), rtol=1e-10, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(count_tensors(), st.data())
def test_permuting_feature_dims_changes_nothing(counts, data):
    features = feature_dims(counts)
    order = data.draw(st.permutations(features))
    action_at = data.draw(st.integers(0, len(features)))
    dims = list(order)
    dims.insert(action_at, "action")
    assert_same(figures(counts), figures(counts.transpose(*dims)))


@settings(max_examples=40, deadline=None)
@given(count_tensors(), st.data())
def test_permuting_value_labels_changes_nothing(counts, data):
    permuted = counts
    for d in counts.dims:
        perm = data.draw(st.permutations(range(counts.sizes[d])))
        permuted = permuted.isel({d: list(perm)})
    assert_same(figures(counts), figures(permuted))


@settings(max_examples=30, deadline=None)
@given(count_tensors(), st.data())
def test_sel_slice_commutes(counts, data):
    features = feature_dims(counts)
    f = data.draw(st.sampled_from(features))
    label = data.draw(st.sampled_from(counts[f].values.tolist()))
    sliced = counts.sel({f: label})
    # per-context figures: computing on the slice equals slicing the result
    xr.testing.assert_allclose(
        bfs.entropy_moments(sliced), bfs.entropy_moments(counts).sel({f: label})
    )
    xr.testing.assert_allclose(
        bfs.action_prior(sliced, prior=0.5), bfs.action_prior(counts, prior=0.5).sel({f: label})
    )
    others = [g for g in features if g != f]
    if others:
        g = others[0]
        xr.testing.assert_allclose(
            bfs.marginalise(sliced, g), bfs.marginalise(counts, g).sel({f: label})
        )


def _named_by_position(counts: xr.DataArray) -> xr.DataArray:
    """The same counts with feature dims named 0, 1, … (their labels kept as plain coords)."""
    dims = [j if d != "action" else d for j, d in enumerate(counts.dims)]
    out = xr.DataArray(counts.values, dims=dims, coords={"action": counts.action.values})
    plain = {
        j: xr.Variable((j,), counts.coords[d].values)
        for j, d in enumerate(counts.dims)
        if d != "action"
    }
    return out.assign_coords(xr.Coordinates(plain, indexes={}))


@settings(max_examples=30, deadline=None)
@given(count_tensors())
def test_features_named_by_position_change_nothing(counts):
    # DESIGN §2: positions serve as names; xarray cannot index an int-named dim, so its labels
    # travel as a plain coord, and every figure is the same as under string names
    by_position = _named_by_position(counts)
    a, b = figures(counts), figures(by_position)
    for key in a:  # the feature coord holds the names: compare the values in dim order
        a[key] = np.asarray(a[key])
        b[key] = np.asarray(b[key])
    assert_same(a, b)
    kept = bfs.keep(by_position, [0])
    np.testing.assert_array_equal(kept.values, bfs.keep(counts, ["f0"]).values)
    assert kept.coords[0].values.tolist() == counts.coords["f0"].values.tolist()


def _plain_twin(counts: xr.DataArray, score: str):
    """A scorer of ``score`` that scores every set from the counts (the reference)."""
    from bayes_featsel.selection.scores import SCORERS

    options = {"prior": None, "anchor": None, "scheme": None, "states": None, "base": 2}
    scorer = SCORERS[score](counts, **options)
    scorer.plain = True
    return scorer


@settings(max_examples=40, deadline=None)
@given(count_tensors(), st.sampled_from(["fnml", "qnml", "bds"]),
       st.sampled_from(["backward", "forward", "stepwise"]))  # fmt: skip
def test_the_incremental_search_equals_the_plain_one_step_by_step(counts, score, direction):
    """Each move of a search whose moves are scored from the merged or split contexts alone
    is, at the set it left, a best move by the set scores computed from the counts."""
    path = bfs.search_features(counts, direction=direction, score=score)
    plain = _plain_twin(counts, score)
    features = feature_dims(counts)
    rows = path["selected"].values
    sets = [[f for f, k in zip(features, row, strict=True) if k] for row in rows]
    for step in range(1, path.sizes["step"]):
        before, after = sets[step - 1], sets[step]
        if "move" in path:
            kind = path["move"].values[step]
        else:
            kind = "remove" if direction == "backward" else "add"
        if kind == "remove":
            gains = {f: -plain.delta_remove(before, f) for f in before}
        else:
            gains = {f: plain.delta_add(before, f) for f in features if f not in before}
        moved = path["moved"].values[step]
        delta = gains[moved] if kind == "add" else -gains[moved]
        assert path["delta"].values[step] == pytest.approx(delta, rel=1e-9, abs=1e-9)
        assert gains[moved] >= max(gains.values()) - 1e-9
        want = plain.set_score(after)[0]
        assert path["score"].values[step] == pytest.approx(want, rel=1e-11, abs=1e-9)
        if direction == "stepwise":  # a move is taken only when it helps
            assert gains[moved] > -1e-9
    if direction == "stepwise":  # the stop is a local optimum of the plain scores
        stop = sets[-1]
        for f in features:
            gain = -plain.delta_remove(stop, f) if f in stop else plain.delta_add(stop, f)
            assert gain <= 1e-9
