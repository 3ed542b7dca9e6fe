"""Exact planning on the MDP tables: value iteration, tie-aware optimal sets, greedy rollouts.

A *domain* here is anything with the arrays ``next_state[s, a]`` (int), ``reward[s, a]``
(float), ``terminal[s]`` (bool), ``start_states`` and the labels ``actions``, such as a
:class:`bayes_featsel.domains.FactoryDomain`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._kernels.rl import greedy_rollouts, q_from_v, value_iteration_kernel

__all__ = [
    "GreedyEvaluation",
    "Trajectory",
    "evaluate_greedy",
    "greedy_policy",
    "greedy_rollout",
    "optimal_actions",
    "value_iteration",
]


def tables(domain: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(next_state, reward, terminal)`` of ``domain`` as contiguous kernel arrays."""
    try:
        nxt, rew, term = domain.next_state, domain.reward, domain.terminal
    except AttributeError:
        raise TypeError(
            "domain must have next_state, reward and terminal arrays (a FactoryDomain), "
            f"got {type(domain).__name__}"
        ) from None
    nxt = np.ascontiguousarray(nxt, dtype=np.int64)
    rew = np.ascontiguousarray(rew, dtype=np.float64)
    term = np.ascontiguousarray(term, dtype=np.bool_)
    if nxt.ndim != 2 or rew.shape != nxt.shape or term.shape != (nxt.shape[0],):
        raise ValueError(
            f"domain tables disagree: next_state {nxt.shape}, reward {rew.shape}, "
            f"terminal {term.shape}"
        )
    return nxt, rew, term


def _check_gamma(gamma: Any) -> float:
    if isinstance(gamma, bool) or not isinstance(gamma, int | float | np.floating):
        raise TypeError(f"gamma must be a number, got {type(gamma).__name__}")
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma}")
    return float(gamma)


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
        Stop when max |ΔV| ≤ tol.
    max_iter : int, default 100000
        Most sweeps; a ``RuntimeWarning`` says when they ran out first.

    Returns
    -------
    xr.DataArray
        Q*, dims (``state``, ``action``), action labels from ``domain.actions``; the
        non-index coord ``terminal`` (``state``) lets :func:`optimal_actions` blank terminal
        rows by itself.  ``attrs``: ``gamma``, ``sweeps``.
    """
    gamma = _check_gamma(gamma)
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive int, got {max_iter!r}")
    nxt, rew, term = tables(domain)
    V, sweeps, delta = value_iteration_kernel(nxt, rew, term, gamma, float(tol), max_iter)
    if delta > tol:
        warnings.warn(
            f"value_iteration: max |dV| = {delta:g} > tol = {tol:g} after {sweeps} sweeps",
            RuntimeWarning,
            stacklevel=2,
        )
    Q = q_from_v(nxt, rew, term, V, gamma)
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
) -> xr.DataArray:
    r"""The tie-aware arg-max set of every state: a ≥ max_a' Q(s, a') − atol.

    Every tied action counts as optimal (paper Eq. 1, :math:`\pi(s,a) = \max_{a'}
    \pi(s,a')`).  Terminal states take no action: their rows are all False, so that
    ``count_actions`` skips them (their Q-values all tie at 0).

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

    Returns
    -------
    xr.DataArray
        bool, dims (``state``, ``action``) with the action labels as coords.
    """
    arr, labels, term_coord = _q_array(Q)
    if isinstance(atol, bool) or not isinstance(atol, int | float) or not atol >= 0:
        raise ValueError(f"atol must be a number >= 0, got {atol!r}")
    if actions is not None:
        actions = list(actions)
        if len(actions) != arr.shape[1]:
            raise ValueError(f"actions has {len(actions)} labels but Q has {arr.shape[1]} columns")
        labels = actions
    if labels is None:
        labels = list(range(arr.shape[1]))
    if terminal is None:
        terminal = term_coord
    opt = arr >= arr.max(axis=1, keepdims=True) - atol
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
        Step cap per rollout (default: the number of states, which a loop-free path
        cannot exceed).

    Returns
    -------
    GreedyEvaluation
    """
    nxt, rew, term = tables(domain)
    arr, _, _ = _q_array(Q)
    if arr.shape != nxt.shape:
        raise ValueError(f"Q has shape {arr.shape} but the domain's tables {nxt.shape}")
    gamma = _check_gamma(gamma)
    starts = np.asarray(domain.start_states if starts is None else starts, dtype=np.int64)
    starts = np.atleast_1d(starts)
    if starts.ndim != 1 or starts.size == 0 or starts.min() < 0 or starts.max() >= len(term):
        raise ValueError(f"starts must be state indices in [0, {len(term)})")
    if max_steps is None:
        max_steps = len(term)
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 0:
        raise ValueError(f"max_steps must be a non-negative int, got {max_steps!r}")
    action = np.argmax(arr, axis=1).astype(np.int64)
    out = greedy_rollouts(nxt, rew, term, action, starts, max_steps, gamma)
    return GreedyEvaluation(starts, *out)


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
    if not 0 <= int(start) < len(term):
        raise ValueError(f"start must be a state in [0, {len(term)}), got {start}")
    max_steps = len(term) if max_steps is None else int(max_steps)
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
