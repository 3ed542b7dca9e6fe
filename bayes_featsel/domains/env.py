"""Gymnasium env of the factory domain: ``FactoryEnv``, registered as ``bayes_featsel/Factory-v0``.

The task is fixed at construction (seeded), so the ``Discrete`` spaces are defined; its
transitions are the precomputed tables of :class:`FactoryDomain`, looked up in ``step``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bayes_featsel._checks import check_seed
from bayes_featsel.domains.factory import ACTIONS, FEATURES, ITEMS, FactoryDomain, sample_task
from bayes_featsel.domains.layout import TERRAIN, Layout

__all__ = ["ENV_ID", "FactoryEnv"]

#: The id under which :class:`FactoryEnv` is registered with gymnasium.
ENV_ID = "bayes_featsel/Factory-v0"


class FactoryEnv(gym.Env):
    """The factory domain (paper Section V-A) as a gymnasium environment.

    Parameters
    ----------
    render_mode : {None, "ansi"}
        ``"ansi"``: :meth:`render` returns the map as text with the robot as ``@``.
    seed : int, np.random.Generator or None
        Draws the task (layout and components) at construction.
    layout : Layout, optional
        Keep this floor instead of drawing a random one.
    n_components : int, default 4
        Components per task.
    items : {"stage", "next", "holding"}, default "stage"
        Definition of the Items feature (see ``ITEMS``).
    observation : {"state", "features"}, default "state"
        ``"state"``: ``Discrete(rows·cols·3**n_components)``, the index
        ``(row·cols + col)·3**n_components + status code`` (its size depends only on the grid
        size and the number of components, so a new task keeps the space).  ``"features"``:
        ``MultiDiscrete`` of the ten codes of ``FEATURES`` (terrain of the 3×3 cells around
        the robot, then Items).
    **layout_options
        ``shape``, ``wall_density``, ``n_types``, ``segment_length`` of ``random_layout``.

    Notes
    -----
    ``reset(options={"new_task": True})`` draws a new task from the env's ``np_random`` (so
    ``reset(seed=...)`` makes it reproducible): a new random layout of the same grid size,
    or new components on the fixed ``layout`` when one was given.  The start cell is drawn
    uniformly from the task's ``start_states``.  ``step`` returns ``info == {}``; the current
    :class:`FactoryDomain` is ``env.unwrapped.domain`` and its state ``env.unwrapped.state``.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        seed: int | np.random.Generator | None = None,
        layout: Layout | None = None,
        n_components: int = 4,
        items: str = "stage",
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
        self.render_mode = render_mode
        self._observation = observation
        self._fixed_layout = layout
        self._task_kwargs = {"n_components": n_components, "items": items, **layout_options}
        domain = sample_task(check_seed(seed, "seed"), layout=layout, **self._task_kwargs)
        if layout is None:
            self._task_kwargs["shape"] = domain.layout.shape
        self._set_domain(domain)
        rows, cols = domain.layout.shape
        self.action_space = spaces.Discrete(len(ACTIONS))
        if observation == "state":
            self.observation_space = spaces.Discrete(rows * cols * domain.n_status)
        else:
            nvec = [len(TERRAIN)] * (len(FEATURES) - 1) + [len(ITEMS[items])]
            self.observation_space = spaces.MultiDiscrete(np.array(nvec, dtype=np.int64))
        self.state = int(domain.start_states[0])

    def _set_domain(self, domain: FactoryDomain) -> None:
        self.domain = domain
        cols = domain.layout.shape[1]
        flat_cell = domain.cells[:, 0] * cols + domain.cells[:, 1]
        codes = np.arange(domain.n_states) % domain.n_status
        # Plain Python containers: list look-ups are the fastest thing in a Python step.
        self._next = domain.next_state.tolist()
        self._reward = domain.reward.tolist()
        self._terminal = domain.terminal.tolist()
        flat = np.repeat(flat_cell, domain.n_status) * domain.n_status + codes
        self._obs_index = flat.tolist()
        self._features = domain.observation_codes.astype(np.int64)

    def _obs(self, state: int) -> Any:
        if self._observation == "state":
            return self._obs_index[state]
        return self._features[state].copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode at a random start cell, nothing procured.

        Parameters
        ----------
        seed : int, optional
            Seeds ``np_random`` (start cells and new tasks).
        options : dict, optional
            ``{"new_task": True}`` draws a new task first (see the class notes).

        Returns
        -------
        observation, info
        """
        super().reset(seed=seed)
        if options:
            unknown = set(options) - {"new_task"}
            if unknown:
                raise ValueError(f"options: unknown key(s) {sorted(unknown)}; known: ['new_task']")
            if options.get("new_task"):
                self._set_domain(
                    sample_task(self.np_random, layout=self._fixed_layout, **self._task_kwargs)
                )
        starts = self.domain.start_states
        self.state = int(starts[self.np_random.integers(len(starts))])
        return self._obs(self.state), {}

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Take an action: returns ``(observation, reward, terminated, truncated, info)``."""
        s = self.state
        a = int(action)
        if not 0 <= a < 6:
            raise ValueError(f"action must be in [0, 6), got {action!r}")
        s2 = self._next[s][a]
        self.state = s2
        return self._obs(s2), self._reward[s][a], self._terminal[s2], False, {}

    def render(self) -> str | None:
        """The map with the robot as ``@`` (``render_mode="ansi"``), else None."""
        if self.render_mode == "ansi":
            return self.domain.render(self.state)
        return None


def register() -> None:
    """Register :class:`FactoryEnv` as ``bayes_featsel/Factory-v0`` (once per process)."""
    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID,
            entry_point="bayes_featsel.domains.env:FactoryEnv",
            max_episode_steps=5000,
        )
