"""Counts α (Eq. 1–2): count_actions against a plain loop, named sums, priors, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel.datasets import synthetic_policy

CARD = {"f0": 3, "f1": 2, "f2": 4}


def loop_counts(codes: np.ndarray, optimal: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Eq. 1 written plainly: every optimal action of every state adds +1 at φ(s)."""
    out = np.zeros((*shape, optimal.shape[1]))
    for s in range(codes.shape[0]):
        for a in range(optimal.shape[1]):
            if optimal[s, a]:
                out[(*codes[s], a)] += 1
    return out


def test_count_actions_matches_loop_with_ties():
    obs, opt = synthetic_policy(500, CARD, ["f0", "f2"], n_actions=5, ties=0.4, seed=3)
    assert (opt.values.sum(axis=1) > 1).sum() > 100  # the data really has ties
    counts = bfs.count_actions(obs, opt)
    expected = loop_counts(obs.values, opt.values, tuple(CARD.values()))
    np.testing.assert_array_equal(counts.values, expected)
    assert counts.dims == ("f0", "f1", "f2", "action")
    assert counts.action.values.tolist() == ["a0", "a1", "a2", "a3", "a4"]
    assert counts.f2.values.tolist() == [0, 1, 2, 3]
    assert counts.attrs["n_policies"] == 1


def test_all_false_rows_are_not_counted():
    obs, opt = synthetic_policy(50, CARD, seed=1)
    mask = opt.values.copy()
    mask[::2] = False
    counts = bfs.count_actions(obs, mask)
    assert counts.sum() == mask.sum()
    np.testing.assert_array_equal(
        counts.values, loop_counts(obs.values, mask, tuple(CARD.values()))
    )


def test_count_actions_adds_into_counts_and_tasks():
    obs1, opt1 = synthetic_policy(200, CARD, seed=1)
    obs2, opt2 = synthetic_policy(300, CARD, seed=2)
    c1 = bfs.count_actions(obs1, opt1)
    both = bfs.count_actions(obs2, opt2, counts=c1)
    np.testing.assert_array_equal(both.values, c1.values + bfs.count_actions(obs2, opt2).values)
    assert both.attrs["n_policies"] == 2
    assert c1.attrs["n_policies"] == 1  # not modified in place

    t = bfs.count_actions(obs1, opt1, task="t1")
    assert t.dims[0] == "task" and t.task.values.tolist() == ["t1"]
    t = bfs.count_actions(obs2, opt2, counts=t, task="t2")
    t = bfs.count_actions(obs2, opt2, counts=t, task="t2")
    assert t.task.values.tolist() == ["t1", "t2"]
    np.testing.assert_array_equal(t.sel(task="t1").values, c1.values)
    np.testing.assert_array_equal(
        t.sel(task="t2").values, 2 * bfs.count_actions(obs2, opt2).values
    )
    # state-level functions pool the tasks
    pooled = bfs.conditional_entropy(t)
    assert float(pooled) == pytest.approx(float(bfs.conditional_entropy(t.sum("task"))))


def test_labels_from_values_attrs_and_counts():
    obs, opt = synthetic_policy(100, {"x": 3}, seed=0, n_actions=2)
    # from attrs
    assert bfs.count_actions(obs, opt).x.values.tolist() == [0, 1, 2]
    named = obs.copy()
    named.attrs = {"values": {"x": ["lo", "mid", "hi"]}}
    c = bfs.count_actions(named, opt)
    assert c.x.values.tolist() == ["lo", "mid", "hi"]
    # values= wins over attrs
    c2 = bfs.count_actions(named, opt, values={"x": ["a", "b", "c"]})
    assert c2.x.values.tolist() == ["a", "b", "c"]
    # codes 0..max without any labels
    bare = obs.copy()
    bare.attrs = {}
    assert bfs.count_actions(bare, opt).x.values.tolist() == list(range(int(obs.max()) + 1))
    # counts with labels in another order: each count lands at its label, not its position
    target = bfs.empty_counts({"x": ["hi", "lo", "mid"]}, ["a0", "a1"])
    c3 = bfs.count_actions(named, opt, counts=target)
    xr.testing.assert_equal(c3.sel(x=["lo", "mid", "hi"]).drop_attrs(), c.drop_attrs())


