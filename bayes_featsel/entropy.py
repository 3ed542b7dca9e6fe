r"""Entropies of action priors (paper Eq. 3–5), plug-in and under Dirichlet posteriors.

All results are in bits unless ``base=`` says otherwise.  Notation (DESIGN §3): n_ia counts,
n_i = Σ_a n_ia, N = Σ_i n_i, α⁰ the hyperprior.

Two posterior models:

``"context"``
    the paper's action priors: θ_i ~ Dir(n_i· + α⁰) independently per context, weighted by
    n_i/N from the data alone (contexts with no mass weigh nothing).
``"joint"``
    p(φ, a) ~ Dir(n + α⁰) over every cell; H(A|Φ) = H(A, Φ) − H(Φ).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice
from bayes_featsel._kernels import sampling, tables
from bayes_featsel._rng import make_seeds
from bayes_featsel._validate import check_counts
from bayes_featsel.counts._table import (
    DEFAULT_PRIOR,
    MODELS,
    check_base,
    check_draws,
    check_joint_draws,
    prepare,
    prior_attr,
    refuse_sparse_joint,
    require_joint_mass,
    require_mass,
    resolve_prior,
    units,
)

__all__ = [
    "METHODS",
    "EntropyMethod",
    "conditional_entropy",
    "entropy_moments",
    "posterior_entropy",
]


def _plugin(table: tables.Table, a0: None, variance: bool) -> tuple[float, float]:
    require_mass(table, "the plug-in H(A|Φ)")
    return tables.plugin_conditional_entropy(table.rows), 0.0


def _context(table: tables.Table, a0: np.ndarray, variance: bool) -> tuple[float, float]:
    require_mass(table, "the per-context weights n_i/N")
    return tables.context_posterior(table.rows, a0)


def _joint(table: tables.Table, a0: np.ndarray, variance: bool) -> tuple[float, float]:
    require_joint_mass(table, a0)
    return tables.joint_posterior(table, a0, variance=variance)


def _context_draws(counts, table, a0, n_draws, seed) -> np.ndarray:
    _, seeds = make_seeds(seed, n_draws)
    return sampling.table_draws([table.rows], a0, seeds)[:, 0]


def _joint_draws(counts, table, a0, n_draws, seed) -> np.ndarray:
    rng, _ = make_seeds(seed, n_draws)
    check_joint_draws(counts.shape)
    return sampling.joint_draws(counts.values + a0, n_draws, rng)[:, 0]


class EntropyMethod(NamedTuple):
    """A registered estimate of H(A|Φ): its moments and, for a posterior, its draws (nats)."""

    #: ``(table, a0, variance) -> (value or posterior mean, posterior variance or 0)``.
    moments: Callable[[tables.Table, Any, bool], tuple[float, float]]
    #: ``(counts, table, a0, n_draws, seed) -> (n_draws,)`` draws; None for the plug-in.
    draws: Callable[..., np.ndarray] | None = None
    #: α⁰ per cell for ``prior=None``; None: the method takes no prior.
    default_prior: float | None = DEFAULT_PRIOR


#: ``(method, model)`` → its estimate.  The plug-in has no posterior model: it is
#: registered under ``"context"``.  ``method=`` offers the methods in the order of their
#: first line here, and ``model=`` the models registered for the method.
METHODS: dict[tuple[str, str], EntropyMethod] = {
    ("plugin", "context"): EntropyMethod(_plugin, default_prior=None),
    ("posterior", "context"): EntropyMethod(_context, _context_draws),
    ("posterior", "joint"): EntropyMethod(_joint, _joint_draws),
}


def _method(method: Any, model: Any) -> EntropyMethod:
    """The registry's entry of ``(method, model)``, or a ``ValueError`` naming the choices."""
    check_choice(method, "method", tuple(dict.fromkeys(name for name, _ in METHODS)))
    check_choice(model, "model", MODELS)
    if (method, model) not in METHODS:
        offered = [m for name, m in METHODS if name == method]
        label = "plug-in" if method == "plugin" else method
        raise ValueError(
            f"model: the {label} entropy has no posterior model {model!r}; use model="
            + " or ".join(repr(m) for m in offered)
        )
    return METHODS[method, model]


def conditional_entropy(
    counts: xr.DataArray,
    *,
    method: str = "plugin",
    model: str = "context",
    prior: Any = None,
    base: float = 2,
) -> xr.DataArray:
    r"""Entropy of the action set given the features, H_φ = H(A|Φ) (Eq. 3–5).

    Parameters
    ----------
    counts : xr.DataArray
        Count tensor α, dims ``(*features, "action")`` (a ``task`` dim is summed out).
    method : {"plugin", "posterior"}
        ``"plugin"``: Eq. 5 with θ = α/Σα, i.e. :math:`\sum_i (n_i/N) H(n_{i\cdot}/n_i)`;
        ``"posterior"``: the posterior mean E[H(A|Φ)] under ``model``.
    model : {"context", "joint"}
        Posterior model (see the module docstring); only ``"context"`` for the plug-in.
    prior : float or array_like, optional
        Hyperprior α⁰, a scalar per cell or pseudo-counts over ``action`` (posterior only,
        default 0.5 per cell: with the plug-in it would have no effect and is a
        ``ValueError``).  A θ table, a count tensor or a fitted prior is a ``TypeError``.
    base : float, default 2
        Logarithm base (2: bits, e: nats).

    Returns
    -------
    xr.DataArray
        A scalar; every feature dim and ``action`` disappear.
    """
    entry = _method(method, model)
    ln_base = check_base(base)
    counts, _, table = prepare(counts)
    refuse_sparse_joint(counts, model)
    a0 = resolve_prior(prior, counts, method, table, default=entry.default_prior)
    value, _ = entry.moments(table, a0, False)
    attrs = {"method": method, "model": model, "prior": prior_attr(a0), "units": units(base)}
    return xr.DataArray(value / ln_base, attrs=attrs, name="H")


