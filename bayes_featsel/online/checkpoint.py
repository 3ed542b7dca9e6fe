r"""Saving and loading the online selector: its netCDF groups, written and validated.

The selector's whole state (counts, per-task counts, history, parameters and random state)
saves to one netCDF file, encoded in memory and written atomically through
:mod:`bayes_featsel.io`, behind a header with its SHA-256; loading it verifies the checksum
first and validates every group, variable and attribute as user input.
``OnlineFeatureSelector.to_groups``, ``from_groups``, ``save`` and ``load`` are these
functions; a run checkpoint (:mod:`bayes_featsel.online.run_file`) holds the same groups
below its root.

Layout (format ``bayes_featsel.OnlineFeatureSelector``, :data:`FORMAT_VERSION`; the whole
specification is ``docs/file_format.md``): group :data:`GROUP` (attributes ``format``,
``format_version``, ``params`` (JSON), ``n_tasks``, ``rng_state`` (JSON) once fitted), and
once fitted ``GROUP/counts``, ``GROUP/history``
(:func:`bayes_featsel.online.history.read_history` validates it; it holds the criterion of
``rule="bayes"``) and ``GROUP/task_counts``: the per-task counts over observed contexts
(:meth:`~bayes_featsel.SparseCounts.to_dataset`: ``codes`` (entry, feature), ``rows``
(entry, action), ``task_index`` (entry), the labels, attributes ``sparse_counts``,
``n_features``, ``n_policies``), one task per ``partial_fit`` (1…t), summing to the
counts.  Only this version is read: a file of another version is refused, naming both.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel._validate import check_counts
from bayes_featsel.counts._count import labels_of, to_dataset
from bayes_featsel.counts._file import read_labels, read_sparse
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.counts._table import as_table
from bayes_featsel.io import schema
from bayes_featsel.online.history import is_real, read_history, real_or_list

__all__ = [
    "CONTAINERS",
    "FORMAT",
    "FORMAT_VERSION",
    "GROUP",
    "PARAM_TYPES",
    "STATE_GROUPS",
    "load",
    "read_selector",
    "save",
    "to_groups",
]

#: ``format`` attribute of a saved selector's group (and the format of a selector file).
FORMAT = "bayes_featsel.OnlineFeatureSelector"
#: The version written and read: a checked file (the 512-byte header with the payload's
#: SHA-256, :mod:`bayes_featsel.io`) whose history holds the criterion and which holds the
#: per-task counts over observed contexts (module docstring).
FORMAT_VERSION = 3
#: Formats of the files that hold a selector group: a selector file and a run checkpoint.
CONTAINERS = (FORMAT, "bayes_featsel.run_online")
#: Group of a netCDF file that holds a selector (its counts and history below it).
GROUP = "selector"


# --------------------------------------------------------------------------- writing
def to_groups(selector: Any, group: str = GROUP) -> dict[str, xr.Dataset]:
    """The selector's state as netCDF groups (``OnlineFeatureSelector.to_groups``)."""
    fitted = selector.is_fitted
    attrs: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "params": json.dumps(io.params_to_json(selector.get_params())),
        "n_tasks": np.int64(selector.n_tasks_ if fitted else 0),
    }
    if fitted:
        attrs["rng_state"] = io.generator_state(selector.rng_)
    groups = {group: xr.Dataset(attrs=attrs)}
    if fitted:
        counts = selector.counts_
        groups[f"{group}/counts"] = to_dataset(counts)
        groups[f"{group}/history"] = selector.history_
        task_counts = getattr(selector, "task_counts_", None)
        if task_counts is not None:
            groups[f"{group}/task_counts"] = task_counts.to_dataset()
    return groups


def save(selector: Any, path: io.PathLike) -> Any:
    """Write the selector's groups as a checked file (``OnlineFeatureSelector.save``)."""
    return io.save_groups(
        path, to_groups(selector), format_name=FORMAT, format_version=FORMAT_VERSION
    )


