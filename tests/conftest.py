"""Shared small settings of the test suite, and a suite that writes only into its tmp dirs.

The settings below were declared twice before (the same constant in two test modules); they
live here once and reach the tests as fixtures.  Session-scoped ones are read-only mappings, so
a test cannot change what the next one sees.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from types import MappingProxyType

import matplotlib
import numpy as np
import pytest
import xarray as xr
from hypothesis import configuration as hypothesis_configuration
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

_HYPOTHESIS_STORAGE = pytest.StashKey[Path]()

# Before any test module imports pyplot: figures render off-screen (test_experiments and
# test_selection each chose the backend themselves before).
matplotlib.use("Agg")

#: Feature cardinalities of the synthetic policies (test_online, test_selection): 4 features,
#: 3·2·4·2 = 48 configurations.
CARD = MappingProxyType({"x": 3, "y": 2, "z": 4, "w": 2})

#: A 6×7 factory floor with three component types (test_domains, test_multitask).
SMALL_LAYOUT = """\
#######
#a.#.B#
#..b..#
#A...c#
#.#C.##
#######
"""

#: Options of `sample_task` / `sample_tasks` / the gymnasium env for a small random task:
#: a 10×10 floor, 3 components (test_multitask, test_env).
SMALL_TASK = MappingProxyType({"shape": (10, 10), "n_components": 3})


@pytest.fixture
def card() -> dict[str, int]:
    """Feature name → number of values, for `synthetic_policy` / `synthetic_counts`."""
    return dict(CARD)


@pytest.fixture(scope="session")
def small_layout() -> str:
    """The text of a small factory layout (`parse_layout` reads it)."""
    return SMALL_LAYOUT


@pytest.fixture(scope="session")
def small_task() -> MappingProxyType:
    """Keyword options for a small random factory task."""
    return SMALL_TASK


def pytest_configure(config: pytest.Config) -> None:
    """Hypothesis keeps an example database and a constants cache under ``./.hypothesis``.

    Its pytest plugin fills the cache while collecting, before any fixture runs, so the place
    is chosen here: a temporary directory removed when the session ends, unless the caller set
    HYPOTHESIS_STORAGE_DIRECTORY (say, to keep failing examples between runs).
    """
    if os.environ.get("HYPOTHESIS_STORAGE_DIRECTORY"):
        return
    storage = Path(tempfile.mkdtemp(prefix="bayes_featsel-hypothesis-"))
    config.stash[_HYPOTHESIS_STORAGE] = storage
    hypothesis_configuration.set_hypothesis_home_dir(storage)


def pytest_unconfigure(config: pytest.Config) -> None:
    storage = config.stash.get(_HYPOTHESIS_STORAGE, None)
    if storage is not None:
        hypothesis_configuration.set_hypothesis_home_dir(None)
        shutil.rmtree(storage, ignore_errors=True)


@st.composite
def dense_counts(draw, with_task: bool | None = None):
    """A small labelled count tensor, about half its cells empty, maybe with a task dim."""
    n_features = draw(st.integers(1, 3))
    cards = draw(st.lists(st.integers(1, 4), min_size=n_features, max_size=n_features))
    n_actions = draw(st.integers(1, 3))
    task = draw(st.booleans()) if with_task is None else with_task
    n_tasks = draw(st.integers(1, 3)) if task else 0
    shape = ((n_tasks,) if task else ()) + tuple(cards) + (n_actions,)
    cells = st.one_of(st.just(0.0), st.integers(1, 9).map(float))
    values = draw(arrays(np.float64, shape, elements=cells))
    names = [f"f{j}" for j in range(n_features)]
    dims = (["task"] if task else []) + names + ["action"]
    coords = {f: [f"{f}v{i}" for i in range(k)] for f, k in zip(names, cards, strict=True)}
    coords["action"] = [f"a{i}" for i in range(n_actions)]
    if task:
        coords["task"] = list(range(1, n_tasks + 1))
    return xr.DataArray(values, dims=dims, coords=coords)


#: A 6×4 factory with two components: small enough for brute force and plain replays.
TINY = """\
#######
#a...B#
#..#..#
#.##..#
#A...b#
#######
"""


@pytest.fixture(scope="module")
def tiny():
    """The two-component factory of :data:`TINY`."""
    from bayes_featsel.domains.factory import FactoryDomain, parse_layout

    return FactoryDomain(parse_layout(TINY), [0, 1])


# ------------------------------------------------------------------ edited checked files
def rewrite(path, edit, variant, version=None):
    """Edit the HDF5 payload of ``path`` with h5py; then keep the old header ("raw"),
    write a header for the edited payload ("signed", a forged edit; of ``version`` when
    given), or none ("bare": a plain HDF5 file)."""
    import h5py

    from bayes_featsel import io

    data = path.read_bytes()
    header, _ = io.header.split_header(data, path)
    tmp = path.with_name("payload.h5")
    tmp.write_bytes(data[io.header.HEADER_SIZE :])
    with h5py.File(tmp, "r+") as f:
        edit(f)
    payload = tmp.read_bytes()
    tmp.unlink()
    if variant == "raw":
        path.write_bytes(header.to_bytes() + payload)
    elif variant == "signed":
        version = header.format_version if version is None else version
        signed = io.header.Header.for_payload(header.format, version, payload)
        path.write_bytes(signed.to_bytes() + payload)
    else:
        path.write_bytes(payload)


# edits of an HDF5 payload for rewrite(): each returns edit(f), f an open h5py.File
def set_attr(where, name, value):
    """Set attribute ``name`` of the object at ``where``."""

    def edit(f):
        f[where].attrs[name] = value

    return edit


def set_values(where, fn):
    """Replace the values of the dataset at ``where`` by ``fn(values)``."""

    def edit(f):
        f[where][...] = fn(f[where][()])

    return edit


def delete(where):
    """Delete the object at ``where``."""

    def edit(f):
        del f[where]

    return edit
