"""netCDF files of Datasets and groups: encoded in memory, written atomically, read hardened.

A file is encoded whole in memory first (h5netcdf writes every group into an
``io.BytesIO``, under xarray's HDF5 lock and no dask scheduler's), so no HDF5 call touches
the disk, then written by :func:`~bayes_featsel.io.atomic.write_bytes`.  A file is read
into memory whole, a regular file only (:func:`read_bytes`); a checked
file's header is verified (:func:`~bayes_featsel.io.header.split_header`) before any HDF5
call sees a byte, h5py then inspects the structure, and xarray parses it from memory.  What
is checked is listed in ``docs/file_format.md``.  Numeric variables are compressed (zlib,
level 1 by default).
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import stat
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int
from bayes_featsel.io.atomic import write_bytes
from bayes_featsel.io.errors import InvalidFileError, PathLike, Refused, check_path, os_error
from bayes_featsel.io.header import Header, split_header
from bayes_featsel.io.json import decode_attrs, decode_dataset, encode_attrs, encode_dataset
from bayes_featsel.memory import check_allocation

__all__ = [
    "ENGINE",
    "CheckedFile",
    "encode_groups",
    "invalid_file",
    "load_checked",
    "load_dataset",
    "load_groups",
    "read_bytes",
    "save_dataset",
    "save_groups",
]

#: The netCDF engine used for every read and write.
ENGINE = "h5netcdf"

#: HDF5 attributes that netCDF-4 and h5netcdf keep for themselves (never user data).
_NETCDF_INTERNAL = frozenset(
    {
        "DIMENSION_LIST",
        "REFERENCE_LIST",
        "CLASS",
        "NAME",
        "_Netcdf4Dimid",
        "_Netcdf4Coordinates",
        "_NCProperties",
        "_nc3_strict",
    }
)
#: Attributes that make a netCDF reader change the data it returns.
_CF_DECODING = (
    "scale_factor",
    "add_offset",
    "_Unsigned",
    "_FillValue",
    "missing_value",
    "valid_min",
    "valid_max",
    "valid_range",
    "calendar",
    "_Encoding",
)
#: HDF5 filters a file may use: deflate (zlib), shuffle, fletcher32.
_FILTERS = frozenset({1, 2, 3})
_MAX_GROUP_DEPTH = 16
_MAX_OBJECTS = 10_000


def _encoding(ds: xr.Dataset, complevel: int | None) -> dict[str, dict]:
    """No ``_FillValue`` anywhere (NaN stays NaN); zlib for numeric data variables."""
    out: dict[str, dict] = {name: {"_FillValue": None} for name in ds.variables}
    if complevel:
        for name, var in ds.data_vars.items():
            if var.ndim > 0 and var.dtype.kind in "biuf":
                out[name].update(zlib=True, complevel=int(complevel))
    return out


def _check_group(group: Any) -> str:
    if not isinstance(group, str):
        raise TypeError(f"groups: group names must be str, got {group!r}")
    name = group.strip("/")
    parts = name.split("/") if name else []
    if any(not p for p in parts):
        raise ValueError(f"groups: bad group name {group!r}")
    return "/" + name


def encode_groups(
    groups: Mapping[str, xr.Dataset],
    *,
    attrs: Mapping[str, Any] | None = None,
    complevel: int | None = 1,
) -> bytes:
    """The netCDF-4 bytes of several Datasets as the groups of one file, made in memory.

    Parameters
    ----------
    groups, attrs, complevel
        As in :func:`save_groups`.

    Returns
    -------
    bytes
        An HDF5 file (no header); nothing is written to disk.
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
        prepared[key] = encode_dataset(ds, f"groups[{group!r}]")
    root = prepared.pop("/", xr.Dataset())
    if attrs:
        merged = decode_attrs(root.attrs)
        merged.update(attrs)
        root.attrs = encode_attrs(merged, "attrs")
    buf = BytesIO()
    _write_group(buf, root, None, "w", complevel)
    for key in sorted(prepared):  # parents before children
        _write_group(buf, prepared[key], key, "a", complevel)
    return buf.getvalue()


