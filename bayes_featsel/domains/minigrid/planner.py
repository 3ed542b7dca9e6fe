r"""A breadth-first planner over MiniGrid DoorKey's deterministic dynamics, and its MDP tables.

:func:`plan_doorkey` resets ``minigrid.envs.DoorKeyEnv(size=size)`` with a seed (the seed
fixes the layout: the wall's column, the door's row, the key's cell and the agent's start
pose), then enumerates every state reachable from the start by breadth-first search.  A
state is what MiniGrid's dynamics read:

- ``grid.encode()`` (every cell's object, colour and state: the key's cell, whether the door
  is locked, closed or open);
- ``carrying`` (the carried object, or nothing; the key can be dropped on any empty cell in
  front of the agent);
- ``agent_pos`` and ``agent_dir``.

The step count is not part of it: the planner lifts MiniGrid's ``max_steps`` so that no
step is truncated.  Each state is restored (the grid rebuilt with ``Grid.decode``), and each
of the 7 actions is taken with the environment's own ``step``; its observation is computed
once per state by the environment's own ``gen_obs``, the view the agent sees there.

Rewards.  MiniGrid's own reward, ``1 − 0.9·t/max_steps`` on reaching the goal, depends on
the step count ``t``, which is not part of the state.  The tables use instead
:data:`STEP_REWARD` = −1 for every step and :data:`GOAL_REWARD` = +1 for the step that
enters the goal (in place of the −1): a plan of ``L`` steps returns ``2 − L``.  Every step
costs, so under any discount γ the optimal policy takes a shortest path to the goal, and
the optimal actions of a state are exactly those of the breadth-first distances:
:math:`a` is optimal at ``s`` iff ``d(next(s, a)) = d(s) − 1``, ``d`` the number of steps to
the goal.  (A state with no path to the goal, if any, has every action tied.)

The result, :class:`DoorKeyTask`, satisfies :class:`bayes_featsel.Domain`, so
value iteration, Q-learning and ε-QPAP (Algorithm 1) run on it with the compiled kernels,
and its observations are the view features of
:mod:`bayes_featsel.domains.minigrid.features`.

minigrid is imported inside the functions that need it (the optional extra
``bayes_featsel[minigrid]``).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int
from bayes_featsel.domains.minigrid.features import (
    OBJECT_CODES,
    feature_names,
    feature_values,
    view_codes,
)

__all__ = [
    "ACTIONS",
    "GOAL_REWARD",
    "STEP_REWARD",
    "DoorKeyTask",
    "env_id",
    "import_minigrid",
    "plan_doorkey",
    "state_key",
]

#: MiniGrid's 7 actions (``minigrid.core.actions.Actions``), in their index order.
ACTIONS = ("left", "right", "forward", "pickup", "drop", "toggle", "done")
#: Reward of a step that does not enter the goal (the tables' reward, not MiniGrid's).
STEP_REWARD = -1.0
#: Reward of the step that enters the goal, in place of :data:`STEP_REWARD`.
GOAL_REWARD = 1.0

StateKey = tuple[bytes, tuple[int, int, int] | None, int, int, int]


def import_minigrid() -> Any:
    """Import minigrid (and register its environments), or say how to install it."""
    try:
        import minigrid
    except ImportError as err:  # pragma: no cover - the extra is installed in CI
        raise ImportError(
            "the MiniGrid benchmark needs the optional extra: "
            "python -m pip install 'bayes_featsel[minigrid]' (minigrid>=3,<4, which also "
            "installs pygame-ce)"
        ) from err
    from minigrid.core.constants import OBJECT_TO_IDX

    wrong = {k: v for k, v in OBJECT_CODES.items() if OBJECT_TO_IDX.get(k) != v}
    if wrong:  # pragma: no cover - minigrid 3.x has these codes
        raise ImportError(
            f"minigrid {minigrid.__version__} encodes objects differently from what the "
            f"DoorKey features expect ({wrong} vs {OBJECT_TO_IDX}); install minigrid>=3,<4"
        )
    return minigrid


def env_id(size: int) -> str:
    """The registered gymnasium id of DoorKey of side ``size``: ``MiniGrid-DoorKey-6x6-v0``."""
    size = check_int(size, "size", 5)
    return f"MiniGrid-DoorKey-{size}x{size}-v0"


def state_key(env: Any) -> StateKey:
    """The planner's state of a live MiniGrid env: ``(grid bytes, carried, x, y, dir)``.

    Parameters
    ----------
    env : minigrid.minigrid_env.MiniGridEnv or a wrapper of one
        After ``reset``.

    Returns
    -------
    tuple
        ``grid.encode()`` as bytes, the carried object's ``encode()`` (or None),
        ``agent_pos`` and ``agent_dir``: hashable, the key of :attr:`DoorKeyTask.index`.
    """
    env = getattr(env, "unwrapped", env)
    carrying = env.carrying
    x, y = env.agent_pos
    return (
        env.grid.encode().tobytes(),
        None if carrying is None else tuple(int(v) for v in carrying.encode()),
        int(x),
        int(y),
        int(env.agent_dir),
    )


@dataclass(frozen=True, eq=False)
class DoorKeyTask:
    """One DoorKey layout (one seed) as MDP tables: a :class:`~bayes_featsel.Domain`.

    States are numbered in breadth-first order from the start (state 0).

    Attributes
    ----------
    seed : int
        The reset seed of the layout.
    size : int
        Side of the grid (walls included).
    next_state : np.ndarray
        int64 ``(n_states, 7)``; terminal states loop on themselves.
    reward : np.ndarray
        float64 ``(n_states, 7)``: :data:`GOAL_REWARD` for entering the goal, else
        :data:`STEP_REWARD`; 0 at terminal states.
    terminal : np.ndarray
        bool ``(n_states,)``: the agent stands on the goal.
    start_states : np.ndarray
        ``[0]``, the layout's start.
    actions : tuple
        :data:`ACTIONS`.
    observations : xr.DataArray
        int codes (``state``, ``feature``) of the 50 view features, with
        ``attrs["values"]``.
    distance : np.ndarray
        int64 ``(n_states,)``: steps to the goal on a shortest path (0 at terminal states,
        −1 where the goal cannot be reached).
    optimal : np.ndarray
        bool ``(n_states, 7)``: the optimal actions (every tied one); all False at terminal
        states.
    plan : tuple of int
        A shortest plan from the start (the first optimal action at every step).
    max_steps : int
        MiniGrid's own step limit of the env (``10·size²``): the episode cap for learning.
    seconds : float
        Wall time of the planning (enumeration, observations and distances).
    index : dict
        :func:`state_key` → state number.
    """

    seed: int
    size: int
    next_state: np.ndarray
    reward: np.ndarray
    terminal: np.ndarray
    start_states: np.ndarray
    actions: tuple
    observations: xr.DataArray
    distance: np.ndarray
    optimal: np.ndarray
    plan: tuple[int, ...]
    max_steps: int
    seconds: float
    index: dict[StateKey, int] = field(repr=False)

    @property
    def n_states(self) -> int:
        """Number of reachable states (terminal ones included)."""
        return len(self.terminal)

    @property
    def features(self) -> list[Hashable]:
        """The feature names (the ``feature`` coord of ``observations``)."""
        return self.observations["feature"].values.tolist()

    @property
    def tie_share(self) -> float:
        """Share of the non-terminal states with more than one optimal action."""
        live = ~self.terminal
        return float((self.optimal[live].sum(axis=1) > 1).mean())

    @property
    def n_views(self) -> int:
        """Number of distinct observations (views and carried object) over all states."""
        return len(np.unique(self.observations.values, axis=0))

    def state_of(self, env: Any) -> int:
        """The state number of a live env of this layout (``KeyError`` if not reachable)."""
        return self.index[state_key(env)]

    def __repr__(self) -> str:
        return (
            f"DoorKeyTask(size={self.size}, seed={self.seed}, n_states={self.n_states}, "
            f"plan={len(self.plan)} steps, ties={self.tie_share:.0%})"
        )


def _restore(env: Any, key: StateKey, grid_cls: Any, obj_cls: Any) -> None:
    grid, carried, x, y, d = key
    env.grid = grid_cls.decode(np.frombuffer(grid, np.uint8).reshape(env.width, env.height, 3))[0]
    env.carrying = None if carried is None else obj_cls.decode(*carried)
    env.agent_pos = (x, y)
    env.agent_dir = d
    env.step_count = 0


def _distances(next_state: np.ndarray, terminal: np.ndarray) -> np.ndarray:
    """Breadth-first distances to the terminal states over the reversed edges."""
    n, n_actions = next_state.shape
    src = np.repeat(np.arange(n), n_actions)
    dst = next_state.ravel()
    keep = ~terminal[src]
    src, dst = src[keep], dst[keep]
    order = np.argsort(dst, kind="stable")
    preds, starts = src[order], np.searchsorted(dst[order], np.arange(n + 1))
    dist = np.full(n, -1, dtype=np.int64)
    frontier = np.flatnonzero(terminal)
    dist[frontier] = 0
    level = 0
    while frontier.size:
        level += 1
        cand = np.concatenate([preds[starts[s] : starts[s + 1]] for s in frontier])
        cand = np.unique(cand[dist[cand] < 0])
        dist[cand] = level
        frontier = cand
    return dist


def plan_doorkey(
    seed: int, *, size: int = 6, door_state: bool = False, max_states: int = 1_000_000
) -> DoorKeyTask:
    r"""Plan one DoorKey layout by breadth-first search and build its MDP tables.

    Parameters
    ----------
    seed : int
        The reset seed of ``DoorKeyEnv(size=size)``: it fixes the layout and the start.
    size : int, default 6
        Side of the grid, walls included (``MiniGrid-DoorKey-{size}x{size}-v0``; 6 is the
        benchmark here, 8 the larger setting, 5 the tiny one of the tests).
    door_state : bool, default False
        Observations that tell open, closed and locked doors apart (see
        :mod:`~bayes_featsel.domains.minigrid.features`).
    max_states : int, default 1000000
        Stop with an error past this many states (DoorKey-8x8 has about 10⁴).

    Returns
    -------
    DoorKeyTask
        The tables, the observations, the distances, the optimal actions and a plan.

    Raises
    ------
    ValueError
        On a bad argument, or when more than ``max_states`` states are reachable.
    ImportError
        When minigrid is not installed (``pip install 'bayes_featsel[minigrid]'``).

    Examples
    --------
    >>> from bayes_featsel.domains.minigrid import plan_doorkey
    >>> task = plan_doorkey(0, size=5)
    >>> len(task.plan) == int(task.distance[0])  # a shortest plan from the start
    True
    """
    import_minigrid()
    from minigrid.core.grid import Grid
    from minigrid.core.world_object import WorldObj
    from minigrid.envs import DoorKeyEnv

    seed = check_int(seed, "seed", 0, 2**63 - 1)
    size = check_int(size, "size", 5)
    max_states = check_int(max_states, "max_states", 1)
    if not isinstance(door_state, bool | np.bool_):
        raise TypeError(f"door_state must be a bool, got {type(door_state).__name__}")
    start_time = time.perf_counter()
    env = DoorKeyEnv(size=size)
    env.reset(seed=seed)
    max_steps = int(env.max_steps)
    env.max_steps = 2**62  # the step count is not part of the state: never truncate
    gen_obs = env.gen_obs
    # the dynamics are env.step's own; only its per-step observation is skipped (computed
    # once per state below, by the same gen_obs)
    env.gen_obs = lambda: None
    n_actions = len(ACTIONS)

    start = state_key(env)
    keys: list[StateKey] = [start]
    index: dict[StateKey, int] = {start: 0}
    terminal: list[bool] = [False]
    rows: list[list[int]] = []
    codes: list[np.ndarray] = []
    queue = deque([0])  # states are numbered in the order they are queued
    while queue:
        i = queue.popleft()
        key = keys[i]
        _restore(env, key, Grid, WorldObj)
        carrying = None if env.carrying is None else env.carrying.type
        codes.append(view_codes(gen_obs()["image"], carrying, door_state=door_state))
        if terminal[i]:
            rows.append([i] * n_actions)
            continue
        row = []
        fresh = True  # env holds state i (a step that changed the grid or hands spoils it)
        for a in range(n_actions):
            if not fresh:
                _restore(env, key, Grid, WorldObj)
            _, _, terminated, _, _ = env.step(a)
            new = state_key(env)
            # turning and moving leave grid and hands alone: undo them without a decode
            fresh = new[0] == key[0] and new[1] == key[1]
            env.agent_pos, env.agent_dir = key[2:4], key[4]
            j = index.get(new)
            if j is None:
                if len(keys) >= max_states:
                    raise ValueError(
                        f"DoorKey-{size}x{size} seed {seed} has more than max_states = "
                        f"{max_states} reachable states"
                    )
                j = index[new] = len(keys)
                keys.append(new)
                terminal.append(bool(terminated))
                queue.append(j)
            row.append(j)
        rows.append(row)

    next_state = np.asarray(rows, dtype=np.int64)
    term = np.asarray(terminal, dtype=bool)
    reward = np.where(term[next_state], GOAL_REWARD, STEP_REWARD)
    reward[term] = 0.0
    dist = _distances(next_state, term)
    live = ~term
    optimal = (dist[next_state] == (dist - 1)[:, None]) & (dist >= 1)[:, None]
    stuck = live & (dist < 0)
    optimal[stuck] = True
    plan, s = [], 0
    while not term[s] and dist[s] > 0:
        a = int(np.argmax(optimal[s]))
        plan.append(a)
        s = int(next_state[s, a])
    observations = xr.DataArray(
        np.asarray(codes, dtype=np.int64),
        dims=("state", "feature"),
        coords={"feature": feature_names()},
        attrs={"values": feature_values(door_state=door_state)},
    )
    return DoorKeyTask(
        seed=seed,
        size=size,
        next_state=next_state,
        reward=reward,
        terminal=term,
        start_states=np.array([0], dtype=np.int64),
        actions=ACTIONS,
        observations=observations,
        distance=dist,
        optimal=optimal,
        plan=tuple(plan),
        max_steps=max_steps,
        seconds=time.perf_counter() - start_time,
        index=index,
    )
