r"""``fit="nuts"`` of the hierarchical Δ_f: model (c) sampled with pymc's NUTS.

The same model as :mod:`bayes_featsel.selection.hierarchical`, per feature f, over the
coarse contexts c of Φ−f with m_c ≥ 2 observed children v:

- log κ_f − log s ~ Logistic(0, 1), i.e. κ_f/(κ_f + s) ~ U(0, 1) (``kappa_scale``);
- θ_c ~ Dir(m_c·α⁰), sampled;
- n_cv | θ_c, κ_f ~ DirMult(n_cv·, α⁰ + κ_f θ_c): θ_cv integrated, as the quadrature does.

The quadrature integrates θ_c exactly and κ_f on a grid; here NUTS samples (log κ_f, θ_c)
jointly, a cross-check of both integrals.  Each posterior draw of (κ_f, θ_c) is completed by
one conjugate draw θ_cv ~ Dir(α⁰ + κ_f θ_c + n_cv), exact, and Δ_f = Σ_c (n_c/N) I_c with
I_c = H(Σ_v p_v θ_cv) − Σ_v p_v H(θ_cv), p_v = n_cv·/n_c (the data's weights), as the
kernel's ``_mutual`` computes it.  A feature that never takes two observed values within a
coarse context has Δ_f = 0 in every draw, and its log κ_f draws come from the hyperprior.

pymc and pytensor are imported inside :func:`fit_feature` only, so that importing the
package stays light; the sampler's chatter is silenced and its diagnostics (r̂, bulk ESS,
divergences) are checked here and warned about once per call (``RuntimeWarning``).
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from bayes_featsel._kernels import tables
from bayes_featsel._rng import make_seeds
from bayes_featsel.selection import hierarchical as hier

if TYPE_CHECKING:
    from bayes_featsel.selection.methods import Estimate, Tables

__all__ = [
    "CHAINS",
    "DEFAULT_DRAWS",
    "MAX_CHILDREN",
    "TUNE",
    "FeatureFit",
    "delta_from_draws",
    "fit_feature",
    "nuts_estimate",
]

#: Draws of Δ_f when ``draws=0`` (all chains together).
DEFAULT_DRAWS = 1000
#: NUTS chains (run one after another: ``cores=1``) and tuning steps per chain.
CHAINS = 2
TUNE = 1000
#: NUTS's target acceptance: above pymc's 0.8, for the funnel-like coupling of θ_c's
#: posterior width to κ_f (θ_c is pinned by the data at large κ_f, free at small κ_f).
TARGET_ACCEPT = 0.9
#: Most children (all coarse contexts of one feature together) the NUTS fit takes: each
#: leapfrog step costs O(children·|A|), and the quadrature gives the same posterior in
#: seconds at any size.
MAX_CHILDREN = 20_000

#: Diagnostics that make the fit warn: r̂ above, bulk ESS per chain below (Vehtari et al.
#: 2021: r̂ ≤ 1.01, bulk ESS ≥ 100 per chain).
_RHAT_MAX = 1.01
_ESS_PER_CHAIN = 100


@dataclass(frozen=True)
class FeatureFit:
    """The NUTS posterior of one feature's model (c).

    Attributes
    ----------
    log_kappa : np.ndarray
        ``(chains, draws)`` draws of log κ_f.
    log_theta : np.ndarray
        ``(chains, draws, G, |A|)`` draws of log θ_c (G multi-child coarse contexts).
    idata : arviz.InferenceData or None
        The sampler's output (None where the feature has no multi-child context and log κ_f
        was drawn from its hyperprior).
    problems : list of str
        Failed diagnostics (r̂, bulk ESS, divergences), empty when all pass.
    """

    log_kappa: np.ndarray
    log_theta: np.ndarray
    idata: Any
    problems: list[str]


def fit_feature(
    rows: np.ndarray,
    starts: np.ndarray,
    a0: np.ndarray,
    *,
    scale: float,
    draws: int,
    chains: int = CHAINS,
    tune: int = TUNE,
    seed: int,
) -> FeatureFit:
    """Sample (log κ_f, θ_c) of one feature's model (c) with NUTS.

    Parameters
    ----------
    rows : np.ndarray
        ``(M, |A|)`` integer counts of the children, grouped by coarse context
        (:func:`bayes_featsel.selection.hierarchical.children`).
    starts : np.ndarray
        ``(G + 1,)`` group bounds; G = 0 (``starts == [0]``): no multi-child context.
    a0 : np.ndarray
        ``(|A|,)`` α⁰ > 0.
    scale : float
        The hyperprior's scale s.
    draws, chains, tune : int
        Posterior draws per chain, chains, and tuning steps per chain.
    seed : int
        pymc's ``random_seed`` (also seeds the hyperprior draws when G = 0).

    Returns
    -------
    FeatureFit
    """
    n_groups = len(starts) - 1
    n_act = a0.shape[0]
    if n_groups == 0:
        rng = np.random.default_rng(seed)
        u = rng.random((chains, draws))
        log_kappa = np.log(scale) + np.log(u) - np.log1p(-u)  # standard logistic + log s
        return FeatureFit(log_kappa, np.zeros((chains, draws, 0, n_act)), None, [])
    quiet = logging.getLogger("pymc")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            # pytensor's BLAS notice, pymc/pytensor deprecations and the sampler's chatter
            # are not the user's concern; the diagnostics are checked below and warned
            # about by the caller
            warnings.simplefilter("ignore")
            import pymc as pm

            with _model(rows, starts, a0, scale):
                idata = pm.sample(
                    draws=draws,
                    tune=tune,
                    chains=chains,
                    cores=1,
                    random_seed=seed,
                    progressbar=False,
                    compute_convergence_checks=False,
                    target_accept=TARGET_ACCEPT,
                )
    finally:
        quiet.setLevel(level)
    post = idata.posterior
    log_theta = np.log(np.clip(post["theta"].values, 1e-300, None))
    return FeatureFit(post["log_kappa"].values, log_theta, idata, _diagnostics(idata))


def likelihood_terms(
    rows: np.ndarray, starts: np.ndarray, n_actions: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""The children's Dirichlet–multinomial likelihood, reduced to its distinct terms.

    With β_cv = α⁰ + κθ_c, Σ_a β_cva = B⁰ + κ for every child (θ_c is on the simplex), so

    log p(n | κ, θ) = Σ_{cva: n_cva > 0} [log Γ(β_cva + n_cva) − log Γ(β_cva)]
    − Σ_cv [log Γ(B⁰ + κ + n_cv·) − log Γ(B⁰ + κ)]

    (action sequences; the multinomial coefficients are constant).  Equal (c, a, n_cva)
    terms and equal n_cv· are counted once, with their multiplicities.

    Returns
    -------
    cell, count, mult, totals, totals_mult : np.ndarray
        The flat index c·|A| + a of each distinct nonzero term, its n_cva and
        multiplicity; the distinct n_cv· and theirs.
    """
    group = np.repeat(np.arange(len(starts) - 1), np.diff(starts))
    counts = np.rint(rows).astype(np.int64)
    v, a = np.nonzero(counts)
    keys, mult = np.unique(
        np.stack([group[v] * n_actions + a, counts[v, a]], axis=1), axis=0, return_counts=True
    )
    totals, totals_mult = np.unique(counts.sum(axis=1), return_counts=True)
    return keys[:, 0], keys[:, 1], mult, totals, totals_mult


