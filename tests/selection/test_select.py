"""Feature importance and selection (Algorithm 2), the evidence, HDIs and arviz interop."""

from __future__ import annotations

import arviz as az
import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel import datasets
from bayes_featsel.datasets import synthetic_counts, synthetic_policy
from bayes_featsel.selection import methods as importance
from bayes_featsel.selection import rules, select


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
    assert idata.posterior.attrs["joint_across_features"] == 0  # model (b): own partitions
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


def test_thin_splits_posterior_is_a_band_and_evidence_rejects():
    # an irrelevant 30-valued feature: the plug-in Δ_f is biased upward (DESIGN §3); the
    # coherent posterior of Δ_f is a mutual information, > 0 in every draw, so its sign says
    # nothing (it is a band, not a test); the evidence rejects the feature
    obs, opt = synthetic_policy(400, {"x": 3, "noise": 30}, ["x"], n_actions=4, seed=5)
    counts = bfs.count_actions(obs, opt)
    plug = bfs.feature_importance(counts).delta.sel(feature="noise")
    post = bfs.feature_importance(counts, method="posterior", draws=200, seed=0)
    ev = bfs.feature_importance(counts, method="evidence").delta.sel(feature="noise")
    assert float(plug) > 0.1
    assert float(post.delta_draws.sel(feature="noise").min()) > 0
    assert float(ev) < 0
    assert bfs.select_features(counts, rule="evidence") == ["x"]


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
    with pytest.raises(
        ValueError, match="only method='posterior' or 'hierarchical' has posterior draws"
    ):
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


# ------------------------------------------------------------------ registries
def test_each_rule_returns_the_omega_it_used(card):
    counts = synthetic_counts(800, card, ["x", "z"], seed=6)
    plug = bfs.feature_importance(counts)
    ev = bfs.feature_importance(counts, method="evidence")
    delta, ev_delta = plug["delta"].values, ev["delta"].values
    # ω as online.py and experiments/paper.py computed it before the rule registry
    cases = [
        (plug, "mean", float(delta.mean()), delta >= delta.mean()),
        (plug, 0.05, 0.05, delta >= 0.05),
        (plug, 1, 1.0, delta >= 1.0),
        (ev, "evidence", 0.0, ev_delta > 0),
        (ev, "mean", float(ev_delta.mean()), ev_delta >= ev_delta.mean()),
    ]
    for imp, rule, omega, keep in cases:
        out = select.apply_rule(imp, rule)
        assert out.omega == omega and type(out.omega) is float, rule
        np.testing.assert_array_equal(out.support, keep)
        assert out.support.dtype == bool
        assert out.features == [f for f, k in zip(card, keep, strict=True) if k]
        assert out.features == bfs.select_from_importance(imp, rule)
    assert select.apply_rule(plug).features == bfs.select_features(counts)


def test_rules_without_features():
    counts = bfs.empty_counts({}, [0, 1, 2]) + 1.0
    imp = bfs.feature_importance(counts)
    for rule in ("mean", 0.1):
        out = select.apply_rule(imp, rule)
        assert out.features == [] and out.support.shape == (0,)
    assert np.isnan(select.apply_rule(imp, "mean").omega)
    assert bfs.select_features(counts) == []


