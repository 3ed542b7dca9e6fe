"""Entropies (Eq. 3–5) and Dirichlet moments against closed forms, quadrature and Monte Carlo."""

from __future__ import annotations

import numba
import numpy as np
import pytest
import xarray as xr
from scipy import integrate, stats
from scipy.special import digamma

import bayes_featsel as bfs
from bayes_featsel.datasets import synthetic_counts

LN2 = np.log(2.0)


def dir_array(alpha) -> xr.DataArray:
    return xr.DataArray(np.asarray(alpha, dtype=float), dims=["action"])


def mc_entropy(alpha: np.ndarray, n: int, seed: int) -> np.ndarray:
    """H(p) in nats for n draws p ~ Dir(alpha) (numpy's Dirichlet)."""
    p = np.random.default_rng(seed).dirichlet(alpha, size=n)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -np.where(p > 0, p * np.log(p), 0.0).sum(axis=1)


@pytest.mark.parametrize("alpha", [[1.0, 2.0, 3.0], [0.3, 0.3, 5.0, 0.7], [12.0, 40.0], [0.5] * 6])
def test_entropy_moments_match_monte_carlo(alpha):
    n = 200_000
    h = mc_entropy(np.array(alpha), n, seed=11)
    m = bfs.entropy_moments(dir_array(alpha), base=np.e)
    # 5 Monte Carlo standard errors: mean's is sd/√n, variance's ≈ sd²·√(2/n) (near-normal)
    se_mean = h.std() / np.sqrt(n)
    assert float(m["mean"]) == pytest.approx(h.mean(), abs=5 * se_mean)
    se_var = np.sqrt((((h - h.mean()) ** 2 - h.var()) ** 2).mean() / n)
    assert float(m["var"]) == pytest.approx(h.var(), abs=5 * se_var)


@pytest.mark.parametrize("a, b", [(1.0, 1.0), (0.5, 3.0), (7.0, 2.5), (30.0, 0.2)])
def test_entropy_moments_match_quadrature_for_two_actions(a, b):
    def h(p):
        return -(p * np.log(p) + (1 - p) * np.log1p(-p)) if 0 < p < 1 else 0.0

    pdf = stats.beta(a, b).pdf
    kw = {"limit": 200, "epsabs": 1e-13, "epsrel": 1e-12}
    mean = integrate.quad(lambda p: h(p) * pdf(p), 0, 1, **kw)[0]
    second = integrate.quad(lambda p: h(p) ** 2 * pdf(p), 0, 1, **kw)[0]
    m = bfs.entropy_moments(dir_array([a, b]), base=np.e)
    assert float(m["mean"]) == pytest.approx(mean, rel=1e-9)
    assert float(m["var"]) == pytest.approx(second - mean**2, rel=1e-7)


def test_zero_entries_drop_out_and_single_entry_is_certain():
    m1 = bfs.entropy_moments(dir_array([2.0, 0.0, 3.5, 0.0]))
    m2 = bfs.entropy_moments(dir_array([2.0, 3.5]))
    assert float(m1["mean"]) == pytest.approx(float(m2["mean"]), rel=1e-14)
    assert float(m1["var"]) == pytest.approx(float(m2["var"]), rel=1e-12)
    one = bfs.entropy_moments(dir_array([0.0, 9.0, 0.0]))
    assert float(one["mean"]) == 0.0 and float(one["var"]) == 0.0
    none = bfs.entropy_moments(dir_array([0.0, 0.0]))
    assert float(none["mean"]) == 0.0 and float(none["var"]) == 0.0


def test_entropy_moments_keeps_other_dims_and_base():
    counts = synthetic_counts(300, {"x": 3, "y": 2}, seed=1)
    m = bfs.entropy_moments(counts)
    assert m["mean"].dims == ("x", "y") and m["var"].dims == ("x", "y")
    nats = bfs.entropy_moments(counts, base=np.e)
    np.testing.assert_allclose(m["mean"] * LN2, nats["mean"], rtol=1e-13)
    np.testing.assert_allclose(m["var"] * LN2**2, nats["var"], rtol=1e-13)
    renamed = bfs.entropy_moments(counts.rename(action="act"), dim="act")
    xr.testing.assert_allclose(renamed, m)
    with pytest.raises(ValueError, match="dim: 'nope' is not a dim"):
        bfs.entropy_moments(counts, dim="nope")
    with pytest.raises(ValueError, match="base must be a positive number"):
        bfs.entropy_moments(counts, base=1)




