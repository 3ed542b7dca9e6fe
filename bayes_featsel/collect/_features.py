"""The collector's feature encoder: feature values → integer codes, checked at every step.

A feature's value labels are discovered from what ``feature_fn`` returns, or declared by
``values=``.  Python counts ``True == 1 == 1.0 == np.int64(1)`` as one dict key, so a table of
labels alone would merge them, as whichever came first.  The encoder refuses that whatever
the order: a ``bool`` value is always refused (``TypeError``: a bool is not a label), and a
value equal to a label of another kind (``1.0`` where ``1`` came first, or the other way) is
refused (``ValueError`` naming the feature and both values).  Numbers of one kind merge as
Python compares them (``1`` and ``np.int64(1)`` are one label).
"""

from __future__ import annotations

import numbers
import sys
from collections.abc import Callable, Hashable, Mapping
from typing import Any

import numpy as np

from bayes_featsel._validate import _one_label, check_labels

#: Bytes a new value costs in its table (dict entry and list slot), besides the value itself.
_ENTRY_BYTES = 100


def _kind(x: Any) -> str:
    """The kind of a label: ``"bool"``, ``"str"``, ``"int"``, ``"float"`` or the type's name."""
    if isinstance(x, bool | np.bool_):
        return "bool"
    if isinstance(x, str):
        return "str"
    if isinstance(x, numbers.Integral):
        return "int"
    if isinstance(x, numbers.Real):
        return "float"
    return type(x).__name__


def _bool_error(f: Hashable, value: Any, equal: Any = None, declared: bool = False) -> TypeError:
    where = "values= declares" if declared else "it returned before"
    merged = (
        f", equal in Python to the value {equal!r} {where} (it would be counted as that value)"
        if equal is not None
        else ""
    )
    return TypeError(
        f"feature_fn: values of feature {f!r}: the value {value!r} is a bool{merged}; labels "
        "must be strings or numbers (bool is not a number here: use 0/1 or strings)"
    )


class _Encoder:
    """Feature values → integer codes, discovered or declared, checked at every step."""

    def __init__(
        self, declared: Mapping[Hashable, list], charge: Callable[[int], None] | None = None
    ):
        self.declared = declared
        self.names: list[Hashable] | None = None
        self.tables: list[dict] = []
        self.keys: list[list] = []  # each table's labels, by code
        self.charge = charge

    def start(self, row: Mapping) -> None:
        names = list(row)
        if not names:
            raise ValueError("feature_fn returned no features; it must return at least one")
        check_labels(names, "feature_fn: feature names")
        extra = [f for f in self.declared if f not in row]
        if extra:
            raise ValueError(
                f"values declares feature(s) {extra} that feature_fn does not return "
                f"(it returns {names})"
            )
        self.names = names
        self.tables = [
            {v: i for i, v in enumerate(self.declared[f])} if f in self.declared else {}
            for f in names
        ]
        self.keys = [list(table) for table in self.tables]
        self.fixed = [f in self.declared for f in names]

    def encode(self, row: Any) -> list[int]:
        if not isinstance(row, Mapping):
            raise TypeError(
                f"feature_fn must return a mapping feature name -> value, got "
                f"{type(row).__name__}"
            )
        if self.names is None:
            self.start(row)
        if len(row) != len(self.names):
            self._wrong_names(row)
        codes = []
        for f, table, keys, fixed in zip(
            self.names, self.tables, self.keys, self.fixed, strict=True
        ):
            try:
                value = row[f]
            except KeyError:
                self._wrong_names(row)
            try:
                code = table.get(value)
            except TypeError:
                raise TypeError(
                    f"feature_fn: feature {f!r} returned the unhashable value {value!r} "
                    f"({type(value).__name__}); a feature's values must be discrete labels "
                    "(strings or numbers)"
                ) from None
            if code is None:
                code = self._new(f, value, table, keys, fixed)
            elif type(keys[code]) is not type(value):
                self._check_kind(f, value, keys[code], fixed)
            codes.append(code)
        return codes

    def _new(self, f: Hashable, value: Any, table: dict, keys: list, fixed: bool) -> int:
        """The code of a value no label equals: refused if declared or not a label."""
        if isinstance(value, bool | np.bool_):
            raise _bool_error(f, value)
        if fixed:
            raise ValueError(
                f"feature_fn: feature {f!r} returned the value {value!r}, which values= "
                f"does not declare (declared: {keys})"
            )
        _one_label(value, f"feature_fn: values of feature {f!r}")  # None, NaN, a tuple …
        code = table[value] = len(keys)
        keys.append(value)
        if self.charge is not None:
            self.charge(_ENTRY_BYTES + sys.getsizeof(value))
        return code

    @staticmethod
    def _check_kind(f: Hashable, value: Any, label: Any, fixed: bool) -> None:
        """Refuse a value equal to a label of another kind (``True`` or ``1.0`` for ``1``)."""
        kind, label_kind = _kind(value), _kind(label)
        if kind == "bool":
            raise _bool_error(f, value, label, fixed)
        if kind != label_kind:
            where = "values= declares" if fixed else "it returned before"
            raise ValueError(
                f"feature_fn: feature {f!r} returned the value {value!r} ({kind}), equal in "
                f"Python to the value {label!r} ({label_kind}) {where}; equal values of "
                "different kinds would share one label, as whichever came first: return "
                "one kind for each value"
            )

    def _wrong_names(self, row: Mapping) -> None:
        missing = [f for f in self.names if f not in row]
        extra = [f for f in row if f not in self.names]
        raise ValueError(
            f"feature_fn must return the same features at every step: missing {missing}, "
            f"extra {extra} (the first step gave {self.names})"
        )

    def labels(self) -> tuple[dict[Hashable, list], list[np.ndarray | None]]:
        """The value labels of every feature and, for discovered ones, the code remapping."""
        out, remaps = {}, []
        for f, table, fixed in zip(self.names, self.tables, self.fixed, strict=True):
            seen = list(table)  # order of first appearance
            if fixed:
                out[f], remap = seen, None
            else:
                try:
                    ordered = sorted(seen)
                except TypeError:
                    ordered = seen
                position = {v: i for i, v in enumerate(ordered)}
                remap = np.array([position[v] for v in seen], dtype=np.int64)
                out[f] = ordered
            out[f] = check_labels(out[f], f"feature_fn: values of feature {f!r}")
            remaps.append(remap)
        return out, remaps


def _declared_values(values: Any) -> dict[Hashable, list]:
    if values is None:
        return {}
    if not isinstance(values, Mapping):
        raise TypeError(f"values must map feature -> labels, got {type(values).__name__}")
    out = {}
    for f, labels in values.items():
        labels = check_labels(labels, f"values[{f!r}]")
        if not labels:
            raise ValueError(f"values[{f!r}] is empty; a feature needs at least one value")
        out[f] = labels
    return out
