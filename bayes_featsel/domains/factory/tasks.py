r"""The factory domain of the paper (Section V-A) as vectorised MDP tables.

A task is a list of distinct component types to build on a :class:`Layout`.  The state is the
robot's cell and the status of each required component (``needed`` → ``procured`` →
``assembled``).  Actions and rewards (paper Section V-A):

- ``N``, ``S``, ``E``, ``W``: move one cell, reward −1; moving into a wall (or off the grid)
  is a collision: reward −100 and the robot stays (the table
  :attr:`FactoryDomain.collision`, which Q-learning counts per episode).  ``N`` is row − 1.
- ``Procure`` at the procurement point of a required component still ``needed``: +10 and it
  becomes ``procured``; any other ``Procure``: −10, nothing changes.
- ``Assemble`` at the assembly point of a ``procured`` component: +10 and it becomes
  ``assembled``; any other ``Assemble``: −10.  Assembling the last component completes the
  task: +100 more (so +110) and the episode ends in a terminal state.

The whole MDP is built once, with numpy and no Python loop over states, as the arrays
``next_state[s, a]``, ``reward[s, a]`` and ``terminal[s]``; terminal states are absorbing with
reward 0.  Observations φ(s) are the terrain of the 3×3 cells around the robot and the
ternary ``Items`` flag (see :data:`ITEMS`): the ten :data:`FEATURES` of φ4.

Larger neighbourhoods: ``FactoryDomain(..., neighbourhood=5)`` (and
``sample_task(..., neighbourhood=5)``) observes the 5×5 cells around the robot plus Items,
the 26 :data:`FEATURES_5X5` (the feature set ``phi5x5``).  The PosYX names extend to the
outer ring by doubling the letter of an offset of ±2: row offsets −2, −1, 0, 1, 2 are
``UU``, ``U``, ``M``, ``D``, ``DD`` and column offsets ``LL``, ``L``, ``M``, ``R``, ``RR``,
so the cell two up and two left is ``PosUULL``, two up is ``PosUUM``, two right
``PosMRR``, and the 3×3 cells keep their φ4 names (``PosUL`` … ``PosDR``): φ4 ⊂ phi5x5, as
nested chains of feature sets need.  The name is unambiguous: the row part is ``M`` or a
run of ``U`` or ``D``, the column part the rest.  Cells off the grid read as wall, as in
φ4.  The default (``neighbourhood=3``) builds the same ten-feature observations as before.
"""

from __future__ import annotations

import functools
import numbers
from collections.abc import Sequence

import numpy as np
import xarray as xr

from bayes_featsel._checks import SeedLike, check_choice, check_int, check_seed
from bayes_featsel.domains._grid import free_cells, step_cells, task_layout
from bayes_featsel.domains.factory.layout import (
    TERRAIN,
    WALL,
    Layout,
    random_layout,
)
from bayes_featsel.memory import check_allocation

__all__ = [
    "ACTIONS",
    "FEATURES",
    "FEATURES_5X5",
    "DIAGONALS",
    "FEATURE_SETS",
    "ITEMS",
    "NEIGHBOURHOODS",
    "OUTER_RING",
    "REWARDS",
    "STATUS",
    "FactoryDomain",
    "sample_task",
    "sample_tasks",
]

#: Action labels, in the column order of every (state, action) table.
ACTIONS: tuple[str, ...] = ("N", "S", "E", "W", "Procure", "Assemble")
_MOVES = ((-1, 0), (1, 0), (0, 1), (0, -1))  # N, S, E, W as (d_row, d_col)
_PROCURE_ACTION, _ASSEMBLE_ACTION = 4, 5

#: Rewards of the paper, Section V-A.
REWARDS: dict[str, float] = {
    "move": -1.0,
    "collision": -100.0,
    "success": 10.0,  # a Procure or Assemble that advances a required component
    "failure": -10.0,  # any other Procure or Assemble
    "completion": 100.0,  # added to the last successful Assemble
}

#: Status of a required component.
STATUS: tuple[str, ...] = ("needed", "procured", "assembled")

