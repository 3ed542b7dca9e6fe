"""collect_counts: counts from gymnasium toy-text envs against a plain loop, tasks, values, errors.

The Q-tables come from a value iteration written here on the env's own ``P`` table (and are
checked against ``tabular_q``); the plain loop replays the collector's documented random
protocol step by step and counts into a ``Counter``.
"""

from __future__ import annotations

from collections import Counter

import gymnasium as gym
import numpy as np
import pytest
import xarray as xr
from gymnasium import spaces

import bayes_featsel as bfs
from bayes_featsel.collect import DENSE_MAX_CELLS, collect_counts, tabular_q

MAP_A = ["SFFF", "FHFH", "FFFH", "HFFG"]  # gymnasium's 4x4 map
MAP_B = ["SFFF", "FFFF", "FHHF", "FFFG"]
TAXI_REAL = ["row", "col", "passenger", "destination"]


def frozen(desc=MAP_A):
    return gym.make("FrozenLake-v1", desc=desc, is_slippery=False)


def plain_q(env, gamma=0.99, sweeps=2000):
    """Value iteration on env.unwrapped.P, written plainly (terminated transitions end at 0)."""
    table = env.unwrapped.P
    n_s, n_a = len(table), len(table[0])
    q = np.zeros((n_s, n_a))
    for _ in range(sweeps):
        v = q.max(axis=1)
        new = np.zeros_like(q)
        for s in range(n_s):
            for a in range(n_a):
                for prob, nxt, reward, done in table[s][a]:
                    new[s, a] += prob * (reward + (0.0 if done else gamma * v[nxt]))
        if np.abs(new - q).max() < 1e-12:
            return new
        q = new
    return q


def lake_features(desc):
    """Row, column and the letter of the tile to the east ('edge' off the map)."""
    width = len(desc[0])

    def features(obs, info):
        r, c = divmod(int(obs), width)
        east = desc[r][c + 1] if c + 1 < width else "edge"
        return {"row": r, "col": c, "east": east}

    return features


def plain_loop(env, feature_fn, policy, episodes, stream, max_steps=None):
    """The collector's protocol written plainly: (features, action) -> count at every visit."""
    out = Counter()
    visits = 0
    for _ in range(episodes):
        obs, info = env.reset(seed=int(stream.integers(2**63)))
        step = 0
        while max_steps is None or step < max_steps:
            phi = tuple(feature_fn(obs, info).values())
            mask = np.asarray(policy(obs, info), dtype=bool)
            best = np.flatnonzero(mask)
            for a in best:
                out[(*phi, int(a))] += 1
            visits += 1
            action = int(best[stream.integers(best.size)])
            obs, _, terminated, truncated, info = env.step(action)
            step += 1
            if terminated or truncated:
                break
    return out, visits


def as_counter(counts: xr.DataArray) -> Counter:
    """The non-zero cells of dense counts as (labels…) -> count."""
    out = Counter()
    for index in np.argwhere(counts.values > 0):
        key = tuple(counts[d].values[i].item() for d, i in zip(counts.dims, index, strict=True))
        out[key] = counts.values[tuple(index)]
    return out


def q_mask(q, atol=1e-6):
    return lambda obs, info: q[obs] >= q[obs].max() - atol


def test_tabular_q_matches_a_plain_value_iteration():
    for env in (frozen(), gym.make("CliffWalking-v1"), gym.make("Taxi-v4")):
        np.testing.assert_allclose(tabular_q(env), plain_q(env), atol=1e-8)
    with pytest.raises(ValueError, match="deterministic"):
        tabular_q(gym.make("FrozenLake-v1", is_slippery=True))
    with pytest.raises(TypeError, match="transition table"):
        tabular_q(object())