def eq5_loop(alpha: np.ndarray) -> float:
    """Eq. 3–5 transcribed literally: H_φ = Σ_a Σ_i P(φ^i) H[θ_{φ^i}(a)], θ = α/Σα, bits."""
    flat = alpha.reshape(-1, alpha.shape[-1])
    total = flat.sum()
    h = 0.0
    for a in range(flat.shape[1]):
        hbar = 0.0  # Eq. 3
        for i in range(flat.shape[0]):
            mass = flat[i].sum()
            if mass == 0:
                continue
            p_phi = mass / total
            theta = flat[i, a] / mass
            if theta > 0:
                hbar += p_phi * (-theta * np.log2(theta))
        h += hbar  # Eq. 4
    return h


def cmi_loop(alpha: np.ndarray, axis: int) -> float:
    """Plug-in I(A; F | Φ−f) in bits, from the empirical joint, by a plain loop."""
    p = alpha / alpha.sum()
    moved = np.moveaxis(p, axis, -2)  # (..., K_f, A)
    rest = moved.reshape(-1, moved.shape[-2], moved.shape[-1])
    total = 0.0
    for c in range(rest.shape[0]):
        p_c = rest[c].sum()
        for f in range(rest.shape[1]):
            p_cf = rest[c, f].sum()
            for a in range(rest.shape[2]):
                p_cfa = rest[c, f, a]
                p_ca = rest[c, :, a].sum()
                if p_cfa > 0:
                    total += p_cfa * np.log2(p_cfa * p_c / (p_cf * p_ca))
    return total


def test_plugin_matches_eq5_loop_and_delta_is_cmi():
    counts = synthetic_counts(400, {"x": 3, "y": 2, "z": 4}, ["x", "z"], seed=2, noise=0.3)
    h = bfs.conditional_entropy(counts)
    assert float(h) == pytest.approx(eq5_loop(counts.values), rel=1e-13)
    assert h.attrs["units"] == "bits"
    imp = bfs.feature_importance(counts)
    assert imp.attrs["H_full"] == pytest.approx(float(h), rel=1e-14)
    for j, f in enumerate(["x", "y", "z"]):
        assert float(imp.delta.sel(feature=f)) == pytest.approx(
            cmi_loop(counts.values, j), rel=1e-10, abs=1e-14
        )
        h_minus = eq5_loop(bfs.marginalise(counts, f).values)
        assert float(imp.delta.sel(feature=f)) == pytest.approx(h_minus - float(h), abs=1e-13)


def test_one_valued_feature_has_zero_delta():
    counts = synthetic_counts(300, {"x": 3, "one": 1, "y": 2}, ["x"], seed=4)
    for method in ("plugin", "posterior"):
        imp = bfs.feature_importance(counts, method=method)
        assert float(imp.delta.sel(feature="one")) == pytest.approx(0.0, abs=1e-14)
    ev = bfs.feature_importance(counts, method="evidence")
    assert float(ev.delta.sel(feature="one")) == pytest.approx(0.0, abs=1e-9)


def test_context_model_is_weighted_dirichlet_moments():
    counts = synthetic_counts(200, {"x": 3, "y": 3}, seed=5)
    post = bfs.posterior_entropy(counts, prior=0.3)
    rows = counts.values.reshape(-1, counts.sizes["action"])
    rows = rows[rows.sum(axis=1) > 0]
    w = rows.sum(axis=1) / rows.sum()
    m = bfs.entropy_moments(xr.DataArray(rows + 0.3, dims=["ctx", "action"]))
    assert float(post["mean"]) == pytest.approx(float((w * m["mean"]).sum()), rel=1e-13)
    assert float(post["var"]) == pytest.approx(float((w**2 * m["var"]).sum()), rel=1e-12)
    assert float(bfs.conditional_entropy(counts, method="posterior", prior=0.3)) == pytest.approx(
        float(post["mean"]), rel=1e-14
    )


