"""Exact planning on the MDP tables: value iteration, tie-aware optimal sets, greedy rollouts.

A *domain* here is anything with the arrays ``next_state[s, a]`` (int), ``reward[s, a]``
(float), ``terminal[s]`` (bool), ``start_states`` and the labels ``actions``, such as a
:class:`bayes_featsel.FactoryDomain`.

The compiled loops run in chunks of bounded work (:data:`CHUNK_STEPS`,
:data:`CHUNK_BACKUPS`), so Ctrl-C stops a long call within a fraction of a second; the chunks
change no result (see :mod:`bayes_featsel._kernels.rl`).  Counts that become C integers are
bounded: :data:`MAX_COUNT` for counts of sweeps or episodes, :data:`MAX_STEPS` for step caps.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int, check_real
from bayes_featsel._kernels.rl import (
    VI_MAX_ITER,
    VI_NON_FINITE,
    VI_RUNNING,
    greedy_rollouts,
    q_from_v,
    value_iteration_kernel,
)

__all__ = [
    "GreedyEvaluation",
    "Trajectory",
    "evaluate_greedy",
    "greedy_policy",
    "greedy_rollout",
    "optimal_actions",
    "value_iteration",
]

#: Largest count of sweeps (``max_iter``) or episodes: the C int32 maximum, far beyond any
#: run that ends (2³¹ − 1 sweeps of even a tiny domain take hours).
MAX_COUNT = 2**31 - 1
#: Largest step cap (``max_steps``): step counters are C int64, and 2⁶² leaves them room.
MAX_STEPS = 2**62
#: Steps per call of a compiled Q-learning or rollout loop: 2²⁰, so Ctrl-C is seen between
#: calls within a fraction of a second and the calls themselves cost next to nothing.
CHUNK_STEPS = 2**20
#: Backups Q(s, a) per call of the value-iteration loop: 2²³ (a backup costs about a
#: nanosecond, so a call is short).
CHUNK_BACKUPS = 2**23


def tables(domain: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(next_state, reward, terminal)`` of ``domain`` as checked, contiguous arrays.

    The compiled kernels index with these tables and do no bounds checks, so everything they
    rely on is checked here: ``next_state`` is an integer ``(n_states, n_actions)`` array (both
    at least 1) whose entries are states in ``[0, n_states)``, ``reward`` a finite real array
    of the same shape, ``terminal`` a bool ``(n_states,)`` array.

    Raises
    ------
    TypeError
        When ``domain`` lacks a table or a table has the wrong dtype.
    ValueError
        When shapes disagree or ``next_state`` leaves ``[0, n_states)``; the message names
        the table.
    """
    try:
        nxt, rew, term = domain.next_state, domain.reward, domain.terminal
    except AttributeError:
        raise TypeError(
            "domain must have next_state, reward and terminal arrays (a FactoryDomain), "
            f"got {type(domain).__name__}"
        ) from None
    nxt, rew, term = np.asarray(nxt), np.asarray(rew), np.asarray(term)
    for name, arr, kinds, what in (
        ("next_state", nxt, "iu", "integer state indices"),
        ("reward", rew, "iuf", "real numbers"),
        ("terminal", term, "b", "bools"),
    ):
        if arr.dtype.kind not in kinds:
            raise TypeError(f"domain.{name} must hold {what}, got dtype {arr.dtype}")
    if nxt.ndim != 2 or 0 in nxt.shape:
        raise ValueError(
            f"domain.next_state must be a non-empty 2-d (n_states, n_actions) array, got "
            f"shape {nxt.shape}"
        )
    if rew.shape != nxt.shape or term.shape != (nxt.shape[0],):
        raise ValueError(
            f"domain tables disagree: next_state {nxt.shape}, reward {rew.shape}, "
            f"terminal {term.shape} (expected reward {nxt.shape}, terminal ({nxt.shape[0]},))"
        )
    n_states = nxt.shape[0]
    low, high = nxt.min(), nxt.max()
    if low < 0 or high >= n_states:
        bad = np.argwhere((nxt < 0) | (nxt >= n_states))[0]
        raise ValueError(
            f"domain.next_state must hold states in [0, {n_states}); next_state[{bad[0]}, "
            f"{bad[1]}] = {nxt[bad[0], bad[1]]}"
        )
    rew = np.ascontiguousarray(rew, dtype=np.float64)
    if not np.isfinite(rew).all():
        raise ValueError("domain.reward contains NaN or infinite values")
    nxt = np.ascontiguousarray(nxt, dtype=np.int64)
    term = np.ascontiguousarray(term, dtype=np.bool_)
    return nxt, rew, term


def check_gamma(gamma: Any) -> float:
    """The discount γ, a number in [0, 1)."""
    return check_real(gamma, "gamma", 0.0, 1.0, closed="left")