def test_empty_counts():
    c = bfs.empty_counts({"PosMM": ["free", "wall"], "Items": [0, 1, 2]}, ["N", "S"])
    assert c.dims == ("PosMM", "Items", "action") and c.shape == (2, 3, 2)
    assert float(c.sum()) == 0.0
    with pytest.raises(ValueError, match="values\\['PosMM'\\] is empty"):
        bfs.empty_counts({"PosMM": []}, ["N"])
    with pytest.raises(ValueError, match="repeated labels"):
        bfs.empty_counts({"PosMM": ["a", "a"]}, ["N"])
    with pytest.raises(ValueError, match="reserved"):
        bfs.empty_counts({"state": [0, 1]}, ["N"])
    with pytest.raises(TypeError, match="values must map"):
        bfs.empty_counts([("a", [0])], ["N"])
    with pytest.raises(TypeError, match="not the string 'NS'"):
        bfs.empty_counts({"PosMM": ["free"]}, "NS")


def test_marginalise_and_keep_are_named_sums():
    counts = bfs.count_actions(*synthetic_policy(300, CARD, seed=5))
    m = bfs.marginalise(counts, "f1")
    np.testing.assert_array_equal(m.values, counts.values.sum(axis=1))
    assert m.dims == ("f0", "f2", "action")
    k = bfs.keep(counts, ["f2"])
    np.testing.assert_array_equal(k.values, counts.values.sum(axis=(0, 1)))
    xr.testing.assert_equal(bfs.keep(counts, ["f2", "f0"]), bfs.marginalise(counts, ["f1"]))
    with pytest.raises(ValueError, match="unknown feature.*'nope'.*has features"):
        bfs.marginalise(counts, "nope")
    with pytest.raises(ValueError, match="unknown feature"):
        bfs.keep(counts, ["f0", "action"])


def test_action_prior_is_posterior_mean_and_uniform_where_empty():
    counts = bfs.empty_counts({"x": [0, 1, 2]}, ["a", "b", "c", "d"])
    counts[0] = [3, 1, 0, 0]
    counts[1] = [0, 0, 0, 2]
    theta = bfs.action_prior(counts)
    np.testing.assert_allclose(theta[0], [0.75, 0.25, 0, 0])
    np.testing.assert_allclose(theta[2], [0.25] * 4)
    theta = bfs.action_prior(counts, prior=1.0)
    np.testing.assert_allclose(theta[0], np.array([4, 2, 1, 1]) / 8)
    pseudo = np.array([2.0, 0.0, 1.0, 1.0])
    theta = bfs.action_prior(counts, prior=pseudo)
    np.testing.assert_allclose(theta[2], pseudo / 4)  # empty context: the normalised prior
    np.testing.assert_allclose(theta[1], np.array([2, 0, 1, 3]) / 6)
    np.testing.assert_allclose(theta.sum("action"), 1.0)


def test_prior_table_rows_match_lookup():
    obs, opt = synthetic_policy(400, CARD, seed=7)
    counts = bfs.count_actions(obs, opt)
    kept = bfs.keep(counts, ["f0", "f2"])  # a marginalised prior: obs has f1 extra
    table = bfs.prior_table(kept, obs, prior=0.1)
    theta = bfs.action_prior(kept, prior=0.1)
    assert table.shape == (400, 4)
    for s in range(400):
        f0, _, f2 = obs.values[s]
        np.testing.assert_allclose(table[s], theta.values[f0, f2])
    np.testing.assert_allclose(table.sum(axis=1), 1.0)
    # no features at all: the pooled prior in every row
    flat = bfs.prior_table(bfs.marginalise(counts, ["f0", "f1", "f2"]), obs)
    np.testing.assert_allclose(
        flat, np.tile(counts.sum(["f0", "f1", "f2"]) / counts.sum(), (400, 1))
    )
    with pytest.raises(ValueError, match="observations lack feature"):
        bfs.prior_table(counts, obs.sel(feature=["f0", "f1"]))