def test_joint_model_identity_and_coarse_table():
    counts = synthetic_counts(150, {"x": 3, "y": 2}, seed=6, n_actions=3)
    a0 = 0.4
    beta = counts.values + a0
    # E[H(A|Φ)] = E[H(A,Φ)] − E[H(Φ)]: joint Dir over every cell, marginal by aggregation
    e_joint = float(bfs.entropy_moments(dir_array(beta.ravel()))["mean"])
    e_phi = float(bfs.entropy_moments(dir_array(beta.sum(axis=-1).ravel()))["mean"])
    h = bfs.conditional_entropy(counts, method="posterior", model="joint", prior=a0)
    assert float(h) == pytest.approx(e_joint - e_phi, rel=1e-12)
    # the coarse table of Δ_x carries K_x·α⁰ = 3·α⁰ per cell
    coarse = counts.values.sum(axis=0) + 3 * a0
    e_joint_c = float(bfs.entropy_moments(dir_array(coarse.ravel()))["mean"])
    e_phi_c = float(bfs.entropy_moments(dir_array(coarse.sum(axis=-1).ravel()))["mean"])
    imp = bfs.feature_importance(counts, method="posterior", model="joint", prior=a0)
    assert float(imp.delta.sel(feature="x")) == pytest.approx(
        (e_joint_c - e_phi_c) - (e_joint - e_phi), rel=1e-10
    )
    assert "delta_sd" not in imp  # joint model: sd only from draws


@pytest.mark.parametrize("model", ["context", "joint"])
def test_closed_forms_match_posterior_draws(model):
    counts = synthetic_counts(120, {"x": 3, "y": 2, "z": 2}, ["x"], seed=8, n_actions=3)
    n = 4000
    post = bfs.posterior_entropy(counts, model=model, draws=n, seed=1)
    d = post["draws"].values.ravel()
    assert post["draws"].dims == ("chain", "draw")
    assert float(post["mean"]) == pytest.approx(d.mean(), abs=5 * d.std() / np.sqrt(n))
    assert float(post["var"]) == pytest.approx(d.var(), rel=5 * np.sqrt(2 / n))
    imp = bfs.feature_importance(counts, method="posterior", model=model, draws=n, seed=2)
    dd = imp["delta_draws"].values[0]
    se = dd.std(axis=0) / np.sqrt(n)
    np.testing.assert_array_less(np.abs(imp["delta"].values - dd.mean(axis=0)), 5 * se)
    assert (dd >= -1e-12).all()  # one draw of θ for both tables: every Δ_f draw is a CMI
    if model == "context":
        # the closed-form sd against the draws' (relative se of an sd ≈ 1/sqrt(2n) = 1.1 %)
        np.testing.assert_allclose(imp["delta_sd"], dd.std(axis=0), rtol=4 / np.sqrt(2 * n))
    else:
        # the joint model's sd comes from its draws: check the draws against an independent
        # numpy Monte Carlo of p(φ, a) ~ Dir(n + α⁰) over every cell
        rng = np.random.default_rng(11)
        beta = counts.values + 0.5
        ref = np.empty((n, 3))
        for d in range(n):
            g = rng.gamma(beta)
            ref[d] = [eq5_loop(g.sum(axis=j)) - eq5_loop(g) for j in range(3)]
        np.testing.assert_allclose(imp["delta_sd"], ref.std(axis=0), rtol=4 / np.sqrt(n))
        np.testing.assert_array_less(
            np.abs(imp["delta"].values - ref.mean(axis=0)), 5 * ref.std(axis=0) / np.sqrt(n)
        )


def test_tiny_prior_draws_do_not_underflow():
    counts = synthetic_counts(60, {"x": 4, "y": 3}, seed=9, n_actions=5)
    for model in ("context", "joint"):
        post = bfs.posterior_entropy(counts, model=model, prior=1e-3, draws=3000, seed=3)
        d = post["draws"].values.ravel()
        assert np.isfinite(d).all()
        assert float(post["mean"]) == pytest.approx(d.mean(), abs=5 * d.std() / np.sqrt(3000))