def _check_names(ds: xr.Dataset, where: str) -> None:
    """Variable and attribute names a netCDF file can hold: non-empty strings."""
    named = [("variable", k) for k in ds.variables] + [("attribute", k) for k in ds.attrs]
    named += [("attribute", k) for v in ds.variables.values() for k in v.attrs]
    for what, name in named:
        if not isinstance(name, str) or not name:
            raise (ValueError if isinstance(name, str) else TypeError)(
                f"{where}: {what} name {name!r} must be a non-empty string for netCDF"
            )


def _write_group(
    buf: BytesIO, ds: xr.Dataset, group: str | None, mode: str, complevel: int | None
) -> None:
    """Write ``ds`` into the in-memory file ``buf`` (as ``group``), as ``to_netcdf`` would.

    The store is opened with xarray's HDF5 lock, so that no write lock is asked of a dask
    scheduler: with a ``distributed`` client active, ``to_netcdf`` would take a distributed
    lock named by the buffer, which the scheduler cannot know (the buffer is this call's
    own, so the HDF5 lock is all it needs).  Dask-backed data are computed first.
    """
    from xarray.backends import H5NetCDFStore
    from xarray.backends.locks import HDF5_LOCK

    where = "root group" if group is None else f"group {group!r}"
    _check_names(ds, where)
    ds = ds.load()  # computes dask-backed data; numpy-backed data are left as they are
    unlimited = ds.encoding.get("unlimited_dims")
    if isinstance(unlimited, str):
        unlimited = [unlimited]
    unlimited = None if unlimited is None else set(unlimited) & set(ds.dims)
    store = H5NetCDFStore.open(buf, mode=mode, lock=HDF5_LOCK)
    try:
        target = store if group is None else store.get_child_store(group)
        ds.dump_to_store(target, encoding=_encoding(ds, complevel), unlimited_dims=unlimited)
    finally:
        store.close()


def save_groups(
    path: PathLike,
    groups: Mapping[str, xr.Dataset],
    *,
    attrs: Mapping[str, Any] | None = None,
    complevel: int | None = 1,
    format_name: str | None = None,
    format_version: int | None = None,
) -> Path:
    """Write several Datasets as the groups of one netCDF file, atomically.

    The file is encoded in memory (:func:`encode_groups`) and written by
    :func:`write_bytes`: a failed write is an ``OSError`` naming ``path``, which is left
    as it was.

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
    format_name, format_version : optional
        Give both to write a checked file: the 512-byte header (format, version, payload
        length and SHA-256; see the module docstring) before the HDF5 bytes.

    Returns
    -------
    Path
        ``path``.
    """
    path = check_path(path)
    if (format_name is None) != (format_version is None):
        raise ValueError("format_name and format_version go together: give both or neither")
    payload = encode_groups(groups, attrs=attrs, complevel=complevel)
    if format_name is None:
        return write_bytes(path, payload)
    header = Header.for_payload(format_name, format_version, payload)
    return write_bytes(path, header.to_bytes() + payload)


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


#: What ``st_mode`` says a path is, for the error that refuses anything but a regular file.
_FILE_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


def _not_regular(mode: int) -> str:
    for test, kind in _FILE_KINDS:
        if test(mode):
            return kind
    return "not a regular file"


