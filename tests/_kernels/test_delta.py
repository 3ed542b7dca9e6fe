"""The coherent posterior of Δ_f (model (b)) against an independent Monte Carlo of that model.

The Monte Carlo here is written plainly in numpy, from the dense counts: for each feature f,
each coarse context of Φ−f with mass gets one Dirichlet over its K_f × |A| cells (α⁰ on every
cell, observed value or not), I_c is the mutual information of that draw, and
Δ_f = Σ_c (n_c/N) I_c.  The closed forms must match its mean within 3 Monte Carlo standard
errors and its sd within 2 % (the sd of 60 000 draws is known to about 0.3 %; a 10 % error,
as in a mutant that scales delta_sd by 1.1, fails).
"""

from __future__ import annotations

import numba
import numpy as np
import pytest
import xarray as xr
from scipy.special import xlogy

import bayes_featsel as bfs
from bayes_featsel._kernels.mutual import (
    EXACT_BELOW,
    mutual_information_moments,
    new_cache,
)
from bayes_featsel.counts._table import prepare
from bayes_featsel.datasets import synthetic_counts
from bayes_featsel.domains import factory
from bayes_featsel.selection._delta import delta_draws, delta_moments, partitions

N_MC = 60_000


def context_draws_numpy(beta: np.ndarray, n: int, rng) -> np.ndarray:
    """``n`` draws of I(V; A) for p ~ Dir(beta) over a (K_f, |A|) table, plainly in numpy."""
    p = rng.gamma(beta, size=(n, *beta.shape))
    p /= p.sum(axis=(1, 2), keepdims=True)
    rows, cols = p.sum(axis=2), p.sum(axis=1)
    cells = xlogy(p, p).sum(axis=(1, 2))
    return cells - xlogy(rows, rows).sum(1) - xlogy(cols, cols).sum(1)


def model_b_monte_carlo(counts: xr.DataArray, a0: float, n: int, seed: int):
    """Monte Carlo mean, sd and standard error of the mean of every Δ_f (nats).

    Straight from the dense array: for feature f, every coarse context of Φ−f with mass is
    one Dirichlet over its (K_f, |A|) cells; contexts are independent, so Var[Δ_f] =
    Σ_c w_c² Var[I_c].  Contexts with the same count matrix up to a permutation of rows
    and columns (α⁰ is the same for every action) have the same I_c distribution and share
    one set of ``n`` draws; the standard error of the mean adds up per shared set.
    """
    rng = np.random.default_rng(seed)
    features = [d for d in counts.dims if d != "action"]
    arr = counts.transpose(*features, "action").values.astype(float)
    total = arr.sum()
    mean, sd, se = (np.zeros(len(features)) for _ in range(3))
    for j in range(len(features)):
        moved = np.moveaxis(arr, j, -2)
        groups = moved.reshape(-1, moved.shape[-2], moved.shape[-1])
        mass = groups.sum(axis=(1, 2))
        seen: dict[tuple, list] = {}
        for g, m in zip(groups[mass > 0], mass[mass > 0], strict=True):
            key = g[np.lexsort(g.T[::-1])]
            key = key[:, np.lexsort(key[::-1])]
            entry = seen.setdefault(key.tobytes(), [g, 0.0, 0.0])
            entry[1] += m / total
            entry[2] += (m / total) ** 2
        var = se2 = 0.0
        for g, w, w2 in seen.values():
            draws = context_draws_numpy(g + a0, n, rng)
            mean[j] += w * draws.mean()
            var += w2 * draws.var(ddof=1)
            se2 += w * w * draws.var(ddof=1) / n
        sd[j], se[j] = np.sqrt(var), np.sqrt(se2)
    return mean, sd, se


def closed_form(counts, a0):
    c, f, t = prepare(counts)
    return delta_moments(partitions(t, f), np.full(c.sizes["action"], a0))


def check_against_mc(counts, a0, seed=1):
    mean, var = closed_form(counts, a0)
    mc_mean, mc_sd, se = model_b_monte_carlo(counts, a0, N_MC, seed)
    assert np.all(np.abs(mean - mc_mean) <= 3 * se + 1e-12), (mean, mc_mean, se)
    ratio = np.sqrt(var) / mc_sd
    assert np.all(np.abs(ratio - 1) < 0.02), ratio
    return ratio


def test_issue_example_irrelevant_feature_is_positive_and_narrow():
    # the issue's table: the old independent difference gave y −0.064 ± 0.050 nats
    counts = synthetic_counts(400, {"x": 3, "y": 2, "z": 4, "w": 2}, ["x", "z"], n_actions=4,
                              seed=0)
    check_against_mc(counts, 0.5)
    mean, var = closed_form(counts, 0.5)
    assert np.all(mean > 0)
    assert np.sqrt(var[1]) < 0.02


@pytest.mark.parametrize("a0", [0.5, 0.05])
def test_thin_contexts(a0):
    # a φ4-like table in miniature: most contexts hold one state
    cards = {f"f{i}": 4 for i in range(5)}
    counts = synthetic_counts(150, cards, ["f0", "f1"], n_actions=3, seed=3)
    _, f, t = prepare(counts)
    assert np.median(t.rows.sum(axis=1)) <= 2  # thin, as promised
    check_against_mc(counts, a0)


