"""task_predictive against a plain leave-one-task-out loop, with ties, dense and sparse."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel.datasets import synthetic_policy
from bayes_featsel.domains import factory
from bayes_featsel.multitask import counts_and_states
from bayes_featsel.selection.predictive import task_predictive

CARD = {"x": 3, "y": 2, "z": 4}


def make_tasks(n_tasks=4, n_states=60, ties=0.4, seed=0):
    """Per-task (observations, optimal) pairs, with ties, and their counts with a task dim."""
    rng = np.random.default_rng(seed)
    states = {}
    for t in range(n_tasks):
        obs, opt = synthetic_policy(
            n_states, CARD, ["x", "z"], n_actions=3, noise=0.3, ties=ties, seed=rng
        )
        opt[:3] = False  # terminal states: never counted
        states[f"t{t}"] = (obs, opt)
    dense = None
    for label, (obs, opt) in states.items():
        dense = bfs.count_actions(obs, opt, counts=dense, task=label)
    return dense, states


def plain_scores(states, features, scheme, prior=0.5, held_out=None):
    """The definition, written plainly: python loops over tasks and states."""

    def rows(obs, opt):  # per state: its context over `features` and its optimal actions
        names = obs["feature"].values.tolist()
        codes = obs.values.tolist()
        mask = np.asarray(opt).tolist()
        return [
            (tuple(c[names.index(f)] for f in features), [a for a, m in enumerate(r) if m])
            for c, r in zip(codes, mask, strict=True)
        ]

    table = {t: rows(*v) for t, v in states.items()}
    labels = list(states)
    scored = labels if held_out is None else list(held_out)
    n_actions = np.asarray(next(iter(states.values()))[1]).shape[1]
    out = {}
    for i, t in enumerate(scored):
        if held_out is not None:
            sources, mine = labels, rows(*held_out[t])
        else:
            sources = [u for u in labels if u != t] if scheme == "loo" else labels[:i]
            mine = table[t]
        n = sum(1 for _, optimal in mine if optimal)
        if scheme == "sequential" and held_out is None and i == 0:
            out[t] = (math.nan, n)
            continue
        total = 0.0
        for context, optimal in mine:
            if not optimal:
                continue
            n_a = [0.0] * n_actions
            for u in sources:
                for other, their in table[u]:
                    if other == context:
                        for a in their:
                            n_a[a] += 1.0
            mass = sum(n_a) + prior * n_actions
            theta = [(c + prior) / mass for c in n_a]
            total += math.log(sum(theta[a] for a in optimal))
        out[t] = (total / n, n)
    return out


@pytest.fixture(scope="module")
def tasks():
    return make_tasks()


@pytest.mark.parametrize("scheme", ["loo", "sequential"])
@pytest.mark.parametrize("features", [["x", "z"], ["y"], [], ["x", "y", "z"]])
def test_exact_scores_equal_a_plain_loop_with_ties(tasks, scheme, features):
    dense, states = tasks
    assert any(opt.values.sum(axis=1).max() > 1 for _, opt in states.values())  # ties
    want = plain_scores(states, features, scheme)
    sparse = bfs.SparseCounts.from_dataarray(dense)
    for counts in (dense, sparse):
        out = task_predictive(counts, features, scheme=scheme, task_states=states)
        assert out["task"].values.tolist() == list(states)
        got = out["score"].values
        np.testing.assert_allclose(got, [want[t][0] for t in states], rtol=0, atol=1e-12)
        assert out["n_states"].values.tolist() == [want[t][1] for t in states]
        finite = np.array([want[t][0] for t in states if np.isfinite(want[t][0])])
        assert out["mean"].item() == pytest.approx(finite.mean(), abs=1e-12)
        se = finite.std(ddof=1) / np.sqrt(finite.size)
        assert out["se"].item() == pytest.approx(se, abs=1e-12)
        assert out.attrs["scheme"] == scheme
        assert out.attrs["units"] == "nats"
        assert out.attrs["features"] == features
        assert out.attrs["prior"] == 0.5
        assert out.attrs["ties"].startswith("exact")
    if scheme == "sequential":
        assert np.isnan(out["score"].values[0])


def test_heldout_scores_equal_a_plain_loop(tasks):
    dense, states = tasks
    _, held = make_tasks(n_tasks=2, seed=7)
    held = {f"new{k}": v for k, v in enumerate(held.values())}
    want = plain_scores(states, ["x", "z"], "heldout", prior=1.5, held_out=held)
    for counts in (dense, dense.sum("task"), bfs.SparseCounts.from_dataarray(dense)):
        out = task_predictive(counts, ["x", "z"], scheme="heldout", task_states=held, prior=1.5)
        assert out["task"].values.tolist() == ["new0", "new1"]
        np.testing.assert_allclose(out["score"].values, [want[t][0] for t in held], atol=1e-12)


def test_count_only_is_exact_without_ties_and_below_with_them():
    dense, states = make_tasks(ties=0.0, seed=3)
    for scheme in ("loo", "sequential"):
        want = plain_scores(states, ["x"], scheme)
        for counts in (dense, bfs.SparseCounts.from_dataarray(dense)):
            out = task_predictive(counts, "x", scheme=scheme)
            np.testing.assert_allclose(
                out["score"].values, [want[t][0] for t in states], atol=1e-12
            )
            assert out.attrs["ties"].startswith("count-only")
    dense, states = make_tasks(ties=0.5, seed=3)
    exact = task_predictive(dense, ["x", "z"], task_states=states)["score"].values
    counted = task_predictive(dense, ["x", "z"])
    assert (counted["score"].values < exact).all()  # ln θ(a) ≤ ln Σ_opt θ
    # every counted (state, action) pair is a state of its own
    assert counted["n_states"].values.tolist() == [int(o.values.sum()) for _, o in states.values()]


def test_count_only_equals_a_loop_over_count_rows(tasks):
    """From counts alone: Σ_i Σ_a n_tia ln θ_-t,i(a) / Σ n_tia, by hand on the dense array."""
    dense, _ = tasks
    counts = dense.transpose("task", "x", "y", "z", "action").values
    others = counts.sum(axis=0, keepdims=True) - counts
    theta = (others + 0.25) / (others + 0.25).sum(axis=-1, keepdims=True)
    want = (counts * np.log(theta)).sum(axis=(1, 2, 3, 4)) / counts.sum(axis=(1, 2, 3, 4))
    out = task_predictive(dense, None, prior=0.25)
    np.testing.assert_allclose(out["score"].values, want, atol=1e-12)


def test_pseudo_counts_prior_and_unseen_contexts_get_the_normalised_prior(tasks):
    dense, states = tasks
    a0 = xr.DataArray([0.2, 1.0, 3.0], dims="action", coords={"action": ["a2", "a1", "a0"]})
    out = task_predictive(dense, ["x", "y", "z"], prior=a0, task_states=states)
    # a task alone in a context: θ = α⁰/Σα⁰ there; check one state by hand
    obs, opt = make_tasks(n_tasks=1, seed=11)[1]["t0"]
    held = task_predictive(dense, ["x"], scheme="heldout", task_states={"h": (obs, opt)}, prior=a0)
    assert np.isfinite(out["score"].values).all() and np.isfinite(held["mean"].item())
    assert out.attrs["prior"] == [3.0, 1.0, 0.2]
    lonely = bfs.count_actions(*synthetic_policy(5, {"q": 50}, [], n_actions=3, seed=1), task=0)
    lonely = bfs.count_actions(
        *synthetic_policy(5, {"q": 50}, [], n_actions=3, seed=2), counts=lonely, task=1
    )
    # with 5 states over 50 values each task mostly meets contexts the other never saw
    manual = plain_scores(
        {
            0: synthetic_policy(5, {"q": 50}, [], n_actions=3, seed=1),
            1: synthetic_policy(5, {"q": 50}, [], n_actions=3, seed=2),
        },
        ["q"],
        "loo",
    )
    got = task_predictive(lonely, "q")["score"].values
    np.testing.assert_allclose(got, [manual[0][0], manual[1][0]], atol=1e-12)


class TablePrior:
    """A stand-in for a fitted prior object: θ from its own counts over x."""

    def __init__(self, counts):
        self.counts = bfs.keep(counts, ["x"])

    def table(self, observations):
        return bfs.prior_table(self.counts, observations, prior=0.5)


def test_a_prior_object_gives_theta(tasks):
    dense, states = tasks
    _, held = make_tasks(n_tasks=2, seed=5)
    via_object = task_predictive(
        dense, prior=TablePrior(dense), scheme="heldout", task_states=held
    )
    via_counts = task_predictive(dense, ["x"], scheme="heldout", task_states=held)
    np.testing.assert_allclose(via_object["score"], via_counts["score"], atol=1e-12)
    assert via_object.attrs["prior"] == "object: TablePrior"
    leaky = r"cannot leave one out.*scheme='heldout' with task_states= of tasks it was not"
    for scheme in ("loo", "sequential"):  # "loo" is the default
        with pytest.raises(ValueError, match=leaky):
            task_predictive(dense, prior=TablePrior(dense), task_states=states,
                            **({} if scheme == "loo" else {"scheme": scheme}))  # fmt: skip
    with pytest.raises(ValueError, match="reads its own features"):
        task_predictive(dense, ["x"], prior=TablePrior(dense), scheme="heldout", task_states=held)


def test_a_theta_table_or_count_tensor_is_refused_as_prior(tasks):
    dense, states = tasks
    _, held = make_tasks(n_tasks=2, seed=5)
    obs = held["t0"][0]
    table = bfs.prior_table(bfs.keep(dense, ["x"]), obs, prior=0.5)  # θ per state
    assert table.shape == (obs.sizes["state"], 3)
    wanted = r"prior is the hyperprior α⁰ .* or a fitted prior"
    for scheme, extra in (("loo", {}), ("heldout", {"task_states": held})):
        with pytest.raises(TypeError, match=wanted + r".*2-D array of shape \(60, 3\)"):
            task_predictive(dense, ["x"], prior=table, scheme=scheme, **extra)
    with pytest.raises(TypeError, match=wanted + r".*4-D xarray.DataArray"):
        task_predictive(dense, ["x"], prior=dense.sum("task"))
    with pytest.raises(TypeError, match=r"^prior\b.*α⁰.*2-D"):  # so does the search's predictive
        bfs.search_features(dense, score="predictive", prior=table.tolist())
    # α⁰ as pseudo-counts over the actions is still α⁰
    a0 = np.array([0.5, 1.0, 1.5])
    out = task_predictive(dense, ["x"], prior=a0)
    assert out.attrs["prior"] == a0.tolist()


def test_factory_states_make_ties_exact(small_task):
    domains = factory.sample_tasks(3, 0, **small_task)
    counts, states = counts_and_states(domains, "phi2", task=["a", "b", "c"])
    assert isinstance(counts, bfs.SparseCounts)
    dense = bfs.policy_counts(domains, "phi2", task=["a", "b", "c"])
    assert counts == bfs.SparseCounts.from_dataarray(dense)
    sparse = bfs.policy_counts(domains, "phi2", task=["a", "b", "c"], sparse=True)
    assert sparse == counts
    exact = task_predictive(counts, factory.FEATURE_SETS["phi2"], task_states=states)
    exact_dense = task_predictive(dense, factory.FEATURE_SETS["phi2"], task_states=states)
    np.testing.assert_allclose(exact["score"], exact_dense["score"], atol=1e-12)
    want = plain_scores(states, ["PosUM", "PosMR"], "loo")
    got = task_predictive(counts, ["PosUM", "PosMR"], task_states=states)["score"].values
    np.testing.assert_allclose(got, [want[t][0] for t in states], atol=1e-12)


def test_bad_input(tasks):
    dense, states = tasks
    with pytest.raises(ValueError, match="no 'task' dim"):
        task_predictive(dense.sum("task"), ["x"])
    with pytest.raises(ValueError, match="no 'task' dim"):
        task_predictive(dense.sum("task"), ["x"], scheme="sequential")
    with pytest.raises(ValueError, match=r"unknown feature\(s\) \['w'\]"):
        task_predictive(dense, ["x", "w"])
    with pytest.raises(ValueError, match="more than once"):
        task_predictive(dense, ["x", "x"])
    with pytest.raises(ValueError, match="at least 2"):
        task_predictive(dense.isel(task=[0]), ["x"])
    with pytest.raises(ValueError, match="scheme must be one of"):
        task_predictive(dense, ["x"], scheme="kfold")
    with pytest.raises(ValueError, match="needs their states"):
        task_predictive(dense, ["x"], scheme="heldout")
    with pytest.raises(ValueError, match="must be > 0"):
        task_predictive(dense, ["x"], prior=0.0)
    with pytest.raises(TypeError, match="counts must be"):
        task_predictive(dense.values, ["x"])
    with pytest.raises(TypeError, match="states must map"):
        task_predictive(dense, ["x"], task_states=list(states.values()))
    with pytest.raises(ValueError, match=r"missing \['t3'\]"):
        task_predictive(dense, ["x"], task_states={k: states[k] for k in ["t0", "t1", "t2"]})
    swapped = dict(states)
    swapped["t0"], swapped["t1"] = states["t1"], states["t0"]
    if states["t0"][1].values.sum() != states["t1"][1].values.sum():
        with pytest.raises(ValueError, match="must be the states counted"):
            task_predictive(dense, ["x"], task_states=swapped)
    obs, opt = states["t0"]
    with pytest.raises(ValueError, match="lack feature"):
        narrow = (obs.sel(feature=["x", "y"]), opt)
        task_predictive(dense, ["x"], task_states={**states, "t0": narrow})
    with pytest.raises(TypeError, match="must be a pair"):
        task_predictive(dense, ["x"], task_states={**states, "t0": obs})
