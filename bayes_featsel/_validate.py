"""Validation of the labelled inputs: counts, observations, priors and feature names (floor 1).

Every public function of the labelled API normalises these inputs here, so that bad input
fails early with a ``ValueError`` or ``TypeError`` that names the argument and what was wrong,
and never turns into a silent NaN further down.  Plain scalar arguments (ints, reals,
choices, seeds) are checked by :mod:`bayes_featsel._checks`; this module imports no kernel.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping
from typing import Any

import numpy as np
import xarray as xr

#: Dim names with a fixed meaning (DESIGN §2); a feature may not use them.
RESERVED_DIMS = frozenset({"state", "feature", "action", "task", "chain", "draw", "hdi"})

#: Dims of a count tensor that are not features.
NON_FEATURE_DIMS = ("action", "task")


def check_counts(counts: Any, name: str = "counts") -> xr.DataArray:
    """Validate a count tensor α and return it as float64.

    Parameters
    ----------
    counts : xr.DataArray
        Dims ``(*features, "action")``, optionally with a ``task`` dim; every value finite and
        non-negative.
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
    if counts.dtype.kind not in "biuf":
        raise TypeError(f"{name} must hold real numbers, got dtype {counts.dtype}")
    if counts.dtype != np.float64:
        counts = counts.astype(np.float64)
    values = counts.values
    if values.size:
        total = values.sum()
        if not np.isfinite(total):
            what = "NaN" if np.isnan(values).any() else "infinite"
            raise ValueError(f"{name} contains {what} values; counts must be finite")
        low = values.min()
        if low < 0:
            raise ValueError(f"{name} contains negative values (min {low:g}); counts must be >= 0")
    return counts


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
        aligned by label).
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
    """
    n_actions = counts.sizes["action"]
    if isinstance(prior, xr.DataArray) and prior.ndim == 1:
        if prior.dims != ("action",):
            raise ValueError(f"{name} must have the single dim 'action', got {prior.dims}")
        if "action" in prior.coords and "action" in counts.coords:
            missing = set(counts.action.values.tolist()) - set(prior.action.values.tolist())
            if missing:
                raise ValueError(f"{name} lacks actions {sorted(missing, key=str)}")
            prior = prior.sel(action=counts.action.values)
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
    return arr






def check_observations(observations: Any, name: str = "observations") -> xr.DataArray:
    """Validate observations: a DataArray (``state``, ``feature``) of integer value codes."""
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
    if (observations.values < 0).any():
        raise ValueError(f"{name} contains negative codes; codes index value labels from 0")
    names = feature_names(observations)
    if len(set(names)) != len(names):
        raise ValueError(f"{name} has repeated feature names: {names}")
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