def read_bytes(path: PathLike) -> bytes:
    """The whole file, a regular file only, its size checked against the memory budget first.

    The file is opened without blocking (``O_NONBLOCK``: a FIFO with no writer opens at
    once) and refused unless ``fstat`` calls it a regular file, before a byte is read: a
    device (``/dev/zero`` reports size 0 and never ends), a FIFO, a socket or a directory is
    an :class:`InvalidFileError` naming it.  Then exactly the size ``fstat`` reported is
    read; a file that grew meanwhile is refused.  Every error names the file.
    """
    path = check_path(path)
    flags = os.O_RDONLY | getattr(os, "O_BINARY", 0)  # O_BINARY: Windows only
    for name in ("O_NONBLOCK", "O_NOCTTY", "O_CLOEXEC"):  # POSIX only
        flags |= getattr(os, name, 0)
    try:
        mode = os.stat(path).st_mode  # a socket cannot be opened: say what it is
        if stat.S_ISSOCK(mode):
            raise InvalidFileError(path, "it is a socket, not a regular file: refused")
        fd = os.open(path, flags)
    except FileNotFoundError as err:
        raise FileNotFoundError(errno.ENOENT, "no such file", str(path)) from err
    except OSError as err:
        raise os_error(err, path, " (cannot read it)") from err
    try:
        with open(fd, "rb", buffering=0, closefd=True) as fh:
            info = os.fstat(fh.fileno())
            if not stat.S_ISREG(info.st_mode):
                kind = _not_regular(info.st_mode)
                raise InvalidFileError(path, f"it is {kind}, not a regular file: refused")
            size = info.st_size
            check_allocation(size, f"reading {str(path)!r}", "free memory, or raise the budget")
            data = bytearray()
            while len(data) <= size:  # read past the size once: a file that grew is refused
                chunk = fh.read(size + 1 - len(data))
                if not chunk:
                    break
                data += chunk
    except OSError as err:
        raise os_error(err, path, " (cannot read it)") from err
    if len(data) > size:
        raise InvalidFileError(path, f"it grew while it was read (past its {size} bytes)")
    return bytes(data)


def _data_dtype_ok(dset: Any) -> bool:
    import h5py

    dt = dset.dtype
    if h5py.check_string_dtype(dt) is not None:
        return True
    if h5py.check_enum_dtype(dt) is not None or h5py.check_vlen_dtype(dt) is not None:
        return False
    return dt.kind in "biuf" and dt.fields is None and dt.subdtype is None


def _attr_text(value: Any) -> str | None:
    if isinstance(value, bytes | np.bytes_):
        return bytes(value).decode("utf-8", "replace")
    if isinstance(value, str):
        return value
    return None


def _inspect(h5: Any, *, strict: bool) -> int:
    """Refuse what h5py shows that a checked file never holds; return the decoded bytes."""
    import h5py

    total = 0
    count = 0

    def check_attrs(obj: Any, where: str, names: set[str]) -> None:
        for name in obj.attrs.keys():
            if name in _NETCDF_INTERNAL:
                continue
            if name == "dtype":  # xarray turns int8 + dtype="bool" into bool, always
                value = _attr_text(obj.attrs[name])
                ok = (
                    isinstance(obj, h5py.Dataset)
                    and value == "bool"
                    and obj.dtype == np.int8
                    and np.isin(obj[()], (0, 1)).all()
                )
                if not ok:
                    raise Refused(f"{where}: attribute 'dtype' is refused here")
            elif name == "coordinates" and strict:
                value = _attr_text(obj.attrs[name])
                if value is None or not set(value.split()) <= names:
                    raise Refused(f"{where}: attribute 'coordinates' names missing variables")

    def visit(group: Any, where: str, depth: int) -> None:
        nonlocal total, count
        if depth > _MAX_GROUP_DEPTH:
            raise Refused(f"groups nest more than {_MAX_GROUP_DEPTH} deep")
        names = set(group.keys())
        check_attrs(group, f"group {where!r}", names)
        for name in names:
            count += 1
            if count > _MAX_OBJECTS:
                raise Refused(f"more than {_MAX_OBJECTS} objects")
            full = f"{where.rstrip('/')}/{name}"
            link = group.get(name, getlink=True)
            if isinstance(link, h5py.ExternalLink):
                raise Refused(f"{full!r} is an external link (to {link.filename!r}): refused")
            if isinstance(link, h5py.SoftLink):
                raise Refused(f"{full!r} is a soft link (to {link.path!r}): refused")
            if not isinstance(link, h5py.HardLink):
                raise Refused(f"{full!r} is a {type(link).__name__}: refused")
            obj = group[name]
            if h5py.h5o.get_info(obj.id).rc != 1:
                raise Refused(f"{full!r} is linked more than once: refused")
            if isinstance(obj, h5py.Group):
                visit(obj, full, depth + 1)
                continue
            if not isinstance(obj, h5py.Dataset):
                raise Refused(f"{full!r} is a {type(obj).__name__}, not a group or dataset")
            if obj.is_virtual:
                raise Refused(f"{full!r} is a virtual dataset: refused")
            if obj.external:
                files = sorted({str(e[0]) for e in obj.external})
                raise Refused(f"{full!r} keeps its data in external file(s) {files}: refused")
            plist = obj.id.get_create_plist()
            filters = {plist.get_filter(i)[0] for i in range(plist.get_nfilters())}
            if not filters <= _FILTERS:
                raise Refused(f"{full!r} uses HDF5 filter(s) {sorted(filters - _FILTERS)}")
            if not _data_dtype_ok(obj):
                raise Refused(f"{full!r} holds data of type {obj.dtype}: refused")
            itemsize = 64 if obj.dtype.kind == "O" else obj.dtype.itemsize
            total += math.prod(obj.shape or ()) * itemsize
            check_attrs(obj, f"variable {full!r}", names)

    visit(h5, "/", 0)
    return total


