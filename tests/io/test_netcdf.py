"""The one reader and writer of netCDF files (bayes_featsel.io.netcdf): a regular file only,
refused before a byte is read, and writes that do not depend on an active dask client."""

from __future__ import annotations

import os
import socket
import tempfile
import threading
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from bayes_featsel import io
from bayes_featsel.counts import SparseCounts
from bayes_featsel.online.selector import OnlineFeatureSelector


def load_within(load, path, seconds=20):
    """Call ``load(path)`` in a thread; fail (not hang) if it takes longer than ``seconds``."""
    outcome = {}

    def run():
        try:
            outcome["value"] = load(path)
        except BaseException as err:  # noqa: BLE001 - handed to the test
            outcome["error"] = err

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"loading {path} blocked for {seconds} s"
    return outcome.get("error")


READERS = {
    "load_checked": lambda p: io.load_checked(p, {"bayes_featsel.x": 1}),
    "load_groups": io.load_groups,
    "selector": OnlineFeatureSelector.load,
    "sparse counts": SparseCounts.load,
}


@pytest.mark.parametrize("reader", list(READERS))
def test_a_fifo_is_refused_without_blocking(tmp_path, reader):
    fifo = tmp_path / "pipe.nc"
    os.mkfifo(fifo)
    err = load_within(READERS[reader], fifo)
    assert isinstance(err, io.InvalidFileError), err
    assert str(fifo) in str(err) and "FIFO" in str(err) and "not a regular file" in str(err)


@pytest.mark.parametrize("reader", list(READERS))
@pytest.mark.parametrize("device", ["/dev/zero", "/dev/null", "/dev/urandom"])
def test_a_device_is_refused_before_a_byte_is_read(reader, device):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    err = load_within(READERS[reader], device)
    assert isinstance(err, io.InvalidFileError), err
    assert device in str(err) and "character device" in str(err)


def test_a_socket_and_a_directory_are_refused(tmp_path):
    folder = Path(tempfile.mkdtemp(prefix="bfs", dir="/tmp"))  # a socket path is short
    path = folder / "s.nc"
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        server.bind(str(path))
        for load in READERS.values():
            err = load_within(load, path)
            assert isinstance(err, io.InvalidFileError), err
            assert str(path) in str(err) and "socket" in str(err)
    finally:
        server.close()
        path.unlink(missing_ok=True)
        folder.rmdir()
    for load in READERS.values():
        with pytest.raises(ValueError, match="is a directory") as err:
            load(tmp_path)
        assert str(tmp_path) in str(err.value)


def test_a_symlink_to_a_device_is_refused(tmp_path):
    link = tmp_path / "zero.nc"
    link.symlink_to("/dev/zero")
    err = load_within(io.load_groups, link)
    assert isinstance(err, io.InvalidFileError) and "character device" in str(err)


def test_a_regular_file_still_reads(tmp_path):
    path = io.save_dataset(xr.Dataset({"v": ("x", [1.0, 2.0])}), tmp_path / "a.nc")
    assert io.netcdf.read_bytes(path) == path.read_bytes()
    xr.testing.assert_identical(io.load_dataset(path), xr.Dataset({"v": ("x", [1.0, 2.0])}))


# ------------------------------------------------------------------ an active dask client
@pytest.fixture
def client(tmp_path_factory):
    """A distributed client whose scheduler talks TCP (messages serialised, as a real
    cluster's are): with it active, xarray's own writes take a lock named by the buffer."""
    distributed = pytest.importorskip("distributed")
    import dask

    scratch = tmp_path_factory.mktemp("dask")
    with (
        dask.config.set({"temporary-directory": str(scratch)}),
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
            dashboard_address=None, local_directory=scratch,
            # the scheduler's HTTP server on a free port, not 8787 (which may be taken)
            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
        ) as cluster,
        distributed.Client(cluster) as active,
    ):  # fmt: skip
        yield active


def test_files_are_written_and_read_with_a_distributed_client_active(client, tmp_path):
    ds = xr.Dataset(
        {"v": (("x", "y"), np.arange(6.0).reshape(2, 3)), "s": ("x", ["a", "bc"])},
        coords={"x": [10, 20]}, attrs={"note": "plain", "record": {"a": [1, 2]}},
    )  # fmt: skip
    path = io.save_dataset(ds, tmp_path / "plain.nc")
    xr.testing.assert_identical(io.load_dataset(path), ds)
    checked = io.save_groups(
        tmp_path / "checked.nc", {"/": xr.Dataset(), "g": ds},
        format_name="bayes_featsel.test", format_version=1,
    )  # fmt: skip
    back = io.load_checked(checked, {"bayes_featsel.test": 1}).groups["/g"]
    np.testing.assert_array_equal(back["v"].values, ds["v"].values)
    counts = SparseCounts(
        np.array([[0, 1], [2, 0]]), np.array([[1.0, 0.0], [2.0, 3.0]]),
        {"f": ["p", "q", "r"], "g": [0, 1]}, ["L", "R"], attrs={"n_policies": 2},
    )  # fmt: skip
    counts.to_netcdf(tmp_path / "counts.nc")
    assert SparseCounts.load(tmp_path / "counts.nc") == counts


def test_dask_backed_data_are_computed_and_written(client, tmp_path):
    pytest.importorskip("dask.array")
    ds = xr.Dataset({"v": ("x", np.arange(10.0))}).chunk({"x": 3})
    path = io.save_dataset(ds, tmp_path / "chunked.nc")
    np.testing.assert_array_equal(io.load_dataset(path)["v"].values, np.arange(10.0))
    assert ds["v"].chunks is not None  # the caller's Dataset is left lazy


def test_the_bytes_written_are_those_of_to_netcdf(tmp_path):
    """The store the writer opens itself gives the bytes of xarray's own to_netcdf."""
    ds = xr.Dataset(
        {"b": ("x", np.array([True, False])), "i": ("x", np.arange(2)),
         "f": (("x", "y"), np.ones((2, 3))), "s": ("x", ["a", "bc"])},
        coords={"x": [10, 20], "y": ["p", "q", "r"]}, attrs={"n": 3},
    )  # fmt: skip
    encoding = {name: {"_FillValue": None} for name in ds.variables}
    for name in ("b", "i", "f"):
        encoding[name].update(zlib=True, complevel=1)
    expected = bytes(ds.to_netcdf(engine="h5netcdf", encoding=encoding))
    assert io.netcdf.encode_groups({"/": ds}) == expected


def test_names_netcdf_cannot_hold_are_refused():
    ds = xr.Dataset({"v": ("x", [1.0])})
    ds["v"].attrs[""] = 1
    with pytest.raises(ValueError, match="non-empty string"):
        io.netcdf.encode_groups({"/": ds})