def test_counts_equal_a_plain_loop_with_ties():
    env = frozen()
    q = plain_q(env)
    features = lake_features(MAP_A)
    counts = collect_counts(env, features, [q], episodes=30, seed=7)
    stream = np.random.default_rng(7).spawn(1)[0]
    expected, visits = plain_loop(env, features, q_mask(q), 30, stream)
    assert as_counter(counts) == expected
    assert counts.attrs["visits"] == visits and counts.attrs["episodes"] == 30
    assert counts.sum() > visits  # FrozenLake's optimal set ties (S and E) on the way
    assert counts.dims == ("row", "col", "east", "action")
    # discovered and sorted; the optimal paths never act from column 3 (the goal's column
    # is entered at the goal, where the episode ends), so 'edge' and column 3 are absent
    assert counts.east.values.tolist() == ["F", "G", "H"]
    assert counts.col.values.tolist() == [0, 1, 2]
    assert counts.action.values.tolist() == [0, 1, 2, 3]
    # a Q-table policy and the same policy as a callable mask give the same counts
    as_callable = collect_counts(env, features, [q_mask(q)], episodes=30, seed=7)
    xr.testing.assert_identical(counts, as_callable)


def test_counts_equal_a_plain_loop_on_taxi_with_max_steps():
    env = gym.make("Taxi-v4")
    q = tabular_q(env)

    def features(obs, info):
        r, c, p, d = env.unwrapped.decode(obs)
        return {"row": r, "col": c, "passenger": p, "destination": d}

    counts = collect_counts(env, features, [q], episodes=12, seed=3, max_steps=8)
    expected, visits = plain_loop(
        env, features, q_mask(q), 12, np.random.default_rng(3).spawn(1)[0], max_steps=8
    )
    assert as_counter(counts) == expected
    assert visits == counts.attrs["visits"] <= 12 * 8


def test_same_seed_same_counts():
    env = frozen()
    q = tabular_q(env)
    features = lake_features(MAP_A)
    a = collect_counts(env, features, [q], episodes=10, seed=1)
    b = collect_counts(env, features, [q], episodes=10, seed=np.random.default_rng(1))
    xr.testing.assert_identical(a, b)


def test_two_policies_carry_a_task_dim():
    envs = [frozen(MAP_A), frozen(MAP_B)]
    qs = [plain_q(e) for e in envs]
    features = lake_features(MAP_A)  # the features read MAP_A's tiles in both tasks

    counts = collect_counts(envs, features, {"a": qs[0], "b": qs[1]}, episodes=15, seed=4)
    assert counts.dims == ("task", "row", "col", "east", "action")
    assert counts.task.values.tolist() == ["a", "b"]
    assert counts.attrs["n_policies"] == 2
    streams = np.random.default_rng(4).spawn(2)
    for label, env, q, stream in zip("ab", envs, qs, streams, strict=True):
        expected, _ = plain_loop(env, features, q_mask(q), 15, stream)
        got = as_counter(counts.sel(task=label).drop_vars("task"))
        # the slice has the union's value labels; its non-zero cells are this task's visits
        assert got == expected
    # one policy's run does not depend on the others': task 'a' alone gives the same slice
    alone = collect_counts(envs[0], features, [qs[0]], episodes=15, seed=4)
    np.testing.assert_array_equal(
        counts.sel(task="a").values, alone.reindex_like(counts.sel(task="a"), fill_value=0)
    )
    # a sequence labels its tasks by position; one env serves several policies
    by_position = collect_counts(envs[0], features, [qs[0], q_mask(qs[0])], episodes=5, seed=0)
    assert by_position.task.values.tolist() == [0, 1]


