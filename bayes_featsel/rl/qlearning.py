r"""Q-learning: plain ε-greedy, and ε-QPAP with an action prior (paper Algorithm 1).

The learning rate is α^Q (argument ``learning_rate``); α is kept for the Dirichlet counts.
The loop runs in a numba kernel on the domain's precomputed tables, in chunks of
``CHUNK_STEPS`` = 2**20 steps (within an episode too), so Ctrl-C stops it.  The kernel's
whole state (Q, its generator, the episode, step and state, ε, α^Q and the partial return)
goes from one chunk to the next, so the chunks change no result.
"""

from __future__ import annotations

import functools
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import SeedLike, check_int, check_real, check_seed, check_theta_kind
from bayes_featsel._kernels.rl import cumulative_prior, q_learning_kernel
from bayes_featsel._rng import kernel_seed
from bayes_featsel.memory import check_allocation
from bayes_featsel.rl.planning import (
    CHUNK_STEPS,
    MAX_COUNT,
    MAX_STEPS,
    _actions_of,
    check_gamma,
    check_starts,
    non_finite_message,
    tables,
)

__all__ = ["QLearningResult", "q_learning"]

#: Per-episode arrays up to this size (65 536 episodes; 43 690 counting collisions) are not
#: checked against the memory budget: they always fit, and the check reads the limits of the
#: process (60 µs, 3 % of a 100-episode run on the 15×15 task).
_UNCHECKED_BYTES = 2**20
#: The kernel's ``collision`` argument for a domain without the table (never read).
_NO_COLLISION = np.zeros((1, 1), dtype=np.bool_)
#: Its ``collisions`` argument then (never written).
_NO_COLLISIONS = np.zeros(0, dtype=np.int64)


def _no_collisions(episodes: int) -> np.ndarray:
    """Zero collisions in each of ``episodes`` episodes: read-only, 8 bytes in all."""
    return np.broadcast_to(np.int64(0), (episodes,))


@dataclass(frozen=True)
class QLearningResult:
    """What :func:`q_learning` learned.

    Attributes
    ----------
    Q : xr.DataArray
        Learned action values, dims (``state``, ``action``), with the ``terminal`` coord and
        the settings in ``attrs`` (built on first access from ``q_values``).
    q_values : np.ndarray
        The same values as a plain float64 ``(n_states, n_actions)`` array.
    returns : np.ndarray
        Undiscounted sum of rewards of each episode, ``(episodes,)`` (the paper's curves).
    steps : np.ndarray
        int64, steps of each episode.
    collisions : np.ndarray
        int64 ``(episodes,)``: the steps of each episode whose (state, action) is marked in
        the domain's optional ``collision`` table (the factory: a move into a wall or off
        the grid, reward −100, the robot stays; :class:`~bayes_featsel.Domain`).
        A domain without that table has no collisions: then a read-only array of zeros
        that takes no memory (``np.broadcast_to``), as when not given.
    updated : np.ndarray
        bool ``(n_states,)``: the state's Q-values were updated at least once
        (``tried.any(axis=1)``).
    tried : np.ndarray
        bool ``(n_states, n_actions)``: the action was taken at the state at least once, so
        its Q-value was updated; an untried action still holds ``q_init``.
    settings : dict
        The arguments of the run (method, ε, α^Q, γ, decays, step cap).
    """

    q_values: np.ndarray
    returns: np.ndarray
    steps: np.ndarray
    updated: np.ndarray
    tried: np.ndarray = field(repr=False)
    terminal: np.ndarray = field(repr=False)
    actions: tuple = field(repr=False)
    settings: dict = field(default_factory=dict)
    collisions: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.collisions is None:  # not counted: no collision table, so none
            object.__setattr__(self, "collisions", _no_collisions(len(self.returns)))

    @functools.cached_property
    def Q(self) -> xr.DataArray:
        """Learned Q as ``xr.DataArray`` (``state``, ``action``)."""
        return xr.DataArray(
            self.q_values,
            dims=("state", "action"),
            coords={"action": list(self.actions), "terminal": ("state", self.terminal)},
            attrs=dict(self.settings),
        )


def _cumulative_prior(theta: Any, shape: tuple[int, int]) -> np.ndarray:
    """Validate θ rows and return their row-wise cumulative sums for the kernel."""
    check_theta_kind(theta, "theta")
    theta = theta.values if isinstance(theta, xr.DataArray) else theta
    theta = np.asarray(theta)
    if theta.shape != shape:
        raise ValueError(
            f"theta must have shape (n_states, n_actions) = {shape}, got {theta.shape}"
        )
    if theta.dtype.kind not in "fiu":
        raise TypeError(f"theta must hold real numbers, got dtype {theta.dtype}")
    theta = np.ascontiguousarray(theta, dtype=np.float64)
    cum, bad = cumulative_prior(theta, 1e-6)
    if bad >= 0:
        raise ValueError(
            f"theta rows must be θ per state: finite, >= 0 and summing to 1; row {bad} is "
            f"{theta[bad].tolist()}"
        )
    return cum


