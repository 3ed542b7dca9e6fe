"""From tasks' policies to counts, and back to priors for ε-QPAP (the paper's Figure 2 effect)."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from bayes_featsel.counts import count_actions
from bayes_featsel.domains.factory import (
    ACTIONS,
    FEATURE_SETS,
    FEATURES,
    FactoryDomain,
    parse_layout,
    sample_task,
    sample_tasks,
)
from bayes_featsel.multitask import (
    SolvedTask,
    feature_list,
    learn_task,
    policy_counts,
    solve_task,
    task_prior,
)
from bayes_featsel.rl import (
    QLearningResult,
    evaluate_greedy,
    optimal_actions,
    q_learning,
    value_iteration,
)


@pytest.fixture(scope="module")
def solved(small_task) -> list[SolvedTask]:
    return [solve_task(d) for d in sample_tasks(3, 0, **small_task)]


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


def test_q_learned_policies_count_only_where_updated(small_layout):
    domain = FactoryDomain(parse_layout(small_layout), [0, 2])
    result = q_learning(domain, 3, max_steps=40, seed=1)
    assert 0 < result.updated.sum() < (~domain.terminal).sum()
    counts = policy_counts(SolvedTask.from_qlearning(domain, result), "phi4")
    # each updated state's arg-max set over the actions it tried (untried ones hold q_init)
    q, tried = result.q_values, result.tried
    best = np.where(tried, q, -np.inf).max(axis=1, keepdims=True)
    opt = tried & (q >= best - 1e-6)
    assert not opt[~result.updated].any()
    assert counts.sum().item() == opt.sum()
    # counting untried actions (their q_init 0 beats the tried, negative ones) counts more
    untried_counted = optimal_actions(result.Q).values & result.updated[:, None]
    assert untried_counted.sum() > opt.sum()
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
    prior_means, uniform_means = [], []
    for seed in range(5):
        task = sample_task(1000 + seed)
        with_prior = learn_task(task, 10, counts=counts, seed=seed)
        uniform = learn_task(task, 10, seed=seed)
        assert uniform.returns.mean() < 0  # random exploration collides and fails a lot
        # the prior's mean return is strictly greater on every task (same seed)
        assert with_prior.returns.mean() > uniform.returns.mean()
        assert with_prior.Q.attrs["method"] == "epsilon-QPAP"
        prior_means.append(with_prior.returns.mean())
        uniform_means.append(uniform.returns.mean())
    # and over the tasks it loses well under 60 % of what uniform exploration loses
    # (about a third here)
    assert np.mean(prior_means) > 0.6 * np.mean(uniform_means)


def test_task_prior_is_a_theta_table_and_none_means_uniform(solved, small_task):
    counts = policy_counts(solved, "phi2")
    domain = sample_task(5, **small_task)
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
    with pytest.raises(ValueError, match="ties"):
        policy_counts(solved, ties="some")


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"episodes": 5}, "episodes"),
        ({"seed": 3}, "seed"),
        ({"epsilon": 0.3}, "epsilon"),
        ({"episodes": 5, "epsilon": 0.3, "seed": 1}, r"\['episodes', 'seed', 'epsilon'\]"),
    ],
)
def test_optimal_counts_reject_q_learning_options(solved, options, named):
    domain = solved[0].domain
    with pytest.raises(ValueError, match=rf"{named}.*policy='qlearning' only"):
        policy_counts(domain, "phi1", **options)
    with pytest.raises(ValueError, match="qlearning"):
        policy_counts(solved, "phi1", policy="optimal", **options)


def test_task_prior_takes_sparse_counts_and_fitted_priors(solved):
    import bayes_featsel as bfs

    counts = policy_counts(solved, "phi4")
    domain = solved[0].domain
    dense = task_prior(counts, domain, prior=0.5)
    sparse = policy_counts(solved, "phi4", sparse=True)
    np.testing.assert_array_equal(task_prior(sparse, domain, prior=0.5), dense)
    # actions in another order: the columns still follow domain.actions
    shuffled = counts.isel(action=[5, 4, 3, 2, 1, 0])
    reordered = bfs.SparseCounts.from_dataarray(shuffled)
    np.testing.assert_array_equal(task_prior(reordered, domain, prior=0.5), dense)
    pooled = bfs.pooled_prior(counts)
    np.testing.assert_array_equal(task_prior(pooled, domain), pooled.table(domain.observations))
    with pytest.raises(TypeError, match="count tensor"):
        task_prior(counts.values, domain)


def test_task_prior_names_counts_with_other_actions(solved):
    counts = policy_counts(solved, "phi2")
    domain = solved[0].domain
    with pytest.raises(ValueError, match=r"counts must have the domain's actions.*'Procure'"):
        task_prior(counts.isel(action=[0, 1, 2, 3, 5]), domain)  # no Procure
    extra = xr.concat(
        [counts, counts.isel(action=[0]).assign_coords(action=["Wait"])], dim="action"
    )
    with pytest.raises(ValueError, match="counts must have the domain's actions"):
        task_prior(extra, domain)
    with pytest.raises(ValueError, match="counts must have the domain's actions"):
        task_prior(counts.assign_coords(action=list("NSEWPA")), domain)
    with pytest.raises(TypeError, match="counts"):
        task_prior(counts.values, domain)
    with pytest.raises(ValueError, match="counts"):
        task_prior(-counts, domain)


def test_feature_list_keeps_the_domain_order():
    assert feature_list(None) == list(FEATURES)
    assert feature_list("phi3") == FEATURE_SETS["phi3"]
    assert feature_list(["Items", "PosMM", "PosUL"]) == ["PosUL", "PosMM", "Items"]
    with pytest.raises(ValueError, match="feature_set"):
        feature_list("phi5", "feature_set")
    with pytest.raises(ValueError, match="distinct"):
        feature_list(["PosMM", "PosMM"])
    with pytest.raises(ValueError, match="features"):
        feature_list([])
    with pytest.raises(TypeError, match="features"):
        feature_list(3)


def test_custom_feature_sets_count_in_the_domain_order(solved):
    counts = policy_counts(solved, ["Items", "PosMM"])
    assert counts.dims == ("PosMM", "Items", "action")
    xr.testing.assert_equal(counts.drop_attrs(), policy_counts(solved, "phi1").drop_attrs())


def test_q_learned_optimal_counts_only_tried_actions(small_layout):
    """A state with one tried (negative) action and untried ones counts only the tried one."""
    domain = FactoryDomain(parse_layout(small_layout), [0, 2])
    n = domain.n_states
    q = np.zeros((n, 6))
    tried = np.zeros((n, 6), dtype=bool)
    s0, s1, s2, s3 = (int(s) for s in domain.start_states[:4])
    tried[s0, 2], q[s0, 2] = True, -1.0  # one tried action, worse than the untried 0s
    tried[s1, [0, 1]], q[s1, [0, 1]] = True, [-5.0, -1.0]
    tried[s2, [3, 4]], q[s2, [3, 4]] = True, [-2.0, -2.0]  # a tie among the tried
    q[s3, 1] = 7.0  # changed by hand but never tried: not counted
    result = QLearningResult(
        q_values=q,
        returns=np.zeros(1),
        steps=np.zeros(1, dtype=np.int64),
        updated=tried.any(axis=1),
        tried=tried,
        terminal=domain.terminal,
        actions=domain.actions,
    )
    task = SolvedTask.from_qlearning(domain, result)
    opt = task.optimal().values
    assert opt[s0].tolist() == [False, False, True, False, False, False]
    assert opt[s1].tolist() == [False, True, False, False, False, False]
    assert opt[s2].tolist() == [False, False, False, True, True, False]
    assert not opt[s3].any()
    assert opt.sum() == 4  # nothing anywhere else: no state there tried anything
    first = task.optimal(ties="first").values
    assert first[s2].tolist() == [False, False, False, True, False, False]
    assert first.sum() == 3
    counts = policy_counts(task, "phi1")
    assert counts.sum().item() == 4
    assert counts.sel(action="E").sum().item() == 1  # s0's only tried action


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


class RenamedTask:
    """A task of another 'domain': the Domain protocol's attributes only, own feature names."""

    def __init__(self, domain, names):
        for name in ("next_state", "reward", "terminal", "start_states", "actions"):
            setattr(self, name, getattr(domain, name))
        obs = domain.observations
        rename = dict(zip(FEATURES, names, strict=True))
        self.observations = obs.assign_coords(feature=names).assign_attrs(
            values={rename[f]: v for f, v in obs.attrs["values"].items()}
        )


