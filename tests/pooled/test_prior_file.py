"""PooledPrior files (bayes_featsel.pooled.prior_file): checked files, read as user input.

Each class of corruption that once loaded silently (κ ≤ 0 or not finite or a string; m or
θ off the simplex; θ rows permuted; labels reversed in a group; a reordered chain; an
unknown fit; CF attributes) is refused, naming the file; a missing group names the file and
the group; deeply nested JSON is a clean error.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from conftest import delete, rewrite, set_attr, set_values

import bayes_featsel as bfs
from bayes_featsel import io
from bayes_featsel.datasets import synthetic_counts

CHAIN = [[], ["f0"], ["f0", "f1"], ["f0", "f1", "f2"]]
P, L1, L2, L3 = "pooled", "pooled/level_1", "pooled/level_2", "pooled/level_3"


@pytest.fixture(scope="module")
def prior():
    counts = synthetic_counts(3000, {"f0": 3, "f1": 2, "f2": 4}, ["f0", "f1"], seed=1)
    return bfs.pooled_prior(counts, chain=CHAIN, fit="empirical_bayes")


@pytest.fixture
def path(prior, tmp_path):
    out = tmp_path / "pooled.nc"
    prior.to_netcdf(out)
    return out


def every_state(prior):
    fine = prior.counts(-1)
    grid = np.meshgrid(*[np.arange(k) for k in fine.cardinalities], indexing="ij")
    return xr.DataArray(
        np.stack([g.ravel() for g in grid], axis=1), dims=("state", "feature"),
        coords={"feature": fine.features},
        attrs={"values": {f: fine.coords[f] for f in fine.features}},
    )  # fmt: skip


def assert_refused(path, match=None):
    with pytest.raises(io.InvalidFileError, match=match) as err:
        bfs.PooledPrior.load(path)
    assert str(path) in str(err.value)
    assert not isinstance(err.value.__cause__, RecursionError | KeyError)
    return err.value


def set_json(where, name, fn):
    def edit(f):
        f[where].attrs[name] = json.dumps(fn(json.loads(f[where].attrs[name])))

    return edit


def replace_with_strings(where):
    def edit(f):
        import h5py

        old = f[where]
        scales = [old.dims[i][0] for i in range(old.ndim)]
        data = np.array([str(x) for x in old[()]], dtype=object)
        del f[where]
        new = f.create_dataset(where, data=data, dtype=h5py.string_dtype())
        for i, scale in enumerate(scales):
            new.dims[i].attach_scale(scale)

    return edit


def first(value):
    def fn(d):
        d = d.copy()
        d.flat[0] = value
        return d

    return fn


# ------------------------------------------------------------------ round trips
def test_the_file_is_checked_and_round_trips(prior, path):
    assert path.read_bytes().startswith(io.header.MAGIC)
    back = bfs.PooledPrior.load(path)
    obs = every_state(prior)
    np.testing.assert_array_equal(back.table(obs), prior.table(obs))
    assert back.chain == prior.chain and back.fit == prior.fit and back.attrs == prior.attrs
    assert all(back.counts(ell) == prior.counts(ell) for ell in (1, 2, 3))


def test_groups_in_memory_are_checked_as_a_file_is(prior):
    groups = prior.to_groups()
    back = bfs.PooledPrior.from_groups(groups)
    np.testing.assert_array_equal(back.kappa.values, prior.kappa.values)
    bad = dict(groups)
    bad[P] = groups[P].assign(kappa=-groups[P]["kappa"])
    with pytest.raises(ValueError, match="κ must be finite and > 0"):
        bfs.PooledPrior.from_groups(bad)
    with pytest.raises(ValueError, match="no group '/other' holds a PooledPrior"):
        bfs.PooledPrior.from_groups(groups, group="other")


def test_non_finite_provenance_is_saved_as_strings(prior, tmp_path):
    groups = prior.to_groups()
    copy = bfs.PooledPrior.from_groups(groups)
    copy.attrs["score"] = float("nan")
    copy.to_netcdf(tmp_path / "p.nc")
    assert bfs.PooledPrior.load(tmp_path / "p.nc").attrs["score"] == "nan"


# ------------------------------------------------------------------ corruption
#: name -> (edit, what the message says): each one loaded silently before the header.
EDITS = {
    "kappa -1": (set_values(f"{P}/kappa", first(-1.0)), "κ must be finite and > 0"),
    "kappa 0": (set_values(f"{P}/kappa", first(0.0)), "κ must be finite and > 0"),
    "kappa NaN": (set_values(f"{P}/kappa", first(np.nan)), "κ must be finite and > 0"),
    "kappa inf": (set_values(f"{P}/kappa", first(np.inf)), "κ must be finite and > 0"),
    "kappa a string": (replace_with_strings(f"{P}/kappa"), "expected kind(s) 'f'"),
    "kappa changed": (set_values(f"{P}/kappa", lambda d: d * 1.01), "posterior mean"),
    "m NaN": (set_values(f"{P}/m", first(np.nan)), "'m' must be finite"),
    "m negative": (set_values(f"{P}/m", lambda d: d - d.max()), "'m' must be >= 0"),
    "m doubled": (set_values(f"{P}/m", lambda d: 2 * d), "'m' must sum to 1"),
    "m permuted": (set_values(f"{P}/m", lambda d: d[::-1]), "posterior mean"),
    "theta doubled": (set_values(f"{L2}/theta/rows", lambda d: 2 * d), "must sum to 1"),
    "theta zeroed": (set_values(f"{L3}/theta/rows", lambda d: 0 * d), "must sum to 1"),
    "theta rows permuted": (
        set_values(f"{L3}/theta/rows", lambda d: np.roll(d, 1, axis=0)), "posterior mean"
    ),
    "theta row reversed": (
        set_values(f"{L1}/theta/rows", lambda d: d[:, ::-1]), "posterior mean"
    ),
    "counts changed": (set_values(f"{L3}/counts/rows", first(99.0)), "summed onto"),
    "counts moved": (
        set_values(f"{L3}/counts/codes", lambda d: np.roll(d, 1, axis=0)), "summed onto"
    ),
    "labels reversed in one group": (
        set_values(f"{L2}/counts/values_1", lambda d: d[::-1]), "not the finest level's"
    ),
    "theta labels reversed": (
        set_values(f"{L3}/theta/values_2", lambda d: d[::-1]), "contexts and labels"
    ),
    "actions reversed": (set_values(f"{P}/action", lambda d: d[::-1]), "actions"),
    "chain reordered": (set_json(P, "chain", lambda c: [c[0], c[2], c[1], c[3]]), "nested"),
    "chain level reordered": (
        set_json(P, "chain", lambda c: [*c[:2], c[2][::-1], c[3]]), "features"
    ),
    "chain shortened": (set_json(P, "chain", lambda c: c[:3]), "not allowed"),
    "chain renamed": (
        set_json(P, "chain", lambda c: [[x.upper() for x in lv] for lv in c]), "features"
    ),
    "chain nested deep": (set_attr(P, "chain", "[" * 5000 + "]" * 5000), "nests"),
    "provenance nested deep": (
        set_attr(P, "provenance", '{"a": ' * 3000 + "1" + "}" * 3000), "nests"
    ),
    "fit bogus": (set_attr(P, "fit", "bogus"), "must be one of"),
    "format_version 1": (set_attr(P, "format_version", np.int64(1)), "format_version 1"),
    "scale_factor": (set_attr(f"{P}/kappa", "scale_factor", 10.0), "scale_factor"),
    "add_offset": (set_attr(f"{L3}/theta/rows", "add_offset", 1.0), "add_offset"),
    "_FillValue": (set_attr(f"{P}/m", "_FillValue", 0.0), "_FillValue"),
    "time units": (set_attr(f"{L1}/counts/rows", "units", "hours since 2000-01-01"), "units"),
    "unknown attribute": (set_attr(f"{L2}/theta", "note", "x"), "not allowed"),
    "root attribute": (set_attr("/", "note", "x"), "root group"),
    "extra group": (lambda f: f.create_group(f"{P}/level_9"), "not allowed"),
    "extra variable": (
        lambda f: f[f"{L1}/counts"].create_dataset("x", data=np.zeros(3)), "not allowed"
    ),
    "missing m": (delete(f"{P}/m"), "'m'"),
}


@pytest.mark.parametrize("name", list(EDITS))
def test_edited_files_are_refused_naming_the_file(path, name):
    edit, match = EDITS[name]
    rewrite(path, edit, "signed")  # a forged edit: the validation refuses it
    err = assert_refused(path)
    assert match in str(err), str(err)


@pytest.mark.parametrize(
    ("group", "named"),
    [(f"{L2}/theta", f"/{L2}/theta"), (L3, f"/{L3}/counts"), (P, "/pooled")],
)
def test_a_missing_group_names_the_file_and_the_group(path, group, named):
    rewrite(path, delete(group), "signed")
    err = assert_refused(path)
    assert named in str(err) and "KeyError" not in str(err)


@pytest.mark.parametrize("name", ["kappa -1", "theta doubled", "scale_factor"])
def test_an_edit_without_a_new_header_fails_the_checksum(path, name):
    rewrite(path, EDITS[name][0], "raw")
    assert_refused(path, match="checksum mismatch|truncated|extended")


def test_truncated_flipped_and_headerless_files_are_refused(path):
    data = path.read_bytes()
    rng = np.random.default_rng(1)
    for cut in (0, 9, 511, 512, len(data) // 3, len(data) - 1):
        path.write_bytes(data[:cut])
        assert_refused(path)
    for offset in [0, 200, 511, 512, *rng.integers(512, len(data), 30)]:
        flipped = bytearray(data)
        flipped[offset] ^= 1 << int(rng.integers(8))
        path.write_bytes(bytes(flipped))
        assert_refused(path)
    path.write_bytes(data[io.header.HEADER_SIZE :])  # a format_version 1 file had no header
    err = assert_refused(path, match="no bayes_featsel header")
    assert "pooled_prior" in str(err)


def test_what_cannot_be_checked_loads_as_the_file_says(prior, path):
    """A consistent relabelling of every group is a valid prior over other labels (only the
    checksum tells it from the saved one); so is a point κ's θ named as a pymc fit."""

    def reverse_f0(f):
        for group in (L1, L2, L3):
            for part in ("counts", "theta"):
                name = f"{group}/{part}/values_0"
                f[name][...] = f[name][()][::-1]

    data = path.read_bytes()
    rewrite(path, reverse_f0, "signed")
    back = bfs.PooledPrior.load(path)
    assert back.counts(1).coords["f0"] == prior.counts(1).coords["f0"][::-1]
    path.write_bytes(data)
    rewrite(path, reverse_f0, "raw")
    assert_refused(path, match="checksum mismatch")
    path.write_bytes(data)
    rewrite(path, set_attr(P, "fit", "nuts"), "signed")
    assert bfs.PooledPrior.load(path).fit == "nuts"