def _model(rows: np.ndarray, starts: np.ndarray, a0: np.ndarray, scale: float) -> Any:
    """The pymc model (c) of one feature's multi-child coarse contexts.

    The children's likelihood is that of ``pm.DirichletMultinomial(n=n_cv·, a=α⁰ + κθ_c)``
    up to a constant, written as a ``pm.Potential`` over its distinct nonzero terms
    (:func:`likelihood_terms`): children hold one to a few counts, so most of the |A| cells
    of each are 0, and the reduced gradient costs about a third of the full one.
    """
    import pymc as pm
    import pytensor.tensor as pt

    n_groups, n_act = len(starts) - 1, a0.shape[0]
    size = np.diff(starts)
    cell, count, mult, totals, totals_mult = likelihood_terms(rows, starts, n_act)
    b0 = float(a0.sum())
    with pm.Model() as model:
        log_kappa = pm.Logistic("log_kappa", mu=float(np.log(scale)), s=1.0)
        theta = pm.Dirichlet("theta", a=size[:, None] * a0[None, :], shape=(n_groups, n_act))
        kappa = pt.exp(log_kappa)
        beta = a0[cell % n_act] + kappa * theta.flatten()[cell]
        numerator = (mult * (pt.gammaln(beta + count) - pt.gammaln(beta))).sum()
        denominator = (
            totals_mult * (pt.gammaln(b0 + kappa + totals) - pt.gammaln(b0 + kappa))
        ).sum()
        pm.Potential("children", numerator - denominator)
    return model


