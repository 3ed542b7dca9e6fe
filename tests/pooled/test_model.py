"""The pooled action prior (bayes_featsel.pooled.model): recovery, closed forms, plain loops, I/O,
its default chain and fit on held-out tasks, and the κ-edge warnings."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
import scipy.stats as st
import xarray as xr
from scipy.optimize import minimize

import bayes_featsel as bfs
from bayes_featsel.counts import SparseCounts
from bayes_featsel.datasets import layered_tasks, synthetic_policy
from bayes_featsel.domains import factory
from bayes_featsel.domains.factory import FEATURE_SETS
from bayes_featsel.multitask import counts_and_states
from bayes_featsel.pooled.fits import PREDICTIVE_BOUNDS, dm_loglik, edges, fit_first_level

ACTIONS = ["a0", "a1", "a2", "a3"]


def two_level(n_contexts, kappa, m, seed, low=2, high=30):
    """Counts drawn from the two-level model: θ_c ~ Dir(κ m), n_c ~ Mult(N_c, θ_c)."""
    rng = np.random.default_rng(seed)
    totals = rng.integers(low, high, n_contexts)
    theta = rng.dirichlet(kappa * np.asarray(m), size=n_contexts)
    n = np.array([rng.multinomial(t, p) for t, p in zip(totals, theta, strict=True)])
    codes = np.arange(n_contexts)[:, None]
    return SparseCounts(codes, n, {"c": list(range(n_contexts))}, ACTIONS[: len(m)])


def three_level(n_parents, n_children, kappa1, kappa2, m, seed):
    """θ_p ~ Dir(κ1 m) per parent, θ_c ~ Dir(κ2 θ_p) per child, n_c ~ Mult(N_c, θ_c)."""
    rng = np.random.default_rng(seed)
    rows, codes = [], []
    for p in range(n_parents):
        theta_p = rng.dirichlet(kappa1 * np.asarray(m))
        for c in range(n_children):
            theta_c = rng.dirichlet(kappa2 * theta_p)
            rows.append(rng.multinomial(rng.integers(2, 25), theta_c))
            codes.append((p, c))
    values = {"p": list(range(n_parents)), "c": list(range(n_children))}
    return SparseCounts(np.array(codes), np.array(rows), values, ACTIONS[: len(m)])


M = np.array([0.5, 0.25, 0.15, 0.1])


def task_counts(states):
    """Sparse counts with a ``task`` dim of per-task (observations, optimal) pairs."""
    counts = None
    for label, (obs, opt) in states.items():
        counts = bfs.count_actions(obs, opt, counts=counts, task=label, sparse=True)
    return counts


def path_levels(counts, score):
    """The sets of search_features' backward path, coarse to fine ([] first, all last)."""
    path = bfs.search_features(counts, direction="backward", score=score)
    names = path["feature"].values.tolist()
    rows = path["selected"].values
    return [[f for f, kept in zip(names, row, strict=True) if kept] for row in rows[::-1]]


def heldout(counts, held, **kwargs):
    """Mean held-out-task score (task_predictive, scheme="heldout")."""
    out = bfs.task_predictive(counts, scheme="heldout", task_states=held, **kwargs)
    return float(out["mean"])


# ----------------------------------------------------------------------------- the fits
def test_empirical_bayes_recovers_kappa_and_m():
    # 3000 contexts of 2..29 counts: κ within 15 %, m within 0.02 (both ~5 se here)
    counts = two_level(3000, 8.0, M, seed=0)
    pooled = bfs.pooled_prior(counts)
    assert abs(float(pooled.kappa[0]) / 8.0 - 1) < 0.15
    np.testing.assert_allclose(pooled.m.values, M, atol=0.02)
    assert pooled.fit == "empirical_bayes"


def test_first_level_maximum_matches_scipy_dirichlet_multinomial():
    # the marginal likelihood written independently (scipy's pmf, a general optimiser)
    counts = two_level(60, 3.0, M, seed=1)
    n = counts.rows

    def negative(u):
        beta = np.exp(u)
        return -sum(st.dirichlet_multinomial.logpmf(row, beta, row.sum()) for row in n)

    ref = minimize(negative, np.zeros(4), method="Nelder-Mead",
                   options={"xatol": 1e-9, "fatol": 1e-11, "maxiter": 20000})  # fmt: skip
    kappa, m, loglik = fit_first_level(n)
    beta_ref = np.exp(ref.x)
    np.testing.assert_allclose(kappa * m, beta_ref, rtol=1e-3)
    # the log likelihood up to the multinomial coefficients, which scipy includes
    coef = sum(st.multinomial.logpmf(row, row.sum(), np.full(4, 0.25)) - row.sum() * np.log(0.25)
               for row in n)  # fmt: skip
    assert loglik + coef == pytest.approx(-ref.fun, abs=1e-6)
    assert dm_loglik(kappa, n, np.tile(m, (len(n), 1))) == pytest.approx(loglik, rel=1e-12)


