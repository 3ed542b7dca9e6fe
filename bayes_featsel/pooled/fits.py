r"""Fits of the pooled action prior's concentrations κ (scipy): empirical Bayes and predictive.

The model and the notation are those of :mod:`bayes_featsel.pooled.model`.  Everything here works
on plain arrays of observed contexts.

Dirichlet–multinomial marginal of one context's counts n_c (N_c = Σ_a n_ca) under
θ_c ~ Dir(β_c), θ integrated out, up to the multinomial coefficient (free of β):

.. math::

    \ln p(n_c \mid β_c) = \ln Γ(B_c) - \ln Γ(B_c + N_c)
        + \sum_{a: n_{ca} > 0} \left[\ln Γ(β_{ca} + n_{ca}) - \ln Γ(β_{ca})\right],
    \qquad B_c = \sum_a β_{ca}.

Only observed cells enter the sum, and contexts are summarised by the multiplicities of their
totals (and, at the first level, of each action's counts), so a fit costs one pass over the
observed contexts.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize, minimize_scalar
from scipy.special import digamma, gammaln

__all__ = [
    "EDGE_FACTOR",
    "KAPPA_BOUNDS",
    "PREDICTIVE_BOUNDS",
    "dm_loglik",
    "edges",
    "fit_first_level",
    "fit_kappa",
    "leave_out_parent",
    "level_means",
    "predictive_objective",
]

#: Range searched for every κ (and every β_a = κ m_a of the first level) by empirical Bayes.
KAPPA_BOUNDS: tuple[float, float] = (1e-6, 1e8)

#: Range searched for every κ by the predictive fit.
PREDICTIVE_BOUNDS: tuple[float, float] = (1e-3, 1e6)

#: A κ within this factor of an end of its range is at the range's edge (:func:`edges`).
EDGE_FACTOR: float = 10.0


def _multiplicities(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    values, mult = np.unique(x, return_counts=True)
    return values, mult.astype(np.float64)


def fit_first_level(n: np.ndarray) -> tuple[float, np.ndarray, float]:
    r"""Maximise Σ_c ln p(n_c | κ m) in κ and m (the first level under the root).

    The free parameters are β = κ m > 0 (κ = Σβ, m = β/κ), optimised in log β with the exact
    gradient ∂/∂β_a = Σ_c [ψ(β_a + n_ca) − ψ(β_a)] + Σ_c [ψ(B) − ψ(B + N_c)] (L-BFGS-B).

    Parameters
    ----------
    n : np.ndarray
        ``(C, |A|)`` counts of the level's observed contexts.

    Returns
    -------
    kappa, m, loglik : float, np.ndarray, float
        The maximiser and the maximum of the log marginal likelihood (nats).
    """
    n_actions = n.shape[1]
    totals = n.sum(axis=1)
    nu, nw = _multiplicities(totals[totals > 0])
    per_action = [_multiplicities(n[:, a][n[:, a] > 0]) for a in range(n_actions)]

    def negative(u: np.ndarray) -> tuple[float, np.ndarray]:
        beta = np.exp(u)
        b = beta.sum()
        value = float(np.sum(nw * (gammaln(b) - gammaln(b + nu))))
        common = float(np.sum(nw * (digamma(b) - digamma(b + nu))))
        grad = np.empty(n_actions)
        for a, (v, w) in enumerate(per_action):
            value += float(np.sum(w * (gammaln(beta[a] + v) - gammaln(beta[a]))))
            grad[a] = beta[a] * (common + np.sum(w * (digamma(beta[a] + v) - digamma(beta[a]))))
        return -value, -grad

    share = (n.sum(axis=0) + 0.5) / (n.sum() + 0.5 * n_actions)
    lo, hi = np.log(KAPPA_BOUNDS)
    best = None
    for kappa0 in (1.0, 30.0):  # two starts: a flat likelihood in κ leaves the start
        res = minimize(
            negative,
            np.log(kappa0 * share),
            jac=True,
            method="L-BFGS-B",
            bounds=[(lo, hi)] * n_actions,
        )
        if best is None or res.fun < best.fun:
            best = res
    beta = np.exp(best.x)
    kappa = float(beta.sum())
    return kappa, beta / kappa, -float(best.fun)


def _dm_loglik_of(n: np.ndarray, q: np.ndarray):
    """κ ↦ Σ_c ln p(n_c | κ q_c), the counts' summaries computed once."""
    totals = n.sum(axis=1)
    nu, nw = _multiplicities(totals[totals > 0])
    seen = n > 0
    nv, qv = n[seen], q[seen]

    def loglik(kappa: float) -> float:
        return float(
            np.sum(nw * (gammaln(kappa) - gammaln(kappa + nu)))
            + np.sum(gammaln(kappa * qv + nv) - gammaln(kappa * qv))
        )

    return loglik


def dm_loglik(kappa: float, n: np.ndarray, q: np.ndarray) -> float:
    """Σ_c ln p(n_c | κ q_c) for fixed means q (``(C, |A|)``, rows summing to 1)."""
    return _dm_loglik_of(n, q)(kappa)


