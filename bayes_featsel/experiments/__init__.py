"""The paper's experiments (Figures 2–5), their executor and the sensitivity study (floor 4)."""

from __future__ import annotations

from bayes_featsel.experiments.paper import (
    LEARNERS,
    PRIORS,
    SCALES,
    fig2,
    fig3,
    fig4,
    fig5,
    online,
    training_counts,
)
from bayes_featsel.experiments.reproduce import reproduce
from bayes_featsel.experiments.runner import Executor, make_executor, spawn_seeds
from bayes_featsel.experiments.sensitivity import CONFIGS, render_sensitivity, sensitivity
from bayes_featsel.experiments.summary import claims, render_summary

__all__ = [
    "CONFIGS",
    "LEARNERS",
    "PRIORS",
    "SCALES",
    "Executor",
    "claims",
    "fig2",
    "fig3",
    "fig4",
    "fig5",
    "make_executor",
    "online",
    "render_sensitivity",
    "render_summary",
    "reproduce",
    "sensitivity",
    "spawn_seeds",
    "training_counts",
]
