"""Gymnasium env of the factory domain: ``FactoryEnv``, registered as ``bayes_featsel/Factory-v0``.

The task is fixed at construction (seeded), so the ``Discrete`` spaces are defined; its
transitions are the precomputed tables of :class:`FactoryDomain`, looked up in ``step``.

Importing the package (``import bayes_featsel``, or any of its modules) registers the env,
once per process.  Two ways to make it with ``gymnasium.make``::

    import gymnasium as gym
    import bayes_featsel

    env = gym.make("bayes_featsel/Factory-v0", seed=0)

or, in an interpreter that has not imported the package, with the package named in the id
(gymnasium imports the module before the colon, which registers the env, then looks up the
whole id after it)::

    env = gym.make("bayes_featsel:bayes_featsel/Factory-v0", seed=0)

Keyword arguments of ``gym.make`` go to :class:`FactoryEnv`; the registration adds a time
limit of 5000 steps.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bayes_featsel._checks import check_int
from bayes_featsel.domains._tabular_env import TabularEnv, register_env
from bayes_featsel.domains.factory.layout import WALL, Layout, random_layout
from bayes_featsel.domains.factory.tasks import (
    ACTIONS,
    TABLE_BYTES_PER_STATE,
    FactoryDomain,
    check_tables_fit,
    sample_task,
)

__all__ = ["ENV_ID", "FactoryEnv"]

#: The id under which :class:`FactoryEnv` is registered with gymnasium.
ENV_ID = "bayes_featsel/Factory-v0"

#: Bytes per state of the env's own look-up tables, besides the domain's: ``next_state`` and
#: ``reward`` as lists of 6-item lists (8 + 104 bytes a row, 32 bytes an int, 24 a float),
#: ``terminal`` and the state observations as lists (8, and 8 + 32), the feature codes as
#: int64 (80).  Measured with ``tracemalloc`` on Python 3.11: 688 bytes.
ENV_BYTES_PER_STATE = (8 + 104 + 6 * 32) + (8 + 104 + 6 * 24) + 8 + (8 + 32) + 10 * 8


class FactoryEnv(TabularEnv):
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
        ``shape``, ``wall_density``, ``n_types``, ``segment_length``, ``preset`` of
        ``random_layout`` (the default wall form is the ``"cells"`` preset, as
        ``sample_task``'s).

    Notes
    -----
    ``reset(options={"new_task": True})`` draws a new task from the env's ``np_random`` (so
    ``reset(seed=...)`` makes it reproducible): a new random layout of the same grid size,
    or new components on the fixed ``layout`` when one was given.  The start cell is drawn
    uniformly from the task's ``start_states``.  ``step`` returns ``info == {}``; the current
    :class:`FactoryDomain` is ``env.unwrapped.domain`` and its state ``env.unwrapped.state``.
    ``step`` takes an integer action (a Python or numpy int; not a ``bool``, a float or a
    string).

    The env keeps its own copy of the tables as Python lists (the fastest look-ups of a
    Python step): with the domain's, about 800 bytes a state.  A task whose tables would
    exceed the memory budget (:func:`bayes_featsel.set_memory_budget`) is refused before
    anything is built, with ``bayes_featsel.MemoryBudgetError``: 11 components on a 15×15
    floor would take about 20 GB.
    """

    _ACTIONS = ACTIONS
    _LAYOUT_OPTIONS = ("shape", "wall_density", "n_types", "segment_length", "preset")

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
        self._n_components = n_components
        self._items = items
        super().__init__(render_mode, seed, layout, observation, layout_options)

    def _new_task(self, rng: np.random.Generator) -> FactoryDomain:
        """Draw a task as ``sample_task`` does; first refuse one that cannot fit in memory."""
        layout = self._layout
        if layout is None:
            layout = random_layout(rng, **self._layout_options)
        n_components = check_int(
            self._n_components, "n_components (the layout's types)", 1, layout.n_types
        )
        check_tables_fit(
            int(np.count_nonzero(layout.grid != WALL)),
            n_components,
            per_state=TABLE_BYTES_PER_STATE + ENV_BYTES_PER_STATE,
            what="FactoryEnv tables (the domain's, and the env's as Python lists)",
        )
        return sample_task(rng, layout=layout, n_components=n_components, items=self._items)

    def _cell_codes(self, domain: FactoryDomain) -> int:
        """``3**n_components``: the status codes of a cell."""
        return domain.n_status

    def _state_index(self, domain: FactoryDomain) -> np.ndarray:
        """``(row·cols + col)·3**n_components + status code`` of every state."""
        cols = domain.layout.shape[1]
        flat_cell = domain.cells[:, 0] * cols + domain.cells[:, 1]
        codes = np.arange(domain.n_states) % domain.n_status
        return np.repeat(flat_cell, domain.n_status) * domain.n_status + codes


def register() -> None:
    """Register :class:`FactoryEnv` as ``bayes_featsel/Factory-v0`` (once per process)."""
    register_env(ENV_ID, "bayes_featsel.domains.factory.env:FactoryEnv", max_episode_steps=5000)


register()
