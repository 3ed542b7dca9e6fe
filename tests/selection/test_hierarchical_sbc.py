r"""A short simulation-based calibration of the hierarchical Δ_f (issue 19's goal 4).

Talts et al. (2018): data sets drawn from model (c)'s own prior, then fitted; a calibrated
posterior puts the true value at a uniform rank among its draws, and
z = (Δ_true − E[Δ_f | n]) / sd[Δ_f | n] has E[z²] = 1 exactly (the average over data of
Var[Δ_f | n] / Var[Δ_f | n]), whatever the posterior's shape.  Here 50 data sets of one
thin design (12 coarse contexts × 3 values of f, |A| = 3, 1–3 counts per fine context,
where κ_f is poorly determined) are fitted by the functions ``method="hierarchical"`` runs
(:func:`~bayes_featsel.selection.hierarchical.fit_kappa`, ``hierarchical_moments``,
``hierarchical_draws``) for f only.  The check: mean z² in [0.5, 1.8], the ±1.88 sd interval
(94 % if normal) covering ≥ 84 %, mean z within ±0.45 (3/√50: no bias), and the ranks of the
truth among 49 draws uniform in 5 bins (χ² p > 0.01).

Measured at the commit of this file, the model passes (mean z² 0.81, coverage 98 %, mean z
−0.07, ranks 9 12 13 9 7) and two miscalibrated mutants fail, on the same data:

- dropping κ's term of the total variance (``hierarchical_moments(..., within_only=True)``):
  mean z² 7.1, coverage 52 % (too confident where κ_f is uncertain);
- fixing κ_f at the hyperprior's median s (all grid weight there): mean z² 11.8,
  coverage 36 %, ranks 20 5 1 2 22 (χ² p 2e-8: U-shaped, too narrow).

The long run (≥ 500 data sets, three designs, ``feature_importance`` itself, HDI coverage of
Δ_f and log κ_f) is ``benchmarks/bench_hierarchical_checks.py --part sbc``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import xarray as xr
from scipy import stats

from bayes_featsel.counts._table import as_table
from bayes_featsel.selection import hierarchical as hier

N_SIMS = 50
N_DRAWS = 49
CONTEXTS, VALUES, N_ACTIONS = 12, 3, 3
A0 = np.full(N_ACTIONS, 0.5)
SCALE = float(N_ACTIONS)


def _mutual(theta: np.ndarray, sizes: np.ndarray) -> float:
    """Δ_f = Σ_c (n_c/N) I_c(θ) with the data's weights p_v = n_cv·/n_c."""

    def h(p: np.ndarray) -> np.ndarray:
        return -np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0).sum(-1)

    n_c = sizes.sum(axis=1)
    p = sizes / n_c[:, None]
    info = h((p[..., None] * theta).sum(axis=1)) - (p * h(theta)).sum(axis=1)
    return float(np.maximum(info, 0.0) @ n_c / n_c.sum())


def _simulate(sizes: np.ndarray, rng: np.random.Generator) -> tuple[xr.DataArray, float]:
    """Counts (c, f, action) from model (c)'s prior, and their true Δ_f."""
    u = rng.random()
    kappa = SCALE * u / (1.0 - u)  # κ/(κ + s) ~ U(0, 1)
    theta_c = rng.dirichlet(VALUES * A0, size=CONTEXTS)
    alpha = A0 + kappa * theta_c[:, None, :] * np.ones((1, VALUES, 1))
    g = rng.standard_gamma(alpha)
    theta = g / g.sum(-1, keepdims=True)
    counts = xr.DataArray(rng.multinomial(sizes, theta).astype(float), dims=("c", "f", "action"))
    return counts, _mutual(theta, sizes)


@pytest.fixture(scope="module")
def sbc() -> dict[str, dict[str, np.ndarray]]:
    """z-scores and ranks of the true Δ_f under the model and under two mutants."""
    sizes = np.random.default_rng(11).integers(1, 4, size=(CONTEXTS, VALUES))
    out: dict[str, dict[str, list]] = {
        k: {"z": [], "rank": []} for k in ("model", "within_only", "fixed_kappa")
    }
    for i in range(N_SIMS):
        rng = np.random.default_rng([i, 19])
        counts, truth = _simulate(sizes, rng)
        table = as_table(counts).table
        n_total = float(table.rows.sum())
        post = hier.fit_kappa(table, 1, A0, scale=SCALE)  # feature f
        at_s = np.zeros_like(post.weight)
        at_s[np.argmin(np.abs(post.log_kappa - np.log(SCALE)))] = 1.0
        fixed = dataclasses.replace(post, weight=at_s)
        fits = {
            "model": (post, hier.hierarchical_moments(post, A0, n_total)),
            "within_only": (
                post, hier.hierarchical_moments(post, A0, n_total, within_only=True)
            ),
            "fixed_kappa": (fixed, hier.hierarchical_moments(fixed, A0, n_total)),
        }  # fmt: skip
        for name, (p, (mean, var, _)) in fits.items():
            out[name]["z"].append((truth - mean) / np.sqrt(var))
            if name != "within_only":  # the mutant changes the variance only, not the draws
                draws = hier.hierarchical_draws(p, A0, n_total, N_DRAWS, rng)
                out[name]["rank"].append(int((draws < truth).sum()))
    return {k: {s: np.array(v) for s, v in d.items()} for k, d in out.items()}


def _failures(z: np.ndarray, ranks: np.ndarray | None) -> list[str]:
    """The checks of the module docstring that ``z`` (and the ranks) fail."""
    bad = []
    if not 0.5 <= np.mean(z**2) <= 1.8:
        bad.append(f"mean z² {np.mean(z**2):.2f}")
    if np.mean(np.abs(z) <= 1.8808) < 0.84:
        bad.append(f"coverage {np.mean(np.abs(z) <= 1.8808):.2f}")
    if abs(np.mean(z)) > 3 / np.sqrt(len(z)):
        bad.append(f"mean z {np.mean(z):.2f}")
    if ranks is not None:
        hist, _ = np.histogram(ranks, bins=np.linspace(0, N_DRAWS + 1, 6))
        p = stats.chisquare(hist).pvalue
        if p <= 0.01:
            bad.append(f"rank χ² p {p:.3g} (histogram {hist.tolist()})")
    return bad


def test_the_posterior_of_delta_is_calibrated(sbc):
    assert _failures(sbc["model"]["z"], sbc["model"]["rank"]) == []


def test_dropping_kappas_variance_fails(sbc):
    bad = _failures(sbc["within_only"]["z"], None)
    assert any(b.startswith("mean z²") for b in bad), bad
    assert any(b.startswith("coverage") for b in bad), bad


def test_fixing_kappa_fails(sbc):
    bad = _failures(sbc["fixed_kappa"]["z"], sbc["fixed_kappa"]["rank"])
    assert any(b.startswith("mean z²") for b in bad), bad
    assert any(b.startswith("coverage") for b in bad), bad
