"""The gymnasium environment: the checker, agreement with the MDP tables, seeding, new tasks."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bayes_featsel as bfs
from bayes_featsel.domains import factory
from bayes_featsel.domains.factory import ENV_ID, FEATURES, FactoryEnv, load_layout


@pytest.mark.parametrize("observation", ["state", "features"])
def test_env_passes_the_gymnasium_checker(observation):
    env = gym.make(ENV_ID, seed=0, observation=observation)
    check_env(env.unwrapped)
    assert env.spec.max_episode_steps == 5000
    env.close()


def test_env_steps_follow_the_domain_tables(small_task):
    env = gym.make(ENV_ID, seed=3, **small_task).unwrapped
    domain = env.domain
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=1)
    assert info == {}
    rows, cols = domain.layout.shape
    assert env.observation_space.n == rows * cols * 27
    for _ in range(2000):
        s = env.state
        r, c, _ = domain.decode(s)
        assert obs == (r * cols + c) * domain.n_status + s % domain.n_status
        a = int(rng.integers(6))
        obs, reward, terminated, truncated, info = env.step(a)
        assert env.state == domain.next_state[s, a]
        assert reward == domain.reward[s, a] and not truncated and info == {}
        assert terminated == domain.terminal[env.state]
        if terminated:
            obs, _ = env.reset()


def test_feature_observations_are_the_domain_observations():
    env = FactoryEnv(seed=5, observation="features")
    obs, _ = env.reset(seed=0)
    for a in [0, 2, 1, 3, 4, 5] * 20:
        np.testing.assert_array_equal(obs, env.domain.observation_codes[env.state])
        assert env.observation_space.contains(obs)
        obs, *_ = env.step(a)


def test_reset_is_seeded_and_new_tasks_keep_the_spaces():
    env = gym.make(ENV_ID, seed=2).unwrapped
    first = env.domain
    starts = [env.reset(seed=9)[0] for _ in range(2)]
    assert starts[0] == starts[1]
    env.reset(seed=4, options={"new_task": True})
    layout_a = env.domain.layout
    assert layout_a != first.layout and layout_a.shape == first.layout.shape
    space = env.observation_space
    env2 = gym.make(ENV_ID, seed=2).unwrapped
    env2.reset(seed=4, options={"new_task": True})
    assert env2.domain.layout == layout_a and env2.domain.components == env.domain.components
    assert env2.observation_space == space
    fixed = FactoryEnv(seed=1, layout=load_layout("rooms"), n_components=2)
    fixed.reset(seed=0, options={"new_task": True})
    assert fixed.domain.layout == load_layout("rooms")


def test_same_construction_seed_same_task():
    a, b = FactoryEnv(seed=8), FactoryEnv(seed=8)
    assert a.domain.layout == b.domain.layout and a.domain.components == b.domain.components
    assert FactoryEnv(seed=9).domain.layout != a.domain.layout


def test_render_and_bad_arguments():
    env = FactoryEnv(seed=0, render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    assert text.count("@") == 1 and "needed" in text
    assert FactoryEnv(seed=0).render() is None
    with pytest.raises(ValueError, match="render_mode"):
        FactoryEnv(render_mode="human")
    with pytest.raises(ValueError, match="observation"):
        FactoryEnv(observation="pixels")
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"layout": 1})
    with pytest.raises(ValueError, match="action"):
        env.step(6)


def _fresh(code):
    """Run ``code`` in a fresh interpreter; its stdout."""
    out = subprocess.run(
        [sys.executable, "-W", "error", "-c", textwrap.dedent(code)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    return out.stdout


#: Every env id the package registers, with the class gymnasium must build for it.
REGISTERED = {
    "bayes_featsel/Factory-v0": "FactoryEnv",
    "bayes_featsel/KeyDoor-v0": "KeyDoorEnv",
}


@pytest.mark.parametrize("env_id", sorted(REGISTERED))
def test_gym_make_works_after_import_bayes_featsel(env_id):
    # the gymnasium convention (minigrid, ale-py): importing the package registers its ids
    out = _fresh(
        f"""
        import gymnasium as gym
        import bayes_featsel
        env = gym.make({env_id!r}, seed=0)
        print(env.spec.id, type(env.unwrapped).__name__)
        """
    )
    assert out.split() == [env_id, REGISTERED[env_id]]


@pytest.mark.parametrize("env_id", sorted(REGISTERED))
def test_gym_make_with_the_package_in_the_id_in_a_fresh_interpreter(env_id):
    # "module:id": gymnasium imports the module named before the colon, which registers
    out = _fresh(
        f"""
        import sys
        import gymnasium as gym
        print("bayes_featsel" in sys.modules)
        env = gym.make("bayes_featsel:" + {env_id!r}, seed=0)
        print(env.spec.id, type(env.unwrapped).__name__)
        """
    )
    assert out.split() == ["False", env_id, REGISTERED[env_id]]


def test_every_registered_id_of_the_package_is_tested():
    # a domain that registers an env gets a row above, or this fails
    out = _fresh(
        """
        import gymnasium as gym
        import bayes_featsel
        print(*sorted(k for k in gym.registry if k.startswith("bayes_featsel/")))
        """
    )
    assert out.split() == sorted(REGISTERED)


def test_observations_and_info_are_as_documented():
    # the README: observation="state" is one Discrete index, "features" the ten codes of
    # FEATURES (MultiDiscrete); info is empty, the task is env.unwrapped.domain
    for observation in ("state", "features"):
        env = gym.make(ENV_ID, seed=0, observation=observation)
        obs, info = env.reset(seed=1)
        domain, state = env.unwrapped.domain, env.unwrapped.state
        assert info == {}
        if observation == "state":
            assert isinstance(env.observation_space, gym.spaces.Discrete)
            assert env.observation_space.contains(obs)
        else:
            assert env.observation_space.shape == (len(FEATURES),)
            np.testing.assert_array_equal(obs, domain.observations.values[state])
        obs, reward, terminated, truncated, info = env.step(0)
        assert info == {}
        if observation == "features":
            np.testing.assert_array_equal(obs, domain.observations.values[env.unwrapped.state])
    assert factory.FactoryEnv is FactoryEnv and factory.ENV_ID == ENV_ID
    # the factory's names are the factory folder's, not the top level's
    assert not hasattr(bfs, "FactoryEnv") and not hasattr(bfs, "ENV_ID")


def test_gym_make_with_the_module_in_the_id_or_after_importing_the_env_module():
    out = _fresh(
        """
        import gymnasium as gym
        env = gym.make("bayes_featsel.domains.factory.env:bayes_featsel/Factory-v0", seed=0)
        print(env.spec.id, type(env.unwrapped).__name__, env.spec.max_episode_steps)
        try:
            gym.make("bayes_featsel.domains.factory.env:Factory-v0")
        except gym.error.NameNotFound:
            print("short-id-not-found")
        """
    )
    assert out.split() == [ENV_ID, "FactoryEnv", "5000", "short-id-not-found"]
    out = _fresh(
        """
        import gymnasium as gym
        import bayes_featsel.domains.factory.env
        from bayes_featsel.domains.factory.env import ENV_ID, register
        register()  # idempotent
        env = gym.make(ENV_ID, seed=1, observation="features")
        print(env.spec.id, env.observation_space.shape)
        """
    )
    assert out.split() == [ENV_ID, "(10,)"]


@pytest.mark.parametrize("observation", ["state", "features"])
def test_a_pickled_or_copied_env_plays_on_as_the_original(observation):
    import copy
    import pickle

    env = FactoryEnv(seed=4, observation=observation)
    env.reset(seed=2)
    for a in [0, 2, 1, 3]:
        env.step(a)
    twins = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    actions = np.random.default_rng(1).integers(6, size=300).tolist()
    for a in actions:
        want = env.step(a)
        for twin in twins:
            got = twin.step(a)
            np.testing.assert_array_equal(got[0], want[0])
            assert got[1:] == want[1:] and twin.state == env.state
        if want[2]:
            seed = a + 7
            first = env.reset(seed=seed)[0]
            for twin in twins:
                np.testing.assert_array_equal(twin.reset(seed=seed)[0], first)