def entropy_moments(
    alpha: xr.DataArray, dim: Hashable = "action", *, base: float = 2
) -> xr.Dataset:
    r"""Closed-form E[H(p)] and Var[H(p)] of p ~ Dir(α) along ``dim``, per context.

    :math:`E[H] = \psi(A+1) - \sum_k (\alpha_k/A)\psi(\alpha_k+1)`, A = Σα_k; Var[H] in ψ and
    ψ′ (Wolpert & Wolf 1995; Hutter 2002).  A zero entry drops out; a context with at most
    one non-zero entry (or no mass) gives 0 and 0.

    Parameters
    ----------
    alpha : xr.DataArray
        Dirichlet parameters, finite and ≥ 0.
    dim : str, default "action"
        The categorical dim.
    base : float, default 2
        Logarithm base.

    Returns
    -------
    xr.Dataset
        ``mean`` and ``var`` (in base-``base`` units and their square); ``dim`` disappears,
        every other dim stays.
    """
    if not isinstance(alpha, xr.DataArray):
        raise TypeError(f"alpha must be an xarray.DataArray, got {type(alpha).__name__}")
    if dim not in alpha.dims:
        raise ValueError(f"dim: {dim!r} is not a dim of alpha; its dims are {list(alpha.dims)}")
    ln_base = check_base(base)
    if dim != "action" and "action" in alpha.dims:
        raise ValueError(
            f"dim: alpha has an 'action' dim but the categorical dim is {dim!r}; "
            "sum or select 'action' first"
        )
    alpha = check_counts(alpha.rename({dim: "action"}) if dim != "action" else alpha, "alpha")
    other = [d for d in alpha.dims if d != "action"]
    arr = alpha.transpose(*other, "action").values
    mean, var = tables.entropy_moments(arr)
    # the coords of the other dims as they are (a Coordinates object keeps a plain coord of
    # an int-named dim plain: xarray cannot index it)
    along = [k for k, v in alpha.coords.items() if "action" in v.dims]
    coords = alpha.drop_vars(along).isel(action=0, drop=True).coords
    out = xr.Dataset(
        {"mean": (other, mean / ln_base), "var": (other, var / ln_base**2)}, coords=coords
    )
    out.attrs = {"units": units(base), "description": "moments of H(p), p ~ Dir(alpha)"}
    return out


def posterior_entropy(
    counts: xr.DataArray,
    *,
    model: str = "context",
    prior: Any = None,
    draws: int = 0,
    seed: int | np.random.Generator | None = None,
    base: float = 2,
) -> xr.Dataset:
    """Posterior of H(A|Φ): closed-form mean and variance, and draws on request.

    Parameters
    ----------
    counts : xr.DataArray
        Count tensor α.
    model : {"context", "joint"}
        Posterior model (module docstring).
    prior : float or array_like, optional
        Hyperprior α⁰, a scalar per cell or pseudo-counts over ``action`` (default 0.5 per
        cell).  A θ table, a count tensor or a fitted prior is a ``TypeError``.
    draws : int, default 0
        Number of posterior draws of H(A|Φ); Gamma variates are drawn in log space where
        α < 0.1.
    seed : int or np.random.Generator, optional
        Randomness for the draws.
    base : float, default 2
        Logarithm base.

    Returns
    -------
    xr.Dataset
        Scalars ``mean`` and ``var`` (closed form); ``draws`` with dims (``chain``, ``draw``)
        when ``draws > 0``.
    """
    entry = _method("posterior", model)
    ln_base = check_base(base)
    n_draws = check_draws(draws)
    counts, _, table = prepare(counts)
    refuse_sparse_joint(counts, model)
    a0 = resolve_prior(prior, counts, "posterior", table, default=entry.default_prior)
    mean, var = entry.moments(table, a0, True)
    data: dict[str, Any] = {"mean": mean / ln_base, "var": var / ln_base**2}
    if n_draws:
        h = entry.draws(counts, table, a0, n_draws, seed)
        data["draws"] = (("chain", "draw"), (h / ln_base)[None, :])
    out = xr.Dataset(data)
    if n_draws:
        out = out.assign_coords(chain=[0], draw=np.arange(n_draws))
    out.attrs = {"model": model, "prior": prior_attr(a0), "units": units(base)}
    return out
