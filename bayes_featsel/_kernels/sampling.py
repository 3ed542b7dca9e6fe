"""Posterior draws of conditional entropies (floor 0: numba and numpy on plain arrays).

Per-context model: each context row θ_i ~ Dir(α_i) is drawn through Gamma variates and
contributes w_i H(θ_i).  Draw ``d`` takes its variates from its own 64-bit stream
:func:`bayes_featsel._kernels.rng.stream` ``(seeds[d], d)`` (xoshiro256** keyed by SplitMix64),
so a draw's value depends only on its seed and index, not on which thread ran it nor on how
many threads there are.  Rows holding an α below :data:`LOG_SPACE_BELOW` are drawn in log
space, log G = log Gamma(α+1) + log(U)/α (:func:`bayes_featsel._kernels.rng.log_gamma`),
since plain Gamma(α) underflows to exactly 0 for α ≈ 1e-3.  All entropies here are in nats.

The Gamma sampler and its generator are our own (:mod:`bayes_featsel._kernels.rng`) rather
than numba's ``np.random``, whose ``np.random.seed`` truncates a seed to 32 bits: among 10⁵
per-draw seeds some then repeat and give identical draws.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from bayes_featsel._kernels.rng import gamma, log_gamma, stream
from bayes_featsel._kernels.tables import plugin_conditional_entropy

#: Rows with some 0 < α < this are drawn in log space.
LOG_SPACE_BELOW = 0.1


@njit(cache=True)
def _row_entropy(alpha: np.ndarray, buf: np.ndarray, state: np.ndarray) -> float:
    """H(θ) (nats) of one draw θ ~ Dir(alpha), variates from ``state``."""
    n = alpha.shape[0]
    small = False
    for k in range(n):
        if alpha[k] > 0.0 and alpha[k] < LOG_SPACE_BELOW:
            small = True
    if not small:
        total = 0.0
        for k in range(n):
            g = gamma(alpha[k], state) if alpha[k] > 0.0 else 0.0
            buf[k] = g
            total += g
        if total > 0.0:
            s = 0.0
            for k in range(n):
                if buf[k] > 0.0:
                    s += buf[k] * np.log(buf[k])
            return np.log(total) - s / total
    # log space: the row is rescaled by its largest variate before exponentiating
    top = -np.inf
    for k in range(n):
        if alpha[k] > 0.0:
            lg = log_gamma(alpha[k], state)
            buf[k] = lg
            if lg > top:
                top = lg
        else:
            buf[k] = -np.inf
    total = 0.0
    s = 0.0
    for k in range(n):
        if buf[k] > -np.inf:
            e = np.exp(buf[k] - top)
            total += e
            s += e * (buf[k] - top)
    return np.log(total) - s / total


@njit(parallel=True, cache=True)
def context_draws(
    alpha: np.ndarray, weights: np.ndarray, group: np.ndarray, n_groups: int, seeds: np.ndarray
) -> np.ndarray:
    """Draws of Σ_i w_i H(θ_i), θ_i ~ Dir(alpha[i]), summed per group of rows.

    Parameters
    ----------
    alpha : (R, A) float64
        Dirichlet parameters of every row (all groups concatenated).
    weights : (R,) float64
        w_i of each row within its group.
    group : (R,) int64
        Group of each row (e.g. 0 = fine table, 1 + f = table without feature f).
    n_groups : int
        Number of groups.
    seeds : (D,) uint64
        One 64-bit seed per draw (:func:`bayes_featsel._rng.make_seeds`); draw ``d`` uses
        the stream ``rng.stream(seeds[d], d)``.

    Returns
    -------
    (D, n_groups) float64
    """
    n_draws = seeds.shape[0]
    n_rows, n_actions = alpha.shape
    out = np.zeros((n_draws, n_groups))
    for d in prange(n_draws):
        state = stream(seeds[d], d)
        buf = np.empty(n_actions)
        acc = np.zeros(n_groups)
        for r in range(n_rows):
            acc[group[r]] += weights[r] * _row_entropy(alpha[r], buf, state)
        out[d, :] = acc
    return out


def table_draws(tables_rows: list[np.ndarray], a0: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Draws (D, T) of H(A|Φ) for each of T count tables under per-context models.

    Table t's rows θ_i ~ Dir(n_i· + α⁰) are weighted by n_i/N_t; tables are independent.
    Every table must have mass.
    """
    alpha = np.concatenate(tables_rows) + a0
    mass = [rows.sum(axis=1) for rows in tables_rows]
    weights = np.concatenate([m / m.sum() for m in mass])
    group = np.concatenate([np.full(len(m), g, dtype=np.int64) for g, m in enumerate(mass)])
    return context_draws(alpha, weights, group, len(tables_rows), seeds)


def _dense_conditional_entropy(g: np.ndarray) -> float:
    """H(A|Φ) (nats) of an unnormalised joint table g (..., A): Eq. 5, scale-invariant."""
    return plugin_conditional_entropy(g.reshape(-1, g.shape[-1]))


def joint_draws(beta: np.ndarray, n_draws: int, rng: np.random.Generator) -> np.ndarray:
    """Draws of H(A|Φ) and of H(A|Φ−f) for each feature f under p(φ, a) ~ Dir(β).

    Every cell of the dense table is drawn (the coarse tables are sums of the same draw, so
    each Δ_f draw is ≥ 0).  Cost is O(cells) per draw.

    Parameters
    ----------
    beta : (K_1, …, K_F, A) float64
        Posterior parameters n + α⁰ of every cell.
    n_draws : int
        Number of draws.
    rng : np.random.Generator
        Source of randomness.

    Returns
    -------
    (n_draws, 1 + F) float64
        Column 0: H(A|Φ); column 1 + f: H(A|Φ−f).
    """
    n_features = beta.ndim - 1
    positive = beta > 0
    log_space = bool(((beta > 0) & (beta < LOG_SPACE_BELOW)).any())
    safe = np.where(positive, beta, 1.0)
    out = np.empty((n_draws, 1 + n_features))
    for d in range(n_draws):
        if log_space:
            lg = np.log(rng.standard_gamma(safe + 1.0)) + np.log1p(-rng.random(beta.shape)) / safe
            lg = np.where(positive, lg, -np.inf)
            g = np.exp(lg - lg.max())
        else:
            g = np.where(positive, rng.standard_gamma(safe), 0.0)
        out[d, 0] = _dense_conditional_entropy(g)
        for f in range(n_features):
            out[d, 1 + f] = _dense_conditional_entropy(g.sum(axis=f))
    return out
