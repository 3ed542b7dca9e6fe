r"""Sparse count tensors: only the observed contexts of α, for feature sets no dense array holds.

The paper's φ4 has 4⁹·3 configurations and a 5×5 neighbourhood has 4²⁵·3 (over 2⁵⁰): a dense
``(K_1, …, K_F, |A|)`` array cannot be allocated, but the contexts a set of policies visits are
few.  :class:`SparseCounts` stores, for each observed context (and task, when there is a
``task`` dim), its row of action counts n_i·, and carries the same labels as a dense count
``xr.DataArray``: ``dims``, ``coords``, ``sizes``, named sums over features, ``sel`` on feature
values, ``transpose``, addition, pickling and a netCDF round trip.

Context keys are packed into as many unsigned 64-bit words as the features need
(:mod:`bayes_featsel._kernels.keys`: each feature takes ⌈log₂ K_f⌉ bits and never straddles
two words), so ∏K_f may pass 2⁶³.  Rows are kept sorted by key, lexicographic over the words,
which is the dense array's row-major order: dense counts reduce to the same keys and rows
(:func:`bayes_featsel.counts._table.as_table`), so the kernels see the rows in the same order
and seeded draws agree with the dense path's.  Equal keys are merged by a sort and a sum of
each run of equal keys (:func:`~bayes_featsel._kernels.keys.merge`).

``count_actions(..., sparse=True)`` makes this form, and ``marginalise``, ``keep``,
``prior_table`` (for ε-QPAP), ``conditional_entropy``, ``posterior_entropy``,
``feature_importance``, ``select_features`` and the online selector accept it (plug-in,
per-context posterior and evidence; the joint model over every cell is refused), giving the
dense path's numbers.  ``action_prior`` gives θ of the observed contexts as sparse rows.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._kernels.keys import find, merge, pack_codes, plan_words
from bayes_featsel._kernels.keys import unpack as _unpack
from bayes_featsel.memory import check_allocation

__all__ = ["SparseCounts", "pack_codes", "plan_words"]


# ------------------------------------------------------------------------------ the class
class SparseCounts:
    """Action counts α over the observed contexts only, with the labels of dense counts.

    Parameters
    ----------
    codes : np.ndarray
        ``(n, F)`` integer code of each feature at each entry (an index into that feature's
        labels); entries may repeat (they are added up).
    rows : np.ndarray
        ``(n, |A|)`` counts of each entry.
    values : Mapping[str, Sequence]
        Feature → value labels, in dim order (K_f = its length).
    actions : Sequence
        Action labels.
    tasks : np.ndarray, optional
        ``(n,)`` index of each entry's task into ``task_labels``; with it the counts carry a
        ``task`` dim.
    task_labels : Sequence, optional
        Labels of the ``task`` dim.
    attrs : Mapping, optional
        Provenance (as a count DataArray's attrs).

    Attributes
    ----------
    keys : np.ndarray
        ``(m, n_words)`` uint64 packed context keys, sorted (with a task dim: sorted by
        context, then task: the task index is the last key word).
    rows : np.ndarray
        ``(m, |A|)`` float64 counts of each observed (context[, task]).
    """

    def __init__(
        self,
        codes: np.ndarray,
        rows: np.ndarray,
        values: Mapping[Hashable, Sequence],
        actions: Sequence,
        *,
        tasks: np.ndarray | None = None,
        task_labels: Sequence | None = None,
        attrs: Mapping[str, Any] | None = None,
    ):
        self._values = {f: list(v) for f, v in values.items()}
        self._actions = list(actions)
        if not self._actions:
            raise ValueError("actions: counts need at least one action")
        for f, labels in self._values.items():
            if not labels:
                raise ValueError(f"values[{f!r}] is empty: a feature needs at least one value")
        codes = np.asarray(codes)
        rows = np.asarray(rows, dtype=np.float64)
        n_features = len(self._values)
        if codes.ndim != 2 or codes.shape[1] != n_features:
            raise ValueError(
                f"codes must be (n, {n_features}) (one column per feature), got {codes.shape}"
            )
        if rows.shape != (codes.shape[0], len(self._actions)):
            raise ValueError(
                f"rows must be (n, {len(self._actions)}) = (entries, actions), got {rows.shape}"
            )
        if codes.size and codes.dtype.kind not in "iu":
            raise TypeError(f"codes must be integers, got dtype {codes.dtype}")
        for j, (f, labels) in enumerate(self._values.items()):
            col = codes[:, j]
            if col.size and (col.min() < 0 or col.max() >= len(labels)):
                raise ValueError(
                    f"codes of feature {f!r} must be in [0, {len(labels)}), "
                    f"got {int(col.min())}..{int(col.max())}"
                )
        if rows.size and not np.isfinite(rows).all():
            raise ValueError("rows contain NaN or infinite counts")
        if rows.size and rows.min() < 0:
            raise ValueError("rows contain negative counts")
        from bayes_featsel._validate import check_labels

        for f, labels in self._values.items():
            self._values[f] = check_labels(labels, f"values[{f!r}]")
        self._actions = check_labels(self._actions, "actions")
        self._task_labels = None
        if tasks is not None:  # distinct and never NaN, as any dim's labels
            given = [] if task_labels is None else task_labels
            self._task_labels = check_labels(given, "task_labels")
        keys = pack_codes(codes, self.cardinalities)
        if tasks is not None:
            tasks = np.asarray(tasks)
            if tasks.shape != (codes.shape[0],) or (tasks.size and tasks.dtype.kind not in "iu"):
                raise ValueError(f"tasks must be (n,) integer task indices, got {tasks.shape}")
            if tasks.size and (tasks.min() < 0 or tasks.max() >= len(self._task_labels)):
                raise ValueError("tasks must index task_labels")
            keys = np.column_stack([keys, tasks.astype(np.uint64)])
        self.keys, self.rows = merge(keys, rows)
        self.attrs: dict[str, Any] = dict(attrs or {})

    # -------------------------------------------------------------- construction helpers
    @classmethod
    def _from_parts(cls, keys, rows, values, actions, task_labels, attrs) -> SparseCounts:
        out = cls.__new__(cls)
        out._values = {f: list(v) for f, v in values.items()}
        out._actions = list(actions)
        out._task_labels = None if task_labels is None else list(task_labels)
        out.keys, out.rows = merge(keys, rows)
        out.attrs = dict(attrs)
        return out

    def with_rows(self, rows: np.ndarray, attrs: Mapping[str, Any] | None = None) -> SparseCounts:
        """The same contexts (and labels) holding other rows, e.g. θ of each context."""
        rows = np.asarray(rows, dtype=np.float64)
        if rows.shape != self.rows.shape:
            raise ValueError(f"rows must have shape {self.rows.shape}, got {rows.shape}")
        out = SparseCounts.__new__(SparseCounts)
        out._values, out._actions = self._values, self._actions
        out._task_labels = self._task_labels
        out.keys, out.rows = self.keys, rows
        out.attrs = dict(self.attrs if attrs is None else attrs)
        return out

    @classmethod
    def from_dataarray(cls, counts: xr.DataArray) -> SparseCounts:
        """The observed contexts of a dense count DataArray (dims features…, action[, task])."""
        if not isinstance(counts, xr.DataArray) or "action" not in counts.dims:
            raise TypeError("counts must be an xarray.DataArray with an 'action' dim")
        features = [d for d in counts.dims if d not in ("action", "task")]
        has_task = "task" in counts.dims
        order = (["task"] if has_task else []) + features + ["action"]
        arr = counts.transpose(*order).values.astype(np.float64)
        n_actions = arr.shape[-1]
        flat = arr.reshape(-1, n_actions)
        nz = np.flatnonzero(flat.sum(axis=1) > 0)
        lead = arr.shape[:-1]
        idx = np.column_stack(np.unravel_index(nz, lead)) if lead else np.zeros((1, 0), int)
        values = {f: _labels(counts, f) for f in features}
        tasks = idx[:, 0] if has_task else None
        codes = idx[:, 1:] if has_task else idx
        return cls(
            codes.reshape(len(nz), len(features)), flat[nz], values, _labels(counts, "action"),
            tasks=tasks, task_labels=_labels(counts, "task") if has_task else None,
            attrs=counts.attrs,
        )  # fmt: skip

    # ------------------------------------------------------------------ labelled surface
    @property
    def features(self) -> list[Hashable]:
        """The feature dims, in order."""
        return list(self._values)

    @property
    def cardinalities(self) -> list[int]:
        """K_f of each feature."""
        return [len(v) for v in self._values.values()]

    @property
    def dims(self) -> tuple[Hashable, ...]:
        """``("task", *features, "action")`` with a task dim, else ``(*features, "action")``."""
        lead = ("task",) if self._task_labels is not None else ()
        return (*lead, *self._values, "action")

    def _labels(self) -> dict[Hashable, list]:
        """Dim → its labels, in the order of :attr:`dims` (the stored lists, not copies).

        Returns
        -------
        dict
            ``task`` (with a task dim), each feature, then ``action``.
        """
        lead = {"task": self._task_labels} if self._task_labels is not None else {}
        return lead | self._values | {"action": self._actions}

    @property
    def sizes(self) -> dict[Hashable, int]:
        """Dim → length, as ``xr.DataArray.sizes``."""
        return {d: len(v) for d, v in self._labels().items()}

    @property
    def shape(self) -> tuple[int, ...]:
        """The dense shape (which may not fit in memory)."""
        return tuple(self.sizes.values())

    @property
    def coords(self) -> dict[Hashable, list]:
        """Dim → labels."""
        return {d: list(v) for d, v in self._labels().items()}

    @property
    def n_observed(self) -> int:
        """Stored entries: observed contexts (× tasks, with a task dim)."""
        return int(self.rows.shape[0])

    @property
    def n_contexts(self) -> int:
        """∏K_f, observed or not (a Python int: it may pass 2⁶³)."""
        return math.prod(self.cardinalities)

    def codes(self) -> np.ndarray:
        """``(m, F)`` feature codes of each stored entry."""
        n = len(self._values)
        words = self.keys[:, :-1] if self._task_labels is not None else self.keys
        return _unpack(words, self.cardinalities) if n else np.zeros((len(self.keys), 0), int)

    def task_index(self) -> np.ndarray:
        """``(m,)`` task index of each entry (a task dim is required)."""
        if self._task_labels is None:
            raise ValueError("these counts have no 'task' dim")
        return self.keys[:, -1].astype(np.int64)

    def lookup(self, codes: np.ndarray) -> np.ndarray:
        """The count rows of the given contexts (zeros where a context was never observed).

        Parameters
        ----------
        codes : np.ndarray
            ``(n, F)`` feature codes, columns in the order of :attr:`features`.

        Returns
        -------
        np.ndarray
            ``(n, |A|)`` float64.
        """
        if self._task_labels is not None:
            raise ValueError("lookup needs counts without a 'task' dim: sum('task') first")
        codes = np.asarray(codes)
        if codes.ndim != 2 or codes.shape[1] != len(self._values):
            raise ValueError(
                f"codes must be (n, {len(self._values)}) (one column per feature), "
                f"got {codes.shape}"
            )
        out = np.zeros((codes.shape[0], len(self._actions)))
        if not self.n_observed or not codes.shape[0]:
            return out
        at, found = find(self.keys, pack_codes(codes, self.cardinalities))
        out[found] = self.rows[at[found]]
        return out

    def __repr__(self) -> str:
        sizes = ", ".join(f"{d}: {n}" for d, n in self.sizes.items())
        return (
            f"<SparseCounts ({sizes})>  {self.n_observed} observed of "
            f"{self.n_contexts:,} contexts, total {self.rows.sum():g}"
        )

    # ---------------------------------------------------------------------- operations
    def _check_dims(self, dims: Iterable[Hashable]) -> list[Hashable]:
        dims = [dims] if isinstance(dims, str) or not isinstance(dims, Iterable) else list(dims)
        unknown = [d for d in dims if d not in self.dims]
        if unknown:
            raise ValueError(f"dim: unknown dim(s) {unknown}; the counts have {list(self.dims)}")
        return dims

    def sum(self, dim: Hashable | Iterable[Hashable]) -> SparseCounts:
        """Sum out features (marginalise) and/or ``task``; ``action`` cannot be summed here."""
        dims = self._check_dims(dim)
        if "action" in dims:
            raise ValueError("dim: summing out 'action' leaves no counts; use .rows.sum(1)")
        keep = [f for f in self._values if f not in dims]
        codes = self.codes()
        index = [self.features.index(f) for f in keep]
        values = {f: self._values[f] for f in keep}
        task_labels = self._task_labels if "task" not in dims else None
        keys = pack_codes(codes[:, index], [len(values[f]) for f in keep])
        if task_labels is not None:
            keys = np.column_stack([keys, self.keys[:, -1]])
        return SparseCounts._from_parts(
            keys, self.rows, values, self._actions, task_labels, self.attrs
        )

    def transpose(self, *dims: Hashable) -> SparseCounts:
        """Reorder the feature dims (``task`` and ``action`` keep their places)."""
        features = [d for d in dims if d not in ("task", "action")]
        if sorted(map(str, features)) != sorted(map(str, self.features)) or len(features) != len(
            self.features
        ):
            raise ValueError(
                f"transpose needs every feature once: got {list(dims)}, features are "
                f"{self.features}"
            )
        codes = self.codes()[:, [self.features.index(f) for f in features]]
        values = {f: self._values[f] for f in features}
        keys = pack_codes(codes, [len(values[f]) for f in features])
        if self._task_labels is not None:
            keys = np.column_stack([keys, self.keys[:, -1]])
        return SparseCounts._from_parts(
            keys, self.rows, values, self._actions, self._task_labels, self.attrs
        )

    def sel(self, **indexers: Any) -> SparseCounts:
        """Select feature (or task) values by label: a scalar drops the dim, a list keeps it."""
        out = self
        for dim, label in indexers.items():
            out = out._sel_one(dim, label)
        return out

    def _sel_one(self, dim: Hashable, label: Any) -> SparseCounts:
        self._check_dims([dim])
        if dim == "action":
            raise ValueError("sel: select actions on the rows, not through sel")
        scalar = isinstance(label, str) or not isinstance(label, Iterable)
        wanted = [label] if scalar else list(label)
        labels = self.coords[dim]
        missing = [w for w in wanted if w not in labels]
        if missing:
            raise KeyError(f"{dim}: labels {missing} not in {labels}")
        positions = [labels.index(w) for w in wanted]
        if dim == "task":
            column = self.task_index()
        else:
            column = self.codes()[:, self.features.index(dim)]
        remap = np.full(len(labels), -1, dtype=np.int64)
        remap[positions] = np.arange(len(positions))
        mask = remap[column] >= 0
        codes = self.codes()[mask]
        rows = self.rows[mask]
        tasks = self.task_index()[mask] if self._task_labels is not None else None
        values = dict(self._values)
        task_labels = self._task_labels
        if dim == "task":
            tasks = remap[tasks]
            task_labels = None if scalar else wanted
            if scalar:
                tasks = None
        else:
            j = self.features.index(dim)
            if scalar:
                codes = np.delete(codes, j, axis=1)
                values.pop(dim)
            else:
                codes[:, j] = remap[codes[:, j]]
                values[dim] = wanted
        return SparseCounts(
            codes, rows, values, self._actions, tasks=tasks, task_labels=task_labels,
            attrs=self.attrs,
        )  # fmt: skip

    def __add__(self, other: Any) -> SparseCounts:
        """Add counts with the same features, labels and actions (tasks are united)."""
        if not isinstance(other, SparseCounts):
            return NotImplemented
        if list(self._values.items()) != list(other._values.items()) or (
            self._actions != other._actions
        ):
            raise ValueError("counts to add must have the same features, labels and actions")
        if (self._task_labels is None) != (other._task_labels is None):
            raise ValueError("counts to add must both have a 'task' dim, or neither")
        codes = np.concatenate([self.codes(), other.codes()])
        rows = np.concatenate([self.rows, other.rows])
        attrs = dict(self.attrs)
        if self._task_labels is None:
            return SparseCounts(codes, rows, self._values, self._actions, attrs=attrs)
        labels = list(self._task_labels) + [
            t for t in other._task_labels if t not in self._task_labels
        ]
        their = np.array([labels.index(t) for t in other._task_labels], dtype=np.int64)
        tasks = np.concatenate(
            [self.task_index(), their[other.task_index()] if other.n_observed else []]
        ).astype(np.int64)
        return SparseCounts(
            codes, rows, self._values, self._actions, tasks=tasks, task_labels=labels,
            attrs=attrs,
        )  # fmt: skip

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SparseCounts):
            return NotImplemented
        return (
            list(self._values.items()) == list(other._values.items())
            and self._actions == other._actions
            and self._task_labels == other._task_labels
            and np.array_equal(self.keys, other.keys)
            and np.array_equal(self.rows, other.rows)
        )

    __hash__ = None  # mutable attrs, like a DataArray

    def to_dataarray(self) -> xr.DataArray:
        """The dense count DataArray (refused by the memory guard where it does not fit)."""
        shape = self.shape
        check_allocation(
            math.prod(shape) * 8, f"dense counts {shape} float64",
            "keep the sparse form, or keep() fewer features first",
        )  # fmt: skip
        dense = np.zeros(shape)
        index = [self.codes()[:, j] for j in range(len(self._values))]
        if self._task_labels is not None:
            index = [self.task_index(), *index]
        if self.n_observed and index:
            np.add.at(dense, tuple(index), self.rows)
        elif self.n_observed:  # no feature and no task dim: one context holds everything
            dense += self.rows.sum(axis=0)
        return xr.DataArray(dense, dims=self.dims, coords=self.coords, attrs=dict(self.attrs))

    # ----------------------------------------------------------------------- netCDF
    def to_dataset(self) -> xr.Dataset:
        """A netCDF-ready Dataset: codes (entry, feature), rows (entry, action), labels."""
        data = {
            "codes": (("entry", "feature"), self.codes()),
            "rows": (("entry", "action"), self.rows),
        }
        if self._task_labels is not None:
            data["task_index"] = (("entry",), self.task_index())
        coords: dict[str, Any] = {
            "feature": [str(f) for f in self.features],
            "action": list(self._actions),
        }
        if self._task_labels is not None:
            coords["task"] = list(self._task_labels)
        for j, (_, labels) in enumerate(self._values.items()):
            coords[f"values_{j}"] = labels
        ds = xr.Dataset(data, coords=coords)
        ds.attrs = {**self.attrs, "sparse_counts": 1, "n_features": len(self._values)}
        return ds

    @classmethod
    def from_dataset(cls, ds: xr.Dataset) -> SparseCounts:
        """Invert :meth:`to_dataset`, every variable and label checked as user input.

        Attributes other than ``sparse_counts`` and ``n_features`` are the counts' ``attrs``.

        Raises
        ------
        ValueError, TypeError
            A Dataset of another layout (a variable missing or of another dtype or dims, a
            ``task`` coord without ``task_index`` or the reverse), labels that repeat or are
            NaN, codes outside their labels, counts NaN, infinite or negative.
        """
        from bayes_featsel.counts._file import read_sparse

        if not isinstance(ds, xr.Dataset):
            raise TypeError(f"ds must be an xarray.Dataset, got {type(ds).__name__}")
        return read_sparse(ds, "ds")

    def to_netcdf(self, path: Any) -> None:
        """Write to a checked netCDF file atomically (``docs/file_format.md``).

        The file is written whole in memory, behind a header holding its SHA-256
        (:func:`bayes_featsel.io.save_groups`); ``attrs`` are saved as JSON.
        """
        from bayes_featsel.counts._file import save

        save(self, path)

    @classmethod
    def load(cls, path: Any) -> SparseCounts:
        """Read a file written by :meth:`to_netcdf`, checked as user input.

        Only a regular file is read; its header and checksum are verified before any byte
        is parsed, it is read with CF decoding off, and every attribute, variable and label
        is checked (:meth:`from_dataset`'s checks, ``task_index`` required exactly when the
        file says the counts have a ``task`` dim).

        Raises
        ------
        bayes_featsel.io.InvalidFileError
            A corrupt, truncated, edited or foreign file, or one without the header (a
            plain netCDF file: read it with ``xarray.open_dataset`` and
            :meth:`from_dataset`); the message names the file.
        FileNotFoundError, OSError
            The file cannot be read (naming it).
        """
        from bayes_featsel.counts._file import load

        return load(path)


def as_sparse(counts: Any) -> SparseCounts:
    """Counts as observed (context[, task]) entries: SparseCounts as they are, dense reduced.

    Raises
    ------
    TypeError
        For anything but a count DataArray or SparseCounts.
    """
    if isinstance(counts, SparseCounts):
        return counts
    if not isinstance(counts, xr.DataArray):
        raise TypeError(
            "counts must be an xarray.DataArray or a SparseCounts with an 'action' dim, got "
            f"{type(counts).__name__}"
        )
    from bayes_featsel._validate import check_counts

    return SparseCounts.from_dataarray(check_counts(counts))


def _labels(counts: xr.DataArray, dim: Hashable) -> list:
    if dim in counts.coords:
        return [v.item() if hasattr(v, "item") else v for v in counts[dim].values]
    return list(range(counts.sizes[dim]))
