"""Domains: the :class:`Domain` protocol, and one folder per domain.

- :mod:`bayes_featsel.domains.base`: the :class:`Domain` protocol (the tables planning,
  counting and the online loop read) and the :data:`TaskSampler` type;
- :mod:`bayes_featsel.domains.factory`: the factory domain of the paper (Section V-A): its
  layouts (``factory/layout.py``), tasks as MDP tables and observations (``factory/tasks.py``)
  and gymnasium env (``factory/env.py``).  Its public names are re-exported here, as before
  the factory had a folder of its own; ``bayes_featsel.domains.layout`` and
  ``bayes_featsel.domains.env`` still import (they re-export the new modules).

- :mod:`bayes_featsel.domains.keydoor`: a second, small domain (two rooms, a locked door, a
  key, a goal) whose relevant features differ from the factory's; its names stay in its own
  namespace (``bayes_featsel.domains.keydoor.FEATURES``, ...).

A new domain is one new folder beside ``factory/`` whose tasks satisfy :class:`Domain`.

The factory's gymnasium env (:class:`~bayes_featsel.FactoryEnv`, ``ENV_ID``) lives in
:mod:`bayes_featsel.domains.factory.env`, which imports gymnasium and registers the env.  That
module is imported only on first access of ``FactoryEnv`` or ``ENV_ID`` here (a module
``__getattr__``, PEP 562), so ``import bayes_featsel`` does not import gymnasium.
Nothing here knows of counts, entropies or selection (DESIGN.md §1).
"""

from __future__ import annotations

from bayes_featsel._lazy import lazy_exports
from bayes_featsel.domains.base import Domain, TaskSampler
from bayes_featsel.domains.factory import (
    ACTIONS,
    DIAGONALS,
    FEATURE_SETS,
    FEATURES,
    FEATURES_5X5,
    ITEMS,
    LAYOUT_DIR,
    LEGEND,
    NEIGHBOURHOODS,
    OUTER_RING,
    REWARDS,
    STATUS,
    TERRAIN,
    FactoryDomain,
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

#: Names exported lazily: name → the module that defines them (imported on first access).
_LAZY = {
    "ENV_ID": "bayes_featsel.domains.factory.env",
    "FactoryEnv": "bayes_featsel.domains.factory.env",
}


# ``FactoryEnv`` and ``ENV_ID``: import :mod:`.factory.env` (and gymnasium) on first access
__getattr__, __dir__ = lazy_exports(__name__, _LAZY, __all__)
