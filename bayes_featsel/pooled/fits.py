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

import math
import warnings
from collections.abc import Callable, Hashable

import numpy as np
from scipy.optimize import minimize, minimize_scalar
from scipy.special import digamma, gammaln

from bayes_featsel.selection._hierarchy import Hierarchy, group_rows

__all__ = [
    "EDGE_FACTOR",
    "KAPPA_BOUNDS",
    "KappaEdgeWarning",
    "PREDICTIVE_BOUNDS",
    "chain_means",
    "dm_loglik",
    "edges",
    "empirical_bayes",
    "fit_bounds",
    "fit_first_level",
    "fit_kappa",
    "kappa_edges",
    "leave_out_parent",
    "level_means",
    "predictive_fit",
    "predictive_objective",
    "warn_edges",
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


# ------------------------------------------------------------------ the fits of a chain
def chain_means(ns, parents, m, kappa_draws) -> list[np.ndarray]:
    """θ̄ of every level, coarse to fine, under the root mean m and one κ per level."""
    out, above = [], m[None, :]
    for n, parent, k in zip(ns, parents, kappa_draws, strict=True):
        above = level_means(n, parent, above, k)
        out.append(above)
    return out


def empirical_bayes(ns, parents):
    """κ, m, θ̄ per level, the fixed parent means q per level and the summed log marginal."""
    kappa1, m, loglik = fit_first_level(ns[0])
    kappa, thetas, qs = [kappa1], [level_means(ns[0], parents[0], m[None, :], [kappa1])], [None]
    for ell in range(1, len(ns)):
        # θ̄ of the parent level's own parents: m under the first level
        grand = np.tile(m, (ns[0].shape[0], 1)) if ell == 1 else thetas[ell - 2][parents[ell - 1]]
        q = leave_out_parent(ns[ell], parents[ell], ns[ell - 1], grand, kappa[ell - 1])
        k, ll = fit_kappa(ns[ell], q)
        kappa.append(k)
        qs.append(q)
        loglik += ll
        thetas.append(level_means(ns[ell], parents[ell], thetas[ell - 1], [k]))
    return np.array(kappa), m, thetas, qs, loglik


def predictive_fit(
    h: Hierarchy, kappa_eb: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """κ by the leave-one-task-out predictive; m, the score and its se over tasks."""
    if h.task is None or len(np.unique(h.task)) < 2:
        raise ValueError(
            "fit='predictive' scores each task under the prior of the others, so it needs "
            "counts with a 'task' dim of at least 2 tasks (e.g. counts_and_states(...) or "
            "policy_counts(..., task=...)); use fit='empirical_bayes' otherwise"
        )
    finest = h.levels[-1]
    keys = np.column_stack([finest.of_entry, h.task]).astype(np.uint64)
    ukeys, rows, _ = group_rows(keys, h.rows)
    ctx = ukeys[:, 0].astype(np.int64)
    task = ukeys[:, 1].astype(np.int64)
    n_tasks = int(task.max()) + 1
    per_level_ctx = [ctx]
    for level in reversed(h.levels[1:]):
        per_level_ctx.insert(0, level.parent[per_level_ctx[0]])
    # each level's units: its observed (context, task) pairs; the finest units are the entries
    others, parents, previous = [], [], task
    for ell, (level, c) in enumerate(zip(h.levels, per_level_ctx, strict=True)):
        if ell == len(h.levels) - 1:
            unit_ctx, sums, inverse = c, rows, np.arange(len(c))
        else:
            ukeys, sums, inverse = group_rows(np.column_stack([c, task]).astype(np.uint64), rows)
            unit_ctx = ukeys[:, 0].astype(np.int64)
        parent = np.empty(len(sums), np.int64)
        parent[inverse] = previous  # every entry of a unit has the same parent unit
        others.append(np.maximum(level.n[unit_ctx] - sums, 0.0))
        parents.append(parent)
        previous = inverse
    task_totals = np.zeros((n_tasks, h.n_actions))
    np.add.at(task_totals, task, rows)
    root_other = np.maximum(h.total[None, :] - task_totals, 0.0)
    score = predictive_objective(rows, task, others, parents, root_other)
    lo, hi = np.log(PREDICTIVE_BOUNDS)
    starts = [np.clip(np.log(kappa_eb), lo, hi)]
    grid = np.linspace(lo, hi, 19)
    common = grid[int(np.argmax([score(np.full(len(h.levels), g))[0] for g in grid]))]
    starts.append(np.full(len(h.levels), common))

    def negative(x: np.ndarray) -> tuple[float, np.ndarray]:
        mean, _, grad = score(x, gradient=True)
        return -mean, -grad

    best = None
    for x0 in starts:
        res = minimize(negative, x0, jac=True, method="L-BFGS-B",
                       bounds=[(lo, hi)] * len(h.levels),
                       options={"ftol": 1e-12, "gtol": 1e-9})  # fmt: skip
        if best is None or res.fun < best.fun:
            best = res
    mean, per_task = score(best.x)
    per_task = per_task[np.bincount(task, weights=rows.sum(axis=1)) > 0]
    se = float(np.std(per_task, ddof=1) / math.sqrt(len(per_task))) if len(per_task) > 1 else 0.0
    m = (h.total + 1.0) / (h.total.sum() + h.n_actions)
    return np.exp(best.x), m, mean, se


# ------------------------------------------------------------------ edges
class KappaEdgeWarning(RuntimeWarning):
    """A fitted κ_ℓ lies at an edge of the range its fit searched (:func:`pooled_prior`).

    A RuntimeWarning, so ``warnings.simplefilter("ignore", KappaEdgeWarning)`` silences it
    alone, e.g. where a chain is fixed by design.
    """


def fit_bounds(fit: str) -> tuple[float, float]:
    """The range a fit searches each κ in."""
    return PREDICTIVE_BOUNDS if fit == "predictive" else KAPPA_BOUNDS


def kappa_edges(kappa: np.ndarray, fit: str, n_actions: int) -> list[str | None]:
    """Each level's edge; empirical Bayes bounds each β_a of the first level, not κ_1."""
    return edges(kappa, fit_bounds(fit), first_scale=1.0 if fit == "predictive" else n_actions)


def warn_edges(
    chain: list[list[Hashable]], kappa: np.ndarray, fit: str, n_actions: int
) -> list[str | None]:
    """Each κ_ℓ's edge (:func:`~bayes_featsel.pooled.fits.edges`), warning where it matters.

    The upper edge always warns.  The lower edge warns for empirical Bayes only: there the
    state-level likelihood made each observed context keep its own counts, so an action a
    context never had gets about 0 in a new task; under the predictive fit the other tasks'
    optimal actions chose that, so it is recorded (``attrs["edges"]``) but not warned about.
    """
    lo, hi = fit_bounds(fit)
    flags = kappa_edges(kappa, fit, n_actions)
    for ell, flag in enumerate(flags, start=1):
        if flag is None or (flag == "lower" and fit == "predictive"):
            continue
        names = ", ".join(map(str, chain[ell]))
        new = ", ".join(str(f) for f in chain[ell] if f not in chain[ell - 1])
        head = (
            f"pooled_prior(fit={fit!r}): κ_{ell} = {kappa[ell - 1]:.3g} of level {ell} "
            f"[{names}] is at the {flag} edge of its range [{lo:g}, {hi:g}]"
        )
        if flag == "upper":
            message = (
                f"{head}: this level's contexts are indistinguishable from their parent's "
                f"(θ̄_c = θ̄_parent), so the level adds nothing; drop level {ell} (the "
                f"feature(s) {new}) from the chain, or leave chain=None to let the data "
                "choose the chain"
            )
        else:
            message = (
                f"{head}: the state-level likelihood makes this level's observed contexts "
                "keep their own counts whatever their parent (θ̄_c = n_c/N_c), so an action "
                "a context never had gets a prior of about 0 in a new task; fit by "
                "fit='predictive' on counts with a 'task' dim, which chooses κ by how well "
                "the other tasks predict each task's actions"
            )
        warnings.warn(message, KappaEdgeWarning, stacklevel=3)
    return flags