#: The ten features of φ4: PosYX is the terrain of the cell at row offset Y ∈ {U(p), M(iddle),
#: D(own)} and column offset X ∈ {L(eft), M(iddle), R(ight)} from the robot; PosMM is its own
#: cell.  Then the ternary Items flag.
FEATURES: tuple[str, ...] = (
    "PosUL", "PosUM", "PosUR",
    "PosML", "PosMM", "PosMR",
    "PosDL", "PosDM", "PosDR",
    "Items",
)  # fmt: skip

#: Letters of the row (d_row) and column (d_col) offsets in the PosYX names (module notes).
_ROW_NAMES = {-2: "UU", -1: "U", 0: "M", 1: "D", 2: "DD"}
_COL_NAMES = {-2: "LL", -1: "L", 0: "M", 1: "R", 2: "RR"}


def _offsets(side: int) -> list[tuple[int, int]]:
    """(d_row, d_col) of the side × side cells around the robot, row-major."""
    h = side // 2
    return [(dr, dc) for dr in range(-h, h + 1) for dc in range(-h, h + 1)]


def _cell_name(dr: int, dc: int) -> str:
    return f"Pos{_ROW_NAMES[dr]}{_COL_NAMES[dc]}"


#: The 26 features of ``phi5x5``: the terrain of the 5×5 cells around the robot, row-major
#: from ``PosUULL`` to ``PosDDRR`` (the PosYX scheme with doubled letters for offsets of ±2;
#: the 3×3 cells keep their names), then Items.  φ4's ten are a subset, in the same order.
FEATURES_5X5: tuple[str, ...] = (*(_cell_name(dr, dc) for dr, dc in _offsets(5)), "Items")
#: The 16 cells of the 5×5 neighbourhood outside the 3×3 one.
OUTER_RING: tuple[str, ...] = tuple(
    _cell_name(dr, dc) for dr, dc in _offsets(5) if max(abs(dr), abs(dc)) == 2
)
#: Side of the square neighbourhood → the features it observes.
NEIGHBOURHOODS: dict[int, tuple[str, ...]] = {3: FEATURES, 5: FEATURES_5X5}

#: The paper's feature sets (Section V-B), in the order of :data:`FEATURES`.
FEATURE_SETS: dict[str, list[str]] = {
    "phi1": ["PosMM", "Items"],
    "phi2": ["PosUM", "PosML", "PosMR", "PosDM"],
    "phi3": ["PosUM", "PosML", "PosMM", "PosMR", "PosDM", "Items"],
    "phi4": list(FEATURES),
}

#: The four diagonal neighbours of the robot (in φ4, not in φ2 or φ3; Fig. 3 finds them least
#: important).
DIAGONALS: tuple[str, ...] = ("PosUL", "PosUR", "PosDL", "PosDR")

#: Definitions of the ternary ``Items`` flag → its value labels.  The paper calls it "a ternary
#: flag indicating whether any items need to be procured or assembled", which admits several
#: readings; n_needed counts required components still ``needed``, n_held those ``procured``
#: but not yet assembled:
#:
#: ``"stage"`` (default): ``procure`` when n_held = 0 (only a procurement can make progress),
#:     ``assemble`` when n_needed = 0 (only assemblies remain), ``both`` otherwise.  All three
#:     values occur in non-terminal states whenever a task has ≥ 2 components.  Terminal
#:     states (nothing left) read ``assemble``; they are never counted.
#:
#: ``"next"``: ``assemble`` when something is held (an assembly can be done next), else
#:     ``procure``; ``done`` at terminal states only, so just two values occur where counts
#:     are taken.  The most literal reading ("either a procurement or an assembly is required
#:     next", Section V-B).
#:
#: ``"holding"``: how many components are held: ``none``, ``one``, ``several`` (≥ 2).
ITEMS: dict[str, tuple[str, ...]] = {
    "stage": ("procure", "assemble", "both"),
    "next": ("procure", "assemble", "done"),
    "holding": ("none", "one", "several"),
}


#: Bytes per state that building a :class:`FactoryDomain` takes at its peak: the tables
#: (``next_state`` and ``reward``, 6 × 8 bytes each; ``terminal``, 1; ``observation_codes``,
#: 10) and 15 bytes of temporaries while they are built (measured with ``tracemalloc``:
#: 122.1 bytes per state from 4 to 9 components).
TABLE_BYTES_PER_STATE = 2 * 6 * 8 + 1 + 10 + 15
#: What to do when the tables would not fit the memory budget.
FEWER_COMPONENTS = (
    "use fewer components (each one triples the states: n_cells x 3**n_components) or a "
    "smaller layout"
)
#: Most tasks one call of :func:`sample_tasks` draws.
MAX_TASKS = 2**31 - 1


