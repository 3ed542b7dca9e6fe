"""Figure files (bayes_featsel.experiments.figure_file): checked files, read as user input.

``reproduce`` writes figN.nc, calibration.nc and sensitivity.nc behind the checksummed
header; load_figure reads them with CF decoding off against each one's layout (an
allow-list), and returns the Dataset that was saved.  Truncated, flipped and edited files,
old plain files, devices and FIFOs are refused, naming the file.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import xarray as xr
from conftest import delete, rewrite, set_attr, set_values

from bayes_featsel import io
from bayes_featsel.experiments import figure_file, load_figure, save_figure
from bayes_featsel.experiments.reproduce import reproduce


def make_fig2() -> xr.Dataset:
    """A Dataset of fig2's layout (the values of no real run)."""
    rng = np.random.default_rng(0)
    dims = ("prior", "run", "episode")
    shape = (3, 2, 4)
    ds = xr.Dataset(
        {"returns": (dims, rng.normal(size=shape), {"long_name": "return"}),
         "steps": (dims, rng.integers(1, 9, shape)),
         "collisions": (dims, rng.integers(0, 3, shape), {"long_name": "collisions"})},
        coords={"prior": ["uniform", "phi1", "phi2"], "run": np.arange(2),
                "episode": np.arange(1, 5)},
    )  # fmt: skip
    ds.attrs = {"figure": "fig2", "training_policies": 3, "seed": -1,
                "counted_policy": "optimal (value iteration)", "counted_states": "all",
                "task_options": "{}", "q_options": "{}",
                "reproduce": {"command": "reproduce fig2", "scale": "quick", "runs": 2}}
    return ds  # fmt: skip


@pytest.fixture
def saved(tmp_path):
    ds = make_fig2()
    path = tmp_path / "fig2.nc"
    save_figure(ds, path)
    return ds, path


def assert_refused(path, match=None, key=None):
    with pytest.raises(io.InvalidFileError, match=match) as err:
        load_figure(path, key)
    assert str(path) in str(err.value)
    return err.value


# ------------------------------------------------------------------ round trips
def test_round_trip(saved):
    ds, path = saved
    back = load_figure(path)
    assert back.identical(ds)
    assert back.attrs["reproduce"] == ds.attrs["reproduce"]
    assert path.read_bytes().startswith(io.header.MAGIC)
    assert load_figure(path, "fig2").identical(ds)
    with xr.open_dataset(path, engine=io.ENGINE) as plain:  # any netCDF reader reads it
        np.testing.assert_array_equal(plain["returns"].values, ds["returns"].values)


def test_a_real_figure_and_study_read_back_identical(tmp_path):
    from bayes_featsel.experiments.sensitivity import sensitivity

    small = {"shape": (9, 9), "n_types": 4, "n_components": 2}
    ds = reproduce("fig3", training_policies=2, out=tmp_path, workers=1, progress=False)["fig3"]
    assert load_figure(tmp_path / "fig3.nc", "fig3").identical(ds)
    study = sensitivity(configs={"small": (small, {})}, seeds=1, tasks=2, seed=0)
    save_figure(study, tmp_path / "sensitivity.nc", "sensitivity")
    assert load_figure(tmp_path / "sensitivity.nc").identical(study)


def test_every_figure_and_study_has_a_layout():
    from bayes_featsel.experiments.reproduce import FIGURES

    assert set(figure_file.layouts()) == {*FIGURES, "calibration", "sensitivity"}


def test_optional_variables_and_attributes_may_be_missing(tmp_path):
    ds = make_fig2()
    del ds.attrs["reproduce"]
    ds.attrs |= {"domain": "keydoor", "feature_set": "all"}
    save_figure(ds, tmp_path / "a.nc")
    assert load_figure(tmp_path / "a.nc").identical(ds)


# ------------------------------------------------------------------ what the writer refuses
@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda ds: ds.assign(extra=ds["returns"] * 2), "'extra'.* not allowed"),
        (lambda ds: ds.drop_vars("steps"), "'steps'.* missing"),
        (lambda ds: ds.assign_attrs(note="x"), "'note'.* not allowed"),
        (lambda ds: ds.assign(steps=ds["steps"].astype(np.int32)), "8-byte"),
        (lambda ds: ds.assign(returns=ds["returns"].transpose()), "dims"),
        (lambda ds: ds.assign_attrs(figure="fig3"), "not a figure file's key|'fig2'"),
        (lambda ds: ds.assign_attrs(reproduce={"nested": {"a": 1}}), "string, a number"),
        (lambda ds: ds.assign_coords(prior=["a", "a", "b"]), "labels repeat"),
    ],
)
def test_a_dataset_that_does_not_fit_its_layout_is_not_written(tmp_path, change, match):
    path = tmp_path / "fig2.nc"
    with pytest.raises((ValueError, TypeError), match=match):
        save_figure(change(make_fig2()), path, "fig2")
    assert not path.exists()
    with pytest.raises(ValueError, match="not a figure file's key"):
        save_figure(make_fig2(), path, "fig9")


