"""Feature importance and selection (Algorithm 2), the evidence, HDIs and arviz interop."""

from __future__ import annotations

import arviz as az
import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel.datasets import synthetic_counts, synthetic_policy


def polya_log_evidence(contexts: np.ndarray, actions: np.ndarray, a0: np.ndarray) -> float:
    """Sequential Pólya urn: Π over observations of (n_ca so far + α⁰_a)/(n_c so far + Σα⁰)."""
    seen: dict = {}
    total = 0.0
    for c, a in zip(contexts, actions, strict=True):
        row = seen.setdefault(c, np.zeros(len(a0)))
        total += np.log((row[a] + a0[a]) / (row.sum() + a0.sum()))
        row[a] += 1
    return total


def test_evidence_matches_polya_urn(card):
    obs, opt = synthetic_policy(300, card, ["x", "z"], n_actions=3, ties=0.2, seed=1)
    counts = bfs.count_actions(obs, opt)
    a0 = np.array([0.5, 0.25, 1.0])
    imp = bfs.feature_importance(counts, method="evidence", prior=a0)
    rows, acts = np.nonzero(opt.values)
    order = np.random.default_rng(0).permutation(len(rows))  # the urn's order does not matter
    rows, acts = rows[order], acts[order]
    codes = obs.values[rows]
    fine = polya_log_evidence([tuple(c) for c in codes], acts, a0)
    assert imp.attrs["H_full"] == pytest.approx(fine, rel=1e-12)
    for j, f in enumerate(card):
        k = card[f]
        coarse_ctx = [tuple(np.delete(c, j)) for c in codes]
        coarse = polya_log_evidence(coarse_ctx, acts, k * a0)
        assert float(imp.delta.sel(feature=f)) == pytest.approx(fine - coarse, rel=1e-9, abs=1e-9)
    assert imp.attrs["units"].startswith("nats")
    assert "delta_sd" not in imp


def test_hdi_is_the_shortest_interval_of_the_draws(card):
    counts = synthetic_counts(300, card, ["x", "z"], seed=4)
    imp = bfs.feature_importance(counts, method="posterior", draws=401, seed=3, hdi_prob=0.9)
    for f in card:
        x = np.sort(imp["delta_draws"].sel(feature=f).values.ravel())
        lo, hi = imp["delta_hdi"].sel(feature=f).values
        k = int(np.floor(0.9 * x.size))  # a window of k + 1 draws holds >= 90 % of them
        widths = [x[i + k] - x[i] for i in range(x.size - k)]
        best = int(np.argmin(widths))
        assert (lo, hi) == (x[best], x[best + k])
        assert np.mean((x >= lo) & (x <= hi)) >= 0.9


def test_importance_dataset_layout_and_arviz(card):
    counts = synthetic_counts(500, card, ["x", "z"], seed=2)
    imp = bfs.feature_importance(counts, method="posterior", draws=300, seed=0, hdi_prob=0.9)
    assert imp["feature"].values.tolist() == list(card)
    assert imp["delta_draws"].dims == ("chain", "draw", "feature")
    assert imp["delta_hdi"].dims == ("feature", "hdi")
    assert imp["hdi"].values.tolist() == ["lower", "higher"]
    assert imp["delta_hdi"].attrs["hdi_prob"] == 0.9
    assert {"H_full", "method", "model", "prior", "units"} <= set(imp.attrs)
    lo, hi = imp["delta_hdi"].sel(hdi="lower"), imp["delta_hdi"].sel(hdi="higher")
    assert (lo <= hi).all()
    idata = bfs.to_inference_data(imp)
    summary = az.summary(idata, hdi_prob=0.9, kind="stats")
    assert summary.shape[0] == len(card)
    np.testing.assert_allclose(
        summary["mean"], imp["delta_draws"].mean(("chain", "draw")), atol=1e-3
    )
    np.testing.assert_allclose(summary["hdi_5%"], imp["delta_hdi"].sel(hdi="lower"), atol=1e-3)
    axes = az.plot_forest(idata, var_names=["delta"], combined=True)
    assert len(axes) == 1
    plt.close("all")
    with pytest.raises(ValueError, match="no 'delta_draws'"):
        bfs.to_inference_data(bfs.feature_importance(counts))
    with pytest.raises(TypeError, match="Dataset of feature_importance"):
        bfs.to_inference_data(counts)


