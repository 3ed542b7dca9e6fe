"""``fit="nuts"`` of the hierarchical Δ_f against the quadrature, on a tiny case (issue 19).

The long cross-check (the README example and STRUCTURAL cases, means within 3 MCSE and sds
within 5 %) is ``benchmarks/bench_hierarchical_checks.py --part nuts``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel._kernels import hierarchical as kernels
from bayes_featsel.counts._table import as_table
from bayes_featsel.selection import hierarchical as hier
from bayes_featsel.selection import hierarchical_nuts as hn

pytestmark = pytest.mark.filterwarnings(
    # pytensor, on import, when it finds no BLAS to link (the sampler runs without it)
    "ignore:PyTensor could not link to a BLAS:UserWarning"
)

A0 = np.full(3, 0.5)


def _tiny() -> xr.DataArray:
    """4 coarse contexts × 3 values of ``f``, |A| = 3: ``f`` matters in two contexts."""
    rng = np.random.default_rng(0)
    n = np.zeros((4, 3, 3))
    for c in range(4):
        for v in range(3):
            p = np.full(3, 0.1)
            p[v if c < 2 else 0] = 0.8
            n[c, v] = rng.multinomial(rng.integers(2, 7), p / p.sum())
    return xr.DataArray(n, dims=("c", "f", "action"))


def _stat(fn, draws: np.ndarray, **kwargs) -> float:  # noqa: ANN001
    ds = xr.Dataset({"x": (("chain", "draw"), draws)})
    return float(fn(ds, **kwargs)["x"])


def test_the_likelihood_is_pymcs_dirichlet_multinomial():
    """The reduced Potential equals ``pm.DirichletMultinomial``'s log p up to a constant."""
    import pymc as pm

    tab = as_table(_tiny()).table
    rows, starts = hier.children(tab, 1)
    model = hn._model(rows, starts, A0, scale=3.0)
    group = np.repeat(np.arange(len(starts) - 1), np.diff(starts))
    with pm.Model() as reference:
        log_kappa = pm.Logistic("log_kappa", mu=np.log(3.0), s=1.0)
        theta = pm.Dirichlet("theta", a=np.diff(starts)[:, None] * A0, shape=(4, 3))
        a = A0 + pm.math.exp(log_kappa) * theta[group]
        counts = rows.astype(np.int64)
        pm.DirichletMultinomial("n", n=counts.sum(axis=1), a=a, observed=counts)
    # the Python linker: no C compilation for two one-off graphs
    ours = model.compile_logp(mode="FAST_COMPILE")
    theirs = reference.compile_logp(mode="FAST_COMPILE")
    rng = np.random.default_rng(1)
    gaps = []
    for _ in range(4):
        point = {
            "log_kappa": rng.normal(1.0, 3.0),
            "theta_simplex__": rng.normal(size=(4, 2)),
        }
        gaps.append(ours(point) - theirs(point))
    assert np.ptp(gaps) < 1e-9


def test_the_draws_of_delta_are_the_kernels():
    """At fixed (κ, θ_c), Δ_f's draws have the mean of the kernel's ``_mutual``."""
    tab = as_table(_tiny()).table
    rows, starts = hier.children(tab, 1)
    n_total = float(tab.rows.sum())
    rng = np.random.default_rng(2)
    theta = rng.dirichlet(np.ones(3), size=4)
    log_kappa = np.log(2.5)
    n_draws = 20_000
    ours = hn.delta_from_draws(
        rows, starts, A0, np.full(n_draws, log_kappa),
        np.broadcast_to(np.log(theta), (n_draws, 4, 3)), n_total, rng,
    )  # fmt: skip
    assert ours.min() >= 0.0
    beta, lth, mix = np.empty(3), np.empty(3), np.empty(3)
    n_c = np.add.reduceat(rows.sum(axis=1), starts[:-1])
    theirs = np.zeros(n_draws)
    for g in range(4):
        lo, hi = starts[g], starts[g + 1]
        logth = np.log(theta[g])
        theirs += n_c[g] * np.array(
            [
                kernels._mutual(rows, lo, hi, A0, 2.5, logth, beta, lth, mix)
                for _ in range(n_draws)
            ]
        )  # fmt: skip
    theirs /= n_total
    se = np.hypot(ours.std(), theirs.std()) / np.sqrt(n_draws)
    assert abs(ours.mean() - theirs.mean()) < 4 * se
    assert ours.std() == pytest.approx(theirs.std(), rel=0.05)


