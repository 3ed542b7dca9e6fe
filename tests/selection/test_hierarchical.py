"""The hierarchical Δ_f (model (c)): its integrals, its posterior and its options.

References: adaptive quadrature (scipy) of the θ_c integral, brute-force Monte Carlo of the
named model written plainly here, the model's closed-form limits in κ, and facts of the
README's example (which features matter).
"""

from __future__ import annotations

import numba
import numpy as np
import pytest
import xarray as xr
from scipy.integrate import quad
from scipy.special import gammaln

import bayes_featsel as bfs
from bayes_featsel._kernels import hierarchical as kernels
from bayes_featsel._kernels import tables
from bayes_featsel.counts._table import as_table
from bayes_featsel.datasets import synthetic_policy
from bayes_featsel.selection import hierarchical as hier

A0 = np.array([0.5, 0.5])
# one coarse context, three children (|A| = 2)
ROWS = np.array([[3.0, 0.0], [1.0, 2.0], [0.0, 1.0]])
STARTS = np.array([0, 3], dtype=np.int64)
SEEDS = np.array([7], dtype=np.int64)


def _log_dm(n: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """log DM(n; β) of the action sequence (no multinomial coefficient), β (..., |A|)."""
    return (
        gammaln(beta.sum(-1))
        - gammaln(n.sum() + beta.sum(-1))
        + (gammaln(n + beta) - gammaln(beta)).sum(-1)
    )


def _quadrature(kappa: float, rows: np.ndarray, a0: np.ndarray) -> float:
    """log ∫ Beta(θ; m·α⁰) Π_v DM(n_v; α⁰ + κ(θ, 1 − θ)) dθ by adaptive quadrature."""
    alpha = len(rows) * a0

    def f(t: float) -> float:
        th = np.array([t, 1.0 - t])
        lp = (alpha - 1) @ np.log(th) + gammaln(alpha.sum()) - gammaln(alpha).sum()
        return np.exp(lp + sum(_log_dm(r, a0 + kappa * th) for r in rows))

    value = quad(f, 0, 1, limit=400, points=[1e-6, 1 - 1e-6], epsabs=0, epsrel=1e-13)[0]
    return float(np.log(value))


# ----------------------------------------------------------------------------- the θ_c integral
def test_the_exact_expansion_equals_adaptive_quadrature():
    log_k = np.log([1e-3, 0.1, 1.0, 10.0, 100.0])
    got = kernels.log_marginal(ROWS, STARTS, A0, log_k, SEEDS)[0]
    want = [_quadrature(np.exp(u), ROWS, A0) for u in log_k]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)


def test_the_exact_expansion_equals_a_brute_force_monte_carlo_over_three_actions():
    rng = np.random.default_rng(0)
    a0 = np.array([0.3, 0.5, 0.7])
    rows = np.array([[2.0, 0, 1], [0, 3, 0], [1, 1, 1], [0, 0, 2]])
    starts = np.array([0, 4], dtype=np.int64)
    theta = rng.dirichlet(len(rows) * a0, size=400_000)  # θ_c from its prior
    for kappa in (0.5, 5.0, 50.0):
        ll = sum(_log_dm(r, a0 + kappa * theta) for r in rows)
        top = ll.max()
        w = np.exp(ll - top)
        mc = top + np.log(w.mean())
        se = w.std() / np.sqrt(len(w)) / w.mean()  # of the log, to first order
        got = kernels.log_marginal(rows, starts, a0, np.log([kappa]), SEEDS)[0, 0]
        assert abs(got - mc) < 4 * se


