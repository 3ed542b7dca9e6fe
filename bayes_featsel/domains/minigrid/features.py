r"""Features of MiniGrid's egocentric view: one per cell of the 7×7 view, plus what is carried.

MiniGrid's observation ``obs["image"]`` is a ``(7, 7, 3)`` array indexed ``[x, y]`` of the
agent's view, already rotated so that the agent looks *up*: it stands at ``x = 3, y = 6``
(the bottom row, centre), the cell in front of it is ``x = 3, y = 5``, and channel 0 is the
object type (``minigrid.core.constants.OBJECT_TO_IDX``).  Cells hidden behind walls are
``"unseen"`` (DoorKey does not see through walls); the agent's own cell shows what it
carries.

Names (:func:`view_feature`): ``View_r{r}_c{c}`` is the cell of view row ``r`` and column
``c`` as the view is drawn, ``r = 0`` the farthest row ahead and ``r = 6`` the agent's own
row, ``c = 0`` the leftmost column and ``c = 6`` the rightmost: the cell ``r`` rows and
``c − 3`` columns to the right of the agent's is ``View_r{6 − ahead}_c{3 + right}``.  So

- ``View_r5_c3`` is the cell in front of the agent (the one ``forward``, ``pickup``,
  ``drop`` and ``toggle`` act on);
- ``View_r6_c3`` is the agent's own cell, which shows the carried object (``"key"``) or
  ``"empty"``: the same information as ``Carrying``;
- ``View_r6_c2`` and ``View_r6_c4`` are the cells to its left and right.

``Carrying`` is the type of the carried object (``"nothing"`` when the hands are empty).

The value sets are fixed (:data:`CELL_VALUES`, :data:`CARRY_VALUES`), the objects DoorKey
can show, so that every task's counts share one value set (K_f = 6 per cell, 2 for
``Carrying``).  With ``door_state=True`` a door cell also says whether the door is open,
closed or locked (:data:`DOOR_STATE_VALUES`, K_f = 8): the object type alone does not tell
a locked door (toggle it, holding the key) from an open one (walk through).

Nothing here imports minigrid: the codes are those of ``OBJECT_TO_IDX`` (minigrid 3.x),
checked against it by the planner.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np

__all__ = [
    "CARRY_FEATURE",
    "CARRY_VALUES",
    "CELL_VALUES",
    "DOOR_STATE_VALUES",
    "VIEW_SIZE",
    "cell_position",
    "feature_names",
    "feature_values",
    "task_view_features",
    "view_codes",
    "view_feature",
    "view_features",
]

#: Side of MiniGrid's square egocentric view (``agent_view_size``, 7 by default).
VIEW_SIZE = 7
#: The feature of the carried object.
CARRY_FEATURE = "Carrying"
#: Object types a DoorKey view cell can show (their ``OBJECT_TO_IDX`` codes: 0, 1, 2, 4, 5,
#: 8).
CELL_VALUES = ("unseen", "empty", "wall", "door", "key", "goal")
#: ``CELL_VALUES`` with a door's state (``Door.encode``'s state 0 open, 1 closed, 2 locked).
DOOR_STATE_VALUES = (
    "unseen", "empty", "wall", "door_open", "door_closed", "door_locked", "key", "goal",
)  # fmt: skip
#: Values of ``Carrying``.
CARRY_VALUES = ("nothing", "key")

# minigrid 3.x OBJECT_TO_IDX of the types above (the planner checks them against minigrid)
OBJECT_CODES = {"unseen": 0, "empty": 1, "wall": 2, "door": 4, "key": 5, "goal": 8}


def view_feature(row: int, col: int) -> str:
    """The name of the view cell of row ``row`` and column ``col`` (see the module notes).

    Parameters
    ----------
    row, col : int
        In ``[0, 7)``; row 6 is the agent's row, column 3 its column.

    Returns
    -------
    str
        ``f"View_r{row}_c{col}"``.
    """
    for name, v in (("row", row), ("col", col)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or not 0 <= v < VIEW_SIZE:
            raise ValueError(f"{name} must be an int in [0, {VIEW_SIZE}), got {v!r}")
    return f"View_r{int(row)}_c{int(col)}"


def cell_position(feature: Hashable) -> tuple[int, int] | None:
    """``(row, col)`` of a view feature's name, or None for another feature (``Carrying``)."""
    if not isinstance(feature, str) or not feature.startswith("View_r"):
        return None
    try:
        r, c = feature.removeprefix("View_r").split("_c")
        return int(r), int(c)
    except ValueError:
        return None


def feature_names() -> list[str]:
    """The 50 feature names: the 49 view cells row by row, then ``Carrying``."""
    return [view_feature(r, c) for r in range(VIEW_SIZE) for c in range(VIEW_SIZE)] + [
        CARRY_FEATURE
    ]


