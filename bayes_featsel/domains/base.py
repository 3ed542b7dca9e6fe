r"""The domain protocol: what planning, counting and the online loop read of a task.

A *domain* (one task) is any object with the attributes of :class:`Domain`: deterministic MDP
tables over states ``0 .. n_states - 1`` and actions ``0 .. n_actions - 1``, the start states,
the action labels, and the observations φ(s) as integer feature codes.  Nothing has to
inherit from it: :class:`Domain` is a :func:`typing.runtime_checkable` protocol, so
``isinstance(task, Domain)`` checks that the six attributes are present (not their shapes;
:func:`bayes_featsel.rl.planning.tables` checks those where the tables are used).
:class:`~bayes_featsel.domains.factory.FactoryDomain` is one.

Who reads what:

- planning and learning (:func:`~bayes_featsel.value_iteration`,
  :func:`~bayes_featsel.q_learning`, :func:`~bayes_featsel.evaluate_greedy`):
  ``next_state``, ``reward``, ``terminal``, ``start_states``, and ``actions`` as the labels of
  the Q-values' ``action`` coord; :func:`~bayes_featsel.q_learning` also reads the
  optional ``collision`` table (below) to count collisions per episode;
- counting (:func:`~bayes_featsel.policy_counts`,
  :func:`~bayes_featsel.multitask.counts_and_states`): ``observations`` and ``terminal``
  (terminal states are never counted);
- the online loop (:func:`~bayes_featsel.run_online`): all of them, through a
  :data:`TaskSampler` that draws a new task from the run's generator.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np
import xarray as xr

__all__ = ["Domain", "TaskSampler"]


@runtime_checkable
class Domain(Protocol):
    """One task of a domain, as planning, counting and the online loop read it.

    Attributes
    ----------
    next_state : np.ndarray
        int ``(n_states, n_actions)``: the state that action ``a`` leads to from state ``s``
        (deterministic dynamics); every entry is a state in ``[0, n_states)``.
    reward : np.ndarray
        float ``(n_states, n_actions)``: the reward of taking ``a`` in ``s`` (finite).
    terminal : np.ndarray
        bool ``(n_states,)``: the episode ends on entering the state; terminal states take no
        action and are never counted.
    start_states : np.ndarray
        int ``(n_start,)``, ``n_start ≥ 1``: the non-terminal states episodes start from (drawn
        uniformly by Q-learning; every one is rolled out by ``evaluate_greedy``).
    actions : Sequence
        ``n_actions`` labels, in the column order of ``next_state`` and ``reward``: the
        ``action`` coord of Q-values and counts.
    observations : xr.DataArray
        Integer codes φ(s), dims (``state``, ``feature``): one row per state, one column per
        named feature (the ``feature`` coord); ``attrs["values"]`` maps each feature to the
        list of its value labels (code ``k`` is label ``values[f][k]``).

    Notes
    -----
    Optional, and not among the attributes that ``isinstance(task, Domain)`` checks:
    ``collision``, bool ``(n_states, n_actions)``, True where taking ``a`` in ``s`` is a
    collision (the factory: a move into a wall or off the grid, reward −100, the robot
    stays; the key-and-door domain: a bump).  :func:`~bayes_featsel.q_learning` counts
    the steps of each episode that it marks (``QLearningResult.collisions``).  A domain
    without it has no collisions: its counts are all zeros.  A table of another dtype or
    shape is an error (``TypeError`` / ``ValueError``).
    """

    next_state: np.ndarray
    reward: np.ndarray
    terminal: np.ndarray
    start_states: np.ndarray
    actions: Sequence
    observations: xr.DataArray


#: A task sampler: ``sampler(rng) -> Domain`` draws a new task from the generator ``rng``
#: (a ``numpy.random.Generator``), using no other source of randomness, so that a seeded run
#: is reproducible.  The factory's default is ``sample_task(rng, **task_options)``.
TaskSampler = Callable[[np.random.Generator], Domain]
