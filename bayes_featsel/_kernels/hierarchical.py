r"""Kernels of the hierarchical Δ_f, model (c) (floor 0: plain arrays, numba).

Within one coarse context c of Φ−f with m ≥ 2 observed children (fine contexts) v:

    θ_c ~ Dir(α_c),  α_c = m·α⁰;   θ_cv | θ_c, κ ~ Dir(α⁰ + κ θ_c);   n_cv ~ Mult(θ_cv)

θ_cv is integrated in closed form (the Dirichlet–multinomial); θ_c is integrated exactly
by expanding the product of rising factorials into a polynomial in θ_c, whose Dirichlet
expectation is a sum of Dirichlet moments (:func:`_forward`).  All terms are positive, so the
sum has no cancellation (:func:`_log_expectation` evaluates it in tilted linear arithmetic,
:func:`_forward` in log space).  The expansion costs O(|A|·n_c²) per (context, κ): contexts
with more than :data:`EXACT_MAX` counts are integrated by importance sampling from a t
proposal at the Laplace mode of θ_c's posterior (:func:`_laplace_is`), and small contexts
with fractional counts by importance sampling from a data-shaped Dirichlet mixture
(:func:`_is_weights`).

Every likelihood is of the action sequences (the multinomial coefficients do not depend on
κ and are left out).  The randomness of the moments and draws is numba's generator, seeded
by the caller: the results are deterministic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from bayes_featsel._kernels.special import _digamma, _trigamma

__all__ = ["EXACT_MAX", "context_draws", "context_moments", "is_exact", "log_marginal"]

#: The most counts a coarse context may hold for the exact expansion of its likelihood
#: (larger: Laplace-centred importance sampling), and for exact draws of θ_c (whose
#: log-space tables cost O(|A|·n_c²) per (context, κ); larger: resampled Laplace-IS draws).
EXACT_MAX = 400
SAMPLE_EXACT_MAX = 100

_MIX = 0.8  # weight of the data-shaped component of the IS proposal
IS_SAMPLES = 512  # importance samples per (context, κ) on the IS route


# ----------------------------------------------------------------------------- helpers
@njit(cache=True, inline="always")
def _logaddexp(x: float, y: float) -> float:
    if x == -np.inf:
        return y
    if y == -np.inf:
        return x
    if x > y:
        return x + math.log1p(math.exp(y - x))
    return y + math.log1p(math.exp(x - y))


@njit(cache=True)
def _lrise(x: float, n: float) -> float:
    """Log of the rising factorial x^(n) = Γ(x + n)/Γ(x), x > 0, n ≥ 0.

    For x > 1e7 the difference of two lgamma (each ~x log x) would lose digits to
    cancellation (about 1e-3 at x = 1e12, where κ's grid ends); Stirling's series of the
    difference, (x − ½)·log1p(n/x) + n·log(x + n) − n + 1/(12(x+n)) − 1/(12x), is used
    there (its next term is O(n/x³)).
    """
    if n == 0.0:
        return 0.0
    if x > 1e7:
        return (
            (x - 0.5) * math.log1p(n / x)
            + n * math.log(x + n)
            - n
            + 1.0 / (12.0 * (x + n))
            - 1.0 / (12.0 * x)
        )
    return math.lgamma(x + n) - math.lgamma(x)


@njit(cache=True)
def _log_gamma_variate(a: float) -> float:
    """Log of a Gamma(a, 1) variate, in log space for a < 1 (no underflow to 0)."""
    if a < 1.0:
        u = np.random.random()
        if u <= 0.0:
            u = 5e-324
        return math.log(np.random.gamma(a + 1.0)) + math.log(u) / a
    return math.log(np.random.gamma(a))


@njit(cache=True)
def _log_dirichlet_draw(alpha: np.ndarray, out: np.ndarray) -> None:
    """Log θ for θ ~ Dir(alpha), into ``out`` (normalised in log space)."""
    n = alpha.shape[0]
    top = -np.inf
    for a in range(n):
        out[a] = _log_gamma_variate(alpha[a])
        if out[a] > top:
            top = out[a]
    s = 0.0
    for a in range(n):
        s += math.exp(out[a] - top)
    ls = top + math.log(s)
    for a in range(n):
        out[a] -= ls


@njit(cache=True)
def _log_dirichlet_pdf(alpha: np.ndarray, logth: np.ndarray) -> float:
    tot = 0.0
    out = 0.0
    for a in range(alpha.shape[0]):
        tot += alpha[a]
        out += (alpha[a] - 1.0) * logth[a] - math.lgamma(alpha[a])
    return out + math.lgamma(tot)


@njit(cache=True)
def is_exact(rows: np.ndarray, lo: int, hi: int) -> bool:
    """Whether the context's counts are whole and at most :data:`EXACT_MAX` in all."""
    for v in range(lo, hi):
        for a in range(rows.shape[1]):
            if rows[v, a] != math.floor(rows[v, a]):
                return False
    return _total(rows, lo, hi) <= EXACT_MAX


# ----------------------------------------------------------------------------- exact route
@njit(cache=True)
def _log_coeffs(rows: np.ndarray, lo: int, hi: int, a0: np.ndarray, out: np.ndarray) -> None:
    r"""Log c_{a,k}: Π_v Π_{j<n_va} (α⁰_a + j + x) = Σ_k c_{a,k} x^k, per action a.

    ``out`` is (|A|, EXACT_MAX + 1); entries above n_ca are −inf.  The coefficients are
    built by multiplying in one linear factor at a time, in the variable x = λy with λ the
    geometric mean of the factors' constants (so that the coefficients stay near 1), and
    rescaled by their largest each step.
    """
    n_act = rows.shape[1]
    buf = np.empty(out.shape[1])
    for a in range(n_act):
        n = 0
        loglam = 0.0
        for v in range(lo, hi):
            for j in range(int(rows[v, a])):
                loglam += math.log(a0[a] + j)
                n += 1
        for k in range(out.shape[1]):
            out[a, k] = -np.inf
        if n == 0:
            out[a, 0] = 0.0
            continue
        loglam /= n
        lam = math.exp(loglam)
        buf[0] = 1.0
        deg = 0
        scale = 0.0
        for v in range(lo, hi):
            for j in range(int(rows[v, a])):
                b = (a0[a] + j) / lam
                buf[deg + 1] = buf[deg]
                for k in range(deg, 0, -1):
                    buf[k] = b * buf[k] + buf[k - 1]
                buf[0] = b * buf[0]
                deg += 1
                top = 0.0
                for k in range(deg + 1):
                    if buf[k] > top:
                        top = buf[k]
                for k in range(deg + 1):
                    buf[k] /= top
                scale += math.log(top)
        # Π (b + x) = λ^n Π (b/λ + y), y = x/λ: the x^k coefficient is λ^(n−k)·[y^k]
        for k in range(n + 1):
            if buf[k] > 0.0:
                out[a, k] = math.log(buf[k]) + scale + (n - k) * loglam


@njit(cache=True)
def _forward(
    logc: np.ndarray,
    alpha_c: np.ndarray,
    logk: float,
    degrees: np.ndarray,
    fwd: np.ndarray,
    term: np.ndarray,
) -> float:
    r"""E_{θ~Dir(α_c)}[Π_a Σ_k c_{a,k} (κθ_a)^k] in log, and the tables to sample θ's mixture.

    E[Π_a θ_a^{k_a}] = Π_a α_ca^(k_a) / A_c^(K), K = Σk_a, so the expectation is
    Σ_K F_|A|(K) / A_c^(K), where F is the convolution over actions of
    L_a(k) = c_{a,k} κ^k α_ca^(k) (``fwd[a]`` is the log convolution of the first a+1
    actions).  ``term[K]`` receives log F_|A|(K) − log A_c^(K).
    """
    n_act = logc.shape[0]
    total = 0
    for a in range(n_act):
        la = np.empty(degrees[a] + 1)
        for k in range(degrees[a] + 1):
            la[k] = logc[a, k] + k * logk + _lrise(alpha_c[a], k)
        if a == 0:
            for k in range(degrees[0] + 1):
                fwd[0, k] = la[k]
            total = degrees[0]
            continue
        new_total = total + degrees[a]
        for s in range(new_total + 1):
            acc = -np.inf
            k_lo = max(0, s - total)
            k_hi = min(degrees[a], s)
            for k in range(k_lo, k_hi + 1):
                acc = _logaddexp(acc, fwd[a - 1, s - k] + la[k])
            fwd[a, s] = acc
        total = new_total
    asum = 0.0
    for a in range(n_act):
        asum += alpha_c[a]
    out = -np.inf
    for s in range(total + 1):
        term[s] = fwd[n_act - 1, s] - _lrise(asum, s)
        out = _logaddexp(out, term[s])
    return out


@njit(cache=True)
def _log_expectation(rows, lo, hi, a0, logc, alpha_c, logk, degrees, lin, acc, out_terms) -> float:
    r"""The log expectation of :func:`_forward` in O(n_c²) multiply–adds, not log-adds.

    Each action's terms L_a(k) are tilted by e^(−λk) and scaled by their largest before
    the convolution in linear arithmetic; the tilt is undone on the totals K
    (e^(λK)/A_c^(K)).  With λ = ψ(A_c + K̂), K̂ the expected number of θ-terms in the
    expansion (each factor α⁰_a + j + κθ̂_a contributes κθ̂_a/(α⁰_a + j + κθ̂_a), θ̂ the
    pooled frequencies), the totals' factor is flat near the dominant K, so the terms that
    underflow in the convolution are below e^(−600) of the sum.  Where the dominant K lies
    too far from K̂ for that bound, the caller's log-space :func:`_forward` is used
    (returns NaN).
    """
    n_act = logc.shape[0]
    kappa = math.exp(logk)
    asum = 0.0
    nc = 0.0
    for a in range(n_act):
        asum += alpha_c[a]
        nc += degrees[a]
    # K̂: the expected θ-terms at θ̂ = pooled frequencies
    khat = 0.0
    for a in range(n_act):
        th = (degrees[a] + alpha_c[a]) / (nc + asum)
        for v in range(lo, hi):
            for j in range(int(rows[v, a])):
                khat += kappa * th / (a0[a] + j + kappa * th)
    lam = _digamma(asum + khat)
    total = 0
    scale = 0.0
    for a in range(n_act):
        top = -np.inf
        for k in range(degrees[a] + 1):
            x = logc[a, k] + k * (logk - lam) + _lrise(alpha_c[a], k)
            lin[k] = x
            if x > top:
                top = x
        scale += top
        for k in range(degrees[a] + 1):
            lin[k] = math.exp(lin[k] - top)
        if a == 0:
            for k in range(degrees[0] + 1):
                acc[k] = lin[k]
            total = degrees[0]
            continue
        new_total = total + degrees[a]
        for s in range(new_total, -1, -1):
            x = 0.0
            k_lo = max(0, s - total)
            k_hi = min(degrees[a], s)
            for k in range(k_lo, k_hi + 1):
                x += acc[s - k] * lin[k]
            acc[s] = x
        total = new_total
    best = -np.inf
    best_s = 0
    for s in range(total + 1):
        if acc[s] > 0.0:
            x = math.log(acc[s]) + lam * s - _lrise(asum, s)
        else:
            x = -np.inf
        out_terms[s] = x
        if x > best:
            best = x
            best_s = s
    # the totals' tilted factor h(K) = λK − log A_c^(K) is concave with its top at K̂:
    # the bound on the lost terms holds while h(K̂) − h(dominant K) stays small
    gap = (lam * khat - _lrise(asum, khat)) - (lam * best_s - _lrise(asum, best_s))
    if not gap < 100.0:
        return np.nan
    out = 0.0
    for s in range(total + 1):
        if out_terms[s] > -np.inf:
            out += math.exp(out_terms[s] - best)
    return best + math.log(out) + scale


@njit(cache=True)
def _exact_setup(rows, lo, hi, a0, logc, degrees, alpha_c):
    """The coefficients, degrees and α_c = m·α⁰ of one context (exact route)."""
    n_act = rows.shape[1]
    _log_coeffs(rows, lo, hi, a0, logc)
    m = float(hi - lo)
    for a in range(n_act):
        d = 0.0
        for v in range(lo, hi):
            d += rows[v, a]
        degrees[a] = int(d)
        alpha_c[a] = m * a0[a]


@njit(cache=True)
def _denominator(rows, lo, hi, b0sum, kappa):
    """Σ_v log (B⁰ + κ)^(n_v): the Dirichlet–multinomials' normalisers (θ-free)."""
    out = 0.0
    for v in range(lo, hi):
        nv = 0.0
        for a in range(rows.shape[1]):
            nv += rows[v, a]
        out += _lrise(b0sum + kappa, nv)
    return out


@njit(cache=True)
def _exact_tables(fwd, term, total, degrees, logc, alpha_c, logk, cum0, tab, tab_acc):
    """The tables that :func:`_draw_exact` samples θ_c's exact posterior mixture from.

    θ_c | κ, data ~ Σ_k π_k Dir(α_c + k) (:func:`_forward`).  A draw picks the total degree
    K = Σ_a k_a from ``cum0`` (total+1: the running sum of the weights exp(term[K]); the
    returned value is its last), then each action's k_a backward through the convolution
    from ``tab[a, s, ·]`` (the running sum of the weights of k_a = k given s left to share
    among the first a+1 actions; ``tab_acc[a, s]`` its last).  The tables do not depend on
    the draw, so they are built once per (context, κ).
    """
    n_act = logc.shape[0]
    top = -np.inf
    for s in range(total + 1):
        if term[s] > top:
            top = term[s]
    acc0 = 0.0
    for s in range(total + 1):
        acc0 += math.exp(term[s] - top)
        cum0[s] = acc0
    cumdeg = 0
    for a in range(n_act - 1):
        cumdeg += degrees[a]
    for a in range(n_act - 1, 0, -1):
        lrise = np.empty(degrees[a] + 1)
        for k in range(degrees[a] + 1):
            lrise[k] = _lrise(alpha_c[a], k)
        for s_left in range(total + 1):
            k_lo = max(0, s_left - cumdeg)
            n_opt = min(degrees[a], s_left)
            top = -np.inf
            for k in range(k_lo, n_opt + 1):
                w = fwd[a - 1, s_left - k] + logc[a, k] + k * logk + lrise[k]
                tab[a, s_left, k] = w
                if w > top:
                    top = w
            acc = 0.0
            for k in range(k_lo, n_opt + 1):
                acc += math.exp(tab[a, s_left, k] - top)
                tab[a, s_left, k] = acc
            tab_acc[a, s_left] = acc
        cumdeg -= degrees[a - 1]
    return acc0


@njit(cache=True)
def _draw_exact(cum0, acc0, total, degrees, tab, tab_acc, alpha_c, k_out, post, logth):
    """One θ_c from its exact mixture Σ_k π_k Dir(α_c + k), as log θ (:func:`_exact_tables`).

    ``post`` is a buffer of one entry per action.
    """
    n_act = alpha_c.shape[0]
    u = np.random.random() * acc0
    s_left = 0
    while s_left < total and cum0[s_left] < u:
        s_left += 1
    cumdeg = 0
    for a in range(n_act - 1):
        cumdeg += degrees[a]
    for a in range(n_act - 1, 0, -1):
        k_lo = max(0, s_left - cumdeg)
        n_opt = min(degrees[a], s_left)
        u = np.random.random() * tab_acc[a, s_left]
        k = k_lo
        while k < n_opt and tab[a, s_left, k] < u:
            k += 1
        k_out[a] = k
        s_left -= k
        cumdeg -= degrees[a - 1]
    k_out[0] = s_left
    for a in range(n_act):
        post[a] = alpha_c[a] + k_out[a]
    _log_dirichlet_draw(post, logth)


# ----------------------------------------------------------------------------- IS route
@njit(cache=True)
def _log_dm(row, a0, kappa, logth):
    """Log DM(row; α⁰ + κθ) (sequence likelihood, θ-dependent part and normaliser)."""
    big = 0.0
    n = 0.0
    out = 0.0
    for a in range(row.shape[0]):
        beta = a0[a] + kappa * math.exp(logth[a])
        big += beta
        n += row[a]
        if row[a] > 0.0:
            out += _lrise(beta, row[a])
    return out - _lrise(big, n)


@njit(cache=True)
def _is_weights(rows, lo, hi, a0, kappa, logk, samples, logw):
    """θ_c draws from a defensive mixture proposal and their log importance weights.

    q = 0.8·Dir(α_c + y(κ)) + 0.2·Dir(α_c), y_a = Σ_v n_va (κ+1)/(κ+n_v)·κ/(κ+B⁰): under
    κ → ∞ θ_c's posterior is Dir(α_c + n_c), and each child counts as about one observation
    as κ → 0.  The prior component bounds every weight by 5× the likelihood.
    """
    n_act = rows.shape[1]
    m = float(hi - lo)
    b0sum = 0.0
    for a in range(n_act):
        b0sum += a0[a]
    prior = np.empty(n_act)
    prop = np.empty(n_act)
    for a in range(n_act):
        prior[a] = m * a0[a]
        prop[a] = prior[a]
    shrink = kappa / (kappa + b0sum)
    for v in range(lo, hi):
        nv = 0.0
        for a in range(n_act):
            nv += rows[v, a]
        w = (kappa + 1.0) / (kappa + nv) * shrink
        for a in range(n_act):
            prop[a] += rows[v, a] * w
    lmix, lpri = math.log(_MIX), math.log(1.0 - _MIX)
    for s in range(samples.shape[0]):
        th = samples[s]
        if np.random.random() < _MIX:
            _log_dirichlet_draw(prop, th)
        else:
            _log_dirichlet_draw(prior, th)
        lp = _log_dirichlet_pdf(prior, th)
        lq = _logaddexp(lmix + _log_dirichlet_pdf(prop, th), lpri + lp)
        ll = 0.0
        for v in range(lo, hi):
            ll += _log_dm(rows[v], a0, kappa, th)
        logw[s] = ll + lp - lq



# ----------------------------------------------------------------------------- Laplace route
@njit(cache=True)
def _total(rows: np.ndarray, lo: int, hi: int) -> float:
    """n_c: the counts of the context's children."""
    total = 0.0
    for v in range(lo, hi):
        for a in range(rows.shape[1]):
            total += rows[v, a]
    return total


@njit(cache=True)
def _dpsi(x: float, n: float) -> float:
    """ψ(x + n) − ψ(x), without cancellation at large x."""
    if x > 1e6:
        y = x + n
        return math.log1p(n / x) + 0.5 * n / (x * y) + (1.0 / (y * y) - 1.0 / (x * x)) / 12.0
    return _digamma(x + n) - _digamma(x)


@njit(cache=True)
def _dtrigamma(x: float, n: float) -> float:
    """ψ'(x + n) − ψ'(x) (≤ 0)."""
    if x > 1e6:
        y = x + n
        return -n / (x * y) - 0.5 * n * (x + y) / (x * x * y * y)
    return _trigamma(x + n) - _trigamma(x)


@njit(cache=True)
def _laplace_value(rows, lo, hi, alpha_c, a0, kappa, z, th):
    """g(z) of :func:`_laplace_objective` alone (no derivatives), θ into ``th``."""
    n_act = rows.shape[1]
    top = 0.0
    for a in range(n_act - 1):
        if z[a] > top:
            top = z[a]
    s = math.exp(-top)
    for a in range(n_act - 1):
        th[a] = math.exp(z[a] - top)
        s += th[a]
    th[n_act - 1] = math.exp(-top)
    value = 0.0
    for a in range(n_act):
        th[a] /= s
        x = a0[a] + kappa * th[a]
        for v in range(lo, hi):
            n = rows[v, a]
            if n > 0.0:
                value += _lrise(x, n)
        value += alpha_c[a] * math.log(th[a]) if th[a] > 0.0 else -1e300
    return value


@njit(cache=True)
def _laplace_objective(rows, lo, hi, a0, kappa, alpha_c, z, th, grad, hess):
    r"""g(z) = Σ_a α_ca log θ_a + Σ_v Σ_a log (α⁰_a + κθ_a)^(n_va), θ = softmax(z), z_|A| = 0.

    The log density (up to constants) of θ_c's posterior given κ in the additive-logistic
    coordinates (the Jacobian Π θ_a turns Dir(α_c)'s exponents α − 1 into α).  Fills θ,
    the gradient and the Hessian over the first |A| − 1 coordinates; returns g.
    """
    n_act = rows.shape[1]
    top = 0.0
    for a in range(n_act - 1):
        if z[a] > top:
            top = z[a]
    s = math.exp(-top)  # z_|A| = 0
    for a in range(n_act - 1):
        th[a] = math.exp(z[a] - top)
        s += th[a]
    th[n_act - 1] = math.exp(-top)
    value = 0.0
    u = np.empty(n_act)
    q = np.empty(n_act)
    t_sum = 0.0
    for a in range(n_act):
        th[a] /= s
        x = a0[a] + kappa * th[a]
        d = 0.0
        d2 = 0.0
        for v in range(lo, hi):
            n = rows[v, a]
            if n > 0.0:
                value += _lrise(x, n)
                d += _dpsi(x, n)
                d2 += _dtrigamma(x, n)
        value += alpha_c[a] * math.log(th[a]) if th[a] > 0.0 else -1e300
        u[a] = alpha_c[a] + kappa * th[a] * d  # θ_a·G_a
        q[a] = -alpha_c[a] + kappa * kappa * th[a] * th[a] * d2  # θ_a²·G'_a
        t_sum += u[a]
    s2 = 0.0
    for a in range(n_act):
        u[a] -= th[a] * t_sum  # θ_a (G_a − Ḡ): the gradient in z
        s2 += q[a]
    # H = diag(u + q) − (u + q)θᵀ − θ(u + q)ᵀ + (Σ q) θθᵀ  (Σ_a θ_a² G'_a = Σ q)
    for b in range(n_act - 1):
        grad[b] = u[b]
        for c in range(n_act - 1):
            h = -(u[b] + q[b]) * th[c] - th[b] * (u[c] + q[c]) + s2 * th[b] * th[c]
            if b == c:
                h += u[b] + q[b]
            hess[b, c] = h
    return value


@njit(cache=True)
def _laplace_mode(rows, lo, hi, a0, kappa, alpha_c, z, th, grad, hess, chol):
    """Damped Newton to the mode of g; returns g there and −H's Cholesky in ``chol``."""
    n_act = rows.shape[1]
    m = n_act - 1
    if not z[0] == z[0]:  # NaN: start at the pooled frequencies (else: warm, from z)
        for a in range(n_act):
            tot = alpha_c[a]
            for v in range(lo, hi):
                tot += rows[v, a]
            th[a] = tot
        for a in range(m):
            z[a] = math.log(th[a]) - math.log(th[m])
    value = _laplace_objective(rows, lo, hi, a0, kappa, alpha_c, z, th, grad, hess)
    step = np.empty(m)
    trial = np.empty(m)
    for _ in range(100):
        # −H + λI until positive definite
        shift = 0.0
        while True:
            ok = _cholesky(hess, shift, chol)
            if ok:
                break
            shift = 1e-8 if shift == 0.0 else shift * 10.0
        _chol_solve(chol, grad, step)
        size = 0.0
        for a in range(m):
            size = max(size, abs(step[a]))
        scale = 1.0 if size < 5.0 else 5.0 / size
        while True:
            for a in range(m):
                trial[a] = z[a] + scale * step[a]
            new = _laplace_objective(rows, lo, hi, a0, kappa, alpha_c, trial, th, grad, hess)
            if new >= value - 1e-12 * abs(value) or scale < 1e-8:
                break
            scale *= 0.5
        for a in range(m):
            z[a] = trial[a]
        done = abs(new - value) <= 1e-13 * max(1.0, abs(value)) and scale * size < 1e-9
        value = new
        if done or scale * size < 1e-10:
            break
    _cholesky(hess, 0.0, chol)
    return value


@njit(cache=True)
def _cholesky(hess, shift, chol) -> bool:
    """Lower Cholesky factor of −hess + shift·I into ``chol``; False where not PD."""
    m = hess.shape[0]
    for i in range(m):
        for j in range(i + 1):
            x = -hess[i, j] + (shift if i == j else 0.0)
            for k in range(j):
                x -= chol[i, k] * chol[j, k]
            if i == j:
                if not x > 0.0:
                    return False
                chol[i, i] = math.sqrt(x)
            else:
                chol[i, j] = x / chol[j, j]
        for j in range(i + 1, m):
            chol[i, j] = 0.0
    return True


@njit(cache=True)
def _chol_solve(chol, b, out) -> None:
    """Solve (L Lᵀ) out = b."""
    m = chol.shape[0]
    for i in range(m):
        x = b[i]
        for k in range(i):
            x -= chol[i, k] * out[k]
        out[i] = x / chol[i, i]
    for i in range(m - 1, -1, -1):
        x = out[i]
        for k in range(i + 1, m):
            x -= chol[k, i] * out[k]
        out[i] = x / chol[i, i]



#: Importance samples per (context, κ) on the Laplace route, the t proposal's degrees of
#: freedom and its scale over the Laplace covariance.
LAPLACE_SAMPLES = 32
_T_DF = 5.0
_T_SCALE = 1.25


@njit(cache=True)
def _laplace_is(rows, lo, hi, a0, kappa, alpha_c, z, th, grad, hess, chol, logths, logw):
    """Log E_{θ~Dir(α_c)}[Π_v Π_a (α⁰_a + κθ_a)^(n_va)] by importance sampling in z.

    The proposal is a multivariate t (``_T_DF`` degrees of freedom) at the mode of θ_c's
    posterior with ``_T_SCALE``² times the Laplace covariance (−H)⁻¹: where the posterior is
    sharp (large κ, thick data) it is nearly Gaussian there and the weights nearly equal;
    where it is wide and skewed (small κ), the t's tails still cover it.  The samples'
    log θ and log weights are left in ``logths`` and ``logw`` (for resampling).
    """
    n_act = rows.shape[1]
    m = n_act - 1
    _laplace_mode(rows, lo, hi, a0, kappa, alpha_c, z, th, grad, hess, chol)
    asum = 0.0
    norm = 0.0
    for a in range(n_act):
        asum += alpha_c[a]
        norm -= math.lgamma(alpha_c[a])
    norm += math.lgamma(asum)
    logdet_l = 0.0
    for a in range(m):
        logdet_l += math.log(chol[a, a])
    nu = _T_DF
    # log t density normaliser: Σ = c²(LLᵀ)⁻¹, log|Σ|^½ = m log c − Σ log L_aa
    lt0 = (
        math.lgamma((nu + m) / 2.0) - math.lgamma(nu / 2.0) - 0.5 * m * math.log(nu * math.pi)
        - (m * math.log(_T_SCALE) - logdet_l)
    )
    eps = np.empty(m)
    y = np.empty(m)
    zz = np.empty(m)
    for s in range(logw.shape[0]):
        for a in range(m):
            eps[a] = np.random.standard_normal()
        w = math.sqrt(nu / np.random.gamma(nu / 2.0, 2.0))
        for i in range(m - 1, -1, -1):  # Lᵀ y = ε: y ~ N(0, (LLᵀ)⁻¹)
            x = eps[i]
            for k in range(i + 1, m):
                x -= chol[k, i] * y[k]
            y[i] = x / chol[i, i]
        quad = 0.0
        for a in range(m):
            zz[a] = z[a] + _T_SCALE * w * y[a]
            quad += (w * eps[a]) ** 2  # δᵀΣ⁻¹δ = ||Lᵀδ||²/c² = w²||ε||²
        lq = lt0 - 0.5 * (nu + m) * math.log1p(quad / nu)
        gz = _laplace_value(rows, lo, hi, alpha_c, a0, kappa, zz, th)
        logw[s] = gz + norm - lq
        for a in range(n_act):
            logths[s, a] = math.log(th[a]) if th[a] > 0.0 else -745.0
    top = logw.max()
    acc = 0.0
    for s in range(logw.shape[0]):
        acc += math.exp(logw[s] - top)
    return top + math.log(acc / logw.shape[0])


# ----------------------------------------------------------------------------- public
@njit(cache=True)
def _seed(base: int, k: int) -> None:
    """Seed numba's generator for (context, grid point): ``base`` is the context's own."""
    np.random.seed((base + 1_000_003 * k) % 4_294_967_291)


@njit(cache=True, parallel=True)
def log_marginal(rows, starts, a0, log_kappa, seeds):
    """Log p(n_c·· | κ) per coarse context and grid point (action-sequence likelihood).

    Parameters
    ----------
    rows : (M, |A|) float64
        The children of the coarse contexts, grouped.
    starts : (G + 1,) int64
        Group bounds.
    a0 : (|A|,) float64
        α⁰ > 0.
    log_kappa : (K,) float64
        The grid of log κ.
    seeds : (G,) int64
        Each context's seed of numba's generator for the IS route (large or fractional
        contexts), so that a context's value does not depend on the others or their order.

    Returns
    -------
    (G, K) float64
    """
    n_groups = starts.shape[0] - 1
    out = np.empty((n_groups, log_kappa.shape[0]))
    for g in prange(n_groups):
        _group_log_marginal(rows, starts[g], starts[g + 1], a0, log_kappa, seeds[g], out[g])
    return out


@njit(cache=True)
def _group_log_marginal(rows, lo, hi, a0, log_kappa, seed, out):
    """:func:`log_marginal` of one coarse context, into ``out`` (K,)."""
    n_k = log_kappa.shape[0]
    n_act = rows.shape[1]
    b0sum = 0.0
    for a in range(n_act):
        b0sum += a0[a]
    alpha_c = np.empty(n_act)
    if _total(rows, lo, hi) > EXACT_MAX:
        m1 = n_act - 1
        z = np.empty(m1)
        th = np.empty(n_act)
        grad = np.empty(m1)
        hess = np.empty((m1, m1))
        chol = np.empty((m1, m1))
        lap_th = np.empty((LAPLACE_SAMPLES, n_act))
        lap_w = np.empty(LAPLACE_SAMPLES)
        for a in range(n_act):
            alpha_c[a] = (hi - lo) * a0[a]
        z[0] = np.nan  # the first κ starts cold, the next from the last mode
        for k in range(n_k):
            _seed(seed, 0)
            kappa = math.exp(log_kappa[k])
            out[k] = _laplace_is(
                rows, lo, hi, a0, kappa, alpha_c, z, th, grad, hess, chol, lap_th, lap_w
            ) - _denominator(rows, lo, hi, b0sum, kappa)
    elif is_exact(rows, lo, hi):
        logc = np.empty((n_act, EXACT_MAX + 1))
        fwd = np.empty((n_act, EXACT_MAX + 1))
        term = np.empty(EXACT_MAX + 1)
        lin = np.empty(EXACT_MAX + 1)
        acc = np.empty(EXACT_MAX + 1)
        degrees = np.empty(n_act, np.int64)
        _exact_setup(rows, lo, hi, a0, logc, degrees, alpha_c)
        for k in range(n_k):
            logk = log_kappa[k]
            x = _log_expectation(rows, lo, hi, a0, logc, alpha_c, logk, degrees, lin, acc, term)
            if not x == x:  # NaN: outside the tilt's bound, in log space
                x = _forward(logc, alpha_c, logk, degrees, fwd, term)
            out[k] = x - _denominator(rows, lo, hi, b0sum, math.exp(logk))
    else:
        samples = np.empty((IS_SAMPLES, n_act))
        logw = np.empty(IS_SAMPLES)
        for k in range(n_k):
            # one stream at every κ (common random numbers): a smooth likelihood in κ
            _seed(seed, 0)
            logk = log_kappa[k]
            _is_weights(rows, lo, hi, a0, math.exp(logk), logk, samples, logw)
            top = logw.max()
            s1 = 0.0
            for s in range(IS_SAMPLES):
                s1 += math.exp(logw[s] - top)
            out[k] = top + math.log(s1 / IS_SAMPLES)


@njit(cache=True)
def _entropy(p: np.ndarray) -> float:
    h = 0.0
    for a in range(p.shape[0]):
        if p[a] > 0.0:
            h -= p[a] * math.log(p[a])
    return h


@njit(cache=True)
def _mutual(rows, lo, hi, a0, kappa, logth, beta, lth, mix):
    """One draw of I_c = H(Σ_v p_v θ_cv) − Σ_v p_v H(θ_cv) given θ_c, p_v = n_v/n_c."""
    n_act = rows.shape[1]
    nc = 0.0
    for v in range(lo, hi):
        for a in range(n_act):
            nc += rows[v, a]
    for a in range(n_act):
        mix[a] = 0.0
        beta[a] = a0[a] + kappa * math.exp(logth[a])  # α⁰ + κθ_c, once for every child
    hsum = 0.0
    for v in range(lo, hi):
        # θ_cv ~ Dir(α⁰ + κθ_c + n_cv) by normalised gammas: n_cv ≥ 1 somewhere, so the
        # sum is positive; a component that underflows to 0 adds 0 to either entropy
        nv = 0.0
        total = 0.0
        for a in range(n_act):
            nv += rows[v, a]
            g = np.random.gamma(beta[a] + rows[v, a])
            lth[a] = g
            total += g
        pv = nv / nc
        for a in range(n_act):
            p = lth[a] / total
            mix[a] += pv * p
            lth[a] = p
        hsum += pv * _entropy(lth)
    return max(_entropy(mix) - hsum, 0.0)


@njit(cache=True)
def _group_draws(rows, lo, hi, a0, logk, n, out, offset):
    """``n`` joint draws (θ_c, θ_cv) of I_c at one κ, into ``out[offset:offset + n]``."""
    n_act = rows.shape[1]
    kappa = math.exp(logk)
    beta = np.empty(n_act)
    lth = np.empty(n_act)
    mix = np.empty(n_act)
    logth = np.empty(n_act)
    if _total(rows, lo, hi) > SAMPLE_EXACT_MAX:  # θ_c by resampling the Laplace-IS draws
        m1 = n_act - 1
        z = np.empty(m1)
        th = np.empty(n_act)
        grad = np.empty(m1)
        hess = np.empty((m1, m1))
        chol = np.empty((m1, m1))
        alpha_c = np.empty(n_act)
        for a in range(n_act):
            alpha_c[a] = (hi - lo) * a0[a]
        z[0] = np.nan
        lap_th = np.empty((LAPLACE_SAMPLES, n_act))
        lap_w = np.empty(LAPLACE_SAMPLES)
        _laplace_is(rows, lo, hi, a0, kappa, alpha_c, z, th, grad, hess, chol, lap_th, lap_w)
        top = lap_w.max()
        cum = np.empty(LAPLACE_SAMPLES)
        acc = 0.0
        for s in range(LAPLACE_SAMPLES):  # sampling–importance–resampling
            acc += math.exp(lap_w[s] - top)
            cum[s] = acc
        for i in range(n):
            s = min(np.searchsorted(cum, np.random.random() * acc), LAPLACE_SAMPLES - 1)
            out[offset + i] = _mutual(rows, lo, hi, a0, kappa, lap_th[s], beta, lth, mix)
    elif is_exact(rows, lo, hi):
        logc = np.empty((n_act, EXACT_MAX + 1))
        fwd = np.empty((n_act, EXACT_MAX + 1))
        term = np.empty(EXACT_MAX + 1)
        cum = np.empty(EXACT_MAX + 1)
        degrees = np.empty(n_act, np.int64)
        alpha_c = np.empty(n_act)
        k_out = np.empty(n_act, np.int64)
        _exact_setup(rows, lo, hi, a0, logc, degrees, alpha_c)
        _forward(logc, alpha_c, logk, degrees, fwd, term)
        total = 0
        width = 1
        for a in range(n_act):
            total += degrees[a]
            width = max(width, degrees[a] + 1)
        tab = np.empty((n_act, total + 1, width))
        tab_acc = np.empty((n_act, total + 1))
        acc0 = _exact_tables(fwd, term, total, degrees, logc, alpha_c, logk, cum, tab, tab_acc)
        post = np.empty(n_act)
        for i in range(n):
            _draw_exact(cum, acc0, total, degrees, tab, tab_acc, alpha_c, k_out, post, logth)
            out[offset + i] = _mutual(rows, lo, hi, a0, kappa, logth, beta, lth, mix)
    else:  # sampling–importance–resampling from the IS draws
        samples = np.empty((IS_SAMPLES, n_act))
        logw = np.empty(IS_SAMPLES)
        cum = np.empty(IS_SAMPLES)
        _is_weights(rows, lo, hi, a0, kappa, logk, samples, logw)
        top = logw.max()
        acc = 0.0
        for s in range(IS_SAMPLES):
            acc += math.exp(logw[s] - top)
            cum[s] = acc
        for i in range(n):
            s = np.searchsorted(cum, np.random.random() * acc)
            if s >= IS_SAMPLES:
                s = IS_SAMPLES - 1
            out[offset + i] = _mutual(rows, lo, hi, a0, kappa, samples[s], beta, lth, mix)


@njit(cache=True, parallel=True)
def context_moments(rows, starts, a0, log_kappa, n_samples, seeds):
    """E[I_c | κ] and Var[I_c | κ] (nats) per context and grid point, by Monte Carlo.

    ``n_samples[g, k]`` joint draws (θ_c from its posterior, exact or by SIR; θ_cv
    conjugate) for context g at grid point k (none where < 2: zeros), each (g, k) from its
    own stream, seeded by the context's seed (``seeds``, as :func:`log_marginal` takes
    them) and k: the values do not depend on the threads or the other contexts.
    """
    n_groups = starts.shape[0] - 1
    n_k = log_kappa.shape[0]
    mean = np.zeros((n_groups, n_k))
    var = np.zeros((n_groups, n_k))
    for gk in prange(n_groups * n_k):
        g = gk // n_k
        k = gk % n_k
        n = n_samples[g, k]
        if n < 2:
            continue
        buf = np.empty(n)
        _seed(seeds[g], k)
        _group_draws(rows, starts[g], starts[g + 1], a0, log_kappa[k], n, buf, 0)
        m = 0.0
        for i in range(n):
            m += buf[i]
        m /= n
        v = 0.0
        for i in range(n):
            v += (buf[i] - m) ** 2
        mean[g, k] = m
        var[g, k] = v / (n - 1)
    return mean, var


#: The fixed blocks of contexts that :func:`context_draws` sums separately (in parallel),
#: then in order: the draws do not depend on the number of threads.
DRAW_BLOCKS = 64


@njit(cache=True, parallel=True)
def context_draws(rows, starts, a0, log_kappa, draw_order, kstart, seed):
    """Σ_c n_c I_c per draw (nats; divide by N): joint draws of (κ, θ_c, θ_cv).

    Draw d sits at grid point k where d is in ``draw_order[kstart[k]:kstart[k+1]]``; each
    context draws θ_c and its children once per draw, from its own stream (seeded by
    ``seed`` and its index), so the contexts run in parallel: context g adds into block
    g mod :data:`DRAW_BLOCKS`, and the blocks are summed in order.
    """
    n_groups = starts.shape[0] - 1
    n_k = log_kappa.shape[0]
    n_draws = draw_order.shape[0]
    n_act = rows.shape[1]
    blocks = max(1, min(DRAW_BLOCKS, n_groups))
    acc = np.zeros((blocks, n_draws))
    for b in prange(blocks):
        buf = np.empty(n_draws)
        for g in range(b, n_groups, blocks):
            lo, hi = starts[g], starts[g + 1]
            nc = 0.0
            for v in range(lo, hi):
                for a in range(n_act):
                    nc += rows[v, a]
            _seed(seed, g)
            for k in range(n_k):
                r = kstart[k + 1] - kstart[k]
                if r == 0:
                    continue
                _group_draws(rows, lo, hi, a0, log_kappa[k], r, buf, 0)
                for i in range(r):
                    acc[b, draw_order[kstart[k] + i]] += nc * buf[i]
    out = np.zeros(n_draws)
    for b in range(blocks):
        for d in range(n_draws):
            out[d] += acc[b, d]
    return out
