r"""The key-and-door gridworld: a second domain, as MDP tables of the :class:`Domain` protocol.

A task is a floor split in two rooms by a wall with one locked door: the key lies in the
start room, the goal in the other.  The agent must pick the key up, open the door and walk
to the goal.  The state is the agent's cell and the *stage* (:data:`STAGES`): ``start`` (the
key not yet picked up), ``key`` (held, the door still locked), ``open`` (the door open; the
key is kept).  Actions (:data:`ACTIONS`) and rewards (:data:`REWARDS`):

- ``N``, ``S``, ``E``, ``W``: move one cell, reward −1; moving into a wall, off the grid or
  into the locked door is a bump: −10 and the agent stays (the table
  :attr:`KeyDoorDomain.collision`, which Q-learning counts per episode).  ``N`` is row − 1.
  Entering the goal gives +100 (instead of −1) and ends the episode.
- ``Pickup`` on the key's cell in stage ``start``: −1 and the stage becomes ``key``; any
  other ``Pickup``: −10, nothing changes.
- ``Open`` in stage ``key`` next to the door (one of the four neighbouring cells): −1 and the
  stage becomes ``open``; any other ``Open``: −10, nothing changes.

The states are the (cell, stage) pairs reachable from the start states (every free cell of
the start room in stage ``start``); terminal states (the goal) are absorbing with reward 0.
The whole MDP is built with numpy, no Python loop over states.

Observations φ(s) (:data:`FEATURES`, eight): the terrain (:data:`TERRAIN`) of the four
cells next to the agent (``North``, ``South``, ``East``, ``West``; off the grid reads as
wall), of two diagonal cells (``NorthEast``, ``SouthWest``) and of its own cell (``Here``),
as the agent sees it in its stage — the key's cell reads ``free`` once the key is picked up,
the door reads ``open`` once opened — and the flag ``HasKey`` (:data:`HAS_KEY`).  Two
diagonals, not four: they are controls that the dynamics never read, and all four would
make the dense count tensor 36 times larger (6⁹·2·6 ≈ 1.2·10⁸ cells against
6⁷·2·6 ≈ 3.4·10⁶, below the factory's φ4).

Which features are relevant is a fact of the dynamics: ``next_state`` and ``reward`` read
the four neighbours (a move is blocked by a wall or the locked door; ``Open`` needs the door
among them), ``Here`` (``Pickup`` needs the key there) and ``HasKey`` (``Open`` needs it),
and never the diagonals: :data:`RELEVANT` and :data:`DIAGONALS`.  That is what the
optimal policies' counts show too, with a difference from the factory: ``Here`` alone tells
when ``Pickup`` is optimal, but ``HasKey`` changes the optimal action only next to the door
(``Open`` there, or walk on to the key): the threshold-free ``rule="bayes"`` keeps exactly
:data:`RELEVANT` from 80 tasks' policies, and misses ``HasKey`` from 20–40 (measured over
three seeds each; ``tests/test_keydoor.py``).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr
from scipy import ndimage

from bayes_featsel._checks import SeedLike, check_int, check_real, check_seed
from bayes_featsel.domains._grid import free_cells, step_cells, task_layout
from bayes_featsel.memory import check_allocation

__all__ = [
    "ACTIONS",
    "DIAGONALS",
    "FEATURES",
    "FEATURE_SETS",
    "HAS_KEY",
    "LEGEND",
    "OFFSETS",
    "RELEVANT",
    "REWARDS",
    "STAGES",
    "TERRAIN",
    "KeyDoorDomain",
    "KeyDoorLayout",
    "parse_keydoor",
    "random_keydoor",
    "sample_task",
    "sample_tasks",
]

#: Terrain labels; a grid cell holds the index of its label.  ``open`` is the door once
#: opened: it appears in observations, never in a layout's grid.
TERRAIN: tuple[str, ...] = ("free", "wall", "key", "door", "open", "goal")
FREE, WALL, KEY, DOOR, OPEN, GOAL = range(6)

#: Action labels, in the column order of every (state, action) table.
ACTIONS: tuple[str, ...] = ("N", "S", "E", "W", "Pickup", "Open")
_MOVES = ((-1, 0), (1, 0), (0, 1), (0, -1))  # N, S, E, W as (d_row, d_col)
_PICKUP, _OPEN = 4, 5

#: Rewards: a move or a successful Pickup/Open, a bump (wall, grid edge, locked door), a
#: Pickup or Open that does nothing, and entering the goal (instead of "move").
REWARDS: dict[str, float] = {"move": -1.0, "bump": -10.0, "failure": -10.0, "goal": 100.0}

#: The stage of a task: the key not yet picked up; held with the door locked; door open.
STAGES: tuple[str, ...] = ("start", "key", "open")

#: The eight features: the terrain of the cell in each of four directions from the agent
#: (``North`` is row − 1), of two diagonal cells, of its own cell, and whether it holds the key.
FEATURES: tuple[str, ...] = (
    "North", "South", "East", "West", "NorthEast", "SouthWest", "Here", "HasKey",
)  # fmt: skip
#: (d_row, d_col) of the cell each terrain feature reads, in the order of FEATURES.
OFFSETS: dict[str, tuple[int, int]] = {
    "North": (-1, 0), "South": (1, 0), "East": (0, 1), "West": (0, -1),
    "NorthEast": (-1, 1), "SouthWest": (1, -1), "Here": (0, 0),
}  # fmt: skip

#: Values of ``HasKey``.
HAS_KEY: tuple[str, ...] = ("no", "yes")

#: The features that ``next_state`` and ``reward`` read (see the module notes).
RELEVANT: tuple[str, ...] = ("North", "South", "East", "West", "Here", "HasKey")
#: The diagonal cells observed: the dynamics never read them.
DIAGONALS: tuple[str, ...] = ("NorthEast", "SouthWest")

#: Feature sets of the experiments (as the factory's φ1–φ4): the agent's own cell and flag,
#: the four neighbours, both (:data:`RELEVANT`), and all eight.
FEATURE_SETS: dict[str, list[str]] = {
    "here": ["Here", "HasKey"],
    "cross": ["North", "South", "East", "West"],
    "local": list(RELEVANT),
    "all": list(FEATURES),
}

#: Symbols of the text maps (:func:`parse_keydoor`).
LEGEND: dict[str, str] = {
    "#": "wall",
    ".": "free floor",
    "k": "the key (in the start room)",
    "D": "the locked door (the only way between the rooms)",
    "G": "the goal (in the other room)",
}
_SYMBOLS = {"#": WALL, ".": FREE, "k": KEY, "D": DOOR, "G": GOAL}
_FOUR = ndimage.generate_binary_structure(2, 1)  # 4-connectivity: N, S, E, W moves
_MAX_SIDE = 2**15
#: Bytes per (cell, stage) pair while the tables are built: next_state and reward of the
#: full product (6 × 8 each), their reachable copies, the observations (8) and masks.
_BYTES_PER_STATE = 4 * 6 * 8 + 8 + 32
#: Most tasks one call of :func:`sample_tasks` draws.
MAX_TASKS = 2**31 - 1


@dataclass(frozen=True, eq=False)
class KeyDoorLayout:
    """A two-room floor: terrain codes, with exactly one key, one door and one goal.

    Parameters
    ----------
    grid : array_like of int
        Shape ``(rows, cols)``, codes indexing :data:`TERRAIN` (``open`` excluded).  Row 0
        is north; cells off the grid count as walls.
    name : str, optional
        Where the layout came from.

    Raises
    ------
    ValueError
        Unless the grid holds one key, one door and one goal, the door is the only way from
        the key's room (the *start room*: the cells reachable from the key without the
        door) to the goal, and every non-wall cell is reachable from the key once the door
        is open.

    Attributes
    ----------
    key, door, goal : tuple of int
        (row, col) of each.
    start_room : np.ndarray
        bool ``(rows, cols)``: the start room's cells.
    """

    grid: np.ndarray
    name: str | None = None

    def __post_init__(self) -> None:
        grid = np.array(self.grid, dtype=np.int8)
        if grid.ndim != 2 or min(grid.shape, default=0) == 0:
            raise ValueError(f"grid must be a non-empty 2-d array, got shape {grid.shape}")
        if grid.min() < 0 or grid.max() >= len(TERRAIN) or (grid == OPEN).any():
            raise ValueError(f"grid codes must index TERRAIN {TERRAIN}, 'open' excepted")
        where = {}
        for code in (KEY, DOOR, GOAL):
            cells = np.argwhere(grid == code)
            if len(cells) != 1:
                raise ValueError(
                    f"grid must hold exactly one {TERRAIN[code]!r} cell, got {len(cells)}"
                )
            where[code] = (int(cells[0, 0]), int(cells[0, 1]))
        rooms, _ = ndimage.label((grid != WALL) & (grid != DOOR), structure=_FOUR)
        start = rooms == rooms[where[KEY]]
        if start[where[GOAL]]:
            raise ValueError("the goal must not be reachable from the key without the door")
        every, n = ndimage.label(grid != WALL, structure=_FOUR)
        if n != 1:
            raise ValueError("every non-wall cell must be reachable once the door is open")
        grid.setflags(write=False)
        start.setflags(write=False)
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "key", where[KEY])
        object.__setattr__(self, "door", where[DOOR])
        object.__setattr__(self, "goal", where[GOAL])
        object.__setattr__(self, "start_room", start)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the grid."""
        return self.grid.shape  # type: ignore[return-value]

    def to_text(self) -> str:
        """The map in the text format of :func:`parse_keydoor`."""
        symbols = {code: sym for sym, code in _SYMBOLS.items()}
        return "\n".join("".join(symbols[int(v)] for v in row) for row in self.grid) + "\n"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, KeyDoorLayout):
            return NotImplemented
        return np.array_equal(self.grid, other.grid)

    def __hash__(self) -> int:
        return hash((self.grid.tobytes(), self.shape))

    def __repr__(self) -> str:
        name = f" {self.name!r}" if self.name else ""
        return f"<KeyDoorLayout{name} {self.shape[0]}x{self.shape[1]}>"


