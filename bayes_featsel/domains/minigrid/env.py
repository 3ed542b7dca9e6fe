"""A wrapper that pins a DoorKey layout and puts the planner's state in ``info``.

MiniGrid's observation is the egocentric view, which does not determine the state (the
same view recurs in many places).  :class:`PlannedDoorKey` wraps the real gymnasium env
(``gymnasium.make(env_id(size))``) of one :class:`~bayes_featsel.domains.minigrid.DoorKeyTask`:

- ``reset`` ignores the seed it is given and resets to the task's own seed, so every
  episode plays the same layout from the same start (one task, one layout);
- ``reset`` and ``step`` add ``info["state"]`` (the planner's state number, looked up from
  the live env) and ``info["carrying"]`` (the carried object's type, or None).

So :func:`bayes_featsel.collect_counts` can follow the task's optimal actions
(``task.optimal[info["state"]]``) on the real env: the counts on the optimal paths.
minigrid is imported by :func:`make_env`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from bayes_featsel.domains.minigrid.planner import DoorKeyTask, env_id, import_minigrid

__all__ = ["PlannedDoorKey", "make_env"]


class PlannedDoorKey(gym.Wrapper):
    """The real DoorKey env of one planned task, with the state in ``info``.

    Parameters
    ----------
    env : gymnasium.Env
        ``gymnasium.make(env_id(task.size))``.
    task : DoorKeyTask
        The planned layout (its ``seed`` and ``index``).
    """

    def __init__(self, env: Any, task: DoorKeyTask):
        if not isinstance(task, DoorKeyTask):
            raise TypeError(f"task must be a DoorKeyTask, got {type(task).__name__}")
        super().__init__(env)
        self.task = task

    def _info(self, info: dict) -> dict:
        carrying = self.env.unwrapped.carrying
        return {
            **info,
            "state": self.task.state_of(self.env),
            "carrying": None if carrying is None else carrying.type,
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset to the task's layout (``seed`` is ignored: the layout is the task's)."""
        obs, info = self.env.reset(seed=self.task.seed, options=options)
        return obs, self._info(info)

    def step(self, action: Any):
        """Step the real env; ``info`` gains ``state`` and ``carrying``."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._info(info)


def make_env(task: DoorKeyTask) -> Any:
    """The real gymnasium DoorKey env of ``task``'s size, wrapped in :class:`PlannedDoorKey`.

    Parameters
    ----------
    task : DoorKeyTask
        A planned layout.

    Returns
    -------
    PlannedDoorKey
        A ``gymnasium.Wrapper`` of ``gymnasium.make(env_id(task.size))``.
    """
    if not isinstance(task, DoorKeyTask):
        raise TypeError(f"task must be a DoorKeyTask, got {type(task).__name__}")
    import_minigrid()  # registers the MiniGrid ids
    return PlannedDoorKey(gym.make(env_id(task.size)), task)
