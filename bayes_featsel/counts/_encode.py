"""Observation codes → positions along a count tensor's feature dims: the one encoding.

An observation array holds, per state and feature, an integer code; with value labels in
``observations.attrs["values"]`` a code indexes those labels, which may come in another order
than the counts' (or be a subset of them).  Every consumer of observations (counting, the
action prior of states, the pooled prior, the predictive score) maps codes to positions here.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence

import numpy as np
import xarray as xr

from bayes_featsel._validate import check_labels, feature_names

__all__ = ["declared_labels", "observation_positions", "to_positions"]


def declared_labels(
    f: Hashable, values: Mapping | None, attrs_values: Mapping | None
) -> list | None:
    """The value labels of feature ``f`` from ``values=``, else the observations' attrs."""
    if values is not None and f in values:
        return value_labels(values[f], f"values[{f!r}]")
    if attrs_values is not None and f in attrs_values:
        return value_labels(attrs_values[f], f"observations.attrs['values'][{f!r}]")
    return None


def value_labels(labels: object, name: str) -> list:
    """Check one feature's value labels: at least one, each a string or a number, none equal."""
    labels = check_labels(labels, name)
    if not labels:
        raise ValueError(f"{name} is empty; a feature needs at least one value")
    return labels


def to_positions(
    f: Hashable,
    codes: np.ndarray,
    obs_labels: list | None,
    target_labels: Sequence,
    name: str = "observations",
) -> np.ndarray:
    """Map observation codes of feature ``f`` to positions along the counts' dim ``f``.

    When the observations carry labels, codes go through them, so a counts tensor whose
    value labels are in another order (or a superset) still receives each count in its place.
    Without labels the codes are the positions (returned as they are, range-checked).

    Raises
    ------
    ValueError
        For a code out of range of its labels, or an observation label the counts lack.
    """
    target_labels = list(target_labels)
    labels = target_labels if obs_labels is None else obs_labels
    n = len(labels)
    if codes.size and (codes.max() >= n or codes.min() < 0):
        bad = int(np.flatnonzero((codes >= n) | (codes < 0))[0])
        raise ValueError(
            f"{name}: code {int(codes[bad])} of feature {f!r} at state index {bad} is "
            f"out of range for its {n} labels {labels}"
        )
    if obs_labels is None:
        return codes
    index = {label: i for i, label in enumerate(target_labels)}
    n_target = max(len(target_labels) - 1, 0)
    missing = [lab for lab in obs_labels if lab not in index]
    if missing:
        raise ValueError(
            f"feature {f!r}: labels {missing} of the observations are not values of the counts "
            f"({target_labels})"
        )
    lookup = np.array([index[lab] for lab in obs_labels], dtype=np.min_scalar_type(n_target))
    return lookup[codes]


def observation_positions(
    obs: xr.DataArray,
    labels: Mapping[Hashable, Sequence],
    *,
    what: str = "counts",
    name: str = "observations",
) -> np.ndarray:
    """The ``(n_states, F)`` int64 positions of validated observations along ``labels``' dims.

    Parameters
    ----------
    obs : xr.DataArray
        Observations already checked by :func:`~bayes_featsel._validate.check_observations`;
        features it holds beyond ``labels`` are ignored.
    labels : Mapping
        Feature → value labels of the target (the counts), in dim order.
    what : str
        What the features belong to, for the message on missing ones.
    name : str
        The observations' name in messages.

    Raises
    ------
    ValueError
        When the observations lack a feature, or :func:`to_positions` refuses a code.
    """
    names = feature_names(obs)
    missing = [f for f in labels if f not in names]
    if missing:
        raise ValueError(f"{name} lack feature(s) {missing} of {what}; {name} has {names}")
    attrs_values = obs.attrs.get("values") or {}
    codes = obs.values.astype(np.int64, copy=False)  # range-checked by check_observations
    out = np.empty((codes.shape[0], len(labels)), dtype=np.int64)
    for j, (f, target) in enumerate(labels.items()):
        out[:, j] = to_positions(
            f, codes[:, names.index(f)], declared_labels(f, None, attrs_values), target, name
        )
    return out
