"""Special functions as numba ufuncs (floor 0).

``scipy.special.polygamma(1, x)`` goes through the Hurwitz zeta function and costs about
200 ns a value, ten times ``digamma``; the closed-form Var[H] needs ψ and ψ′ at every cell, so
both get kernels here (tested against scipy to 1e-14 relative), and the Dirichlet entropy
moments of a whole table run in one fused pass.
"""

from __future__ import annotations

import numpy as np
from numba import float64, njit, vectorize


@njit(cache=True)
def _digamma(x: float) -> float:
    acc = 0.0
    while x < 10.0:
        acc -= 1.0 / x
        x += 1.0
    t = 1.0 / x
    t2 = t * t
    series = 1.0 / 12.0 - t2 * (
        1.0 / 120.0
        - t2
        * (
            1.0 / 252.0
            - t2 * (1.0 / 240.0 - t2 * (1.0 / 132.0 - t2 * (691.0 / 32760.0 - t2 / 12.0)))
        )
    )
    return acc + np.log(x) - 0.5 * t - t2 * series


@njit(cache=True)
def _trigamma(x: float) -> float:
    acc = 0.0
    while x < 10.0:
        acc += 1.0 / (x * x)
        x += 1.0
    t = 1.0 / x
    t2 = t * t
    series = 1.0 / 6.0 - t2 * (
        1.0 / 30.0
        - t2
        * (
            1.0 / 42.0
            - t2 * (1.0 / 30.0 - t2 * (5.0 / 66.0 - t2 * (691.0 / 2730.0 - t2 * 7.0 / 6.0)))
        )
    )
    return acc + t + 0.5 * t2 + t * t2 * series


@vectorize([float64(float64)], cache=True)
def trigamma(x: float) -> float:
    """ψ′(x) = d²/dx² ln Γ(x) for x > 0 (NaN elsewhere).

    Upward recurrence ψ′(x) = ψ′(x+1) + 1/x² to x ≥ 10, then the asymptotic series
    1/x + 1/(2x²) + Σ_k B_2k / x^(2k+1) through B_14 (truncation error < 1e-17 there).
    """
    if not x > 0.0:
        return np.nan
    return _trigamma(x)


@vectorize([float64(float64)], cache=True)
def digamma(x: float) -> float:
    """ψ(x) for x > 0 (NaN elsewhere): recurrence to x ≥ 10, then the asymptotic series."""
    if not x > 0.0:
        return np.nan
    return _digamma(x)


@njit(cache=True)
def dirichlet_entropy_moments(
    rows: np.ndarray, a0: np.ndarray, variance: bool
) -> tuple[np.ndarray, np.ndarray]:
    """E[H] and Var[H] (nats) of Dir(rows[i] + a0) for every row, in one pass.

    The formulas are those of :func:`bayes_featsel._kernels.tables.entropy_moments`; cells
    with a zero count share ψ(α⁰+1) and ψ′(α⁰+2), computed once per action.
    """
    n_rows, n_act = rows.shape
    mean = np.zeros(n_rows)
    var = np.zeros(n_rows)
    psi0 = np.empty(n_act)
    tri0 = np.empty(n_act)
    for k in range(n_act):
        psi0[k] = _digamma(a0[k] + 1.0)
        tri0[k] = _trigamma(a0[k] + 2.0)
    for i in range(n_rows):
        total = 0.0
        nnz = 0
        for k in range(n_act):
            a = rows[i, k] + a0[k]
            total += a
            if a > 0.0:
                nnz += 1
        if nnz <= 1:
            continue
        psi_t1 = _digamma(total + 1.0)
        psi_t2 = psi_t1 + 1.0 / (total + 1.0)
        jac = _trigamma(total + 2.0) if variance else 0.0
        s = 0.0
        su = 0.0
        sa2u2 = 0.0
        sa2 = 0.0
        diag = 0.0
        for k in range(n_act):
            a = rows[i, k] + a0[k]
            if a <= 0.0:
                continue
            p1 = psi0[k] if rows[i, k] == 0.0 else _digamma(a + 1.0)
            s += a * p1
            if variance:
                t2 = tri0[k] if rows[i, k] == 0.0 else _trigamma(a + 2.0)
                u = p1 - psi_t2
                su += a * u
                sa2u2 += a * a * u * u
                sa2 += a * a
                u2 = u + 1.0 / (a + 1.0)
                diag += a * (a + 1.0) * (u2 * u2 + t2 - jac)
        m = psi_t1 - s / total
        mean[i] = m
        if variance:
            cross = su * su - sa2u2 - jac * (total * total - sa2)
            second = (cross + diag) / (total * (total + 1.0))
            var[i] = max(second - m * m, 0.0)
    return mean, var
