"""The figures (one module each, registered), their executor and the studies (floor 5).

Each figure module (``fig2`` … ``fig5``) defines its experiment and registers ``FIGURE``
(:mod:`bayes_featsel.experiments.figures`); Figs. 4 and 5 share one online run
(:mod:`bayes_featsel.experiments.online`).  ``reproduce`` saves each figure's Dataset as a
checked figure file, read back by :func:`load_figure`
(:mod:`bayes_featsel.experiments.figure_file`).
"""

from __future__ import annotations

from bayes_featsel.experiments.common import MIN_TASKS, SCALES, training_counts
from bayes_featsel.experiments.fig2 import fig2
from bayes_featsel.experiments.fig3 import fig3
from bayes_featsel.experiments.fig4 import fig4, fig4_dataset
from bayes_featsel.experiments.fig5 import fig5, fig5_dataset
from bayes_featsel.experiments.figure_file import load_figure, save_figure
from bayes_featsel.experiments.online import LEARNERS, online
from bayes_featsel.experiments.reproduce import reproduce
from bayes_featsel.experiments.runner import Executor, make_executor, spawn_seeds
from bayes_featsel.experiments.sensitivity import CONFIGS, render_sensitivity, sensitivity
from bayes_featsel.experiments.summary import claims, render_summary

__all__ = [
    "CONFIGS",
    "LEARNERS",
    "MIN_TASKS",
    "SCALES",
    "Executor",
    "claims",
    "fig2",
    "fig3",
    "fig4",
    "fig4_dataset",
    "fig5",
    "fig5_dataset",
    "load_figure",
    "make_executor",
    "online",
    "render_sensitivity",
    "render_summary",
    "reproduce",
    "save_figure",
    "sensitivity",
    "spawn_seeds",
    "training_counts",
]