def test_nuts_agrees_with_the_quadrature(monkeypatch):
    """log κ_f: means within 3 MCSE, sds within 10 % (1200 draws: the sd's own MCSE is
    about 4 %); Δ_f's mean within 4 standard errors, sd within 15 %; the result's shape."""
    import arviz as az

    seen = {}
    nuts_estimate = hn.nuts_estimate

    def spy(t):  # noqa: ANN001, ANN202
        seen["t"] = t
        return nuts_estimate(t)

    monkeypatch.setattr(hn, "nuts_estimate", spy)
    monkeypatch.setattr(hn, "TUNE", 500)  # the tiny posterior adapts in far fewer
    counts = _tiny()
    quad = bfs.feature_importance(counts, method="hierarchical", base=np.e)
    nuts = bfs.feature_importance(
        counts, method="hierarchical", fit="nuts", draws=1201, seed=3, base=np.e
    )
    assert nuts.attrs["fit"] == "nuts"
    assert nuts["delta_draws"].shape == (1, 1201, 2)
    assert (nuts["delta_draws"] >= 0).all()
    np.testing.assert_allclose(nuts["delta"], nuts["delta_draws"].mean(("chain", "draw")))
    assert set(nuts) >= {"log_kappa", "log_kappa_sd", "log_kappa_hdi", "delta_hdi"}
    idatas = seen["t"].cache["nuts_idata"]
    for j, idata in enumerate(idatas):
        lk = idata.posterior["log_kappa"].values
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mcse = _stat(az.mcse, lk, method="mean")
        assert abs(lk.mean() - quad["log_kappa"][j]) < 3 * mcse
        assert lk.std() == pytest.approx(float(quad["log_kappa_sd"][j]), rel=0.10)
        d = nuts["delta_draws"].values[0, :, j]
        se = float(quad["delta_sd"][j]) / np.sqrt(len(d) / 4)  # ESS ≥ draws/4
        assert abs(d.mean() - float(quad["delta"][j])) < 4 * se
        assert d.std() == pytest.approx(float(quad["delta_sd"][j]), rel=0.15)


def test_a_feature_that_never_varies_within_a_context_is_zero():
    """Without multi-child coarse contexts, Δ_f = 0 and log κ_f follows its hyperprior."""
    n = np.zeros((3, 2, 2))
    n[0, 0] = [3, 1]  # one observed context: no coarse context has two children
    counts = xr.DataArray(n, dims=("c", "f", "action"))
    est = bfs.feature_importance(
        counts, method="hierarchical", fit="nuts", draws=4000, seed=4, base=np.e
    )
    np.testing.assert_array_equal(est["delta"], 0.0)
    np.testing.assert_array_equal(est["delta_draws"], 0.0)
    # log κ − log s is standard logistic: mean 0, sd π/√3
    np.testing.assert_allclose(est["log_kappa"], np.log(2), atol=0.1)
    np.testing.assert_allclose(est["log_kappa_sd"], np.pi / 3**0.5, rtol=0.05)


def test_fractional_counts_are_refused():
    with pytest.raises(ValueError, match="integer counts.*fit='quadrature'"):
        bfs.feature_importance(_tiny() * 0.5, method="hierarchical", fit="nuts")


def test_a_failing_sampler_warns(monkeypatch):
    monkeypatch.setattr(hn, "TUNE", 3)
    with pytest.warns(RuntimeWarning, match="diagnostics fail.*fit='quadrature'"):
        bfs.feature_importance(_tiny(), method="hierarchical", fit="nuts", draws=40, seed=5)