def _open(payload: bytes, path: PathLike, *, strict: bool) -> dict[str, xr.Dataset]:
    """Inspect, then read every group of verified HDF5 bytes into memory."""
    import h5py

    with h5py.File(BytesIO(payload), "r") as h5:
        size = _inspect(h5, strict=strict)
    check_allocation(size, f"the data of {str(path)!r}", "free memory, or raise the budget")
    options: dict[str, Any] = {}
    if strict:
        options = dict(
            decode_cf=False, mask_and_scale=False, decode_times=False, decode_timedelta=False,
            decode_coords=False,
        )  # fmt: skip
    opened = xr.open_groups(BytesIO(payload), engine=ENGINE, **options)
    out: dict[str, xr.Dataset] = {}
    try:
        for key, ds in opened.items():
            out[key] = ds.load()
    finally:
        for ds in opened.values():
            ds.close()
    for key, ds in out.items():
        if strict:
            _refuse_cf(ds, key)
        out[key] = decode_dataset(ds, f"group {key!r}")
    return out


def _refuse_cf(ds: xr.Dataset, key: str) -> None:
    """Refuse the attributes that make a netCDF reader change the data (see _CF_DECODING)."""
    for name, var in ds.variables.items():
        where = f"group {key!r}, variable {name!r}"
        bad = [a for a in _CF_DECODING if a in var.attrs]
        units = _attr_text(var.attrs.get("units"))
        if units is not None and " since " in units:
            bad.append("units")
        if bad:
            raise Refused(
                f"{where}: attribute(s) {bad} refused (a netCDF reader would change the data)"
            )
    bad = [a for a in _CF_DECODING if a in ds.attrs]
    if bad:
        raise Refused(f"group {key!r}: attribute(s) {bad} refused")


def _parse(payload: bytes, path: PathLike, *, strict: bool) -> dict:
    try:
        return _open(payload, path, strict=strict)
    except (MemoryError, InvalidFileError):
        raise
    except Refused as err:
        raise InvalidFileError(path, str(err)) from err
    except Exception as err:  # h5py, h5netcdf and xarray errors all name the file here
        raise InvalidFileError(path, f"{type(err).__name__}: {err}") from err


