"""Kernels against exact references: the random streams and samplers of ``_kernels.rng``
(Kolmogorov–Smirnov against scipy), the Dirichlet entropy moments of ``_kernels.special``
against mpmath at 50 digits, and the joint model's closed form against Monte Carlo."""

from __future__ import annotations

import mpmath
import numba
import numpy as np
import pytest
from scipy import stats
from scipy.special import digamma, gammainc, gammaln, polygamma

from bayes_featsel._kernels import rng, sampling, tables
from bayes_featsel._kernels.special import digamma as kernel_digamma
from bayes_featsel._kernels.special import trigamma
from bayes_featsel._rng import make_seeds

# Every KS test below uses a fixed seed and must give p > P_MIN: with a correct sampler a
# p-value is uniform, so a given seed fails with probability 1e-3 (and then always).
P_MIN = 1e-3
N_KS = 20_000
SHAPES = [1e-3, 0.05, 0.5, 1.0, 2.5, 30.0]


# --- random streams -----------------------------------------------------------------------


@numba.njit
def _words(seed, draw, n):
    state = rng.stream(seed, draw)
    out = np.empty(n, dtype=np.uint64)
    for i in range(n):
        out[i] = rng.next_u64(state)
    return out


@numba.njit
def _variates(kind, a, seed, n):
    """n variates from one stream: 0 normal, 1 gamma(a), 2 log_gamma(a), 3 uniform,
    4 uniform_pos."""
    state = rng.stream(seed, 0)
    out = np.empty(n)
    for i in range(n):
        if kind == 0:
            out[i] = rng.normal(state)
        elif kind == 1:
            out[i] = rng.gamma(a, state)
        elif kind == 2:
            out[i] = rng.log_gamma(a, state)
        elif kind == 3:
            out[i] = rng.uniform(state)
        else:
            out[i] = rng.uniform_pos(state)
    return out


def test_stream_is_keyed_by_seed_and_draw():
    a = _words(7, 3, 16)
    np.testing.assert_array_equal(a, _words(7, 3, 16))
    np.testing.assert_array_equal(a, _words(np.uint64(7), np.int64(3), 16))  # as a word
    assert rng.stream(7, 3).dtype == np.uint64 and rng.stream(7, 3).shape == (4,)
    # neighbouring draws and seeds give unrelated words (no shared or shifted outputs)
    others = [_words(7, 4, 16), _words(8, 3, 16), _words(7, 2, 16), _words(3, 7, 16)]
    for b in others:
        assert not np.isin(a, b).any()
    top = _words(np.uint64(2**64 - 1), 2**62, 4)  # the full 64-bit range is accepted
    assert len(set(top.tolist())) == 4


def test_uniforms_on_their_intervals():
    u = _variates(3, 0.0, 11, 200_000)
    up = _variates(4, 0.0, 11, 200_000)
    assert u.min() >= 0.0 and u.max() < 1.0 and up.min() > 0.0 and up.max() <= 1.0
    # the same words: uniform_pos = uniform + 2^-53, both on the 53-bit grid
    np.testing.assert_array_equal(up - u, 2.0**-53)
    assert (np.ldexp(u, 53) == np.round(np.ldexp(u, 53))).all()
    assert stats.kstest(u, "uniform").pvalue > P_MIN


def test_normal_passes_ks_in_the_bulk_and_in_the_tail():
    z = _variates(0, 0.0, 12, 2_000_000)
    assert stats.kstest(z, "norm").pvalue > P_MIN
    # the tail beyond the ziggurat's base r ≈ 3.654 comes from its own method: its mass,
    # and its shape given |z| > r (a KS test against the truncated normal)
    r = 3.6541528853610088
    tail = np.abs(z[np.abs(z) > r])
    p_tail = 2 * stats.norm.sf(r)
    assert abs(tail.size - z.size * p_tail) < 5 * np.sqrt(z.size * p_tail)
    cond = stats.kstest(tail, lambda x: 1 - stats.norm.sf(x) / stats.norm.sf(r))
    assert cond.pvalue > P_MIN
    assert (z > 0).mean() == pytest.approx(0.5, abs=5 * 0.5 / np.sqrt(z.size))


@pytest.mark.parametrize("a", SHAPES)
def test_gamma_passes_ks(a):
    g = _variates(1, a, 13, N_KS)
    assert (g >= 0).all()
    # For a = 1e-3 about half of the plain variates underflow (to 0 or to a subnormal): test
    # the distribution above t = 1e-300 (KS against the conditional CDF, computed by scipy's
    # regularized incomplete gamma, accurate there) and the mass below t (a binomial count).
    t = 1e-300
    below = stats.gamma(a).cdf(t)
    n_below = int((g <= t).sum())
    assert abs(n_below - N_KS * below) <= 5 * np.sqrt(N_KS * below * (1 - below)) + 1
    upper = g[g > t]
    ks = stats.kstest(upper, lambda x: (stats.gamma(a).cdf(x) - below) / (1 - below))
    assert ks.pvalue > P_MIN