def non_finite_message(
    who: str, what: str, reward: np.ndarray, gamma: float, q_init: float = 0.0
) -> str:
    """The error of a Q that overflowed: which call, and why (values too large for float64).

    The values reach about ``max(max |r| / (1 − γ), max |q_init|)``; the bound is written from
    its logarithm, so that one past float64 still prints as a number.
    """
    r_max = float(np.abs(reward).max()) if reward.size else 0.0
    if r_max > 0:
        exponent = math.log10(r_max) - math.log10(1.0 - gamma)
        whole = math.floor(exponent)
        bound = f"{10 ** (exponent - whole):.3g}e{whole:+03d}"
    else:
        bound = "0"
    start = f"q_init (largest |q_init| = {q_init:g}) and " if q_init > 0 else ""
    return (
        f"{who}: {what} holds non-finite values (inf or NaN): {start}the rewards (largest "
        f"|r| = {r_max:g}) are too large for float64 with gamma = {gamma:g}; values reach "
        f"about max |r| / (1 - gamma) = {bound}, and float64 ends at 1.8e+308. Rescale the "
        "rewards (or lower gamma)"
    )


def check_starts(
    starts: Any, terminal: np.ndarray, name: str = "starts", *, non_terminal: bool = False
) -> np.ndarray:
    """Start states as a contiguous int64 ``(n,)`` array, each in ``[0, n_states)``.

    The kernels index with them unchecked, so a start outside the tables is an error here;
    with ``non_terminal``, so is a terminal start (an episode that begins there would take
    a step out of the absorbing state).
    """
    arr = np.atleast_1d(np.asarray(starts))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-d array of states, got shape {arr.shape}")
    if arr.dtype.kind not in "iu":
        raise TypeError(f"{name} must hold integer state indices, got dtype {arr.dtype}")
    n_states = len(terminal)
    out = (arr < 0) | (arr >= n_states)
    if out.any():
        raise ValueError(
            f"{name} must be state indices in [0, {n_states}); got {arr[out][:5].tolist()}"
        )
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    if non_terminal and terminal[arr].any():
        raise ValueError(
            f"{name} must not hold terminal states (an episode cannot start at a completed "
            f"task); terminal starts: {arr[terminal[arr]][:5].tolist()}"
        )
    return arr


def _actions_of(domain: Any, n_actions: int) -> list:
    actions = getattr(domain, "actions", None)
    return list(actions) if actions is not None else list(range(n_actions))


