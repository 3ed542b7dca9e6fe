"""Property tests: figures do not depend on dim order or label order; slices commute."""

from __future__ import annotations

import numpy as np
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

import bayes_featsel as bfs

METHODS = [
    {"method": "plugin"},
    {"method": "posterior"},
    {"method": "posterior", "model": "joint"},
    {"method": "evidence"},
]


@st.composite
def count_tensors(draw):
    n_features = draw(st.integers(1, 3))
    shape = [draw(st.integers(1, 3)) for _ in range(n_features)]
    n_actions = draw(st.integers(2, 4))
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    values = rng.poisson(draw(st.sampled_from([0.5, 2.0, 8.0])), size=(*shape, n_actions))
    values.flat[0] += 1  # some mass
    dims = [f"f{i}" for i in range(n_features)] + ["action"]
    coords = {d: [f"{d}_{k}" for k in range(n)] for d, n in zip(dims, values.shape, strict=True)}
    return xr.DataArray(values.astype(float), dims=dims, coords=coords), seed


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
def test_permuting_feature_dims_changes_nothing(tensor, data):
    counts, _ = tensor
    features = [d for d in counts.dims if d != "action"]
    order = data.draw(st.permutations(features))
    action_at = data.draw(st.integers(0, len(features)))
    dims = list(order)
    dims.insert(action_at, "action")
    assert_same(figures(counts), figures(counts.transpose(*dims)))


@settings(max_examples=40, deadline=None)
@given(count_tensors(), st.data())
def test_permuting_value_labels_changes_nothing(tensor, data):
    counts, _ = tensor
    permuted = counts
    for d in counts.dims:
        perm = data.draw(st.permutations(range(counts.sizes[d])))
        permuted = permuted.isel({d: list(perm)})
    assert_same(figures(counts), figures(permuted))


@settings(max_examples=30, deadline=None)
@given(count_tensors(), st.data())
def test_sel_slice_commutes(tensor, data):
    counts, _ = tensor
    features = [d for d in counts.dims if d != "action"]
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
