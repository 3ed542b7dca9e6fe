"""Domains: the :class:`Domain` protocol, and the factory domain of the paper (Section V-A).

The factory's layouts, tasks as MDP tables and observations are here; its gymnasium env
(:class:`~bayes_featsel.domains.env.FactoryEnv`, ``ENV_ID``) lives in
:mod:`bayes_featsel.domains.env`, which imports gymnasium and registers the env.  That module
is imported only on first access of ``FactoryEnv`` or ``ENV_ID`` here (a module
``__getattr__``, PEP 562), so ``import bayes_featsel`` does not import gymnasium.
Nothing here knows of counts, entropies or selection (DESIGN.md §1).
"""

from __future__ import annotations

import importlib
from typing import Any

from bayes_featsel.domains.base import Domain, TaskSampler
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
_LAZY = {"ENV_ID": "bayes_featsel.domains.env", "FactoryEnv": "bayes_featsel.domains.env"}


def __getattr__(name: str) -> Any:
    """``FactoryEnv`` and ``ENV_ID``: import :mod:`bayes_featsel.domains.env` (and gymnasium)."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # later accesses skip __getattr__
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