def value_iteration(
    domain: Any, gamma: float = 0.99, *, tol: float = 1e-10, max_iter: int = 100_000
) -> xr.DataArray:
    r"""Exact optimal action values Q*(s, a) by (Gauss–Seidel) value iteration.

    :math:`Q(s, a) = R(s, a) + \gamma V(s')`, :math:`V(s) = \max_a Q(s, a)`, V = 0 at terminal
    states (absorbing, reward 0).  Iterates until the largest change of V is at most ``tol``.

    Parameters
    ----------
    domain : FactoryDomain
        Any object with ``next_state``, ``reward``, ``terminal`` (and ``actions``).
    gamma : float, default 0.99
        Discount factor γ, in [0, 1).
    tol : float, default 1e-10
        Stop when max ``|ΔV|`` ≤ tol.
    max_iter : int, default 100000
        Most sweeps, at most 2**31 − 1; a ``RuntimeWarning`` says when they ran out first.

    Returns
    -------
    xr.DataArray
        Q*, dims (``state``, ``action``), action labels from ``domain.actions``; the
        non-index coord ``terminal`` (``state``) lets :func:`optimal_actions` blank terminal
        rows by itself.  ``attrs``: ``gamma``, ``sweeps``.

    Raises
    ------
    ValueError
        When Q* is not finite: the rewards are too large for float64 with this γ (the
        values reach about ``max |r| / (1 - γ)``).
    KeyboardInterrupt
        On Ctrl-C: the compiled sweeps run 2**23 backups at a time (within a sweep too) and
        Python sees the signal between them.
    """
    gamma = check_gamma(gamma)
    tol = check_real(tol, "tol", 0.0, None, closed="neither")
    max_iter = check_int(max_iter, "max_iter", 1, MAX_COUNT)
    nxt, rew, term = tables(domain)
    V = np.zeros(len(term))
    position = np.zeros(2, dtype=np.int64)  # sweeps done, next state of the sweep
    delta = np.full(1, np.inf)  # largest |ΔV| of the current sweep
    status = VI_RUNNING
    budget = max(1, CHUNK_BACKUPS // nxt.shape[1])  # states per call
    while status == VI_RUNNING:  # Ctrl-C is seen between the calls
        status = value_iteration_kernel(
            nxt, rew, term, gamma, tol, max_iter, V, position, delta, budget
        )
    sweeps = int(position[0])
    Q = q_from_v(nxt, rew, term, V, gamma)
    if status == VI_NON_FINITE or not np.isfinite(Q).all():
        raise ValueError(non_finite_message("value_iteration", "Q*", rew, gamma))
    if status == VI_MAX_ITER and delta[0] > tol:
        warnings.warn(
            f"value_iteration: max |dV| = {delta[0]:g} > tol = {tol:g} after {sweeps} sweeps",
            RuntimeWarning,
            stacklevel=2,
        )
    return xr.DataArray(
        Q,
        dims=("state", "action"),
        coords={"action": _actions_of(domain, Q.shape[1]), "terminal": ("state", term)},
        attrs={"gamma": gamma, "sweeps": int(sweeps), "description": "Q* (value iteration)"},
    )


def _q_array(Q: Any, name: str = "Q") -> tuple[np.ndarray, list | None, np.ndarray | None]:
    """Plain (n_states, n_actions) float array, its action labels and its terminal coord."""
    labels = None
    term = None
    if isinstance(Q, xr.DataArray):
        if set(Q.dims) != {"state", "action"}:
            raise ValueError(f"{name} must have dims ('state', 'action'), got {Q.dims}")
        Q = Q.transpose("state", "action")
        if "action" in Q.coords:
            labels = Q["action"].values.tolist()
        if "terminal" in Q.coords:
            term = np.asarray(Q["terminal"].values, dtype=bool)
        Q = Q.values
    arr = np.asarray(Q)
    if arr.ndim != 2 or arr.shape[1] == 0:
        raise ValueError(f"{name} must be 2-d (n_states, n_actions), got shape {arr.shape}")
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    arr = arr.astype(np.float64, copy=False)
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr, labels, term


def optimal_actions(
    Q: xr.DataArray | np.ndarray,
    *,
    terminal: np.ndarray | None = None,
    atol: float = 1e-6,
    actions: list | None = None,
    allowed: np.ndarray | None = None,
) -> xr.DataArray:
    r"""The tie-aware arg-max set of every state: a ≥ max_a' Q(s, a') − atol.

    Every tied action counts as optimal (paper Eq. 1, :math:`\pi(s,a) = \max_{a'}
    \pi(s,a')`).  Terminal states take no action: their rows are all False, so that
    ``count_actions`` skips them (their Q-values all tie at 0).  With ``allowed``, the
    arg-max is over the allowed actions of each state only (e.g. the actions Q-learning
    tried, ``QLearningResult.tried``): other actions are never optimal, and a state with
    no allowed action has an all-False row.

    Parameters
    ----------
    Q : xr.DataArray or np.ndarray
        Action values (``state``, ``action``), e.g. from :func:`value_iteration`.
    terminal : np.ndarray of bool, optional
        Terminal states; by default Q's ``terminal`` coord when it has one.
    atol : float, default 1e-6
        Absolute tolerance for ties.
    actions : list, optional
        Action labels for a plain array (default: Q's ``action`` coord, else positions).
    allowed : np.ndarray of bool, optional
        ``(n_states, n_actions)``: the actions among which each state's arg-max set is taken
        (default: every action).

    Returns
    -------
    xr.DataArray
        bool, dims (``state``, ``action``) with the action labels as coords.
    """
    arr, labels, term_coord = _q_array(Q)
    atol = check_real(atol, "atol", 0.0)
    if actions is not None:
        actions = list(actions)
        if len(actions) != arr.shape[1]:
            raise ValueError(f"actions has {len(actions)} labels but Q has {arr.shape[1]} columns")
        labels = actions
    if labels is None:
        labels = list(range(arr.shape[1]))
    if terminal is None:
        terminal = term_coord
    if allowed is None:
        opt = arr >= arr.max(axis=1, keepdims=True) - atol
    else:
        allowed = np.asarray(allowed.values if isinstance(allowed, xr.DataArray) else allowed)
        if allowed.dtype != np.bool_ or allowed.shape != arr.shape:
            raise ValueError(
                f"allowed must be a bool array of shape {arr.shape}, got {allowed.dtype} "
                f"{allowed.shape}"
            )
        best = np.where(allowed, arr, -np.inf).max(axis=1, keepdims=True)
        opt = allowed & (arr >= best - atol)  # a row with nothing allowed: best = -inf
    if terminal is not None:
        terminal = np.asarray(terminal)
        if terminal.dtype != np.bool_ or terminal.shape != (arr.shape[0],):
            raise ValueError(
                f"terminal must be a bool array of shape ({arr.shape[0]},), got "
                f"{terminal.dtype} {terminal.shape}"
            )
        opt[terminal] = False
    return xr.DataArray(opt, dims=("state", "action"), coords={"action": labels})


def greedy_policy(Q: xr.DataArray | np.ndarray) -> np.ndarray:
    """The greedy action of every state (first of the maxima), int64 ``(n_states,)``."""
    arr, _, _ = _q_array(Q)
    return np.argmax(arr, axis=1).astype(np.int64)


@dataclass(frozen=True)
class GreedyEvaluation:
    """Greedy rollouts from a set of start states.

    Attributes
    ----------
    starts : np.ndarray
        int64, the start states.
    returns : np.ndarray
        Undiscounted return of each rollout (what the paper's figures plot).
    discounted : np.ndarray
        Discounted return Σ_k γ^k r_k.
    steps : np.ndarray
        int64, steps taken.
    completed : np.ndarray
        bool, whether the task was completed.
    visited : np.ndarray
        bool ``(n_states,)``: states where some rollout took an action.
    """

    starts: np.ndarray
    returns: np.ndarray
    discounted: np.ndarray
    steps: np.ndarray
    completed: np.ndarray
    visited: np.ndarray


def evaluate_greedy(
    domain: Any,
    Q: xr.DataArray | np.ndarray,
    *,
    starts: np.ndarray | None = None,
    gamma: float = 0.99,
    max_steps: int | None = None,
) -> GreedyEvaluation:
    """Roll out the greedy policy of ``Q`` from every start state (compiled, all at once).

    A rollout ends at a terminal state, after ``max_steps`` steps, or when it revisits a
    state (the deterministic policy then loops forever and never completes the task).

    Parameters
    ----------
    domain : FactoryDomain
        The task.
    Q : xr.DataArray or np.ndarray
        Action values; the greedy action is the first of the maxima.
    starts : array_like of int, optional
        Start states (default ``domain.start_states``).
    gamma : float, default 0.99
        Discount for ``discounted``.
    max_steps : int, optional
        Step cap per rollout, at most 2**62 (default: the number of states, which a
        loop-free path cannot exceed).

    Returns
    -------
    GreedyEvaluation
    """
    nxt, rew, term = tables(domain)
    arr, _, _ = _q_array(Q)
    if arr.shape != nxt.shape:
        raise ValueError(f"Q has shape {arr.shape} but the domain's tables {nxt.shape}")
    gamma = check_gamma(gamma)
    if starts is None:
        starts = check_starts(domain.start_states, term, "domain.start_states")
    else:
        starts = check_starts(starts, term)
    if max_steps is None:
        max_steps = len(term)
    max_steps = check_int(max_steps, "max_steps", 0, MAX_STEPS)
    action = np.argmax(arr, axis=1).astype(np.int64)
    n = len(starts)
    returns, discounted = np.zeros(n), np.zeros(n)
    steps, completed = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.bool_)
    visited = np.zeros(len(term), dtype=np.bool_)
    stamp = np.full(len(term), -1, dtype=np.int64)
    position = np.array([0, 0, -1], dtype=np.int64)  # rollout, step, state
    gain = np.ones(1)  # gamma ** step
    while not greedy_rollouts(  # chunks of CHUNK_STEPS steps: Ctrl-C is seen between them
        nxt, rew, term, action, starts, max_steps, gamma, returns, discounted, steps,
        completed, visited, stamp, position, gain, CHUNK_STEPS,
    ):  # fmt: skip
        pass
    return GreedyEvaluation(starts, returns, discounted, steps, completed, visited)


