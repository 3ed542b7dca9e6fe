"""Gymnasium env of the key-and-door domain: ``KeyDoorEnv``, id ``bayes_featsel/KeyDoor-v0``.

The task is drawn at construction (seeded); ``step`` looks its transitions up in the tables
of :class:`~bayes_featsel.domains.keydoor.KeyDoorDomain`.  ``import bayes_featsel`` registers
it (once per process), so ``gymnasium.make("bayes_featsel/KeyDoor-v0", seed=0)`` works after
it, and ``gymnasium.make("bayes_featsel:bayes_featsel/KeyDoor-v0", seed=0)`` in a fresh
interpreter.

The registration adds a time limit of 500 steps.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayes_featsel.domains._tabular_env import TabularEnv, register_env
from bayes_featsel.domains.keydoor.tasks import (
    ACTIONS,
    STAGES,
    KeyDoorDomain,
    KeyDoorLayout,
    sample_task,
)

__all__ = ["KEYDOOR_ENV_ID", "KeyDoorEnv"]

#: The id under which :class:`KeyDoorEnv` is registered with gymnasium.
KEYDOOR_ENV_ID = "bayes_featsel/KeyDoor-v0"


class KeyDoorEnv(TabularEnv):
    """The key-and-door domain as a gymnasium environment.

    Parameters
    ----------
    render_mode : {None, "ansi"}
        ``"ansi"``: :meth:`render` returns the map as text, the agent as ``@``.
    seed : int, np.random.Generator or None
        Draws the task at construction.
    layout : KeyDoorLayout, optional
        Keep this floor instead of drawing a random one.
    observation : {"state", "features"}, default "state"
        ``"state"``: ``Discrete(rows·cols·3)``, the index ``(row·cols + col)·3 + stage``
        (its size depends only on the grid size, so a new task keeps the space).
        ``"features"``: ``MultiDiscrete`` of the eight codes of ``FEATURES``.
    **layout_options
        ``shape``, ``wall_density`` of ``random_keydoor``.

    Notes
    -----
    ``reset(options={"new_task": True})`` draws a new task from ``np_random`` (a new random
    layout of the same size, unless ``layout`` was given).  ``info`` is ``{}``; the current
    task is ``env.unwrapped.domain`` and its state index ``env.unwrapped.state``.  ``step``
    takes an integer action (a Python or numpy int; not a ``bool``, a float or a string).
    """

    _ACTIONS = ACTIONS
    _LAYOUT_OPTIONS = ("shape", "wall_density")

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        seed: int | np.random.Generator | None = None,
        layout: KeyDoorLayout | None = None,
        observation: str = "state",
        **layout_options: Any,
    ):
        super().__init__(render_mode, seed, layout, observation, layout_options)

    def _new_task(self, rng: np.random.Generator) -> KeyDoorDomain:
        if self._layout is not None:
            return sample_task(rng, layout=self._layout)
        return sample_task(rng, **self._layout_options)

    def _cell_codes(self, domain: KeyDoorDomain) -> int:
        """The stages: a cell's codes."""
        return len(STAGES)

    def _state_index(self, domain: KeyDoorDomain) -> np.ndarray:
        """``(row·cols + col)·3 + stage`` of every state."""
        cols = domain.layout.shape[1]
        return (domain.cells[:, 0] * cols + domain.cells[:, 1]) * len(STAGES) + domain.stages


def register() -> None:
    """Register :class:`KeyDoorEnv` as ``bayes_featsel/KeyDoor-v0`` (once per process)."""
    register_env(
        KEYDOOR_ENV_ID, "bayes_featsel.domains.keydoor.env:KeyDoorEnv", max_episode_steps=500
    )


register()
