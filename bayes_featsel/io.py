"""netCDF files of counts, selector state and run checkpoints (a leaf: xarray + h5netcdf).

Every write goes to a temporary file in the destination's folder, is flushed to disk, and
is then ``os.replace``-d onto the destination: a reader, or a run killed at any point, sees
either the previous file or the new one, never a half-written file.  (A temporary file of a
write that was killed mid-way may stay behind as ``.<name>.*.tmp``; it is never read.)

Attributes are made netCDF-friendly on the way out: a value that netCDF cannot hold as it
is (``None``, a ``bool``, a dict, a list or tuple, a numpy array) is written as a JSON
string, and the attribute ``json_attrs`` lists those names so that reading decodes them
back.  Numeric variables are compressed (zlib, level 1 by default: a dense φ4 count tensor
of 4.7 M cells, mostly zeros, takes about 1.5 MB instead of 38 MB).

A numpy ``Generator``'s state (PCG64 holds 128-bit integers, which netCDF integers cannot)
travels as the JSON string of ``rng.bit_generator.state``: see :func:`generator_state`.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice, check_int

__all__ = [
    "ENGINE",
    "decode_attrs",
    "encode_attrs",
    "generator_from_state",
    "generator_state",
    "load_dataset",
    "load_groups",
    "save_dataset",
    "save_groups",
    "write_atomic",
]

#: The netCDF engine used for every read and write.
ENGINE = "h5netcdf"

#: Name of the attribute that lists the attributes stored as JSON strings.
JSON_ATTRS = "json_attrs"

PathLike = str | os.PathLike


def check_path(path: Any, name: str = "path") -> Path:
    """``path`` as a Path to a file (not a directory), or a clear error naming ``name``."""
    if not isinstance(path, str | os.PathLike):
        raise TypeError(f"{name} must be a str or os.PathLike, got {type(path).__name__}")
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{name} {str(path)!r} is a directory; give a file name")
    return path


# ---------------------------------------------------------------------------- attributes
def _plain(value: Any) -> bool:
    """Whether netCDF stores ``value`` as an attribute unchanged (str, int, float)."""
    if isinstance(value, bool | np.bool_):
        return False
    return isinstance(value, str | int | float | np.integer | np.floating)


def to_json(value: Any) -> Any:
    """Convert ``value`` to plain JSON types (numpy scalars and arrays to Python ones)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Mapping):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_json(v) for v in value]
    return value


def params_to_json(params: Mapping[str, Any], *, generators: str = "state") -> dict[str, Any]:
    """Parameters (e.g. a selector's or a run's settings) as plain JSON types, one encoder.

    Parameters
    ----------
    params : Mapping[str, Any]
        Values: JSON types, numpy scalars and arrays, nested mappings and sequences, an
        ``xr.DataArray`` (stored as ``{"__dataarray__": its to_dict}``) or a
        ``np.random.Generator``.
    generators : {"state", "name"}
        A Generator becomes ``{"__generator__": its JSON state}`` (so that it can be rebuilt:
        a saved selector), or the string ``"generator"`` (a run's settings, where a generator's
        state is not a setting to compare).

    Returns
    -------
    dict
        Plain JSON types only (tuples become lists), so that two settings compare equal
        exactly when their JSON texts do.  :func:`params_from_json` inverts it.
    """
    check_choice(generators, "generators", ("state", "name"))
    out: dict[str, Any] = {}
    for key, value in params.items():
        if isinstance(value, np.random.Generator):
            value = {"__generator__": generator_state(value)} if generators == "state" else (
                "generator"
            )
        elif isinstance(value, xr.DataArray):
            value = {"__dataarray__": value.to_dict(data="list")}
        out[str(key)] = to_json(value)
    try:
        return json.loads(json.dumps(out))
    except TypeError as err:
        raise TypeError(f"parameters are not JSON-serialisable: {err}") from err


def params_from_json(params: Mapping[str, Any]) -> dict[str, Any]:
    """Invert :func:`params_to_json`: tagged Generators and DataArrays are rebuilt."""
    out = dict(params)
    for key, value in out.items():
        if isinstance(value, dict) and "__generator__" in value:
            out[key] = generator_from_state(value["__generator__"])
        elif isinstance(value, dict) and "__dataarray__" in value:
            out[key] = xr.DataArray.from_dict(value["__dataarray__"])
    return out