def _log_gamma_cdf(y: np.ndarray, a: float) -> np.ndarray:
    """P(log G ≤ y) for G ~ Gamma(a) = P(a, e^y), the regularized lower incomplete gamma.

    For tiny a, log variates reach −10⁴ and e^y underflows, so below y = −700 use the first
    term of the series P(a, x) = x^a/Γ(a+1) · (1 − a x/(a+1) + …) in log form,
    exp(a y − ln Γ(a+1)): the next term is < e^−700 relative (scipy.stats.loggamma does the
    same in recent versions).
    """
    y = np.asarray(y, dtype=float)
    far = y < -700.0
    out = np.empty_like(y)
    out[far] = np.exp(a * y[far] - gammaln(a + 1.0))
    out[~far] = gammainc(a, np.exp(y[~far]))
    return out


@pytest.mark.parametrize("a", SHAPES)
def test_log_gamma_passes_ks(a):
    y = _variates(2, a, 14, N_KS)
    assert np.isfinite(y).all()
    # KS is invariant under the monotone map exp, so this is also the test of exp(log_gamma)
    # against scipy.stats.gamma, without exp underflowing for tiny a
    assert stats.kstest(y, lambda v: _log_gamma_cdf(v, a)).pvalue > P_MIN
    big = y > -700.0
    np.testing.assert_allclose(
        stats.gamma(a).cdf(np.exp(y[big])), _log_gamma_cdf(y[big], a), rtol=1e-12
    )


def test_log_gamma_cdf_reference_is_continuous():
    # the two branches of the reference CDF meet (so the KS reference has no seam)
    a = 1e-3
    lo, hi = _log_gamma_cdf(np.array([-700.0 - 1e-9, -700.0]), a)
    assert lo == pytest.approx(hi, rel=1e-10)


def _tiny_table():
    rows = [np.array([[3.0, 0.0, 1.0], [0.0, 2.0, 5.0], [1.0, 1.0, 0.0]])]
    a0 = np.full(3, 0.5)
    return rows, a0


def test_context_draws_depend_only_on_seed_and_index():
    rows, a0 = _tiny_table()
    _, seeds = make_seeds(5, 2_000)
    assert seeds.dtype == np.uint64
    a = sampling.table_draws(rows, a0, seeds)
    assert a.tobytes() == sampling.table_draws(rows, a0, seeds).tobytes()
    # draw d does not depend on how many draws there are
    np.testing.assert_array_equal(sampling.table_draws(rows, a0, seeds[:10]), a[:10])
    _, other = make_seeds(6, 2_000)
    b = sampling.table_draws(rows, a0, other)
    assert not np.isin(a, b).any()


@pytest.mark.skipif(
    numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least two numba threads to compare"
)
@pytest.mark.parametrize("prior", [0.5, 1e-3])  # plain and log-space rows
def test_context_draws_do_not_depend_on_threads(prior):
    rows, _ = _tiny_table()
    a0 = np.full(3, prior)
    _, seeds = make_seeds(8, 5_000)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = sampling.table_draws(rows, a0, seeds)
        numba.set_num_threads(2)
        two = sampling.table_draws(rows, a0, seeds)
    finally:
        numba.set_num_threads(before)
    assert one.tobytes() == two.tobytes()


def test_many_draws_have_no_duplicates():
    # 10⁵ draws: with 32-bit per-draw seeds about one pair of seeds would repeat (10¹⁰/2³³)
    # and give two identical draws; with 64-bit streams every draw differs.
    rows, a0 = _tiny_table()
    _, seeds = make_seeds(0, 100_000)
    h = sampling.table_draws(rows, a0, seeds)[:, 0]
    assert np.unique(h).size == h.size
    # and the draws are those of the model: mean within 5 standard errors of the closed form
    mean, _ = tables.context_posterior(rows[0], a0)
    assert abs(h.mean() - mean) < 5 * h.std() / np.sqrt(h.size)


# --- Dirichlet entropy moments against mpmath -----------------------------------------------

mpmath.mp.dps = 50


