"""The factory domain (paper Section V-A): layouts, tasks as MDP tables, observations, gym env.

Importing this package registers the gymnasium environment ``bayes_featsel/Factory-v0``.
Nothing here knows of counts, entropies or selection (DESIGN.md §1).
"""

from __future__ import annotations

from bayes_featsel.domains.env import ENV_ID, FactoryEnv, register
from bayes_featsel.domains.factory import (
    ACTIONS,
    DIAGONALS,
    FEATURE_SETS,
    FEATURES,
    ITEMS,
    REWARDS,
    STATUS,
    FactoryDomain,
    sample_task,
    sample_tasks,
)
from bayes_featsel.domains.layout import (
    LAYOUT_DIR,
    LEGEND,
    TERRAIN,
    Layout,
    LayoutError,
    layout_dirs,
    list_layouts,
    load_layout,
    parse_layout,
    random_layout,
)

__all__ = [
    "ACTIONS",
    "DIAGONALS",
    "ENV_ID",
    "FEATURES",
    "FEATURE_SETS",
    "ITEMS",
    "LAYOUT_DIR",
    "LEGEND",
    "REWARDS",
    "STATUS",
    "TERRAIN",
    "FactoryDomain",
    "FactoryEnv",
    "Layout",
    "LayoutError",
    "layout_dirs",
    "list_layouts",
    "load_layout",
    "parse_layout",
    "random_layout",
    "sample_task",
    "sample_tasks",
]

register()
