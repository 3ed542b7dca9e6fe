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

The gymnasium env :class:`~bayes_featsel.domains.keydoor.env.KeyDoorEnv` is in
:mod:`bayes_featsel.domains.keydoor.env`; importing this package (and so
``import bayes_featsel``) registers it as ``bayes_featsel/KeyDoor-v0``.
"""

from __future__ import annotations

from bayes_featsel.domains.keydoor import env, spec, tasks
from bayes_featsel.domains.keydoor.env import *  # noqa: F403
from bayes_featsel.domains.keydoor.spec import *  # noqa: F403
from bayes_featsel.domains.keydoor.tasks import *  # noqa: F403

# what each module exports, the package exports
__all__ = [*env.__all__, *spec.__all__, *tasks.__all__]
