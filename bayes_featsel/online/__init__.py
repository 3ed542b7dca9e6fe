"""The online feature selector and its loop over tasks (paper Algorithm 3)."""

from bayes_featsel.online._estimator import NotFittedError
from bayes_featsel.online.history import n_configurations
from bayes_featsel.online.loop import CheckpointError, OnlineRun, run_online
from bayes_featsel.online.selector import OnlineFeatureSelector

__all__ = [
    "CheckpointError",
    "NotFittedError",
    "OnlineFeatureSelector",
    "OnlineRun",
    "n_configurations",
    "run_online",
]
