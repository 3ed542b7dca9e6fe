"""MiniGrid DoorKey's registry entry: the :class:`~bayes_featsel.domains.ViewBenchmark`.

The view study (:mod:`bayes_featsel.experiments.minigrid`) finds it by its type
(:func:`~bayes_featsel.domains.get_benchmark`).  DoorKey registers no figure settings: the
figures do not run on it.
"""

from __future__ import annotations

from bayes_featsel.domains.minigrid.env import make_env
from bayes_featsel.domains.minigrid.features import (
    CARRY_FEATURE,
    VIEW_SIZE,
    cell_position,
    feature_names,
    task_view_features,
)
from bayes_featsel.domains.minigrid.planner import (
    ACTIONS,
    GOAL_REWARD,
    STEP_REWARD,
    DoorKeyTask,
    env_id,
    plan_doorkey,
)
from bayes_featsel.domains.spec import ViewBenchmark

__all__ = ["BENCHMARK", "REWARD_NOTE"]

#: What the tables' reward is, for the study's attrs.
REWARD_NOTE = (
    f"{STEP_REWARD:+g} a step, {GOAL_REWARD:+g} for the step that enters the goal (in place of "
    f"{STEP_REWARD:+g}); a plan of L steps returns 2 - L (MiniGrid's own reward depends on the "
    "step count and is not used)"
)

#: DoorKey as the view study reads it: the agent at the bottom row's centre of its 7×7 view.
BENCHMARK = ViewBenchmark(
    name="minigrid",
    task_type=DoorKeyTask,
    plan=plan_doorkey,
    make_env=make_env,
    observer=task_view_features,
    features=tuple(feature_names()),
    actions=tuple(ACTIONS),
    env_id=env_id,
    view_size=VIEW_SIZE,
    agent=(VIEW_SIZE - 1, VIEW_SIZE // 2),
    cell_position=cell_position,
    carry_feature=CARRY_FEATURE,
    reward_note=REWARD_NOTE,
)