def test_sparse_equals_dense_and_is_chosen_when_large():
    env = frozen()
    q = tabular_q(env)
    features = lake_features(MAP_A)
    dense = collect_counts(env, features, [q, q], episodes=10, seed=2)
    sparse = collect_counts(env, features, [q, q], episodes=10, seed=2, sparse=True)
    assert isinstance(sparse, bfs.SparseCounts) and isinstance(dense, xr.DataArray)
    np.testing.assert_array_equal(sparse.to_dataarray().values, dense.values)
    assert sparse.attrs["visits"] == dense.attrs["visits"]

    # 8 declared features of 10 values: 10**8 * 4 cells > DENSE_MAX_CELLS, so sparse by default
    wide = {f"x{i}": list(range(10)) for i in range(8)}
    assert 10**8 * 4 > DENSE_MAX_CELLS
    big = collect_counts(
        env, lambda obs, info: dict.fromkeys(wide, int(obs) % 10), [q], episodes=3, seed=0,
        values=wide,
    )  # fmt: skip
    assert isinstance(big, bfs.SparseCounts) and big.sizes["x0"] == 10
    with pytest.raises(bfs.MemoryBudgetError):
        with bfs.memory.temporary_memory_budget(10**6):
            collect_counts(
                env, lambda obs, info: dict.fromkeys(wide, 0), [q], episodes=1, seed=0,
                values=wide, sparse=False,
            )  # fmt: skip


def test_declared_values_keep_their_order_and_refuse_others():
    env = frozen()
    q = tabular_q(env)
    features = lake_features(MAP_A)
    declared = {"east": ["edge", "H", "G", "F", "never"], "row": [3, 2, 1, 0]}
    counts = collect_counts(env, features, [q], episodes=10, seed=5, values=declared)
    assert counts.east.values.tolist() == declared["east"]
    assert counts.row.values.tolist() == [3, 2, 1, 0]
    assert counts.col.values.tolist() == [0, 1, 2]  # not declared: discovered
    assert float(counts.sel(east="never").sum()) == 0
    plain = collect_counts(env, features, [q], episodes=10, seed=5)
    xr.testing.assert_equal(counts.sum(), plain.sum())
    with pytest.raises(ValueError, match=r"feature 'east' returned the value 'G'.*declare"):
        collect_counts(env, features, [q], episodes=10, seed=5, values={"east": ["F", "H"]})
    with pytest.raises(ValueError, match=r"declares feature\(s\) \['colour'\]"):
        collect_counts(env, features, [q], episodes=1, seed=5, values={"colour": ["red"]})


def test_the_state_can_travel_in_info():
    """A wrapper hides the state from the observation and puts it in info."""

    class Hidden(gym.Wrapper):
        observation_space = spaces.Discrete(1)

        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            return 0, {**info, "state": obs}

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            return 0, reward, terminated, truncated, {**info, "state": obs}

    env = frozen()
    q = tabular_q(env)
    features = lake_features(MAP_A)
    in_info = collect_counts(
        Hidden(env), lambda obs, info: features(info["state"], info),
        [lambda obs, info: q[info["state"]] >= q[info["state"]].max() - 1e-6],
        episodes=8, seed=6,
    )  # fmt: skip
    direct = collect_counts(env, features, [q], episodes=8, seed=6)
    xr.testing.assert_identical(in_info, direct)


