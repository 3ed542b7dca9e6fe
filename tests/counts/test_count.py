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


def test_counting_nothing_warns():
    obs, opt = synthetic_policy(50, CARD, seed=1)
    with pytest.warns(UserWarning, match="optimal has no True entry"):
        nothing = bfs.count_actions(obs, np.zeros(opt.shape, dtype=bool))
    assert nothing.shape == (*CARD.values(), opt.sizes["action"]) and nothing.sum() == 0
    with pytest.warns(UserWarning, match="observations has no states"):
        empty = bfs.count_actions(obs.isel(state=slice(0, 0)), opt.isel(state=slice(0, 0)))
    assert empty.sum() == 0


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
    with pytest.warns(UserWarning, match=r"no value labels for feature\(s\) \['x'\]"):
        guessed = bfs.count_actions(bare, opt)
    assert guessed.x.values.tolist() == list(range(int(obs.max()) + 1))
    # declared labels (values= or labelled counts=) silence the warning: the suite errors on it
    bfs.count_actions(bare, opt, values={"x": [0, 1, 2]})
    bfs.count_actions(bare, opt, counts=bfs.empty_counts({"x": [0, 1, 2]}, ["a0", "a1"]))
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


# ------------------------------------------------------------------------------ bad input
# One row per bad input: the exception type and a message that names the argument at fault.


@pytest.fixture(scope="module")
def policy() -> tuple[xr.DataArray, xr.DataArray]:
    """Observations and optimal actions of 60 states (the inputs the rows below spoil)."""
    return synthetic_policy(60, CARD, seed=0)


@pytest.fixture(scope="module")
def good_counts(policy) -> xr.DataArray:
    return bfs.count_actions(*policy)


#: A value no count may hold, and what the error says of it.
BAD_COUNT_VALUES = [
    pytest.param(np.nan, r"counts.*NaN", id="nan"),
    pytest.param(np.inf, r"counts.*infinite", id="inf"),
    pytest.param(-1.0, r"counts.*negative", id="negative"),
]
#: Every public function that reads counts checks them.
COUNT_READERS = [
    pytest.param(lambda c: bfs.marginalise(c, "f0"), id="marginalise"),
    pytest.param(bfs.conditional_entropy, id="conditional_entropy"),
    pytest.param(bfs.feature_importance, id="feature_importance"),
    pytest.param(bfs.action_prior, id="action_prior"),
]


@pytest.mark.parametrize("reader", COUNT_READERS)
@pytest.mark.parametrize(("value", "match"), BAD_COUNT_VALUES)
def test_bad_count_values(good_counts, reader, value, match):
    counts = good_counts.copy()
    counts[0, 0, 0, 0] = value
    with pytest.raises(ValueError, match=match):
        reader(counts)


#: (exception, match, counts → the bad counts passed to conditional_entropy)
BAD_COUNT_STRUCTURE = [
    pytest.param(
        ValueError, r"counts has no 'action' dim", lambda c: c.rename(action="act"),
        id="no-action-dim",
    ),
    pytest.param(
        TypeError, r"counts must be an xarray\.DataArray", lambda c: c.values, id="ndarray"
    ),
    pytest.param(
        TypeError, r"counts must hold real numbers", lambda c: c.astype(str), id="strings"
    ),
]  # fmt: skip


@pytest.mark.parametrize(("error", "match", "spoil"), BAD_COUNT_STRUCTURE)
def test_bad_count_structure(good_counts, error, match, spoil):
    bad = spoil(good_counts)
    with pytest.raises(error, match=match):
        bfs.conditional_entropy(bad)


def _with_code(obs: xr.DataArray, state: int, feature: int, code: int) -> xr.DataArray:
    bad = obs.copy()
    bad[state, feature] = code
    return bad


#: (exception, match, (observations, optimal, counts) → the bad call)
BAD_COUNT_ACTIONS = [
    pytest.param(
        ValueError, r"optimal has 60 states but observations has 59",
        lambda obs, opt, c: bfs.count_actions(obs.isel(state=slice(1, None)), opt.values),
        id="fewer-observed-states",
    ),
    pytest.param(
        ValueError, r"optimal and observations have mismatched 'state' coords",
        lambda obs, opt, c: bfs.count_actions(
            obs, opt.assign_coords(state=opt.state.values + 1)
        ),
        id="shifted-state-coords",
    ),
    pytest.param(
        ValueError, r"optimal must have dims \('state', 'action'\)",
        lambda obs, opt, c: bfs.count_actions(obs, opt.rename(action="act")),
        id="optimal-dims",
    ),
    pytest.param(
        ValueError, r"observations.*code 7 of feature 'f1' at state index 3",
        lambda obs, opt, c: bfs.count_actions(_with_code(obs, 3, 1, 7), opt),
        id="code-out-of-range",
    ),
    pytest.param(
        TypeError, r"observations must hold integer value codes",
        lambda obs, opt, c: bfs.count_actions(obs.astype(float), opt),
        id="float-codes",
    ),
    pytest.param(
        ValueError, r"observations.*negative codes",
        lambda obs, opt, c: bfs.count_actions(obs - 1, opt),
        id="negative-codes",
    ),
    pytest.param(
        TypeError, r"optimal must be boolean",
        lambda obs, opt, c: bfs.count_actions(obs, opt.values * 2.5),
        id="optimal-not-boolean",
    ),
    pytest.param(
        TypeError, r"values must map feature",
        lambda obs, opt, c: bfs.count_actions(obs, opt, values=[["a", "b", "c"]]),
        id="values-not-a-mapping",
    ),
    pytest.param(
        ValueError, r"observations must have dims \('state', 'feature'\)",
        lambda obs, opt, c: bfs.count_actions(obs.rename(feature="feat"), opt),
        id="observations-dims",
    ),
    pytest.param(
        ValueError, r"counts has features .* but observations has .*; "
        r"select the observation features first",
        lambda obs, opt, c: bfs.count_actions(obs.sel(feature=["f0", "f1"]), opt, counts=c),
        id="fewer-features-than-counts",
    ),
    pytest.param(
        ValueError, r"task=.*counts has no 'task' dim",
        lambda obs, opt, c: bfs.count_actions(obs, opt, counts=c, task="t"),
        id="task-without-task-dim",
    ),
    pytest.param(
        ValueError, r"counts has a 'task' dim.*pass task=",
        lambda obs, opt, c: bfs.count_actions(obs, opt, counts=c.expand_dims(task=["t"])),
        id="task-dim-without-task",
    ),
    pytest.param(
        ValueError, r"optimal has 3 actions but counts has 4",
        lambda obs, opt, c: bfs.count_actions(obs, opt.values[:, :3], counts=c),
        id="fewer-actions-than-counts",
    ),
    pytest.param(
        ValueError, r"prior must be >= 0",
        lambda obs, opt, c: bfs.action_prior(c, prior=-0.5),
        id="negative-prior",
    ),
    pytest.param(
        ValueError, r"prior must .*one entry per action",
        lambda obs, opt, c: bfs.action_prior(c, prior=[1.0, 2.0]),
        id="prior-of-wrong-length",
    ),
]  # fmt: skip


@pytest.mark.parametrize(("error", "match", "call"), BAD_COUNT_ACTIONS)
def test_count_actions_bad_input(policy, good_counts, error, match, call):
    obs, opt = policy
    with pytest.raises(error, match=match):
        call(obs, opt, good_counts)
