"""bayes_featsel: which observation features does a long-lived agent need.

Feature selection for action priors learned from the optimal policies of many tasks
(Rosman, "Feature Selection for Domain Knowledge Representation through Multitask
Learning"), with Bayesian uncertainty.  ``import bayes_featsel as bfs``.

The top level holds the generic library; each domain's constants, samplers and envs are in
its own folder (``bayes_featsel.domains.factory``, the paper's factory; ...).  Importing the
package registers its domains' gymnasium envs, as importing minigrid registers its ids.
"""

from __future__ import annotations

from bayes_featsel.collect import collect_counts
from bayes_featsel.counts import SparseCounts, count_actions, empty_counts, keep, marginalise
from bayes_featsel.domains import Domain
from bayes_featsel.entropy import conditional_entropy, entropy_moments, posterior_entropy
from bayes_featsel.memory import MemoryBudgetError, memory_budget, set_memory_budget
from bayes_featsel.multitask import SolvedTask, learn_task, policy_counts, solve_task, task_prior
from bayes_featsel.online import (
    CheckpointError,
    NotFittedError,
    OnlineFeatureSelector,
    OnlineRun,
    n_configurations,
    run_online,
)
from bayes_featsel.pooled import KappaEdgeWarning, PooledPrior, pooled_prior
from bayes_featsel.priors import action_prior, prior_table
from bayes_featsel.rl import (
    QLearningResult,
    evaluate_greedy,
    greedy_rollout,
    optimal_actions,
    q_learning,
    value_iteration,
)
from bayes_featsel.selection import (
    feature_importance,
    search_features,
    select_features,
    select_from_importance,
    task_predictive,
    to_inference_data,
)

__version__ = "0.2.0"

__all__ = [
    "CheckpointError",
    "Domain",
    "KappaEdgeWarning",
    "MemoryBudgetError",
    "NotFittedError",
    "OnlineFeatureSelector",
    "OnlineRun",
    "PooledPrior",
    "QLearningResult",
    "SolvedTask",
    "SparseCounts",
    "action_prior",
    "collect_counts",
    "conditional_entropy",
    "count_actions",
    "empty_counts",
    "entropy_moments",
    "evaluate_greedy",
    "feature_importance",
    "greedy_rollout",
    "keep",
    "learn_task",
    "marginalise",
    "memory_budget",
    "n_configurations",
    "optimal_actions",
    "policy_counts",
    "pooled_prior",
    "posterior_entropy",
    "prior_table",
    "q_learning",
    "run_online",
    "search_features",
    "select_features",
    "select_from_importance",
    "set_memory_budget",
    "solve_task",
    "task_predictive",
    "task_prior",
    "to_inference_data",
    "value_iteration",
]