# --------------------------------------------------------------------------- reading files
def load(cls: type, path: io.PathLike) -> Any:
    """Load a selector file or a run checkpoint's selector (``OnlineFeatureSelector.load``)."""
    path = io.check_path(path)
    checked = io.load_checked(path, dict.fromkeys(CONTAINERS, FORMAT_VERSION))
    with io.netcdf.invalid_file(path):
        if checked.header.format == FORMAT:
            _check_selector_file(checked.groups)
        return cls.from_groups(checked.groups)


def _check_selector_file(groups: Mapping[str, xr.Dataset]) -> None:
    """A selector file holds an empty root group and the selector's groups, nothing else."""
    key = "/" + GROUP
    other = sorted(k for k in groups if k != "/" and k != key and not k.startswith(key + "/"))
    if other:
        raise ValueError(f"group(s) {other} are not allowed in a selector file")
    root = groups.get("/")
    if root is not None and (root.attrs or root.variables):
        raise ValueError(
            f"the root group of a selector file holds nothing; it has attributes "
            f"{sorted(root.attrs)} and variables {sorted(map(str, root.variables))}"
        )


# --------------------------------------------------------------------------- parameters
def _tagged(value: Any, tag: str) -> bool:
    return isinstance(value, dict) and set(value) == {tag}


#: What each constructor parameter may be in a file (JSON types; tagged values are rebuilt
#: by io.params_from_json, which checks them), as scikit-learn declares
#: ``_parameter_constraints``.  A parameter without an entry is any JSON value that
#: io.params_from_json rebuilds; as for every parameter, its value is validated when it is
#: used (``partial_fit``).
PARAM_TYPES: dict[str, tuple[str, Any]] = {
    "rule": ("a string or a number", lambda v: isinstance(v, str) or is_real(v)),
    "method": ("null or a string", lambda v: v is None or isinstance(v, str)),
    "model": ("a string", lambda v: isinstance(v, str)),
    "prior": (
        "null, a number, a list of numbers or a DataArray",
        lambda v: v is None or real_or_list(v) or _tagged(v, "__dataarray__"),
    ),
    "draws": ("an integer", lambda v: isinstance(v, int) and not isinstance(v, bool)),
    "hdi_prob": ("a number", is_real),
    "base": ("a number", is_real),
    "theta_prior": (
        "a number, a list of numbers, a DataArray or 'pooled'",
        lambda v: v == "pooled" or real_or_list(v) or _tagged(v, "__dataarray__"),
    ),
    "seed": (
        "null, an integer or a generator",
        lambda v: (
            v is None
            or (isinstance(v, int) and not isinstance(v, bool))
            or _tagged(v, "__generator__")
        ),
    ),
}


def _params_record(names: list[str]) -> Any:
    """A validator of the JSON record of the parameters ``names``: every one, of its type."""

    def check(record: Any, where: str) -> dict[str, Any]:
        if not isinstance(record, dict):
            raise TypeError(f"{where} must be a JSON object, got {type(record).__name__}")
        if set(record) != set(names):
            raise ValueError(
                f"{where} must name exactly the parameters {names}; got {sorted(record)}"
            )
        for name in names:
            if name in PARAM_TYPES:
                kind, ok = PARAM_TYPES[name]
                if not ok(record[name]):
                    raise TypeError(
                        f"{where}: parameter {name!r} must be {kind}, got {record[name]!r}"
                    )
        return io.params_from_json(record)

    return check