def _collision_table(domain: Any, shape: tuple[int, int]) -> np.ndarray | None:
    """The domain's optional ``collision`` table, checked; None when it has none."""
    table = getattr(domain, "collision", None)
    if table is None:
        return None
    table = np.asarray(table)
    if table.dtype != np.bool_:
        raise TypeError(f"domain.collision must hold bools, got dtype {table.dtype}")
    if table.shape != shape:
        raise ValueError(
            f"domain.collision must have the shape (n_states, n_actions) = {shape} of "
            f"next_state, got {table.shape}"
        )
    return np.ascontiguousarray(table)


def q_learning(
    domain: Any,
    episodes: int,
    *,
    theta: np.ndarray | None = None,
    epsilon: float = 0.9,
    learning_rate: float = 0.5,
    gamma: float = 0.99,
    epsilon_decay: float = 0.99,
    learning_rate_decay: float = 0.99,
    max_steps: int = 5000,
    q_init: float | np.ndarray = 0.0,
    seed: SeedLike = None,
) -> QLearningResult:
    r"""Learn Q by ε-greedy Q-learning, or by ε-QPAP (Algorithm 1) when ``theta`` is given.

    Each episode starts at a state drawn uniformly from ``domain.start_states`` and runs
    until a terminal state or ``max_steps`` steps.  At each step, with probability ε the
    action is explored — uniformly over A, or :math:`a \sim \theta_{\phi(s)}` (ε-QPAP, the
    same law as θ ~ Dir(α) then a ~ θ, DESIGN.md §2) — else it is
    :math:`\arg\max_a Q(s, a)` (the first of tied maxima, as ``np.argmax``).  Then
    (Algorithm 1, line 8)

    .. math:: Q(s,a) \leftarrow Q(s,a) + \alpha^Q [r + \gamma \max_{a'} Q(s',a') - Q(s,a)],

    with :math:`\max_{a'} Q(s', a') = 0` at terminal s'.  ε and α^Q are multiplied by
    ``epsilon_decay`` and ``learning_rate_decay`` after each episode.

    Parameters
    ----------
    domain : FactoryDomain
        The task (``next_state``, ``reward``, ``terminal``, ``start_states``, and optionally
        ``collision``); the tables are checked (:func:`~bayes_featsel.rl.planning.tables`;
        ``collision`` must be bool of ``next_state``'s shape) and every start state must be
        a non-terminal state index, else ``ValueError``.
    episodes : int
        Number of episodes K, at most 2**31 − 1; the per-episode ``returns`` and ``steps``
        (16 bytes an episode), and ``collisions`` where the domain has a ``collision`` table
        (8 more), must also fit the memory budget
        (:func:`bayes_featsel.set_memory_budget`).
    theta : np.ndarray, optional
        θ_φ(s) per state, float ``(n_states, n_actions)``, rows summing to 1, as returned by
        ``bayes_featsel.prior_table(counts, domain.observations)``.  None: uniform
        exploration (plain ε-greedy).  A θ table only: α⁰ (a scalar or pseudo-counts), a
        count tensor or a fitted prior is a ``TypeError`` naming where it goes instead.
    epsilon : float, default 0.9
        Initial exploration probability ε (paper: 0.9).
    learning_rate : float, default 0.5
        Initial learning rate α^Q (paper: 0.5).
    gamma : float, default 0.99
        Discount factor γ (paper: 0.99).
    epsilon_decay, learning_rate_decay : float, default 0.99
        Per-episode annealing factors of ε and α^Q (1 keeps them fixed).
    max_steps : int, default 5000
        Step cap per episode, at most 2**62.
    q_init : float or np.ndarray, default 0.0
        Initial Q: a constant, or an ``(n_states, n_actions)`` array (e.g. to continue).
    seed : int, np.random.Generator or None
        Seed or generator; the same seed gives the same run.

    Returns
    -------
    QLearningResult
        ``Q`` (``state``, ``action``; ``q_values`` as a plain array), ``returns``, ``steps``
        and ``collisions`` per episode, ``updated`` (states) and ``tried`` (state-action
        pairs).

    Raises
    ------
    TypeError
        When ``theta`` is not a θ table (not a two-dim array), or another argument is of
        the wrong kind.
    ValueError
        On a bad argument, or when the learned Q is not finite (the rewards are too large
        for float64 with this γ).
    KeyboardInterrupt
        On Ctrl-C: the compiled loop runs 2**20 steps at a time (within an episode too) and
        Python sees the signal between them, within tens of milliseconds.
    bayes_featsel.MemoryBudgetError
        When ``returns``, ``steps`` and ``collisions`` for ``episodes`` would not fit the
        memory budget.
    """
    nxt, rew, term = tables(domain)
    episodes = check_int(episodes, "episodes", 0, MAX_COUNT)
    epsilon = check_real(epsilon, "epsilon", 0.0, 1.0)
    learning_rate = check_real(learning_rate, "learning_rate", 0.0, 1.0)
    gamma = check_gamma(gamma)
    epsilon_decay = check_real(epsilon_decay, "epsilon_decay", 0.0, 1.0)
    learning_rate_decay = check_real(learning_rate_decay, "learning_rate_decay", 0.0, 1.0)
    max_steps = check_int(max_steps, "max_steps", 1, MAX_STEPS)
    starts = getattr(domain, "start_states", None)
    if starts is None:
        raise TypeError(f"domain must have start_states, got {type(domain).__name__}")
    starts = check_starts(starts, term, "domain.start_states", non_terminal=True)
    rng = check_seed(seed, "seed")
    collision = _collision_table(domain, nxt.shape)
    per_episode = 16 if collision is None else 24
    if per_episode * episodes > _UNCHECKED_BYTES:
        check_allocation(
            per_episode * episodes,
            f"q_learning's returns and steps of {episodes} episodes (float64 and int64)"
            + ("" if collision is None else ", and their collisions (int64)"),
            "run fewer episodes per call, continuing from the learned Q with "
            "q_init=result.q_values (and the decayed epsilon and learning_rate)",
        )
    if isinstance(q_init, numbers.Real) and not isinstance(q_init, bool):
        Q = np.full(nxt.shape, float(q_init))
    else:
        Q = np.array(
            q_init.values if isinstance(q_init, xr.DataArray) else q_init, dtype=np.float64
        )
        if Q.shape != nxt.shape:
            raise ValueError(f"q_init must be a number or of shape {nxt.shape}, got {Q.shape}")
    if not np.isfinite(Q).all():
        raise ValueError("q_init must be finite")
    Q[term] = 0.0
    if theta is None:
        cum = np.ones((1, 1))
    else:
        cum = _cumulative_prior(theta, nxt.shape)
    tried = np.zeros(nxt.shape, dtype=np.bool_)
    returns = np.zeros(episodes)
    steps = np.zeros(episodes, dtype=np.int64)
    count = collision is not None
    if count:
        collisions = np.zeros(episodes, dtype=np.int64)
    else:  # the kernel reads and writes neither placeholder
        collision, collisions = _NO_COLLISION, _NO_COLLISIONS
    # The kernel's state between chunks: generator, (episode, step, state, collisions so far
    # in the episode), (ε, α^Q, return).
    rng_state = np.array([kernel_seed(rng)], dtype=np.uint64)
    position = np.array([0, 0, -1, 0], dtype=np.int64)
    running = np.array([epsilon, learning_rate, 0.0])
    while not q_learning_kernel(  # CHUNK_STEPS steps a call: Ctrl-C is seen between calls
        nxt, rew, term, starts, cum, theta is not None, Q, tried, returns, steps,
        collision, count, collisions, rng_state, position, running, gamma, epsilon_decay,
        learning_rate_decay, max_steps, CHUNK_STEPS,
    ):  # fmt: skip
        pass
    if not np.isfinite(Q).all():
        q_max = float(np.abs(q_init).max()) if np.size(q_init) else 0.0
        raise ValueError(non_finite_message("q_learning", "the learned Q", rew, gamma, q_max))
    settings = {
        "method": "epsilon-QPAP" if theta is not None else "epsilon-greedy",
        "episodes": episodes, "epsilon": epsilon, "learning_rate": learning_rate,
        "gamma": gamma, "epsilon_decay": epsilon_decay,
        "learning_rate_decay": learning_rate_decay, "max_steps": max_steps,
    }  # fmt: skip
    return QLearningResult(
        q_values=Q,
        returns=returns,
        steps=steps,
        collisions=collisions if count else _no_collisions(episodes),
        updated=tried.any(axis=1),
        tried=tried,
        terminal=term,
        actions=tuple(_actions_of(domain, Q.shape[1])),
        settings=settings,
    )
