"""MiniGrid DoorKey's registry entry: the :class:`~bayes_featsel.domains.ViewBenchmark`.

The view study (:mod:`bayes_featsel.experiments.minigrid`) finds it by its type
(:func:`~bayes_featsel.domains.get_benchmark`).  DoorKey registers no figure settings: the
figures do not run on it.
"""

from __future__ import annotations

from bayes_featsel.domains.minigrid import env, features, planner
from bayes_featsel.domains.spec import ViewBenchmark

__all__ = ["BENCHMARK", "REWARD_NOTE"]

#: What the tables' reward is, for the study's attrs.
_STEP, _GOAL = planner.STEP_REWARD, planner.GOAL_REWARD
REWARD_NOTE = (
    f"{_STEP:+g} a step, {_GOAL:+g} for the step that enters the goal (in place of "
    f"{_STEP:+g}); a plan of L steps returns 2 - L (MiniGrid's own reward depends on the "
    "step count and is not used)"
)

#: DoorKey as the view study reads it: the agent at the bottom row's centre of its 7×7 view.
BENCHMARK = ViewBenchmark(
    name="minigrid",
    task_type=planner.DoorKeyTask,
    plan=planner.plan_doorkey,
    make_env=env.make_env,
    observer=features.task_view_features,
    features=tuple(features.feature_names()),
    actions=tuple(planner.ACTIONS),
    env_id=planner.env_id,
    view_size=features.VIEW_SIZE,
    agent=(features.VIEW_SIZE - 1, features.VIEW_SIZE // 2),
    cell_position=features.cell_position,
    carry_feature=features.CARRY_FEATURE,
    reward_note=REWARD_NOTE,
)