class BoxActions(gym.Env):
    """A one-state env with a continuous action space."""

    observation_space = spaces.Discrete(1)
    action_space = spaces.Box(-1.0, 1.0, shape=(1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, action):
        return 0, 0.0, True, False, {}


def test_bad_env():
    q = np.zeros((1, 2))
    with pytest.raises(TypeError, match="env must have a Discrete action space"):
        collect_counts(BoxActions(), lambda o, i: {"x": 0}, [q], episodes=1, seed=0)
    with pytest.raises(TypeError, match="env must be a gymnasium environment"):
        collect_counts(object(), lambda o, i: {"x": 0}, [q], episodes=1, seed=0)
    with pytest.raises(ValueError, match="2 environments for 1 policies"):
        collect_counts([frozen(), frozen()], lambda o, i: {"x": 0}, [q], episodes=1, seed=0)
    with pytest.raises(ValueError, match="different numbers of actions"):
        collect_counts(
            [frozen(), gym.make("Taxi-v4")], lambda o, i: {"x": 0}, [q, q], episodes=1, seed=0
        )


@pytest.mark.parametrize(
    ("feature_fn", "error", "match"),
    [
        (lambda o, i: {"x": [o]}, TypeError, r"feature 'x' returned the unhashable value \[0\]"),
        (lambda o, i: {"x": True}, TypeError, r"values of feature 'x'.*bool"),
        (lambda o, i: [o], TypeError, "must return a mapping"),
        (lambda o, i: {}, ValueError, "no features"),
        (
            lambda o, i: {"x": 0} if o == 0 else {"x": 0, "y": 1},
            ValueError,
            r"same features at every step: missing \[\], extra \['y'\]",
        ),
        (
            lambda o, i: {"x": 0} if o == 0 else {"y": 1},
            ValueError,
            r"missing \['x'\], extra \['y'\]",
        ),
    ],
)
def test_bad_feature_fn(feature_fn, error, match):
    env = frozen()
    with pytest.raises(error, match=match):
        collect_counts(env, feature_fn, [tabular_q(env)], episodes=2, seed=0)


def test_bad_policies():
    env = frozen()
    q = tabular_q(env)
    feats = lake_features(MAP_A)
    cases = [
        ([q[:, :3]], ValueError, r"policies\[0\]: a Q-table must be 2-d \(n_observations, 4"),
        ([q[0]], ValueError, r"policies\[0\]: a Q-table must be 2-d"),
        ([q, q[:5]], ValueError, r"policies\[1\]: observation \d+ is outside the Q-table's 5"),
        ([lambda o, i: [True, False]], ValueError, r"mask of shape \(2,\).*must be \(4,\)"),
        ([lambda o, i: np.zeros(4, bool)], ValueError, "no optimal action"),
        ([lambda o, i: [0.5, 0, 0, 0]], TypeError, "boolean"),
        (["abc"], TypeError, r"policies\[0\] must be a callable"),
        (q, TypeError, "policies must be a sequence"),
        (lambda o, i: q[o] > 0, TypeError, "wrap a single policy in a list"),
        ([], ValueError, "policies is empty"),
    ]
    for policies, error, match in cases:
        with pytest.raises(error, match=match):
            collect_counts(env, feats, policies, episodes=3, seed=0)
    with pytest.raises(TypeError, match="needs a discrete"):
        collect_counts(
            gym.make("Blackjack-v1"), lambda o, i: {"x": 0}, [np.zeros((2, 2))],
            episodes=1, seed=0,
        )  # fmt: skip


def test_bad_options():
    env = frozen()
    q = tabular_q(env)
    feats = lake_features(MAP_A)
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        collect_counts(env, feats, [q], episodes=0, seed=0)
    with pytest.raises(TypeError, match="seed must be"):
        collect_counts(env, feats, [q], episodes=1, seed=None)
    with pytest.raises(ValueError, match="max_steps must be >= 1"):
        collect_counts(env, feats, [q], episodes=1, seed=0, max_steps=0)
    with pytest.raises(TypeError, match="sparse must be"):
        collect_counts(env, feats, [q], episodes=1, seed=0, sparse="yes")
    with pytest.raises(ValueError, match="actions has 2 labels"):
        collect_counts(env, feats, [q], episodes=1, seed=0, actions=["L", "D"])
    named = collect_counts(env, feats, [q], episodes=2, seed=0, actions=["L", "D", "R", "U"])
    assert named.action.values.tolist() == ["L", "D", "R", "U"]


def taxi_with_distractors(env, noise_seed):
    """Taxi's four state variables, decoded, and three fresh-noise sensors (3, 4, 6 values)."""
    noise = np.random.default_rng(noise_seed)

    def features(obs, info):
        row, col, passenger, destination = env.unwrapped.decode(obs)
        return {
            "row": row, "col": col, "passenger": passenger, "destination": destination,
            "noise3": int(noise.integers(3)), "noise4": int(noise.integers(4)),
            "noise6": int(noise.integers(6)),
        }  # fmt: skip

    return features


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bayes_rule_keeps_taxi_state_and_drops_fresh_noise(seed):
    """Four replicate tasks (independent batches of 25 episodes of Taxi's optimal policy)."""
    env = gym.make("Taxi-v4")
    q = tabular_q(env)
    counts = collect_counts(
        env, taxi_with_distractors(env, 100 + seed), [q] * 4, episodes=25, seed=seed
    )
    assert counts.sizes["task"] == 4
    assert bfs.select_features(counts, rule="bayes") == TAXI_REAL
    # one task: the state-level evidence decides, with the same outcome
    single = collect_counts(env, taxi_with_distractors(env, seed), [q], episodes=40, seed=seed)
    assert bfs.select_features(single, rule="bayes") == TAXI_REAL


# ---------------------------------------------------------------------------- collector hygiene
def test_a_policy_that_refills_one_buffer_counts_as_fresh_masks():
    """A policy may return the same array, refilled, at every step: each visit keeps its mask."""
    env = frozen()
    q = tabular_q(env)
    optimal = q >= q.max(axis=1, keepdims=True) - 1e-6
    features = lake_features(MAP_A)
    buffer, ints = np.zeros(4, bool), np.zeros(4, np.int64)

    def refill(obs, info):
        buffer[:] = optimal[obs]
        return buffer

    def refill_ints(obs, info):  # a 0/1 mask, refilled
        ints[:] = optimal[obs]
        return ints

    fresh = collect_counts(env, features, [q], episodes=3, seed=0)
    assert float(fresh.sum()) == 23  # with the masks kept by reference, the buffer gave 18
    for policy in (refill, refill_ints):
        xr.testing.assert_identical(
            collect_counts(env, features, [policy], episodes=3, seed=0), fresh
        )
    two = collect_counts(env, features, [refill, q], episodes=3, seed=0)
    np.testing.assert_array_equal(two.sel(task=0).values, two.sel(task=1).values)


class Forever(gym.Env):
    """Two observations in turn, never terminated nor truncated; every action optimal."""

    observation_space = spaces.Discrete(2)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.obs = 0
        return self.obs, {}

    def step(self, action):
        self.obs ^= 1
        return self.obs, 0.0, False, False, {}


def both(obs, info):
    return np.ones(2, bool)


def by_obs(obs, info):
    return {"x": int(obs)}


def test_visit_buffers_grow_past_their_first_size_exactly():
    rows = bfs.collect._visits.FIRST_ROWS
    counts = collect_counts(Forever(), by_obs, [both, both], episodes=3, seed=0, max_steps=rows)
    assert counts.attrs["visits"] == 2 * 3 * rows  # grown past FIRST_ROWS rows, twice
    np.testing.assert_array_equal(counts.values, np.full((2, 2, 2), 3 * rows // 2))


def test_a_run_too_large_for_the_budget_is_refused_at_once():
    """Every episode has a visit: 10**9 episodes cannot fit in 1 MiB, refused before running."""
    import time
    import tracemalloc

    env = frozen()
    q = tabular_q(env)
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with bfs.memory.temporary_memory_budget(2**20):
            with pytest.raises(bfs.MemoryBudgetError, match=r"visit buffers for 1,000,000,000"):
                collect_counts(env, lake_features(MAP_A), [q], episodes=10**9, seed=0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - start < 5
    assert peak < 2**20


@pytest.mark.parametrize(
    ("feature_fn", "match"),
    [
        (by_obs, r"visit buffers for [\d,]+ visits \(1 int64 feature codes"),
        # a new float at every visit: the value tables outgrow the budget first
        (lambda obs, info: {"x": float(info.get("t", 0.5)) + obs}, None),
    ],
)
def test_visits_that_outgrow_the_budget_are_refused_within_it(feature_fn, match):
    import tracemalloc

    class Clock(gym.Wrapper):
        def reset(self, **kwargs):
            self.t = 0
            return self.env.reset(**kwargs)

        def step(self, action):
            self.t += 1
            obs, r, term, trunc, info = self.env.step(action)
            return obs, r, term, trunc, {**info, "t": self.t / 7}

    budget = 256 * 1024
    tracemalloc.start()
    try:
        with bfs.memory.temporary_memory_budget(budget):
            with pytest.raises(bfs.MemoryBudgetError, match=match or "value tables") as info:
                collect_counts(Clock(Forever()), feature_fn, [both], episodes=1, seed=0,
                               max_steps=10**7)  # fmt: skip
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert "over the memory budget of 256.0 KiB" in str(info.value)
    assert peak < 4 * budget


def test_an_episode_that_never_ends_is_truncated_at_the_cap():
    from bayes_featsel.collect import MAX_EPISODE_STEPS

    with pytest.warns(RuntimeWarning, match=r"1 episode\(s\) neither terminated nor truncated"):
        counts = collect_counts(Forever(), by_obs, [both], episodes=1, seed=0)
    assert counts.attrs["visits"] == MAX_EPISODE_STEPS == 100_000
    # a max_steps of its own, or the env's time limit, ends it without a warning
    short = collect_counts(Forever(), by_obs, [both], episodes=2, seed=0, max_steps=7)
    assert short.attrs["visits"] == 14
    limited = gym.wrappers.TimeLimit(Forever(), max_episode_steps=5)
    assert collect_counts(limited, by_obs, [both], episodes=2, seed=0).attrs["visits"] == 10


@pytest.mark.parametrize(
    ("first", "then", "error", "match"),
    [
        (1, True, TypeError, r"value True is a bool, equal in Python to the value 1"),
        (True, 1, TypeError, r"value True is a bool; labels"),
        (1, np.True_, TypeError, r"value np.True_ is a bool, equal in Python to the value 1"),
        (np.True_, np.int64(1), TypeError, r"value np.True_ is a bool; labels"),
        (0, False, TypeError, r"value False is a bool, equal in Python to the value 0"),
        (1, 1.0, ValueError, r"value 1.0 \(float\), equal in Python to the value 1 \(int\)"),
        (1.0, 1, ValueError, r"value 1 \(int\), equal in Python to the value 1.0 \(float\)"),
        (np.int64(1), 1.0, ValueError, r"value 1.0 \(float\), equal .* value np.int64\(1\)"),
    ],
)
def test_equal_labels_of_other_kinds_are_refused_in_either_order(first, then, error, match):
    """``True == 1 == 1.0`` in Python: a feature mixing them is refused, whichever comes first."""
    env = frozen()
    q = tabular_q(env)

    def features(obs, info):
        return {"row": int(obs) // 4, "x": first if obs == 0 else then}

    with pytest.raises(error, match=r"feature_fn: (values of )?feature 'x'.*" + match):
        collect_counts(env, features, [q], episodes=2, seed=0)


def test_declared_labels_refuse_equal_values_of_other_kinds():
    env = frozen()
    q = tabular_q(env)
    for value, error, match in [
        (True, TypeError, r"value True is a bool, equal in Python to the value 1 values= decl"),
        (1.0, ValueError, r"value 1.0 \(float\), equal in Python to the value 1 \(int\) values="),
    ]:
        with pytest.raises(error, match=match):
            collect_counts(
                env, lambda obs, info, v=value: {"x": v}, [q], episodes=1, seed=0,
                values={"x": [0, 1]},
            )  # fmt: skip
    # numbers of one kind are one label: numpy's and Python's ints alike
    mixed = collect_counts(
        env, lambda obs, info: {"x": np.int64(1) if obs == 0 else 1}, [q], episodes=2, seed=0
    )
    assert mixed.x.values.tolist() == [1]
    with pytest.raises(ValueError, match=r"values of feature 'x': NaN is not a label"):
        collect_counts(env, lambda obs, info: {"x": float("nan")}, [q], episodes=1, seed=0)