def test_three_level_recovers_the_finest_kappa():
    # 40 parents × 60 children: κ2 within 15 %; level-1 κ1 within a factor 2 (40 parents)
    counts = three_level(40, 60, kappa1=5.0, kappa2=12.0, m=M, seed=2)
    pooled = bfs.pooled_prior(counts, chain=[["p"], ["p", "c"]])
    assert pooled.chain == [[], ["p"], ["p", "c"]]
    k1, k2 = pooled.kappa.values
    assert abs(k2 / 12.0 - 1) < 0.15
    assert 2.5 < k1 < 10.0


def test_a_parent_with_one_child_does_not_pull_kappa_up():
    # every parent has a single child: the leave-own-counts-out parent is the grandparent
    # (m), so κ2 is the two-level κ of the same counts, not the bound
    counts = three_level(1500, 1, kappa1=8.0, kappa2=1e4, m=M, seed=3)
    pooled = bfs.pooled_prior(counts, chain=[[], ["p"], ["p", "c"]])
    flat = bfs.pooled_prior(counts, chain=[[], ["p"]])
    k2 = float(pooled.kappa[1])
    assert k2 == pytest.approx(float(flat.kappa[0]), rel=0.05)


# ----------------------------------------------------------------------------- θ̄
@pytest.fixture(scope="module")
def small():
    # the action (f0 + f1) mod 4 with f1 binary: f0 alone narrows it to two actions, f1 picks
    # one, f2 is irrelevant; so both levels of the chain below hold their κ inside the range
    obs, opt = synthetic_policy(3000, {"f0": 3, "f1": 2, "f2": 5}, ["f0", "f1"], seed=4)
    counts = bfs.count_actions(obs, opt)
    pooled = bfs.pooled_prior(counts, chain=[[], ["f0"], ["f0", "f1", "f2"]])
    return obs, counts, pooled


def test_theta_is_the_posterior_mean_formula(small):
    _, counts, pooled = small
    k1, k2 = pooled.kappa.values
    m = pooled.m.values
    n0 = counts.sum(["f1", "f2"]).transpose("f0", "action").values
    for f0 in range(3):
        parent = (n0[f0] + k1 * m) / (n0[f0].sum() + k1)
        for f1 in range(counts.sizes["f1"]):
            for f2 in range(counts.sizes["f2"]):
                n = counts.isel(f0=f0, f1=f1, f2=f2).transpose("action").values
                expected = (n + k2 * parent) / (n.sum() + k2) if n.sum() > 0 else parent
                got = pooled.theta(f0=counts.f0.values[f0], f1=counts.f1.values[f1],
                                   f2=counts.f2.values[f2])  # fmt: skip
                np.testing.assert_allclose(got.values, expected, rtol=1e-12)


def test_an_unseen_context_gets_its_parents_theta():
    counts = three_level(5, 4, 5.0, 10.0, M, seed=5)
    dense = counts.to_dataarray()
    dense[{"p": 2, "c": 3}] = 0.0  # one context never seen
    pooled = bfs.pooled_prior(dense, chain=[["p"], ["p", "c"]])
    unseen = pooled.theta(p=2, c=3)
    assert unseen.attrs["level"] == 1
    n_p = dense.isel(p=2).sum("c").values
    k1 = float(pooled.kappa[0])
    np.testing.assert_allclose(unseen.values, (n_p + k1 * pooled.m.values) / (n_p.sum() + k1),
                               rtol=1e-12)  # fmt: skip


def test_table_and_prior_table_equal_a_plain_loop(small):
    obs, _, pooled = small
    table = bfs.prior_table(pooled, obs)
    assert table.shape == (obs.sizes["state"], 4)
    labels = obs.attrs["values"]
    for s in range(0, obs.sizes["state"], 97):
        context = {f: labels[f][int(obs.sel(feature=f)[s])] for f in ("f0", "f1", "f2")}
        np.testing.assert_array_equal(table[s], pooled.theta(context).values)
    np.testing.assert_array_equal(table, pooled.table(obs))
    with pytest.raises(ValueError, match="carries its own"):
        bfs.prior_table(pooled, obs, prior=0.5)