def table_nbytes(n_cells: int, n_components: int, per_state: int = TABLE_BYTES_PER_STATE) -> int:
    """Peak bytes of the tables of a task of ``n_components`` on ``n_cells`` non-wall cells.

    Computed with Python ints (no overflow): ``n_cells · 3**n_components`` states at
    ``per_state`` bytes each, and the status table (``3**n_components`` codes, about
    ``9 · n_components + 8`` bytes each while built).
    """
    n_status = 3**n_components
    return n_cells * n_status * per_state + n_status * (9 * n_components + 8)


def check_tables_fit(
    n_cells: int, n_components: int, *, per_state: int = TABLE_BYTES_PER_STATE, what: str = ""
) -> None:
    """Refuse, before building them, tables that exceed the memory budget.

    Raises :class:`~bayes_featsel.MemoryBudgetError` with the size, the number of
    states and the remedy (fewer components).
    """
    n_states = n_cells * 3**n_components
    check_allocation(
        table_nbytes(n_cells, n_components, per_state),
        f"{what or 'FactoryDomain tables'} for {n_components} components on {n_cells} cells "
        f"({n_states:,} states = {n_cells} cells x 3**{n_components})",
        FEWER_COMPONENTS,
    )


def _items_codes(status: np.ndarray, items: str) -> np.ndarray:
    """Items code of every status combination (rows of ``status``)."""
    n_needed = (status == 0).sum(1)
    n_held = (status == 1).sum(1)
    if items == "stage":
        return np.where(n_needed == 0, 1, np.where(n_held == 0, 0, 2))
    if items == "next":
        done = (n_needed == 0) & (n_held == 0)
        return np.where(done, 2, np.where(n_held > 0, 1, 0))
    return np.minimum(n_held, 2)  # "holding"