# ------------------------------------------------------------------ the pymc fits' θ
def two_level(fit, kappa_draws):
    """A one-level chain whose θ averages the posterior means over draws of κ."""
    counts = synthetic_counts(500, {"f0": 3, "f1": 2}, ["f0"], seed=2)
    point = bfs.pooled_prior(counts, chain=[[], ["f0", "f1"]], fit="empirical_bayes")
    groups = point.to_groups()
    n = point.counts(1).rows
    m = point.m.values
    k = np.asarray(kappa_draws)[None, :]
    totals = n.sum(axis=1)[:, None]
    w_data, w_prior = np.mean(1 / (totals + k), axis=1), np.mean(k / (totals + k), axis=1)
    theta = n * w_data[:, None] + m[None, :] * w_prior[:, None]
    groups["pooled/level_1/theta"] = groups["pooled/level_1/theta"].assign(
        rows=(("entry", "action"), theta / theta.sum(axis=1, keepdims=True))
    )
    groups["pooled"] = groups["pooled"].assign(kappa=("level", [float(np.mean(kappa_draws))]))
    groups["pooled"].attrs["fit"] = fit
    return groups, theta


def test_a_pymc_fit_theta_lies_between_its_parent_and_its_counts():
    groups, theta = two_level("advi", [0.5, 4.0, 30.0])
    back = bfs.PooledPrior.from_groups(groups)
    seen = back.counts(1)
    obs = xr.DataArray(
        seen.codes(), dims=("state", "feature"), coords={"feature": seen.features},
        attrs={"values": {f: seen.coords[f] for f in seen.features}},
    )  # fmt: skip
    np.testing.assert_allclose(back.table(obs), theta / theta.sum(1, keepdims=True))
    with pytest.raises(ValueError, match="posterior mean"):  # not the point κ's θ
        bfs.PooledPrior.from_groups(two_level("empirical_bayes", [0.5, 4.0, 30.0])[0])
    off = dict(groups)
    rows = off["pooled/level_1/theta"]["rows"].values.copy()
    rows[0] = rows[0][::-1]  # on the simplex, off the segment
    off["pooled/level_1/theta"] = off["pooled/level_1/theta"].assign(
        rows=(("entry", "action"), rows)
    )
    with pytest.raises(ValueError, match="posterior mean"):
        bfs.PooledPrior.from_groups(off)
