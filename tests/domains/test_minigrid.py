"""MiniGrid DoorKey: the planner against the real env, the tables, ties, counts and selection.

Small settings (DoorKey-5x5 and a few 6x6 layouts).  Skipped only when the optional extra
``bayes_featsel[minigrid]`` is not installed; CI installs it.
"""

from __future__ import annotations

import copy
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip(
    "minigrid", reason="the optional extra bayes_featsel[minigrid] (minigrid 3.x) is not installed"
)

import gymnasium as gym  # noqa: E402
import xarray as xr  # noqa: E402

import bayes_featsel as bfs  # noqa: E402
from bayes_featsel.domains import minigrid as mg  # noqa: E402
from bayes_featsel.experiments.minigrid import (  # noqa: E402
    early_returns,
    minigrid_study,
    path_counts,
    plan_tasks,
    plot_view,
    state_counts,
    view_grid,
)

SEEDS_5 = [0, 1, 2]


@pytest.fixture(scope="module")
def tasks5():
    return plan_tasks(SEEDS_5, size=5)


@pytest.fixture(scope="module")
def task6():
    return mg.plan_doorkey(1, size=6)


@pytest.fixture(scope="module")
def study():
    return minigrid_study(
        n_tasks=4, heldout=2, runs=1, size=5, path_episodes=4, episodes=6, learning_seeds=2,
        early=3, seed=7,
    )  # fmt: skip


def _real_env(task):
    env = gym.make(mg.env_id(task.size))
    env.reset(seed=task.seed)
    return env


def _carrying(env):
    c = env.unwrapped.carrying
    return None if c is None else c.type