def encode_attrs(attrs: Mapping[str, Any], name: str = "attrs") -> dict[str, Any]:
    """Return netCDF-friendly attributes: non-plain values become JSON strings.

    Parameters
    ----------
    attrs : Mapping[str, Any]
        Attributes; values must be str, numbers, or JSON-serialisable (``None``, bools,
        dicts, lists, tuples, numpy arrays).
    name : str
        What the attributes belong to, for error messages.

    Returns
    -------
    dict
        The same keys; each non-plain value as its JSON string, and ``json_attrs`` (a JSON
        list of those keys) when there are any.
    """
    if JSON_ATTRS in attrs:
        raise ValueError(f"{name}: the attribute name {JSON_ATTRS!r} is reserved")
    out: dict[str, Any] = {}
    encoded: list[str] = []
    for key, value in attrs.items():
        if not isinstance(key, str):
            raise TypeError(f"{name}: attribute names must be str, got {key!r}")
        if _plain(value):
            out[key] = value
            continue
        try:
            out[key] = json.dumps(to_json(value))
        except TypeError as err:
            raise TypeError(
                f"{name}[{key!r}]: {type(value).__name__} is neither a netCDF attribute type "
                "nor JSON-serialisable"
            ) from err
        encoded.append(key)
    if encoded:
        out[JSON_ATTRS] = json.dumps(encoded)
    return out


def decode_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """Invert :func:`encode_attrs`: JSON-string attributes are parsed back."""
    out = dict(attrs)
    encoded = out.pop(JSON_ATTRS, None)
    if encoded is None:
        return out
    for key in json.loads(encoded):
        out[key] = json.loads(out[key])
    return out


def _encode_dataset(ds: xr.Dataset, name: str) -> xr.Dataset:
    ds = ds.copy(deep=False)
    ds.attrs = encode_attrs(ds.attrs, f"{name}.attrs")
    for var, variable in ds.variables.items():
        variable.attrs = encode_attrs(variable.attrs, f"{name}[{var!r}].attrs")
    return ds


def _decode_dataset(ds: xr.Dataset) -> xr.Dataset:
    ds.attrs = decode_attrs(ds.attrs)
    for variable in ds.variables.values():
        variable.attrs = decode_attrs(variable.attrs)
    return ds


# ---------------------------------------------------------------------------- generators
def generator_state(rng: np.random.Generator) -> str:
    """The state of a numpy Generator as a JSON string (fits a netCDF string attribute).

    Parameters
    ----------
    rng : np.random.Generator
        Any bit generator whose ``state`` dict is JSON-serialisable (PCG64, PCG64DXSM,
        Philox, SFC64; MT19937's key array is converted to a list).

    Returns
    -------
    str
        ``json.dumps(rng.bit_generator.state)``.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return json.dumps(to_json(rng.bit_generator.state))


def generator_from_state(state: str) -> np.random.Generator:
    """Rebuild the Generator of :func:`generator_state`; it continues the same stream."""
    if not isinstance(state, str):
        raise TypeError(f"state must be a JSON string, got {type(state).__name__}")
    try:
        parsed = json.loads(state)
        kind = parsed["bit_generator"]
    except (ValueError, KeyError, TypeError) as err:
        raise ValueError(f"state is not the JSON state of a numpy bit generator: {err}") from err
    bit_type = getattr(np.random, str(kind), None)
    if not (isinstance(bit_type, type) and issubclass(bit_type, np.random.BitGenerator)):
        raise ValueError(f"state names an unknown bit generator {kind!r}")
    bit = bit_type()
    if kind == "MT19937":
        parsed["state"]["key"] = np.asarray(parsed["state"]["key"], dtype=np.uint32)
    bit.state = parsed
    return np.random.Generator(bit)


# ---------------------------------------------------------------------------- writing
def write_atomic(path: PathLike, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it onto ``path``.

    The temporary file is flushed to disk (``fsync``) before ``os.replace``; if ``write``
    raises, it is removed and ``path`` is untouched.

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its folder must exist.
    write : callable
        Writes the whole file to the path it is given.

    Returns
    -------
    Path
        ``path``.
    """
    path = check_path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"path: folder {str(folder)!r} does not exist")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable
        dir_fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    return path


def _encoding(ds: xr.Dataset, complevel: int | None) -> dict[str, dict]:
    if not complevel:
        return {}
    return {
        name: {"zlib": True, "complevel": int(complevel)}
        for name, var in ds.data_vars.items()
        if var.ndim > 0 and var.dtype.kind in "biuf"
    }