def _mp_moments(alpha) -> tuple[mpmath.mpf, mpmath.mpf]:
    """Exact E[H], Var[H] (nats) of Dir(alpha) at 50 digits, from E[H²] as in the docstring
    of tables.entropy_moments: u_k = ψ(α_k+1) − ψ(A+2), J = ψ′(A+2)."""
    a = [mpmath.mpf(float(x)) for x in alpha if x > 0]  # the float's exact binary value
    if len(a) <= 1:
        return mpmath.mpf(0), mpmath.mpf(0)
    total = mpmath.fsum(a)
    mean = mpmath.psi(0, total + 1) - mpmath.fsum(x / total * mpmath.psi(0, x + 1) for x in a)
    jac = mpmath.psi(1, total + 2)
    u = [mpmath.psi(0, x + 1) - mpmath.psi(0, total + 2) for x in a]
    su = mpmath.fsum(x * v for x, v in zip(a, u, strict=True))
    second = (
        su**2
        - mpmath.fsum(x**2 * v**2 for x, v in zip(a, u, strict=True))
        - jac * (total**2 - mpmath.fsum(x**2 for x in a))
        + mpmath.fsum(
            x * (x + 1) * ((v + 1 / (x + 1)) ** 2 + mpmath.psi(1, x + 2) - jac)
            for x, v in zip(a, u, strict=True)
        )
    ) / (total * (total + 1))
    return mean, second - mean**2


def _moment_grid() -> list[list[float]]:
    values = [1e-8, 1e-5, 1e-3, 0.05, 0.5, 1.0, 3.0, 30.0, 1e3, 1e5, 1e6, 1e8]
    grid = []
    for k in (2, 3, 6, 50):
        for v in values:
            grid.append([v] * k)  # uniform rows: the case that cancelled
            grid.append([0.0, *([v] * k)])  # a zero entry drops out
            grid.append([v * (1 + 1e-4 * j) for j in range(k)])  # near-uniform
            grid.append([v * (1 + 0.3 * j) for j in range(k)])
    grid += [
        [1e8, 1.0],
        [1e-8, 1e-8, 5.0],
        [1e8, 1e-8],
        [1e-8, 1e8, 0.0, 3.0],
        [1e8, 1e8 + 1],
        [1e8, 1e8, 1e-8],
        [5.0, 1e-8],
        [0.5, 1e-8, 1e-8, 1e8],
        [1e6] * 49 + [1.0],
        [1e-8] * 49 + [1e8],
        [1e8] * 49 + [1e-8],
        [1e-3, 2.0, 7.5, 1e4],
        [0.0, 1e-8, 0.0, 1e-8],
        [1e8, 0.0, 0.0, 2.0, 1e-5],
    ]
    return grid


def _rel(x: float, exact: mpmath.mpf) -> float:
    return float(abs(mpmath.mpf(x) - exact) / abs(exact)) if exact else abs(x)


def test_entropy_moments_match_mpmath_over_the_grid():
    grid = _moment_grid()
    worst_mean = worst_var = 0.0
    for row in grid:
        m, v = tables.entropy_moments(np.array(row))
        em, ev = _mp_moments(row)
        worst_mean = max(worst_mean, _rel(float(m), em))
        worst_var = max(worst_var, _rel(float(v), ev))
        # the same row as a prior on an empty row takes the shared-ψ path of zero counts
        m0, v0 = tables.entropy_moments(np.zeros(len(row)), np.array(row))
        np.testing.assert_allclose([m0, v0], [m, v], rtol=1e-14, atol=0)
        m1, v1 = tables.entropy_moments(np.array(row), variance=False)
        assert m1 == m and v1 == 0.0
    # reached: 6e-15 and 4e-11 (the old E[H²] − E[H]² gave 0 for K = 50, α = 1e8)
    assert worst_mean < 1e-12
    assert worst_var < 1e-8


def test_var_of_near_uniform_rows_with_huge_alpha():
    # the cases: K = 50, α = 1e6 (exact 9.8e-15; cancellation gave 7.1e-14),
    # K = 2, α = 1e8 (35x off) and K = 50, α = 1e8 (gave 0)
    for k, a in [(50, 1e6), (2, 1e8), (50, 1e8)]:
        m, v = tables.entropy_moments(np.full(k, a))
        em, ev = _mp_moments([a] * k)
        assert _rel(float(v), ev) < 1e-10 and _rel(float(m), em) < 1e-13
    assert float(tables.entropy_moments(np.full(50, 1e6))[1]) == pytest.approx(9.8e-15, rel=1e-3)


