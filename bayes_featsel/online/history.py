r"""The online selector's history: one row per task, built, appended and read back.

What a row holds (:func:`history_row`) and what a stored history must hold
(:func:`read_history`) live side by side, so that a new per-task value is added to both at
once.  The rows are those of ``OnlineFeatureSelector.history_``: dim ``task`` (1…t, as in
the paper) over ``feature``, with ``selected``, ``delta``, optional ``delta_sd``, and per
task ``omega`` (the threshold ω the rule returned), ``H_full``, ``n_configurations``,
``storage_fraction`` and the criterion of ``rule="bayes"`` (:class:`Criterion`:
``criterion``, ``criterion_se``, ``criterion_name``; NaN, NaN, ``"none"`` for the other
rules), and per task and feature the posterior inclusion probability ``inclusion`` of
``rule="bayes"``'s search (NaN for the other rules; histories written before it have none).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from bayes_featsel._validate import feature_dims
from bayes_featsel.counts._count import is_counts
from bayes_featsel.io.schema import Var, attr_int, attr_str, check_attrs, check_variables, scalar
from bayes_featsel.selection.select import Selection

__all__ = [
    "CRITERIA",
    "NO_CRITERION",
    "Criterion",
    "append_row",
    "history_row",
    "n_configurations",
    "read_history",
]

#: ``criterion_name`` values: the scores ``rule="bayes"`` selects by (the task-level
#: predictive, the state-level fNML; ``"evidence"``, BDeu's, in histories written before it)
#: and ``"none"`` (other rules).
CRITERIA: tuple[str, ...] = ("predictive", "fnml", "evidence", "none")


class Criterion(NamedTuple):
    """What ``rule="bayes"`` selected by, after one task (a history row's criterion).

    ``name`` is ``"predictive"`` (from the second task on: the mean over tasks of the
    leave-one-task-out log predictive of the selected set, :func:`~bayes_featsel.task_predictive`,
    which is the search's score at its stop), ``"fnml"`` (with one task: the search's score at
    its stop, the state-level fNML of the selected set; ``"evidence"`` in histories written
    when the state-level score was BDeu's, the log evidence of the selected set relative to the
    full set), or ``"none"`` (other rules).  ``se`` is the standard error over tasks of the
    predictive (NaN for the state-level scores).  Both in nats.
    """

    name: str
    value: float
    se: float


#: The criterion of rules that have none.
NO_CRITERION = Criterion("none", math.nan, math.nan)


def n_configurations(
    counts: xr.DataArray, features: Hashable | Iterable[Hashable] | None = None
) -> int:
    r"""Number of observation configurations ∏_f K_f of a feature set (the paper's storage).

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Count tensor α; K_f is the length of its dim ``f``.
    features : str or list of str, optional
        The kept features (default: every feature dim of ``counts``).  No feature gives 1
        (one context).

    Returns
    -------
    int
        :math:`\prod_{f} K_f`, e.g. 4⁹·3 = 786432 for the ten factory features and 4⁴ = 256
        for the four N/S/E/W neighbours (0.033 % of it, paper Section V-C).
    """
    if not is_counts(counts):
        raise TypeError(
            f"counts must be an xarray.DataArray or SparseCounts, got {type(counts).__name__}"
        )
    present = feature_dims(counts)
    if features is None:
        features = present
    elif isinstance(features, str) or not isinstance(features, Iterable):
        features = [features]
    features = list(features)
    unknown = [f for f in features if f not in present]
    if unknown:
        raise ValueError(f"features: unknown feature(s) {unknown}; counts has {present}")
    return math.prod(int(counts.sizes[f]) for f in features)


_VAR_ATTRS: dict[str, dict[str, str]] = {
    "selected": {"description": "feature kept in phi^t after task t (Algorithm 3, line 7)"},
    "delta": {"description": "importance Delta_f = H(A|Phi-f) - H(A|Phi) (Algorithm 2)"},
    "delta_sd": {"description": "posterior sd of Delta_f"},
    "omega": {"description": "selection threshold omega"},
    "H_full": {"description": "H(A|Phi_full) (the fine log evidence for method='evidence')"},
    "criterion": {
        "description": "score of rule='bayes' at its stop: mean leave-one-task-out log "
        "predictive of the selected set (criterion_name 'predictive') or its log evidence "
        "relative to the full set ('evidence'); NaN for other rules",
        "units": "nats",
    },
    "criterion_se": {
        "description": "standard error over tasks of the predictive criterion (else NaN)",
        "units": "nats",
    },
    "criterion_name": {"description": "what criterion holds: predictive, fnml or none"},
    "inclusion": {
        "description": "posterior inclusion probability of rule='bayes' (the weight of the "
        "sets its search scored that contain the feature, over Occam's window); NaN for other "
        "rules"
    },
}


def history_row(
    counts: xr.DataArray,
    importance: xr.Dataset,
    selection: Selection,
    rule: Any,
    t: int,
    criterion: Criterion = NO_CRITERION,
) -> xr.Dataset:
    """The history row of task ``t``: its importance, the rule's selection, ω and criterion.

    Parameters
    ----------
    counts : xr.DataArray
        θ_full after task ``t``.
    importance : xr.Dataset
        ``feature_importance`` of ``counts``.
    selection : Selection
        What the rule made of it (``apply_rule``): the mask and ω.
    rule : str or float
        The selector's rule, recorded in the attrs.
    t : int
        The task (1, 2, ...).
    criterion : Criterion, optional
        What ``rule="bayes"`` selected by (default: none).

    Returns
    -------
    xr.Dataset
        One entry of dim ``task``.
    """
    features = importance["feature"].values.tolist()
    delta = importance["delta"].values
    full = n_configurations(counts)
    kept = n_configurations(counts, selection.features)
    data: dict[str, Any] = {
        "selected": ("feature", np.asarray(selection.support, dtype=bool)),
        "delta": ("feature", delta.astype(np.float64)),
    }
    if "delta_sd" in importance:
        data["delta_sd"] = ("feature", importance["delta_sd"].values.astype(np.float64))
    inclusion = selection.inclusion
    data["inclusion"] = (
        "feature",
        np.full(len(features), np.nan) if inclusion is None else np.asarray(inclusion, float),
    )
    data |= {
        "omega": ((), float(selection.omega)),
        "H_full": ((), float(importance.attrs["H_full"])),
        "n_configurations": ((), np.int64(kept)),
        "storage_fraction": ((), kept / full),
        "criterion": ((), float(criterion.value)),
        "criterion_se": ((), float(criterion.se)),
        "criterion_name": ((), np.str_(criterion.name)),
    }
    row = xr.Dataset(data, coords={"feature": features}).expand_dims(task=[t])
    for name in _VAR_ATTRS:
        if name in row:
            row[name].attrs = dict(_VAR_ATTRS[name])
    row["delta"].attrs["units"] = importance.attrs["units"]
    row["n_configurations"].attrs = {
        "description": "observation configurations prod K_f over the kept features",
        "full": np.int64(full),
    }
    row["storage_fraction"].attrs = {
        "description": "n_configurations / prod K_f over all features"
    }
    row["task"].attrs = {"description": "task t = 1, 2, ... (Algorithm 3, line 4)"}
    row.attrs = {
        "rule": rule if isinstance(rule, str) else float(rule),
        "method": importance.attrs["method"],
        "model": importance.attrs["model"],
        "prior": importance.attrs["prior"],
        "units": importance.attrs["units"],
        "n_configurations_full": np.int64(full),
    }
    return row


def append_row(history: xr.Dataset, row: xr.Dataset) -> xr.Dataset:
    """Concatenate a task's row to the history; a variable one side lacks is NaN there."""
    history, row = history.copy(), row.copy()
    for name in set(history.data_vars) ^ set(row.data_vars):
        side = row if name in history else history
        other = history if name in history else row
        template = other[name].isel(task=0, drop=True)
        filler = xr.full_like(template, np.nan, dtype=np.float64)
        side[name] = filler.expand_dims(task=side["task"].values)
    out = xr.concat([history, row], dim="task", data_vars="all", combine_attrs="override")
    out.attrs = dict(row.attrs)
    return out


# --------------------------------------------------------------------------- reading
def is_real(value: Any) -> bool:
    """A JSON number (an int or a float, not a bool)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def real_or_list(value: Any) -> bool:
    """A JSON number or a non-empty list of numbers."""
    if isinstance(value, list):
        return bool(value) and all(is_real(v) for v in value)
    return is_real(value)


def _history_prior(value: Any, where: str) -> Any:
    if value == "none" or real_or_list(value):
        return value
    raise TypeError(f"{where} must be 'none', a number or a list of numbers, got {value!r}")


def _history_rule(value: Any, where: str) -> Any:
    value = scalar(value)
    if isinstance(value, str) or (is_real(value) or isinstance(value, np.floating)):
        return value if isinstance(value, str) else float(value)
    raise TypeError(f"{where} must be a rule name or a number, got {value!r}")


def read_history(ds: xr.Dataset, counts: xr.DataArray, n_tasks: int, where: str) -> xr.Dataset:
    """The history group, its values consistent with the counts and with ``n_tasks``.

    The criterion (``criterion``, ``criterion_se``, ``criterion_name``) is required and
    checked: ``"none"`` exactly where ``criterion`` is NaN, ``"predictive"`` only from task 2
    on and with a standard error.
    """
    desc = {"description": attr_str()}
    nats = {**desc, "units": attr_str(choices=("nats",))}
    full = n_configurations(counts)
    spec = {
        "task": Var(("task",), "i", desc),
        "feature": Var(("feature",), "U", itemsize=None),
        "selected": Var(("task", "feature"), "b", desc, itemsize=None),
        "delta": Var(("task", "feature"), "f", {**desc, "units": attr_str(max_len=100)}),
        "delta_sd": Var(("task", "feature"), "f", desc, optional=True),
        "omega": Var(("task",), "f", desc),
        "H_full": Var(("task",), "f", desc),
        "n_configurations": Var(("task",), "i", {**desc, "full": attr_int(full, full)}),
        "storage_fraction": Var(("task",), "f", desc),
        "criterion": Var(("task",), "f", nats),
        "criterion_se": Var(("task",), "f", nats),
        "criterion_name": Var(("task",), "U", desc, itemsize=None),
        "inclusion": Var(("task", "feature"), "f", desc, optional=True),
    }
    attrs = check_attrs(
        ds.attrs,
        {
            "rule": _history_rule,
            "method": attr_str(max_len=100),
            "model": attr_str(max_len=100),
            "prior": _history_prior,
            "units": attr_str(max_len=100),
            "n_configurations_full": attr_int(full, full),
        },
        where,
    )
    v = check_variables(ds, spec, where)
    tasks = v["task"].values
    if not np.array_equal(tasks, np.arange(1, n_tasks + 1)):
        raise ValueError(f"{where}: the tasks must be 1..{n_tasks}, got {tasks.tolist()}")
    names = feature_dims(counts)
    if v["feature"].values.tolist() != [str(f) for f in names]:
        raise ValueError(
            f"{where}: the features {v['feature'].values.tolist()} are not the counts' {names}"
        )
    for name in ("delta", "omega", "H_full", "storage_fraction"):
        if not np.isfinite(v[name].values).all():
            raise ValueError(f"{where}, variable {name!r}: values must be finite")
    if "delta_sd" in v:
        sd = v["delta_sd"].values
        if np.isinf(sd).any() or (sd < 0).any():
            raise ValueError(f"{where}, variable 'delta_sd': values must be >= 0 (or NaN)")
    if "units" in v["delta"].attrs and v["delta"].attrs["units"] != attrs["units"]:
        raise ValueError(f"{where}: the units of delta differ from the history's")
    sizes = np.array([counts.sizes[f] for f in names], dtype=object)
    expect = [math.prod(sizes[row].tolist()) for row in v["selected"].values]
    if v["n_configurations"].values.tolist() != expect:
        raise ValueError(f"{where}: n_configurations disagrees with the features selected")
    if not np.allclose(v["storage_fraction"].values, np.array(expect) / full, rtol=1e-12, atol=0):
        raise ValueError(f"{where}: storage_fraction disagrees with n_configurations")
    _check_criterion(v, where)
    if "inclusion" in v:
        p = v["inclusion"].values
        searched = v["criterion_name"].values != "none"
        if np.isinf(p).any() or (p < 0).any() or (p > 1).any():
            raise ValueError(f"{where}, variable 'inclusion': values must be in [0, 1] (or NaN)")
        finite = np.isfinite(p)
        # a row is all finite (a search's) or all NaN (no search, or a row written before)
        mixed = finite.any(axis=1) & ~finite.all(axis=1)
        if mixed.any() or finite[~searched].any():
            raise ValueError(
                f"{where}, variable 'inclusion': each task's row finite (a search's) or NaN "
                "(written before inclusion was recorded), and NaN where criterion_name is "
                "'none'"
            )
    coords = {"task": v.pop("task"), "feature": v.pop("feature")}
    return xr.Dataset(v, coords=coords, attrs=attrs)


def _check_criterion(v: dict[str, xr.Variable], where: str) -> None:
    names = v["criterion_name"].values
    value, se = v["criterion"].values, v["criterion_se"].values
    unknown = sorted(set(names.tolist()) - set(CRITERIA))
    if unknown:
        raise ValueError(f"{where}, variable 'criterion_name': {unknown} not in {list(CRITERIA)}")
    none = names == "none"
    if np.isinf(value).any() or not np.array_equal(np.isnan(value), none):
        raise ValueError(
            f"{where}, variable 'criterion': NaN exactly where criterion_name is 'none', "
            "finite elsewhere"
        )
    predictive = names == "predictive"
    if predictive.size and predictive[0]:
        raise ValueError(f"{where}: task 1 cannot have a predictive criterion (one task)")
    if np.isinf(se).any() or (se < 0).any() or not np.isfinite(se[predictive]).all():
        raise ValueError(
            f"{where}, variable 'criterion_se': finite and >= 0 for the predictive, NaN or "
            ">= 0 elsewhere"
        )