@pytest.mark.parametrize(
    "values, match",
    [
        (np.nan, "NaN"),
        (np.inf, "infinite"),
        (-1.0, "negative"),
    ],
)
def test_bad_count_values(values, match):
    counts = bfs.count_actions(*synthetic_policy(50, CARD, seed=0))
    counts[0, 0, 0, 0] = values
    for fn in (
        bfs.marginalise,
        lambda c, _: bfs.conditional_entropy(c),
        lambda c, _: bfs.feature_importance(c),
        lambda c, _: bfs.action_prior(c),
    ):
        with pytest.raises(ValueError, match=match):
            fn(counts, "f0")


def test_bad_count_structure():
    counts = bfs.count_actions(*synthetic_policy(50, CARD, seed=0))
    with pytest.raises(ValueError, match="no 'action' dim"):
        bfs.conditional_entropy(counts.rename(action="act"))
    with pytest.raises(TypeError, match="DataArray"):
        bfs.conditional_entropy(counts.values)
    with pytest.raises(TypeError, match="real numbers"):
        bfs.conditional_entropy(counts.astype(str))


def test_count_actions_bad_input():
    obs, opt = synthetic_policy(60, CARD, seed=0)
    with pytest.raises(ValueError, match="60 states but observations has 59"):
        bfs.count_actions(obs.isel(state=slice(1, None)), opt.values)
    shifted = opt.assign_coords(state=opt.state.values + 1)
    with pytest.raises(ValueError, match="mismatched 'state' coords"):
        bfs.count_actions(obs, shifted)
    with pytest.raises(ValueError, match="dims \\('state', 'action'\\)"):
        bfs.count_actions(obs, opt.rename(action="act"))
    bad = obs.copy()
    bad[3, 1] = 7
    with pytest.raises(ValueError, match="code 7 of feature 'f1' at state index 3"):
        bfs.count_actions(bad, opt)
    with pytest.raises(TypeError, match="integer value codes"):
        bfs.count_actions(obs.astype(float), opt)
    with pytest.raises(ValueError, match="negative codes"):
        bfs.count_actions(obs - 1, opt)
    with pytest.raises(TypeError, match="boolean"):
        bfs.count_actions(obs, opt.values * 2.5)
    with pytest.raises(TypeError, match="values must map feature"):
        bfs.count_actions(obs, opt, values=[["a", "b", "c"]])
    with pytest.raises(ValueError, match="dims \\('state', 'feature'\\)"):
        bfs.count_actions(obs.rename(feature="feat"), opt)
    counts = bfs.count_actions(obs, opt)
    with pytest.raises(ValueError, match="select the observation features first"):
        bfs.count_actions(obs.sel(feature=["f0", "f1"]), opt, counts=counts)
    with pytest.raises(ValueError, match="has no 'task' dim"):
        bfs.count_actions(obs, opt, counts=counts, task="t")
    with pytest.raises(ValueError, match="pass task="):
        bfs.count_actions(obs, opt, counts=counts.expand_dims(task=["t"]))
    with pytest.raises(ValueError, match="optimal has 3 actions but counts has 4"):
        bfs.count_actions(obs, opt.values[:, :3], counts=counts)
    with pytest.raises(ValueError, match="prior must be >= 0"):
        bfs.action_prior(counts, prior=-0.5)
    with pytest.raises(ValueError, match="one entry per action"):
        bfs.action_prior(counts, prior=[1.0, 2.0])
