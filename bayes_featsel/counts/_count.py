"""Action-prior counts α (paper Eq. 1–2) as labelled ``xarray.DataArray``.

A count tensor has dims ``(*features, "action")``: one dim per observation feature, whose
coordinate holds that feature's value labels, and ``action``.  An optional ``task`` dim holds
one slice per task's policy.  Marginalising a feature is a named sum.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Hashable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._validate import (
    DENSE_REMEDY,
    MAX_TOTAL_COUNT,
    check_counts,
    check_features,
    check_labels,
    check_observations,
    dim_labels,
    feature_dims,
    feature_names,
    labelled,
)
from bayes_featsel.counts._encode import declared_labels, to_positions, value_labels
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.memory import check_allocation

__all__ = ["count_actions", "empty_counts", "keep", "marginalise"]


def empty_counts(values: Mapping[Hashable, Sequence], actions: Sequence) -> xr.DataArray:
    """Return a zero count tensor α with labelled dims.

    Parameters
    ----------
    values : Mapping[str, Sequence]
        Feature name → its value labels, in dim order.  A feature's labels are all strings
        or all numbers (``bool`` is not a number here), never ``None`` or NaN, and no two are
        equal in Python or once stored (``0`` and ``0.0``; ``1`` and ``"1"`` cannot mix).
        Feature names follow the same rule; an int name (a position) works as a dim name.
    actions : Sequence
        Action labels, at least one, under the same rule.

    Returns
    -------
    xr.DataArray
        Zeros, dims ``(*values, "action")``, float64, with every label as a coordinate (a
        plain coord, without an index, for a dim named by a number: xarray indexes only
        str names).

    Raises
    ------
    ValueError, TypeError
        For labels that break the rule above, naming the feature; no action.
    MemoryBudgetError
        When the dense tensor would pass the memory budget (:mod:`bayes_featsel.memory`);
        the message gives the size and the remedy.

    Examples
    --------
    >>> import bayes_featsel as bfs
    >>> bfs.empty_counts({"PosMM": ["free", "wall"]}, ["N", "S"]).shape
    (2, 2)
    """
    if not isinstance(values, Mapping):
        raise TypeError(f"values must map feature -> labels, got {type(values).__name__}")
    check_labels(list(values), "values: feature names")
    coords: dict[Hashable, list] = {
        f: value_labels(labels, f"values[{f!r}]") for f, labels in values.items()
    }
    coords["action"] = _action_labels(actions, "actions")
    shape = tuple(len(v) for v in coords.values())
    check_dense(shape)
    out = labelled(np.zeros(shape), list(coords), coords)
    check_counts(out)  # reserved names
    out.attrs["n_policies"] = 0
    return out


def check_dense(shape: tuple[int, ...], n_tasks: int = 1) -> None:
    """Refuse a dense count tensor of ``shape`` (times ``n_tasks``) past the memory budget.

    The size is computed with Python ints, which do not overflow.
    """
    cells = math.prod(shape) * n_tasks
    tasks = f"{n_tasks} tasks × " if n_tasks != 1 else ""
    check_allocation(
        cells * 8, f"dense counts of shape {tasks}{shape} (float64, {cells:,} cells)", DENSE_REMEDY
    )


def _action_labels(actions: Any, name: str) -> list:
    """Check action labels: at least one (a count tensor needs an action), none equal."""
    if isinstance(actions, str | bytes):
        raise TypeError(f"{name} must be a sequence of labels, not the string {actions!r}")
    actions = check_labels(actions, name)
    if not actions:
        raise ValueError(f"{name} is empty: counts need at least one action")
    return actions


def _optimal_array(optimal: Any, n_states: int, obs: xr.DataArray) -> tuple[np.ndarray, list]:
    """Return the (state, action) boolean matrix and the action labels it carries (or [])."""
    labels: list = []
    if isinstance(optimal, xr.DataArray):
        if set(optimal.dims) != {"state", "action"}:
            raise ValueError(f"optimal must have dims ('state', 'action'), got {optimal.dims}")
        optimal = optimal.transpose("state", "action")
        if "state" in optimal.coords and "state" in obs.coords:
            if optimal.sizes["state"] != n_states or not np.array_equal(
                optimal.state.values, obs.state.values
            ):
                raise ValueError(
                    "optimal and observations have mismatched 'state' coords "
                    f"({optimal.sizes['state']} vs {n_states} states)"
                )
        if "action" in optimal.coords:
            labels = check_labels(optimal.coords["action"].values, "optimal coord 'action'")
        optimal = optimal.values
    arr = np.asarray(optimal)
    if arr.ndim != 2:
        raise ValueError(f"optimal must be 2-d (n_states, n_actions), got shape {arr.shape}")
    if arr.shape[0] != n_states:
        raise ValueError(
            f"optimal has {arr.shape[0]} states but observations has {n_states}; "
            "they must describe the same states"
        )
    if arr.shape[1] == 0:
        raise ValueError("optimal has no actions (shape (n_states, 0)): counts need an action")
    if arr.dtype != np.bool_:
        if arr.dtype.kind not in "biu" or not np.isin(arr, (0, 1)).all():
            raise TypeError(f"optimal must be boolean (or 0/1), got dtype {arr.dtype}")
        arr = arr.astype(bool)
    return arr, labels


def count_actions(
    observations: xr.DataArray,
    optimal: xr.DataArray | np.ndarray,
    *,
    values: Mapping[Hashable, Sequence] | None = None,
    counts: xr.DataArray | SparseCounts | None = None,
    task: Hashable | None = None,
    sparse: bool = False,
) -> xr.DataArray | SparseCounts:
    r"""Count the optimal actions of one policy at each observation configuration (Eq. 1–2).

    Every action in the (tie-aware) optimal set of every state adds +1 to
    :math:`\alpha_{\phi(s)}(a)`; states whose row of ``optimal`` is all False (terminal
    states) add nothing.  Done at once over all states (Eq. 2), with no Python loop.

    Parameters
    ----------
    observations : xr.DataArray
        Dims (``state``, ``feature``): integer code of each feature's value φ(s) at each state.
        Value labels may travel in ``observations.attrs["values"]`` (feature → labels).
    optimal : xr.DataArray or np.ndarray
        Boolean (``state``, ``action``): the arg-max set of π(s, ·) per state.
    values : Mapping, optional
        Feature → value labels, used where ``counts`` is not given.
    counts : xr.DataArray, optional
        Counts to add into (not modified in place); fixes features, labels and actions.  Its
        features must be exactly those of ``observations``.
    task : hashable, optional
        Label of this policy's task: the result carries a ``task`` dim and the counts go into
        that slice (appended when new).
    sparse : bool, default False
        Return :class:`~bayes_featsel.SparseCounts` (observed contexts only, no dense
        tensor: for feature sets whose ``∏K_f·|A|`` cannot be allocated).  Counting into a
        ``SparseCounts`` ``counts=`` is sparse by itself.

    Returns
    -------
    xr.DataArray
        Dims ``(*features, "action")`` (``("task", *features, "action")`` with ``task``),
        float64, with coords.  Each feature's labels come from ``counts``, else ``values``,
        else ``observations.attrs["values"]``, else the codes ``0..max`` seen (with a
        ``UserWarning`` naming the features whose value sets were guessed, since K_f and so
        Δ_f depend on them).  ``attrs["n_policies"]`` counts the policies added.

    Raises
    ------
    ValueError, TypeError
        Naming the argument: labels (``values=``, ``observations.attrs["values"]``,
        ``counts``' coords, ``optimal``'s action coords, ``task``) that break the rule of
        :func:`empty_counts`; codes out of range in their own dtype (a uint64 code ≥ 2**63
        included); no action; action labels of ``optimal`` other than those of ``counts``;
        a total that would reach ``MAX_TOTAL_COUNT`` (2**53, where float64 stops counting).
    MemoryBudgetError
        When the dense tensor would pass the memory budget, before anything is allocated.

    Warns
    -----
    UserWarning
        When a feature's value set is guessed from its codes, when ``observations`` has no
        states, or when ``optimal`` is all False: the result is then all zeros.

    Notes
    -----
    Observations without a ``feature`` coord name their features by position (0, 1, …), as
    do integer feature names: the result's dims are then those ints, and their value labels
    plain coords (``.sel`` does not work on them; positions do).
    """
    if counts is not None:
        counts = checked(counts)
    return count_checked(observations, optimal, values=values, counts=counts, task=task,
                         sparse=sparse)  # fmt: skip


def count_checked(
    observations: xr.DataArray,
    optimal: xr.DataArray | np.ndarray,
    *,
    values: Mapping[Hashable, Sequence] | None = None,
    counts: xr.DataArray | SparseCounts | None = None,
    task: Hashable | None = None,
    sparse: bool = False,
) -> xr.DataArray | SparseCounts:
    """:func:`count_actions` into ``counts`` validated already (e.g. a selector's own)."""
    obs = check_observations(observations)
    if values is not None and not isinstance(values, Mapping):
        raise TypeError(f"values must map feature -> labels, got {type(values).__name__}")
    n_states = obs.sizes["state"]
    names = feature_names(obs)
    codes = obs.values.astype(np.int64, copy=False)  # range-checked by check_observations
    opt, opt_actions = _optimal_array(optimal, n_states, obs)
    attrs_values = obs.attrs.get("values")
    obs_label_map: dict = {}
    for f in names:
        declared = declared_labels(f, values, attrs_values)
        if declared is not None:
            obs_label_map[f] = declared

    base = counts if isinstance(counts, SparseCounts) else None  # counting into sparse counts
    into = counts if base is None else base
    if into is not None:
        fdims = feature_dims(into)
        if set(fdims) != set(names):
            raise ValueError(
                f"counts has features {fdims} but observations has {names}; "
                "select the observation features first"
            )
        if "task" in into.dims and task is None:
            raise ValueError("counts has a 'task' dim: pass task= to say which slice to add to")
        if "task" not in into.dims and task is not None:
            raise ValueError("task= was given but counts has no 'task' dim")
        actions = labels_of(into, "action")
        if opt.shape[1] != len(actions):
            raise ValueError(
                f"optimal has {opt.shape[1]} actions but counts has {len(actions)}: {actions}"
            )
        if opt_actions and opt_actions != actions:
            if set(opt_actions) != set(actions):
                raise ValueError(
                    f"optimal's action labels {opt_actions} are not those of counts "
                    f"{actions}; the same actions must carry the same labels (and kinds: "
                    "1 and '1' differ)"
                )
            opt = opt[:, [opt_actions.index(a) for a in actions]]
        target = {f: labels_of(into, f) for f in fdims}
        if base is not None:
            counts, sparse = None, True
    else:
        fdims = names
        target = {}
        for j, f in enumerate(names):
            if f in obs_label_map:
                target[f] = obs_label_map[f]
            else:
                top = int(codes[:, j].max()) if n_states else 0
                target[f] = list(range(top + 1))
        guessed = [f for f in names if f not in obs_label_map]
        if guessed:
            warnings.warn(
                f"count_actions: no value labels for feature(s) {guessed}, so each one's value "
                "set was taken as the codes 0..max seen; K_f, and so Δ_f, depend on that guess. "
                "Pass values= (feature -> labels), observations.attrs['values'] or labelled "
                "counts= to say which values each feature can take",
                UserWarning,
                stacklevel=2,
            )
        actions = opt_actions or list(range(opt.shape[1]))

    shape = tuple(len(target[f]) for f in fdims)
    n_actions = len(actions)
    if not sparse:
        check_dense((*shape, n_actions))  # before any index is formed: a huge shape fails here
    if task is not None:
        existing = dim_labels(counts, "task") if counts is not None else []
        check_labels([*existing, task] if task not in existing else existing, "task labels")
    # one transposed copy, so that every per-feature pass below reads contiguous memory
    # (a column of a C-order (n, F) array is a strided read: 5x slower at 26 features)
    # in the smallest unsigned dtype that holds the codes (1 byte for K_f ≤ 256), so that the
    # copies cost a few bytes per code (fresh memory is paid for in page faults)
    top_code = int(codes.max()) if codes.size else 0
    # cast first, then transpose: a strided transpose of the small dtype is 5x faster
    small = codes.astype(np.min_scalar_type(max(top_code, 0)), copy=False)
    by_feature = np.ascontiguousarray(small.T)
    columns = {f: by_feature[j] for j, f in enumerate(names)}
    positions = [
        to_positions(f, columns[f], obs_label_map.get(f), target[f]) for f in fdims
    ]
    if n_states == 0:
        warnings.warn(
            "count_actions: observations has no states, so nothing was counted",
            UserWarning,
            stacklevel=2,
        )
    elif not opt.any():
        warnings.warn(
            "count_actions: optimal has no True entry (every state terminal or without an "
            "optimal action), so nothing was counted",
            UserWarning,
            stacklevel=2,
        )
    if sparse:
        return _count_sparse(positions, opt, fdims, target, actions, task, base)
    flat = np.ravel_multi_index(positions, shape) if fdims else np.zeros(n_states, np.int64)
    rows, acts = np.nonzero(opt)
    n_cells = math.prod(shape) * n_actions
    if counts is not None and task is None and list(counts.dims) == [*fdims, "action"]:
        return _add_dense(counts, flat[rows] * n_actions + acts)
    # weights make bincount return float64 at once: one dense array, not int64 then a copy
    new = np.bincount(
        flat[rows] * n_actions + acts, weights=np.ones(rows.size), minlength=n_cells
    ).reshape(*shape, n_actions)

    if counts is None:
        out = labelled(new, [*fdims, "action"], {**target, "action": actions})
        out.attrs["n_policies"] = 1
        if task is not None:
            out = out.expand_dims(task=[task])
            out.attrs["n_policies"] = 1
        return out
    if math.fsum((float(counts.values.sum()), rows.size)) >= MAX_TOTAL_COUNT:
        raise ValueError(
            f"counts: adding {rows.size} counts would reach MAX_TOTAL_COUNT = 2**53, where "
            "float64 stops counting exactly"
        )
    attrs = dict(counts.attrs)
    attrs["n_policies"] = int(attrs.get("n_policies", 0)) + 1
    if task is None:
        order = [fdims.index(d) if d != "action" else len(fdims) for d in counts.dims]
        out = counts.copy(data=counts.values + new.transpose(order))
    else:
        others = [d for d in counts.dims if d != "task"]
        order = [fdims.index(d) if d != "action" else len(fdims) for d in others]
        slab = np.expand_dims(new.transpose(order), counts.dims.index("task"))
        tasks = dim_labels(counts, "task")
        if task in tasks:
            data = counts.values.copy()
            index = [slice(None)] * data.ndim
            index[counts.dims.index("task")] = tasks.index(task)
            data[tuple(index)] += slab.squeeze(counts.dims.index("task"))
            out = counts.copy(data=data)
        else:
            check_dense((*shape, n_actions), len(tasks) + 1)
            # the counts' coords as they are (plain ones of int-named dims stay plain)
            along = [k for k, v in counts.coords.items() if "task" in v.dims]
            template = counts.drop_vars(along).coords
            added = xr.DataArray(slab, dims=counts.dims, coords=template)
            out = xr.concat([counts, added.assign_coords(task=[task])], dim="task")
    out.attrs = attrs
    return out


def _add_dense(counts: xr.DataArray, cells: np.ndarray) -> xr.DataArray:
    """``counts`` plus one count per entry of ``cells`` (flat indices), as a new tensor.

    Only the counted cells change: each gets its number of entries added at once, so every
    cell holds what the sum with a dense tensor of the new counts would (v + 0.0 elsewhere).
    """
    if math.fsum((float(counts.values.sum()), cells.size)) >= MAX_TOTAL_COUNT:
        raise ValueError(
            f"counts: adding {cells.size} counts would reach MAX_TOTAL_COUNT = 2**53, where "
            "float64 stops counting exactly"
        )
    data = np.add(counts.values, 0.0, order="C")  # a fresh C-order array: flat indices hold
    index, n = np.unique(cells, return_counts=True)
    data.reshape(-1)[index] += n
    out = counts.copy(data=data)
    out.attrs = dict(counts.attrs)
    out.attrs["n_policies"] = int(out.attrs.get("n_policies", 0)) + 1
    return out


def is_counts(counts: Any) -> bool:
    """Whether ``counts`` is a count tensor of either form (dense DataArray or sparse)."""
    return isinstance(counts, xr.DataArray | SparseCounts)


def to_dataset(counts: xr.DataArray | SparseCounts) -> xr.Dataset:
    """Counts of either form as the Dataset a file group holds (``SparseCounts.to_dataset``)."""
    return counts.to_dataset() if isinstance(counts, SparseCounts) else counts.to_dataset(
        name="counts"
    )


def checked(counts: Any, name: str = "counts") -> xr.DataArray | SparseCounts:
    """Validate counts of either form: dense by :func:`check_counts`, sparse as built."""
    return counts if isinstance(counts, SparseCounts) else check_counts(counts, name)


def labels_of(counts: xr.DataArray | SparseCounts, dim: Hashable) -> list:
    """The labels of one dim of dense or sparse counts (positions where a dense dim has none)."""
    return counts.coords[dim] if isinstance(counts, SparseCounts) else dim_labels(counts, dim)


def _count_sparse(
    positions: list[np.ndarray],
    opt: np.ndarray,
    fdims: list,
    target: Mapping[Hashable, list],
    actions: list,
    task: Hashable | None,
    base: SparseCounts | None,
) -> SparseCounts:
    """Eq. 2 into :class:`SparseCounts`: one entry per counted state, equal keys merged."""
    counted = opt.any(axis=1)
    rows = opt[counted].astype(np.float64)
    n_counted = rows.shape[0]
    # (n, F) as the transpose of a C-order (F, n) array: each feature's codes contiguous
    if fdims:
        codes = np.array([p[counted] for p in positions], dtype=np.result_type(*positions)).T
    else:
        codes = np.zeros((n_counted, 0), np.int64)
    tasks = None if task is None else np.zeros(n_counted, dtype=np.int64)
    new = SparseCounts(
        codes, rows, {f: target[f] for f in fdims}, actions, tasks=tasks,
        task_labels=None if task is None else [task], attrs={"n_policies": 1},
    )  # fmt: skip
    if base is None:
        return new
    if math.fsum((float(base.rows.sum()), float(rows.sum()))) >= MAX_TOTAL_COUNT:
        raise ValueError(
            f"counts: adding {int(rows.sum())} counts would reach MAX_TOTAL_COUNT = 2**53, "
            "where float64 stops counting exactly"
        )
    out = base + new
    out.attrs = dict(base.attrs, n_policies=int(base.attrs.get("n_policies", 0)) + 1)
    return out


def marginalise(counts: xr.DataArray, features: Hashable | Iterable[Hashable]) -> xr.DataArray:
    r"""Sum out the named features: :math:`\alpha_{\phi\setminus f} = \sum_f \alpha_\phi`.

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Count tensor α.
    features : str or list of str
        Feature dims to remove.

    Returns
    -------
    xr.DataArray or SparseCounts
        ``counts`` without the dims ``features``; other dims (``task`` included) stay.
    """
    if isinstance(counts, SparseCounts):
        drop = check_features(counts, features)
        return counts.sum(drop) if drop else counts
    counts = check_counts(counts)
    return sum_out(counts, check_features(counts, features))


def sum_out(counts: xr.DataArray, drop: list[Hashable]) -> xr.DataArray:
    """Sum the feature dims ``drop`` out of validated dense counts (a copy when none)."""
    out = counts.sum(drop, skipna=False) if drop else counts.copy()
    out.attrs = dict(counts.attrs)
    return out


def keep(counts: xr.DataArray, features: Hashable | Iterable[Hashable]) -> xr.DataArray:
    """Keep only the named features, summing out all others (Algorithm 3, line 8).

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Count tensor α.
    features : str or list of str
        Feature dims to keep; the order of the result's dims follows ``counts``.

    Returns
    -------
    xr.DataArray or SparseCounts
        ``counts`` with every other feature dim summed out.
    """
    sparse = isinstance(counts, SparseCounts)
    if not sparse:
        counts = check_counts(counts)
    kept = check_features(counts, features)
    drop = [f for f in feature_dims(counts) if f not in kept]
    if sparse:
        return counts.sum(drop) if drop else counts
    return sum_out(counts, drop)