def test_round_trip(tmp_path, small):
    obs, _, pooled = small
    path = tmp_path / "pooled.nc"
    pooled.to_netcdf(path)
    back = bfs.PooledPrior.load(path)
    np.testing.assert_array_equal(back.table(obs), pooled.table(obs))
    np.testing.assert_array_equal(back.kappa.values, pooled.kappa.values)
    assert back.chain == pooled.chain and back.fit == pooled.fit
    assert back.attrs["loglik"] == pooled.attrs["loglik"]
    assert back.attrs == pooled.attrs  # chain_rule, edges (None per level) included


def test_dense_and_sparse_counts_give_the_same_prior(small):
    obs, counts, pooled = small
    sparse = bfs.pooled_prior(SparseCounts.from_dataarray(counts),
                              chain=[[], ["f0"], ["f0", "f1", "f2"]])  # fmt: skip
    np.testing.assert_array_equal(sparse.table(obs), pooled.table(obs))


# ----------------------------------------------------------------------------- predictive
def plain_loo_score(dense, kappa):
    """The leave-one-task-out score with chain [[], [f0], [f0, f1]], as plain loops."""
    scores = []
    tasks = dense["task"].values
    for t in tasks:
        own = dense.sel(task=t)
        other = dense.sum("task") - own
        root = (other.sum(["f0", "f1"]).values + 1) / (other.sum().item() + dense.sizes["action"])
        total, weight = 0.0, 0.0
        for i in range(dense.sizes["f0"]):
            o1 = other.isel(f0=i).sum("f1").values
            th1 = (o1 + kappa[0] * root) / (o1.sum() + kappa[0])
            for j in range(dense.sizes["f1"]):
                o2 = other.isel(f0=i, f1=j).values
                th2 = (o2 + kappa[1] * th1) / (o2.sum() + kappa[1])
                n = own.isel(f0=i, f1=j).values
                total += float(np.sum(n * np.log(th2)))
                weight += float(n.sum())
        if weight > 0:
            scores.append(total / weight)
    return float(np.mean(scores))


def test_predictive_fit_maximises_the_plain_loo_score():
    # f0 chooses among actions, f1 (8 values: thin contexts) refines it: both κ inside the
    # range, so the maximum is a true one in both directions of both levels
    counts = task_counts(layered_tasks(4, 40, 0, depths=(1, 2), n_features=2, values=(3, 8),
                                       noise=0.2))  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no κ at an edge
        pooled = bfs.pooled_prior(counts, chain=[[], ["f0"], ["f0", "f1"]], fit="predictive")
    assert pooled.attrs["edges"] == [None, None]
    dense = counts.to_dataarray().transpose("task", "f0", "f1", "action")
    kappa = pooled.kappa.values
    lo, hi = PREDICTIVE_BOUNDS
    assert all(10 * lo < k < hi / 10 for k in kappa)
    best = plain_loo_score(dense, kappa)
    assert pooled.attrs["predictive"] == pytest.approx(best, rel=1e-10)
    for scale in (0.8, 1.25):
        for level in range(2):
            moved = kappa.copy()
            moved[level] *= scale
            assert plain_loo_score(dense, moved) <= best + 1e-9


def test_predictive_needs_tasks(small):
    _, counts, _ = small
    with pytest.raises(ValueError, match="'task' dim of at least 2 tasks"):
        bfs.pooled_prior(counts, fit="predictive")


# ----------------------------------------------------------------------------- the default
@pytest.fixture(scope="module")
def layered():
    """15 training tasks of a layered policy over 8 features (f6, f7 irrelevant), 6 held out."""
    counts = task_counts(layered_tasks(15, 60, 1))
    held = layered_tasks(6, 60, 2, prefix="h")
    return counts, held, bfs.pooled_prior(counts)


def test_the_default_beats_every_per_context_set_on_held_out_tasks(layered):
    counts, held, pooled = layered
    assert pooled.fit == "predictive"
    subsets = itertools.chain.from_iterable(
        itertools.combinations(counts.features, r) for r in range(len(counts.features) + 1)
    )
    best = max(heldout(counts, held, features=list(s), prior=0.5) for s in subsets)
    assert heldout(counts, held, prior=pooled) >= best
    # the one-level prior over every feature (the chain [[], all]) does not
    one_level = bfs.pooled_prior(counts, chain=[[], list(counts.features)])
    assert heldout(counts, held, prior=one_level) < best


