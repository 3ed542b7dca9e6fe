"""What the factory's and the key-and-door domain's grids share: cells, moves, the task layout.

Both domains play on a rectangular grid of terrain codes whose non-wall cells are the
places the agent can be.  Their MDP tables start from the same three facts: which cells
are free (in row-major order, :func:`free_cells`), what lies one move away from each of them
(:func:`step_cells`), and which layout a new task is played on (:func:`task_layout`).  Each
domain keeps its own terrain codes, rules and rewards.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, TypeVar

import numpy as np

__all__ = ["free_cells", "step_cells", "task_layout"]

LayoutT = TypeVar("LayoutT")


def free_cells(grid: np.ndarray, wall: int) -> tuple[np.ndarray, np.ndarray]:
    """The non-wall cells of ``grid`` in row-major order, and each cell's index on the grid.

    Parameters
    ----------
    grid : np.ndarray
        Terrain codes, ``(rows, cols)``.
    wall : int
        The code of a wall.

    Returns
    -------
    cells : np.ndarray
        int64 ``(n_cells, 2)``: the (row, col) of every non-wall cell, row-major.
    cell_id : np.ndarray
        int64 of ``grid``'s shape: the index of each cell in ``cells``, -1 on walls.
    """
    walk = grid != wall
    cells = np.argwhere(walk).astype(np.int64)
    cell_id = np.full(grid.shape, -1, dtype=np.int64)
    cell_id[walk] = np.arange(len(cells))
    return cells, cell_id


def step_cells(
    grid: np.ndarray,
    cells: np.ndarray,
    cell_id: np.ndarray,
    move: tuple[int, int],
    off_grid: int,
) -> tuple[np.ndarray, np.ndarray]:
    """What lies one ``move`` away from every cell: its terrain, and its index in ``cells``.

    Parameters
    ----------
    grid : np.ndarray
        Terrain codes, ``(rows, cols)``.
    cells, cell_id : np.ndarray
        As :func:`free_cells` returns them.
    move : tuple of int
        ``(d_row, d_col)``.
    off_grid : int
        The terrain code read off the grid (a wall).

    Returns
    -------
    terrain : np.ndarray
        ``(n_cells,)``, of ``grid``'s dtype: the terrain at each cell plus ``move``
        (``off_grid`` outside the grid).
    target : np.ndarray
        int64 ``(n_cells,)``: the index in ``cells`` of that cell; -1 where it is a wall or
        off the grid.
    """
    rows, cols = grid.shape
    tr, tc = cells[:, 0] + move[0], cells[:, 1] + move[1]
    inside = (tr >= 0) & (tr < rows) & (tc >= 0) & (tc < cols)
    terrain = np.full(len(cells), off_grid, dtype=grid.dtype)
    terrain[inside] = grid[tr[inside], tc[inside]]
    target = np.where(inside, cell_id[np.clip(tr, 0, rows - 1), np.clip(tc, 0, cols - 1)], -1)
    return terrain, target


def task_layout(
    rng: np.random.Generator,
    layout: Any,
    kind: type[LayoutT],
    draw: Callable[..., LayoutT],
    options: Mapping[str, Any],
) -> LayoutT:
    """The layout of a new task: ``layout`` as given, else a random one from ``draw``.

    Parameters
    ----------
    rng : np.random.Generator
        Handed to ``draw``; not used when ``layout`` is given.
    layout : object or None
        A fixed floor, which must be a ``kind``.
    kind : type
        The domain's layout class.
    draw : callable
        ``draw(rng, **options) -> kind``: the domain's random layout.
    options : Mapping
        ``draw``'s options; those that are None are dropped, and any other is an error when
        ``layout`` is given.

    Returns
    -------
    object
        ``layout``, or the layout drawn.

    Raises
    ------
    TypeError
        When ``layout`` is neither None nor a ``kind``.
    ValueError
        When ``layout`` is given with options.
    """
    options = {k: v for k, v in options.items() if v is not None}
    if layout is None:
        return draw(rng, **options)
    if not isinstance(layout, kind):
        raise TypeError(f"layout must be a {kind.__name__} or None, got {type(layout).__name__}")
    if options:
        raise ValueError(f"layout is given, so {sorted(options)} cannot also be given")
    return layout
