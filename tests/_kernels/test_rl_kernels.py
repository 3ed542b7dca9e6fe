"""The Q-learning kernel against a plain Python replay of the same random stream."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_featsel.rl import q_learning

PROCURE = 4  # the factory's action index of "procure"



def plain_q_learning(domain, episodes, seed, *, theta=None, epsilon=0.9, learning_rate=0.5,
                     gamma=0.99, decay=0.99, max_steps=5000):  # fmt: skip
    """Algorithm 1 in a plain Python loop on the kernel's stream of uniforms.

    The kernel draws one uniform for each episode's start and one for each step (explore if
    u < ε, then u / ε picks the action); ``uniforms`` gives that stream.  Returns Q and, per
    episode, the return, the steps, the steps marked in ``domain.collision`` and the steps
    of reward −100.
    """
    from bayes_featsel._kernels.rl import uniforms
    from bayes_featsel._rng import kernel_seed

    nxt, rew, term, starts = domain.next_state, domain.reward, domain.terminal, domain.start_states
    n_actions = nxt.shape[1]
    draws = iter(uniforms(kernel_seed(np.random.default_rng(seed)), episodes * (max_steps + 1)))
    if theta is not None:  # first b with v < cum[b]; 1 from the last action of mass on
        cum = np.cumsum(theta / theta.sum(axis=1, keepdims=True), axis=1)
        for s in range(len(cum)):
            cum[s, np.flatnonzero(theta[s] > 0).max() :] = 1.0
    Q = np.zeros(nxt.shape)
    eps, lr = epsilon, learning_rate
    out = []
    for _ in range(episodes):
        s = int(starts[min(int(next(draws) * len(starts)), len(starts) - 1)])
        total, t, marked, minus100 = 0.0, 0, 0, 0
        while t < max_steps:
            u = next(draws)
            if u < eps:
                v = u / eps
                if theta is None:
                    a = min(int(v * n_actions), n_actions - 1)
                else:
                    a = sum(int(v >= cum[s, b]) for b in range(n_actions - 1))
            else:
                a = int(np.argmax(Q[s]))
            s2, r = int(nxt[s, a]), float(rew[s, a])
            target = r if term[s2] else r + gamma * Q[s2].max()
            Q[s, a] += lr * (target - Q[s, a])
            marked += bool(domain.collision[s, a])
            minus100 += r == -100.0
            total += r
            t += 1
            s = s2
            if term[s]:
                break
        out.append((total, t, marked, minus100))
        eps *= decay
        lr *= decay
    return Q, np.array(out)


@pytest.mark.parametrize("prior", [False, True], ids=["epsilon-greedy", "epsilon-QPAP"])
def test_collisions_match_a_plain_replay_of_the_same_episodes(tiny, prior):
    theta = None
    if prior:
        theta = np.random.default_rng(0).dirichlet(np.ones(6), size=tiny.n_states)
        theta[:, PROCURE] = 0.0  # an action without mass, as priors have
        theta /= theta.sum(axis=1, keepdims=True)
    for seed in (0, 1, 7):
        result = q_learning(tiny, 25, theta=theta, max_steps=300, seed=seed)
        Q, plain = plain_q_learning(tiny, 25, seed, theta=theta, max_steps=300)
        np.testing.assert_array_equal(result.returns, plain[:, 0])
        np.testing.assert_array_equal(result.steps, plain[:, 1])
        np.testing.assert_allclose(result.q_values, Q, rtol=1e-12, atol=1e-12)
        assert result.collisions.dtype == np.int64 and result.collisions.shape == (25,)
        np.testing.assert_array_equal(result.collisions, plain[:, 2])
        # in the factory only a collision costs −100: the count is the steps of that reward
        np.testing.assert_array_equal(result.collisions, plain[:, 3])
        assert result.collisions.sum() > 0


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