def test_the_default_chain_is_the_backward_path_less_its_edge_levels(layered):
    counts, _, pooled = layered
    levels = path_levels(counts, "predictive")  # the score rule="bayes" uses with tasks
    assert len(levels) == len(counts.features) + 1
    dropped = pooled.attrs["dropped"]
    assert dropped  # this case has levels that add nothing (f6, f7 are irrelevant)
    assert pooled.chain == [lv for lv in levels if lv not in dropped]
    assert sorted(map(tuple, pooled.chain + dropped)) == sorted(map(tuple, levels))
    assert "search_features backward path (score='predictive')" in pooled.attrs["chain_rule"]
    # the whole path, fitted as given, warns of κ at the upper edge; those levels go first
    with pytest.warns(RuntimeWarning, match="upper edge") as record:
        full = bfs.pooled_prior(counts, chain=levels, fit="predictive")
    flagged = [lv for lv, e in zip(levels[1:], full.attrs["edges"], strict=True) if e == "upper"]
    assert flagged and all(lv in dropped for lv in flagged)
    assert len(record) == len(flagged)
    # the chain kept, fitted as given, is the default fit, with no κ at the upper edge
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = bfs.pooled_prior(counts, chain=pooled.chain, fit="predictive")
    np.testing.assert_allclose(again.kappa.values, pooled.kappa.values, rtol=1e-12)
    assert "upper" not in pooled.attrs["edges"]


def test_factory_default_is_the_backward_path_and_beats_the_per_context_sets():
    counts, _ = counts_and_states(factory.sample_tasks(15, 0), "phi4", task=list(range(15)))
    _, held = counts_and_states(factory.sample_tasks(5, 1), "phi4", task=list(range(5)))
    pooled = bfs.pooled_prior(counts)
    levels = path_levels(counts, "predictive")
    assert pooled.fit == "predictive"
    assert pooled.chain == levels and pooled.attrs["dropped"] == []
    nsew_mm = [*FEATURE_SETS["phi2"], "PosMM"]
    candidates = [*FEATURE_SETS.values(), nsew_mm, *levels]  # levels: [] … every feature
    best = max(heldout(counts, held, features=s, prior=0.5) for s in candidates)
    assert heldout(counts, held, prior=pooled) >= best


def test_without_tasks_the_default_is_the_evidence_path_and_empirical_bayes():
    counts = task_counts(layered_tasks(15, 60, 1, n_features=6)).sum("task")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pooled = bfs.pooled_prior(counts)
    assert pooled.fit == "empirical_bayes"
    assert pooled.chain == path_levels(counts, "evidence")  # rule="bayes" without tasks
    assert pooled.attrs["dropped"] == []
    explicit = bfs.pooled_prior(counts, chain=pooled.chain, fit="empirical_bayes")
    np.testing.assert_array_equal(explicit.kappa.values, pooled.kappa.values)


def test_the_default_fit_follows_the_task_dim(layered):
    counts, _, _ = layered
    chain = [[], ["f0", "f1"], ["f0", "f1", "f2", "f3"]]
    given = bfs.pooled_prior(counts, chain=chain)
    assert given.fit == "predictive" and given.attrs["chain_rule"] == "given"
    np.testing.assert_array_equal(
        given.kappa.values, bfs.pooled_prior(counts, chain=chain, fit="predictive").kappa.values
    )
    summed = bfs.pooled_prior(counts.sum("task"), chain=chain)
    assert summed.fit == "empirical_bayes"


def test_task_predictive_of_a_pooled_prior_names_the_heldout_scheme(layered):
    counts, held, pooled = layered
    with pytest.raises(ValueError, match=r"cannot leave one out.*scheme='heldout' with "
                                         r"task_states= of tasks it was not"):  # fmt: skip
        bfs.task_predictive(counts, prior=pooled)  # the default scheme, "loo"
    assert np.isfinite(heldout(counts, held, prior=pooled))


# ----------------------------------------------------------------------------- κ at an edge
def irrelevant_finest_level():
    """4 tasks in which the action depends on f0 only: f1 refines nothing."""
    per_task = []
    for t in range(4):
        obs, opt = synthetic_policy(300, {"f0": 3, "f1": 6}, ["f0"], seed=10 + t)
        per_task.append(bfs.count_actions(obs, opt, sparse=True, task=t))
    counts = per_task[0]
    for more in per_task[1:]:
        counts = counts + more
    return counts