def feature_values(*, door_state: bool = False) -> dict[str, list[str]]:
    """Each feature's value labels (``observations.attrs["values"]``, the counts' coords)."""
    cells = list(DOOR_STATE_VALUES if door_state else CELL_VALUES)
    return {f: list(cells) for f in feature_names()[:-1]} | {CARRY_FEATURE: list(CARRY_VALUES)}


def _type_table(door_state: bool) -> np.ndarray:
    """Lookup ``(object code, state) -> value code``; -1 marks an object DoorKey never shows."""
    labels = DOOR_STATE_VALUES if door_state else CELL_VALUES
    table = np.full((256, 3), -1, dtype=np.int64)
    for name, code in OBJECT_CODES.items():
        if name == "door" and door_state:
            for state, suffix in enumerate(("open", "closed", "locked")):
                table[code, state] = labels.index(f"door_{suffix}")
        else:
            table[code, :] = labels.index(name)
    return table


_TABLES = {False: _type_table(False), True: _type_table(True)}


def view_codes(image: Any, carrying: str | None, *, door_state: bool = False) -> np.ndarray:
    """The 50 feature codes of one view (value positions in :func:`feature_values`).

    Parameters
    ----------
    image : array_like
        ``obs["image"]``, uint8 ``(7, 7, 3)`` indexed ``[x, y, channel]``.
    carrying : str or None
        The carried object's type (``env.carrying.type``), None when nothing is carried.
    door_state : bool, default False
        Tell open, closed and locked doors apart.

    Returns
    -------
    np.ndarray
        int64 ``(50,)`` in the order of :func:`feature_names`.

    Raises
    ------
    ValueError
        When the image is not ``(7, 7, 3)``, or shows an object or carries a thing DoorKey
        does not have (naming it).
    """
    image = np.asarray(image)
    if image.shape != (VIEW_SIZE, VIEW_SIZE, 3):
        raise ValueError(
            f"image must be a ({VIEW_SIZE}, {VIEW_SIZE}, 3) MiniGrid view, got {image.shape}"
        )
    # [x, y] -> [row = y, col = x], then row by row
    types = image[:, :, 0].T.astype(np.int64)
    states = np.minimum(image[:, :, 2].T.astype(np.int64), 2)
    codes = _TABLES[bool(door_state)][types, states].ravel()
    if (codes < 0).any():
        bad = sorted(set(types.ravel()[codes < 0].tolist()))
        raise ValueError(
            f"image shows object code(s) {bad}, which the DoorKey features do not know "
            f"(known: {OBJECT_CODES})"
        )
    if carrying is None:
        carry = 0
    elif carrying in CARRY_VALUES[1:]:
        carry = CARRY_VALUES.index(carrying)
    else:
        raise ValueError(f"carrying must be None or one of {CARRY_VALUES[1:]}, got {carrying!r}")
    return np.append(codes, carry)


def task_view_features(task: Any) -> Callable[[Any, Any], dict[str, str]]:
    """:func:`view_features` as ``task``'s observations have them (door states where they do).

    ``task`` is a planned layout (a :class:`~bayes_featsel.domains.minigrid.DoorKeyTask`); the
    result, ``features(obs, info) -> dict``, is a ``feature_fn`` for ``collect_counts``.
    """
    door_state = "door_open" in task.observations.attrs["values"][feature_names()[0]]
    return functools.partial(view_features, door_state=door_state)


def view_features(obs: Any, info: Any, *, door_state: bool = False) -> dict[str, str]:
    """The 50 features of one step as labels: a ``feature_fn`` for ``collect_counts``.

    Parameters
    ----------
    obs : Mapping
        MiniGrid's observation (its ``"image"``).
    info : Mapping
        The step's info with ``"carrying"`` (the carried object's type or None), as
        :class:`~bayes_featsel.domains.minigrid.PlannedDoorKey` gives it.
    door_state : bool, default False
        Tell open, closed and locked doors apart (bind it with ``functools.partial``).

    Returns
    -------
    dict
        Feature name → value label, in the order of :func:`feature_names`.
    """
    try:
        image, carrying = obs["image"], info["carrying"]
    except (KeyError, TypeError, IndexError):
        raise ValueError(
            "view_features needs obs['image'] and info['carrying'] (wrap the env with "
            "bayes_featsel.domains.minigrid.make_env)"
        ) from None
    codes = view_codes(image, carrying, door_state=door_state)
    cells = DOOR_STATE_VALUES if door_state else CELL_VALUES
    labels = [cells[c] for c in codes[:-1]] + [CARRY_VALUES[codes[-1]]]
    return dict(zip(feature_names(), labels, strict=True))
