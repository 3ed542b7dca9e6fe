r"""The importance methods of :func:`~bayes_featsel.feature_importance`, one each.

Each method is one function of the reduced counts (:class:`Tables`) that returns an
:class:`Estimate` (Δ_f per feature, its posterior sd or None, and the value of the full set),
all in nats; a method with posterior draws has a second function that returns the draws of
Δ_f.  :data:`METHODS` maps ``(method, model)`` to them, and ``feature_importance`` does the
rest once for every method: it checks the arguments, reduces the counts, scales to ``base``,
takes the sd from the draws where the method has no other, adds the HDI and the attrs.

Adding a method is one function here and one line in :data:`METHODS`; its name becomes a
choice of ``method=`` (and of ``select_features(method=...)``) by that line alone.  The
prior's default is the entry's ``default_prior`` (the plug-in takes none, the others α⁰ = 0.5
per cell; :func:`default_prior` reads it by method name), and ``positive_prior`` says the
method needs α⁰ > 0 (the evidence).
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from bayes_featsel._kernels import sampling, tables
from bayes_featsel._rng import make_seeds
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.counts._table import (
    DEFAULT_PRIOR,
    ContextTable,
    check_joint_draws,
    require_joint_mass,
    require_mass,
)
from bayes_featsel.selection._delta import Partition, delta_draws, delta_moments, partitions

__all__ = ["METHODS", "Estimate", "Method", "Tables", "default_prior"]


@dataclass(frozen=True)
class Tables:
    """The counts as every method gets them, reduced once by ``feature_importance``.

    Attributes
    ----------
    counts : xr.DataArray or SparseCounts
        Validated, ``task`` summed out, ``action`` last.
    features : list
        The feature dims, in order (one Δ_f each).
    table : tables.Table
        The observed contexts of the full set Φ.
    coarse : Sequence of tables.Table
        The observed contexts of Φ−f, one per feature, in order.
    a0 : np.ndarray or None
        α⁰ per action (None for the plug-in).
    shape : tuple of int
        K_f per feature.
    sparse : bool
        The counts are sparse (:attr:`~bayes_featsel.counts._table.ContextTable.sparse`).
    cache : dict
        Work that a method's estimate and its draws share within one call (e.g. the fine
        contexts grouped by their coarse context); empty at first.
    """

    counts: xr.DataArray | SparseCounts
    features: list[Hashable]
    table: tables.Table
    coarse: Sequence[tables.Table]
    a0: np.ndarray | None
    shape: tuple[int, ...]
    sparse: bool = False
    cache: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    #: The method's own options (:attr:`Method.options`), checked, by name.
    options: dict[str, Any] = field(default_factory=dict)


class Estimate(NamedTuple):
    """What a method returns, in nats (``feature_importance`` scales it to ``base``)."""

    #: Δ_f per feature, ``(F,)``.
    delta: np.ndarray
    #: The posterior sd of Δ_f, ``(F,)``; None where the method has no closed form (the
    #: sd then comes from the draws, when there are draws, and is absent otherwise).
    sd: np.ndarray | None
    #: ``attrs["H_full"]``: H(A|Φ) of the full set (the fine log evidence for the evidence).
    full: float
    #: Further variables of the result, name → (dims, values), not scaled by ``base``
    #: (the hierarchical method's posterior of log κ_f).
    extra: dict[str, tuple[Any, np.ndarray]] | None = None


#: Draws of Δ_f of a posterior method: ``(tables, n_draws, seed) -> (n_draws, F)`` in nats,
#: from the generator that ``seed`` makes (``make_seeds(seed, n_draws)`` first, so that
#: every model uses the caller's stream alike).
DrawsFn = Callable[[Tables, int, Any], np.ndarray]


class Method(NamedTuple):
    """A registered importance method: its estimate, its draws and its units."""

    estimate: Callable[[Tables], Estimate]
    draws: DrawsFn | None = None
    #: Fixed units (the value is not an entropy, so ``base`` does not apply); None: the
    #: entropy units of ``base``.
    units: str | None = None
    #: α⁰ per cell for ``prior=None``; None: the method takes no prior.
    default_prior: float | None = DEFAULT_PRIOR
    #: Whether the method needs α⁰ > 0 (a log evidence of zero pseudo-counts is undefined).
    positive_prior: bool = False
    #: The method's own options of ``feature_importance`` (``kappa_scale``, ...) and the
    #: function that checks them: ``(options, n_actions) -> checked``; () and None: none.
    options: tuple[str, ...] = ()
    check_options: Callable[[dict[str, Any], int], dict[str, Any]] | None = None


# ----------------------------------------------------------------------------- estimates
def plugin(t: Tables) -> Estimate:
    """Eq. 5: the plug-in H(A|Φ−f) − H(A|Φ), a conditional mutual information ≥ 0."""
    require_mass(t.table, "the plug-in H(A|Φ)")
    full = tables.plugin_conditional_entropy(t.table.rows)
    if t.sparse:
        # N·Δ_f over the coarse contexts that hold two or more fine ones (the others add 0):
        # with many features almost every coarse context holds one
        delta = np.array(
            [
                tables.plugin_delta_grouped(t.table.rows, *tables.leave_out_groups(t.table, j))
                for j in range(len(t.features))
            ]
        )  # fmt: skip
    else:  # H(A|Φ−f) − H(A|Φ) as Eq. 5 reads (dense tables are small; values as before)
        delta = np.array([tables.plugin_conditional_entropy(c.rows) for c in t.coarse]) - full
    # Δ_f is a conditional mutual information, ≥ 0 exactly; clip rounding only (a larger
    # negative value would be a bug, and stays visible)
    delta = np.where(np.abs(delta) <= 1e-12 * max(1.0, abs(full)), np.abs(delta), delta)
    return Estimate(delta, None, full)


def evidence(t: Tables) -> Estimate:
    """Log Bayes factor of fine contexts Dir(α⁰·1) against coarse Dir(K_f·α⁰·1) (BDeu)."""
    full = tables.log_evidence(t.table.rows, t.a0)
    coarse = [
        tables.log_evidence(c.rows, k * t.a0) for c, k in zip(t.coarse, t.shape, strict=True)
    ]
    return Estimate(full - np.array(coarse), None, full)


def _parts(t: Tables) -> list[Partition]:
    """The fine contexts grouped by coarse context, once per call (estimate and draws)."""
    if "parts" not in t.cache:
        t.cache["parts"] = partitions(t.table, t.features)
    return t.cache["parts"]


def posterior_context(t: Tables) -> Estimate:
    """Model (b): the posterior of Δ_f = Σ_c w_c I_c(A; F), one Dirichlet per coarse context.

    Within each coarse context c of Φ−f, the K_f·|A| fine cells (every value of f, observed
    or not) are Dir(n_c·· + α⁰); Δ_f is then a conditional mutual information, ≥ 0 in every
    draw, with closed-form mean and variance (:mod:`bayes_featsel._kernels.mutual`).  The
    value of the full set is the per-context posterior mean of H(A|Φ) (θ_i ~ Dir(n_i + α⁰),
    weights n_i/N), as :func:`bayes_featsel.posterior_entropy` gives it; model (b) has no
    single fine table (each feature its own partition), so Δ_f is not H(A|Φ−f) minus it.
    """
    require_mass(t.table, "the per-context weights n_i/N")
    full, _ = tables.context_posterior(t.table.rows, t.a0)
    mean, var = delta_moments(_parts(t), t.a0)
    return Estimate(mean, np.sqrt(var), full)


def posterior_joint(t: Tables) -> Estimate:
    """p(φ, a) ~ Dir(n + α⁰): the coarse table is Dir(n.sum(f) + K_f·α⁰) by aggregation."""
    require_joint_mass(t.table, t.a0)
    full, _ = tables.joint_posterior(t.table, t.a0, variance=False)
    coarse = [
        tables.joint_posterior(c, k * t.a0, variance=False)[0]
        for c, k in zip(t.coarse, t.shape, strict=True)
    ]
    return Estimate(np.array(coarse) - full, None, full)


# ----------------------------------------------------------------------------- draws
def context_draws(t: Tables, n_draws: int, seed: Any) -> np.ndarray:
    """Draws of Δ_f under :func:`posterior_context` (model (b)), one stream per draw.

    Every draw of feature f draws each coarse context's cells once; two features' draws use
    different partitions of the same counts, so a row of draws is not one joint draw of all
    Δ_f (compare features by their own posteriors, not draw by draw).
    """
    _, seeds = make_seeds(seed, n_draws)
    require_mass(t.table, "the per-context weights n_i/N")
    return delta_draws(_parts(t), t.a0, seeds)


def joint_draws(t: Tables, n_draws: int, seed: Any) -> np.ndarray:
    """Draws of Δ_f under :func:`posterior_joint`: every cell of the dense table per draw."""
    rng, _ = make_seeds(seed, n_draws)
    check_joint_draws(t.counts.shape)
    h = sampling.joint_draws(t.counts.values + t.a0, n_draws, rng)
    return h[:, 1:] - h[:, :1]


def hierarchical(t: Tables) -> Estimate:
    """Model (c): θ_cv ~ Dir(α⁰ + κ_f θ_c), κ_f integrated on a grid (or by NUTS).

    See :mod:`bayes_featsel.selection.hierarchical`.  ``extra`` holds the posterior of
    log κ_f: mean, sd and HDI (at ``options["hdi_prob"]``).
    """
    from bayes_featsel.selection import hierarchical as hier

    if not t.features:
        raise ValueError(
            "counts: method='hierarchical' needs at least one feature dim to leave out "
            "(the counts have only 'action')"
        )
    require_mass(t.table, "the per-context weights n_i/N")
    full, _ = tables.context_posterior(t.table.rows, t.a0)
    if t.options["fit"] == "nuts":
        return hier.nuts_estimate(t)
    n_total = float(t.table.rows.sum())
    scale, grid = t.options["kappa_scale"], t.options["kappa_grid"]
    if t.options["given"] is None:  # Algorithm 2: each feature given all the others
        posts = [
            hier.fit_kappa(t.table, j, t.a0, scale=scale, grid=grid)
            for j in range(len(t.features))
        ]
    else:
        context = ContextTable(dict.fromkeys(t.features), [], t.table)
        posts = []
        for f, others in zip(
            t.features, hier.conditioning_sets(t.features, t.options["given"]), strict=True
        ):
            sub = context.keep([*others, f])
            j = list(sub.labels).index(f)
            posts.append(hier.fit_kappa(sub.table, j, t.a0, scale=scale, grid=grid))
    t.cache["kappa"] = posts
    moments = np.array([hier.hierarchical_moments(p, t.a0, n_total) for p in posts])
    kappa = np.array([[p.mean, p.sd, *p.hdi(t.options["hdi_prob"])] for p in posts])
    extra = hier.kappa_variables(kappa)
    extra["delta_mcse"] = ("feature", moments[:, 2])  # scaled to base by the caller
    return Estimate(moments[:, 0], np.sqrt(moments[:, 1]), full, extra)


def hierarchical_draws(t: Tables, n_draws: int, seed: Any) -> np.ndarray:
    """Draws of Δ_f under :func:`hierarchical`: joint draws of (κ_f, θ_c, θ_cv)."""
    from bayes_featsel.selection import hierarchical as hier

    if t.options["fit"] == "nuts":
        return t.cache["nuts_draws"]
    rng, _ = make_seeds(seed, n_draws)
    n_total = float(t.table.rows.sum())
    posts = t.cache["kappa"]
    return np.stack([hier.hierarchical_draws(p, t.a0, n_total, n_draws, rng) for p in posts], 1)


def _check_hierarchical(options: dict[str, Any], n_actions: int) -> dict[str, Any]:
    from bayes_featsel.selection import hierarchical as hier

    return hier.check_options(options, n_actions)


#: ``(method, model)`` → its functions.  The plug-in and the evidence have no posterior
#: model: they are registered under the default ``"context"``, which their results record.
#: ``method=`` offers the methods in the order of their first line here.
METHODS: dict[tuple[str, str], Method] = {
    ("plugin", "context"): Method(plugin, default_prior=None),
    ("posterior", "context"): Method(posterior_context, draws=context_draws),
    ("posterior", "joint"): Method(posterior_joint, draws=joint_draws),
    ("evidence", "context"): Method(
        evidence, units="nats (log Bayes factor)", positive_prior=True
    ),
    ("hierarchical", "context"): Method(
        hierarchical,
        draws=hierarchical_draws,
        options=("kappa_scale", "kappa_grid", "fit", "given"),
        check_options=_check_hierarchical,
    ),
}


def default_prior(method: str) -> float | None:
    """The default α⁰ per cell of ``method`` (its first registered model's entry)."""
    return next(entry.default_prior for (name, _), entry in METHODS.items() if name == method)
