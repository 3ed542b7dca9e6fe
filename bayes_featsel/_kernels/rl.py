"""numba kernels for planning and Q-learning on precomputed MDP tables (floor 0, no xarray).

Every kernel takes plain arrays: ``next_state`` int64 ``(n_states, n_actions)``, ``reward``
float64 of the same shape, ``terminal`` bool ``(n_states,)``.

Random numbers: the Q-learning kernel carries its own SplitMix64 generator (Steele, Lea &
Flood 2014; passes BigCrush) in a local variable, read from and written back to its
``rng_state`` argument, which starts at a seed the caller draws from its
``np.random.Generator``, so a run depends only on its arguments.  It
replaces numba's ``np.random`` (seeded with ``np.random.seed``), whose per-call cost was about
40 % of a Q-learning step here (41 → 63 M steps/s for ε-greedy, 30 → 53 M for ε-QPAP on a
15×15 task).

Chunks: a running kernel cannot be interrupted (Ctrl-C is only seen by Python between
calls), so every kernel that can run long does a bounded amount of work per call (``budget``:
steps, or states backed up) and keeps its whole state in small arrays that the caller passes
back in: the generator's state, the position (episode, step, state; sweep, state; rollout,
step, state) and the running floats (ε, α^Q, the partial return; the sweep's largest change;
γ^step).  A run cut into chunks performs exactly the same floating-point operations in the
same order as one uncut call, so the same seed gives the same bytes whatever the chunk size.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _backup(
    next_state: np.ndarray, reward: np.ndarray, gamma: float, V: np.ndarray, s: int, delta: float
) -> float:
    """Gauss–Seidel backup of the state ``s``: V[s] = max_a R(s, a) + γ V(s'), in place.

    Parameters
    ----------
    next_state, reward : np.ndarray
        The task's tables, ``(n_states, n_actions)``.
    gamma : float
        The discount γ.
    V : np.ndarray
        float64 ``(n_states,)``, updated at ``s``.
    s : int
        A non-terminal state (a signed or an unsigned integer).
    delta : float
        The largest change so far.

    Returns
    -------
    float
        max(delta, |ΔV(s)|).
    """
    best = -np.inf
    for a in range(next_state.shape[1]):
        q = reward[s, a] + gamma * V[next_state[s, a]]
        if q > best:
            best = q
    d = abs(best - V[s])
    if d > delta:
        delta = d
    V[s] = best
    return delta


#: ``value_iteration_kernel`` status: more work to do, converged, out of sweeps, diverged.
VI_RUNNING, VI_CONVERGED, VI_MAX_ITER, VI_NON_FINITE = 0, 1, 2, 3


@njit(cache=True)
def value_iteration_kernel(
    next_state: np.ndarray,
    reward: np.ndarray,
    terminal: np.ndarray,
    gamma: float,
    tol: float,
    max_iter: int,
    V: np.ndarray,
    position: np.ndarray,
    delta_state: np.ndarray,
    budget: int,
) -> int:
    """Gauss–Seidel value iteration, resumable: at most ``budget`` states per call.

    ``V`` (float64 ``(n_states,)``, zero at the first call; V = 0 at terminals) is updated in
    place.  ``position`` int64 ``[sweeps, next state]`` (``[0, 0]`` at the first call) and
    ``delta_state`` float64 ``[max |ΔV| of the current sweep]`` carry the rest of the state
    between calls.  Returns :data:`VI_RUNNING` (call again), :data:`VI_CONVERGED` (the last
    sweep changed V by at most ``tol``), :data:`VI_MAX_ITER` (``max_iter`` sweeps done) or
    :data:`VI_NON_FINITE` (a sweep's change was not finite: a value overflowed to ±inf or
    became NaN).
    """
    n_states = next_state.shape[0]
    sweeps = position[0]
    first = position[1]
    delta = delta_state[0]
    left = budget
    status = VI_MAX_ITER
    while sweeps < max_iter:
        if first == 0:
            delta = 0.0
        stop = min(n_states, first + left)
        left -= stop - first
        if first == 0 and stop == n_states:  # one whole sweep
            for s in range(n_states):
                if not terminal[s]:
                    delta = _backup(next_state, reward, gamma, V, s, delta)
        else:
            for k in range(stop - first):
                # An unsigned index needs no wraparound check: ``for s in range(first,
                # stop)`` was 30 % slower than the ``range(n_states)`` of one uncut sweep,
                # this is within 3 %.
                u = np.uint64(first + k)
                if not terminal[u]:
                    delta = _backup(next_state, reward, gamma, V, u, delta)
        if stop < n_states:  # out of budget within the sweep
            first = stop
            status = VI_RUNNING
            break
        sweeps += 1
        first = 0
        if not delta < np.inf:  # a value overflowed: d = inf, or NaN from inf - inf
            status = VI_NON_FINITE
            break
        if delta <= tol:
            status = VI_CONVERGED
            break
        if left == 0 and sweeps < max_iter:
            status = VI_RUNNING
            break
    position[0] = sweeps
    position[1] = first
    delta_state[0] = delta
    return status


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
    returns: np.ndarray,
    discounted: np.ndarray,
    steps: np.ndarray,
    completed: np.ndarray,
    visited: np.ndarray,
    stamp: np.ndarray,
    position: np.ndarray,
    gain: np.ndarray,
    budget: int,
) -> bool:
    """Follow the deterministic policy ``action[s]`` from each start, resumable.

    Stops at a terminal state, after ``max_steps`` steps, or on revisiting a state (a
    deterministic policy that revisits a state loops forever).  Fills, per start, the
    undiscounted and discounted returns, the steps and whether the task was completed
    (float64 / float64 / int64 / bool ``(n_starts,)``, zero at the first call), and the bool
    mask ``visited`` of the states where an action was taken (``(n_states,)``, False at the
    first call).  ``stamp`` (int64 ``(n_states,)``, -1 at the first call) marks the states
    each rollout has passed.  ``position`` int64 ``[rollout, step, state]`` (``[0, 0, -1]``
    at the first call) and ``gain`` float64 ``[γ^step]`` carry the current rollout between
    calls.  At most ``budget`` steps per call; returns True when every rollout is done.
    """
    n = starts.shape[0]
    i = position[0]
    t = position[1]
    s = position[2]
    g = gain[0]
    left = budget
    while i < n:
        if s < 0:
            s = starts[i]
            g = 1.0
            t = 0
        while t < max_steps and not terminal[s] and stamp[s] != i:
            if left == 0:
                position[0] = i
                position[1] = t
                position[2] = s
                gain[0] = g
                return False
            left -= 1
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
        i += 1
        s = -1
    position[0] = i
    position[1] = 0
    position[2] = -1
    return True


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
    returns: np.ndarray,
    steps: np.ndarray,
    collision: np.ndarray,
    count_collisions: bool,
    collisions: np.ndarray,
    rng_state: np.ndarray,
    position: np.ndarray,
    running: np.ndarray,
    gamma: float,
    epsilon_decay: float,
    learning_rate_decay: float,
    max_steps: int,
    budget: int,
) -> bool:
    """ε-greedy Q-learning, or ε-QPAP (paper Algorithm 1) when ``use_prior``; resumable.

    ``Q`` and ``tried`` (bool ``(n_states, n_actions)``: the action was taken at the state,
    so its Q-value was updated) are modified in place, and so are ``returns`` (float64),
    ``steps`` and ``collisions`` (int64), ``(episodes,)``: the undiscounted return, the
    number of steps and, when ``count_collisions``, the number of steps whose (state,
    action) is marked in ``collision`` (bool ``(n_states, n_actions)``) of each episode.
    Without ``count_collisions``, ``collision`` and ``collisions`` are never read or written
    (placeholders of any size will do).  The caller guarantees that every entry of
    ``starts`` and of ``next_state`` is a state index (no bounds checks here).  With
    probability ε the action is explored: uniformly, or ``a ~ θ_φ(s)`` by inverting
    ``cum_prior[s]`` (from :func:`cumulative_prior`).  Otherwise it is greedy on Q, the
    first of tied maxima (as ``np.argmax``).  ε and α^Q are multiplied by their decay after
    each episode.

    The state carried between calls, updated in place: ``rng_state`` uint64 ``[SplitMix64
    state]`` (the seed at the first call); ``position`` int64 ``[episode, step, state,
    collisions so far in the episode]`` (``[0, 0, -1, 0]`` at the first call: state -1
    means the episode's start is still to be drawn); ``running`` float64 ``[ε, α^Q, partial
    return]`` (``[epsilon, learning_rate, 0]`` at the first call).  At most ``budget``
    (≥ 1) steps per call; returns True when all ``len(returns)`` episodes are done.
    """
    x = rng_state[0]
    first = position[0]
    t = position[1]
    s = position[2]
    c = position[3]
    eps = running[0]
    lr = running[1]
    total = running[2]
    episodes = returns.shape[0]
    n_actions = Q.shape[1]
    n_starts = starts.shape[0]
    left = budget
    ep = first
    # (A ``for`` over the episodes, as before chunking: a ``while`` was 2-3 % slower.)
    for ep in range(first, episodes):
        if s < 0:  # a new episode: draw its start
            x, u = _uniform(x)
            s = starts[min(int(u * n_starts), n_starts - 1)]
            total = 0.0
            t = 0
            c = 0
        stop = max_steps if max_steps - t <= left else t + left
        left -= stop - t
        while t < stop:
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
            if count_collisions:
                c += collision[s, a]
            total += r
            t += 1
            s = s2
            if terminal[s]:
                break
        left += stop - t  # the steps not taken (the episode ended early)
        if t < max_steps and not terminal[s]:  # out of budget within episode ep
            break
        returns[ep] = total
        steps[ep] = t
        if count_collisions:
            collisions[ep] = c
        eps *= epsilon_decay
        lr *= learning_rate_decay
        s = -1
        if left == 0:  # out of budget at the end of episode ep
            ep += 1
            break
    else:
        ep = episodes
    rng_state[0] = x
    position[0] = ep
    position[1] = t
    position[2] = s
    position[3] = c
    running[0] = eps
    running[1] = lr
    running[2] = total
    return ep >= episodes
