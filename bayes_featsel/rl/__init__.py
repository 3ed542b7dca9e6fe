"""Policies on MDP tables: value iteration (exact), Q-learning and ε-QPAP (paper Algorithm 1).

Nothing here knows of counts, entropies or selection (DESIGN.md §1); an action prior comes in
as a plain ``(n_states, n_actions)`` array of θ rows.
"""

from __future__ import annotations

from bayes_featsel.rl.planning import (
    GreedyEvaluation,
    Trajectory,
    evaluate_greedy,
    greedy_policy,
    greedy_rollout,
    optimal_actions,
    value_iteration,
)
from bayes_featsel.rl.qlearning import QLearningResult, q_learning

__all__ = [
    "GreedyEvaluation",
    "QLearningResult",
    "Trajectory",
    "evaluate_greedy",
    "greedy_policy",
    "greedy_rollout",
    "optimal_actions",
    "q_learning",
    "value_iteration",
]