def parse_keydoor(text: str, *, name: str | None = None) -> KeyDoorLayout:
    """Parse a text map (one line per row; symbols :data:`LEGEND`).

    Raises
    ------
    ValueError
        On ragged rows or an unknown symbol (naming its line and column, 1-based), and as
        :class:`KeyDoorLayout` does.
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    lines = text.strip("\n").split("\n")
    width = len(lines[0])
    rows = []
    for i, line in enumerate(lines, 1):
        if len(line) != width:
            raise ValueError(f"line {i}: {len(line)} cells, the first line has {width}")
        bad = [j for j, ch in enumerate(line, 1) if ch not in _SYMBOLS]
        if bad:
            raise ValueError(
                f"line {i}, column {bad[0]}: unknown symbol {line[bad[0] - 1]!r} "
                f"(legend: {sorted(_SYMBOLS)})"
            )
        rows.append([_SYMBOLS[ch] for ch in line])
    return KeyDoorLayout(np.array(rows, dtype=np.int8), name=name)


def random_keydoor(
    seed: SeedLike = None,
    *,
    shape: tuple[int, int] = (9, 9),
    wall_density: float = 0.1,
) -> KeyDoorLayout:
    """Draw a two-room floor: a border, a dividing wall with one door, obstacles, key, goal.

    The dividing wall is vertical or horizontal (half the draws each), at a random position
    with at least one row or column of room on each side, its door at a random cell; the key
    goes in a room drawn at random (so it lies east, west, north or south of the door alike).
    Then single-cell obstacles, each kept only if every non-wall cell stays reachable, until
    ``wall_density`` of the rooms' cells are wall; then the key and the goal go on free
    cells of their rooms.

    Parameters
    ----------
    seed : int, np.random.Generator or None
        Seed or generator; the same seed gives the same layout.
    shape : (int, int), default (9, 9)
        Grid size (rows, cols), border included; each from 5 to 2**15.
    wall_density : float, default 0.1
        Fraction of the rooms' cells that become obstacles, in ``[0, 0.5]``.

    Returns
    -------
    KeyDoorLayout
    """
    rng = check_seed(seed, "seed")
    if not isinstance(shape, Sequence) or isinstance(shape, str) or len(shape) != 2:
        raise TypeError(f"shape must be a pair (rows, cols), got {shape!r}")
    rows, cols = (check_int(v, "shape", 5, _MAX_SIDE) for v in shape)
    wall_density = check_real(wall_density, "wall_density", 0.0, 0.5)
    horizontal = bool(rng.integers(2))
    # draw with a vertical wall on (n_rows, n_cols), then transpose for a horizontal one
    n_rows, n_cols = (cols, rows) if horizontal else (rows, cols)
    grid = np.full((n_rows, n_cols), FREE, dtype=np.int8)
    grid[[0, -1], :] = WALL
    grid[:, [0, -1]] = WALL
    split = int(rng.integers(2, n_cols - 2))
    door_row = int(rng.integers(1, n_rows - 1))
    grid[:, split] = WALL
    grid[door_row, split] = DOOR
    side = np.zeros(grid.shape, dtype=bool)
    side[:, :split] = True  # the west room, if the key goes there
    key_west = bool(rng.integers(2))
    room_cells = np.flatnonzero(grid == FREE)
    target = int(round(wall_density * room_cells.size))
    placed = 0
    for cell in rng.permutation(room_cells):
        if placed == target:
            break
        r, c = divmod(int(cell), n_cols)
        grid[r, c] = WALL
        free_west = ((grid == FREE) & side).any()
        free_east = ((grid == FREE) & ~side).any()
        _, n = ndimage.label(grid != WALL, structure=_FOUR)
        if n == 1 and free_west and free_east:
            placed += 1
        else:
            grid[r, c] = FREE
    start_side = side if key_west else ~side
    free_start = np.flatnonzero((grid == FREE) & start_side)
    free_goal = np.flatnonzero((grid == FREE) & ~start_side)
    grid.flat[int(rng.choice(free_start))] = KEY
    grid.flat[int(rng.choice(free_goal))] = GOAL
    if horizontal:
        grid = grid.T.copy()
    return KeyDoorLayout(grid, name="random")


class KeyDoorDomain:
    """One key-and-door task as MDP tables (see the module notes for the rules).

    Parameters
    ----------
    layout : KeyDoorLayout
        The floor.

    Attributes
    ----------
    cells : np.ndarray
        int64 ``(n_states, 2)``: the (row, col) of each state.
    stages : np.ndarray
        int8 ``(n_states,)``: the stage of each state (index into :data:`STAGES`).
    next_state, reward : np.ndarray
        int64 / float64 ``(n_states, n_actions)``.
    terminal : np.ndarray
        bool ``(n_states,)``: at the goal (absorbing, reward 0).
    collision : np.ndarray
        bool ``(n_states, n_actions)``: the move is a bump (into a wall, off the grid or into
        the locked door: reward −10, the agent stays); built on first access.
    start_states : np.ndarray
        int64: every free cell of the start room (the key's included) in stage ``start``.
    observation_codes : np.ndarray
        int8 ``(n_states, 8)``: the codes of :data:`FEATURES`.

    Notes
    -----
    States are the reachable (cell, stage) pairs, ordered by stage, then row-major by cell.
    """

    actions: tuple[str, ...] = ACTIONS
    n_actions: int = len(ACTIONS)
    features: tuple[str, ...] = FEATURES

    def __init__(self, layout: KeyDoorLayout):
        if not isinstance(layout, KeyDoorLayout):
            raise TypeError(f"layout must be a KeyDoorLayout, got {type(layout).__name__}")
        self.layout = layout
        self._build()

    def _build(self) -> None:
        grid = self.layout.grid
        cells, cell_id = free_cells(grid, WALL)
        n_cells, n_stages, n_actions = len(cells), len(STAGES), len(ACTIONS)
        check_allocation(
            n_cells * n_stages * _BYTES_PER_STATE,
            f"KeyDoorDomain tables for {n_cells} cells x {n_stages} stages",
            "use a smaller layout",
        )
        r, c = cells[:, 0], cells[:, 1]
        stage = np.arange(n_stages)
        # full product, state = stage * n_cells + cell (stage-major: the order kept below)
        here = stage[:, None] * n_cells + np.arange(n_cells)[None, :]  # (stage, cell)
        nxt = np.empty((n_stages, n_cells, n_actions), dtype=np.int64)
        rew = np.empty((n_stages, n_cells, n_actions), dtype=np.float64)
        for a, move in enumerate(_MOVES):
            terrain, target = step_cells(grid, cells, cell_id, move, WALL)
            ok = (terrain != WALL)[None, :] & ((terrain != DOOR)[None, :] | (stage == 2)[:, None])
            nxt[:, :, a] = np.where(ok, stage[:, None] * n_cells + target[None, :], here)
            rew[:, :, a] = np.where(
                ok, np.where(terrain == GOAL, REWARDS["goal"], REWARDS["move"])[None, :],
                REWARDS["bump"],
            )  # fmt: skip
        at_key = (r == self.layout.key[0]) & (c == self.layout.key[1])
        door_r, door_c = self.layout.door
        by_door = np.abs(r - door_r) + np.abs(c - door_c) == 1
        for a, where, before in ((_PICKUP, at_key, 0), (_OPEN, by_door, 1)):
            ok = where[None, :] & (stage == before)[:, None]
            nxt[:, :, a] = np.where(ok, here + n_cells, here)
            rew[:, :, a] = np.where(ok, REWARDS["move"], REWARDS["failure"])
        goal = (grid[r, c] == GOAL)[None, :] & np.ones((n_stages, 1), dtype=bool)
        nxt[goal] = here[goal][:, None]  # absorbing
        rew[goal] = 0.0
        nxt = nxt.reshape(-1, n_actions)
        rew = rew.reshape(-1, n_actions)

        # keep the states reachable from the start states (breadth-first, a frontier a round)
        start = np.flatnonzero(self.layout.start_room[r, c])  # stage 0: state = cell
        reach = np.zeros(n_stages * n_cells, dtype=bool)
        frontier = start
        while frontier.size:
            reach[frontier] = True
            succ = np.unique(nxt[frontier])
            frontier = succ[~reach[succ]]
        index = np.cumsum(reach) - 1
        keep = np.flatnonzero(reach)
        self.next_state = index[nxt[keep]]
        self.reward = rew[keep]
        st, cl = np.divmod(keep, n_cells)
        self.stages = st.astype(np.int8)
        self.cells = cells[cl]
        self.terminal = grid[self.cells[:, 0], self.cells[:, 1]] == GOAL
        self.start_states = index[start]
        self.n_states = len(keep)

        # observations: the terrain as the agent sees it in its stage
        seen = np.repeat(np.pad(grid, 1, constant_values=WALL)[None], n_stages, axis=0)
        kr, kc = self.layout.key
        seen[1:, kr + 1, kc + 1] = FREE  # picked up
        seen[2, door_r + 1, door_c + 1] = OPEN
        obs = np.empty((self.n_states, len(FEATURES)), dtype=np.int8)
        sr, scl = self.cells[:, 0] + 1, self.cells[:, 1] + 1
        for k, (dr, dc) in enumerate(OFFSETS.values()):
            obs[:, k] = seen[self.stages, sr + dr, scl + dc]
        obs[:, -1] = self.stages >= 1
        self.observation_codes = obs
        for arr in (self.next_state, self.reward, self.terminal, self.start_states,
                    self.cells, self.stages, self.observation_codes):  # fmt: skip
            arr.setflags(write=False)

    @property
    def values(self) -> dict[str, list[str]]:
        """Feature → value labels of :attr:`observations`."""
        out = {f: list(TERRAIN) for f in FEATURES[:-1]}
        out["HasKey"] = list(HAS_KEY)
        return out

    @functools.cached_property
    def collision(self) -> np.ndarray:
        """Bumps: bool ``(n_states, n_actions)``, True where a move leaves the agent in place.

        A move (``N``, ``S``, ``E``, ``W``) from a non-terminal state that leaves the agent
        where it was: into a wall, off the grid or into the locked door (reward −10).  Not
        the reward alone: a failed ``Pickup`` or ``Open`` costs −10 too, and is no bump.
        Read-only; built on first access and kept.
        """
        moves = len(_MOVES)
        table = np.zeros(self.next_state.shape, dtype=bool)
        stays = self.next_state[:, :moves] == np.arange(self.n_states)[:, None]
        table[:, :moves] = stays & ~self.terminal[:, None]
        table.setflags(write=False)
        return table

    @functools.cached_property
    def observations(self) -> xr.DataArray:
        """φ(s) of every state: ``xr.DataArray`` (``state``, ``feature``) of int8 codes.

        ``feature`` has the coords :data:`FEATURES`; ``attrs["values"]`` maps each feature to
        its labels (:data:`TERRAIN`, :data:`HAS_KEY`).
        """
        return xr.DataArray(
            self.observation_codes,
            dims=("state", "feature"),
            coords={"feature": list(FEATURES)},
            attrs={"values": self.values},
        )

    def state_index(self, row: int, col: int, stage: int | str = 0) -> int:
        """The state of the agent at (row, col) in ``stage`` (an index or a :data:`STAGES` label).

        Raises
        ------
        ValueError
            When that (cell, stage) pair is not a reachable state.
        """
        if isinstance(stage, str):
            if stage not in STAGES:
                raise ValueError(f"stage must be one of {list(STAGES)}, got {stage!r}")
            stage = STAGES.index(stage)
        stage = check_int(stage, "stage", 0, len(STAGES) - 1)
        hit = np.flatnonzero(
            (self.cells[:, 0] == row) & (self.cells[:, 1] == col) & (self.stages == stage)
        )
        if hit.size == 0:
            raise ValueError(
                f"(row, col, stage) = ({row}, {col}, {STAGES[stage]!r}) is not a reachable state"
            )
        return int(hit[0])

    def render(self, state: int | None = None) -> str:
        """The map as text (:data:`LEGEND`), the agent as ``@``, and its stage."""
        lines = [list(line) for line in self.layout.to_text().splitlines()]
        if state is None:
            return "\n".join("".join(line) for line in lines) + "\n"
        state = check_int(state, "state", 0, self.n_states - 1)
        stage = int(self.stages[state])
        if stage >= 1:
            lines[self.layout.key[0]][self.layout.key[1]] = "."
        if stage == 2:
            lines[self.layout.door[0]][self.layout.door[1]] = "_"
        r, c = self.cells[state]
        lines[r][c] = "@"
        return "\n".join("".join(line) for line in lines) + f"\n[{STAGES[stage]}]\n"

    def __repr__(self) -> str:
        rows, cols = self.layout.shape
        return f"<KeyDoorDomain {rows}x{cols} n_states={self.n_states}>"


def sample_task(
    seed: SeedLike = None,
    *,
    layout: KeyDoorLayout | None = None,
    shape: tuple[int, int] | None = None,
    wall_density: float | None = None,
) -> KeyDoorDomain:
    """Draw a task: a new random layout (:func:`random_keydoor`) unless ``layout`` is given.

    The :data:`~bayes_featsel.domains.TaskSampler` of this domain: ``sample_task(rng)``.

    Parameters
    ----------
    seed : int, np.random.Generator or None
        Seed or generator; the same seed gives the same task.
    layout : KeyDoorLayout, optional
        Keep this floor (then ``shape`` and ``wall_density`` cannot be given).
    shape, wall_density : optional
        Options of :func:`random_keydoor` (defaults there: 9×9, 0.1).

    Returns
    -------
    KeyDoorDomain
    """
    rng = check_seed(seed, "seed")
    options = {"shape": shape, "wall_density": wall_density}
    return KeyDoorDomain(task_layout(rng, layout, KeyDoorLayout, random_keydoor, options))


def sample_tasks(n: int, seed: SeedLike = None, **kwargs) -> list[KeyDoorDomain]:
    """Draw ``n`` tasks with :func:`sample_task` from one generator (``kwargs`` passed on)."""
    n = check_int(n, "n", 0, MAX_TASKS)
    rng = check_seed(seed, "seed")
    return [sample_task(rng, **kwargs) for _ in range(int(n))]