def load_groups(path: PathLike) -> dict[str, xr.Dataset]:
    """Read every group of a netCDF file into memory (the file is closed on return).

    The file is read into memory first; a checked file's header is verified
    (:func:`split_header`) and its structure inspected as :func:`load_checked` does.  Data
    are CF-decoded as xarray does by default (this reads any netCDF-4 file); the readers of
    the package's own files (selectors, checkpoints, figure files, ...) use
    :func:`load_checked`.

    Parameters
    ----------
    path : str or os.PathLike
        A file written by :func:`save_groups` (any netCDF4 file works).

    Returns
    -------
    dict[str, xr.Dataset]
        Group path (``"/"``, ``"/counts"``, ...) → Dataset, attributes decoded.

    Raises
    ------
    InvalidFileError
        The file is corrupt or holds what is refused (external storage or links, virtual
        datasets, ...); the message names it.
    """
    path = check_path(path)
    _, payload = split_header(read_bytes(path), path)
    return _parse(payload, path, strict=False)


def load_dataset(path: PathLike) -> xr.Dataset:
    """Read the root group of a netCDF file into memory, attributes decoded."""
    return load_groups(path)["/"]


@dataclass
class CheckedFile:
    """A file read by :func:`load_checked`.

    Attributes
    ----------
    path : Path
        The file.
    header : Header
        Its verified header.
    groups : dict[str, xr.Dataset]
        Every group, read with CF decoding off, JSON attributes decoded (bounded).
    """

    path: Path
    header: Header
    groups: dict[str, xr.Dataset]

    def root(self, kind: str) -> xr.Dataset:
        """The root group of a file that holds no other: a ``ValueError`` naming the others.

        ``kind`` is what the file is, for the message ("a figure file", ...); call inside
        :func:`invalid_file`, which names the file.
        """
        other = sorted(k for k in self.groups if k != "/")
        if other:
            raise ValueError(f"group(s) {other} are not allowed in {kind}")
        return self.groups["/"]


#: What a file without the header is, in the message refusing it (the selector's formats).
_HEADERLESS = "an HDF5 file of format_version 1, or a plain netCDF file"


def load_checked(
    path: PathLike, formats: Mapping[str, int], *, headerless: str = _HEADERLESS
) -> CheckedFile:
    """Read a checked file: verify its header, inspect its HDF5 structure, then parse it.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    formats : Mapping[str, int]
        Format name → the one version of it that the caller reads (the current one).
    headerless : str
        What a file without the header is (and how to read it), for the message that
        refuses one.

    Returns
    -------
    CheckedFile

    Raises
    ------
    InvalidFileError
        Corrupt, truncated, edited, without the header, of another format or of another
        version (the message names the version found and the one read), or holding what
        is refused; the message names the file.
    FileNotFoundError, OSError
        The file cannot be read (naming it).
    """
    path = check_path(path)
    header, payload = split_header(read_bytes(path), path)
    if header is None:
        versions = sorted(set(formats.values()))
        raise InvalidFileError(
            path, f"it has no bayes_featsel header ({headerless}); this version of "
            "bayes_featsel reads format_version "
            f"{' or '.join(map(str, versions))} only"
        )  # fmt: skip
    if header.format not in formats:
        raise InvalidFileError(
            path, f"it is a {header.format!r} file, not one of {sorted(formats)}"
        )
    supported = formats[header.format]
    if header.format_version != supported:
        raise InvalidFileError(
            path, f"it is format_version {header.format_version}; this version of "
            f"bayes_featsel reads format_version {supported} only"
        )  # fmt: skip
    groups = _parse(payload, path, strict=True)
    return CheckedFile(path, header, groups)


@contextlib.contextmanager
def invalid_file(path: PathLike) -> Iterator[None]:
    """Turn the validation errors raised inside the block into :class:`InvalidFileError`."""
    try:
        yield
    except (InvalidFileError, MemoryError):
        raise
    except (ValueError, TypeError, KeyError, IndexError, OverflowError, RecursionError) as err:
        raise InvalidFileError(path, str(err)) from err
