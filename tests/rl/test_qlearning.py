"""Planning and learning: value iteration against brute force, Q-learning, ε-QPAP sampling."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr

from bayes_featsel.domains.factory import ACTIONS, FactoryDomain, parse_layout, sample_task
from bayes_featsel.rl import (
    QLearningResult,
    evaluate_greedy,
    greedy_policy,
    greedy_rollout,
    optimal_actions,
    q_learning,
    value_iteration,
)

ROOM = "#####\n#a..#\n#..A#\n#####\n"
CORRIDOR = "#######\n#aAb.B#\n#######\n"
N, S, E, W, PROCURE, ASSEMBLE = range(6)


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
        domain, 40, theta=theta, epsilon=1.0, epsilon_decay=1.0, max_steps=steps, seed=0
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
    result = q_learning(tiny, 30, theta=theta, epsilon=1.0, epsilon_decay=1.0, seed=2)
    assert (result.Q.values[:, [N, S, PROCURE, ASSEMBLE]] == 0).all()
    assert (result.Q.values[result.updated][:, [E, W]] != 0).any(axis=0).all()


def test_q_learning_rejects_bad_arguments(tiny):
    good = np.full((tiny.n_states, 6), 1 / 6)
    with pytest.raises(ValueError, match="theta"):
        q_learning(tiny, 5, theta=good[:-1])
    with pytest.raises(ValueError, match="summing to 1"):
        q_learning(tiny, 5, theta=good * 2)
    with pytest.raises(ValueError, match="theta"):
        q_learning(tiny, 5, theta=good - 1)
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




# ------------------------------------------------------------- tables checked for kernels
def chain(**overrides):
    """A hand-made domain: states 0 → 1 → 2 (terminal) with action 0, action 1 stays."""
    tables = {
        "next_state": np.array([[1, 0], [2, 1], [2, 2]]),
        "reward": np.array([[-1.0, -2.0], [10.0, -2.0], [0.0, 0.0]]),
        "terminal": np.array([False, False, True]),
        "start_states": np.array([0]),
        "actions": ("go", "stay"),
    }
    return SimpleNamespace(**{**tables, **overrides})


def test_hand_made_tables_plan_and_learn():
    domain = chain()
    Q = value_iteration(domain, 0.9)
    np.testing.assert_allclose(
        Q.values, [[-1 + 0.9 * 10, -2 + 0.9 * 8], [10, -2 + 0.9 * 10], [0, 0]]
    )
    result = q_learning(domain, 50, seed=0)
    assert evaluate_greedy(domain, result.Q).completed.all()
    assert result.Q["action"].values.tolist() == ["go", "stay"]


@pytest.mark.parametrize(
    ("overrides", "error", "match"),
    [
        (
            {"next_state": np.array([[1, 0], [3, 1], [2, 2]])},
            ValueError,
            r"next_state\[1, 0\] = 3",
        ),
        (
            {"next_state": np.array([[1, 0], [2, -1], [2, 2]])},
            ValueError,
            r"next_state\[1, 1\] = -1",
        ),
        ({"next_state": np.array([[1.0, 0], [2, 1], [2, 2]])}, TypeError, "next_state"),
        ({"next_state": np.zeros((3, 0), dtype=int)}, ValueError, "next_state"),
        ({"reward": np.zeros((3, 3))}, ValueError, "reward"),
        ({"reward": np.array([[np.nan, 0], [0, 0], [0, 0]])}, ValueError, "reward"),
        ({"reward": np.array([["a", "b"]] * 3)}, TypeError, "reward"),
        ({"terminal": np.array([False, True])}, ValueError, "terminal"),
        ({"terminal": np.array([0, 0, 1])}, TypeError, "terminal"),
    ],
)
def test_bad_tables_are_rejected_before_the_kernels(overrides, error, match):
    domain = chain(**overrides)
    with pytest.raises(error, match=match):
        value_iteration(domain)
    with pytest.raises(error, match=match):
        q_learning(domain, 5, seed=0)
    with pytest.raises(error, match=match):
        evaluate_greedy(domain, np.zeros((3, 2)))


@pytest.mark.parametrize(
    ("starts", "error", "match"),
    [
        (np.array([3]), ValueError, r"start_states must be state indices in \[0, 3\)"),
        (np.array([-1, 0]), ValueError, "start_states"),
        (np.array([0, 2]), ValueError, r"terminal starts: \[2\]"),
        (np.array([0.0]), TypeError, "start_states"),
        (np.array([], dtype=int), ValueError, "start_states"),
    ],
)
def test_bad_start_states_are_rejected(starts, error, match):
    with pytest.raises(error, match=match):
        q_learning(chain(start_states=starts), 5, seed=0)


def test_evaluate_greedy_checks_its_starts(tiny):
    Q = value_iteration(tiny)
    with pytest.raises(ValueError, match="starts"):
        evaluate_greedy(tiny, Q, starts=[tiny.n_states])
    with pytest.raises(TypeError, match="starts"):
        evaluate_greedy(tiny, Q, starts=[0.5])
    # a terminal start is a finished rollout, not an error, for evaluation
    done = int(np.flatnonzero(tiny.terminal)[0])
    ev = evaluate_greedy(tiny, Q, starts=[done])
    assert ev.completed.all() and (ev.steps == 0).all()
    with pytest.raises(ValueError, match="start"):
        greedy_rollout(tiny, Q, tiny.n_states)


# --------------------------------------------------------------------- tried actions
def test_tried_records_every_updated_state_action(tiny):
    result = q_learning(tiny, 30, max_steps=50, q_init=3.0, seed=5)
    tried = result.tried
    assert tried.shape == (tiny.n_states, 6) and tried.dtype == bool
    np.testing.assert_array_equal(result.updated, tried.any(axis=1))
    assert (result.Q.values[~tried & ~tiny.terminal[:, None]] == 3.0).all()  # untried: q_init
    assert (result.Q.values[tried] != 3.0).mean() > 0.99
    assert not tried[tiny.terminal].any()
    assert 0 < tried.sum() < (~tiny.terminal).sum() * 6  # some states only partly tried
    assert (tried.sum(axis=1)[result.updated] < 6).any()


def test_optimal_actions_over_allowed_actions_only():
    Q = np.array([[0.0, -1.0, -3.0], [0.0, -2.0, -2.0], [5.0, 1.0, 0.0], [1.0, 1.0, 1.0]])
    allowed = np.array(
        [[False, True, True], [False, True, True], [False, False, False], [True, True, True]]
    )
    opt = optimal_actions(Q, allowed=allowed).values
    assert opt.tolist() == [
        [False, True, False],  # the untried 0 does not beat the tried -1
        [False, True, True],  # tied among the tried
        [False, False, False],  # nothing tried: not counted
        [True, True, True],
    ]
    np.testing.assert_array_equal(
        optimal_actions(Q, allowed=np.ones(Q.shape, bool)).values, optimal_actions(Q).values
    )
    with pytest.raises(ValueError, match="allowed"):
        optimal_actions(Q, allowed=allowed[:2])
    with pytest.raises(ValueError, match="allowed"):
        optimal_actions(Q, allowed=allowed.astype(int))


# ------------------------------------------------------------------- numpy scalars
def test_numpy_scalars_are_numbers(tiny):
    Q = value_iteration(tiny, np.float32(0.99), tol=np.float32(1e-6), max_iter=np.int64(10_000))
    xr.testing.assert_equal(
        optimal_actions(Q, atol=np.float32(1e-6)), optimal_actions(Q, atol=1e-6)
    )
    a = q_learning(tiny, np.int64(5), epsilon=np.float32(0.5), max_steps=np.int32(40), seed=1)
    b = q_learning(tiny, 5, epsilon=float(np.float32(0.5)), max_steps=40, seed=1)
    np.testing.assert_array_equal(a.q_values, b.q_values)
    ev = evaluate_greedy(tiny, Q, max_steps=np.int64(3))
    assert ev.steps.max() <= 3
    with pytest.raises(TypeError, match="atol must be a number, got bool"):
        optimal_actions(Q, atol=True)
    with pytest.raises(TypeError, match="tol"):
        value_iteration(tiny, tol="small")


# ------------------------------------------------------------------- collisions per episode




def test_collisions_of_the_one_row_task_are_the_north_moves():
    # the test above's one-row task: N always collides, Assemble always fails, so the
    # return -100·n_N - 10·(steps - n_N) gives the collisions in closed form
    domain = FactoryDomain(parse_layout("a.A\n"), [0])
    theta = np.zeros((domain.n_states, 6))
    theta[:, [N, ASSEMBLE]] = [0.3, 0.7]
    result = q_learning(domain, 40, theta=theta, epsilon=1.0, epsilon_decay=1.0,
                        max_steps=500, seed=0)  # fmt: skip
    np.testing.assert_array_equal(result.collisions, (-result.returns - 10 * 500) / 90)


def test_a_domain_without_a_collision_table_has_no_collisions(tiny):
    bare = SimpleNamespace(**{k: getattr(tiny, k) for k in (
        "next_state", "reward", "terminal", "start_states", "actions")})  # fmt: skip
    with_table, without = q_learning(tiny, 20, seed=4), q_learning(bare, 20, seed=4)
    assert without.collisions.dtype == np.int64 and without.collisions.shape == (20,)
    assert (without.collisions == 0).all() and with_table.collisions.sum() > 0
    for name in ("q_values", "returns", "steps", "tried"):  # the count changes nothing else
        np.testing.assert_array_equal(getattr(with_table, name), getattr(without, name))
    assert (q_learning(chain(), 7, seed=0).collisions == 0).all()
    result = QLearningResult(q_values=np.zeros((1, 1)), returns=np.zeros(3),
                             steps=np.zeros(3, dtype=np.int64), updated=np.zeros(1, bool),
                             tried=np.zeros((1, 1), bool), terminal=np.zeros(1, bool),
                             actions=("a",))  # fmt: skip
    assert result.collisions.tolist() == [0, 0, 0]


def test_collisions_are_the_same_in_chunks(tiny, monkeypatch):
    import bayes_featsel.rl.qlearning as qlearning

    whole = q_learning(tiny, 30, max_steps=200, seed=2)
    monkeypatch.setattr(qlearning, "CHUNK_STEPS", 7)  # cuts inside episodes
    cut = q_learning(tiny, 30, max_steps=200, seed=2)
    np.testing.assert_array_equal(whole.collisions, cut.collisions)
    np.testing.assert_array_equal(whole.q_values, cut.q_values)


@pytest.mark.parametrize(
    ("table", "error", "match"),
    [
        (np.zeros((3, 2), dtype=int), TypeError, "domain.collision must hold bools"),
        (np.zeros((3, 3), dtype=bool), ValueError, r"domain.collision must have the shape"),
    ],
)
def test_a_bad_collision_table_is_refused(table, error, match):
    with pytest.raises(error, match=match):
        q_learning(chain(collision=table), 5, seed=0)
