r"""netCDF files of counts, selector state and run checkpoints (a leaf: xarray + h5netcdf).

**Writing.** A file is encoded whole in memory first: h5netcdf writes every group into an
``io.BytesIO``, so no HDF5 call ever touches the disk.  The bytes then go to a temporary
file beside the destination with plain ``os.write``, are flushed (``fsync``), renamed onto
the destination (``os.replace``), and the folder is flushed.  A reader, or a run killed at
any point, sees the previous file or the new one, never a half-written one.  A write that
fails (a full disk, a file-size limit) is an ``OSError`` naming the file; the previous file
is intact and the process goes on.  A write killed mid-way may leave a temporary file
``.<name>.XXXXXXXX.tmp`` beside the destination; it is never read, and
:func:`remove_orphans` deletes those of one destination.

**Checked files.** Selector files and run checkpoints (``format_version`` 2 and 3) start
with a 512-byte header, an HDF5 *userblock* (HDF5 looks for its signature at bytes 0, 512,
1024, …, so h5py, h5netcdf and xarray read such a file as it is)::

    bytes 0-17   magic b"\x89BAYES-FEATSEL\r\n\x1a\n"  (as PNG's: it catches text-mode
                 and 7-bit transfers)
    then four ASCII lines, in this order:
      format: <name>\n            e.g. bayes_featsel.run_online
      format_version: <int>\n     2 or 3
      payload_bytes: <int>\n      length of the HDF5 payload that follows the header
      payload_sha256: <hex>\n     SHA-256 of the payload, 64 lower-case hex digits
    then NUL bytes up to byte 512, where the HDF5 payload starts.

:func:`load_checked` reads the whole file into memory and verifies the header before any
HDF5 call sees a byte: the header must be exactly the one its values render (every byte
of it is checked), and the payload's length and SHA-256 must match it; this covers the
whole file, attributes included.  Only verified bytes are parsed, from memory.  h5py then
inspects the structure: only groups and datasets, hard links each linked once (no soft or
external links, no cycles), no external storage, no virtual datasets, no filter but
deflate, shuffle and fletcher32, numeric, bool or string data only, and a decoded size
within the memory budget (:mod:`bayes_featsel._memory`).  xarray then reads it with CF
decoding off (``decode_cf=False``, ``mask_and_scale=False``, ``decode_times=False``,
``decode_coords=False``); the attributes that would make a netCDF reader change the data
(``scale_factor``, ``add_offset``, ``_Unsigned``, ``_FillValue``, ``missing_value``,
``valid_*``, ``calendar``, time ``units``, ``_Encoding``) are refused, and the reader of
each format (:meth:`~bayes_featsel.online.selector.OnlineFeatureSelector.load`, ``run_online``)
checks every group, variable and attribute against an allow-list.  A file without the
header (format_version 1) is still read, with :class:`FormatWarning`, and validated the
same way; only its checksum is missing.  Every error of a load names the file
(:class:`InvalidFileError`, or an ``OSError`` with the file name).

Attributes are made netCDF-friendly on the way out: a value that netCDF cannot hold as it
is (``None``, a ``bool``, a dict, a list or tuple, a numpy array) is written as a JSON
string, and the attribute ``json_attrs`` lists those names so that reading decodes them
back.  Every JSON text is parsed with a size and a nesting bound (:func:`parse_json`).
Numeric variables are compressed (zlib, level 1 by default: a dense φ4 count tensor of
4.7 M cells, mostly zeros, takes about 1.5 MB instead of 38 MB).

A numpy ``Generator``'s state (PCG64 holds 128-bit integers, which netCDF integers cannot)
travels as the JSON string of ``rng.bit_generator.state``: see :func:`generator_state`.

A writer that must be alone on a file takes :func:`lock`, an advisory ``flock`` on the
sidecar ``<file>.lock`` that records the holder's pid.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import math
import os
import re
import tempfile
from collections.abc import Callable, Collection, Iterator, Mapping
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice, check_int
from bayes_featsel._memory import check_allocation

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "ENGINE",
    "FormatWarning",
    "InvalidFileError",
    "LockedError",
    "check_path",
    "decode_attrs",
    "encode_attrs",
    "generator_from_state",
    "generator_state",
    "load_checked",
    "load_dataset",
    "load_groups",
    "lock",
    "params_from_json",
    "params_to_json",
    "save_dataset",
    "save_groups",
    "write_atomic",
    "write_bytes",
]

#: The netCDF engine used for every read and write.
ENGINE = "h5netcdf"

#: Name of the attribute that lists the attributes stored as JSON strings.
JSON_ATTRS = "json_attrs"

#: Size of the header of a checked file (an HDF5 userblock: a power of two, >= 512).
HEADER_SIZE = 512
#: First bytes of a checked file.
MAGIC = b"\x89BAYES-FEATSEL\r\n\x1a\n"
#: First bytes of an HDF5 file without a userblock (a format_version 1 file).
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"

#: Bounds of every JSON text read from a file.
MAX_JSON_CHARS = 1_000_000
MAX_JSON_DEPTH = 32

#: Bit generators whose state a file may hold (numpy's own).
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")

PathLike = str | os.PathLike

_HEADER_RE = re.compile(
    rb"format: ([A-Za-z0-9_.]{1,100})\n"
    rb"format_version: (0|[1-9][0-9]{0,8})\n"
    rb"payload_bytes: (0|[1-9][0-9]{0,18})\n"
    rb"payload_sha256: ([0-9a-f]{64})\n"
)
#: Names of the temporary files of a write (tempfile.mkstemp's 8 random characters).
_TMP_RANDOM = r"[a-z0-9_]{8}"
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


# ---------------------------------------------------------------------------- errors
class InvalidFileError(ValueError):
    """A file that cannot be loaded as what it claims to be: corrupt, edited or foreign.

    Parameters
    ----------
    path : str or os.PathLike
        The file; the message starts with it.
    reason : str
        What is wrong with it.
    """

    def __init__(self, path: PathLike, reason: str):
        self.path = str(path)
        self.reason = str(reason)
        super().__init__(f"cannot load {self.path!r}: {self.reason}")

    def __reduce__(self) -> tuple:
        return (type(self), (self.path, self.reason))


class LockedError(BlockingIOError):
    """Another writer holds the lock of a file (:func:`lock`).

    Attributes
    ----------
    filename : str
        The file.
    pid : int or None
        The holder's process id, as it recorded it in the lock file.
    lock_path : str
        The lock file.
    """

    pid: int | None = None
    lock_path: str | None = None


class _Refused(ValueError):
    """What the inspection of a file refuses (re-raised as InvalidFileError, naming it)."""


class FormatWarning(UserWarning):
    """A file of an older format was read (validated, but without the newer protections)."""


def check_path(path: Any, name: str = "path") -> Path:
    """``path`` as a Path to a file (not a directory), or a clear error naming ``name``."""
    if not isinstance(path, str | os.PathLike):
        raise TypeError(f"{name} must be a str or os.PathLike, got {type(path).__name__}")
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{name} {str(path)!r} is a directory; give a file name")
    return path


def _os_error(err: OSError, path: PathLike, what: str) -> OSError:
    """``err`` again, naming ``path`` (the errno and its class are kept)."""
    code = err.errno if err.errno is not None else errno.EIO
    return OSError(code, f"{err.strerror or err}{what}", str(path))  # the errno's subclass


# ---------------------------------------------------------------------------- JSON
def _json_depth(text: str) -> int:
    """Deepest nesting of ``[`` / ``{`` in a JSON text (strings skipped; may overcount)."""
    stripped = re.sub(r'"(?:[^"\\]|\\.)*"', '""', text)
    depth = deepest = 0
    for m in re.finditer(r"[\[\]{}]", stripped):
        depth += 1 if m.group() in "[{" else -1
        deepest = max(deepest, depth)
    return deepest


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"key {key!r} appears twice")
        out[key] = value
    return out


def parse_json(
    text: Any, what: str, *, max_chars: int = MAX_JSON_CHARS, max_depth: int = MAX_JSON_DEPTH
) -> Any:
    """Parse a JSON text read from a file, with a size and a nesting bound.

    Parameters
    ----------
    text : str
        The JSON text.
    what : str
        What it is, for the error message.
    max_chars, max_depth : int
        Longest text and deepest nesting of arrays and objects accepted.

    Returns
    -------
    Any
        The parsed value; ``NaN``, ``Infinity`` and repeated object keys are refused.
    """
    if not isinstance(text, str):
        raise TypeError(f"{what} must be a JSON string, got {type(text).__name__}")
    if len(text) > max_chars:
        raise ValueError(f"{what} is {len(text)} characters long, more than {max_chars}")
    depth = _json_depth(text)
    if depth > max_depth:
        raise ValueError(f"{what} nests {depth} levels deep, more than {max_depth}")
    try:
        return json.loads(text, parse_constant=_refuse_constant, object_pairs_hook=_unique_keys)
    except (ValueError, RecursionError) as err:
        raise ValueError(f"{what} is not valid JSON: {err}") from err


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
    """Invert :func:`params_to_json`: tagged Generators and DataArrays are rebuilt.

    A tagged value must be exactly ``{"__generator__": str}`` (checked by
    :func:`generator_from_state`) or ``{"__dataarray__": dict}`` of numeric data.
    """
    out = dict(params)
    for key, value in out.items():
        if isinstance(value, dict) and ("__generator__" in value or "__dataarray__" in value):
            out[key] = _tagged(value, str(key))
    return out


def _tagged(value: dict, key: str) -> Any:
    if len(value) != 1:
        raise ValueError(f"parameter {key!r}: a tagged value has exactly one key, got {value}")
    if "__generator__" in value:
        return generator_from_state(value["__generator__"])
    record = value["__dataarray__"]
    if not isinstance(record, dict):
        raise TypeError(f"parameter {key!r}: a DataArray record must be a mapping")
    try:
        da = xr.DataArray.from_dict(record)
    except (ValueError, TypeError, KeyError, IndexError) as err:
        raise ValueError(f"parameter {key!r} is not a DataArray record: {err}") from err
    if da.dtype.kind not in "iuf" or not np.isfinite(da.values).all():
        raise ValueError(f"parameter {key!r}: a DataArray parameter must hold finite numbers")
    return da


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


def decode_attrs(attrs: Mapping[str, Any], name: str = "attrs") -> dict[str, Any]:
    """Invert :func:`encode_attrs`: JSON-string attributes are parsed back (bounded).

    Parameters
    ----------
    attrs : Mapping[str, Any]
        Attributes as read.
    name : str
        What they belong to, for error messages.

    Returns
    -------
    dict
        The attributes, those listed in ``json_attrs`` parsed by :func:`parse_json`.
    """
    out = dict(attrs)
    encoded = out.pop(JSON_ATTRS, None)
    if encoded is None:
        return out
    keys = parse_json(encoded, f"{name}[{JSON_ATTRS!r}]")
    if not isinstance(keys, list) or not all(isinstance(k, str) for k in keys):
        raise ValueError(f"{name}[{JSON_ATTRS!r}] must be a JSON list of attribute names")
    if len(set(keys)) != len(keys):
        raise ValueError(f"{name}[{JSON_ATTRS!r}] lists an attribute twice")
    for key in keys:
        if key not in out:
            raise ValueError(f"{name}[{JSON_ATTRS!r}] names {key!r}, which is not an attribute")
        out[key] = parse_json(out[key], f"{name}[{key!r}]")
    return out


def _encode_dataset(ds: xr.Dataset, name: str) -> xr.Dataset:
    ds = ds.copy(deep=False)
    ds.attrs = encode_attrs(ds.attrs, f"{name}.attrs")
    for var, variable in ds.variables.items():
        variable.attrs = encode_attrs(variable.attrs, f"{name}[{var!r}].attrs")
    return ds


def _decode_dataset(ds: xr.Dataset, name: str) -> xr.Dataset:
    ds.attrs = decode_attrs(ds.attrs, f"{name}.attrs")
    for var, variable in ds.variables.items():
        variable.attrs = decode_attrs(variable.attrs, f"{name}[{var!r}].attrs")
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


def _uint(value: Any, bits: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{what} must be an int, got {type(value).__name__}")
    if not 0 <= value < 2**bits:
        raise ValueError(f"{what} must be in [0, 2**{bits}), got {value}")
    return value


def _uint_array(value: Any, n: int, bits: int, what: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != n:
        raise ValueError(f"{what} must be a list of {n} ints")
    dtype = np.uint32 if bits == 32 else np.uint64
    return np.array([_uint(v, bits, f"{what}[{i}]") for i, v in enumerate(value)], dtype=dtype)


def _exact_keys(record: Any, keys: Collection[str], what: str) -> dict:
    if not isinstance(record, dict):
        raise TypeError(f"{what} must be a JSON object, got {type(record).__name__}")
    if set(record) != set(keys):
        raise ValueError(f"{what} must have the keys {sorted(keys)}, got {sorted(record)}")
    return record


def _bit_state(parsed: Any) -> dict[str, Any]:
    """The state dict numpy expects for ``parsed["bit_generator"]``, checked field by field."""
    what = "the generator state"
    if not isinstance(parsed, dict):
        raise TypeError(f"{what} must be a JSON object, got {type(parsed).__name__}")
    kind = parsed.get("bit_generator")
    if kind not in BIT_GENERATORS:
        raise ValueError(f"{what} names the bit generator {kind!r}, not one of {BIT_GENERATORS}")
    if kind == "MT19937":
        _exact_keys(parsed, ("bit_generator", "state"), what)
        inner = _exact_keys(parsed["state"], ("key", "pos"), f"{what}['state']")
        return {
            "bit_generator": kind,
            "state": {
                "key": _uint_array(inner["key"], 624, 32, f"{what}['state']['key']"),
                "pos": check_int(inner["pos"], f"{what}['state']['pos']", 0, 624),
            },
        }
    extra = ("buffer", "buffer_pos") if kind == "Philox" else ()
    _exact_keys(parsed, ("bit_generator", "state", "has_uint32", "uinteger", *extra), what)
    out: dict[str, Any] = {
        "bit_generator": kind,
        "has_uint32": check_int(parsed["has_uint32"], f"{what}['has_uint32']", 0, 1),
        "uinteger": _uint(parsed["uinteger"], 32, f"{what}['uinteger']"),
    }
    sub = f"{what}['state']"
    if kind in ("PCG64", "PCG64DXSM"):
        inner = _exact_keys(parsed["state"], ("state", "inc"), sub)
        out["state"] = {k: _uint(inner[k], 128, f"{sub}[{k!r}]") for k in ("state", "inc")}
    elif kind == "SFC64":
        inner = _exact_keys(parsed["state"], ("state",), sub)
        out["state"] = {"state": _uint_array(inner["state"], 4, 64, f"{sub}['state']")}
    else:  # Philox
        inner = _exact_keys(parsed["state"], ("counter", "key"), sub)
        out["state"] = {
            "counter": _uint_array(inner["counter"], 4, 64, f"{sub}['counter']"),
            "key": _uint_array(inner["key"], 2, 64, f"{sub}['key']"),
        }
        out["buffer"] = _uint_array(parsed["buffer"], 4, 64, f"{what}['buffer']")
        out["buffer_pos"] = check_int(parsed["buffer_pos"], f"{what}['buffer_pos']", 0, 4)
    return out


def generator_from_state(state: str) -> np.random.Generator:
    """Rebuild the Generator of :func:`generator_state`; it continues the same stream.

    The JSON text is parsed with bounds (:func:`parse_json`) into exactly the state dict
    that numpy's bit generator expects: its name one of :data:`BIT_GENERATORS`, every key
    present and no other, every integer in its range, every array of its length.
    """
    if not isinstance(state, str):
        raise TypeError(f"state must be a JSON string, got {type(state).__name__}")
    try:
        parsed = parse_json(state, "the generator state")
        checked = _bit_state(parsed)
    except (ValueError, TypeError) as err:
        raise ValueError(f"state is not the JSON state of a numpy bit generator: {err}") from err
    bit = getattr(np.random, checked["bit_generator"])()
    try:
        bit.state = checked
    except (ValueError, TypeError, OverflowError) as err:
        raise ValueError(f"state is not a valid {checked['bit_generator']} state: {err}") from err
    return np.random.Generator(bit)


# ---------------------------------------------------------------------------- header
@dataclass(frozen=True)
class Header:
    """The 512-byte header of a checked file (see the module docstring for its layout)."""

    format: str
    format_version: int
    payload_bytes: int
    payload_sha256: str

    @classmethod
    def for_payload(cls, fmt: str, version: int, payload: bytes) -> Header:
        """The header of ``payload`` as a file of format ``fmt`` at ``version``."""
        if not isinstance(fmt, str) or not re.fullmatch(r"[A-Za-z0-9_.]{1,100}", fmt):
            raise ValueError(f"format must be a name of letters, digits, '_' and '.', got {fmt!r}")
        version = check_int(version, "format_version", 0, 999_999_999)
        return cls(fmt, version, len(payload), hashlib.sha256(payload).hexdigest())

    def to_bytes(self) -> bytes:
        """The header as its 512 bytes."""
        text = (
            f"format: {self.format}\nformat_version: {self.format_version}\n"
            f"payload_bytes: {self.payload_bytes}\npayload_sha256: {self.payload_sha256}\n"
        ).encode("ascii")
        block = MAGIC + text
        if len(block) > HEADER_SIZE:  # pragma: no cover - the fields are bounded
            raise ValueError("header fields too long")
        return block + b"\0" * (HEADER_SIZE - len(block))


def split_header(data: bytes, path: PathLike) -> tuple[Header | None, bytes]:
    """Verify the header of a file's bytes and return it with the payload.

    Parameters
    ----------
    data : bytes
        The whole file.
    path : str or os.PathLike
        The file, for the error messages.

    Returns
    -------
    (Header or None, bytes)
        The header and the verified HDF5 payload; ``(None, data)`` for an HDF5 file
        without a header (format_version 1).

    Raises
    ------
    InvalidFileError
        A header that is not exactly the one its values render, a payload of another
        length (truncated or extended) or another SHA-256, or bytes that are neither.
    """
    n = len(data)
    if data[: len(MAGIC)] == MAGIC:
        if n < HEADER_SIZE:
            raise InvalidFileError(
                path, f"truncated: {n} bytes, less than its {HEADER_SIZE}-byte header"
            )
        block = bytes(data[:HEADER_SIZE])
        m = _HEADER_RE.match(block, len(MAGIC))
        header = None
        if m:
            header = Header(m[1].decode(), int(m[2]), int(m[3]), m[4].decode())
        if header is None or header.to_bytes() != block:
            raise InvalidFileError(path, "corrupt header (bytes 0-511 are not a valid header)")
        payload = bytes(data[HEADER_SIZE:])
        if len(payload) != header.payload_bytes:
            what = "truncated" if len(payload) < header.payload_bytes else "extended"
            raise InvalidFileError(
                path,
                f"{what}: its header announces {header.payload_bytes} payload bytes, the file "
                f"holds {len(payload)}",
            )
        if hashlib.sha256(payload).hexdigest() != header.payload_sha256:
            raise InvalidFileError(
                path, "checksum mismatch: the payload's SHA-256 differs from its header's "
                "(the file is corrupt or was edited)"
            )  # fmt: skip
        return header, payload
    if data[: len(HDF5_SIGNATURE)] == HDF5_SIGNATURE:
        return None, bytes(data)
    if n < len(MAGIC) and MAGIC.startswith(bytes(data)):
        raise InvalidFileError(path, f"truncated: {n} bytes, inside its header")
    raise InvalidFileError(
        path, "not a bayes_featsel file: it starts with neither the bayes_featsel header nor "
        "the HDF5 signature"
    )  # fmt: skip


# ---------------------------------------------------------------------------- writing
def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):  # make the rename itself durable
        dir_fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def _folder(path: Path) -> Path:
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"path: folder {str(folder)!r} does not exist")
    return folder


_NOT_WRITTEN = " (it was not written; the previous file, if any, is intact)"


def _temporary_beside(path: PathLike) -> tuple[Path, Path, int, str]:
    """(path, its folder, fd, name) of a new temporary file beside ``path``."""
    path = check_path(path)
    folder = _folder(path)
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise _os_error(err, path, _NOT_WRITTEN) from err
    return path, folder, fd, tmp_name


def write_bytes(path: PathLike, data: bytes | bytearray | memoryview) -> Path:
    """Write ``data`` as the whole file ``path``, atomically, with plain os calls.

    The bytes go to a temporary file beside ``path`` (``os.write`` until all are written),
    which is flushed (``fsync``) and renamed onto ``path``; then the folder is flushed.

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its folder must exist.
    data : bytes-like
        The file's content.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OSError
        Any failure (a full disk: ``ENOSPC``; a file-size limit: ``EFBIG``), with the errno
        kept and ``filename`` the destination.  The temporary file is removed and ``path``
        is untouched.
    """
    path, folder, fd, tmp_name = _temporary_beside(path)
    try:
        try:
            view = memoryview(data).cast("B")
            while view:
                written = os.write(fd, view)
                if written <= 0:  # pragma: no cover - POSIX raises instead
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                view = view[written:]
            os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp_name, path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        if isinstance(err, OSError):
            raise _os_error(err, path, _NOT_WRITTEN) from err
        raise
    _fsync_folder(folder)
    return path


def write_atomic(path: PathLike, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it onto ``path``.

    The temporary file is flushed to disk (``fsync``) before ``os.replace``; if ``write``
    raises, it is removed and ``path`` is untouched.  (netCDF files are written with
    :func:`write_bytes` instead, so that no HDF5 call touches the disk.)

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
    path, folder, fd, tmp_name = _temporary_beside(path)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(err, OSError) and err.filename is None:
            raise _os_error(err, path, _NOT_WRITTEN) from err
        raise
    _fsync_folder(folder)
    return path


def remove_orphans(path: PathLike) -> list[Path]:
    """Delete the temporary files that killed writes of ``path`` left beside it.

    Only names of the form ``.<name>.XXXXXXXX.tmp`` (this module's temporary files of
    ``path`` itself) are removed; call it while no other process writes ``path``
    (under :func:`lock`).

    Parameters
    ----------
    path : str or os.PathLike
        The destination whose orphans to remove.

    Returns
    -------
    list of Path
        The files removed.
    """
    path = check_path(path)
    folder = path.parent if str(path.parent) else Path(".")
    pattern = re.compile(rf"\.{re.escape(path.name)}\.{_TMP_RANDOM}\.tmp")
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if pattern.fullmatch(name):
            tmp = folder / name
            with contextlib.suppress(OSError):
                if tmp.is_file() or tmp.is_symlink():
                    tmp.unlink()
                    removed.append(tmp)
    return removed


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
        prepared[key] = _encode_dataset(ds, f"groups[{group!r}]")
    root = prepared.pop("/", xr.Dataset())
    if attrs:
        merged = decode_attrs(root.attrs)
        merged.update(attrs)
        root.attrs = encode_attrs(merged, "attrs")
    buf = BytesIO()
    root.to_netcdf(buf, mode="w", engine=ENGINE, encoding=_encoding(root, complevel))
    for key in sorted(prepared):  # parents before children
        ds = prepared[key]
        ds.to_netcdf(buf, mode="a", group=key, engine=ENGINE, encoding=_encoding(ds, complevel))
    return buf.getvalue()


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


# ---------------------------------------------------------------------------- locking
def lock_path(path: PathLike) -> Path:
    """The sidecar lock file of ``path``: ``<path>.lock``."""
    path = Path(path)
    return path.with_name(path.name + ".lock")


def _holder(fd: int) -> int | None:
    with contextlib.suppress(OSError, ValueError):
        text = os.pread(fd, 32, 0).decode("ascii").strip()
        if text.isdigit():
            return int(text)
    return None


@contextlib.contextmanager
def lock(path: PathLike) -> Iterator[Path]:
    """Hold the advisory lock of ``path`` (one writer at a time), or fail at once.

    The lock is an exclusive ``fcntl.flock`` on the sidecar ``<path>.lock`` (created when
    missing, and left in place: removing it would race with the next holder), taken
    without waiting; the holder writes its pid into it.  The operating system releases the
    lock when the holder exits, however it exits.  Advisory: it binds only writers that
    take it (``run_online`` does); it may not work on network file systems.

    Parameters
    ----------
    path : str or os.PathLike
        The file to guard.

    Yields
    ------
    Path
        The lock file.

    Raises
    ------
    LockedError
        Another holder has it; the message names ``path`` and the holder's pid.
    OSError
        The lock file cannot be created (naming it).
    """
    path = check_path(path)
    sidecar = lock_path(path)
    if fcntl is None:  # pragma: no cover - Windows
        raise OSError(errno.ENOTSUP, "advisory locks need fcntl (POSIX)", str(sidecar))
    try:
        fd = os.open(sidecar, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as err:
        raise _os_error(err, sidecar, f" (cannot open the lock file of {str(path)!r})") from err
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise _os_error(err, sidecar, " (cannot lock it)") from err
            pid = _holder(fd)
            who = f"process {pid}" if pid is not None else "another process"
            locked = LockedError(
                errno.EWOULDBLOCK,
                f"in use: {who} holds its lock {str(sidecar)!r} (one writer at a time; "
                "wait for it to finish, or use another file)",
                str(path),
            )
            locked.pid, locked.lock_path = pid, str(sidecar)
            raise locked from None
        with contextlib.suppress(OSError):  # informational only: a full disk may refuse it
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        try:
            yield sidecar
        finally:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)  # still holding the lock: no stale pid for the next one
    finally:
        os.close(fd)  # releases the lock


# ---------------------------------------------------------------------------- reading
def read_bytes(path: PathLike) -> bytes:
    """The whole file, its size checked against the memory budget first (errors name it)."""
    path = check_path(path)
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            check_allocation(size, f"reading {str(path)!r}", "free memory, or raise the budget")
            return fh.read()
    except FileNotFoundError as err:
        raise FileNotFoundError(errno.ENOENT, "no such file", str(path)) from err
    except OSError as err:
        raise _os_error(err, path, " (cannot read it)") from err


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
                    raise _Refused(f"{where}: attribute 'dtype' is refused here")
            elif name == "coordinates" and strict:
                value = _attr_text(obj.attrs[name])
                if value is None or not set(value.split()) <= names:
                    raise _Refused(f"{where}: attribute 'coordinates' names missing variables")

    def visit(group: Any, where: str, depth: int) -> None:
        nonlocal total, count
        if depth > _MAX_GROUP_DEPTH:
            raise _Refused(f"groups nest more than {_MAX_GROUP_DEPTH} deep")
        names = set(group.keys())
        check_attrs(group, f"group {where!r}", names)
        for name in names:
            count += 1
            if count > _MAX_OBJECTS:
                raise _Refused(f"more than {_MAX_OBJECTS} objects")
            full = f"{where.rstrip('/')}/{name}"
            link = group.get(name, getlink=True)
            if isinstance(link, h5py.ExternalLink):
                raise _Refused(f"{full!r} is an external link (to {link.filename!r}): refused")
            if isinstance(link, h5py.SoftLink):
                raise _Refused(f"{full!r} is a soft link (to {link.path!r}): refused")
            if not isinstance(link, h5py.HardLink):
                raise _Refused(f"{full!r} is a {type(link).__name__}: refused")
            obj = group[name]
            if h5py.h5o.get_info(obj.id).rc != 1:
                raise _Refused(f"{full!r} is linked more than once: refused")
            if isinstance(obj, h5py.Group):
                visit(obj, full, depth + 1)
                continue
            if not isinstance(obj, h5py.Dataset):
                raise _Refused(f"{full!r} is a {type(obj).__name__}, not a group or dataset")
            if obj.is_virtual:
                raise _Refused(f"{full!r} is a virtual dataset: refused")
            if obj.external:
                files = sorted({str(e[0]) for e in obj.external})
                raise _Refused(f"{full!r} keeps its data in external file(s) {files}: refused")
            plist = obj.id.get_create_plist()
            filters = {plist.get_filter(i)[0] for i in range(plist.get_nfilters())}
            if not filters <= _FILTERS:
                raise _Refused(f"{full!r} uses HDF5 filter(s) {sorted(filters - _FILTERS)}")
            if not _data_dtype_ok(obj):
                raise _Refused(f"{full!r} holds data of type {obj.dtype}: refused")
            itemsize = 64 if obj.dtype.kind == "O" else obj.dtype.itemsize
            total += math.prod(obj.shape or ()) * itemsize
            check_attrs(obj, f"variable {full!r}", names)

    visit(h5, "/", 0)
    return total


def _open(payload: bytes, path: PathLike, *, strict: bool, legacy: bool) -> dict[str, xr.Dataset]:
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
            _refuse_cf(ds, key, legacy=legacy)
        out[key] = _decode_dataset(ds, f"group {key!r}")
    return out


def _refuse_cf(ds: xr.Dataset, key: str, *, legacy: bool) -> None:
    """Refuse the attributes that make a netCDF reader change the data (see _CF_DECODING)."""
    for name, var in ds.variables.items():
        where = f"group {key!r}, variable {name!r}"
        fill = var.attrs.get("_FillValue", None)
        if "_FillValue" in var.attrs and legacy and var.dtype.kind == "f":
            # format_version 1 files carry xarray's default _FillValue = NaN on floats,
            # which maps NaN to NaN: harmless, and dropped
            if np.ndim(fill) <= 1 and np.size(fill) == 1 and np.isnan(np.ravel(fill)[0]):
                var.attrs = {k: v for k, v in var.attrs.items() if k != "_FillValue"}
        bad = [a for a in _CF_DECODING if a in var.attrs]
        units = _attr_text(var.attrs.get("units"))
        if units is not None and " since " in units:
            bad.append("units")
        if bad:
            raise _Refused(
                f"{where}: attribute(s) {bad} refused (a netCDF reader would change the data)"
            )
    bad = [a for a in _CF_DECODING if a in ds.attrs]
    if bad:
        raise _Refused(f"group {key!r}: attribute(s) {bad} refused")


def _parse(payload: bytes, path: PathLike, *, strict: bool, legacy: bool) -> dict:
    try:
        return _open(payload, path, strict=strict, legacy=legacy)
    except (MemoryError, InvalidFileError):
        raise
    except _Refused as err:
        raise InvalidFileError(path, str(err)) from err
    except Exception as err:  # h5py, h5netcdf and xarray errors all name the file here
        raise InvalidFileError(path, f"{type(err).__name__}: {err}") from err


def load_groups(path: PathLike) -> dict[str, xr.Dataset]:
    """Read every group of a netCDF file into memory (the file is closed on return).

    The file is read into memory first; a checked file's header is verified
    (:func:`split_header`) and its structure inspected as :func:`load_checked` does.  Data
    are CF-decoded as xarray does by default (this reads any netCDF-4 file, e.g. the
    figures' ``figN.nc``); the selector and checkpoint readers use :func:`load_checked`.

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
    return _parse(payload, path, strict=False, legacy=False)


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
    header : Header or None
        Its verified header; None for a file without one (format_version 1).
    groups : dict[str, xr.Dataset]
        Every group, read with CF decoding off, JSON attributes decoded (bounded).
    """

    path: Path
    header: Header | None
    groups: dict[str, xr.Dataset]


def load_checked(path: PathLike, formats: Mapping[str, Collection[int]]) -> CheckedFile:
    """Read a checked file: verify its header, inspect its HDF5 structure, then parse it.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    formats : Mapping[str, Collection[int]]
        Format name → the versions with a header that the caller reads.  A file without a
        header is returned with ``header=None``: the caller checks that it is a
        format_version 1 file and validates it.

    Returns
    -------
    CheckedFile

    Raises
    ------
    InvalidFileError
        Corrupt, truncated, edited, of another format or version, or holding what is
        refused; the message names the file.
    FileNotFoundError, OSError
        The file cannot be read (naming it).
    """
    path = check_path(path)
    header, payload = split_header(read_bytes(path), path)
    if header is not None:
        if header.format not in formats:
            raise InvalidFileError(
                path, f"it is a {header.format!r} file, not one of {sorted(formats)}"
            )
        known = tuple(formats[header.format])
        if header.format_version not in known:
            raise InvalidFileError(
                path, f"format_version {header.format_version} is not one this version of "
                f"bayes_featsel reads ({', '.join(map(str, known))})"
            )  # fmt: skip
    groups = _parse(payload, path, strict=True, legacy=header is None)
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


# ---------------------------------------------------------------------------- allow-lists
def check_version(value: Any, known: Collection[int], where: str) -> int:
    """A format version: an integer (no float, no bool, no string) that is one of ``known``."""
    if isinstance(value, np.ndarray) and value.shape in ((), (1,)):
        value = value.reshape(()).item() if value.dtype.kind in "iu" else value
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise TypeError(f"{where}: format_version must be an integer, got {value!r}")
    if int(value) not in known:
        raise ValueError(
            f"{where} has format_version {int(value)}, this version reads "
            f"{', '.join(map(str, sorted(known)))}"
        )
    return int(value)


def check_format(
    attrs: Mapping[str, Any], fmt: str, version: int | Collection[int], what: str
) -> int:
    """Raise unless ``attrs`` name the format ``fmt`` at a known ``version``.

    Parameters
    ----------
    attrs : Mapping
        Attributes with ``format`` and ``format_version``.
    fmt : str
        The expected format name.
    version : int or collection of int
        The version, or the versions, read.
    what : str
        The thing read, for the error message.

    Returns
    -------
    int
        The version (an integer exactly: ``1.9`` and ``"1"`` are refused).
    """
    if attrs.get("format") != fmt:
        raise ValueError(f"{what} is not a {fmt} file (format {attrs.get('format')!r})")
    known = (version,) if isinstance(version, int) else tuple(version)
    return check_version(attrs.get("format_version"), known, what)


def _scalar(value: Any) -> Any:
    if isinstance(value, np.ndarray) and value.ndim <= 1 and value.size == 1:
        return value.reshape(()).item() if value.dtype.kind != "U" else str(value.reshape(()))
    return value


def attr_str(*, choices: Collection[str] | None = None, max_len: int = 10_000) -> Callable:
    """Validator of a string attribute (optionally one of ``choices``)."""

    def check(value: Any, where: str) -> str:
        value = _scalar(value)
        if not isinstance(value, str):
            raise TypeError(f"{where} must be a string, got {type(value).__name__}")
        if len(value) > max_len:
            raise ValueError(f"{where} is longer than {max_len} characters")
        if choices is not None and value not in choices:
            raise ValueError(f"{where} must be one of {sorted(choices)}, got {value!r}")
        return value

    return check


def attr_int(low: int | None = 0, high: int | None = None) -> Callable:
    """Validator of an integer attribute in ``[low, high]`` (kept as numpy int64)."""

    def check(value: Any, where: str) -> np.int64:
        value = _scalar(value)
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
            raise TypeError(f"{where} must be an integer, got {value!r}")
        return np.int64(check_int(int(value), where, low, high))

    return check


def attr_json(parse: Callable[[Any, str], Any]) -> Callable:
    """Validator of a JSON-string attribute: bounded parse, then ``parse(value, where)``."""

    def check(value: Any, where: str) -> Any:
        return parse(parse_json(_scalar(value), where), where)

    return check


def check_attrs(
    attrs: Mapping[str, Any],
    allowed: Mapping[str, Callable[[Any, str], Any]],
    where: str,
    *,
    optional: Collection[str] = (),
) -> dict[str, Any]:
    """Check attributes against an allow-list; return them as the validators return them.

    Parameters
    ----------
    attrs : Mapping
        The attributes read.
    allowed : Mapping[str, callable]
        Name → validator ``f(value, where) -> value``; every other name is refused.
    where : str
        What they belong to, for the messages.
    optional : collection of str
        Allowed names that may be missing (the others are required).

    Returns
    -------
    dict
    """
    unknown = sorted(set(attrs) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: attribute(s) {unknown} are not allowed")
    missing = sorted(set(allowed) - set(attrs) - set(optional))
    if missing:
        raise ValueError(f"{where}: attribute(s) {missing} are missing")
    return {k: allowed[k](v, f"{where}, attribute {k!r}") for k, v in attrs.items()}


@dataclass(frozen=True)
class Var:
    """What a variable of a checked group must be.

    Attributes
    ----------
    dims : tuple of str, or None
        Its dims, in order (None: the caller checks them).
    kinds : str
        numpy dtype kinds accepted (``"f"``, ``"i"``, ``"b"``, ``"U"``, ...).
    attrs : Mapping[str, callable]
        Its allowed attributes (validators, as in :func:`check_attrs`).
    optional : bool
        Whether it may be missing.
    itemsize : int or None
        Required itemsize for numeric kinds (8: float64 / int64).
    """

    dims: tuple[str, ...] | None
    kinds: str
    attrs: Mapping[str, Callable[[Any, str], Any]] = field(default_factory=dict)
    optional: bool = False
    itemsize: int | None = 8


def check_variables(
    ds: xr.Dataset, spec: Mapping[str, Var], where: str
) -> dict[str, xr.Variable]:
    """Check a group's variables (coords included) against ``spec``; return them.

    Every variable must be in ``spec`` and every non-optional one present, with its dims,
    dtype kind, itemsize and allowed attributes.  A ``coordinates`` attribute (how netCDF
    ties non-dimension coords to data) is dropped once it is known to name variables of
    the group.

    Returns
    -------
    dict[str, xr.Variable]
        Name → the variable, its attributes as the validators returned them.
    """
    present = dict(ds.variables)
    unknown = sorted(set(present) - set(spec), key=str)
    if unknown:
        raise ValueError(f"{where}: variable(s) {unknown} are not allowed")
    missing = sorted(n for n, s in spec.items() if not s.optional and n not in present)
    if missing:
        raise ValueError(f"{where}: variable(s) {missing} are missing")
    out: dict[str, xr.Variable] = {}
    for name, var in present.items():
        s = spec[name]
        at = f"{where}, variable {name!r}"
        if s.dims is not None and tuple(var.dims) != tuple(s.dims):
            raise ValueError(f"{at} has dims {tuple(var.dims)}, expected {tuple(s.dims)}")
        data = var.values
        if data.dtype.kind == "O" and "U" in s.kinds:
            if not all(isinstance(v, str) for v in data.ravel()):
                raise TypeError(f"{at} must hold strings")
            data = data.astype(str)
        if data.dtype.kind not in s.kinds:
            raise TypeError(f"{at} has dtype {data.dtype}, expected kind(s) {s.kinds!r}")
        if data.dtype.kind in "iuf" and s.itemsize and data.dtype.itemsize != s.itemsize:
            raise TypeError(f"{at} has dtype {data.dtype}, expected {s.itemsize}-byte values")
        attrs = dict(var.attrs)
        coords = attrs.pop("coordinates", None)
        if coords is not None:
            if not isinstance(coords, str) or not set(coords.split()) <= set(present):
                raise ValueError(f"{at}: attribute 'coordinates' names missing variables")
        checked = check_attrs(attrs, s.attrs, at, optional=tuple(s.attrs))
        out[name] = xr.Variable(var.dims, data, checked)
    return out
