"""Feature importance Δ_f, subset search, the task-level predictive and the selection rules."""

from bayes_featsel.selection.importance import feature_importance, to_inference_data
from bayes_featsel.selection.predictive import task_predictive
from bayes_featsel.selection.search import search_features
from bayes_featsel.selection.select import select_features, select_from_importance

__all__ = [
    "feature_importance",
    "search_features",
    "select_features",
    "select_from_importance",
    "task_predictive",
    "to_inference_data",
]
