"""Figure files: the Datasets that ``reproduce`` writes, as checked files.

``reproduce`` writes each figure's Dataset as ``figN.nc`` and each study's as
``calibration.nc`` / ``sensitivity.nc``: checked files of format :data:`FORMAT` (the
512-byte header with the payload's SHA-256, :mod:`bayes_featsel.io`).  What each may hold is
its :class:`FileLayout`, an allow-list of coords, data variables (dims, dtype, attributes)
and root attributes: a figure's is :attr:`Figure.layout
<bayes_featsel.experiments.figures.Figure.layout>` (beside its run), a study's is in its
module.  :func:`save_figure` checks a Dataset against its layout before it writes, and
:func:`load_figure` checks the file against the same layout as user input (CF decoding
off, every group, variable and attribute allowed by name, dims and dtype, each dim's labels
distinct, JSON bounded), so that what it returns is what was saved: the same coords, data
variables and attributes (``xarray.Dataset.identical``).  The specification is
``docs/file_format.md``, "Figure files".
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel.io import schema

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "PROVENANCE",
    "FileLayout",
    "index",
    "labels",
    "layouts",
    "load_figure",
    "save_figure",
]

#: The checked-file format of a figure file, and its version.
FORMAT, FORMAT_VERSION = "bayes_featsel.figure", 1
#: The root attribute of a figure file that names what it holds (a layout's key).
CONTENTS = "contents"
#: The root attributes that are the file's own (not the Dataset's).
_FILE_ATTRS = ("format", "format_version", CONTENTS)

#: What a file without the header is, and how to read one.
_HEADERLESS = (
    "a plain netCDF file, such as reproduce wrote before its figure files had the header: "
    "read one with bayes_featsel.io.load_dataset, then write it again with "
    "bayes_featsel.experiments.save_figure"
)

Validator = Callable[[Any, str], Any]


def _record(value: Any, where: str) -> dict[str, Any]:
    """A flat JSON object of scalars (``attrs["reproduce"]``: the command and its settings)."""
    if not isinstance(value, dict):
        raise TypeError(f"{where} must be a JSON object, got {type(value).__name__}")
    for key, item in value.items():
        if not isinstance(item, str | int | float) or (isinstance(item, float)
                                                   and not np.isfinite(item)):  # fmt: skip
            raise TypeError(f"{where}[{key!r}] must be a string, a number or a boolean")
    return value


#: A string attribute.
STR = schema.attr_str()
#: An integer attribute (of any sign: a seed of None is recorded as -1).
INT = schema.attr_int(None)
#: A finite float attribute.
FLOAT = schema.attr_float()
#: The attributes any figure may hold beside its own: the domain and φ_full of a figure not
#: on the default domain's first φ_full, and ``reproduce``'s record of the command.
PROVENANCE: dict[str, Validator] = {"domain": STR, "feature_set": STR, "reproduce": _record}


def labels(dim: str, *, optional: bool = False) -> schema.Var:
    """The coord of ``dim`` holding string labels."""
    return schema.Var((dim,), "U", itemsize=None, optional=optional)


def index(dim: str, *, optional: bool = False) -> schema.Var:
    """The coord of ``dim`` holding integer labels (int64)."""
    return schema.Var((dim,), "i", optional=optional)


@dataclass(frozen=True)
class FileLayout:
    """What a figure file may hold: an allow-list of coords, data variables and attributes.

    Attributes
    ----------
    coords : Mapping[str, Var]
        The coords (each dim's labels, and any coord along a dim), as
        :class:`~bayes_featsel.io.schema.Var`: dims, dtype kinds, attributes, optional.
    data_vars : Mapping[str, Var]
        The data variables.
    attrs : Mapping[str, callable]
        The root attributes: name → validator ``f(value, where) -> value``, as in
        :func:`~bayes_featsel.io.schema.check_attrs`.
    optional_attrs : tuple of str
        The attributes that may be missing (the others are required).
    """

    coords: Mapping[str, schema.Var]
    data_vars: Mapping[str, schema.Var]
    attrs: Mapping[str, Validator]
    optional_attrs: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        clash = sorted(set(self.coords) & set(self.data_vars))
        if clash:
            raise ValueError(f"FileLayout: {clash} are both coords and data variables")
        reserved = sorted(set(self.attrs) & set(_FILE_ATTRS))
        if reserved:
            raise ValueError(f"FileLayout: the attributes {reserved} are the file's own")


@functools.cache
def layouts() -> dict[str, FileLayout]:
    """The layout of every figure file, by key: the figures' (``fig2`` …) and the studies'."""
    from bayes_featsel.experiments.calibrate import LAYOUT as calibration
    from bayes_featsel.experiments.figures import figures
    from bayes_featsel.experiments.sensitivity import LAYOUT as sensitivity

    found = {key: figure.layout for key, figure in figures().items()}
    return {**found, "calibration": calibration, "sensitivity": sensitivity}


def _layout(key: Any, what: str) -> FileLayout:
    known = layouts()
    if not isinstance(key, str) or key not in known:
        raise ValueError(f"{what}: {key!r} is not a figure file's key; one of {sorted(known)}")
    return known[key]


def _check(
    ds: xr.Dataset, layout: FileLayout, key: str, where: str
) -> tuple[dict[str, xr.Variable], dict[str, xr.Variable], dict[str, Any]]:
    """Check a Dataset's variables and attributes against ``layout``; return them checked."""
    attrs = dict(ds.attrs)
    coordinates = attrs.pop("coordinates", None)  # netCDF's list of the coords of no variable
    if coordinates is not None and (not isinstance(coordinates, str)
                                    or not set(coordinates.split()) <= set(layout.coords)):
        raise ValueError(f"{where}: attribute 'coordinates' names no coords of {key}")
    spec = {**layout.coords, **layout.data_vars}
    checked = schema.check_variables(ds, spec, where)
    for name in checked:
        if name in layout.data_vars and name in ds.coords and name not in ds.dims:
            raise ValueError(f"{where}: {name!r} is a data variable of {key}, not a coord")
    dims = {d for var in checked.values() for d in var.dims}
    for dim in sorted(dims):
        coord = checked.get(dim)
        if coord is None or coord.dims != (dim,):
            raise ValueError(f"{where}: dim {dim!r} has no coord of its labels")
        values = coord.values
        if values.dtype.kind == "f" and not np.isfinite(values).all():
            raise ValueError(f"{where}, coord {dim!r}: labels must be finite")
        if len(np.unique(values)) != values.size:
            raise ValueError(f"{where}, coord {dim!r}: labels repeat")
    attrs = schema.check_attrs(attrs, layout.attrs, where, optional=layout.optional_attrs)
    if "figure" in layout.attrs and attrs.get("figure") != key:
        raise ValueError(f"{where}: attribute 'figure' is {attrs.get('figure')!r}, not {key!r}")
    coords = {n: v for n, v in checked.items() if n in layout.coords}
    data = {n: v for n, v in checked.items() if n in layout.data_vars}
    return coords, data, attrs


def save_figure(ds: xr.Dataset, path: io.PathLike, key: str | None = None) -> Any:
    """Write a figure's (or a study's) Dataset as a checked figure file.

    Parameters
    ----------
    ds : xr.Dataset
        The Dataset, as its experiment returned it.
    path : str or os.PathLike
        The file (replaced atomically).
    key : str, optional
        Which layout it follows (``"fig2"`` … ``"fig5"``, ``"calibration"``,
        ``"sensitivity"``; :func:`layouts`); default ``ds.attrs["figure"]``.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError, TypeError
        ``ds`` does not fit its layout (a variable, coord or attribute not allowed, missing,
        or of other dims or dtype): nothing is written.
    """
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"ds must be an xarray.Dataset, got {type(ds).__name__}")
    key = ds.attrs.get("figure") if key is None else key
    layout = _layout(key, "save_figure")
    _check(ds, layout, key, f"the Dataset of {key}")
    attrs = {"format": FORMAT, "format_version": FORMAT_VERSION, CONTENTS: key}
    return io.save_groups(path, {"/": ds}, attrs=attrs, format_name=FORMAT,
                          format_version=FORMAT_VERSION)  # fmt: skip