def test_kappa_at_the_upper_edge_warns_and_names_the_level():
    counts = irrelevant_finest_level()
    chain = [[], ["f0"], ["f0", "f1"]]
    with pytest.warns(RuntimeWarning) as record:
        pooled = bfs.pooled_prior(counts, chain=chain, fit="predictive")
    assert len(record) == 1
    message = str(record[0].message)
    assert f"κ_2 = {float(pooled.kappa[1]):.3g} of level 2 [f0, f1]" in message
    assert "upper edge" in message and "adds nothing" in message
    assert "drop level 2 (the feature(s) f1)" in message
    assert pooled.attrs["edges"] == [None, "upper"]
    assert float(pooled.kappa[1]) >= PREDICTIVE_BOUNDS[1] / 10
    # empirical Bayes: an uninformative level in the middle ((f0 + f1) mod 4, f1 uniform)
    obs, opt = synthetic_policy(3000, {"f0": 3, "f1": 4, "f2": 5}, ["f0", "f1"], seed=4)
    with pytest.warns(RuntimeWarning, match=r"κ_1 = .* of level 1 \[f0\] is at the upper edge"):
        bfs.pooled_prior(bfs.count_actions(obs, opt), chain=[[], ["f0"], ["f0", "f1", "f2"]],
                         fit="empirical_bayes")  # fmt: skip
    # the default chain drops such a level instead of warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        default = bfs.pooled_prior(counts)
    assert default.chain == [[], ["f0"]] and default.attrs["dropped"] == [["f0", "f1"]]


def test_edges_are_the_outer_decades_of_the_range():
    lo, hi = 1e-6, 1e8
    kappa = np.array([1.1e7, 9e6, 9.9e-6, 1.1e-5, 3.9e-5])
    assert edges(kappa, (lo, hi)) == ["upper", None, "lower", None, None]
    # the first level of empirical Bayes sums |A| bounded β_a: its lower end is |A|·lo
    assert edges(kappa[[4, 0]], (lo, hi), first_scale=4) == ["lower", "upper"]


def test_kappa_inside_the_range_does_not_warn(small):
    _, counts, _ = small
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pooled = bfs.pooled_prior(counts, chain=[[], ["f0"], ["f0", "f1", "f2"]])
    assert pooled.attrs["edges"] == [None, None]


def test_kappa_at_the_lower_edge_warns_under_empirical_bayes_only():
    # every task's action is f0 mod 4, without noise: every f0 context holds one action
    per_task = []
    for t in range(3):
        obs, opt = synthetic_policy(200, {"f0": 4, "f1": 2}, ["f0"], noise=0.0, ties=0.0,
                                    seed=30 + t)  # fmt: skip
        per_task.append(bfs.count_actions(obs, opt, sparse=True, task=t))
    counts = per_task[0] + per_task[1] + per_task[2]
    with pytest.warns(RuntimeWarning, match=r"κ_1 = .* \[f0\] is at the lower edge.*about 0"):
        eb = bfs.pooled_prior(counts, chain=[[], ["f0"]], fit="empirical_bayes")
    assert eb.attrs["edges"] == ["lower"]
    with warnings.catch_warnings():  # the other tasks chose it: recorded, not warned about
        warnings.simplefilter("error")
        pred = bfs.pooled_prior(counts, chain=[[], ["f0"]], fit="predictive")
    assert pred.attrs["edges"] == ["lower"]


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("chain", "error", "match"),
    [
        ([["f0", "f1"], ["f0"]], ValueError, "not nested"),
        ([["f0"], ["f1", "f2"]], ValueError, "not nested"),
        ([["f0"], ["f0"]], ValueError, "not nested"),
        ([["f0"], ["f0", "nope"]], ValueError, r"absent from counts"),
        ("f0", TypeError, "list of feature-name lists"),
        (["f0"], TypeError, r"chain\[0\] must be a list"),
        ([], ValueError, "empty"),
    ],
)
def test_bad_chains(small, chain, error, match):
    _, counts, _ = small
    with pytest.raises(error, match=match):
        bfs.pooled_prior(counts, chain=chain)