def test_a_new_rule_is_one_function_and_one_line(monkeypatch, card):
    seen = {}

    def top2(given):  # the two largest Δ_f; the counts come as the caller holds them
        seen["counts"], seen["options"] = given.counts, given.options
        order = np.argsort(-given.delta, kind="stable")
        keep = np.zeros(given.delta.size, dtype=bool)
        keep[order[:2]] = True
        return keep, float(given.delta[order[1]])

    monkeypatch.setitem(rules.RULES, "top2", rules.Rule(top2, needs_counts=True))
    tasks = [synthetic_counts(300, card, ["x", "z"], seed=s) for s in range(2)]
    per_task = xr.concat(tasks, dim="task")
    kept = bfs.select_features(per_task, rule="top2", method="posterior", prior=0.25)
    assert kept == ["x", "z"]
    assert seen["counts"] is per_task and "task" in seen["counts"].dims  # not summed out
    assert seen["options"] == {"prior": 0.25}
    imp = bfs.feature_importance(per_task)
    with pytest.raises(ValueError, match="works on the counts"):
        bfs.select_from_importance(imp, "top2")
    out = select.apply_rule(imp, "top2", counts=per_task)
    assert out.features == ["x", "z"]
    assert out.omega == float(np.sort(imp["delta"].values)[-2])
    names = r"'mean', 'evidence', 'bayes', 'top2'"
    with pytest.raises(ValueError, match=rf"rule must be one of \[{names}\]"):
        bfs.select_features(per_task, rule="median")
    with pytest.raises(TypeError, match=f"rule must be {names} or a float"):
        bfs.select_features(per_task, rule=None)


def test_a_rule_that_needs_a_method(monkeypatch, card):
    monkeypatch.setitem(
        rules.RULES,
        "strong",
        rules.Rule(lambda g: (g.delta > 2.0, 2.0), method="evidence", reason="keeps log BF > 2"),
    )
    counts = synthetic_counts(1000, card, ["x", "z"], seed=1)
    ev = bfs.feature_importance(counts, method="evidence")
    assert bfs.select_features(counts, rule="strong") == [
        f for f, d in zip(card, ev["delta"].values, strict=True) if d > 2.0
    ]
    with pytest.raises(ValueError, match="rule='strong' keeps log BF > 2 and needs method="):
        bfs.select_features(counts, rule="strong", method="plugin")


def test_a_new_method_is_one_function_and_one_line(monkeypatch, card):
    def half_plugin(t):  # gets the reduced counts once: fine and coarse tables, α⁰, K_f
        assert t.features == list(card) and t.shape == tuple(card.values())
        assert t.a0 is not None and len(t.coarse) == len(card)
        est = importance.plugin(t)
        return importance.Estimate(est.delta / 2, np.full(len(card), 0.01), est.full)

    def half_draws(t, n_draws, seed):
        rng = np.random.default_rng(seed)
        return rng.normal(0.1, 0.01, size=(n_draws, len(t.features)))

    monkeypatch.setitem(importance.METHODS, ("half", "context"), importance.Method(half_plugin))
    monkeypatch.setitem(
        importance.METHODS, ("half", "joint"), importance.Method(half_plugin, draws=half_draws)
    )
    counts = synthetic_counts(500, card, ["x", "z"], seed=3)
    plug = bfs.feature_importance(counts)
    half = bfs.feature_importance(counts, method="half", prior=0.5, base=np.e)
    np.testing.assert_allclose(half["delta"].values, plug["delta"].values * np.log(2) / 2)
    np.testing.assert_allclose(half["delta_sd"].values, 0.01)
    assert half.attrs["method"] == "half" and half.attrs["units"] == "nats"
    with pytest.raises(
        ValueError, match="only method='posterior' or 'hierarchical' or 'half' has posterior"
    ):
        bfs.feature_importance(counts, method="half", draws=10)
    drawn = bfs.feature_importance(counts, method="half", model="joint", draws=20, seed=1)
    assert drawn["delta_draws"].shape == (1, 20, len(card))
    np.testing.assert_allclose(drawn["delta_sd"].values, 0.01 / np.log(2))  # its own sd kept
    assert bfs.select_features(counts, method="half") == bfs.select_features(counts)
    with pytest.raises(ValueError, match="method must be one of"):
        bfs.feature_importance(counts, method="mi")


@pytest.mark.parametrize("name", sorted(datasets.STRUCTURAL))
def test_rule_bayes_recovers_every_structural_case(name):
    # many-valued and fresh-noise distractors, XOR-like pairs, features that identify the
    # state only together, a small effect, and the pinned case where the plug-in bias
    # decides: the threshold-free rule keeps exactly the relevant set in each
    counts = datasets.structural_counts(name, seed=1)
    kept = bfs.select_features(counts, rule="bayes")
    minimal = counts.attrs.get("minimal", [counts.attrs["relevant"]])  # a copy: either sensor
    assert kept in minimal, (name, kept)


