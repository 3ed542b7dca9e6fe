"""What the factory's and the key-and-door domain's gymnasium envs share: :class:`TabularEnv`.

Both envs play one task (a :class:`~bayes_featsel.Domain`) by looking its
deterministic tables up: ``step`` reads ``next_state``, ``reward`` and ``terminal``,
``reset`` draws a start state from ``start_states``, the observation is the state's index
on the grid (``"state"``) or its feature codes φ(s) (``"features"``), and ``render`` is the
domain's ``render``.  A subclass gives only what is its own: its task sampler
(``_new_task``), the grid index of each state (``_state_index``, ``_cell_codes``), its docs,
and its env id and episode cap (:func:`register_env`).

Like the env modules that use it, this module imports gymnasium; ``import bayes_featsel``
does not import it.
"""

from __future__ import annotations

import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from bayes_featsel._checks import check_seed
from bayes_featsel.domains.base import Domain

__all__ = ["TabularEnv", "register_env"]


class TabularEnv(gym.Env):
    """A gymnasium env that plays one task of a domain through its tables (private base).

    Parameters
    ----------
    render_mode : {None, "ansi"}
        ``"ansi"``: :meth:`render` returns ``domain.render(state)``.
    seed : int, np.random.Generator or None
        Draws the task at construction (``_new_task``).
    layout : object or None
        A fixed floor, handed to ``_new_task`` as ``self._layout``; then no layout option may
        be given.
    observation : {"state", "features"}
        ``"state"``: the grid index of the state (``_state_index``); ``"features"``: its row
        of ``domain.observation_codes`` (int64, a copy).
    layout_options : dict
        Keyword arguments of the subclass's random layout, among ``_LAYOUT_OPTIONS``; those
        that are None are dropped.  Without a fixed ``layout``, ``shape`` is then pinned to
        the first task's, so that a new task keeps the spaces.

    Notes
    -----
    A subclass sets ``_ACTIONS`` (the action labels) and ``_LAYOUT_OPTIONS``, and defines
    ``_new_task(rng)``, ``_state_index(domain)`` and ``_cell_codes(domain)``.  The spaces
    follow from the first task: ``action_space`` is ``Discrete(len(_ACTIONS))``;
    ``observation_space`` is ``Discrete(rows·cols·_cell_codes(domain))`` for ``"state"``,
    and for ``"features"`` a ``MultiDiscrete`` of the number of labels of each feature in
    ``domain.values``.  ``step`` takes an int (a Python int directly, the fast path of a
    Python loop; numpy ints and 0-d integer arrays too; a ``bool``, a float or a string is a
    ``TypeError``).
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    _ACTIONS: tuple[str, ...] = ()
    _LAYOUT_OPTIONS: tuple[str, ...] = ()

    def __init__(
        self,
        render_mode: str | None,
        seed: int | np.random.Generator | None,
        layout: Any,
        observation: str,
        layout_options: dict[str, Any],
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        if observation not in ("state", "features"):
            raise ValueError(f"observation must be 'state' or 'features', got {observation!r}")
        known = self._LAYOUT_OPTIONS
        unknown = sorted(set(layout_options) - set(known))
        if unknown:
            raise TypeError(f"unknown layout option(s) {unknown}; known: {list(known)}")
        options = {k: v for k, v in layout_options.items() if v is not None}
        if layout is not None and options:
            raise ValueError(f"layout is given, so {sorted(options)} cannot also be given")
        self.render_mode = render_mode
        self._observation = observation
        self._layout = layout
        self._layout_options = options
        self._n_actions = len(self._ACTIONS)
        domain = self._new_task(check_seed(seed, "seed"))
        if layout is None:
            self._layout_options["shape"] = domain.layout.shape
        self._set_domain(domain)
        self.state = int(domain.start_states[0])
        rows, cols = domain.layout.shape
        self.action_space = spaces.Discrete(self._n_actions)
        if observation == "state":
            self.observation_space = spaces.Discrete(rows * cols * self._cell_codes(domain))
        else:
            nvec = [len(labels) for labels in domain.values.values()]
            self.observation_space = spaces.MultiDiscrete(np.array(nvec, dtype=np.int64))

    def _new_task(self, rng: np.random.Generator) -> Domain:
        """Draw a task from ``rng`` (on ``self._layout`` if one is fixed)."""
        raise NotImplementedError

    def _state_index(self, domain: Domain) -> np.ndarray:
        """The ``"state"`` observation of every state of ``domain``: int ``(n_states,)``."""
        raise NotImplementedError

    def _cell_codes(self, domain: Domain) -> int:
        """How many ``"state"`` observations one grid cell spans (``_state_index``'s stride)."""
        raise NotImplementedError

    def _set_domain(self, domain: Domain) -> None:
        self.domain = domain
        index = self._state_index(domain)
        # Plain Python containers: list look-ups are the fastest thing in a Python step.
        self._next = domain.next_state.tolist()
        self._reward = domain.reward.tolist()
        self._terminal = domain.terminal.tolist()
        self._obs_index = index.tolist()
        self._features = domain.observation_codes.astype(np.int64)

    def _obs(self, state: int) -> Any:
        if self._observation == "state":
            return self._obs_index[state]
        return self._features[state].copy()

    def _check_action(self, action: Any) -> int:
        """An action index: an int (numpy ints and 0-d integer arrays too, ``bool`` refused)."""
        if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
            action = action.item()
        if isinstance(action, bool | np.bool_) or not isinstance(action, numbers.Integral):
            raise TypeError(
                f"action must be an int in [0, {self._n_actions}) (an index into ACTIONS "
                f"{list(self._ACTIONS)}), got {type(action).__name__} {action!r}"
            )
        return int(action)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode at a start state drawn uniformly from the task's ``start_states``.

        Parameters
        ----------
        seed : int, optional
            Seeds ``np_random`` (start states and new tasks).
        options : dict, optional
            ``{"new_task": True}`` draws a new task first (see the class notes).

        Returns
        -------
        observation, info
            ``info`` is ``{}``.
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
        """Take an action: returns ``(observation, reward, terminated, truncated, info)``.

        ``action`` is an int in ``[0, len(ACTIONS))`` (an index into ``ACTIONS``): a Python
        or numpy integer; a ``bool``, a float or a string is a ``TypeError``.  ``truncated``
        is False (the registration's time limit truncates) and ``info`` is ``{}``.
        """
        s = self.state
        a = action if type(action) is int else self._check_action(action)  # fast path: an int
        if not 0 <= a < self._n_actions:
            raise ValueError(f"action must be in [0, {self._n_actions}), got {action!r}")
        s2 = self._next[s][a]
        self.state = s2
        return self._obs(s2), self._reward[s][a], self._terminal[s2], False, {}

    def render(self) -> str | None:
        """The map with the agent as ``@`` (``render_mode="ansi"``), else None."""
        if self.render_mode == "ansi":
            return self.domain.render(self.state)
        return None


def register_env(env_id: str, entry_point: str, max_episode_steps: int) -> None:
    """Register ``entry_point`` with gymnasium as ``env_id``, unless it already is.

    Parameters
    ----------
    env_id : str
        The id, namespace included (``"bayes_featsel/Factory-v0"``).
    entry_point : str
        ``"module:Class"`` of the env.
    max_episode_steps : int
        The time limit that ``gymnasium.make`` wraps the env in.
    """
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=entry_point, max_episode_steps=max_episode_steps)
