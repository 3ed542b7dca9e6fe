"""numba kernels for planning and Q-learning on precomputed MDP tables (floor 0, no xarray).

Every kernel takes plain arrays: ``next_state`` int64 ``(n_states, n_actions)``, ``reward``
float64 of the same shape, ``terminal`` bool ``(n_states,)``.

Random numbers: the Q-learning kernel carries its own SplitMix64 generator (Steele, Lea &
Flood 2014; passes BigCrush) in a local variable, seeded from a ``seed`` argument that the
caller draws from its ``np.random.Generator``, so a run depends only on its arguments.  It
replaces numba's ``np.random`` (seeded with ``np.random.seed``), whose per-call cost was about
40 % of a Q-learning step here (41 → 63 M steps/s for ε-greedy, 30 → 53 M for ε-QPAP on a
15×15 task).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def value_iteration_kernel(
    next_state: np.ndarray,
    reward: np.ndarray,
    terminal: np.ndarray,
    gamma: float,
    tol: float,
    max_iter: int,
) -> tuple[np.ndarray, int, float]:
    """Gauss–Seidel value iteration; returns (V, sweeps, last max |ΔV|).  V = 0 at terminals."""
    n_states, n_actions = next_state.shape
    V = np.zeros(n_states)
    delta = np.inf
    sweeps = 0
    while sweeps < max_iter:
        sweeps += 1
        delta = 0.0
        for s in range(n_states):
            if terminal[s]:
                continue
            best = -np.inf
            for a in range(n_actions):
                q = reward[s, a] + gamma * V[next_state[s, a]]
                if q > best:
                    best = q
            d = abs(best - V[s])
            if d > delta:
                delta = d
            V[s] = best
        if delta <= tol:
            break
    return V, sweeps, delta


@njit(cache=True)
def q_from_v(
    next_state: np.ndarray, reward: np.ndarray, terminal: np.ndarray, V: np.ndarray, gamma: float
) -> np.ndarray:
    """Q(s, a) = R(s, a) + γ V(s'), with Q = 0 at terminal states."""
    n_states, n_actions = next_state.shape
    Q = np.zeros((n_states, n_actions))
    for s in range(n_states):
        if terminal[s]:
            continue
        for a in range(n_actions):
            Q[s, a] = reward[s, a] + gamma * V[next_state[s, a]]
    return Q


@njit(cache=True)
def greedy_rollouts(
    next_state: np.ndarray,
    reward: np.ndarray,
    terminal: np.ndarray,
    action: np.ndarray,
    starts: np.ndarray,
    max_steps: int,
    gamma: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Follow the deterministic policy ``action[s]`` from each start.

    Stops at a terminal state, after ``max_steps`` steps, or on revisiting a state (a
    deterministic policy that revisits a state loops forever).  Returns the undiscounted and
    discounted returns, the steps, whether the task was completed, and a bool mask of the
    states where an action was taken.
    """
    n_states = next_state.shape[0]
    n = starts.shape[0]
    returns = np.zeros(n)
    discounted = np.zeros(n)
    steps = np.zeros(n, dtype=np.int64)
    completed = np.zeros(n, dtype=np.bool_)
    visited = np.zeros(n_states, dtype=np.bool_)
    stamp = np.full(n_states, -1, dtype=np.int64)
    for i in range(n):
        s = starts[i]
        g = 1.0
        t = 0
        while t < max_steps and not terminal[s] and stamp[s] != i:
            stamp[s] = i
            visited[s] = True
            a = action[s]
            r = reward[s, a]
            returns[i] += r
            discounted[i] += g * r
            g *= gamma
            s = next_state[s, a]
            t += 1
        steps[i] = t
        completed[i] = terminal[s]
    return returns, discounted, steps, completed, visited


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


@njit(inline="always")
def _uniform(x: np.uint64) -> tuple[np.uint64, float]:
    """One SplitMix64 step: the new state and a uniform double in [0, 1) (53 bits)."""
    x = x + _GOLDEN
    z = x
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    z = z ^ (z >> np.uint64(31))
    return x, (z >> np.uint64(11)) * _TO_UNIT


@njit(cache=True)
def uniforms(seed: int, n: int) -> np.ndarray:
    """``n`` uniforms from the generator of :func:`q_learning_kernel` (for tests)."""
    x = np.uint64(seed)
    out = np.empty(n)
    for i in range(n):
        x, out[i] = _uniform(x)
    return out


@njit(cache=True)
def cumulative_prior(theta: np.ndarray, atol: float) -> tuple[np.ndarray, int]:
    """Row-wise cumulative θ for inverse-CDF sampling, and the first invalid row (or -1).

    A row is invalid when it has a negative or non-finite entry or does not sum to 1 within
    ``atol``.  Rows are normalised, and set to exactly 1 from their last action of non-zero
    θ on, so that a uniform in [0, 1) never lands on an action of zero θ.
    """
    n_states, n_actions = theta.shape
    cum = np.empty((n_states, n_actions))
    for s in range(n_states):
        total = 0.0
        last = 0
        for a in range(n_actions):
            p = theta[s, a]
            if not (p >= 0.0 and p < np.inf):
                return cum, s
            if p > 0.0:
                last = a
            total += p
        if abs(total - 1.0) > atol:
            return cum, s
        acc = 0.0
        for a in range(n_actions):
            acc += theta[s, a] / total
            cum[s, a] = acc if a < last else 1.0
    return cum, -1


@njit(cache=True)
def q_learning_kernel(
    next_state: np.ndarray,
    reward: np.ndarray,
    terminal: np.ndarray,
    starts: np.ndarray,
    cum_prior: np.ndarray,
    use_prior: bool,
    Q: np.ndarray,
    tried: np.ndarray,
    episodes: int,
    epsilon: float,
    learning_rate: float,
    gamma: float,
    epsilon_decay: float,
    learning_rate_decay: float,
    max_steps: int,
    seed: int,
) -> tuple[np.ndarray, np.ndarray]:
    """ε-greedy Q-learning, or ε-QPAP (paper Algorithm 1) when ``use_prior``.

    ``Q`` and ``tried`` (bool ``(n_states, n_actions)``: the action was taken at the state,
    so its Q-value was updated) are modified in place.  The caller guarantees that every
    entry of ``starts`` and of ``next_state`` is a state index (no bounds checks here).
    With probability ε the action is explored: uniformly, or ``a ~ θ_φ(s)`` by inverting
    ``cum_prior[s]`` (from :func:`cumulative_prior`).  Otherwise it is greedy on Q, the
    first of tied maxima (as ``np.argmax``).  ε and α^Q are multiplied by their decay after
    each episode.  Returns the undiscounted return and the number of steps of each episode.
    """
    x = np.uint64(seed)
    n_actions = Q.shape[1]
    n_starts = starts.shape[0]
    returns = np.zeros(episodes)
    steps = np.zeros(episodes, dtype=np.int64)
    eps = epsilon
    lr = learning_rate
    for ep in range(episodes):
        x, u = _uniform(x)
        s = starts[min(int(u * n_starts), n_starts - 1)]
        total = 0.0
        t = 0
        while t < max_steps:
            x, u = _uniform(x)
            if u < eps:
                # Given u < ε, u / ε is uniform on [0, 1): one draw decides and explores.
                v = u / eps
                if use_prior:
                    # a = #{b : cum[b] <= v}, the first b with v < cum[b] (branch-free).
                    a = 0
                    for b in range(n_actions - 1):
                        a += v >= cum_prior[s, b]
                else:
                    a = min(int(v * n_actions), n_actions - 1)
            else:
                best = Q[s, 0]
                a = 0
                for b in range(1, n_actions):
                    if Q[s, b] > best:
                        best = Q[s, b]
                        a = b
            s2 = next_state[s, a]
            r = reward[s, a]
            if terminal[s2]:
                target = r
            else:
                m = Q[s2, 0]
                for b in range(1, n_actions):
                    if Q[s2, b] > m:
                        m = Q[s2, b]
                target = r + gamma * m
            Q[s, a] += lr * (target - Q[s, a])
            tried[s, a] = True
            total += r
            t += 1
            s = s2
            if terminal[s]:
                break
        returns[ep] = total
        steps[ep] = t
        eps *= epsilon_decay
        lr *= learning_rate_decay
    return returns, steps
