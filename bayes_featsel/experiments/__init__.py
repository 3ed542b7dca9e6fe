"""The paper's experiments (Figures 2–5), their executor and the sensitivity study (floor 4)."""

from __future__ import annotations

from bayes_featsel.experiments.paper import PRIORS, SCALES, fig2, fig3, training_counts
from bayes_featsel.experiments.runner import Executor, make_executor, spawn_seeds

__all__ = [
    "PRIORS",
    "SCALES",
    "Executor",
    "fig2",
    "fig3",
    "make_executor",
    "spawn_seeds",
    "training_counts",
]