def test_rule_bayes_is_the_stepwise_fnml_search_and_task_level_with_tasks():
    from bayes_featsel.selection.rules import STATE_SCORE, bayes_criterion
    from bayes_featsel.selection.search import search_features

    counts = datasets.structural_counts("plugin_bias", 4000, seed=2)
    path = search_features(counts, direction="stepwise", score="fnml")
    assert bfs.select_features(counts, rule="bayes") == [
        f for f in counts.dims if f in path.attrs["selected"]
    ]
    assert bayes_criterion(counts) == STATE_SCORE == "fnml"
    # per-task counts: the task-level predictive decides (a single task falls back)
    obs, opt = datasets.plugin_bias(4000, seed=3)
    tasks = np.arange(4000) % 5
    per_task = None
    for t in range(5):
        rows = tasks == t
        per_task = bfs.count_actions(obs[rows], opt[rows], counts=per_task, task=t)
    assert bayes_criterion(per_task) == "predictive"
    assert bayes_criterion(per_task.isel(task=[0])) == "fnml"
    predictive = search_features(per_task, direction="backward", score="predictive")
    assert bfs.select_features(per_task, rule="bayes") == [
        f for f in per_task.dims if f in predictive.attrs["selected"]
    ]
    with pytest.raises(ValueError, match="works on the counts"):
        bfs.select_from_importance(bfs.feature_importance(counts, method="evidence"), "bayes")


def test_every_rule_selects_from_an_importance_as_from_the_counts(card):
    tasks = [synthetic_counts(300, card, ["x", "z"], seed=s) for s in range(3)]
    per_task = xr.concat(tasks, dim="task")
    for rule in (*rules.RULES, 0.05):
        _, method = select.resolve_rule(rule)
        imp = bfs.feature_importance(per_task, method=method)
        from_counts = bfs.select_features(per_task, rule=rule)
        needs = rules.RULES[rule].needs_counts if isinstance(rule, str) else False
        extra = {"counts": per_task} if needs else {}
        assert bfs.select_features(imp, rule=rule, **extra) == from_counts, rule
        assert bfs.select_from_importance(imp, rule, **extra) == from_counts, rule
    imp = bfs.feature_importance(per_task, method="evidence")
    with pytest.raises(ValueError, match="works on the counts"):
        bfs.select_features(imp, rule="bayes")
    with pytest.raises(ValueError, match=r"prior: rule='evidence' works on Δ_f alone"):
        bfs.select_features(imp, rule="evidence", prior=0.5)
    with pytest.raises(ValueError, match=r"counts: rule='evidence' works on Δ_f alone"):
        bfs.select_features(imp, rule="evidence", counts=per_task)
    with pytest.raises(TypeError, match=r"\['model'\] would have no effect"):
        bfs.select_features(imp, rule="evidence", model="joint")
    with pytest.raises(ValueError, match="computed with method='evidence'"):
        bfs.select_features(imp, rule="mean", method="plugin")


def test_the_bayes_rule_returns_the_score_it_selected_by(card):
    tasks = [synthetic_counts(300, card, ["x", "z"], seed=s) for s in range(3)]
    per_task = xr.concat(tasks, dim="task")
    imp = bfs.feature_importance(per_task, method="evidence")
    out = select.apply_rule(imp, "bayes", counts=per_task)
    assert out.criterion == "predictive"
    direct = bfs.task_predictive(per_task, out.features)  # the kept set's own score
    assert out.score == pytest.approx(float(direct["mean"]), rel=1e-12)
    assert out.score_se == pytest.approx(float(direct["se"]), rel=1e-12)
    one = per_task.sum("task")  # one task: the state-level fNML of the kept set
    out = select.apply_rule(bfs.feature_importance(one, method="evidence"), "bayes", counts=one)
    assert out.criterion == "fnml" and np.isnan(out.score_se)
    path = bfs.search_features(one, direction="stepwise", score="fnml")
    assert out.features == path.attrs["selected"]
    # the search's score at its stop: the kept set's own fNML, above the full set's and none's
    alone = bfs.search_features(bfs.keep(one, out.features), score="fnml")
    assert out.score == pytest.approx(float(alone["score"][0]), rel=1e-12)
    assert out.score >= max(path.attrs["score_from_empty"], path.attrs["score_from_full"])
    for rule in ("mean", 0.1):
        plain = select.apply_rule(bfs.feature_importance(one), rule)
        assert plain.criterion == "none" and np.isnan(plain.score)


