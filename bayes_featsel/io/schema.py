"""Allow-lists of what a checked file's groups, variables and attributes may hold."""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int, check_real
from bayes_featsel.io.json import parse_json

__all__ = [
    "Var",
    "attr_float",
    "attr_int",
    "attr_json",
    "attr_str",
    "check_attrs",
    "check_format",
    "check_variables",
    "check_version",
    "scalar",
]


def check_version(value: Any, supported: int, where: str) -> int:
    """A format version: an integer (no float, no bool, no string) equal to ``supported``."""
    if isinstance(value, np.ndarray) and value.shape in ((), (1,)):
        value = value.reshape(()).item() if value.dtype.kind in "iu" else value
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise TypeError(f"{where}: format_version must be an integer, got {value!r}")
    if int(value) != supported:
        raise ValueError(
            f"{where} has format_version {int(value)}; this version of bayes_featsel reads "
            f"format_version {supported} only"
        )
    return int(value)


def check_format(attrs: Mapping[str, Any], fmt: str, version: int, what: str) -> int:
    """Raise unless ``attrs`` name the format ``fmt`` at ``version``.

    Parameters
    ----------
    attrs : Mapping
        Attributes with ``format`` and ``format_version``.
    fmt : str
        The expected format name.
    version : int
        The version read (the current one).
    what : str
        The thing read, for the error message.

    Returns
    -------
    int
        The version (an integer exactly: ``1.9`` and ``"1"`` are refused).
    """
    if attrs.get("format") != fmt:
        raise ValueError(f"{what} is not a {fmt} file (format {attrs.get('format')!r})")
    return check_version(attrs.get("format_version"), version, what)


def scalar(value: Any) -> Any:
    """A one-element array read from a file as its Python scalar (other values as they are)."""
    if isinstance(value, np.ndarray) and value.ndim <= 1 and value.size == 1:
        return value.reshape(()).item() if value.dtype.kind != "U" else str(value.reshape(()))
    return value


def attr_str(*, choices: Collection[str] | None = None, max_len: int = 10_000) -> Callable:
    """Validator of a string attribute (optionally one of ``choices``)."""

    def check(value: Any, where: str) -> str:
        value = scalar(value)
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
        value = scalar(value)
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
            raise TypeError(f"{where} must be an integer, got {value!r}")
        return np.int64(check_int(int(value), where, low, high))

    return check


def attr_float(low: float | None = None, high: float | None = None) -> Callable:
    """Validator of a finite float attribute in ``[low, high]`` (kept as numpy float64).

    An integer is refused: an attribute written as a float reads back as one.
    """

    def check(value: Any, where: str) -> np.float64:
        value = scalar(value)
        if not isinstance(value, float | np.floating) or np.dtype(type(value)).itemsize != 8:
            raise TypeError(f"{where} must be a float64, got {value!r}")
        return np.float64(check_real(float(value), where, low, high))

    return check


def attr_json(parse: Callable[[Any, str], Any]) -> Callable:
    """Validator of a JSON-string attribute: bounded parse, then ``parse(value, where)``."""

    def check(value: Any, where: str) -> Any:
        return parse(parse_json(scalar(value), where), where)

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
