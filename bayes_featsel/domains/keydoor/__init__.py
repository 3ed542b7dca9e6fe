"""The key-and-door gridworld: a second, small domain of the :class:`~.domains.Domain` protocol.

Two rooms, a locked door between them, the key in the start room and the goal in the other:
pick the key up, open the door, reach the goal (:mod:`bayes_featsel.domains.keydoor.tasks`
has the rules, rewards and features).  Its features are the terrain of the four
neighbouring cells, two diagonal cells and the agent's own cell, and whether it holds the
key; the dynamics read the neighbours, the own cell and the key flag (:data:`RELEVANT`),
never the diagonals (:data:`DIAGONALS`).  ``sample_task(rng)`` draws a random task (a
:data:`~bayes_featsel.domains.TaskSampler`), so the domain runs through
``run_online(task_sampler=sample_task, features=list(FEATURES))`` and
``bayes-featsel reproduce --domain keydoor``.

The gymnasium env :class:`~bayes_featsel.domains.keydoor.env.KeyDoorEnv` (registered as
``bayes_featsel/KeyDoor-v0``) is in :mod:`bayes_featsel.domains.keydoor.env`, imported on
first access of ``KeyDoorEnv`` or ``KEYDOOR_ENV_ID`` here, so that importing this package
does not import gymnasium.
"""

from __future__ import annotations

from bayes_featsel._lazy import lazy_exports
from bayes_featsel.domains.keydoor.tasks import (
    ACTIONS,
    DIAGONALS,
    FEATURE_SETS,
    FEATURES,
    HAS_KEY,
    LEGEND,
    OFFSETS,
    RELEVANT,
    REWARDS,
    STAGES,
    TERRAIN,
    KeyDoorDomain,
    KeyDoorLayout,
    parse_keydoor,
    random_keydoor,
    sample_task,
    sample_tasks,
)

__all__ = [
    "ACTIONS",
    "DIAGONALS",
    "FEATURES",
    "FEATURE_SETS",
    "HAS_KEY",
    "KEYDOOR_ENV_ID",
    "LEGEND",
    "OFFSETS",
    "RELEVANT",
    "REWARDS",
    "STAGES",
    "TERRAIN",
    "KeyDoorDomain",
    "KeyDoorEnv",
    "KeyDoorLayout",
    "parse_keydoor",
    "random_keydoor",
    "sample_task",
    "sample_tasks",
]

#: Names exported lazily: name → the module that defines them (imported on first access).
_LAZY = {
    "KEYDOOR_ENV_ID": "bayes_featsel.domains.keydoor.env",
    "KeyDoorEnv": "bayes_featsel.domains.keydoor.env",
}


# ``KeyDoorEnv`` and ``KEYDOOR_ENV_ID``: import :mod:`.keydoor.env` (and gymnasium) on first access
__getattr__, __dir__ = lazy_exports(__name__, _LAZY, __all__)
