"""The key-and-door domain: tables and observations against plain loops, solvability, the
Domain protocol through run_online and Q-learning, its env through gymnasium's check_env,
and which features its optimal policies' counts select (a fact of the domain)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from collections import deque

import numpy as np
import pytest

import bayes_featsel as bfs
from bayes_featsel.domains import Domain
from bayes_featsel.domains.keydoor import (
    ACTIONS,
    DIAGONALS,
    FEATURE_SETS,
    FEATURES,
    OFFSETS,
    RELEVANT,
    REWARDS,
    STAGES,
    TERRAIN,
    KeyDoorDomain,
    parse_keydoor,
    random_keydoor,
    sample_task,
    sample_tasks,
)
from bayes_featsel.multitask import policy_counts

SMALL = """\
#######
#k.#..#
#..D.G#
#..#..#
#######
"""
MOVES = {"N": (-1, 0), "S": (1, 0), "E": (0, 1), "W": (0, -1)}


def _terrain(layout, r, c):
    rows, cols = layout.shape
    if not (0 <= r < rows and 0 <= c < cols):
        return "wall"
    return TERRAIN[int(layout.grid[r, c])]


def _plain_step(layout, r, c, stage, action):
    """The rules of the module docstring, one (state, action) at a time."""
    if _terrain(layout, r, c) == "goal":
        return r, c, stage, 0.0
    if action in MOVES:
        dr, dc = MOVES[action]
        t = _terrain(layout, r + dr, c + dc)
        if t == "wall" or (t == "door" and stage < 2):
            return r, c, stage, REWARDS["bump"]
        return r + dr, c + dc, stage, REWARDS["goal"] if t == "goal" else REWARDS["move"]
    if action == "Pickup" and stage == 0 and (r, c) == layout.key:
        return r, c, 1, REWARDS["move"]
    if action == "Open" and stage == 1 and abs(r - layout.door[0]) + abs(c - layout.door[1]) == 1:
        return r, c, 2, REWARDS["move"]
    return r, c, stage, REWARDS["failure"]


def _plain_seen(layout, r, c, stage):
    t = _terrain(layout, r, c)
    if t == "key" and stage >= 1:
        return "free"
    if t == "door" and stage == 2:
        return "open"
    return t


@pytest.fixture(params=[0, 1, 2, 3])
def task(request):
    if request.param == 0:
        return KeyDoorDomain(parse_keydoor(SMALL))
    return sample_task(request.param, shape=(7, 8))


def test_tables_and_observations_match_a_plain_loop_over_states(task):
    layout = task.layout
    pairs = zip(task.cells.tolist(), task.stages.tolist(), strict=True)
    index = {(r, c, st): s for s, ((r, c), st) in enumerate(pairs)}
    for s in range(task.n_states):
        r, c = (int(v) for v in task.cells[s])
        stage = int(task.stages[s])
        for a, name in enumerate(ACTIONS):
            r2, c2, st2, reward = _plain_step(layout, r, c, stage, name)
            assert task.next_state[s, a] == index[(r2, c2, st2)]
            assert task.reward[s, a] == reward
        assert task.terminal[s] == (_terrain(layout, r, c) == "goal")
        codes = task.observations.values[s]
        for k, f in enumerate(FEATURES[:-1]):
            dr, dc = OFFSETS[f]
            assert TERRAIN[codes[k]] == _plain_seen(layout, r + dr, c + dc, stage)
        assert codes[-1] == (stage >= 1)


def test_collision_table_marks_exactly_the_bumps(task):
    layout = task.layout
    expected = np.zeros(task.next_state.shape, dtype=bool)
    for s in range(task.n_states):
        r, c = (int(v) for v in task.cells[s])
        if _terrain(layout, r, c) == "goal":
            continue
        for a, name in enumerate(ACTIONS):
            if name in MOVES:
                dr, dc = MOVES[name]
                t = _terrain(layout, r + dr, c + dc)
                expected[s, a] = t == "wall" or (t == "door" and int(task.stages[s]) < 2)
    np.testing.assert_array_equal(task.collision, expected)
    assert task.collision.any() and not task.collision.flags.writeable
    # a bump costs REWARDS["bump"]; a failed Pickup or Open costs as much and is no bump
    assert (task.reward[task.collision] == REWARDS["bump"]).all()
    assert (task.reward[:, 4:] == REWARDS["failure"]).any()


def _reachable(layout):
    """Breadth-first over (row, col, stage) from the start room in stage 0, by the rules."""
    starts = [(int(r), int(c), 0) for r, c in np.argwhere(layout.start_room)]
    seen, queue = set(starts), deque(starts)
    while queue:
        r, c, st = queue.popleft()
        for name in ACTIONS:
            nxt = _plain_step(layout, r, c, st, name)[:3]
            if nxt not in seen:
                seen.add(nxt)
                queue.append(nxt)
    return seen


def test_the_states_are_exactly_the_reachable_ones_and_every_start_is_solved_optimally(task):
    pairs = zip(task.cells.tolist(), task.stages.tolist(), strict=True)
    states = {(r, c, st) for (r, c), st in pairs}
    assert states == _reachable(task.layout)
    assert len(states) == task.n_states
    V = bfs.value_iteration(task)
    ev = bfs.evaluate_greedy(task, V)
    assert ev.completed.all()
    # the optimal undiscounted return: the shortest plan of L actions earns -1 a step and
    # +100 (instead of -1) for the last, entering the goal
    for start, ret in zip(ev.starts, ev.returns, strict=True):
        r, c = (int(v) for v in task.cells[start])
        dist = {(r, c, 0): 0}
        queue = deque([(r, c, 0)])
        while queue:
            here = queue.popleft()
            for name in ACTIONS:
                r2, c2, st2, _ = _plain_step(task.layout, *here, name)
                if (r2, c2, st2) not in dist:
                    dist[(r2, c2, st2)] = dist[here] + 1
                    queue.append((r2, c2, st2))
        goal = (*task.layout.goal, 2)
        assert ret == pytest.approx(REWARDS["goal"] - (dist[goal] - 1))


def test_random_layouts_vary_and_are_valid():
    orientations, key_sides = set(), set()
    for seed in range(40):
        layout = random_keydoor(seed, shape=(7, 9), wall_density=0.2)
        (kr, kc), (dr, dc) = layout.key, layout.door
        horizontal = bool((layout.grid[dr, 1:-1] != TERRAIN.index("free")).all())
        orientations.add(horizontal)
        if horizontal:
            key_sides.add("N" if kr < dr else "S")
        else:
            key_sides.add("W" if kc < dc else "E")
        assert layout.start_room[kr, kc] and not layout.start_room[layout.goal]
    assert orientations == {True, False}
    assert key_sides == {"N", "S", "E", "W"}
    again = random_keydoor(7)
    assert again == random_keydoor(7) and again != random_keydoor(8)


def test_bad_layouts_and_options_are_refused_with_the_reason():
    with pytest.raises(ValueError, match="exactly one 'key'"):
        parse_keydoor(SMALL.replace("k", "."))
    with pytest.raises(ValueError, match="without the door"):
        parse_keydoor(SMALL.replace("#k.#", "#k.."))
    with pytest.raises(ValueError, match="line 2, column 2: unknown symbol 'x'"):
        parse_keydoor(SMALL.replace("k", "x"))
    with pytest.raises(ValueError, match="line 2: 7 cells, the first line has 5"):
        parse_keydoor("#####\n#k.D.G#\n")
    with pytest.raises(ValueError, match="shape"):
        random_keydoor(0, shape=(4, 9))
    with pytest.raises(ValueError, match="wall_density"):
        random_keydoor(0, wall_density=0.9)
    with pytest.raises(TypeError, match="KeyDoorLayout"):
        KeyDoorDomain("#k#")
    with pytest.raises(ValueError, match="cannot also be given"):
        sample_task(0, layout=parse_keydoor(SMALL), shape=(7, 7))
    task = KeyDoorDomain(parse_keydoor(SMALL))
    with pytest.raises(ValueError, match="not a reachable state"):
        task.state_index(1, 5, "start")  # the goal room before the key
    assert task.stages[task.state_index(1, 1, "key")] == STAGES.index("key")


def test_it_is_a_domain_that_runs_through_run_online_and_q_learning():
    task = sample_task(0)
    assert isinstance(task, Domain)
    result = bfs.q_learning(task, 30, seed=0)
    assert result.returns.shape == (30,)
    assert result.collisions.shape == (30,) and result.collisions.dtype == np.int64
    assert result.collisions.sum() > 0  # 30 episodes of ε = 0.9 bump into the walls
    run = bfs.run_online(4, seed=0, task_sampler=sample_task, features=list(FEATURES),
                         learners=["adaptive", "uniform"], episodes=5)  # fmt: skip
    assert run.n_tasks == 4
    assert run.selector.feature_names_in_.tolist() == list(FEATURES)
    assert set(run.selector.selected_) <= set(FEATURES)
    assert run.results["returns"].sizes["task"] == 4
    again = bfs.run_online(4, seed=0, task_sampler=sample_task, features=list(FEATURES),
                           learners=["adaptive", "uniform"], episodes=5)  # fmt: skip
    np.testing.assert_array_equal(run.results["returns"], again.results["returns"])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rule_bayes_keeps_the_features_the_dynamics_read_and_drops_the_diagonals(seed):
    # a fact of the domain, measured: with 80 tasks' optimal policies (per-task counts),
    # the threshold-free rule keeps exactly RELEVANT; with 40 it misses HasKey, which
    # changes the optimal action only next to the door, and never keeps a diagonal
    tasks = sample_tasks(80, seed)
    counts = policy_counts(tasks, list(FEATURES), task=list(range(80)), sparse=True)
    assert bfs.select_features(counts, rule="bayes") == list(RELEVANT)
    few = policy_counts(tasks[:40], list(FEATURES), task=list(range(40)), sparse=True)
    kept = bfs.select_features(few, rule="bayes")
    assert set(FEATURE_SETS["cross"]) <= set(kept) and not set(DIAGONALS) & set(kept)
    # Algorithm 2 (omega = mean plug-in Delta_f) keeps the four neighbours, no diagonal
    mean = bfs.select_features(policy_counts(tasks, list(FEATURES)))
    assert set(FEATURE_SETS["cross"]) <= set(mean) and not set(DIAGONALS) & set(mean)


def _fresh(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, timeout=120, check=True)  # fmt: skip
    return out.stdout


def test_the_env_passes_check_env_and_gym_make():
    out = _fresh(
        """
        import bayes_featsel.domains.keydoor as kd
        import gymnasium as gym
        from gymnasium.utils.env_checker import check_env
        for observation in ("state", "features"):
            env = kd.KeyDoorEnv(seed=0, observation=observation, render_mode="ansi")
            check_env(env, skip_render_check=False)
        env = gym.make("bayes_featsel.domains.keydoor.env:bayes_featsel/KeyDoor-v0", seed=0)
        print(env.spec.id, env.spec.max_episode_steps, kd.KEYDOOR_ENV_ID)
        """
    )
    assert out.split() == ["bayes_featsel/KeyDoor-v0", "500", "bayes_featsel/KeyDoor-v0"]


def test_the_env_steps_through_the_domain_tables():
    from bayes_featsel.domains.keydoor.env import KeyDoorEnv

    env = KeyDoorEnv(seed=3, observation="features")
    obs, info = env.reset(seed=1)
    task = env.unwrapped.domain
    rng = np.random.default_rng(0)
    for _ in range(200):
        s = env.unwrapped.state
        np.testing.assert_array_equal(obs, task.observation_codes[s])
        a = int(rng.integers(len(ACTIONS)))
        obs, reward, terminated, truncated, info = env.step(a)
        assert reward == task.reward[s, a] and not truncated and info == {}
        assert env.unwrapped.state == task.next_state[s, a]
        if terminated:
            obs, info = env.reset()
    with pytest.raises(TypeError, match="action must be an int"):
        env.step(1.0)
    with pytest.raises(ValueError, match=r"\[0, 6\)"):
        env.step(6)
    env.reset(options={"new_task": True})
    assert env.unwrapped.domain.layout.shape == task.layout.shape


@pytest.mark.parametrize(
    "action", [3, np.int64(3), np.int8(3), np.uint64(3), np.array(3)], ids=repr
)
def test_the_env_takes_python_and_numpy_ints(action):
    from bayes_featsel.domains.keydoor.env import KeyDoorEnv

    env = KeyDoorEnv(seed=0)
    env.reset(seed=0)
    expected = env.domain.next_state[env.state, 3]
    env.step(action)
    assert env.state == expected


@pytest.mark.parametrize("action", [True, np.bool_(True), 1.0, "1", None, np.array([1])], ids=repr)
def test_the_env_refuses_what_is_not_an_int_and_stays_put(action):
    from bayes_featsel.domains.keydoor.env import KeyDoorEnv

    env = KeyDoorEnv(seed=0)
    env.reset(seed=0)
    state = env.state
    with pytest.raises(TypeError, match=r"action must be an int in \[0, 6\) \(an index into"):
        env.step(action)
    with pytest.raises(ValueError, match=r"action must be in \[0, 6\), got -1"):
        env.step(-1)
    assert env.state == state
