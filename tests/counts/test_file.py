"""SparseCounts files (bayes_featsel.counts._file): checked files, read as user input.

A file is written behind the checksummed header and read with CF decoding off; truncated,
flipped and edited files are refused, naming the file, never loaded silently wrong; the
task labels are distinct and not NaN in a file and in memory.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import xarray as xr
from conftest import delete, rewrite, set_attr, set_values

from bayes_featsel import io
from bayes_featsel.counts import SparseCounts


def make_counts(task: bool = True) -> SparseCounts:
    codes = np.array([[0, 1], [2, 0], [1, 1], [0, 1]])
    rows = np.array([[1.0, 0.0], [2.0, 3.0], [0.0, 4.0], [5.0, 1.0]])
    values = {"f": ["p", "q", "r"], "g": [0, 1]}
    if not task:
        return SparseCounts(codes, rows, values, ["L", "R"], attrs={"n_policies": 2})
    return SparseCounts(
        codes, rows, values, ["L", "R"], tasks=np.array([0, 0, 1, 1]), task_labels=[10, 20],
        attrs={"n_policies": 2, "note": "probe"},
    )  # fmt: skip


@pytest.fixture
def saved(tmp_path):
    counts = make_counts()
    path = tmp_path / "c.nc"
    counts.to_netcdf(path)
    return counts, path


def assert_refused(path, match=None):
    with pytest.raises(io.InvalidFileError, match=match) as err:
        SparseCounts.load(path)
    assert str(path) in str(err.value)
    return err.value


# ------------------------------------------------------------------ round trips
@pytest.mark.parametrize("task", [True, False])
def test_round_trip(tmp_path, task):
    counts = make_counts(task)
    counts.to_netcdf(tmp_path / "c.nc")
    back = SparseCounts.load(tmp_path / "c.nc")
    assert back == counts and back.attrs == counts.attrs
    assert (tmp_path / "c.nc").read_bytes().startswith(io.header.MAGIC)


def test_round_trip_of_empty_and_featureless_counts(tmp_path):
    empty = SparseCounts(np.zeros((0, 1), np.int64), np.zeros((0, 2)), {"f": ["a"]}, ["L", "R"])
    empty.to_netcdf(tmp_path / "e.nc")
    assert SparseCounts.load(tmp_path / "e.nc") == empty
    total = make_counts(task=False).sum(["f", "g"])
    total.to_netcdf(tmp_path / "t.nc")
    assert SparseCounts.load(tmp_path / "t.nc") == total


def test_attrs_travel_as_json(tmp_path):
    counts = make_counts(task=False)
    counts.attrs = {"n_policies": np.int64(3), "weights": np.array([0.5, 1.0]),
                    "score": float("nan"), "nested": {"a": [1, "b"]}}  # fmt: skip
    counts.to_netcdf(tmp_path / "c.nc")
    back = SparseCounts.load(tmp_path / "c.nc")
    assert back.attrs == {"n_policies": 3, "weights": [0.5, 1.0], "score": "nan",
                          "nested": {"a": [1, "b"]}}  # fmt: skip
    counts.attrs = {"bad": object()}
    with pytest.raises(TypeError, match="counts.attrs cannot be saved as JSON"):
        counts.to_netcdf(tmp_path / "d.nc")


def test_a_file_without_the_header_is_refused_and_says_how_to_read_it(saved, tmp_path):
    counts, _ = saved
    old = tmp_path / "old.nc"
    io.save_dataset(counts.to_dataset(), old)  # how counts were saved before the header
    err = assert_refused(old, match="no bayes_featsel header")
    assert "SparseCounts.from_dataset" in str(err)
    with xr.open_dataset(old, engine=io.ENGINE) as ds:  # the way the message gives
        assert SparseCounts.from_dataset(ds.load()) == counts


# ------------------------------------------------------------------ corruption
def test_truncated_and_flipped_files_are_refused_at_once(saved):
    _, path = saved
    data = path.read_bytes()
    for cut in (0, 7, 100, 511, 512, 513, len(data) // 2, len(data) - 1):
        path.write_bytes(data[:cut])
        assert_refused(path)
    rng = np.random.default_rng(0)
    for offset in [0, 30, 100, 511, 512, *rng.integers(512, len(data), 40)]:
        flipped = bytearray(data)
        flipped[offset] ^= 1 << int(rng.integers(8))
        path.write_bytes(bytes(flipped))
        start = time.monotonic()
        assert_refused(path, match="checksum|header|truncated|not a bayes_featsel")
        assert time.monotonic() - start < 5  # the checksum, before h5netcdf parses a byte


EDITS = {
    "units since on rows": (set_attr("rows", "units", "hours since 2000-01-01"), "units"),
    "calendar": (set_attr("rows", "calendar", "noleap"), "calendar"),
    "scale_factor": (set_attr("rows", "scale_factor", 1e6), "scale_factor"),
    "add_offset": (set_attr("rows", "add_offset", 1.0), "add_offset"),
    "_FillValue": (set_attr("codes", "_FillValue", np.int64(0)), "_FillValue"),
    "task_index deleted": (delete("task_index"), "task_index"),
    "task deleted": (delete("task"), "task"),
    "task_dim 0": (set_attr("/", "task_dim", np.int64(0)), "not allowed"),
    "task_dim missing": (lambda f: f.attrs.__delitem__("task_dim"), "task_dim"),
    "task labels repeated": (set_values("task", lambda d: np.full_like(d, d[0])), "'task'"),
    "rows NaN": (set_values("rows", lambda d: d * np.nan), "NaN"),
    "rows negative": (set_values("rows", lambda d: -d), "negative"),
    "code out of range": (set_values("codes", lambda d: d + 5), "codes of feature"),
    "entries repeated": (set_values("codes", lambda d: np.repeat(d[:1], len(d), 0)), "repeat"),
    "task index out of range": (set_values("task_index", lambda d: d + 3), "task_labels"),
    "labels repeated": (set_values("values_0", lambda d: np.repeat(d[:1], len(d))), "repeat"),
    "provenance nested": (set_attr("/", "provenance", "[" * 5000 + "]" * 5000), "nests"),
    "provenance a list": (set_attr("/", "provenance", "[1, 2]"), "JSON object"),
    "unknown attribute": (set_attr("/", "note", "x"), "not allowed"),
    "extra group": (lambda f: f.create_group("more"), "not allowed"),
    "format_version 2": (set_attr("/", "format_version", np.int64(2)), "format_version"),
}


@pytest.mark.parametrize("name", list(EDITS))
def test_edited_files_are_refused_naming_the_file(saved, name):
    _, path = saved
    edit, match = EDITS[name]
    rewrite(path, edit, "signed")  # a forged edit: the validation refuses it
    err = assert_refused(path)
    assert match in str(err), str(err)


@pytest.mark.parametrize("name", ["units since on rows", "task_index deleted", "rows NaN"])
def test_an_edit_without_a_new_header_fails_the_checksum(saved, name):
    _, path = saved
    rewrite(path, EDITS[name][0], "raw")
    assert_refused(path, match="checksum mismatch|truncated|extended")


def forge(path, change):
    """Rewrite the root group of the file ``path`` as ``change`` returns it, re-signed."""
    ds = io.load_checked(path, {"bayes_featsel.SparseCounts": 1}).groups["/"]
    io.save_groups(path, {"/": change(ds)}, format_name="bayes_featsel.SparseCounts",
                   format_version=1)  # fmt: skip


@pytest.mark.parametrize(
    ("labels", "match"),
    [([np.nan, 1.0], "finite"), ([10, 10], "repeat"), ([1.0, np.inf], "finite")],
)
def test_nan_or_repeated_task_labels_in_a_file_are_refused(saved, labels, match):
    _, path = saved
    forge(path, lambda ds: ds.assign_coords(task=labels))
    err = assert_refused(path, match="task")
    assert match in str(err), str(err)


def test_a_forged_file_of_other_valid_counts_loads_as_what_it_says(saved):
    """What the validation cannot tell from a saved file: consistent counts (the checksum
    catches the same edit unsigned)."""
    counts, path = saved
    forge(path, lambda ds: ds.assign(rows=ds["rows"] + 1))
    assert SparseCounts.load(path).rows.sum() == counts.rows.sum() + counts.rows.size


# ------------------------------------------------------------------ in memory
@pytest.mark.parametrize(
    ("labels", "match"), [([1, 1], "repeated labels"), ([float("nan"), 1.0], "NaN")]
)
def test_the_constructor_refuses_repeated_or_nan_task_labels(labels, match):
    with pytest.raises(ValueError, match=match) as err:
        SparseCounts(np.array([[0], [0]]), np.ones((2, 2)), {"f": ["a"]}, ["L", "R"],
                     tasks=np.array([0, 1]), task_labels=labels)  # fmt: skip
    assert "task_labels" in str(err.value)


def test_from_dataset_refuses_a_task_coord_without_task_index():
    ds = make_counts().to_dataset()
    with pytest.raises(ValueError, match="task_index"):
        SparseCounts.from_dataset(ds.drop_vars("task_index"))
    with pytest.raises(ValueError, match="sparse_counts"):
        SparseCounts.from_dataset(xr.Dataset())
    back = SparseCounts.from_dataset(ds)
    assert back == make_counts() and back.attrs == {"n_policies": 2, "note": "probe"}