def test_any_domain_is_solved_and_counted_by_its_protocol(small_task):
    tasks = sample_tasks(2, 3, **small_task)
    names = [f"cell{i}" for i in range(9)] + ["stage"]
    plain = [RenamedTask(d, names) for d in tasks]
    assert not isinstance(plain[0], FactoryDomain)
    counts = policy_counts(plain, ["stage", "cell4"])
    assert counts.dims == ("cell4", "stage", "action")  # in the domain's order
    expected = policy_counts(tasks, "phi1")
    np.testing.assert_array_equal(counts.values, expected.values)
    assert policy_counts(plain, None).dims == (*names, "action")  # None: all its features
    xr.testing.assert_identical(solve_task(plain[0]).Q, solve_task(tasks[0]).Q)
    theta = task_prior(expected, tasks[1])
    np.testing.assert_array_equal(task_prior(counts, plain[1]), theta)
    learned = learn_task(plain[1], 3, counts=counts, seed=0)
    np.testing.assert_array_equal(
        learned.returns, learn_task(tasks[1], 3, counts=expected, seed=0).returns
    )
    from bayes_featsel.multitask import counts_and_states

    per_task, states = counts_and_states(plain, ["cell4"], sparse=False)
    assert per_task.dims == ("task", "cell4", "action") and list(states) == [0, 1]
    with pytest.raises(ValueError, match="feature set of the factory domain"):
        policy_counts(plain, "phi1")
    with pytest.raises(ValueError, match="distinct features of"):
        policy_counts(plain, ["PosMM"])


def test_non_domains_are_refused_naming_the_missing_attributes(small_task):
    domain = sample_task(0, **small_task)
    with pytest.raises(TypeError, match=r"must be a Domain.*without \['start_states'"):
        solve_task(type("T", (), {"next_state": 0, "reward": 0, "terminal": 0})())
    with pytest.raises(TypeError, match=r"tasks\[1\] must be a Domain"):
        policy_counts([domain, "task"], "phi1")
    with pytest.raises(TypeError, match="must be a Domain"):
        task_prior(policy_counts(domain, "phi1"), object())