# --------------------------------------------------------------------------- counts
def _read_counts(ds: xr.Dataset, where: str) -> xr.DataArray:
    """A count tensor group (variable ``counts`` and its coords), validated as user input."""
    if "counts" not in ds.variables:
        raise ValueError(f"{where}: no variable 'counts'")
    dims = tuple(str(d) for d in ds.variables["counts"].dims)
    if not dims or dims[-1] != "action" or "action" in dims[:-1]:
        raise ValueError(f"{where}: counts must have dims (*features, 'action'), got {dims}")
    spec: dict[str, schema.Var] = {
        "counts": schema.Var(dims, "f", {"n_policies": schema.attr_int(0)}),
        **{d: schema.Var((d,), "Uiufb", itemsize=None) for d in dims},
    }
    if ds.attrs:
        raise ValueError(f"{where}: attribute(s) {sorted(ds.attrs)} are not allowed")
    variables = schema.check_variables(ds, spec, where)
    coords = {d: (d, read_labels(variables[d], f"{where}, coord {d!r}")) for d in dims}
    counts = variables["counts"]
    out = xr.DataArray(counts.values, dims=dims, coords=coords, attrs=dict(counts.attrs))
    out.coords["action"].attrs = dict(variables["action"].attrs)
    return check_counts(out, f"{where}, variable 'counts'")


def _check_tasks(tasks: np.ndarray, n: int, where: str) -> None:
    if tasks.tolist() != list(range(1, n + 1)):
        raise ValueError(
            f"{where}: the tasks must be 1..{n} (one per task seen), got {tasks.tolist()}"
        )


def _read_sparse(
    ds: xr.Dataset, where: str, n_policies: int, *, names: list[str] | None = None,
    tasks: int | None = None,
) -> SparseCounts:
    """A :meth:`~bayes_featsel.SparseCounts.to_dataset` group, validated as user input.

    The layout's own checks (:func:`bayes_featsel.counts._file.read_sparse`: every variable,
    label, code and count; no entry twice), the attribute ``n_policies`` equal to
    ``n_policies`` and no other; with ``tasks``: a ``task`` dim whose labels are 1..tasks.
    ``names``: the features it must have, in order.
    """
    out = read_sparse(
        ds, where, attrs={"n_policies": schema.attr_int(n_policies, n_policies)}, names=names,
        task=tasks is not None, task_kinds="i",
    )  # fmt: skip
    if tasks is not None:
        _check_tasks(np.asarray(out.coords["task"]), tasks, where)
    out.attrs = {"n_policies": n_policies}
    return out


def _read_sparse_counts(ds: xr.Dataset, n_tasks: int, where: str) -> SparseCounts:
    """The counts of a selector past ``DENSE_MAX_CELLS``, over their observed contexts."""
    return _read_sparse(ds, where, n_tasks)


def _read_task_counts(ds: xr.Dataset, selector: Any, where: str) -> SparseCounts:
    """The per-task counts over observed contexts, as ``task_counts_``.

    The layout of :meth:`~bayes_featsel.SparseCounts.to_dataset` (see :func:`_read_sparse`)
    with a ``task`` dim.  The features, their labels and the actions are the counts' own, in
    order; the tasks are 1..n_tasks_, each holding counts; and they sum over the tasks to
    the counts (dense, or sparse past ``DENSE_MAX_CELLS``).
    """
    counts = selector.counts_
    n = int(selector.n_tasks_)
    fdims = list(counts.dims[:-1])
    names = [str(d) for d in fdims]
    per_task = _read_sparse(ds, where, n, names=names, tasks=n)
    for f in fdims:
        if per_task.coords[str(f)] != labels_of(counts, f):
            raise ValueError(f"{where}: the labels of {f!r} are not those of the counts")
    if per_task.coords["action"] != labels_of(counts, "action"):
        raise ValueError(f"{where}: the actions are not those of the counts")
    if np.unique(per_task.task_index()).size != n:
        raise ValueError(f"{where}: every task must hold counts (one per partial_fit)")
    # both forms reduce to one table of observed contexts, keyed alike
    total, table = per_task.sum("task"), as_table(counts, checked=True).table
    same = np.array_equal(total.keys, table.keys) and np.array_equal(total.rows, table.rows)
    if not same:
        raise ValueError(f"{where}: the per-task counts do not sum to the counts")
    # the counts' own labels (not the file's equal copies), as the other groups use
    return per_task


