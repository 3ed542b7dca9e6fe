"""Planning and learning: value iteration against brute force, Q-learning, ε-QPAP sampling."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from bayes_featsel.domains import ACTIONS, FactoryDomain, parse_layout, sample_task
from bayes_featsel.rl import (
    QLearningResult,
    evaluate_greedy,
    greedy_policy,
    greedy_rollout,
    optimal_actions,
    q_learning,
    value_iteration,
)

TINY = """\
#######
#a...B#
#..#..#
#.##..#
#A...b#
#######
"""
ROOM = "#####\n#a..#\n#..A#\n#####\n"
CORRIDOR = "#######\n#aAb.B#\n#######\n"
N, S, E, W, PROCURE, ASSEMBLE = range(6)


@pytest.fixture(scope="module")
def tiny() -> FactoryDomain:
    return FactoryDomain(parse_layout(TINY), [0, 1])


def brute_force_value(domain: FactoryDomain, start: int, gamma: float) -> float:
    """Best discounted return over every loop-free action sequence that completes the task.

    Component status only moves forward and a loop costs reward and delay, so an optimal
    sequence never revisits a state: searching simple paths is exhaustive.
    """
    best = -np.inf

    def search(s: int, on_path: set[int], ret: float, disc: float) -> None:
        nonlocal best
        for a in range(domain.n_actions):
            s2 = int(domain.next_state[s, a])
            r = ret + disc * domain.reward[s, a]
            if domain.terminal[s2]:
                best = max(best, r)
            elif s2 not in on_path:
                on_path.add(s2)
                search(s2, on_path, r, disc * gamma)
                on_path.remove(s2)

    search(start, {start}, 0.0, 1.0)
    return best


# ----------------------------------------------------------------------- value iteration
@pytest.mark.parametrize(
    ("text", "components"), [(ROOM, [0]), (CORRIDOR, [0, 1])], ids=["room", "corridor"]
)
def test_value_iteration_equals_brute_force_search(text, components):
    domain = FactoryDomain(parse_layout(text), components)
    for gamma in (0.99, 0.9):
        Q = value_iteration(domain, gamma)
        V = Q.max("action").values
        for s in domain.start_states:
            assert V[s] == pytest.approx(brute_force_value(domain, int(s), gamma), abs=1e-9)


def test_value_iteration_greedy_policy_completes_every_start():
    domain = sample_task(7)  # default 15x15, 4 components
    Q = value_iteration(domain)
    ev = evaluate_greedy(domain, Q)
    assert ev.completed.all()
    V = Q.max("action").values
    np.testing.assert_allclose(ev.discounted, V[domain.start_states], atol=1e-8)
    # every episode earns 4 Procure + 4 Assemble (+10 each) and the completion bonus
    assert (ev.returns == 180 - ev.steps + 8).all()
    assert Q.dims == ("state", "action") and Q["action"].values.tolist() == list(ACTIONS)
    assert (Q.values[domain.terminal] == 0).all()


def test_value_iteration_rejects_bad_arguments(tiny):
    with pytest.raises(ValueError, match="gamma"):
        value_iteration(tiny, 1.0)
    with pytest.raises(TypeError, match="domain"):
        value_iteration(object())
    with pytest.warns(RuntimeWarning, match="sweeps"):
        value_iteration(tiny, max_iter=2)


# ----------------------------------------------------------------------- optimal actions
def test_optimal_actions_keeps_ties_and_blanks_terminal_states():
    domain = FactoryDomain(parse_layout(ROOM), [0])
    Q = value_iteration(domain)
    opt = optimal_actions(Q)
    assert opt.dims == ("state", "action") and opt.dtype == bool
    assert opt["action"].values.tolist() == list(ACTIONS)
    # procured at the top-left: E and S reach the assembly point equally fast
    s = domain.state_index(1, 1, [1])
    assert opt.values[s].tolist() == [False, True, True, False, False, False]
    assert opt.values[domain.state_index(1, 1, [0]), PROCURE]
    assert not opt.values[domain.terminal].any()
    assert opt.values[~domain.terminal].any(axis=1).all()
    # a plain array needs terminal= to blank the terminal rows
    plain = optimal_actions(Q.values)
    assert plain.values[domain.terminal].all()  # all tie at 0
    assert plain["action"].values.tolist() == list(range(6))
    again = optimal_actions(Q.values, terminal=domain.terminal, actions=list(ACTIONS))
    xr.testing.assert_equal(again, opt)
    loose = optimal_actions(Q, atol=1e3)
    assert loose.values[~domain.terminal].all()


def test_optimal_actions_rejects_bad_input():
    with pytest.raises(ValueError, match="2-d"):
        optimal_actions(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        optimal_actions(np.full((2, 2), np.nan))
    with pytest.raises(ValueError, match="terminal"):
        optimal_actions(np.zeros((2, 2)), terminal=np.zeros(3, bool))
    with pytest.raises(ValueError, match="dims"):
        optimal_actions(xr.DataArray(np.zeros((2, 2)), dims=("s", "a")))
    with pytest.raises(ValueError, match="atol"):
        optimal_actions(np.zeros((2, 2)), atol=-1)


def test_greedy_rollout_matches_evaluate_greedy(tiny):
    Q = value_iteration(tiny)
    ev = evaluate_greedy(tiny, Q)
    for i, s in enumerate(tiny.start_states):
        tr = greedy_rollout(tiny, Q, int(s))
        assert tr.completed and tr.ret == ev.returns[i] and len(tr.actions) == ev.steps[i]
        assert tr.actions == greedy_policy(Q)[tr.states[:-1]].tolist()
        assert ev.visited[tr.states[:-1]].all()
    # a policy that loops is stopped and reported as not completed
    looping = np.zeros(Q.shape)
    looping[:, E] = 1.0
    assert not evaluate_greedy(tiny, looping).completed.any()


# -------------------------------------------------------------------------- Q-learning
def test_q_learning_with_the_papers_settings_reaches_the_value_iteration_return(tiny):
    best = evaluate_greedy(tiny, value_iteration(tiny))
    for seed in range(3):
        result = q_learning(tiny, 1000, seed=seed)  # ε = 0.9, α^Q = 0.5, γ = 0.99, ×0.99
        assert isinstance(result, QLearningResult)
        learned = evaluate_greedy(tiny, result.Q)
        assert learned.completed.all()
        assert learned.returns.mean() >= 0.99 * best.returns.mean()
        assert result.returns[-100:].mean() == pytest.approx(best.returns.mean(), rel=0.02)
        assert result.returns[:10].mean() < 0  # the start is random exploration


def test_q_learning_with_fixed_exploration_finds_the_optimal_policy(tiny):
    best = evaluate_greedy(tiny, value_iteration(tiny))
    for seed in range(3):
        result = q_learning(
            tiny, 1500, epsilon=0.5, epsilon_decay=1.0, learning_rate_decay=1.0, seed=seed
        )
        learned = evaluate_greedy(tiny, result.Q)
        np.testing.assert_allclose(learned.discounted, best.discounted, atol=1e-9)


def test_q_learning_result_shapes_and_bookkeeping(tiny):
    result = q_learning(tiny, 50, max_steps=30, seed=1)
    assert result.returns.shape == result.steps.shape == (50,)
    assert result.steps.max() <= 30 and result.steps.min() >= 1
    assert result.updated.shape == (tiny.n_states,) and result.updated.dtype == bool
    touched = (result.Q.values != 0).any(axis=1)
    assert not (touched & ~result.updated).any()
    assert not result.updated[tiny.terminal].any()
    assert (result.Q.values[tiny.terminal] == 0).all()
    assert result.Q.attrs["method"] == "epsilon-greedy"
    assert q_learning(tiny, 0, seed=1).returns.shape == (0,)
    frozen = q_learning(tiny, 20, learning_rate=0.0, seed=1)
    assert (frozen.Q.values == 0).all() and frozen.updated.any()


def test_q_learning_is_seeded(tiny):
    a = q_learning(tiny, 40, seed=3)
    b = q_learning(tiny, 40, seed=np.random.default_rng(3))
    np.testing.assert_array_equal(a.Q.values, b.Q.values)
    np.testing.assert_array_equal(a.returns, b.returns)
    np.testing.assert_array_equal(a.updated, b.updated)
    c = q_learning(tiny, 40, seed=4)
    assert not np.array_equal(a.returns, c.returns)


def test_episode_returns_are_undiscounted_reward_sums():
    # one row without a border: N always collides (-100), Assemble always fails (-10), and
    # neither moves the robot, so the return counts how often each was drawn
    domain = FactoryDomain(parse_layout("a.A\n"), [0])
    theta = np.zeros((domain.n_states, 6))
    theta[:, N] = 0.3
    theta[:, ASSEMBLE] = 0.7
    steps = 500
    result = q_learning(
        domain, 40, prior=theta, epsilon=1.0, epsilon_decay=1.0, max_steps=steps, seed=0
    )
    assert (result.steps == steps).all()
    n_north = (-result.returns - 10 * steps) / 90
    np.testing.assert_allclose(n_north, np.round(n_north))  # integer counts: exact sums
    share = n_north.sum() / (40 * steps)
    assert share == pytest.approx(0.3, abs=4 * np.sqrt(0.3 * 0.7 / (40 * steps)))
    assert result.Q.attrs["method"] == "epsilon-QPAP"
    # only the actions of non-zero θ are ever tried
    assert (result.Q.values[:, [S, E, W, PROCURE]] == 0).all()
    assert (result.Q.values[result.updated][:, [N, ASSEMBLE]] < 0).all()


def test_prior_exploration_takes_only_actions_with_mass(tiny):
    theta = np.zeros((tiny.n_states, 6))
    theta[:, [E, W]] = 0.5
    result = q_learning(tiny, 30, prior=theta, epsilon=1.0, epsilon_decay=1.0, seed=2)
    assert (result.Q.values[:, [N, S, PROCURE, ASSEMBLE]] == 0).all()
    assert (result.Q.values[result.updated][:, [E, W]] != 0).any(axis=0).all()


def test_q_learning_rejects_bad_arguments(tiny):
    good = np.full((tiny.n_states, 6), 1 / 6)
    with pytest.raises(ValueError, match="prior"):
        q_learning(tiny, 5, prior=good[:-1])
    with pytest.raises(ValueError, match="summing to 1"):
        q_learning(tiny, 5, prior=good * 2)
    with pytest.raises(ValueError, match="prior"):
        q_learning(tiny, 5, prior=good - 1)
    with pytest.raises(ValueError, match="epsilon"):
        q_learning(tiny, 5, epsilon=1.5)
    with pytest.raises(ValueError, match="learning_rate"):
        q_learning(tiny, 5, learning_rate=-0.1)
    with pytest.raises(TypeError, match="alpha"):
        q_learning(tiny, 5, alpha=0.5)
    with pytest.raises(TypeError, match="episodes"):
        q_learning(tiny, 5.0)
    with pytest.raises(ValueError, match="max_steps"):
        q_learning(tiny, 5, max_steps=0)
    with pytest.raises(TypeError, match="seed"):
        q_learning(tiny, 5, seed="a")
    with pytest.raises(ValueError, match="q_init"):
        q_learning(tiny, 5, q_init=np.zeros(3))


def test_kernel_generator_gives_uniforms():
    from bayes_featsel._kernels.rl import uniforms

    u = uniforms(12345, 200_000)
    assert u.min() >= 0.0 and u.max() < 1.0
    # equal-width bins: chi-square with 19 degrees of freedom, far below its 0.1 % point
    counts = np.bincount((u * 20).astype(int), minlength=20)
    chi2 = ((counts - 10_000) ** 2 / 10_000).sum()
    assert chi2 < 43.8
    assert abs(np.corrcoef(u[:-1], u[1:])[0, 1]) < 0.01
    np.testing.assert_array_equal(uniforms(12345, 10), u[:10])
    assert not np.array_equal(uniforms(12346, 10), u[:10])
