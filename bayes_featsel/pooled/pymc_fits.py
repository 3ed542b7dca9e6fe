r"""The pymc fits of the pooled action prior (NUTS, ADVI), θ integrated out.

pymc (and pytensor) are imported here only, inside the functions, so that
``import bayes_featsel`` stays fast.  The model is that of :mod:`bayes_featsel.pooled.model`, with
the parents of levels ≥ 2 fixed at their empirical-Bayes means (the same leave-own-counts-out
means the empirical-Bayes fit uses), so each level's likelihood is a Dirichlet–multinomial:

.. math::

    m &\sim \mathrm{Dir}(1, \dots, 1), \qquad
    \ln κ_ℓ \sim \mathrm{Logistic}(0, 1) \quad (\text{so } κ_ℓ / (1 + κ_ℓ)
    \sim \mathrm{U}(0, 1)),\\
    n_c \mid κ_1, m &\sim \mathrm{DirMult}(N_c, κ_1 m) \quad (c \text{ in level 1}), \qquad
    n_c \mid κ_ℓ \sim \mathrm{DirMult}(N_c, κ_ℓ q_c) \quad (ℓ ≥ 2).

The compiled model is kept per structure (number of levels, |A|) and refitted through
``pm.set_data``, so a second fit of any size skips pytensor's graph compilation.
"""

from __future__ import annotations

import logging
import warnings
from typing import Any

import numpy as np

__all__ = ["MAX_CONTEXTS", "fit_pymc"]

#: Most observed contexts (all levels together) the pymc fits take: the NUTS gradient costs
#: O(C·|A|) per leapfrog step, and empirical Bayes gives the same κ on any size in seconds.
MAX_CONTEXTS = 5000

_MODELS: dict[tuple, Any] = {}


def _model(n_levels: int, n_actions: int) -> Any:
    """The pymc model of ``n_levels`` levels over ``n_actions`` actions (built once)."""
    key = (n_levels, n_actions)
    if key in _MODELS:
        return _MODELS[key]
    import pymc as pm

    with pm.Model() as model:
        m = pm.Dirichlet("m", a=np.ones(n_actions))
        for ell in range(1, n_levels + 1):
            counts = pm.Data(f"counts_{ell}", np.ones((1, n_actions), np.int64))
            totals = pm.Data(f"totals_{ell}", np.full(1, n_actions, np.int64))
            log_kappa = pm.Logistic(f"log_kappa_{ell}", mu=0.0, s=1.0)
            kappa = pm.Deterministic(f"kappa_{ell}", pm.math.exp(log_kappa))
            if ell == 1:
                a = kappa * m[None, :]
            else:
                q = pm.Data(f"q_{ell}", np.full((1, n_actions), 1.0 / n_actions))
                a = kappa * q
            pm.DirichletMultinomial(f"n_{ell}", n=totals, a=a, observed=counts)
    _MODELS[key] = model
    return model


def fit_pymc(
    levels_n: list[np.ndarray],
    qs: list[np.ndarray | None],
    *,
    fit: str,
    draws: int,
    chains: int,
    tune: int,
    seed: int,
) -> tuple[np.ndarray, np.ndarray, Any]:
    """Sample (NUTS) or approximate (ADVI) the posterior of every κ_ℓ and m.

    Parameters
    ----------
    levels_n : list of np.ndarray
        ``(C_ℓ, |A|)`` integer counts of each level's observed contexts.
    qs : list
        Each level's fixed parent means ``(C_ℓ, |A|)`` (None for the first level: m).
    fit : {"nuts", "advi"}
    draws, chains, tune : int
        Posterior draws per chain, chains (NUTS; ADVI draws ``draws × chains`` from its
        approximation) and NUTS tuning steps.
    seed : int

    Returns
    -------
    kappa_draws, m_draws, idata
        ``(S, L)`` and ``(S, |A|)`` flattened draws and the ``arviz.InferenceData``.
    """
    import arviz as az
    import pymc as pm

    n_levels = len(levels_n)
    n_actions = levels_n[0].shape[1]
    model = _model(n_levels, n_actions)
    data: dict[str, np.ndarray] = {}
    for ell, (n, q) in enumerate(zip(levels_n, qs, strict=True), start=1):
        keep = n.sum(axis=1) > 0
        data[f"counts_{ell}"] = n[keep].astype(np.int64)
        data[f"totals_{ell}"] = n[keep].sum(axis=1).astype(np.int64)
        if q is not None:
            data[f"q_{ell}"] = q[keep]
    quiet = logging.getLogger("pymc")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        with model, warnings.catch_warnings():
            # pymc/pytensor deprecations and sampler chatter are not the user's concern;
            # the diagnostics are checked below and warned about by us
            warnings.simplefilter("ignore")
            pm.set_data(data)
            if fit == "nuts":
                idata = pm.sample(
                    draws=draws,
                    tune=tune,
                    chains=chains,
                    cores=1,
                    random_seed=seed,
                    progressbar=False,
                    compute_convergence_checks=False,
                    var_names=["m", *(f"kappa_{ell}" for ell in range(1, n_levels + 1))],
                )
            else:
                approx = pm.fit(
                    n=20_000,
                    method="advi",
                    random_seed=seed,
                    progressbar=False,
                    callbacks=[pm.callbacks.CheckParametersConvergence(diff="relative")],
                )
                idata = approx.sample(draws * chains, random_seed=seed)
    finally:
        quiet.setLevel(level)
    post = idata.posterior
    kappa_draws = np.column_stack(
        [post[f"kappa_{ell}"].values.ravel() for ell in range(1, n_levels + 1)]
    )
    m_draws = post["m"].values.reshape(-1, n_actions)
    if fit == "nuts":
        _check_diagnostics(az, idata, n_levels)
    return kappa_draws, m_draws, idata


def _check_diagnostics(az: Any, idata: Any, n_levels: int) -> None:
    """Warn when r̂ > 1.01, the bulk ESS < 400 or there are divergences."""
    names = [f"kappa_{ell}" for ell in range(1, n_levels + 1)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rhat = az.rhat(idata, var_names=names)
        ess = az.ess(idata, var_names=names, method="bulk")
    worst_rhat = max(float(rhat[v].max()) for v in names)
    worst_ess = min(float(ess[v].min()) for v in names)
    divergent = int(idata.sample_stats["diverging"].sum()) if "sample_stats" in idata else 0
    problems = []
    if not np.isfinite(worst_rhat) or worst_rhat > 1.01:
        problems.append(f"r_hat {worst_rhat:.3f} > 1.01")
    if not np.isfinite(worst_ess) or worst_ess < 400:
        problems.append(f"bulk ESS {worst_ess:.0f} < 400")
    if divergent:
        problems.append(f"{divergent} divergent transitions")
    if problems:
        warnings.warn(
            "pooled_prior(fit='nuts'): the sampler's diagnostics fail ("
            + "; ".join(problems)
            + "): the posterior of κ is not reliable; draw longer (draws=, tune=) or use "
            "fit='empirical_bayes'",
            RuntimeWarning,
            stacklevel=3,
        )