#: The groups below the selector's group that a fitted selector holds besides ``counts``
#: and ``history``, each read by its validator into an attribute of the selector: a new
#: kind of state is one function and one line here, never free-form content.
STATE_GROUPS: dict[str, tuple[str, Any]] = {
    "task_counts": ("task_counts_", _read_task_counts),
}


# --------------------------------------------------------------------------- the selector
def read_selector(
    cls: type, groups: Mapping[str, xr.Dataset], group: str, version: int | None
) -> Any:
    """Validate a selector's groups and rebuild it (``OnlineFeatureSelector.from_groups``)."""
    if not isinstance(groups, Mapping):
        raise TypeError(f"groups must map group paths to Datasets, got {type(groups).__name__}")
    if not isinstance(group, str):
        raise TypeError(f"group must be a str, got {type(group).__name__}")
    if version is not None:
        schema.check_version(version, FORMAT_VERSION, "version")
    key = "/" + group.strip("/")
    groups = {("/" + str(k).strip("/")): v for k, v in groups.items()}
    if key not in groups:
        raise ValueError(f"no selector group {key!r} in the file; groups: {sorted(groups)}")
    where = f"group {key!r}"
    ds = groups[key]
    if ds.variables:
        raise ValueError(f"{where} holds no variables, got {sorted(map(str, ds.variables))}")
    attrs = schema.check_attrs(
        ds.attrs,
        {
            "format": schema.attr_str(choices=(FORMAT,)),
            "format_version": lambda value, at: schema.check_version(value, FORMAT_VERSION, at),
            "params": schema.attr_json(_params_record(cls._get_param_names())),
            "n_tasks": schema.attr_int(0),
            "rng_state": lambda value, at: io.generator_from_state(schema.scalar(value)),
        },
        where,
        optional=("rng_state",),
    )
    n_tasks = int(attrs["n_tasks"])
    below = {k[len(key) + 1 :] for k in groups if k.startswith(key + "/")}
    required = {"counts", "history", *STATE_GROUPS} if n_tasks else set()
    unknown = sorted(below - required)
    if unknown:
        raise ValueError(f"{where}: group(s) {unknown} are not allowed below it")
    missing = sorted(required - below)
    if missing:
        raise ValueError(
            f"{where}: group(s) {missing} are missing: a fitted selector of format_version "
            f"{FORMAT_VERSION} holds the groups {sorted(required)} below it (n_tasks="
            f"{n_tasks}); the file is corrupt or was edited"
        )
    if n_tasks and "rng_state" not in attrs:
        raise ValueError(f"{where}: attribute 'rng_state' is missing (n_tasks={n_tasks})")
    if not n_tasks and "rng_state" in attrs:
        raise ValueError(f"{where}: an unfitted selector has no 'rng_state'")
    selector = cls(**attrs["params"])
    if not n_tasks:
        return selector
    counts_group = groups[f"{key}/counts"]
    if "sparse_counts" in counts_group.attrs:  # past DENSE_MAX_CELLS: observed contexts only
        counts = _read_sparse_counts(counts_group, n_tasks, f"group {key + '/counts'!r}")
    else:
        counts = _read_counts(counts_group, f"group {key + '/counts'!r}")
    if int(counts.attrs.get("n_policies", -1)) != n_tasks:
        raise ValueError(
            f"group {key + '/counts'!r}: n_policies {counts.attrs.get('n_policies')} is not "
            f"n_tasks {n_tasks}"
        )
    history = read_history(
        groups[f"{key}/history"], counts, n_tasks, f"group {key + '/history'!r}"
    )
    selector._set_state(counts, history, attrs["rng_state"], None)
    for name in sorted(STATE_GROUPS):
        attribute, read = STATE_GROUPS[name]
        value = read(groups[f"{key}/{name}"], selector, f"group {key + '/' + name!r}")
        setattr(selector, attribute, value)
    return selector