def _check_group(group: Any) -> str:
    if not isinstance(group, str):
        raise TypeError(f"groups: group names must be str, got {group!r}")
    name = group.strip("/")
    parts = name.split("/") if name else []
    if any(not p for p in parts):
        raise ValueError(f"groups: bad group name {group!r}")
    return "/" + name


def save_groups(
    path: PathLike,
    groups: Mapping[str, xr.Dataset],
    *,
    attrs: Mapping[str, Any] | None = None,
    complevel: int | None = 1,
) -> Path:
    """Write several Datasets as the groups of one netCDF file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file (replaced as a whole).
    groups : Mapping[str, xr.Dataset]
        Group path (``"counts"``, ``"selector/history"``, ...) → Dataset.  ``"/"`` is the
        root group.
    attrs : Mapping, optional
        Attributes of the root group (merged over the root Dataset's own).
    complevel : int or None, default 1
        zlib level for numeric variables; None or 0 writes them uncompressed.

    Returns
    -------
    Path
        ``path``.
    """
    if not isinstance(groups, Mapping):
        raise TypeError(f"groups must map group names to Datasets, got {type(groups).__name__}")
    if complevel is not None:
        complevel = check_int(complevel, "complevel", 0, 9)
    prepared: dict[str, xr.Dataset] = {}
    for group, ds in groups.items():
        key = _check_group(group)
        if not isinstance(ds, xr.Dataset):
            raise TypeError(
                f"groups[{group!r}] must be an xarray.Dataset, got {type(ds).__name__}"
            )
        if key in prepared:
            raise ValueError(f"groups: {group!r} is given twice")
        prepared[key] = _encode_dataset(ds, f"groups[{group!r}]")
    root = prepared.pop("/", xr.Dataset())
    if attrs:
        merged = decode_attrs(root.attrs)
        merged.update(attrs)
        root.attrs = encode_attrs(merged, "attrs")

    def write(tmp: Path) -> None:
        root.to_netcdf(tmp, mode="w", engine=ENGINE, encoding=_encoding(root, complevel))
        for key in sorted(prepared):  # parents before children
            ds = prepared[key]
            ds.to_netcdf(
                tmp, mode="a", group=key, engine=ENGINE, encoding=_encoding(ds, complevel)
            )

    return write_atomic(path, write)


def load_groups(path: PathLike) -> dict[str, xr.Dataset]:
    """Read every group of a netCDF file into memory (the file is closed on return).

    Parameters
    ----------
    path : str or os.PathLike
        A file written by :func:`save_groups` (any netCDF4 file works).

    Returns
    -------
    dict[str, xr.Dataset]
        Group path (``"/"``, ``"/counts"``, ...) → Dataset, attributes decoded.
    """
    path = check_path(path)
    if not path.exists():
        raise FileNotFoundError(f"path: no such file {str(path)!r}")
    opened = xr.open_groups(path, engine=ENGINE)
    out: dict[str, xr.Dataset] = {}
    try:
        for key, ds in opened.items():
            out[key] = _decode_dataset(ds.load())
    finally:
        for ds in opened.values():
            ds.close()
    return out


def save_dataset(ds: xr.Dataset, path: PathLike, *, complevel: int | None = 1) -> Path:
    """Write one Dataset (or DataArray) to netCDF atomically (see :func:`save_groups`).

    A DataArray is written as the Dataset of its single variable (named ``"data"`` when
    unnamed), so counts keep their labels as coords.
    """
    if isinstance(ds, xr.DataArray):
        ds = ds.to_dataset(name=ds.name if ds.name is not None else "data")
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"ds must be an xarray.Dataset or DataArray, got {type(ds).__name__}")
    return save_groups(path, {"/": ds}, complevel=complevel)


def load_dataset(path: PathLike) -> xr.Dataset:
    """Read the root group of a netCDF file into memory, attributes decoded."""
    return load_groups(path)["/"]


def check_format(attrs: Mapping[str, Any], fmt: str, version: int, what: str) -> None:
    """Raise unless ``attrs`` name the format ``fmt`` at ``version`` (``what``: the thing read)."""
    if attrs.get("format") != fmt:
        raise ValueError(f"{what} is not a {fmt} file (format {attrs.get('format')!r})")
    if int(attrs.get("format_version", -1)) != version:
        raise ValueError(
            f"{what} has format_version {attrs.get('format_version')}, "
            f"this version reads {version}"
        )