def test_bad_counts_and_fit(small):
    _, counts, _ = small
    with pytest.raises(TypeError, match="counts must be"):
        bfs.pooled_prior(counts.values)
    with pytest.raises(ValueError, match="fit must be"):
        bfs.pooled_prior(counts, fit="mcmc")
    with pytest.raises(ValueError, match="no mass"):
        bfs.pooled_prior(xr.zeros_like(counts))
    with pytest.raises(ValueError, match="integer counts"):
        bfs.pooled_prior(counts * 0.5, fit="nuts")


def test_nuts_refuses_a_large_table():
    counts = two_level(6000, 8.0, M, seed=6)
    with pytest.raises(ValueError, match="too many for pymc.*fit='empirical_bayes'"):
        bfs.pooled_prior(counts, fit="nuts")


def test_table_needs_the_features(small):
    obs, _, pooled = small
    with pytest.raises(ValueError, match=r"lack feature\(s\) \['f2'\]"):
        pooled.table(obs.sel(feature=["f0", "f1"]))
    with pytest.raises(ValueError, match="missing"):
        pooled.theta(f0=obs.attrs["values"]["f0"][0])


# ----------------------------------------------------------------------------- pymc
def test_nuts_and_advi_agree_with_empirical_bayes():
    # 400 contexts: the posterior mean of κ within 10 % of the maximum (a flat-ish prior on
    # log κ, a well-determined likelihood), r̂ and ESS fine, θ̄ close to empirical Bayes
    counts = two_level(400, 6.0, M, seed=7)
    eb = bfs.pooled_prior(counts)
    nuts = bfs.pooled_prior(counts, fit="nuts", draws=400, tune=400, chains=2, seed=1)
    k_eb, k_nuts = float(eb.kappa[0]), float(nuts.kappa[0])
    assert abs(k_nuts / k_eb - 1) < 0.10
    post = nuts.idata.posterior
    assert post["kappa_1"].shape == (2, 400)
    np.testing.assert_allclose(nuts.m.values, eb.m.values, atol=0.02)
    obs = xr.DataArray(
        np.arange(400)[:, None], dims=("state", "feature"), coords={"feature": ["c"]},
        attrs={"values": {"c": list(range(400))}},
    )  # fmt: skip
    np.testing.assert_allclose(nuts.table(obs), eb.table(obs), atol=0.02)
    advi = bfs.pooled_prior(counts, fit="advi", draws=500, chains=1, seed=2)
    assert abs(float(advi.kappa[0]) / k_eb - 1) < 0.25
    assert advi.idata is not None


def test_nuts_warns_when_its_diagnostics_fail():
    counts = two_level(200, 6.0, M, seed=8)
    with pytest.warns(RuntimeWarning, match="diagnostics fail.*bulk ESS"):
        bfs.pooled_prior(counts, fit="nuts", draws=20, tune=20, chains=2, seed=3)


def test_level_counts_are_named_sums(small):
    _, counts, pooled = small
    coarse = pooled.counts(1).to_dataarray().transpose("f0", "action")
    expected = counts.sum(["f1", "f2"]).transpose("f0", "action")
    np.testing.assert_array_equal(coarse.values, expected.values)
    assert pooled.counts(-1).n_observed == int((counts.sum("action") > 0).sum())
    with pytest.raises(ValueError, match="root"):
        pooled.counts(0)


# ----------------------------------------------------------------------------- online
def test_online_selector_pooled_theta_prior(tmp_path):
    sel = bfs.OnlineFeatureSelector(theta_prior="pooled")
    obs0, _ = synthetic_policy(400, relevant=["f0", "f1"], seed=20)
    uniform = sel.prior_table(obs0, actions=4)
    np.testing.assert_array_equal(uniform, np.full((400, 4), 0.25))
    for t in range(3):
        obs, opt = synthetic_policy(400, relevant=["f0", "f1"], seed=21 + t)
        sel.partial_fit(obs, opt)
    table = sel.prior_table(obs0)
    every = sel.feature_names_in_.tolist()
    chain = [[], sel.selected_, every] if sel.selected_ not in ([], every) else [[], every]
    expected = bfs.pooled_prior(sel.task_counts_, chain=chain, fit="predictive").table(obs0)
    np.testing.assert_array_equal(table, expected)
    path = tmp_path / "sel.nc"
    sel.save(path)
    back = bfs.OnlineFeatureSelector.load(path)
    assert back.theta_prior == "pooled"
    np.testing.assert_array_equal(back.prior_table(obs0), table)
    with pytest.raises(ValueError, match="theta_prior must be"):
        bfs.OnlineFeatureSelector(theta_prior="pool").partial_fit(obs, opt)
