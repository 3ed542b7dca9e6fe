"""Gymnasium env of the key-and-door domain: ``KeyDoorEnv``, id ``bayes_featsel/KeyDoor-v0``.

The task is drawn at construction (seeded); ``step`` looks its transitions up in the tables
of :class:`~bayes_featsel.domains.keydoor.KeyDoorDomain`.  Importing this module imports
gymnasium and registers the env (once per process); ``import bayes_featsel`` does not.
As for the factory, ``gymnasium.make`` takes the module in the id::

    import gymnasium as gym

    env = gym.make("bayes_featsel.domains.keydoor.env:bayes_featsel/KeyDoor-v0", seed=0)

The registration adds a time limit of 500 steps.
"""

from __future__ import annotations

import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bayes_featsel._checks import check_seed
from bayes_featsel.domains.keydoor.tasks import (
    ACTIONS,
    FEATURES,
    HAS_KEY,
    STAGES,
    TERRAIN,
    KeyDoorDomain,
    KeyDoorLayout,
    sample_task,
)

__all__ = ["KEYDOOR_ENV_ID", "KeyDoorEnv"]

#: The id under which :class:`KeyDoorEnv` is registered with gymnasium.
KEYDOOR_ENV_ID = "bayes_featsel/KeyDoor-v0"

_N_ACTIONS = len(ACTIONS)
_OPTIONS = ("shape", "wall_density")


class KeyDoorEnv(gym.Env):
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
    task is ``env.unwrapped.domain`` and its state index ``env.unwrapped.state``.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        seed: int | np.random.Generator | None = None,
        layout: KeyDoorLayout | None = None,
        observation: str = "state",
        **layout_options: Any,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if observation not in ("state", "features"):
            raise ValueError(f"observation must be 'state' or 'features', got {observation!r}")
        unknown = sorted(set(layout_options) - set(_OPTIONS))
        if unknown:
            raise TypeError(f"unknown layout option(s) {unknown}; known: {list(_OPTIONS)}")
        self._options = {k: v for k, v in layout_options.items() if v is not None}
        if layout is not None and self._options:
            raise ValueError(f"layout is given, so {sorted(self._options)} cannot also be given")
        self.render_mode = render_mode
        self._observation = observation
        self._layout = layout
        domain = self._new_task(check_seed(seed, "seed"))
        self._options.setdefault("shape", domain.layout.shape)
        self._set_domain(domain)
        rows, cols = domain.layout.shape
        self.action_space = spaces.Discrete(_N_ACTIONS)
        if observation == "state":
            self.observation_space = spaces.Discrete(rows * cols * len(STAGES))
        else:
            nvec = [len(TERRAIN)] * (len(FEATURES) - 1) + [len(HAS_KEY)]
            self.observation_space = spaces.MultiDiscrete(np.array(nvec, dtype=np.int64))
        self.state = int(domain.start_states[0])

    def _new_task(self, rng: np.random.Generator) -> KeyDoorDomain:
        if self._layout is not None:
            return sample_task(rng, layout=self._layout)
        return sample_task(rng, **self._options)

    def _set_domain(self, domain: KeyDoorDomain) -> None:
        self.domain = domain
        cols = domain.layout.shape[1]
        flat = (domain.cells[:, 0] * cols + domain.cells[:, 1]) * len(STAGES) + domain.stages
        self._next = domain.next_state.tolist()
        self._reward = domain.reward.tolist()
        self._terminal = domain.terminal.tolist()
        self._obs_index = flat.tolist()
        self._features = domain.observation_codes.astype(np.int64)

    def _obs(self, state: int) -> Any:
        if self._observation == "state":
            return self._obs_index[state]
        return self._features[state].copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode at a random start cell (stage ``start``).

        ``options={"new_task": True}`` draws a new task first.
        """
        super().reset(seed=seed)
        if options:
            unknown = set(options) - {"new_task"}
            if unknown:
                raise ValueError(f"options: unknown key(s) {sorted(unknown)}; known: ['new_task']")
            if options.get("new_task"):
                self._set_domain(self._new_task(self.np_random))
        starts = self.domain.start_states
        self.state = int(starts[self.np_random.integers(len(starts))])
        return self._obs(self.state), {}

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Take an action (an int in [0, 6), an index into ``ACTIONS``)."""
        if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
            action = action.item()
        if isinstance(action, bool | np.bool_) or not isinstance(action, numbers.Integral):
            raise TypeError(
                f"action must be an int in [0, {_N_ACTIONS}) (an index into ACTIONS "
                f"{list(ACTIONS)}), got {type(action).__name__} {action!r}"
            )
        a = int(action)
        if not 0 <= a < _N_ACTIONS:
            raise ValueError(f"action must be in [0, {_N_ACTIONS}), got {action!r}")
        s = self.state
        s2 = self._next[s][a]
        self.state = s2
        return self._obs(s2), self._reward[s][a], self._terminal[s2], False, {}

    def render(self) -> str | None:
        """The map with the agent as ``@`` (``render_mode="ansi"``), else None."""
        if self.render_mode == "ansi":
            return self.domain.render(self.state)
        return None


def register() -> None:
    """Register :class:`KeyDoorEnv` as ``bayes_featsel/KeyDoor-v0`` (once per process)."""
    if KEYDOOR_ENV_ID not in gym.registry:
        gym.register(
            id=KEYDOOR_ENV_ID,
            entry_point="bayes_featsel.domains.keydoor.env:KeyDoorEnv",
            max_episode_steps=500,
        )


register()
