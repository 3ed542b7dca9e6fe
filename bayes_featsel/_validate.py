"""Argument validation shared by the labelled API (floor 1).

Every public function normalises its inputs here, so that bad input fails early with a
``ValueError`` or ``TypeError`` that names the argument and what was wrong, and never turns
into a silent NaN further down.
"""

from __future__ import annotations

import numbers
from collections.abc import Hashable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._kernels import tables
from bayes_featsel._rng import as_generator

#: Dim names with a fixed meaning (DESIGN §2); a feature may not use them.
RESERVED_DIMS = frozenset({"state", "feature", "action", "task", "chain", "draw", "hdi"})

#: Dims of a count tensor that are not features.
NON_FEATURE_DIMS = ("action", "task")

#: Posterior models of the entropies (DESIGN §3).
MODELS = ("context", "joint")

#: α⁰ per cell of the posterior and evidence methods when ``prior=None`` (DESIGN §4).
DEFAULT_PRIOR = 0.5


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


def check_choice(value: Any, name: str, choices: Sequence[str]) -> str:
    """Check that ``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def check_base(base: Any) -> float:
    """Check a logarithm base (> 0, != 1) and return ln(base)."""
    try:
        b = float(base)
    except (TypeError, ValueError) as err:
        raise TypeError(f"base must be a number, got {base!r}") from err
    if not np.isfinite(b) or b <= 0 or b == 1:
        raise ValueError(f"base must be a positive number other than 1, got {base!r}")
    return float(np.log(b))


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


def check_int(value: Any, name: str, low: int = 0) -> int:
    """Check an integer argument (``bool`` is not an int here) and that it is >= ``low``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an int, got {type(value).__name__}")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")
    return int(value)


# ----------------------------------------------------------- shared by entropy and selection
def resolve_prior(prior: Any, counts: xr.DataArray, method: str) -> np.ndarray | None:
    """Apply DESIGN §4's defaults: plug-in takes no prior, the others α⁰ = 0.5 per cell."""
    if method == "plugin":
        if prior is not None:
            raise ValueError(
                "prior: the plug-in method uses no prior (Eq. 5 with α⁰ = 0); pass prior=None "
                "or choose method='posterior'"
            )
        return None
    if prior is None:
        prior = DEFAULT_PRIOR
    return check_prior(prior, counts, positive=method == "evidence")


def prior_attr(a0: np.ndarray | None) -> Any:
    """A netCDF-friendly record of α⁰ for attrs: a float when uniform, else a list."""
    if a0 is None:
        return "none"
    if np.all(a0 == a0[0]):
        return float(a0[0])
    return a0.tolist()


def prepare(counts: xr.DataArray) -> tuple[xr.DataArray, list[Hashable], tables.Table]:
    """Validate counts, sum out ``task``, put ``action`` last and extract observed contexts."""
    counts = action_last(check_counts(counts))
    return counts, feature_dims(counts), tables.observed(counts.values)


def require_mass(table: tables.Table, what: str) -> None:
    """Raise when the counts have no mass (weights n_i/N are then undefined)."""
    if table.rows.size == 0 or table.rows.sum() <= 0:
        raise ValueError(f"counts: total mass is zero, so {what} is undefined")


def make_seeds(seed: Any, n: int) -> tuple[np.random.Generator, np.ndarray]:
    """A Generator from ``seed`` (int, Generator or None) and ``n`` uint32 per-draw seeds."""
    rng = as_generator(seed, "seed")
    return rng, rng.integers(0, 2**32, size=n, dtype=np.uint32)


def check_draws(draws: Any) -> int:
    """Check a number of posterior draws: 0 (none) or at least 2 (an sd needs two)."""
    draws = check_int(draws, "draws", 0)
    if draws == 1:
        raise ValueError("draws must be 0 or >= 2: an sd or an HDI needs at least two draws")
    return draws


def require_joint_mass(table: tables.Table, a0: np.ndarray) -> None:
    """The joint model needs data or a positive prior."""
    if table.rows.sum() <= 0 and a0.sum() <= 0:
        raise ValueError("counts: total mass is zero and prior is 0, so H(A|Φ) is undefined")


def units(base: float) -> str:
    """Name the units of an entropy in ``base``."""
    if base == 2:
        return "bits"
    if np.isclose(base, np.e):
        return "nats"
    return f"log base {base:g}"