@pytest.mark.parametrize("prior", [1e-8, 0.5, 1e8])
def test_context_posterior_matches_mpmath_at_extreme_priors(prior):
    rows = np.array([[3.0, 0.0, 0.0], [1e8, 1.0, 0.0], [0.0, 5.0, 2.0], [1.0, 0.0, 0.0]])
    a0 = np.full(3, prior)
    mean, var = tables.context_posterior(rows, a0)
    mass = [mpmath.mpf(float(x)) for x in rows.sum(axis=1)]
    w = [x / mpmath.fsum(mass) for x in mass]
    ref = [_mp_moments(r + a0) for r in rows]
    exact_mean = mpmath.fsum(wi * mi for wi, (mi, _) in zip(w, ref, strict=True))
    exact_var = mpmath.fsum(wi**2 * vi for wi, (_, vi) in zip(w, ref, strict=True))
    assert _rel(mean, exact_mean) < 1e-12
    assert _rel(var, exact_var) < 1e-8


# --- joint model: closed form against Monte Carlo ---------------------------------------------


def _joint_sparse_table() -> np.ndarray:
    """Counts (4, 3, 3): 12 contexts, 8 of them empty, 3 actions."""
    counts = np.zeros((4, 3, 3))
    counts[0, 0] = [6, 1, 0]
    counts[1, 2] = [0, 3, 3]
    counts[2, 1] = [2, 0, 9]
    counts[3, 0] = [1, 1, 1]
    return counts


def _conditional_entropy_draws(beta: np.ndarray, n: int, seed: int) -> np.ndarray:
    """H(A|Φ) (nats) for n draws p(φ, a) ~ Dir(β) over every cell (numpy's Generator)."""
    gen = np.random.default_rng(seed)
    flat = beta.reshape(-1)
    out = []
    for _ in range(n // 50_000):
        p = gen.dirichlet(flat, size=50_000).reshape(50_000, -1, beta.shape[-1])
        ctx = p.sum(axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            joint = np.where(p > 0, p * np.log(p), 0.0).sum(axis=(1, 2))
            marg = np.where(ctx > 0, ctx * np.log(ctx), 0.0).sum(axis=1)
        out.append(marg - joint)  # H(A, Φ) − H(Φ)
    return np.concatenate(out)


def test_joint_posterior_matches_monte_carlo_of_the_joint_model():
    counts = _joint_sparse_table()
    a0 = np.full(3, 0.5)
    table = tables.observed(counts)
    assert table.n_contexts == 12 and len(table.keys) == 4
    mean, var = tables.joint_posterior(table, a0)
    n = 400_000
    h = _conditional_entropy_draws(counts + a0, n, seed=21)
    # Monte Carlo standard errors estimated from the draws: of the mean, sd/√n; of the
    # variance, the sd of (h − h̄)² over √n.
    se_mean = h.std() / np.sqrt(n)
    se_var = ((h - h.mean()) ** 2).std() / np.sqrt(n)
    # 5 standard errors: se_var/var ≈ 0.22 % here, so the tolerance is ≈ 1.1 % of Var; a
    # variance scaled by 1.1 is ~45 se away, and the 8 empty contexts'
    # n_empty·b0·(b0+1)·v0 term is 15 % of Var (~70 se).
    assert abs(mean - h.mean()) < 5 * se_mean
    assert abs(var - h.var()) < 5 * se_var
    assert 5 * se_var < 0.02 * var  # the test is tight enough to see a 10 % error


def test_digamma_and_trigamma_kernels_match_scipy():
    x = np.concatenate([np.geomspace(1e-4, 1e7, 5000), np.arange(1, 60) + 0.5])
    np.testing.assert_allclose(trigamma(x), polygamma(1, x), rtol=1e-14)
    # ψ has a root near 1.4616: compare absolutely there, relatively elsewhere
    err = np.abs(kernel_digamma(x) - digamma(x)) / np.maximum(1.0, np.abs(digamma(x)))
    assert err.max() < 1e-14
    assert np.isnan(trigamma(np.array([0.0, -1.0]))).all()
    assert np.isnan(kernel_digamma(np.array([0.0, -1.0]))).all()


def test_gamma_kernel_moments():
    # Gamma(a) has mean a and variance a; the kernel's three samplers (a = 1/2, a < 1, a ≥ 1)
    alpha = np.array([[0.5, 0.25, 3.0, 1.0]])

    @numba.njit
    def draw(a, n, seed):
        state = rng.stream(seed, 0)
        out = np.empty((n, a.shape[0]))
        for i in range(n):
            for k in range(a.shape[0]):
                out[i, k] = rng.gamma(a[k], state)
        return out

    g = draw(alpha[0], 200_000, 5)
    se = np.sqrt(alpha[0] / 200_000)
    np.testing.assert_array_less(np.abs(g.mean(axis=0) - alpha[0]), 5 * se)
    np.testing.assert_allclose(g.var(axis=0), alpha[0], rtol=0.05)