def _diagnostics(idata: Any) -> list[str]:
    """The failed checks of log κ_f's chains: r̂ > 1.01, bulk ESS < 100 per chain, divergences."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import arviz as az

        rhat = float(az.rhat(idata, var_names=["log_kappa"])["log_kappa"])
        ess = float(az.ess(idata, var_names=["log_kappa"], method="bulk")["log_kappa"])
    divergent = int(idata.sample_stats["diverging"].sum())
    ess_min = _ESS_PER_CHAIN * idata.posterior.sizes["chain"]
    problems = []
    if not np.isfinite(rhat) or rhat > _RHAT_MAX:
        problems.append(f"r_hat {rhat:.4f} > {_RHAT_MAX}")
    if not np.isfinite(ess) or ess < ess_min:
        problems.append(f"bulk ESS {ess:.0f} < {ess_min}")
    if divergent:
        problems.append(f"{divergent} divergent transitions")
    return problems


def _log_dirichlet(alpha: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Draw log θ, θ ~ Dir(alpha) over the last axis, in log space (no underflow to 0).

    For a < 1, log Gamma(a) = log Gamma(a + 1) + log U / a (the kernel's
    ``_log_gamma_variate``).
    """
    small = alpha < 1.0
    g = np.log(rng.standard_gamma(np.where(small, alpha + 1.0, alpha)))
    u = rng.random(alpha.shape)
    g = np.where(small, g + np.log(np.maximum(u, 5e-324)) / alpha, g)
    top = g.max(axis=-1, keepdims=True)
    return g - top - np.log(np.exp(g - top).sum(axis=-1, keepdims=True))


def _entropy(log_p: np.ndarray) -> np.ndarray:
    """H(p) over the last axis from log p (p = 0 adds 0)."""
    p = np.exp(log_p)
    return -np.where(p > 0.0, p * log_p, 0.0).sum(axis=-1)


