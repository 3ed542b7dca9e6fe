"""From tasks' policies to counts, and back to priors for ε-QPAP (the paper's Figure 2 effect)."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from bayes_featsel.counts import count_actions
from bayes_featsel.domains import (
    ACTIONS,
    FEATURE_SETS,
    FEATURES,
    FactoryDomain,
    parse_layout,
    sample_task,
    sample_tasks,
)
from bayes_featsel.multitask import SolvedTask, learn_task, policy_counts, solve_task, task_prior
from bayes_featsel.rl import evaluate_greedy, optimal_actions, q_learning, value_iteration

SMALL = """\
#######
#a.#.B#
#..b..#
#A...c#
#.#C.##
#######
"""


@pytest.fixture(scope="module")
def solved() -> list[SolvedTask]:
    return [solve_task(d) for d in sample_tasks(3, 0, shape=(10, 10), n_components=3)]


def test_counts_are_the_optimal_sets_of_all_non_terminal_states(solved):
    counts = policy_counts(solved, "phi2")
    assert counts.dims == (*FEATURE_SETS["phi2"], "action")
    assert counts["action"].values.tolist() == list(ACTIONS)
    assert counts.attrs["n_policies"] == 3
    total = 0
    manual = None
    for task in solved:
        opt = optimal_actions(value_iteration(task.domain), terminal=task.domain.terminal)
        total += int(opt.values.sum())
        obs = task.domain.observations.sel(feature=FEATURE_SETS["phi2"])
        manual = count_actions(obs, opt, counts=manual)
    assert counts.sum().item() == total
    xr.testing.assert_equal(counts.drop_attrs(), manual.drop_attrs())
    # a wall to the north: moving N is never optimal
    assert counts.sel(PosUM="wall", action="N").sum().item() == 0
    assert counts.sel(PosUM="free", action="N").sum().item() > 0


@pytest.mark.parametrize("name", list(FEATURE_SETS))
def test_every_feature_set_gives_a_count_tensor_of_its_features(solved, name):
    counts = policy_counts(solved[:1], name)
    assert list(counts.dims[:-1]) == FEATURE_SETS[name]
    assert counts.sum().item() == optimal_actions(solved[0].Q).values.sum()
    # marginalising φ4 down to a subset equals counting the subset directly
    if name != "phi4":
        full = policy_counts(solved[:1], "phi4")
        drop = [f for f in FEATURES if f not in FEATURE_SETS[name]]
        xr.testing.assert_equal(full.sum(drop).drop_attrs(), counts.drop_attrs())


def test_visited_counting_is_a_subset_of_all_states(solved):
    every = policy_counts(solved, "phi3")
    visited = policy_counts(solved, "phi3", states="visited")
    assert (visited <= every).all() and 0 < visited.sum() < every.sum()
    expected = 0
    for task in solved:
        ev = evaluate_greedy(task.domain, task.Q)
        expected += int(optimal_actions(task.Q).values[ev.visited].sum())
    assert visited.sum().item() == expected
    assert visited.attrs["states"] == "visited"


def test_q_learned_policies_count_only_where_updated():
    domain = FactoryDomain(parse_layout(SMALL), [0, 2])
    result = q_learning(domain, 3, max_steps=40, seed=1)
    assert 0 < result.updated.sum() < (~domain.terminal).sum()
    counts = policy_counts(SolvedTask.from_qlearning(domain, result), "phi4")
    opt = optimal_actions(result.Q).values & result.updated[:, None]
    assert counts.sum().item() == opt.sum()
    # solving inside the call with the same generator gives the same counts
    again = policy_counts(domain, "phi4", policy="qlearning", episodes=3, max_steps=40, seed=1)
    xr.testing.assert_equal(again.drop_attrs(), counts.drop_attrs())


def test_counts_accumulate_and_carry_task_labels(solved):
    both = policy_counts(solved, "phi1")
    step = policy_counts(solved[2:], "phi1", counts=policy_counts(solved[:2], "phi1"))
    xr.testing.assert_allclose(both.drop_attrs(), step.drop_attrs())
    assert step.attrs["n_policies"] == 3
    per_task = policy_counts(solved, "phi1", task=["t0", "t1", "t2"])
    assert per_task.dims[0] == "task" and per_task.sizes["task"] == 3
    xr.testing.assert_allclose(per_task.sum("task").drop_attrs(), both.drop_attrs())


def test_prior_from_other_tasks_beats_uniform_exploration():
    """The paper's Figure 2 effect at small scale: φ2 priors from 10 tasks' optimal policies."""
    counts = policy_counts(sample_tasks(10, 0), "phi2")
    for seed in range(5):
        task = sample_task(1000 + seed)
        with_prior = learn_task(task, 10, counts=counts, seed=seed)
        uniform = learn_task(task, 10, seed=seed)
        assert with_prior.returns.mean() > 2 * uniform.returns.mean()  # both are negative
        assert with_prior.Q.attrs["method"] == "epsilon-QPAP"


def test_task_prior_is_a_theta_table_and_none_means_uniform(solved):
    counts = policy_counts(solved, "phi2")
    domain = sample_task(5, shape=(10, 10), n_components=3)
    theta = task_prior(counts, domain)
    assert theta.shape == (domain.n_states, 6)
    np.testing.assert_allclose(theta.sum(1), 1.0)
    # moving into a wall is never optimal: θ(N) = 0 under a wall to the north, except in
    # contexts no training state had (uniform, 1/6)
    wall_north = domain.observations.sel(feature="PosUM").values == 1
    assert set(np.unique(theta[wall_north, 0]).round(12)) <= {0.0, round(1 / 6, 12)}
    assert (theta[wall_north, 0] == 0).mean() > 0.3
    assert theta[~wall_north, 0].mean() > 2 * theta[wall_north, 0].mean()
    assert task_prior(None, domain) is None
    plain = learn_task(domain, 5, seed=3)
    direct = q_learning(domain, 5, seed=3)
    np.testing.assert_array_equal(plain.returns, direct.returns)
    reordered = counts.isel(action=[5, 4, 3, 2, 1, 0])
    np.testing.assert_allclose(task_prior(reordered, domain), theta)


def test_tasks_with_other_items_definitions_mix_only_without_items(solved):
    domain = solved[0].domain
    other = FactoryDomain(domain.layout, domain.components, items="holding")
    mixed = policy_counts([domain, other], "phi2")
    xr.testing.assert_equal(
        mixed.drop_attrs(), (2 * policy_counts(solved[0], "phi2")).drop_attrs()
    )
    with pytest.raises(ValueError, match="Items"):
        policy_counts([domain, other], "phi1")


def test_bad_arguments_are_named(solved):
    domain = solved[0].domain
    with pytest.raises(ValueError, match="feature_set"):
        policy_counts(solved, "phi5")
    with pytest.raises(ValueError, match="feature_set"):
        policy_counts(solved, ["PosMM", "Nope"])
    with pytest.raises(ValueError, match="states"):
        policy_counts(solved, states="some")
    with pytest.raises(ValueError, match="policy"):
        policy_counts(domain, policy="sarsa")
    with pytest.raises(ValueError, match="episodes"):
        policy_counts(domain, policy="qlearning")
    with pytest.raises(ValueError, match="task"):
        policy_counts(solved, task=["a"])
    with pytest.raises(TypeError, match=r"tasks\[0\]"):
        policy_counts([object()])
    with pytest.raises(ValueError, match="tasks"):
        policy_counts([])
    with pytest.raises(ValueError, match="qlearning"):
        solve_task(domain, episodes=5)


def test_first_tie_only_keeps_one_action_per_counted_state(solved):
    task = solved[0]
    every = task.optimal().values
    first = task.optimal(ties="first").values
    assert (every.sum(axis=1) > 1).any()  # the task has ties to break
    np.testing.assert_array_equal(first.sum(axis=1), (every.sum(axis=1) > 0).astype(int))
    rows = np.flatnonzero(every.any(axis=1))
    np.testing.assert_array_equal(first[rows].argmax(axis=1), every[rows].argmax(axis=1))
    assert not (first & ~every).any()
    counts = policy_counts(solved, "phi2", ties="first")
    assert float(counts.sum()) == sum(float(t.optimal().values.any(axis=1).sum()) for t in solved)
    with pytest.raises(ValueError, match="ties must be one of"):
        task.optimal(ties="some")