@pytest.mark.skipif(
    numba.config.NUMBA_NUM_THREADS < 2, reason="needs at least two numba threads to compare"
)
def test_draws_do_not_depend_on_thread_count():
    counts = synthetic_counts(200, {"x": 3, "y": 3}, seed=10)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = bfs.feature_importance(counts, method="posterior", draws=64, seed=4)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = bfs.feature_importance(counts, method="posterior", draws=64, seed=4)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one["delta_draws"], many["delta_draws"])
    again = bfs.feature_importance(counts, method="posterior", draws=64, seed=4)
    np.testing.assert_array_equal(again["delta_draws"], many["delta_draws"])


def test_digamma_form_of_mean():
    # E[H] = ψ(A+1) − Σ (α_k/A) ψ(α_k+1), written out once more for a random vector
    a = np.random.default_rng(0).gamma(2.0, size=7)
    expected = digamma(a.sum() + 1) - (a / a.sum() * digamma(a + 1)).sum()
    assert float(bfs.entropy_moments(dir_array(a), base=np.e)["mean"]) == pytest.approx(
        expected, rel=1e-14
    )


def test_entropy_bad_input():
    counts = synthetic_counts(50, {"x": 2}, seed=0)
    with pytest.raises(ValueError, match="plug-in method uses no prior"):
        bfs.conditional_entropy(counts, prior=0.5)
    with pytest.raises(ValueError, match="method must be one of"):
        bfs.conditional_entropy(counts, method="bayes")
    with pytest.raises(ValueError, match="model must be one of"):
        bfs.posterior_entropy(counts, model="tree")
    with pytest.raises(ValueError, match="plug-in entropy has no posterior model"):
        bfs.conditional_entropy(counts, model="joint")
    with pytest.raises(ValueError, match="prior must be >= 0"):
        bfs.posterior_entropy(counts, prior=-1)
    with pytest.raises(ValueError, match="draws must be >= 0"):
        bfs.posterior_entropy(counts, draws=-3)
    with pytest.raises(TypeError, match="draws must be an int"):
        bfs.posterior_entropy(counts, draws=2.5)
    with pytest.raises(ValueError, match="draws must be 0 or >= 2"):
        bfs.feature_importance(counts, method="posterior", model="joint", draws=1)
    with pytest.raises(TypeError, match="seed must be an int"):
        bfs.posterior_entropy(counts, draws=4, seed="abc")
    with pytest.raises(ValueError, match="alpha has an 'action' dim"):
        bfs.entropy_moments(counts, dim="x")
    with pytest.raises(ValueError, match="total mass is zero"):
        bfs.conditional_entropy(counts * 0)
    with pytest.raises(ValueError, match="total mass is zero and prior is 0"):
        bfs.posterior_entropy(counts * 0, model="joint", prior=0.0)
    # the joint model is defined by its prior alone
    assert np.isfinite(float(bfs.posterior_entropy(counts * 0, model="joint")["mean"]))


def test_a_new_entropy_method_is_one_registered_function(monkeypatch):
    from bayes_featsel import entropy

    counts = synthetic_counts(400, {"x": 3, "y": 2}, ["x"], seed=3)
    plain = float(bfs.conditional_entropy(counts, base=np.e))

    def miller_madow(table, a0, variance):  # the plug-in plus (nonzero cells − contexts)/2N
        rows = table.rows
        return plain + ((rows > 0).sum() - len(rows)) / (2 * rows.sum()), 0.0

    entry = entropy.EntropyMethod(miller_madow)
    monkeypatch.setitem(entropy.METHODS, ("miller", "context"), entry)
    got = float(bfs.conditional_entropy(counts, method="miller", base=np.e))
    nz = counts.values.reshape(-1, counts.sizes["action"])
    nz = nz[nz.sum(1) > 0]
    assert got == pytest.approx(plain + ((nz > 0).sum() - len(nz)) / (2 * nz.sum()), rel=1e-12)
    with pytest.raises(ValueError, match="method must be one of"):
        bfs.conditional_entropy(counts, method="grassberger")
    with pytest.raises(ValueError, match=r"no posterior model 'joint'; use model='context'"):
        bfs.conditional_entropy(counts, method="miller", model="joint")