def test_factory_table():
    # φ2 of one factory task: 39 observed contexts holding 17 064 counts (the exact form
    # at B of a few thousand, where the cancellation in E[I²] − E[I]² is strongest below
    # EXACT_BELOW)
    counts = bfs.policy_counts(factory.sample_task(0), "phi2")
    check_against_mc(counts, 0.5, seed=2)


def test_large_contexts_both_variance_paths():
    # one coarse context per feature value pair, with 3·10⁴ (exact form) and 2·10⁵ counts
    # (the second-order expansion, B > EXACT_BELOW)
    for n in (30_000, 200_000):
        counts = synthetic_counts(n, {"a": 2, "b": 3}, ["a"], n_actions=3, noise=0.3, seed=5)
        c, f, t = prepare(counts)
        parts = partitions(t, f)
        big = max(p.rows.sum() for p in parts) + 3 * 3 * 0.5
        assert (big > EXACT_BELOW) == (n > EXACT_BELOW)
        check_against_mc(counts, 0.5)


def test_draws_are_the_same_model_and_never_negative():
    counts = synthetic_counts(300, {"x": 3, "y": 2, "z": 5}, ["x"], n_actions=4, seed=4)
    c, f, t = prepare(counts)
    parts = partitions(t, f)
    a0 = np.full(4, 0.5)
    mean, var = delta_moments(parts, a0)
    seeds = np.random.default_rng(0).integers(0, 2**63, N_MC, dtype=np.uint64)
    draws = delta_draws(parts, a0, seeds)
    se = draws.std(axis=0, ddof=1) / np.sqrt(N_MC)
    assert np.all(np.abs(draws.mean(axis=0) - mean) <= 3 * se)
    assert np.all(np.abs(draws.std(axis=0, ddof=1) / np.sqrt(var) - 1) < 0.02)
    # a conditional mutual information in every draw: nothing is clipped in the kernel
    assert draws.min() >= -1e-12


def test_draws_do_not_depend_on_threads():
    counts = synthetic_counts(200, {"x": 3, "y": 4}, ["x"], n_actions=3, seed=6)
    c, f, t = prepare(counts)
    parts = partitions(t, f)
    seeds = np.arange(64, dtype=np.uint64)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = delta_draws(parts, np.full(3, 0.5), seeds)
    finally:
        numba.set_num_threads(before)
    many = delta_draws(parts, np.full(3, 0.5), seeds)
    np.testing.assert_array_equal(one, many)


def test_pattern_cache_equals_direct_computation():
    # the per-pattern dedup and the lattice cache give what every context computed alone gives
    counts = synthetic_counts(500, {"x": 3, "y": 4, "z": 3}, ["x", "y"], n_actions=4, seed=8)
    c, f, t = prepare(counts)
    for a0 in (np.full(4, 0.5), np.array([0.5, 1.0, 0.5, 2.0])):
        parts = partitions(t, f)
        mean, var = delta_moments(parts, a0)
        cls = np.unique(a0, return_inverse=True)[1].astype(np.int64)
        for j, p in enumerate(parts):
            m, v = mutual_information_moments(
                p.rows, p.starts, p.n_values, a0, cls, new_cache(len(np.unique(a0))), True
            )
            # a direct pass with the lattice switched off: fractional counts are never cached
            m2, v2 = mutual_information_moments(
                p.rows * (1 + 1e-15), p.starts, p.n_values, a0, cls, new_cache(4), True
            )
            w = p.weights
            assert w @ m == pytest.approx(mean[j], rel=1e-12)
            assert (w * w) @ v == pytest.approx(var[j], rel=1e-12)
            np.testing.assert_allclose(v2, v, rtol=1e-8)


def test_sparse_equals_dense():
    counts = synthetic_counts(400, {"x": 3, "y": 4, "z": 2}, ["x"], n_actions=3, seed=9)
    sparse = bfs.SparseCounts.from_dataarray(counts)
    np.testing.assert_allclose(closed_form(sparse, 0.5), closed_form(counts, 0.5), rtol=1e-12)


def test_kept_caches_do_not_leak_between_tables():
    # the lattice cache kept across calls is keyed by K_f and the whole α⁰: two tables with
    # the same K_f and α⁰ per cell but different numbers of actions must not share entries
    for n_actions in (4, 3, 4, 6):
        counts = synthetic_counts(120, {"a": 4, "b": 4}, ["a"], n_actions=n_actions, seed=11)
        c, f, t = prepare(counts)
        parts = partitions(t, f)
        a0 = np.full(n_actions, 0.5)
        _, var = delta_moments(parts, a0)
        fresh = [
            (p.weights**2) @ mutual_information_moments(
                p.rows, p.starts, p.n_values, a0, np.zeros(n_actions, np.int64), new_cache(1),
                True,
            )[1]
            for p in parts
        ]
        np.testing.assert_allclose(var, fresh, rtol=1e-12)