# ------------------------------------------------------------------ what the reader refuses
def test_an_old_plain_figure_file_is_refused_and_says_how_to_read_it(tmp_path):
    old = tmp_path / "fig2.nc"
    io.save_dataset(make_fig2(), old)  # how reproduce wrote its figures before the header
    err = assert_refused(old, match="no bayes_featsel header")
    assert "bayes_featsel.io.load_dataset" in str(err) and "save_figure" in str(err)
    save_figure(io.load_dataset(old), old)  # the way the message gives
    assert load_figure(old).identical(make_fig2())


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


def _string_returns(f):
    import h5py

    del f["returns"]
    f.create_dataset("returns", data=np.array(["a"] * 24, dtype=object).reshape(3, 2, 4),
                     dtype=h5py.string_dtype())  # fmt: skip


EDITS = {
    "scale_factor": (set_attr("returns", "scale_factor", 10.0), "scale_factor"),
    "add_offset": (set_attr("returns", "add_offset", 1.0), "add_offset"),
    "_FillValue": (set_attr("steps", "_FillValue", np.int64(0)), "_FillValue"),
    "units since": (set_attr("returns", "units", "hours since 2000-01-01"), "units"),
    "calendar": (set_attr("episode", "calendar", "noleap"), "calendar"),
    "missing_value": (set_attr("returns", "missing_value", 0.0), "missing_value"),
    "unknown root attribute": (set_attr("/", "note", "x"), "'note'"),
    "unknown variable attribute": (set_attr("steps", "long_name", "x"), "'long_name'"),
    "figure attribute changed": (set_attr("/", "figure", "fig3"), "fig3"),
    "contents unknown": (set_attr("/", "contents", "fig9"), "fig9"),
    "contents another figure": (set_attr("/", "contents", "fig3"), "variable"),
    "format_version 2": (set_attr("/", "format_version", np.int64(2)), "format_version"),
    "format_version 1.0": (set_attr("/", "format_version", 1.0), "format_version"),
    "seed a string": (set_attr("/", "seed", "zero"), "'seed'"),
    "seed a float": (set_attr("/", "seed", 0.5), "'seed'"),
    "reproduce nested": (set_attr("/", "reproduce", '{"a": ' * 3000 + "1" + "}" * 3000),
                         "nests"),
    "reproduce not JSON-listed": (lambda f: f.attrs.__setitem__("json_attrs", "[]"),
                                  "JSON object"),
    "missing variable": (delete("steps"), "'steps'"),
    "missing coord": (delete("prior"), "cannot load"),  # h5netcdf refuses the dim scale
    "returns as strings": (_string_returns, "'returns'"),
    "labels repeated": (set_values("run", lambda d: np.zeros_like(d)), "repeat"),
    "extra variable": (lambda f: f.create_dataset("x", data=np.zeros(3)), "not allowed"),
    "extra group": (lambda f: f.create_group("more"), "not allowed"),
    "external link": (lambda f: f.__setitem__("ext", __import__("h5py").ExternalLink(
        "other.h5", "/x")), "external link"),
}  # fmt: skip


@pytest.mark.parametrize("name", list(EDITS))
def test_edited_files_are_refused_naming_the_file(saved, name):
    _, path = saved
    edit, match = EDITS[name]
    rewrite(path, edit, "signed")  # a forged edit: the validation refuses it
    err = assert_refused(path)
    assert match in str(err), str(err)


@pytest.mark.parametrize("name", ["scale_factor", "missing variable", "labels repeated"])
def test_an_edit_without_a_new_header_fails_the_checksum(saved, name):
    _, path = saved
    rewrite(path, EDITS[name][0], "raw")
    assert_refused(path, match="checksum mismatch|truncated|extended")


def test_a_file_of_another_figure_than_asked_is_refused(saved):
    _, path = saved
    assert_refused(path, match="it holds fig2, not fig3", key="fig3")


def test_a_file_of_another_checked_format_is_refused(tmp_path):
    path = tmp_path / "fig2.nc"
    io.save_groups(path, {"/": make_fig2()}, format_name="bayes_featsel.run", format_version=1)
    assert_refused(path, match="bayes_featsel.run")


def test_a_forged_file_of_other_valid_values_loads_as_what_it_says(saved):
    """What no reader can tell from a saved file: other values of the same layout, re-signed
    (the checksum catches the same edit unsigned)."""
    ds, path = saved
    rewrite(path, set_values("returns", lambda d: d + 1), "signed")
    np.testing.assert_array_equal(load_figure(path)["returns"], ds["returns"] + 1)


@pytest.mark.parametrize("target", ["/dev/zero", "fifo", "directory"])
def test_devices_fifos_and_directories_are_refused_before_a_byte_is_read(tmp_path, target):
    path = tmp_path / "fig2.nc"
    if target == "fifo":
        os.mkfifo(path)
    elif target == "directory":
        path.mkdir()
    else:
        path = target
    start = time.monotonic()
    with pytest.raises((io.InvalidFileError, ValueError)) as err:
        load_figure(path)
    assert str(path) in str(err.value) and time.monotonic() - start < 5


# ------------------------------------------------------------------ the summary
def test_the_summary_names_an_old_plain_figure_file_and_how_to_read_it(tmp_path):
    fig2 = make_fig2()
    io.save_dataset(fig2, tmp_path / "fig2.nc")  # another run's figure, from before
    reproduce("fig3", training_policies=2, out=tmp_path, workers=1, progress=False)
    summary = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert "fig2.nc could not be read" in summary and "no bayes_featsel header" in summary