@pytest.mark.parametrize("a0", [np.full(5, 0.5), np.full(3, 0.05), np.full(6, 2.0)])
@pytest.mark.parametrize("n", [12, 150, 395])
@pytest.mark.parametrize("kind", ["mixed", "one-sided"])
def test_the_linear_convolution_equals_the_log_space_one(a0, n, kind):
    """The tilted linear-arithmetic expansion (fast) against the log-add one, to 1e-8."""
    rng = np.random.default_rng(n)
    n_act = len(a0)
    if kind == "mixed":
        rows = np.vstack([
            rng.multinomial(n // 2, rng.dirichlet(np.ones(n_act))),
            rng.multinomial(n // 4, np.ones(n_act) / n_act),
            rng.multinomial(n - n // 2 - n // 4, rng.dirichlet(np.ones(n_act))),
        ]).astype(float)  # fmt: skip
    else:  # every count of one child on one action: the widest coefficients
        rows = np.zeros((2, n_act))
        rows[0, 0], rows[1, 1] = n - 1, 1
    log_k = np.log(np.logspace(-7, 9, 33))
    got = kernels.log_marginal(rows, np.array([0, len(rows)]), a0, log_k, SEEDS)[0]
    size = kernels.EXACT_MAX + 1
    logc, fwd, term = np.empty((n_act, size)), np.empty((n_act, size)), np.empty(size)
    degrees, alpha_c = np.empty(n_act, np.int64), np.empty(n_act)
    kernels._exact_setup(rows, 0, len(rows), a0, logc, degrees, alpha_c)
    want = [
        kernels._forward(logc, alpha_c, u, degrees, fwd, term)
        - kernels._denominator(rows, 0, len(rows), a0.sum(), np.exp(u))
        for u in log_k
    ]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-8)


def test_importance_sampling_beyond_the_expansion_agrees_with_it():
    """Fractional counts take the IS route: within 0.05 nats of the exact value."""
    rng = np.random.default_rng(3)
    a0 = np.full(4, 0.5)
    rows = rng.multinomial(30, [0.4, 0.3, 0.2, 0.1], size=3).astype(float)
    starts = np.array([0, 3], dtype=np.int64)
    log_k = np.log([0.3, 3.0, 30.0, 300.0])
    exact = kernels.log_marginal(rows, starts, a0, log_k, SEEDS)[0]
    sampled = kernels.log_marginal(rows + 1e-12, starts, a0, log_k, SEEDS)[0]
    np.testing.assert_allclose(sampled, exact, atol=0.05)


def test_kappa_limits_are_the_coarse_and_the_fine_evidence():
    # κ → ∞: every child is θ_c, the aggregated row's Dirichlet–multinomial, prior m·α⁰
    coarse = tables.log_evidence(ROWS.sum(0, keepdims=True), len(ROWS) * A0)
    got = kernels.log_marginal(ROWS, STARTS, A0, np.log([1e12]), SEEDS)[0, 0]
    assert got == pytest.approx(coarse, abs=1e-6)
    # κ → 0: every child is its own Dir(α⁰), as the evidence's fine model
    got = kernels.log_marginal(ROWS, STARTS, A0, np.log([1e-12]), SEEDS)[0, 0]
    assert got == pytest.approx(tables.log_evidence(ROWS, A0), abs=1e-9)


# ----------------------------------------------------------------------------- I_c given κ
def _posterior_theta(kappa: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """θ_c (2 actions) from its posterior given κ, on a fine grid (plain numpy)."""
    grid = np.linspace(1e-6, 1 - 1e-6, 40_001)
    alpha = len(ROWS) * A0
    logp = (alpha[0] - 1) * np.log(grid) + (alpha[1] - 1) * np.log1p(-grid)
    th = np.stack([grid, 1 - grid], axis=1)
    logp = logp + sum(_log_dm(r, A0 + kappa * th) for r in ROWS)
    p = np.exp(logp - logp.max())
    return rng.choice(grid, size=n, p=p / p.sum())


def _mutual_information(theta: np.ndarray, kappa: float, rng: np.random.Generator) -> float:
    n_v = ROWS.sum(1)
    w = n_v / n_v.sum()
    th = np.array([theta, 1 - theta])
    q = np.array([rng.dirichlet(A0 + kappa * th + r) for r in ROWS])
    mix = w @ q
    h = lambda x: -(x * np.log(x)).sum(axis=-1)  # noqa: E731
    return float(h(mix) - w @ h(q))


def test_conditional_moments_match_an_independent_monte_carlo():
    kappa, n = 3.0, 20_000
    rng = np.random.default_rng(1)
    ref = np.array([_mutual_information(t, kappa, rng) for t in _posterior_theta(kappa, n, rng)])
    counts = np.array([[4096]], dtype=np.int64)
    mean, var = kernels.context_moments(ROWS, STARTS, A0, np.log([kappa]), counts, SEEDS)
    se = np.sqrt(ref.var() / n + var[0, 0] / 4096)
    assert abs(mean[0, 0] - ref.mean()) < 3 * se
    assert var[0, 0] == pytest.approx(ref.var(), rel=0.08)  # sd of a variance at 4096 draws


def test_a_feature_that_does_not_change_the_actions_has_no_information_at_large_kappa():
    counts = np.array([[64]], dtype=np.int64)
    mean, _ = kernels.context_moments(ROWS, STARTS, A0, np.log([1e12]), counts, SEEDS)
    assert 0.0 <= mean[0, 0] < 1e-9


# ----------------------------------------------------------------------------- the method
def _one_feature_counts() -> xr.DataArray:
    """A coarse feature c (3 values) and the feature f (3 values) of 2 actions."""
    n = np.array(
        [
            [[3, 0], [1, 2], [0, 1]],
            [[2, 2], [4, 0], [0, 0]],
            [[0, 3], [1, 1], [2, 0]],
        ],
        dtype=float,
    )
    return xr.DataArray(n, dims=["c", "f", "action"])


def _brute_force(counts: xr.DataArray, n_prior: int, seed: int) -> tuple[float, float, float]:
    """The posterior mean, sd and effective size of Δ_f (nats) by importance sampling of
    (log κ, θ_c) from their prior, θ_cv drawn given them: the named model, written plainly."""
    rng = np.random.default_rng(seed)
    n = counts.values
    n_act = n.shape[-1]
    s = float(n_act)
    z = rng.logistic(size=n_prior)  # log κ − log s is standard logistic
    kappa = s * np.exp(z)
    logw = np.zeros(n_prior)
    thetas = []
    for c in range(n.shape[0]):
        kids = n[c][n[c].sum(1) > 0]
        th = rng.dirichlet(len(kids) * np.full(n_act, 0.5), size=n_prior)
        thetas.append((kids, th))
        for r in kids:
            logw += _log_dm(r, 0.5 + kappa[:, None] * th)
    w = np.exp(logw - logw.max())
    w /= w.sum()
    keep = rng.choice(n_prior, size=40_000, p=w)  # resample, then draw the children
    total = n.sum()
    delta = np.zeros(len(keep))
    h = lambda x: -(x * np.log(x)).sum(axis=-1)  # noqa: E731
    for kids, th in thetas:
        n_v = kids.sum(1)
        p_v = n_v / n_v.sum()
        beta = 0.5 + kappa[keep, None, None] * th[keep, None, :] + kids[None]
        q = rng.gamma(beta)
        q /= q.sum(-1, keepdims=True)
        mix = np.einsum("v,dva->da", p_v, q)
        delta += n_v.sum() / total * (h(mix) - h(q) @ p_v)
    return float(delta.mean()), float(delta.std()), float(1 / (w**2).sum())


def test_the_posterior_of_delta_matches_an_independent_monte_carlo_of_the_model():
    counts = _one_feature_counts()
    got = bfs.feature_importance(counts, method="hierarchical", base=np.e).sel(feature="f")
    mean, sd, ess = _brute_force(counts, 2_000_000, seed=0)
    assert ess > 20_000
    # the two Monte Carlo errors: the reference's and the method's own (its delta_mcse)
    se = np.hypot(sd / np.sqrt(min(ess, 40_000)), float(got["delta_mcse"]))
    assert float(got["delta_mcse"]) < 0.06 * sd
    assert abs(float(got["delta"]) - mean) < 3 * se
    assert float(got["delta_sd"]) == pytest.approx(sd, rel=0.03)
    # a mutant that drops κ's share of the variance (the law of total variance) fails
    ct = as_table(counts)
    post = hier.fit_kappa(ct.table, 1, np.full(2, 0.5), scale=2.0)
    _, var_within, _ = hier.hierarchical_moments(post, np.full(2, 0.5), 0.0 + counts.sum().item(),
                                              within_only=True)  # fmt: skip
    assert abs(np.sqrt(var_within) - sd) > 0.03 * sd


def test_dense_and_sparse_counts_give_the_same_posterior():
    obs, opt = synthetic_policy(400, {"a": 3, "b": 4, "z": 5}, relevant=["a"], n_actions=4, seed=2)
    dense = bfs.feature_importance(bfs.count_actions(obs, opt), method="hierarchical")
    sparse = bfs.feature_importance(
        bfs.count_actions(obs, opt, sparse=True), method="hierarchical"
    )
    for name in ("delta", "delta_sd", "log_kappa", "log_kappa_sd", "log_kappa_hdi"):
        np.testing.assert_allclose(dense[name], sparse[name], rtol=0, atol=1e-10)


@pytest.fixture(scope="module")
def readme():
    cards = {"north": 4, "east": 4, "here": 4, "items": 3, "noise": 12}
    obs, opt = synthetic_policy(
        800, cards, relevant=["north", "east"], n_actions=6, noise=0.15, ties=0.1, seed=0
    )
    counts = bfs.count_actions(obs, opt)
    return counts, bfs.feature_importance(counts, method="hierarchical", draws=400, seed=0)


def test_the_readme_example_ranks_the_relevant_features_first_and_shrinks_the_rest(readme):
    _, imp = readme
    relevant = imp["delta"].sel(feature=["north", "east"])
    irrelevant = imp["delta"].sel(feature=["here", "items", "noise"])
    assert float(relevant.min()) > float(irrelevant.max())
    # an irrelevant feature's 94 % HDI starts within 0.01 bits of 0
    lower = imp["delta_hdi"].sel(feature=["here", "items", "noise"], hdi="lower")
    assert float(lower.max()) < 0.01
    # and its pooling strength is large: E[log κ] above the relevant ones' HDI
    assert float(imp["log_kappa"].sel(feature=["here", "items", "noise"]).min()) > float(
        imp["log_kappa_hdi"].sel(feature=["north", "east"], hdi="higher").max()
    )


def test_the_hyperprior_scale_moves_neither_the_ranking_nor_a_mean_by_20_percent(readme):
    counts, base = readme
    for factor in (0.1, 10.0):
        other = bfs.feature_importance(counts, method="hierarchical", kappa_scale=6 * factor)
        assert list(np.argsort(-other["delta"].values)[:2]) == list(
            np.argsort(-base["delta"].values)[:2]
        )
        np.testing.assert_allclose(other["delta"], base["delta"], rtol=0.2)


def test_draws_are_a_posterior_of_delta_and_arviz_reads_them(readme):
    import arviz as az

    _, imp = readme
    draws = imp["delta_draws"].values[0]
    assert draws.min() >= 0.0
    np.testing.assert_allclose(draws.mean(0), imp["delta"], atol=4 * imp["delta_sd"].max() / 20)
    summary = az.summary(bfs.to_inference_data(imp), kind="stats")
    assert list(summary.index) == [f"delta[{f}]" for f in imp.feature.values]


def test_algorithm_2_runs_on_it(readme):
    counts, _ = readme
    assert bfs.select_features(counts, rule="mean", method="hierarchical") == ["north", "east"]


def test_given_conditions_each_feature_on_a_set():
    obs, opt = synthetic_policy(600, {"a": 3, "b": 3, "z": 4}, relevant=["a", "b"], seed=4)
    counts = bfs.count_actions(obs, opt)
    imp = bfs.feature_importance(counts, method="hierarchical", given=["a"])
    assert imp.attrs["given"] == ["a"]
    # f = b given {a} is f's leave-one-out from the counts of (a, b) alone
    alone = bfs.feature_importance(counts.sum("z"), method="hierarchical")
    assert float(imp["delta"].sel(feature="b")) == pytest.approx(
        float(alone["delta"].sel(feature="b")), rel=1e-12
    )
    kept = bfs.feature_importance(counts, method="hierarchical", given="bayes")
    assert kept.attrs["given"] == bfs.select_features(counts, rule="bayes")


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("options", "error", "match"),
    [
        ({"kappa_grid": (-15, 15, 5)}, ValueError, "number of points"),
        ({"kappa_grid": (-15, 15, 10**6)}, ValueError, "number of points"),
        ({"kappa_grid": (15, -15, 61)}, ValueError, "lowest < highest"),
        ({"kappa_grid": (-np.inf, 15, 61)}, ValueError, "finite"),
        ({"kappa_grid": (-1, 1, 61)}, ValueError, "at least log s"),
        ({"kappa_grid": (-100, 100, 61)}, ValueError, "overflow"),
        ({"kappa_grid": (-15, 15, 61.0)}, TypeError, "must be an int"),
        ({"kappa_grid": 61}, TypeError, "kappa_grid must be"),
        ({"kappa_scale": 0.0}, ValueError, "kappa_scale"),
        ({"kappa_scale": np.nan}, ValueError, "kappa_scale"),
        ({"fit": "mcmc"}, ValueError, "fit"),
        ({"given": ["nope"]}, ValueError, "given"),
        ({"given": "a"}, ValueError, "given"),
        ({"given": 3}, TypeError, "given"),
    ],
)
def test_bad_options_are_refused(options, error, match):
    counts = _one_feature_counts()
    with pytest.raises(error, match=match):
        bfs.feature_importance(counts, method="hierarchical", **options)


@pytest.mark.parametrize("option", [{"kappa_scale": 2.0}, {"fit": "quadrature"}, {"given": []}])
def test_another_method_refuses_the_hierarchical_options(option):
    with pytest.raises(ValueError, match="only method='hierarchical'"):
        bfs.feature_importance(_one_feature_counts(), method="posterior", **option)


def test_counts_without_a_feature_are_refused():
    counts = xr.DataArray(np.array([3.0, 1.0]), dims=["action"])
    with pytest.raises(ValueError, match="at least one feature"):
        bfs.feature_importance(counts, method="hierarchical")


@pytest.mark.skipif(
    numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least two numba threads to compare"
)
def test_draws_do_not_depend_on_threads(readme):
    """The contexts draw in parallel, each from its own stream, summed in fixed blocks: one
    thread and two give the same bytes."""
    counts, _ = readme
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = bfs.feature_importance(counts, method="hierarchical", draws=300, seed=4)
        numba.set_num_threads(2)
        two = bfs.feature_importance(counts, method="hierarchical", draws=300, seed=4)
    finally:
        numba.set_num_threads(before)
    assert one["delta_draws"].values.tobytes() == two["delta_draws"].values.tobytes()
    assert (one["delta_draws"] >= 0).all()
