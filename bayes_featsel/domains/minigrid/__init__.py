"""MiniGrid's DoorKey as a domain: a breadth-first planner, its MDP tables and view features.

The benchmark asks the paper's question at scale: *which cells of its egocentric 7×7 view
does an agent need?*  Each seed of ``MiniGrid-DoorKey-{size}x{size}-v0`` is one task (one
layout); :func:`plan_doorkey` enumerates its reachable states over MiniGrid's own
deterministic dynamics and gives a :class:`DoorKeyTask` (a
:class:`~bayes_featsel.Domain`: tables, start, actions, observations), with the
breadth-first distances and every tied optimal action.  The features (50: the 49 view cells'
object types and ``Carrying``) are named in :mod:`bayes_featsel.domains.minigrid.features`.
:func:`make_env` wraps the real gymnasium env of a task so that
:func:`bayes_featsel.collect_counts` follows its optimal actions.  :data:`BENCHMARK` is the
folder's registry entry (``domains/minigrid/spec.py``), the
:class:`~bayes_featsel.domains.ViewBenchmark` that the view study
(:mod:`bayes_featsel.experiments.minigrid`) reads.

Needs the optional extra ``bayes_featsel[minigrid]`` (minigrid 3.x, which also installs
pygame-ce).  minigrid is imported by the functions that use it, never by
``import bayes_featsel`` or by importing this package (which imports gymnasium, for the
wrapper).
"""

from __future__ import annotations

from bayes_featsel.domains.minigrid.env import PlannedDoorKey, make_env
from bayes_featsel.domains.minigrid.features import (
    CARRY_FEATURE,
    CARRY_VALUES,
    CELL_VALUES,
    DOOR_STATE_VALUES,
    VIEW_SIZE,
    cell_position,
    feature_names,
    feature_values,
    task_view_features,
    view_codes,
    view_feature,
    view_features,
)
from bayes_featsel.domains.minigrid.planner import (
    ACTIONS,
    GOAL_REWARD,
    STEP_REWARD,
    DoorKeyTask,
    env_id,
    plan_doorkey,
    state_key,
)
from bayes_featsel.domains.minigrid.spec import BENCHMARK, REWARD_NOTE

__all__ = [
    "ACTIONS",
    "BENCHMARK",
    "CARRY_FEATURE",
    "CARRY_VALUES",
    "CELL_VALUES",
    "DOOR_STATE_VALUES",
    "GOAL_REWARD",
    "REWARD_NOTE",
    "STEP_REWARD",
    "VIEW_SIZE",
    "DoorKeyTask",
    "PlannedDoorKey",
    "cell_position",
    "env_id",
    "feature_names",
    "feature_values",
    "make_env",
    "plan_doorkey",
    "state_key",
    "task_view_features",
    "view_codes",
    "view_feature",
    "view_features",
]