def fit_kappa(n: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    """Maximise Σ_c ln p(n_c | κ q_c) in κ alone (a level under a fixed parent).

    A log-spaced grid over :data:`KAPPA_BOUNDS` (41 points), then Brent's bounded method
    between the best point's neighbours.

    Returns
    -------
    kappa, loglik : float, float
    """
    loglik = _dm_loglik_of(n, q)

    def negative(log_kappa: float) -> float:
        return -loglik(np.exp(log_kappa))

    grid = np.linspace(*np.log(KAPPA_BOUNDS), 41)
    values = np.array([negative(g) for g in grid])
    i = int(np.argmin(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = minimize_scalar(negative, bounds=(lo, hi), method="bounded")
    x, fun = (res.x, res.fun) if res.fun <= values[i] else (grid[i], values[i])
    return float(np.exp(x)), -float(fun)


def leave_out_parent(
    n: np.ndarray, parent: np.ndarray, parent_n: np.ndarray, grand: np.ndarray, kappa: float
) -> np.ndarray:
    r"""Each context's parent mean from the parent's *other* counts.

    q_c = (n_{p(c)} − n_c + κ_p θ_{pp(c)}) / (N_{p(c)} − N_c + κ_p): the parent's posterior
    mean without the context's own counts, so that a context alone in its parent does not
    fit κ to itself.

    Parameters
    ----------
    n : np.ndarray
        ``(C, |A|)`` the level's counts.
    parent : np.ndarray
        ``(C,)`` parent index of each context.
    parent_n : np.ndarray
        ``(P, |A|)`` the parent level's counts.
    grand : np.ndarray
        ``(P, |A|)`` the posterior mean θ of each parent's own parent.
    kappa : float
        The parent level's κ.
    """
    other = parent_n[parent] - n
    np.maximum(other, 0.0, out=other)  # rounding of float counts
    post = other + kappa * grand[parent]
    return post / post.sum(axis=1, keepdims=True)


def level_means(
    n: np.ndarray, parent: np.ndarray, above: np.ndarray, kappa_draws: np.ndarray
) -> np.ndarray:
    r"""E[θ_c] of every observed context of one level, its parents at their means.

    θ̄_c = E_κ[(n_c + κ θ̄_{p(c)}) / (N_c + κ)]: exact for a point κ; for posterior draws of
    κ the expectation is the mean over draws of the two weights 1/(N_c + κ) and
    κ/(N_c + κ), computed once per distinct N_c.

    Parameters
    ----------
    n : np.ndarray
        ``(C, |A|)`` counts of the level's observed contexts.
    parent : np.ndarray
        ``(C,)`` parent indices into ``above``.
    above : np.ndarray
        ``(P, |A|)`` the parents' θ̄ (one row, m, under the root).
    kappa_draws : np.ndarray
        ``(S,)`` draws of the level's κ (S = 1 for a point estimate).
    """
    totals = n.sum(axis=1)
    nu, inverse = np.unique(totals, return_inverse=True)
    k = np.asarray(kappa_draws, dtype=np.float64).reshape(1, -1)
    w_data = np.mean(1.0 / (nu[:, None] + k), axis=1)[inverse]
    w_prior = np.mean(k / (nu[:, None] + k), axis=1)[inverse]
    theta = n * w_data[:, None] + above[parent] * w_prior[:, None]
    theta /= theta.sum(axis=1, keepdims=True)  # exact already; removes rounding
    return theta


def edges(
    kappa: np.ndarray, bounds: tuple[float, float], first_scale: float = 1.0
) -> list[str | None]:
    r"""Which κ_ℓ lie at an edge of the range their fit searched.

    κ_ℓ is at the upper edge when κ_ℓ ≥ hi / :data:`EDGE_FACTOR` and at the lower edge when
    κ_ℓ ≤ :data:`EDGE_FACTOR` · lo (for the first level of empirical Bayes, whose κ_1 = Σ_a β_a
    sums |A| bounded β_a, the lower end is |A|·lo: ``first_scale``).  There the score is flat
    towards the end (κ ≫ every context's count N_c, or κ ≪ it), so the maximum may lie beyond
    the range: the level's contexts equal their parent's θ̄ (upper), or keep their own counts
    whatever their parent (lower).

    Parameters
    ----------
    kappa : np.ndarray
        ``(K,)`` κ of each non-root level, coarse to fine.
    bounds : tuple of float
        ``(lo, hi)``: :data:`KAPPA_BOUNDS` or :data:`PREDICTIVE_BOUNDS`.
    first_scale : float, default 1
        Factor on ``lo`` for the first level.

    Returns
    -------
    list of {"upper", "lower", None}
        One per level.
    """
    lo, hi = bounds
    out: list[str | None] = []
    for ell, k in enumerate(np.asarray(kappa, dtype=np.float64)):
        low = lo * (first_scale if ell == 0 else 1.0)
        if k >= hi / EDGE_FACTOR:
            out.append("upper")
        elif k <= low * EDGE_FACTOR:
            out.append("lower")
        else:
            out.append(None)
    return out


def predictive_objective(
    rows: np.ndarray,
    task: np.ndarray,
    others: list[np.ndarray],
    parents: list[np.ndarray],
    root_other: np.ndarray,
) -> Callable[..., tuple]:
    r"""The leave-one-task-out predictive score as a function of log κ (one per level).

    For an entry e (a finest context observed in task t) θ^{−t} is built from the counts of
    the other tasks: θ_0 = (o_0 + 1)/(O_0 + |A|) at the root (a uniform Dir(1) hyperprior on
    m), then θ_ℓ = (o_ℓ + κ_ℓ θ_{ℓ−1}) / (O_ℓ + κ_ℓ), with o_ℓ the other tasks' counts of
    the entry's level-ℓ context.  The score is the mean over the T scored tasks of
    Σ_{e ∈ t} Σ_a n_ea ln θ_L(a) / Σ_{e ∈ t} Σ_a n_ea (nats): each counted (state, action)
    pair scored as a state, as :func:`bayes_featsel.task_predictive` does from counts.

    θ_ℓ^{−t} depends on the entry through its level-ℓ context and its task only, so each
    level is computed once per observed (level-ℓ context, task) pair, a "unit", and each unit
    points to its parent unit (the same task's parent context).  The gradient is exact: with
    w_ℓ = κ_ℓ / (O_ℓ + κ_ℓ),

    .. math::

        \frac{∂θ_ℓ}{∂ \ln κ_ℓ} = w_ℓ (θ_{ℓ−1} − θ_ℓ), \qquad
        \frac{∂θ_L}{∂ \ln κ_ℓ} = \Bigl(\prod_{j > ℓ} w_j\Bigr) w_ℓ (θ_{ℓ−1} − θ_ℓ),

    and ∂score/∂ ln κ_ℓ = (1/T) Σ_t Σ_{e ∈ t} Σ_a (n_ea / (N_t θ_L(a))) ∂θ_L(a)/∂ ln κ_ℓ,
    accumulated from the finest level down (the chain rule through each unit's parent).

    Parameters
    ----------
    rows : np.ndarray
        ``(E, |A|)`` counts of each (finest context, task) entry.
    task : np.ndarray
        ``(E,)`` task index of each entry.
    others : list of np.ndarray
        Per non-root level, coarse to fine: ``(U_ℓ, |A|)`` the other tasks' counts of each
        unit's context.  The finest level's units are the entries, in ``rows`` order.
    parents : list of np.ndarray
        Per non-root level: ``(U_ℓ,)`` each unit's parent unit (at the first level: its row
        of ``root_other``).
    root_other : np.ndarray
        ``(U_0, |A|)`` the other tasks' total counts (one row per task).

    Returns
    -------
    score : callable
        ``score(log_kappa) -> (mean over tasks, per-task scores)``;
        ``score(log_kappa, gradient=True)`` adds the gradient ``(K,)`` of the mean.
    """
    n_actions = rows.shape[1]
    tasks, t_inv = np.unique(task, return_inverse=True)
    weight = rows.sum(axis=1)
    per_task_n = np.bincount(t_inv, weights=weight, minlength=len(tasks))
    scored = per_task_n > 0
    theta0 = (root_other + 1.0) / (root_other.sum(axis=1, keepdims=True) + n_actions)
    other_tot = [o.sum(axis=1, keepdims=True) for o in others]
    sizes = [len(root_other)] + [len(o) for o in others]
    seen = rows > 0
    entry_of_cell = np.nonzero(seen)[0]
    # d mean / d θ_L(a) per entry, times θ_L(a): n_ea / N_t / T
    scale = np.where(scored, 1.0 / np.where(scored, per_task_n, 1.0), 0.0) / scored.sum()
    weighted = rows * scale[t_inv][:, None]

    def score(log_kappa: np.ndarray, gradient: bool = False) -> tuple:
        thetas, ws = [theta0], []
        for o, tot, up, lk in zip(others, other_tot, parents, np.atleast_1d(log_kappa),
                                  strict=True):  # fmt: skip
            k = np.exp(lk)
            w = k / (tot + k)
            thetas.append((o + k * thetas[-1][up]) / (tot + k))
            ws.append(w)
        theta = thetas[-1]
        cell = rows[seen] * np.log(theta[seen])
        per_task = np.bincount(t_inv[entry_of_cell], weights=cell, minlength=len(tasks))
        s = per_task / np.where(scored, per_task_n, 1.0)
        mean = float(np.mean(s[scored]))
        if not gradient:
            return mean, s
        # back-propagate d mean / d θ through the levels, finest first
        upstream = np.where(seen, weighted / np.where(seen, theta, 1.0), 0.0)
        grad = np.empty(len(others))
        for ell in range(len(others) - 1, -1, -1):
            w, up = ws[ell], parents[ell]
            grad[ell] = float(np.sum(upstream * w * (thetas[ell][up] - thetas[ell + 1])))
            if ell:
                down = upstream * w
                upstream = np.column_stack(
                    [np.bincount(up, weights=down[:, a], minlength=sizes[ell])
                     for a in range(n_actions)]
                )  # fmt: skip
        return mean, s, grad

    return score