def load_figure(path: io.PathLike, key: str | None = None) -> xr.Dataset:
    """Read a figure file (``figN.nc``, ``calibration.nc``, ``sensitivity.nc``), checked.

    The file's header and checksum are verified before HDF5 reads a byte, a regular file
    only; it is read with CF decoding off, and every group, variable and attribute is
    checked against its layout (:func:`layouts`) as user input.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    key : str, optional
        The figure it must hold (``"fig3"``, ...); None: whichever its layout names.

    Returns
    -------
    xr.Dataset
        The Dataset that :func:`save_figure` wrote: the same coords, data variables and
        attributes.

    Raises
    ------
    InvalidFileError
        A file that is corrupt, truncated, edited, without the header (a figure file that
        ``reproduce`` wrote before they had one: the message says how to read it), of
        another format or version, holding another figure than ``key``, or holding what its
        layout does not allow; the message names the file.
    FileNotFoundError, OSError
        The file cannot be read (naming it).
    """
    path = io.check_path(path)
    checked = io.load_checked(path, {FORMAT: FORMAT_VERSION}, headerless=_HEADERLESS)
    with io.netcdf.invalid_file(path):
        ds = checked.root("a figure file")
        where = "the root group"
        own = {k: ds.attrs.get(k) for k in _FILE_ATTRS}
        schema.attr_str(choices=(FORMAT,))(own["format"], f"{where}, attribute 'format'")
        schema.check_version(own["format_version"], FORMAT_VERSION, where)
        contents = schema.attr_str()(own[CONTENTS], f"{where}, attribute {CONTENTS!r}")
        layout = _layout(contents, f"{where}, attribute {CONTENTS!r}")
        if key is not None and contents != key:
            raise ValueError(f"it holds {contents}, not {key}")
        ds.attrs = {k: v for k, v in ds.attrs.items() if k not in _FILE_ATTRS}
        coords, data, attrs = _check(ds, layout, contents, where)
    return xr.Dataset(data, coords=coords, attrs=attrs)
