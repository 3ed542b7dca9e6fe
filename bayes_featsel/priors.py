"""Action priors θ (paper Section III-A): per context, and per state for the RL kernels."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_alpha0_kind, check_int, refuse_unused
from bayes_featsel._validate import (
    action_last,
    check_counts,
    check_observations,
    check_prior,
    check_total,
)
from bayes_featsel.counts._count import is_counts
from bayes_featsel.counts._encode import observation_positions
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.counts._table import ContextTable, as_table


def action_prior(
    counts: xr.DataArray | SparseCounts, *, prior: Any = 0.0
) -> xr.DataArray | SparseCounts:
    r"""Action priors θ_φ(A): the posterior mean of Dir(α_φ + α⁰) per context.

    :math:`\theta_\phi(a) = (\alpha_\phi(a) + \alpha^0(a)) / \sum_{a'} (\alpha_\phi(a') +
    \alpha^0(a'))`.  Sampling θ ~ Dir then a ~ θ (paper Section III-A) has the same law as
    one draw from this mean (Dirichlet–categorical).

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Count tensor α (a ``task`` dim is summed out).
    prior : float or array_like, default 0.0
        Hyperprior α⁰: a scalar per cell or pseudo-counts over ``action``.  A context with no
        mass gets the normalised prior (uniform for a scalar).  Anything else (a θ table, a
        count tensor, a fitted prior) is a ``TypeError``.

    Returns
    -------
    xr.DataArray or SparseCounts
        θ, same dims as ``counts`` without ``task``; each context sums to 1 over ``action``.
        For sparse counts, θ of the observed contexts as a :class:`SparseCounts` whose rows
        are θ (``attrs["unobserved"]`` holds the θ of every other context, the normalised
        prior); :func:`prior_table` gives θ of any states from the counts directly.
    """
    if isinstance(counts, SparseCounts):
        sparse = counts.sum("task") if "task" in counts.dims else counts
        check_total(sparse.rows)
        a0 = check_prior(prior, sparse)
        theta = _theta(sparse.rows, a0)
        fallback = _theta(np.zeros((1, len(a0))), a0)[0]
        attrs = {
            "prior": a0.tolist(),
            "unobserved": fallback.tolist(),
            "description": "action prior theta (posterior mean) of the observed contexts",
        }
        return sparse.with_rows(theta, attrs)
    counts = action_last(check_counts(counts))
    a0 = check_prior(prior, counts)
    theta = _theta(counts.values, a0)
    out = counts.copy(data=theta)
    out.attrs = {"prior": a0.tolist(), "description": "action prior theta (posterior mean)"}
    return out


def _theta(alpha: np.ndarray, a0: np.ndarray) -> np.ndarray:
    post = alpha + a0
    mass = post.sum(-1, keepdims=True)
    fallback = a0 / a0.sum() if a0.sum() > 0 else np.full_like(a0, 1.0 / a0.size)
    with np.errstate(invalid="ignore", divide="ignore"):
        theta = np.where(mass > 0, post / np.where(mass > 0, mass, 1.0), fallback)
    return theta


def prior_table(
    counts: xr.DataArray | SparseCounts, observations: xr.DataArray, *, prior: Any = 0.0
) -> np.ndarray:
    """Look up the action prior θ_φ(s) of every state, for the RL kernels (Algorithm 1).

    Parameters
    ----------
    counts : xr.DataArray, SparseCounts or prior object
        Count tensor α over some features (a marginalised prior works as it is); sparse
        counts look the states' contexts up among their observed ones.  Any other object
        with a ``table(observations)`` method is a fitted prior: a
        :class:`~bayes_featsel.PooledPrior`, or a fitted
        :class:`~bayes_featsel.OnlineFeatureSelector` (its θ^t over the selected
        features).  Its table is returned as it is (checked: one row per state, rows
        summing to 1), and ``prior`` must stay 0 (or None): any other α⁰ would have no
        effect and is a ``ValueError``.
    observations : xr.DataArray
        Dims (``state``, ``feature``) of integer codes; features that ``counts`` lacks are
        ignored.  Codes go through ``observations.attrs["values"]`` labels when present.
    prior : float or array_like, default 0.0
        Hyperprior α⁰, as in :func:`action_prior`.

    Returns
    -------
    np.ndarray
        Shape ``(n_states, n_actions)``, float64, rows summing to 1, actions in the order of
        ``counts.action``.

    Raises
    ------
    TypeError
        When ``prior`` is not α⁰: a θ table or a count tensor (two dims or more), a fitted
        prior.
    ValueError
        When ``prior`` is out of range, or not 0 with a fitted prior.
    """
    if not is_counts(counts) and callable(getattr(counts, "table", None)):
        return _object_table(counts, observations, prior)
    return state_theta(as_table(counts), observations, prior)


def state_theta(table: ContextTable, observations: xr.DataArray, prior: Any) -> np.ndarray:
    """θ of every state's context from a context table (:func:`prior_table` after its checks).

    The states' contexts are looked up among the observed ones: ``(n_states, |A|)``, never
    the whole dense table.
    """
    a0 = check_prior(prior, _action_axis(table.actions) if table.counts is None else table.counts)
    obs = check_observations(observations)
    positions = observation_positions(obs, table.labels)
    return np.ascontiguousarray(_theta(table.lookup(positions), a0))


def _action_axis(actions: list) -> xr.DataArray:
    """A zero vector over ``actions``: what :func:`check_prior` reads the actions from."""
    return xr.DataArray(np.zeros(len(actions)), dims=["action"], coords={"action": actions})


def _object_table(prior_object: Any, observations: xr.DataArray, prior: Any) -> np.ndarray:
    """The table of a fitted prior object (duck-typed on ``table``), checked."""
    refuse_unused(
        prior,
        "prior",
        f"a fitted prior ({type(prior_object).__name__}) carries its own pseudo-counts",
        "leave prior at 0",
        zero_ok=True,
    )
    obs = check_observations(observations)
    table = np.ascontiguousarray(prior_object.table(obs), dtype=np.float64)
    n_states = obs.sizes["state"]
    if table.ndim != 2 or table.shape[0] != n_states:
        raise ValueError(
            f"{type(prior_object).__name__}.table returned shape {table.shape}, not "
            f"({n_states}, n_actions)"
        )
    if not (np.isfinite(table).all() and (table >= 0).all()) or not np.allclose(
        table.sum(axis=1), 1.0, rtol=0, atol=1e-9
    ):
        raise ValueError(
            f"{type(prior_object).__name__}.table returned rows that are not probability "
            "distributions (negative, NaN or not summing to 1)"
        )
    return table


def check_theta_prior(theta_prior: Any) -> bool:
    """Whether ``theta_prior`` asks for the pooled prior.

    Any other string is a ``ValueError``; a θ table, a count tensor or a fitted prior a
    ``TypeError`` (:func:`~bayes_featsel._checks.check_alpha0_kind`).  The values of an α⁰
    are checked against the counts' actions where they are known
    (:func:`~bayes_featsel._validate.check_prior`).
    """
    if isinstance(theta_prior, str):
        if theta_prior != "pooled":
            raise ValueError(
                f"theta_prior must be a number, pseudo-counts over the actions or 'pooled', "
                f"got {theta_prior!r}"
            )
        return True
    check_alpha0_kind(theta_prior, "theta_prior")
    return False


def action_labels(actions: Any) -> list:
    """Action labels from their number or the labels themselves."""
    if isinstance(actions, bool):
        raise TypeError(f"actions must be a number of actions or labels, got {actions!r}")
    if isinstance(actions, int | np.integer):
        return list(range(check_int(actions, "actions", 1)))
    if isinstance(actions, str) or not isinstance(actions, Iterable):
        raise TypeError(f"actions must be a number of actions or labels, got {actions!r}")
    return list(actions)