@dataclass(frozen=True)
class Trajectory:
    """One rollout: ``states[k]`` → ``actions[k]`` → ``rewards[k]``, ``states[-1]`` last."""

    states: list[int]
    actions: list[int]
    rewards: list[float]
    completed: bool

    @property
    def ret(self) -> float:
        """Undiscounted return."""
        return float(sum(self.rewards))


def greedy_rollout(
    domain: Any, Q: xr.DataArray | np.ndarray, start: int, *, max_steps: int | None = None
) -> Trajectory:
    """Follow the greedy policy of ``Q`` from ``start`` and record the trajectory.

    Same stopping rules as :func:`evaluate_greedy`; for inspecting one episode.
    """
    nxt, rew, term = tables(domain)
    arr, _, _ = _q_array(Q)
    if arr.shape != nxt.shape:
        raise ValueError(f"Q has shape {arr.shape} but the domain's tables {nxt.shape}")
    start = check_int(start, "start", 0, len(term) - 1)
    max_steps = len(term) if max_steps is None else check_int(max_steps, "max_steps", 0, MAX_STEPS)
    action = np.argmax(arr, axis=1)
    s = int(start)
    states, actions, rewards = [s], [], []
    seen = set()
    while len(actions) < max_steps and not term[s] and s not in seen:
        seen.add(s)
        a = int(action[s])
        actions.append(a)
        rewards.append(float(rew[s, a]))
        s = int(nxt[s, a])
        states.append(s)
    return Trajectory(states, actions, rewards, bool(term[s]))