def test_relevant_features_rank_highest_and_get_selected(card):
    counts = synthetic_counts(3000, card, ["x", "z"], seed=4, noise=0.05)
    for method in ("plugin", "posterior", "evidence"):
        imp = bfs.feature_importance(counts, method=method)
        top = imp.delta.sortby(imp.delta, ascending=False).feature.values[:2]
        assert set(top) == {"x", "z"}, method
    assert bfs.select_features(counts) == ["x", "z"]
    assert bfs.select_features(counts, rule="evidence") == ["x", "z"]
    assert bfs.select_features(counts, rule="mean", method="posterior") == ["x", "z"]
    assert bfs.select_features(counts, rule=0.0) == list(card)  # Δ_f ≥ 0 always for the plug-in
    assert bfs.select_features(counts, rule=1e6) == []
    omega = float(bfs.feature_importance(counts).delta.mean())
    assert bfs.select_features(counts, rule=omega) == bfs.select_features(counts)


def test_posterior_delta_penalises_thin_splits():
    # an irrelevant 30-valued feature: the plug-in Δ_f is biased upward (DESIGN §3), the
    # per-context posterior Δ_f turns negative, and the evidence rejects it
    obs, opt = synthetic_policy(400, {"x": 3, "noise": 30}, ["x"], n_actions=4, seed=5)
    counts = bfs.count_actions(obs, opt)
    plug = bfs.feature_importance(counts).delta.sel(feature="noise")
    post = bfs.feature_importance(counts, method="posterior").delta.sel(feature="noise")
    ev = bfs.feature_importance(counts, method="evidence").delta.sel(feature="noise")
    assert float(plug) > 0.1
    assert float(post) < 0
    assert float(ev) < 0


def test_selection_bad_input(card):
    counts = synthetic_counts(100, card, seed=0)
    with pytest.raises(ValueError, match="needs method='evidence'"):
        bfs.select_features(counts, rule="evidence", method="plugin")
    with pytest.raises(ValueError, match="rule must be one of"):
        bfs.select_features(counts, rule="median")
    with pytest.raises(TypeError, match="rule must be"):
        bfs.select_features(counts, rule=None)
    with pytest.raises(ValueError, match="threshold ω must be finite"):
        bfs.select_features(counts, rule=float("nan"))
    with pytest.raises(ValueError, match="prior must be > 0"):
        bfs.feature_importance(counts, method="evidence", prior=0.0)
    with pytest.raises(ValueError, match="prior must be > 0"):
        bfs.feature_importance(counts, method="evidence", prior=[0.5, 0.5, 0.0, 1.0])
    with pytest.raises(ValueError, match="plug-in method uses no prior"):
        bfs.feature_importance(counts, method="plugin", prior=0.5)
    with pytest.raises(ValueError, match="prior must be >= 0"):
        bfs.feature_importance(counts, method="posterior", prior=-0.1)
    with pytest.raises(ValueError, match="only method='posterior' has posterior draws"):
        bfs.feature_importance(counts, draws=10)
    with pytest.raises(ValueError, match="has no posterior model"):
        bfs.feature_importance(counts, method="evidence", model="joint")
    with pytest.raises(ValueError, match="hdi_prob must be in"):
        bfs.feature_importance(counts, method="posterior", draws=10, hdi_prob=1.5)
    with pytest.raises(ValueError, match="method must be one of"):
        bfs.feature_importance(counts, method="mi")
    imp = bfs.feature_importance(counts)
    with pytest.raises(ValueError, match="rule must be one of"):
        bfs.select_from_importance(imp, "median")
    with pytest.raises(TypeError, match="rule must be"):
        bfs.select_from_importance(imp, None)
    with pytest.raises(ValueError, match="threshold ω must be finite"):
        bfs.select_from_importance(imp, float("nan"))
    with pytest.raises(ValueError, match="needs method='evidence'"):
        bfs.select_from_importance(imp, "evidence")
    assert bfs.select_from_importance(imp, "mean") == bfs.select_features(counts)
    with pytest.raises(ValueError, match="lacks actions"):
        bfs.feature_importance(
            counts,
            method="posterior",
            prior=xr.DataArray([1.0, 1.0], dims="action", coords={"action": ["a0", "zz"]}),
        )
