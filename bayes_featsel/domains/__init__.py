"""Domains: the :class:`Domain` protocol, and one folder per domain.

- :mod:`bayes_featsel.domains.base`: the :class:`Domain` protocol (the tables planning,
  counting and the online loop read) and the :data:`TaskSampler` type;
- :mod:`bayes_featsel.domains.factory`: the factory domain of the paper (Section V-A): its
  layouts (``factory/layout.py``), tasks as MDP tables and observations (``factory/tasks.py``)
  and gymnasium env (``factory/env.py``).  Its public names are re-exported here, as before
  the factory had a folder of its own; ``bayes_featsel.domains.factory.layout`` and
  ``bayes_featsel.domains.factory.env`` still import (they re-export the new modules).

- :mod:`bayes_featsel.domains.keydoor`: a second, small domain (two rooms, a locked door, a
  key, a goal) whose relevant features differ from the factory's; its names stay in its own
  namespace (``bayes_featsel.FEATURES``, ...).

A new domain is one new folder beside ``factory/`` whose tasks satisfy :class:`Domain`.

Importing this package imports every domain folder in it, and each registers its gymnasium
envs as it is imported (the convention of minigrid and ale-py: importing the package
registers its ids), so after ``import bayes_featsel``, ``gymnasium.make("bayes_featsel/
Factory-v0")`` and ``gymnasium.make("bayes_featsel/KeyDoor-v0")`` work, and in a fresh
interpreter so does ``gymnasium.make("bayes_featsel:bayes_featsel/Factory-v0")``.
Nothing here knows of counts, entropies or selection (DESIGN.md §1).
"""

from __future__ import annotations

import importlib
import pkgutil

from bayes_featsel.domains.base import Domain, TaskSampler
from bayes_featsel.domains.factory import (
    ACTIONS,
    DEFAULT_PRESET,
    DIAGONALS,
    ENV_ID,
    FEATURE_SETS,
    FEATURES,
    FEATURES_5X5,
    ITEMS,
    LAYOUT_DIR,
    LEGEND,
    NEIGHBOURHOODS,
    OUTER_RING,
    PRESETS,
    REWARDS,
    STATUS,
    TERRAIN,
    FactoryDomain,
    FactoryEnv,
    Layout,
    LayoutError,
    layout_dirs,
    list_layouts,
    load_layout,
    parse_layout,
    random_layout,
    sample_task,
    sample_tasks,
)

__all__ = [
    "ACTIONS",
    "DEFAULT_PRESET",
    "DIAGONALS",
    "ENV_ID",
    "FEATURES",
    "FEATURES_5X5",
    "FEATURE_SETS",
    "ITEMS",
    "LAYOUT_DIR",
    "LEGEND",
    "NEIGHBOURHOODS",
    "OUTER_RING",
    "PRESETS",
    "REWARDS",
    "STATUS",
    "TERRAIN",
    "Domain",
    "FactoryDomain",
    "FactoryEnv",
    "Layout",
    "LayoutError",
    "TaskSampler",
    "layout_dirs",
    "list_layouts",
    "load_layout",
    "parse_layout",
    "random_layout",
    "sample_task",
    "sample_tasks",
]

# every domain folder, imported so that each registers its gymnasium envs
for _module in pkgutil.iter_modules(__path__):
    if _module.ispkg:
        importlib.import_module(f"{__name__}.{_module.name}")
del _module