class FactoryDomain:
    """One factory task: a layout and the components to build, as MDP tables.

    Parameters
    ----------
    layout : Layout
        The factory floor.
    components : sequence of int
        Distinct component types (indices into the layout's types) the task requires.
    items : {"stage", "next", "holding"}, default "stage"
        Definition of the ``Items`` observation feature; see :data:`ITEMS`.
    neighbourhood : {3, 5}, default 3
        Side of the square of cells observed around the robot: 3 gives φ4's ten
        :data:`FEATURES`, 5 the 26 :data:`FEATURES_5X5` (``phi5x5``; module notes).

    Raises
    ------
    bayes_featsel.MemoryBudgetError
        Before anything is built, when the tables (122 bytes for each of the
        ``n_cells · 3**n_components`` states) exceed the memory budget
        (:func:`bayes_featsel.set_memory_budget`): 11 components on a 15×15 floor need
        about 3 GB.

    Attributes
    ----------
    cells : np.ndarray
        int64 ``(n_cells, 2)``: the (row, col) of every non-wall cell, row-major.
    status : np.ndarray
        int8 ``(n_status, n_components)``: the status (index into :data:`STATUS`) of each
        required component, for each of the ``3**n_components`` status codes.  Code 0 is
        "nothing procured"; the last code is "all assembled".
    next_state, reward : np.ndarray
        int64 / float64 ``(n_states, n_actions)``: the deterministic transition and reward.
    terminal : np.ndarray
        bool ``(n_states,)``: task complete (absorbing, reward 0).
    collision : np.ndarray
        bool ``(n_states, n_actions)``: the move runs into a wall or off the grid (reward
        −100, the robot stays).  Built on first access (6 bytes a state, not counted in
        :data:`TABLE_BYTES_PER_STATE`: only Q-learning reads it, to count collisions).
    start_states : np.ndarray
        int64: every non-wall cell with nothing procured.
    observation_codes : np.ndarray
        int8 ``(n_states, len(features))``: the codes of :attr:`features` (plain array for
        kernels): :data:`FEATURES` (10), or :data:`FEATURES_5X5` (26) with
        ``neighbourhood=5``.
    features : tuple of str
        The observed features, :data:`NEIGHBOURHOODS` ``[neighbourhood]``.

    Notes
    -----
    State ``s = cell * n_status + code``: wall cells are not states.  Status code
    ``code = Σ_j status_j · 3**j`` over the task's components in the order of
    ``components``.
    """

    actions: tuple[str, ...] = ACTIONS
    n_actions: int = len(ACTIONS)
    features: tuple[str, ...] = FEATURES

    def __init__(
        self,
        layout: Layout,
        components: Sequence[int],
        *,
        items: str = "stage",
        neighbourhood: int = 3,
    ):
        if not isinstance(layout, Layout):
            raise TypeError(f"layout must be a Layout, got {type(layout).__name__}")
        if isinstance(components, str | bytes) or not isinstance(
            components, Sequence | np.ndarray
        ):
            raise TypeError(f"components must be a sequence of ints, got {components!r}")
        comps = np.asarray(components)
        if comps.ndim != 1 or comps.size == 0:
            raise ValueError(f"components must be a non-empty list of types, got {components!r}")
        if comps.dtype.kind not in "iu":
            raise TypeError(f"components must be ints, got {components!r}")
        if comps.min() < 0 or comps.max() >= layout.n_types:
            raise ValueError(
                f"components must be types 0..{layout.n_types - 1} of the layout, "
                f"got {comps.tolist()}"
            )
        if len(np.unique(comps)) != comps.size:
            raise ValueError(f"components must be distinct, got {comps.tolist()}")
        check_choice(items, "items", ITEMS)
        check_choice(neighbourhood, "neighbourhood", tuple(NEIGHBOURHOODS))
        features = NEIGHBOURHOODS[neighbourhood]
        check_tables_fit(
            int(np.count_nonzero(layout.grid != WALL)), int(comps.size),
            per_state=TABLE_BYTES_PER_STATE + len(features) - len(FEATURES),
        )  # fmt: skip
        self.layout = layout
        self.components: tuple[int, ...] = tuple(int(c) for c in comps)
        self.items = items
        self.neighbourhood = int(neighbourhood)
        self.features = features
        self._build()

    # ------------------------------------------------------------------ tables
    def _build(self) -> None:
        grid = self.layout.grid
        cells, cell_id = free_cells(grid, WALL)
        n_cells = len(cells)
        m = len(self.components)
        n_status = 3**m
        powers = 3 ** np.arange(m, dtype=np.int64)
        codes = np.arange(n_status, dtype=np.int64)
        status = ((codes[:, None] // powers) % 3).astype(np.int8)
        done_code = n_status - 1  # every component assembled
        n_states = n_cells * n_status
        n_actions = len(ACTIONS)

        nxt = np.empty((n_cells, n_status, n_actions), dtype=np.int64)
        rew = np.empty((n_cells, n_status, n_actions), dtype=np.float64)
        r, c = cells[:, 0], cells[:, 1]
        for a, move in enumerate(_MOVES):
            terrain, target = step_cells(grid, cells, cell_id, move, WALL)
            ok = terrain != WALL
            target = np.where(ok, target, np.arange(n_cells))
            nxt[:, :, a] = target[:, None] * n_status + codes[None, :]
            rew[:, :, a] = np.where(ok, REWARDS["move"], REWARDS["collision"])[:, None]

        # Which required component (position j in the task, or -1) each cell serves.
        slot = np.full(self.layout.n_types, -1, dtype=np.int64)
        slot[list(self.components)] = np.arange(m)
        here = np.arange(n_cells) * n_status
        for a, points, before in (
            (_PROCURE_ACTION, self.layout.procure, 0),
            (_ASSEMBLE_ACTION, self.layout.assemble, 1),
        ):
            j = np.full(n_cells, -1, dtype=np.int64)
            j[cell_id[points[:, 0], points[:, 1]]] = slot
            st = status[:, np.maximum(j, 0)].T  # (n_cells, n_status): status of component j
            ok = (j >= 0)[:, None] & (st == before)
            new_code = codes[None, :] + np.where(ok, powers[np.maximum(j, 0)][:, None], 0)
            nxt[:, :, a] = here[:, None] + new_code
            rew[:, :, a] = np.where(ok, REWARDS["success"], REWARDS["failure"])
            if before == 1:
                rew[:, :, a] += np.where(ok & (new_code == done_code), REWARDS["completion"], 0.0)

        terminal = np.zeros((n_cells, n_status), dtype=bool)
        terminal[:, done_code] = True
        nxt[:, done_code, :] = (here + done_code)[:, None]  # absorbing
        rew[:, done_code, :] = 0.0

        n_features = len(self.features)
        obs = np.empty((n_cells, n_status, n_features), dtype=np.int8)
        h = self.neighbourhood // 2
        padded = np.pad(grid, h, constant_values=WALL)  # off the grid reads as wall
        for k, (dr, dc) in enumerate(_offsets(self.neighbourhood)):
            obs[:, :, k] = padded[r + h + dr, c + h + dc][:, None]
        obs[:, :, -1] = _items_codes(status, self.items)[None, :]

        self.cells = cells
        self.status = status
        self.n_cells = n_cells
        self.n_status = n_status
        self.n_states = n_states
        self.next_state = nxt.reshape(n_states, n_actions)
        self.reward = rew.reshape(n_states, n_actions)
        self.terminal = terminal.reshape(n_states)
        self.start_states = here.copy()
        self.observation_codes = obs.reshape(n_states, n_features)
        self._cell_id = cell_id
        for arr in (self.cells, self.status, self.next_state, self.reward, self.terminal,
                    self.start_states, self.observation_codes, self._cell_id):  # fmt: skip
            arr.setflags(write=False)

    # ------------------------------------------------------------- accessors
    @property
    def n_components(self) -> int:
        """Number of components the task requires."""
        return len(self.components)

    @property
    def values(self) -> dict[str, list[str]]:
        """Feature → value labels of :attr:`observations`."""
        out = {f: list(TERRAIN) for f in self.features[:-1]}
        out["Items"] = list(ITEMS[self.items])
        return out

    @functools.cached_property
    def collision(self) -> np.ndarray:
        """Collisions: bool ``(n_states, n_actions)``, True where the move hits a wall (−100).

        Exactly the (state, action) pairs of reward ``REWARDS["collision"]``: ``N``/``S``/
        ``E``/``W`` into a wall or off the grid, at a non-terminal state (terminal states are
        absorbing with reward 0).  Read-only; built on first access and kept (6 bytes a
        state, checked against the memory budget).
        """
        check_allocation(
            self.reward.size,
            f"FactoryDomain collision table ({self.n_states:,} states x {self.n_actions})",
            FEWER_COMPONENTS,
        )
        table = self.reward == REWARDS["collision"]
        table.setflags(write=False)
        return table

    @functools.cached_property
    def observations(self) -> xr.DataArray:
        """φ(s) of every state: ``xr.DataArray`` (``state``, ``feature``) of int8 codes.

        ``feature`` has the coords :attr:`features` (:data:`FEATURES`, or
        :data:`FEATURES_5X5` with ``neighbourhood=5``); ``attrs["values"]`` maps each feature
        to its labels (terrain :data:`TERRAIN`, Items :data:`ITEMS` ``[items]``).  Select a
        feature set with ``observations.sel(feature=FEATURE_SETS["phi2"])``.
        """
        return xr.DataArray(
            self.observation_codes,
            dims=("state", "feature"),
            coords={"feature": list(self.features)},
            attrs={"values": self.values, "items": self.items},
        )

    def state_index(self, row: int, col: int, status: Sequence[int] | int = 0) -> int:
        """The state of the robot at (row, col) with the given component status.

        Parameters
        ----------
        row, col : int
            A non-wall cell.
        status : sequence of int or int, default 0
            Status of each required component (indices into :data:`STATUS`, in the order of
            ``components``), or the status code itself.

        Returns
        -------
        int
        """
        rows, cols = self.layout.shape
        if not (0 <= row < rows and 0 <= col < cols) or self._cell_id[row, col] < 0:
            raise ValueError(f"(row, col) = ({row}, {col}) is not a non-wall cell of the layout")
        if isinstance(status, numbers.Integral) and not isinstance(status, bool):
            code = check_int(status, "status code", 0, self.n_status - 1)
        else:
            st = np.asarray(status, dtype=np.int64)
            if st.shape != (self.n_components,) or st.min() < 0 or st.max() > 2:
                raise ValueError(
                    f"status must give {self.n_components} values in 0..2, got {list(status)}"
                )
            code = int((st * 3 ** np.arange(self.n_components)).sum())
        return int(self._cell_id[row, col]) * self.n_status + code

    def decode(self, state: int) -> tuple[int, int, tuple[int, ...]]:
        """(row, col, status per component) of a state index."""
        state = check_int(state, "state", 0, self.n_states - 1)
        cell, code = divmod(state, self.n_status)
        r, c = self.cells[cell]
        return int(r), int(c), tuple(int(v) for v in self.status[code])

    def render(self, state: int | None = None) -> str:
        """The layout as text (:func:`parse_layout` legend), the robot shown as ``@``."""
        lines = [list(line) for line in self.layout.to_text().splitlines()]
        if state is not None:
            r, c, st = self.decode(state)
            lines[r][c] = "@"
            names = ", ".join(f"{k}:{STATUS[v]}" for k, v in zip(self.components, st, strict=True))
            return "\n".join("".join(line) for line in lines) + f"\n[{names}]\n"
        return "\n".join("".join(line) for line in lines) + "\n"

    def __repr__(self) -> str:
        return (
            f"<FactoryDomain {self.layout.shape[0]}x{self.layout.shape[1]} "
            f"components={list(self.components)} items={self.items!r} "
            + ("" if self.neighbourhood == 3 else f"neighbourhood={self.neighbourhood} ")
            + f"n_states={self.n_states}>"
        )


def sample_task(
    seed: SeedLike = None,
    *,
    layout: Layout | None = None,
    n_components: int = 4,
    items: str = "stage",
    neighbourhood: int = 3,
    shape: tuple[int, int] | None = None,
    wall_density: float | None = None,
    n_types: int | None = None,
    segment_length: tuple[int, int] | None = None,
    preset: str | None = None,
) -> FactoryDomain:
    """Draw a task: a layout (new and random unless given) and distinct components.

    Parameters
    ----------
    seed : int, np.random.Generator or None
        Seed or generator; the same seed gives the same task.
    layout : Layout, optional
        Keep this floor; by default a new :func:`random_layout` is drawn (the paper's layout
        changes between tasks).
    n_components : int, default 4
        Number of distinct components to build (paper: 4).
    items : {"stage", "next", "holding"}, default "stage"
        Definition of the Items feature, see :data:`ITEMS`.
    neighbourhood : {3, 5}, default 3
        Cells observed around the robot: φ4's 3×3, or the 5×5 of ``phi5x5``
        (:class:`FactoryDomain`).
    shape, wall_density, n_types, segment_length : optional
        Options of :func:`random_layout` (defaults there: 15×15, 0.2, 8 types, the preset's
        wall form); an error when ``layout`` is given.
    preset : {"cells", "segments"}, optional
        The named wall form of :data:`~bayes_featsel.domains.factory.PRESETS` (default
        ``"cells"``, single-cell walls; ``"segments"``: straight segments of 2–6 cells);
        an error when ``layout`` or ``segment_length`` is given.

    Returns
    -------
    FactoryDomain
    """
    rng = check_seed(seed, "seed")
    options = {"shape": shape, "wall_density": wall_density, "n_types": n_types,
               "segment_length": segment_length, "preset": preset}  # fmt: skip
    layout = task_layout(rng, layout, Layout, random_layout, options)
    n_components = check_int(n_components, "n_components (the layout's types)", 1, layout.n_types)
    comps = np.sort(rng.choice(layout.n_types, size=int(n_components), replace=False))
    return FactoryDomain(layout, comps.tolist(), items=items, neighbourhood=neighbourhood)


def sample_tasks(n: int, seed: SeedLike = None, **kwargs) -> list[FactoryDomain]:
    """Draw ``n`` tasks with :func:`sample_task` from one generator (``kwargs`` passed on).

    ``n`` is at most 2**31 − 1.
    """
    n = check_int(n, "n", 0, MAX_TASKS)
    rng = check_seed(seed, "seed")
    return [sample_task(rng, **kwargs) for _ in range(int(n))]