# ----------------------------------------------------------------------------- planner
def test_import_is_light():
    code = (
        "import sys, bayes_featsel, bayes_featsel.domains.minigrid, "
        "bayes_featsel.experiments.minigrid; print('minigrid' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_is_a_domain(task6):
    assert isinstance(task6, bfs.Domain)
    assert task6.next_state.shape == (task6.n_states, 7)
    assert task6.observations.sizes == {"state": task6.n_states, "feature": 50}
    # the figures a probe measured on DoorKey-6x6: 1080-1272 non-terminal states, 13-14 steps
    assert 1080 <= int((~task6.terminal).sum()) <= 1272
    assert 0.2 < task6.tie_share < 0.35


@pytest.mark.parametrize("seed", SEEDS_5)
def test_plan_reaches_the_goal_in_the_bfs_distance(tasks5, seed):
    task = tasks5[SEEDS_5.index(seed)]
    assert len(task.plan) == task.distance[0] > 0
    env = _real_env(task)
    for k, action in enumerate(task.plan):
        _, reward, terminated, truncated, _ = env.step(action)
        assert terminated == (k == len(task.plan) - 1) and not truncated
    assert reward > 0  # MiniGrid's own goal reward
    assert env.unwrapped.step_count == task.distance[0]


def test_distances_against_a_plain_loop(tasks5):
    task = tasks5[0]
    d = [0 if t else np.inf for t in task.terminal]
    changed = True
    while changed:  # Bellman-Ford relaxation of d(s) = 1 + min_a d(next(s, a))
        changed = False
        for s in range(task.n_states):
            if task.terminal[s]:
                continue
            best = 1 + min(d[j] for j in task.next_state[s])
            if best < d[s]:
                d[s], changed = best, True
    assert np.array_equal(task.distance, np.where(np.isinf(d), -1, d).astype(int))


@pytest.mark.parametrize("seed", SEEDS_5)
def test_optimal_return_and_ties_match_value_iteration(tasks5, seed):
    task = tasks5[SEEDS_5.index(seed)]
    Q = bfs.value_iteration(task, 0.99)
    assert np.array_equal(bfs.optimal_actions(Q).values, task.optimal)
    ev = bfs.evaluate_greedy(task, Q)
    # -1 for every step but the last, +1 for the step that enters the goal
    assert ev.completed.all() and ev.steps[0] == task.distance[0]
    assert ev.returns[0] == 2 - task.distance[0]


def test_tables_against_the_real_step(task6):
    rng = np.random.default_rng(3)
    env = _real_env(task6)
    checked = 0
    for _ in range(400):
        s = task6.state_of(env)
        a = int(rng.integers(7))
        obs, _, terminated, _, _ = env.step(a)
        s2 = task6.state_of(env)
        assert task6.next_state[s, a] == s2 and task6.terminal[s2] == terminated
        codes = mg.view_codes(obs["image"], _carrying(env))
        assert np.array_equal(task6.observations.values[s2], codes)
        checked += 1
        if terminated:
            env.reset(seed=task6.seed)
    assert checked == 400


def test_every_tied_action_is_optimal_on_the_real_env(task6):
    """From states on random walks: each tied action, then the plan, reaches the goal in d."""
    rng = np.random.default_rng(5)
    env = _real_env(task6)
    tied = 0
    for _ in range(300):
        s = task6.state_of(env)
        best = np.flatnonzero(task6.optimal[s])
        if best.size > 1 and tied < 12:
            tied += 1
            for a in best:
                sim = copy.deepcopy(env)
                sim.step(int(a))
                steps, done = 1, task6.terminal[task6.state_of(sim)]
                while not done:
                    nxt = int(np.argmax(task6.optimal[task6.state_of(sim)]))
                    _, _, done, _, _ = sim.step(nxt)
                    steps += 1
                assert steps == task6.distance[s]
            # and a non-optimal action costs at least one step more
            worse = np.flatnonzero(~task6.optimal[s])
            assert (task6.distance[task6.next_state[s, worse]] >= task6.distance[s]).all()
        _, _, terminated, _, _ = env.step(int(rng.integers(7)))
        if terminated:
            env.reset(seed=task6.seed)
    assert tied == 12


# ----------------------------------------------------------------------------- features
def test_feature_names_and_the_front_cell(task6):
    names = mg.feature_names()
    assert len(names) == 50 and names[-1] == "Carrying" and len(set(names)) == 50
    assert mg.view_feature(5, 3) == "View_r5_c3" and mg.cell_position("View_r5_c3") == (5, 3)
    env = _real_env(task6)
    rng = np.random.default_rng(0)
    for _ in range(200):
        obs, _, terminated, _, _ = env.step(int(rng.integers(7)))
        feats = mg.view_features(obs, {"carrying": _carrying(env)})
        u = env.unwrapped
        front = u.grid.get(*u.front_pos)
        assert feats["View_r5_c3"] == ("empty" if front is None else front.type)
        left = u.grid.get(*(np.asarray(u.agent_pos) - u.right_vec))  # the cell to its left
        assert feats["View_r6_c2"] == ("empty" if left is None else left.type)
        assert feats["Carrying"] == (_carrying(env) or "nothing")
        assert feats["View_r6_c3"] == (_carrying(env) or "empty")
        if terminated:
            env.reset(seed=task6.seed)


def test_door_state_values():
    task = mg.plan_doorkey(1, size=5, door_state=True)
    values = task.observations.attrs["values"]["View_r5_c3"]
    seen = {values[c] for c in np.unique(task.observations.values[:, :49])}
    assert {"door_locked", "door_open", "door_closed"} <= seen and "door" not in seen


def test_bad_input():
    with pytest.raises(ValueError, match="size"):
        mg.plan_doorkey(0, size=4)
    with pytest.raises(ValueError, match="seed"):
        mg.plan_doorkey(-1)
    with pytest.raises(ValueError, match="max_states"):
        mg.plan_doorkey(0, size=5, max_states=10)
    with pytest.raises(ValueError, match="image"):
        mg.view_codes(np.zeros((5, 5, 3), np.uint8), None)
    with pytest.raises(ValueError, match="object code"):
        mg.view_codes(np.full((7, 7, 3), 6, np.uint8), None)  # a ball
    with pytest.raises(ValueError, match="carrying"):
        mg.view_codes(np.ones((7, 7, 3), np.uint8), "ball")
    with pytest.raises(ValueError, match="repeat"):
        plan_tasks([1, 1], size=5)
    with pytest.raises(TypeError, match="DoorKeyTask"):
        state_counts([object()])
    with pytest.raises(ValueError, match="n_tasks"):
        minigrid_study(n_tasks=1, size=5)


# ----------------------------------------------------------------------------- counts
def test_state_counts_against_a_plain_loop(tasks5):
    counts = state_counts(tasks5)
    assert isinstance(counts, bfs.SparseCounts) and counts.dims[0] == "task"
    for task in tasks5:
        alone = counts.sel(task=task.seed)
        assert alone.rows.sum() == task.optimal.sum()
        assert counts.attrs["visits"] == sum(int((~t.terminal).sum()) for t in tasks5)
    # the front cell's counts summed out of all else: a plain loop over the states
    front = bfs.keep(counts.sum("task"), ["View_r5_c3"]).to_dataarray()
    j = mg.feature_names().index("View_r5_c3")
    expect = np.zeros(front.shape)
    for task in tasks5:
        for s in np.flatnonzero(~task.terminal):
            expect[task.observations.values[s, j]] += task.optimal[s]
    assert np.array_equal(front.values, expect)


def test_path_counts_follow_shortest_paths(tasks5):
    counts = path_counts(tasks5, episodes=3, seed=0)
    # every optimal path, however its ties are broken, takes exactly d(start) steps
    assert counts.attrs["visits"] == 3 * sum(len(t.plan) for t in tasks5)
    again = path_counts(tasks5, episodes=3, seed=0)
    assert counts == again


# ----------------------------------------------------------------------------- the study
def test_study_selects_the_front_cell(study):
    sel = study["selected"]
    assert sel.sel(feature="View_r5_c3").all()  # both countings, both rules
    # the front cell is the most important of all
    assert (study["delta"].argmax("feature") == mg.feature_names().index("View_r5_c3")).all()
    # View_r6_c3 (the agent's own cell) shows the carried object: a copy of Carrying, so
    # leaving either out loses nothing (plug-in Δ_f = 0)
    dup = study["delta"].sel(feature=["View_r6_c3", "Carrying"])
    assert float(abs(dup).max()) < 1e-12


def test_study_returns_are_bounded_by_the_plan(study):
    best = 2 - study["plan_steps"].sel(seed=study["heldout"]).values
    returns = study["returns"].transpose("heldout", ...).values
    assert (returns <= best.reshape(-1, 1, 1, 1, 1) + 1e-9).all()
    cap = study.attrs["size"] ** 2 * 10
    assert (returns >= -cap).all()
    table = early_returns(study)
    assert float(table["gain"].sel(prior="uniform")) == 0.0
    assert table["n"].sel(prior="uniform") == 2 * 2


def test_study_repeats(study):
    again = minigrid_study(
        n_tasks=4, heldout=2, runs=1, size=5, path_episodes=4, episodes=6, learning_seeds=2,
        early=3, seed=7,
    )  # fmt: skip
    xr.testing.assert_identical(study.drop_vars("plan_seconds"), again.drop_vars("plan_seconds"))


def test_view_heatmap(study):
    import matplotlib.pyplot as plt

    share = study["selected"].sel(counting="all_states", rule="mean").mean("run")
    grid = view_grid(share)
    assert grid.sizes == {"row": 7, "col": 7} and grid.sel(row=5, col=3) == 1.0
    ax = plot_view(share, title="share")
    assert "Carrying" in ax.get_title()
    plt.close("all")
