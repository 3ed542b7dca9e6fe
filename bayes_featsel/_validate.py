"""Validation of the labelled inputs: counts, observations, priors and feature names (floor 0).

Every public function of the labelled API normalises these inputs here, so that bad input
fails early with a ``ValueError`` or ``TypeError`` that names the argument and what was wrong,
and never turns into a silent NaN further down.  Plain scalar arguments (ints, reals,
choices, seeds) are checked by :mod:`bayes_featsel._checks`; this module imports no kernel.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_alpha0_kind
from bayes_featsel.memory import check_allocation

#: The bound on the total count of α: a total must be below 2**53, the first integer whose +1
#: float64 cannot hold (2**53 + 1 == 2**53), so that every +1 of Eq. 1 counts and the kernels'
#: sums of n ln n, ψ(n) and ln Γ(n) keep their digits.  A total that reaches it is refused for
#: every method, never rescaled: the posterior and the evidence depend on the scale of α, so a
#: rescaled tensor would answer another question.  The same bound holds for a prior's mass per
#: context, and for counts plus the prior over every context (the joint model's total).
#: Issue 9's large-α series for Var[H] must use this same bound as the top of its range of
#: validity, so that every α the library accepts is covered by the series or the exact form.
MAX_TOTAL_COUNT = 2**53

#: The smallest normal float64: a positive pseudo-count below it is refused.
_TINY = float(np.finfo(np.float64).tiny)

#: Integer labels must fit in int64 (what numpy and netCDF store them as).
_INT64 = np.iinfo(np.int64)

#: What every refusal of an over-large dense tensor advises.
DENSE_REMEDY = (
    "count into the sparse form, which holds only the observed contexts "
    "(count_actions(..., sparse=True)), or count fewer features (bayes_featsel.keep sums "
    "features out; select the observation features before counting)"
)

#: Dim names with a fixed meaning (DESIGN §2); a feature may not use them.
RESERVED_DIMS = frozenset({"state", "feature", "action", "task", "chain", "draw", "hdi"})

#: Dims of a count tensor that are not features.
NON_FEATURE_DIMS = ("action", "task")


def check_counts(counts: Any, name: str = "counts") -> xr.DataArray:
    """Validate a count tensor α and return it as float64.

    Parameters
    ----------
    counts : xr.DataArray
        Dims ``(*features, "action")``, optionally with a ``task`` dim; at least one action and
        one value per feature; every value finite and non-negative, the total below
        :data:`MAX_TOTAL_COUNT`; feature names and the labels of every dim (its coord, when it
        has one) as :func:`check_labels` requires.
    name : str
        The argument name used in error messages.

    Returns
    -------
    xr.DataArray
        ``counts`` as float64 (a copy only when the dtype changes).
    """
    if not isinstance(counts, xr.DataArray):
        raise TypeError(
            f"{name} must be an xarray.DataArray with an 'action' dim, got {type(counts).__name__}"
        )
    if "action" not in counts.dims:
        raise ValueError(f"{name} has no 'action' dim; its dims are {list(counts.dims)}")
    bad = [d for d in counts.dims if d in RESERVED_DIMS and d not in NON_FEATURE_DIMS]
    if bad:
        raise ValueError(
            f"{name} uses reserved dim name(s) {bad} as features; "
            f"reserved: {sorted(RESERVED_DIMS)}"
        )
    check_labels(feature_dims(counts), f"{name} feature names")
    if counts.sizes["action"] == 0:
        raise ValueError(f"{name} has no actions (its 'action' dim has length 0)")
    empty = [d for d in feature_dims(counts) if counts.sizes[d] == 0]
    if empty:
        raise ValueError(f"{name}: feature(s) {empty} have no values (length 0)")
    for d in counts.dims:
        if d in counts.coords:
            check_labels(counts.coords[d].values, f"{name} coord {d!r}")
    if counts.dtype.kind not in "biuf":
        raise TypeError(f"{name} must hold real numbers, got dtype {counts.dtype}")
    if counts.dtype != np.float64:
        check_allocation(
            math.prod(counts.shape) * 8,
            f"{name} converted from {counts.dtype} to float64 (shape {counts.shape})",
            DENSE_REMEDY,
        )
        counts = counts.astype(np.float64)
    check_total(counts.values, name)
    return counts


def check_total(values: np.ndarray, name: str = "counts") -> float:
    """Check that float64 counts are finite, ≥ 0 and sum to less than :data:`MAX_TOTAL_COUNT`.

    Element by element, so two finite cells whose sum overflows are reported as too large,
    not as infinite.  Near the bound the total is recomputed exactly rounded (``math.fsum``):
    a float64 sum of 2**52 + 2**52 + 1 + 1 rounds to 2**53 and would hide the excess.

    Parameters
    ----------
    values : np.ndarray
        float64 counts, any shape.
    name : str
        The argument name used in error messages.

    Returns
    -------
    float
        The total count.
    """
    if not values.size:
        return 0.0
    with np.errstate(over="ignore", invalid="ignore"):  # judged below, cell by cell
        total = float(values.sum())
    # a sum of finite non-negative numbers is finite or +inf (overflow); NaN or inf in the sum
    # means a non-finite cell only when one is there
    if not math.isfinite(total):
        if np.isnan(values).any():
            raise ValueError(f"{name} contains NaN values; counts must be finite")
        if np.isinf(values).any():
            raise ValueError(f"{name} contains infinite values; counts must be finite")
    low = float(values.min())
    if low < 0:
        raise ValueError(f"{name} contains negative values (min {low:g}); counts must be >= 0")
    if math.isfinite(total) and total > MAX_TOTAL_COUNT * (1 - 1e-9):
        total = math.fsum(values.flat)  # exactly rounded, cell by cell, without a copy
    if not total < MAX_TOTAL_COUNT:
        # every digit near the bound (where they matter), else a short form
        said = f"{total:.17g}" if total < 1e17 else f"{total:.6g}"
        said = said if math.isfinite(total) else "overflows float64: it"
        raise ValueError(
            f"{name}: total count {said} is not below MAX_TOTAL_COUNT = 2**53 "
            f"(≈ {MAX_TOTAL_COUNT:.4g}), where float64 stops counting exactly; counts are not "
            "rescaled (that would change the posterior and the evidence)"
        )
    return total


def feature_dims(counts: xr.DataArray) -> list[Hashable]:
    """Return the feature dims of a count tensor, in order (every dim but action and task)."""
    return [d for d in counts.dims if d not in NON_FEATURE_DIMS]


def check_features(
    counts: xr.DataArray, features: Hashable | Iterable[Hashable], name: str = "features"
) -> list[Hashable]:
    """Normalise a feature name or list of names and check each is a feature dim of counts."""
    if isinstance(features, str) or not isinstance(features, Iterable):
        features = [features]
    features = list(features)
    present = feature_dims(counts)
    unknown = [f for f in features if f not in present]
    if unknown:
        raise ValueError(f"{name}: unknown feature(s) {unknown}; counts has features {present}")
    if len(set(features)) != len(features):
        raise ValueError(f"{name} lists a feature more than once: {features}")
    return features


def sum_task(counts: xr.DataArray) -> xr.DataArray:
    """Sum out the optional ``task`` dim (state-level functions pool tasks)."""
    if "task" in counts.dims:
        return counts.sum("task", skipna=False)
    return counts


def action_last(counts: xr.DataArray) -> xr.DataArray:
    """Return counts with the task dim summed out and ``action`` as the last dim."""
    counts = sum_task(counts)
    return counts.transpose(*feature_dims(counts), "action")


def check_prior(
    prior: Any, counts: xr.DataArray, name: str = "prior", *, positive: bool = False
) -> np.ndarray:
    """Normalise a hyperprior α⁰ to pseudo-counts over ``action``.

    Parameters
    ----------
    prior : float or array_like or xr.DataArray
        A scalar α⁰ per cell, or one pseudo-count per action (a DataArray over ``action`` is
        aligned by label; its labels follow :func:`check_labels`).  Every pseudo-count is
        finite, ≥ 0 and either 0 or a normal float64 (a subnormal one makes ln Γ infinite);
        their sum is below :data:`MAX_TOTAL_COUNT`.
    counts : xr.DataArray
        The count tensor the prior applies to.
    name : str
        Argument name for error messages.
    positive : bool
        Require every pseudo-count to be > 0 (the evidence method needs a proper prior).

    Returns
    -------
    np.ndarray
        Shape ``(n_actions,)``, float64.

    Raises
    ------
    TypeError
        For a prior of the wrong kind: a θ table or a count tensor (two dims or more), a
        fitted prior (:func:`~bayes_featsel._checks.check_alpha0_kind`), None, a bool, or
        anything that is not numbers.
    ValueError
        For the wrong number of entries or labels, or a value out of range.
    """
    check_alpha0_kind(prior, name)
    n_actions = counts.sizes["action"]
    if isinstance(prior, xr.DataArray) and prior.ndim == 1:
        if prior.dims != ("action",):
            raise ValueError(f"{name} must have the single dim 'action', got {prior.dims}")
        if "action" in prior.coords and "action" in counts.coords:
            theirs = check_labels(prior.coords["action"].values, f"{name} coord 'action'")
            ours = counts.coords["action"]  # a list for SparseCounts
            ours = ours if isinstance(ours, list) else ours.values.tolist()
            missing = [a for a in ours if a not in theirs]
            if missing:
                raise ValueError(
                    f"{name} lacks actions {missing}: its action labels are {theirs}, the "
                    f"counts' are {ours}"
                )
            prior = prior.isel(action=[theirs.index(a) for a in ours])
        prior = prior.values
    if isinstance(prior, bool) or prior is None:
        raise TypeError(f"{name} must be a number or pseudo-counts over 'action', got {prior!r}")
    try:
        arr = np.asarray(prior, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise TypeError(
            f"{name} must be a number or pseudo-counts over 'action', got {prior!r}"
        ) from err
    if arr.ndim == 0:
        arr = np.full(n_actions, float(arr))
    elif arr.shape != (n_actions,):
        raise ValueError(
            f"{name} must be a scalar or have one entry per action ({n_actions}), "
            f"got shape {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if (arr < 0).any():
        raise ValueError(f"{name} must be >= 0, got {arr.tolist()}")
    if positive and (arr <= 0).any():
        raise ValueError(f"{name} must be > 0 for this method, got {arr.tolist()}")
    if ((arr > 0) & (arr < _TINY)).any():
        raise ValueError(
            f"{name}: pseudo-counts must be 0 or at least {_TINY:.4g} (the smallest normal "
            f"float64; ln Γ and ψ of a subnormal are not finite), got {arr.tolist()}"
        )
    with np.errstate(over="ignore"):  # an overflow is refused below
        mass = float(arr.sum())
    if not mass < MAX_TOTAL_COUNT:
        raise ValueError(
            f"{name}: its mass per context (sum over actions, {mass:.6g}) is not below "
            f"MAX_TOTAL_COUNT = 2**53 (≈ {MAX_TOTAL_COUNT:.4g}), where float64 stops counting "
            "exactly"
        )
    return arr


def check_observations(observations: Any, name: str = "observations") -> xr.DataArray:
    """Validate observations: a DataArray (``state``, ``feature``) of integer value codes.

    Codes are range-checked in their own dtype, before any cast: negative codes and codes
    past int64 (a uint64 code ≥ 2**63 would wrap to a negative index) are refused.  Feature
    names (the ``feature`` coord, else positions) follow :func:`check_labels`.
    """
    if not isinstance(observations, xr.DataArray):
        raise TypeError(
            f"{name} must be an xarray.DataArray with dims ('state', 'feature'), "
            f"got {type(observations).__name__}"
        )
    if set(observations.dims) != {"state", "feature"}:
        raise ValueError(f"{name} must have dims ('state', 'feature'), got {observations.dims}")
    observations = observations.transpose("state", "feature")
    if observations.dtype.kind not in "iu":
        raise TypeError(f"{name} must hold integer value codes, got dtype {observations.dtype}")
    codes = observations.values
    if codes.size:
        if (codes < 0).any():
            raise ValueError(f"{name} contains negative codes; codes index value labels from 0")
        if codes.dtype.itemsize >= 8 and codes.dtype.kind == "u" and codes.max() > _INT64.max:
            state, j = np.argwhere(codes > _INT64.max)[0]
            raise ValueError(
                f"{name}: code {int(codes[state, j])} at state index {int(state)}, feature "
                f"index {int(j)} is out of range: codes index value labels from 0"
            )
    names = feature_names(observations)
    check_labels(names, f"{name} feature names")
    bad = [f for f in names if f in RESERVED_DIMS]
    if bad:
        raise ValueError(f"{name} uses reserved name(s) {bad} as features")
    values = observations.attrs.get("values")
    if values is not None and not isinstance(values, Mapping):
        raise TypeError(
            f"{name}.attrs['values'] must map feature -> labels, got {type(values).__name__}"
        )
    return observations


def feature_names(observations: xr.DataArray) -> list[Hashable]:
    """Feature names of an observations array (its ``feature`` coord, else positions)."""
    if "feature" in observations.coords:
        return [f.item() if hasattr(f, "item") else f for f in observations.feature.values]
    return list(range(observations.sizes["feature"]))


# ------------------------------------------------------------------------------ labels


def check_labels(labels: Any, name: str) -> list:
    """Validate the labels of one dim (value labels, action labels, feature or task names).

    Labels are all strings or all numbers (ints and floats, numpy scalars included; ``bool``
    is not a number here), never ``None`` or NaN, ints within int64, and no two equal: not in
    Python (``0`` and ``0.0``) and not once stored as a numpy array, which is how xarray and
    netCDF hold them (``"1"`` and ``1`` would be saved alike, hence no mixing; ``2**53`` and
    ``2**53 + 1`` share a float64).

    Parameters
    ----------
    labels : sequence or np.ndarray
        The labels, in order.
    name : str
        What they label, for error messages (e.g. ``"values['x']"``).

    Returns
    -------
    list
        The labels as Python scalars.
    """
    if isinstance(labels, str | bytes) or not isinstance(labels, Iterable):
        raise TypeError(f"{name} must be a sequence of labels, got {labels!r}")
    if isinstance(labels, np.ndarray) and labels.dtype.kind in "iuUf":
        out = labels.ravel().tolist()  # one kind by construction
        if labels.dtype.kind == "f" and np.isnan(labels).any():
            raise ValueError(f"{name}: NaN is not a label; labels must be strings or numbers")
        if labels.dtype.kind == "u" and labels.size and labels.max() > _INT64.max:
            raise ValueError(f"{name}: label {int(labels.max())} does not fit in int64")
        stored = labels.ravel()
    elif isinstance(labels, np.ndarray) and labels.dtype.kind != "O":
        raise TypeError(
            f"{name}: labels of dtype {labels.dtype}; labels must be strings or numbers"
        )
    else:
        out = [_one_label(x, name) for x in labels]
        kinds = {isinstance(x, str) for x in out}
        if len(kinds) > 1:
            raise ValueError(
                f"{name}: labels {out} mix strings and numbers; a dim's labels must be all "
                "strings or all numbers (1 and '1' would be saved alike)"
            )
        stored = np.asarray(out) if out else np.empty(0)
    _check_unique(out, stored, name)
    return out


def _one_label(x: Any, name: str) -> Any:
    """Return one label as a Python str, int or float, or raise naming ``name``."""
    if isinstance(x, np.generic):
        x = x.item()
    if x is None:
        raise TypeError(f"{name}: None is not a label; labels must be strings or numbers")
    if isinstance(x, bool):
        raise TypeError(
            f"{name}: label {x!r} is a bool; labels must be strings or numbers (bool is not a "
            "number here: use 0/1 or strings)"
        )
    if isinstance(x, str):
        return x
    if isinstance(x, int):
        if not _INT64.min <= x <= _INT64.max:
            raise ValueError(f"{name}: label {x} does not fit in int64")
        return x
    if isinstance(x, float):
        if math.isnan(x):
            raise ValueError(
                f"{name}: NaN is not a label (an xarray index stores a None label as NaN); "
                "labels must be strings or numbers"
            )
        return x
    raise TypeError(
        f"{name}: label {x!r} is a {type(x).__name__}; labels must be strings or numbers"
    )


def _check_unique(out: list, stored: np.ndarray, name: str) -> None:
    seen: dict[Any, Any] = {}
    dups = []
    for x in out:
        if x in seen:
            dups.append((seen[x], x))
        else:
            seen[x] = x
    if not dups and np.unique(stored).size != stored.size:
        values, counts = np.unique(stored, return_counts=True)
        dups = [(v, v) for v in values[counts > 1].tolist()]
    if dups:
        pairs = ", ".join(f"{a!r} and {b!r}" if a is not b else repr(a) for a, b in dups)
        raise ValueError(
            f"{name} has repeated labels ({pairs}) in {out}: each value needs its own label, "
            "distinct in Python and once stored"
        )


def dim_labels(array: xr.DataArray, dim: Hashable) -> list:
    """The labels along ``dim``: its coord, else the positions ``0..n-1`` (DESIGN §2).

    Reads ``array.coords[dim]``, never ``array[dim]``: for an int dim name that would index
    positions.
    """
    if dim in array.coords:
        return array.coords[dim].values.tolist()
    return list(range(array.sizes[dim]))


def labelled(
    data: np.ndarray, dims: Sequence[Hashable], labels: Mapping[Hashable, Sequence]
) -> xr.DataArray:
    """A DataArray with ``labels`` as coords, whatever the dims' names.

    xarray builds an index only for a dim named by a string (an int name fails inside it with
    ``'int' object is not iterable``), so the labels of a dim named otherwise (features named by
    position) are kept as a plain coord without an index: the labels travel, ``.sel`` on that
    dim does not work, and positions select.
    """
    indexed = {d: list(v) for d, v in labels.items() if isinstance(d, str)}
    out = xr.DataArray(data, dims=list(dims), coords=indexed)
    plain = {d: xr.Variable((d,), list(v)) for d, v in labels.items() if not isinstance(d, str)}
    if plain:
        out = out.assign_coords(xr.Coordinates(plain, indexes={}))
    return out
