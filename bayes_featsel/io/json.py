"""Bounded JSON, netCDF-friendly attributes, parameters and numpy generators' states.

Attributes are made netCDF-friendly on the way out: a value that netCDF cannot hold as it
is (``None``, a ``bool``, a dict, a list or tuple, a numpy array) is written as a JSON
string, and the attribute ``json_attrs`` lists those names so that reading decodes them
back.  Every JSON text is parsed with a size and a nesting bound (:func:`parse_json`).

A numpy ``Generator``'s state (PCG64 holds 128-bit integers, which netCDF integers cannot)
travels as the JSON string of ``rng.bit_generator.state``: see :func:`generator_state`.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Collection, Mapping
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice, check_int

__all__ = [
    "BIT_GENERATORS",
    "JSON_ATTRS",
    "MAX_JSON_CHARS",
    "MAX_JSON_DEPTH",
    "decode_attrs",
    "encode_attrs",
    "generator_from_state",
    "generator_state",
    "params_from_json",
    "params_to_json",
    "parse_json",
    "record_json",
    "to_json",
]

#: Name of the attribute that lists the attributes stored as JSON strings.
JSON_ATTRS = "json_attrs"

#: Bounds of every JSON text read from a file.
MAX_JSON_CHARS = 1_000_000
MAX_JSON_DEPTH = 32

#: Bit generators whose state a file may hold (numpy's own).
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")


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


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)  # 'nan', 'inf', '-inf'
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def record_json(record: Mapping[str, Any], what: str, *, default: Any = None) -> str:
    """The JSON text of a record of provenance, as :func:`parse_json` reads it back.

    Parameters
    ----------
    record : Mapping
        Values of JSON types, numpy scalars and arrays, nested mappings and sequences.
    what : str
        What it is, for the error message.
    default : callable, optional
        Turns a value of any other type into a JSON one (``str``, say); without it such a
        value is a ``TypeError``.

    Returns
    -------
    str
        A JSON object; a non-finite float is written as the string ``"nan"``, ``"inf"`` or
        ``"-inf"`` (JSON has no such number, and :func:`parse_json` refuses ``NaN``).
    """
    if not isinstance(record, Mapping):
        raise TypeError(f"{what} must be a mapping, got {type(record).__name__}")
    try:
        plain = json.loads(json.dumps(to_json(record), default=default))
        return json.dumps(_finite(plain), allow_nan=False)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{what} cannot be saved as JSON: {err}") from err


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


def encode_dataset(ds: xr.Dataset, name: str) -> xr.Dataset:
    ds = ds.copy(deep=False)
    ds.attrs = encode_attrs(ds.attrs, f"{name}.attrs")
    for var, variable in ds.variables.items():
        variable.attrs = encode_attrs(variable.attrs, f"{name}[{var!r}].attrs")
    return ds


def decode_dataset(ds: xr.Dataset, name: str) -> xr.Dataset:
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