def delta_from_draws(
    rows: np.ndarray,
    starts: np.ndarray,
    a0: np.ndarray,
    log_kappa: np.ndarray,
    log_theta: np.ndarray,
    n_total: float,
    rng: np.random.Generator,
) -> np.ndarray:
    r"""Δ_f (nats) for each draw of (κ_f, θ_c): θ_cv ~ Dir(α⁰ + κ_f θ_c + n_cv), then Σ_c.

    Parameters
    ----------
    rows, starts : np.ndarray
        The children, grouped (as :func:`fit_feature` takes them).
    a0 : np.ndarray
        ``(|A|,)`` α⁰.
    log_kappa : np.ndarray
        ``(S,)`` draws of log κ_f.
    log_theta : np.ndarray
        ``(S, G, |A|)`` draws of log θ_c.
    n_total : float
        N, the counts of the whole table.
    rng : np.random.Generator
        The conjugate draws' randomness.

    Returns
    -------
    np.ndarray
        ``(S,)`` draws of Δ_f = Σ_c (n_c/N) I_c, I_c ≥ 0 (rounding clipped, as ``_mutual``).
    """
    n_groups = len(starts) - 1
    n_draws = log_kappa.shape[0]
    if n_groups == 0:
        return np.zeros(n_draws)
    size = np.diff(starts)
    group = np.repeat(np.arange(n_groups), size)
    n_v = rows.sum(axis=1)
    n_c = np.add.reduceat(n_v, starts[:-1])
    p_v = n_v / n_c[group]  # (M,)
    out = np.zeros(n_draws)
    # in blocks of draws: S·M·|A| gamma variates at once would not fit for large M
    block = max(1, int(4_000_000 // max(rows.size, 1)))
    for lo in range(0, n_draws, block):
        hi = min(n_draws, lo + block)
        kappa = np.exp(log_kappa[lo:hi])[:, None, None]
        beta = a0 + kappa * np.exp(log_theta[lo:hi][:, group]) + rows  # (s, M, |A|)
        log_p = _log_dirichlet(beta, rng)
        p = np.exp(log_p)
        mix = np.zeros((hi - lo, n_groups, rows.shape[1]))
        np.add.at(mix, (slice(None), group), p * p_v[:, None])
        within = np.zeros((hi - lo, n_groups))
        np.add.at(within, (slice(None), group), p_v * _entropy(log_p))
        mix_h = -np.where(mix > 0.0, mix * np.log(np.where(mix > 0.0, mix, 1.0)), 0.0).sum(-1)
        info = np.maximum(mix_h - within, 0.0)  # (s, G)
        out[lo:hi] = info @ n_c / n_total
    return out


def nuts_estimate(t: Tables) -> Estimate:
    """The hierarchical Δ_f with κ_f and θ_c sampled by NUTS (``fit="nuts"``).

    ``options["draws"]`` draws of Δ_f per feature (1000 if 0), from :data:`CHAINS` chains
    of ⌈draws/chains⌉ after :data:`TUNE` tuning steps each, concatenated chain by chain;
    they are kept in ``t.cache["nuts_draws"]`` ``(draws, F)`` for
    :func:`~bayes_featsel.selection.methods.hierarchical_draws`, and each feature's
    ``arviz.InferenceData`` in ``t.cache["nuts_idata"]`` (None where the feature never
    varies within a coarse context).  The mean and sd of Δ_f are those of the draws; the
    posterior of log κ_f (mean, sd, HDI at ``options["hdi_prob"]``) that of its NUTS draws.

    Raises
    ------
    ValueError
        For fractional counts (the Dirichlet–multinomial needs integers) or a feature with
        more than :data:`MAX_CHILDREN` children.

    Warns
    -----
    RuntimeWarning
        When a feature's chains fail r̂ ≤ 1.01 or bulk ESS ≥ 100 per chain of log κ_f, or
        have divergent transitions.
    """
    from bayes_featsel.selection.methods import Estimate

    with warnings.catch_warnings():  # arviz 0.23 announces its 1.0 refactor on import
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az

    rows_all = t.table.rows
    if not np.array_equal(rows_all, np.round(rows_all)):
        raise ValueError(
            "fit='nuts': the Dirichlet-multinomial likelihood needs integer counts; use "
            "fit='quadrature' for weighted counts"
        )
    full, _ = tables.context_posterior(rows_all, t.a0)
    n_total = float(rows_all.sum())
    n_out = int(t.options.get("draws") or DEFAULT_DRAWS)
    per_chain = -(-n_out // CHAINS)
    rng, _ = make_seeds(t.options.get("seed"), 0)
    scale = t.options["kappa_scale"]
    hdi_prob = t.options.get("hdi_prob", 0.94)
    groups = [hier.children(t.table, j) for j in range(len(t.features))]
    for f, (rows, _) in zip(t.features, groups, strict=True):
        if len(rows) > MAX_CHILDREN:
            raise ValueError(
                f"fit='nuts': feature {f!r} has {len(rows):,} children in its coarse contexts, "
                f"too many for NUTS (at most {MAX_CHILDREN:,}); use fit='quadrature', the "
                "same model integrated on a grid"
            )
    draws = np.empty((n_out, len(t.features)))
    kappa = np.empty((len(t.features), 4))
    idatas, problems = [], []
    for j, (rows, starts) in enumerate(groups):
        fit = fit_feature(
            rows, starts, t.a0, scale=scale, draws=per_chain, chains=CHAINS, tune=TUNE,
            seed=int(rng.integers(2**31 - 1)),
        )  # fmt: skip
        log_kappa = fit.log_kappa.reshape(-1)[:n_out]
        chains, per = fit.log_theta.shape[:2]
        log_theta = fit.log_theta.reshape(chains * per, *fit.log_theta.shape[2:])[:n_out]
        draws[:, j] = delta_from_draws(rows, starts, t.a0, log_kappa, log_theta, n_total, rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            interval = az.hdi(log_kappa, hdi_prob=hdi_prob)
        kappa[j] = [log_kappa.mean(), log_kappa.std(ddof=1), *interval]
        idatas.append(fit.idata)
        problems += [f"{t.features[j]!r}: {p}" for p in fit.problems]
    if problems:
        warnings.warn(
            "feature_importance(fit='nuts'): the sampler's diagnostics fail ("
            + "; ".join(problems)
            + "): the posterior of κ_f is not reliable; use fit='quadrature' (the same "
            "model, integrated on a grid) or more draws",
            RuntimeWarning,
            stacklevel=6,  # feature_importance's caller
        )
    t.cache["nuts_draws"] = draws
    t.cache["nuts_idata"] = idatas
    sd = draws.std(axis=0, ddof=1) if n_out > 1 else np.zeros(len(t.features))
    return Estimate(draws.mean(axis=0), sd, full, hier.kappa_variables(kappa))