def test_the_default_prior_of_a_method_is_its_registry_entry(monkeypatch, card):
    counts = synthetic_counts(300, card, ["x", "z"], seed=4)
    unit = importance.Method(importance.posterior_context, default_prior=1.0)
    monkeypatch.setitem(importance.METHODS, ("unit", "context"), unit)
    got = bfs.feature_importance(counts, method="unit")
    want = bfs.feature_importance(counts, method="posterior", prior=1.0)
    np.testing.assert_array_equal(got["delta"].values, want["delta"].values)
    assert got.attrs["prior"] == want.attrs["prior"] != bfs.feature_importance(
        counts, method="posterior"
    ).attrs["prior"]
    bare = importance.Method(importance.plugin, default_prior=None)
    monkeypatch.setitem(importance.METHODS, ("bare", "context"), bare)
    assert bfs.feature_importance(counts, method="bare").attrs["prior"] == "none"
    with pytest.raises(ValueError, match=r"prior: method='bare' uses no prior"):
        bfs.feature_importance(counts, method="bare", prior=0.5)


def test_return_inclusion_gives_the_searchs_probabilities_and_only_for_a_search(card):
    counts = datasets.structural_counts("xor", seed=3)
    kept, inclusion = bfs.select_features(counts, rule="bayes", return_inclusion=True)
    path = bfs.search_features(counts, direction="stepwise", score="fnml")
    assert kept == path.attrs["selected"] == ["x", "y"]
    assert inclusion.dims == ("feature",) and inclusion["feature"].values.tolist() == [
        "x", "y", "d0", "d1"
    ]  # fmt: skip
    np.testing.assert_array_equal(inclusion.values, path["inclusion"].values)
    assert inclusion.attrs["criterion"] == "fnml"
    imp = bfs.feature_importance(counts, method="evidence")
    again = bfs.select_features(imp, rule="bayes", counts=counts, return_inclusion=True)
    assert again[0] == kept and np.array_equal(again[1].values, inclusion.values)
    # task-level: from the predictive scores of the sets the backward search scored
    tasks = [synthetic_counts(300, card, ["x", "z"], seed=s) for s in range(3)]
    per_task = xr.concat(tasks, dim="task")
    kept, inclusion = bfs.select_features(per_task, rule="bayes", return_inclusion=True)
    predictive = bfs.search_features(per_task, score="predictive")
    np.testing.assert_array_equal(inclusion.values, predictive["inclusion"].values)
    assert inclusion.attrs["criterion"] == "predictive"
    assert inclusion.sel(feature=kept).min() > inclusion.drop_sel(feature=kept).max()
    for rule in ("mean", "evidence", 0.1):
        with pytest.raises(ValueError, match="return_inclusion: rule=.* scores no subsets"):
            bfs.select_features(counts, rule=rule, return_inclusion=True)
    with pytest.raises(ValueError, match="return_inclusion: rule='mean'"):
        bfs.select_features(bfs.feature_importance(counts), return_inclusion=True)
    with pytest.raises(TypeError, match="return_inclusion must be True or False"):
        bfs.select_features(counts, rule="bayes", return_inclusion="yes")
    # the state-level fNML has no equivalent sample size: a prior for its search is refused
    with pytest.raises(ValueError, match="prior: rule='bayes' searches these counts"):
        bfs.select_features(imp, rule="bayes", counts=counts, prior=0.5)
    with pytest.raises(ValueError, match="not integers"):
        bfs.select_features(counts * 0.5, rule="bayes")
