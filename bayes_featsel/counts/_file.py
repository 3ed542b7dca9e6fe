r"""SparseCounts files, and the one validator of the SparseCounts layout.

:meth:`SparseCounts.to_dataset` lays counts out as ``codes`` (entry, feature), ``rows``
(entry, action), with a ``task`` dim ``task_index`` (entry) and the coord ``task``, the
coords ``feature``, ``action`` and ``values_<j>`` (the labels of feature j), and the
attributes ``sparse_counts`` (1) and ``n_features``.  :func:`read_sparse` checks a Dataset of
that layout as user input; every reader of it goes through it: :meth:`SparseCounts.load`
and :meth:`SparseCounts.from_dataset`, a saved :class:`~bayes_featsel.PooledPrior`'s levels,
and a saved selector's counts and per-task counts (:mod:`bayes_featsel.online.checkpoint`).

A SparseCounts file (format ``bayes_featsel.SparseCounts``, :data:`FORMAT_VERSION`) is a
checked file of :mod:`bayes_featsel.io` (the 512-byte header with the payload's SHA-256,
read with CF decoding off): its root group holds the layout above with the attributes
``format``, ``format_version``, ``sparse_counts``, ``n_features``, ``task_dim`` (1 when the
counts have a ``task`` dim) and ``provenance`` (JSON: the counts' ``attrs``), and nothing
else.  Its specification is ``docs/file_format.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.io import schema
from bayes_featsel.io.json import record_json

__all__ = ["FORMAT", "FORMAT_VERSION", "LABEL_KINDS", "load", "read_labels", "read_sparse",
           "save"]  # fmt: skip

#: ``format`` of a file written by :meth:`SparseCounts.to_netcdf`.
FORMAT = "bayes_featsel.SparseCounts"
#: The version written and read (the first with the checksummed header).
FORMAT_VERSION = 1
#: numpy dtype kinds a dim's labels may be stored as.
LABEL_KINDS = "Uiufb"

#: What a file without the header is, and how to read one.
_HEADERLESS = (
    "a plain netCDF file, such as SparseCounts.to_netcdf wrote before its files had the "
    "header: read one with xarray.open_dataset and SparseCounts.from_dataset, then save it "
    "again"
)


def read_labels(var: xr.Variable, where: str) -> list:
    """The labels of one dim as read from a file: finite, distinct (Python scalars)."""
    labels = var.values.tolist()
    if var.dtype.kind == "f" and not np.isfinite(var.values).all():
        raise ValueError(f"{where}: labels must be finite")
    if len(set(labels)) != len(labels):
        raise ValueError(f"{where}: labels repeat ({labels})")
    return labels


def read_sparse(
    ds: xr.Dataset,
    where: str,
    *,
    attrs: Mapping[str, Callable[[Any, str], Any]] | None = None,
    names: Sequence[str] | None = None,
    task: bool | None = None,
    task_kinds: str = "Uiuf",
) -> SparseCounts:
    """A Dataset of the :meth:`SparseCounts.to_dataset` layout, validated as user input.

    Parameters
    ----------
    ds : xr.Dataset
        The group read.
    where : str
        What it is (``"group '/selector/task_counts'"``), for the messages.
    attrs : Mapping[str, callable], optional
        The attributes allowed besides ``sparse_counts`` and ``n_features`` (validators, as
        in :func:`~bayes_featsel.io.schema.check_attrs`; each required).  None: every other
        attribute is provenance, kept in ``.attrs`` (an in-memory Dataset of ``to_dataset``).
    names : sequence of str, optional
        The features the counts must have, in order.
    task : bool, optional
        Whether the counts have a ``task`` dim (True: required; False: refused).  None: as
        ``ds`` says, ``task_index`` and the coord ``task`` going together.
    task_kinds : str
        numpy dtype kinds the ``task`` labels may have.

    Returns
    -------
    SparseCounts
        With ``attrs`` the provenance (``attrs=None``) or the checked attributes.

    Raises
    ------
    ValueError, TypeError
        An attribute or a variable missing, unknown, of another dtype or dims; features not
        distinct (or not ``names``); labels that repeat or are NaN; codes outside their
        feature's labels; counts NaN, infinite or negative; task indices outside the task
        labels; two entries of one context (and task).  The message starts with ``where``.
    """
    structural: dict[str, Callable[[Any, str], Any]] = {
        "sparse_counts": schema.attr_int(1, 1),
        "n_features": (
            schema.attr_int(0) if names is None else schema.attr_int(len(names), len(names))
        ),
    }
    if attrs is None:
        if "sparse_counts" not in ds.attrs:
            raise ValueError(
                f"{where} is not a SparseCounts Dataset (no attribute 'sparse_counts')"
            )
        provenance = {k: v for k, v in ds.attrs.items() if k not in structural}
        given = {k: ds.attrs[k] for k in structural if k in ds.attrs}
        checked = schema.check_attrs(given, structural, where)
    else:
        checked = schema.check_attrs(ds.attrs, {**structural, **attrs}, where)
        provenance = {k: v for k, v in checked.items() if k not in structural}
    n_features = int(checked["n_features"])
    if task is None:
        task = "task" in ds.variables or "task_index" in ds.variables
    spec: dict[str, schema.Var] = {
        "codes": schema.Var(("entry", "feature"), "i"),
        "rows": schema.Var(("entry", "action"), "f"),
        "feature": schema.Var(("feature",), "U" if n_features else "Uf", itemsize=None),
        "action": schema.Var(("action",), LABEL_KINDS, itemsize=None),
    }
    if task:
        spec["task_index"] = schema.Var(("entry",), "i")
        numeric = set(task_kinds) <= set("iuf")  # 8-byte numbers, as the layout writes them
        spec["task"] = schema.Var(("task",), task_kinds, itemsize=8 if numeric else None)
    for j in range(n_features):
        spec[f"values_{j}"] = schema.Var((f"values_{j}",), LABEL_KINDS, itemsize=None)
    v = schema.check_variables(ds, spec, where)
    features = v["feature"].values.tolist()
    if names is not None and features != list(names):
        raise ValueError(f"{where}: the features {features} are not the counts' {list(names)}")
    if len(set(features)) != len(features) or len(features) != n_features:
        raise ValueError(f"{where}: {n_features} distinct features expected, got {features}")
    values = {
        f: read_labels(v[f"values_{j}"], f"{where}, coord 'values_{j}'")
        for j, f in enumerate(features)
    }
    actions = read_labels(v["action"], f"{where}, coord 'action'")
    tasks = read_labels(v["task"], f"{where}, coord 'task'") if task else None
    codes = v["codes"].values
    try:
        out = SparseCounts(
            codes, v["rows"].values, values, actions,
            tasks=v["task_index"].values if task else None,
            task_labels=tasks, attrs=provenance,
        )  # fmt: skip
    except (ValueError, TypeError) as err:  # codes, counts, labels or task indices
        raise type(err)(f"{where}: {err}") from err
    if out.n_observed != codes.shape[0]:
        raise ValueError(f"{where}: entries repeat a context" + (" and task" if task else ""))
    return out


# --------------------------------------------------------------------------- files
def _provenance(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise TypeError(f"{where} must be a JSON object, got {type(value).__name__}")
    return value


#: The attributes of a SparseCounts file's root group besides the layout's own.
_FILE_ATTRS: dict[str, Callable[[Any, str], Any]] = {
    "format": schema.attr_str(choices=(FORMAT,)),
    "format_version": lambda value, at: schema.check_version(value, FORMAT_VERSION, at),
    "task_dim": schema.attr_int(0, 1),
    "provenance": schema.attr_json(_provenance),
}


def save(counts: SparseCounts, path: io.PathLike) -> Any:
    """Write ``counts`` as a checked SparseCounts file (``SparseCounts.to_netcdf``)."""
    provenance = record_json(counts.attrs, "counts.attrs")
    ds = counts.to_dataset()
    ds.attrs = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "sparse_counts": 1,
        "n_features": len(counts.features),
        "task_dim": int("task" in counts.dims),
        "provenance": provenance,
    }
    return io.save_groups(path, {"/": ds}, format_name=FORMAT, format_version=FORMAT_VERSION)


def load(path: io.PathLike) -> SparseCounts:
    """Read a SparseCounts file (``SparseCounts.load``), every part checked as user input."""
    path = io.check_path(path)
    checked = io.load_checked(path, {FORMAT: FORMAT_VERSION}, headerless=_HEADERLESS)
    with io.netcdf.invalid_file(path):
        ds = checked.root("a SparseCounts file")
        where = "the root group"
        task_at = f"{where}, attribute 'task_dim'"
        task_dim = schema.attr_int(0, 1)(ds.attrs.get("task_dim", 0), task_at)
        out = read_sparse(ds, where, attrs=_FILE_ATTRS, task=bool(task_dim))
        out.attrs = dict(out.attrs["provenance"])
    return out
