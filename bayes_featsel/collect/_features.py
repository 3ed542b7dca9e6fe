"""The collector's feature encoder: feature values → integer codes, checked at every step."""

from __future__ import annotations

import sys
from collections.abc import Callable, Hashable, Mapping
from typing import Any

import numpy as np

from bayes_featsel._validate import check_labels

#: Bytes a new value costs in its table (dict entry and list slot), besides the value itself.
_ENTRY_BYTES = 100


class _Encoder:
    """Feature values → integer codes, discovered or declared, checked at every step."""

    def __init__(
        self, declared: Mapping[Hashable, list], charge: Callable[[int], None] | None = None
    ):
        self.declared = declared
        self.names: list[Hashable] | None = None
        self.tables: list[dict] = []
        self.charge = charge  # told the bytes of every new value (the budget's ledger)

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
        for f, table, fixed in zip(self.names, self.tables, self.fixed, strict=True):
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
                if fixed:
                    raise ValueError(
                        f"feature_fn: feature {f!r} returned the value {value!r}, which values= "
                        f"does not declare (declared: {list(table)})"
                    )
                code = table[value] = len(table)
                if self.charge is not None:
                    self.charge(_ENTRY_BYTES + sys.getsizeof(value))
            codes.append(code)
        return codes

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
