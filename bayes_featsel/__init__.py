"""bayes_featsel: which observation features does a long-lived agent need.

Feature selection for action priors learned from the optimal policies of many tasks
(Rosman, "Feature Selection for Domain Knowledge Representation through Multitask
Learning"), with Bayesian uncertainty.  ``import bayes_featsel as bfs``.
"""

from __future__ import annotations

from bayes_featsel.counts import (
    action_prior,
    count_actions,
    empty_counts,
    keep,
    marginalise,
    prior_table,
)
from bayes_featsel.entropy import conditional_entropy, entropy_moments, posterior_entropy
from bayes_featsel.selection import feature_importance, select_features, to_inference_data

__version__ = "0.1.0"

__all__ = [
    "action_prior",
    "conditional_entropy",
    "count_actions",
    "empty_counts",
    "entropy_moments",
    "feature_importance",
    "keep",
    "marginalise",
    "posterior_entropy",
    "prior_table",
    "select_features",
    "to_inference_data",
]
