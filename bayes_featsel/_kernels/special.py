"""Special functions as numba ufuncs (floor 0).

``scipy.special.polygamma(1, x)`` goes through the Hurwitz zeta function and costs about
200 ns a value, ten times ``digamma``; the closed-form Var[H] needs ψ and ψ′ at every cell, so
both get kernels here (tested against scipy to 1e-14 relative), and the Dirichlet entropy
moments of a whole table run in one fused pass.  That pass computes Var[H] as a sum of
non-negative terms rather than as E[H²] − E[H]², which cancels for near-uniform rows with a
large total (K = 50, α = 10⁸ each gave 0 for an exact 9.8e-19).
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


@njit(cache=True, inline="always")
def _trigamma_series(t2: float) -> float:
    """The Bernoulli sum of the asymptotic series of ψ′ and of q, in Horner form.

    ψ′(x) = t + t²/2 + t³·S and q(x) = t/2 + t²·S at t = 1/x, with this sum S.

    Parameters
    ----------
    t2 : float
        t² = 1/x², for x ≥ 10.

    Returns
    -------
    float
        S = Σ_k B_2k t^(2k−2) = B_2 + B_4 t² + … + B_14 t¹² (:data:`_BERNOULLI`).
    """
    return 1.0 / 6.0 - t2 * (
        1.0 / 30.0
        - t2
        * (
            1.0 / 42.0
            - t2 * (1.0 / 30.0 - t2 * (5.0 / 66.0 - t2 * (691.0 / 2730.0 - t2 * 7.0 / 6.0)))
        )
    )


@njit(cache=True)
def _trigamma(x: float) -> float:
    acc = 0.0
    while x < 10.0:
        acc += 1.0 / (x * x)
        x += 1.0
    t = 1.0 / x
    t2 = t * t
    return acc + t + 0.5 * t2 + t * t2 * _trigamma_series(t2)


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


#: Bernoulli numbers B_2k, k = 1 … 7, of the asymptotic series of ψ, ψ′ and tψ′(t).
_BERNOULLI = np.array(
    [1.0 / 6.0, -1.0 / 30.0, 1.0 / 42.0, -1.0 / 30.0, 5.0 / 66.0, -691.0 / 2730.0, 7.0 / 6.0]
)


@njit(cache=True)
def _q(x: float) -> float:
    """q(x) = xψ′(x) − 1 for x ≥ 1, accurate relative to q (≈ 1/(2x) for large x).

    Below 10 the product with ψ′ loses at most 1.3 digits; from 10 on the asymptotic series
    1/(2x) + Σ_k B_2k / x^(2k) through B_14 (truncation error < 2e-14 relative).
    """
    if x < 10.0:
        return x * _trigamma(x) - 1.0
    u = 1.0 / x
    u2 = u * u
    return 0.5 * u + u2 * _trigamma_series(u2)


@njit(cache=True)
def _close_differences(x: float, h: float) -> tuple[float, float]:
    """ψ(x+h) − ψ(x) and q(x) − q(x+h), for x ≥ 1 and 0 ≤ h, accurate relative to h.

    Both are ∝ h, so for h ≪ x subtracting values of ψ or q would cancel.  Instead the
    differences themselves are recursed: with y = x + h, e_n = h/(x_n y_n) and
    t_n = h(x_n + y_n)/(x_n² y_n²) at x_n = x + n, y_n = y + n,
    ψ(y) − ψ(x) = Σ_{n<m} e_n + [ψ(y_m) − ψ(x_m)],
    ψ′(x_n) − ψ′(y_n) = Σ_{n≤j<m} t_j + T_m, and, from q(t) = q(t+1) − ψ′(t+1) + 1/t,
    q(x) − q(y) = Σ_{n<m} e_n − Σ_{0<j<m} j t_j − m T_m + [q(x_m) − q(y_m)], where m shifts
    bring x_m to ≥ 10.  There the asymptotic series are differenced term by term,
    u^n − v^n = (u − v) Σ_{j<n} u^j v^(n−1−j) with u − v = h u v (u = 1/x_m, v = 1/y_m), so
    every term carries the factor h exactly.
    """
    y = x + h
    e = 0.0
    s = 0.0
    m = 0
    while x < 10.0:
        p = h / (x * y)
        e += p
        s += m * p * (x + y) / (x * y)
        x += 1.0
        y += 1.0
        m += 1
    u = 1.0 / x
    v = 1.0 / y
    delta = h * u * v
    power = 1.0  # Σ_{j<n} u^j v^(n-1-j), here n = 1
    vn = v  # v^n
    gs = 0.0
    ts = 0.0
    ds = 0.0
    for n in range(2, 16):
        power = u * power + vn
        vn *= v
        if n % 2 == 0:
            b = _BERNOULLI[n // 2 - 1]
            ds += b * power
            gs += b / n * power
            if n == 2:
                ts += 0.5 * power
        else:
            ts += _BERNOULLI[n // 2 - 1] * power
    g = e + np.log1p(h * u) + delta * (0.5 + gs)
    d = e - s - m * delta * (1.0 + ts) + delta * (0.5 + ds)
    return g, d


@njit(cache=True)
def dirichlet_entropy_moments(
    rows: np.ndarray, a0: np.ndarray, variance: bool
) -> tuple[np.ndarray, np.ndarray]:
    r"""E[H] and Var[H] (nats) of Dir(rows[i] + a0) for every row, in one pass.

    The moments are those of :func:`bayes_featsel.entropy_moments`, rewritten
    so that nothing cancels.  With A = Σα_k over the non-zero entries, weights w_k = α_k/A,
    G_k = ψ(A+1) − ψ(α_k+1) ≥ 0 and q(t) = tψ′(t) − 1 (decreasing),

    .. math::
        E[H] = \sum_k w_k G_k, \qquad
        (A+1)\,\mathrm{Var}[H] = \sum_k w_k (G_k - E[H])^2
            + \sum_k w_k\,[q(\alpha_k+1) - q(A+1)],

    a sum of non-negative terms (q decreases and α_k ≤ A): in E[H²] − E[H]², written with
    the G_k, the O(1) parts and the terms in J = ψ′(A+2) cancel symbolically, and what is
    left per cell, (α_k+1)ψ′(α_k+2) + 1/(α_k+1) − 1, is q(α_k+1) by ψ′(t+1) = ψ′(t) − 1/t².
    G_k and q(α_k+1) − q(A+1) are subtractions of values of ψ and q, unless
    A − α_k < (α_k+1)/8 (a cell holding nearly all of the mass, or all α tiny): then both
    come from :func:`_close_differences`, with A − α_k summed from the other entries when
    α_k holds more than half of the mass.  Against mpmath at 50 digits, the relative error
    is < 1e-12 for E[H] and < 1e-10 for Var[H] over K ≤ 50, α from 1e-8 to 1e8.  Cells with a
    zero count share ψ(α⁰+1) and q(α⁰+1), computed once per action.
    """
    n_rows, n_act = rows.shape
    mean = np.zeros(n_rows)
    var = np.zeros(n_rows)
    psi0 = np.empty(n_act)
    q0 = np.empty(n_act)
    for k in range(n_act):
        psi0[k] = _digamma(a0[k] + 1.0)
        q0[k] = _q(a0[k] + 1.0) if variance else 0.0
    gap = np.empty(n_act)
    weight = np.empty(n_act)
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
        psi_t = _digamma(total + 1.0)
        q_t = _q(total + 1.0) if variance else 0.0
        inv_total = 1.0 / total
        m = 0.0
        sd = 0.0
        for k in range(n_act):
            a = rows[i, k] + a0[k]
            if a <= 0.0:
                gap[k] = 0.0
                weight[k] = 0.0
                continue
            w = a * inv_total
            h = total - a
            if 8.0 * h < a + 1.0:
                if a > 0.5 * total:  # total - a would cancel: sum the others
                    h = 0.0
                    for j in range(n_act):
                        if j != k and rows[i, j] + a0[j] > 0.0:
                            h += rows[i, j] + a0[j]
                g, d = _close_differences(a + 1.0, h)
            elif rows[i, k] == 0.0:
                g = psi_t - psi0[k]
                d = q0[k] - q_t
            else:
                g = psi_t - _digamma(a + 1.0)
                d = _q(a + 1.0) - q_t if variance else 0.0
            gap[k] = g
            weight[k] = w
            m += w * g
            sd += w * d
        mean[i] = m
        if variance:
            sg = 0.0
            for k in range(n_act):
                dev = gap[k] - m
                sg += weight[k] * dev * dev
            var[i] = max((sg + sd) / (total + 1.0), 0.0)
    return mean, var
