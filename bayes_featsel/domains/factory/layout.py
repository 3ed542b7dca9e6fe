"""Factory floor layouts (paper Section V-A, Figure 1): walls, procurement and assembly points.

A layout is a rectangular grid of terrain codes (``TERRAIN``): free floor, walls through which
the robot cannot move, and one procurement point and one assembly point per component type.
Layouts come from a seeded random generator (:func:`random_layout`: a wall border and interior
walls laid as single cells or straight segments, every non-wall cell reachable from every
other; :data:`PRESETS` names the two wall forms) or from plain-text maps
(:func:`parse_layout`, :func:`load_layout`; the legend is in ``data/layouts/README.md`` and
in :data:`LEGEND`).
"""

from __future__ import annotations

import site
import string
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from bayes_featsel._checks import SeedLike, check_int, check_real, check_seed
from bayes_featsel.memory import check_allocation

__all__ = [
    "DEFAULT_PRESET",
    "LAYOUT_DIR",
    "LEGEND",
    "PRESETS",
    "TERRAIN",
    "Layout",
    "LayoutError",
    "layout_dirs",
    "list_layouts",
    "load_layout",
    "parse_layout",
    "random_layout",
]

#: Terrain labels; a grid cell holds the index of its label.
TERRAIN: tuple[str, ...] = ("free", "wall", "procure", "assemble")
FREE, WALL, PROCURE, ASSEMBLE = range(4)

#: Symbols of the text maps.  Type k (0-based) uses the k-th lower-case letter for its
#: procurement point and the k-th upper-case letter for its assembly point.
LEGEND: dict[str, str] = {
    "#": "wall",
    ".": "free floor",
    "a-z": "procurement point of component type 0-25 ('a' is type 0)",
    "A-Z": "assembly point of the same type ('A' assembles what 'a' procures)",
}
_MAX_TYPES = 26

#: The factory's named configurations, by name: the options of :func:`random_layout` that
#: each fixes.  The paper's text gives no wall shape (its Fig. 1 caption speaks of grey
#: obstacle cells), so both are forms it allows:
#:
#: - ``"cells"``: single-cell walls (the default);
#: - ``"segments"``: straight wall segments of 2–6 cells.
#:
#: Both have a 15×15 grid, walls over 20 % of the interior and 8 component types.
#: ``random_layout``, ``sample_task``, ``sample_tasks``, ``run_online`` (through
#: ``task_options={"preset": ...}``), ``FactoryEnv`` and ``reproduce --preset`` take them by
#: name.  ``docs/results/calibration.md`` has the study that chose the default.
PRESETS: dict[str, dict[str, tuple[int, int]]] = {
    "cells": {"segment_length": (1, 1)},
    "segments": {"segment_length": (2, 6)},
}
#: The preset used when none is named (and the options it fixes are not given).
DEFAULT_PRESET = "cells"
#: Largest grid side and wall-segment length of :func:`random_layout` (a C int32).
_MAX_SIDE = 2**31 - 1
#: Peak bytes per grid cell while :func:`random_layout` draws: the wall mask and its
#: complement, the connected-component labels (int32), the int64 grid before its int8 copy,
#: the int64 indices of the free cells.
_LAYOUT_BYTES_PER_CELL = 1 + 1 + 4 + 8 + 1 + 8
_BOM = "\ufeff"

#: ``data/layouts/`` of the source tree (a checkout, an editable install): three folders up
#: from ``bayes_featsel/domains/factory/``.
_SOURCE_LAYOUT_DIR: Path = Path(__file__).resolve().parents[3] / "data" / "layouts"
#: Where an installed package's data files put the maps, below an installation prefix
#: (pyproject ``[tool.setuptools.data-files]``).
_SHARE = Path("share") / "bayes_featsel" / "layouts"


def layout_dirs() -> list[Path]:
    """The folders searched for shipped maps, in order (they need not exist).

    The source tree's ``data/layouts/`` first (only from a source tree: beside a
    ``pyproject.toml``, not a stray ``data/`` folder in site-packages), then
    ``<sys.prefix>/share/bayes_featsel/layouts`` (a regular install, where pip puts the
    data files), then the same below the user base (``pip install --user``).
    """
    dirs = []
    if (_SOURCE_LAYOUT_DIR.parents[1] / "pyproject.toml").is_file():
        dirs.append(_SOURCE_LAYOUT_DIR)
    dirs.append(Path(sys.prefix) / _SHARE)
    user_base = site.getuserbase()
    if user_base:
        dirs.append(Path(user_base) / _SHARE)
    out: list[Path] = []
    for d in dirs:
        if d not in out:
            out.append(d)
    return out


def _find_layout_dir() -> Path:
    dirs = layout_dirs()
    return next((d for d in dirs if d.is_dir()), dirs[0])


#: Where the shipped hand-made maps live: the first folder of :func:`layout_dirs` that
#: exists when the package is imported (``data/layouts/`` of the source tree in a checkout,
#: ``<sys.prefix>/share/bayes_featsel/layouts`` in an installed package).
LAYOUT_DIR: Path = _find_layout_dir()

_FOUR = ndimage.generate_binary_structure(2, 1)  # 4-connectivity: N, S, E, W moves


class LayoutError(ValueError):
    """A malformed text map; ``line`` and ``column`` (1-based) locate the fault."""

    def __init__(
        self,
        message: str,
        line: int | None = None,
        column: int | None = None,
        *,
        source: str | None = None,
    ):
        self.message = message
        self.line = line
        self.column = column
        self.source = source
        where = f"line {line}, column {column}: " if line is not None else ""
        prefix = f"{source}: " if source else ""
        super().__init__(prefix + where + message)


@dataclass(frozen=True, eq=False)
class Layout:
    """A factory floor.

    Parameters
    ----------
    grid : array_like of int
        Shape ``(rows, cols)``, terrain codes indexing :data:`TERRAIN`.  Row 0 is north.
    procure, assemble : array_like of int
        Shape ``(n_types, 2)``: the (row, col) of each type's procurement / assembly point.
        The grid must hold ``procure`` / ``assemble`` terrain at exactly these cells.
    name : str, optional
        Where the layout came from (a file name, ``"random"``).

    Notes
    -----
    Cells outside the grid count as walls (moving there is a collision; observations see a
    wall), so a map without a wall border is still well defined.  The arrays are read-only.
    """

    grid: np.ndarray
    procure: np.ndarray
    assemble: np.ndarray
    name: str | None = None

    def __post_init__(self) -> None:
        grid = np.array(self.grid, dtype=np.int8)
        if grid.ndim != 2 or grid.size == 0:
            raise ValueError(f"grid must be a non-empty 2-d array, got shape {grid.shape}")
        if grid.min() < 0 or grid.max() >= len(TERRAIN):
            raise ValueError(f"grid codes must index TERRAIN {TERRAIN}")
        points = {}
        for key, code in (("procure", PROCURE), ("assemble", ASSEMBLE)):
            arr = np.array(getattr(self, key), dtype=np.int64).reshape(-1, 2)
            inside = (arr >= 0).all(1) & (arr[:, 0] < grid.shape[0]) & (arr[:, 1] < grid.shape[1])
            if not inside.all():
                raise ValueError(f"{key} has points outside the {grid.shape} grid")
            if len({tuple(p) for p in arr}) != len(arr):
                raise ValueError(f"{key} places two types on one cell")
            if (grid[arr[:, 0], arr[:, 1]] != code).any() or (grid == code).sum() != len(arr):
                raise ValueError(f"grid's {TERRAIN[code]!r} cells must be exactly {key}'s points")
            arr.setflags(write=False)
            points[key] = arr
        if len(points["procure"]) != len(points["assemble"]):
            raise ValueError("procure and assemble must list the same number of types")
        grid.setflags(write=False)
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "procure", points["procure"])
        object.__setattr__(self, "assemble", points["assemble"])

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the grid."""
        return self.grid.shape  # type: ignore[return-value]

    @property
    def n_types(self) -> int:
        """Number of component types (each with one procurement and one assembly point)."""
        return len(self.procure)

    @property
    def walkable(self) -> np.ndarray:
        """Boolean ``(rows, cols)``: the cells the robot can occupy (not walls)."""
        return self.grid != WALL

    def is_connected(self) -> bool:
        """Whether every non-wall cell can reach every other by N/S/E/W moves."""
        _, n = ndimage.label(self.walkable, structure=_FOUR)
        return n == 1

    def to_text(self) -> str:
        """The map in the text format of :func:`parse_layout` (one line per row)."""
        chars = np.array(["."] * self.grid.size, dtype="<U1").reshape(self.shape)
        chars[self.grid == WALL] = "#"
        for k, (r, c) in enumerate(self.procure):
            chars[r, c] = string.ascii_lowercase[k]
        for k, (r, c) in enumerate(self.assemble):
            chars[r, c] = string.ascii_uppercase[k]
        return "\n".join("".join(row) for row in chars) + "\n"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Layout):
            return NotImplemented
        return (
            np.array_equal(self.grid, other.grid)
            and np.array_equal(self.procure, other.procure)
            and np.array_equal(self.assemble, other.assemble)
        )

    def __hash__(self) -> int:
        return hash((self.grid.tobytes(), self.shape, self.procure.tobytes()))

    def __repr__(self) -> str:
        name = f" {self.name!r}" if self.name else ""
        rows, cols = self.shape
        walls = int((self.grid == WALL).sum())
        return f"<Layout{name} {rows}x{cols}, {self.n_types} types, {walls} wall cells>"


def preset_options(preset: str | None) -> dict[str, tuple[int, int]]:
    """The options of :func:`random_layout` that the preset ``preset`` fixes.

    Parameters
    ----------
    preset : str or None
        A key of :data:`PRESETS`; None is :data:`DEFAULT_PRESET`.

    Returns
    -------
    dict
        A fresh copy (the caller may change it).

    Raises
    ------
    ValueError
        When ``preset`` is not a known name, naming the known ones.
    """
    name = DEFAULT_PRESET if preset is None else preset
    if not isinstance(name, str) or name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    return dict(PRESETS[name])


def random_layout(
    seed: SeedLike = None,
    *,
    shape: tuple[int, int] = (15, 15),
    wall_density: float = 0.2,
    n_types: int = 8,
    segment_length: tuple[int, int] | None = None,
    max_tries: int = 2000,
    preset: str | None = None,
) -> Layout:
    """Draw a random factory layout like the paper's Figure 1.

    The grid gets a wall border; interior walls are single cells or straight horizontal or
    vertical segments of random length, each kept only if all non-wall cells stay connected
    (4-neighbour moves), until ``wall_density`` of the interior is wall.  Then one
    procurement and one assembly point per component type go on distinct free cells.

    Parameters
    ----------
    seed : int, np.random.Generator or None
        Seed or generator; the same seed gives the same layout.
    shape : (int, int), default (15, 15)
        Grid size (rows, cols), border included; each at least 3 (and at most 2**31 − 1;
        the grid must also fit the memory budget, about 23 bytes a cell while drawn).
    wall_density : float, default 0.2
        Fraction of interior (non-border) cells that become wall, in ``[0, 1)``.
    n_types : int, default 8
        Number of component types (paper: one procurement and one assembly point each).
    segment_length : (int, int), optional
        Smallest and largest length of a wall segment, at most 2**31 − 1.  ``(1, 1)`` gives
        single-cell walls.  Default: the preset's, ``(1, 1)`` for ``"cells"``.
    max_tries : int, default 2000
        Segments tried before giving up.
    preset : {"cells", "segments"}, optional
        A named wall form of :data:`PRESETS` (default :data:`DEFAULT_PRESET`, ``"cells"``);
        an error together with ``segment_length``, which it fixes.

    Returns
    -------
    Layout

    Raises
    ------
    ValueError
        When the interior is too small for the points, or the walls cannot reach
        ``wall_density`` with the free cells connected.
    """
    rng = check_seed(seed, "seed")
    if segment_length is None:
        segment_length = preset_options(preset)["segment_length"]
    elif preset is not None:
        preset_options(preset)
        raise ValueError(
            f"preset={preset!r} fixes segment_length; give one of preset and segment_length"
        )
    if not isinstance(shape, Sequence) or len(shape) != 2:
        raise TypeError(f"shape must be a pair (rows, cols), got {shape!r}")
    rows, cols = (check_int(v, "shape", 3, _MAX_SIDE) for v in shape)
    n_types = check_int(n_types, "n_types (one letter per type)", 1, _MAX_TYPES)
    wall_density = check_real(wall_density, "wall_density", 0.0, 1.0, closed="left")
    if not isinstance(segment_length, Sequence) or len(segment_length) != 2:
        raise TypeError(f"segment_length must be a pair (min, max), got {segment_length!r}")
    seg_lo, seg_hi = (check_int(v, "segment_length", 1, _MAX_SIDE) for v in segment_length)
    if seg_lo > seg_hi:
        raise ValueError(f"segment_length must have min <= max, got {segment_length}")
    max_tries = check_int(max_tries, "max_tries", 1)
    check_allocation(
        rows * cols * _LAYOUT_BYTES_PER_CELL,
        f"a random {rows}x{cols} layout ({rows * cols:,} cells)",
        "draw a smaller layout",
    )

    interior = (rows - 2) * (cols - 2)
    target = int(round(wall_density * interior))
    if interior - target < 2 * n_types:
        raise ValueError(
            f"a {rows}x{cols} grid with wall_density={wall_density} leaves "
            f"{interior - target} free cells, fewer than the {2 * n_types} points of "
            f"n_types={n_types}"
        )
    walls = np.zeros((rows, cols), dtype=bool)
    walls[[0, -1], :] = True
    walls[:, [0, -1]] = True
    placed = 0
    tries = 0
    while placed < target and tries < max_tries:
        tries += 1
        length = int(rng.integers(seg_lo, seg_hi + 1))
        vertical = bool(rng.integers(2))
        r0 = int(rng.integers(1, rows - 1))
        c0 = int(rng.integers(1, cols - 1))
        if vertical:
            rr = np.arange(r0, min(r0 + length, rows - 1))
            cc = np.full(rr.size, c0)
        else:
            cc = np.arange(c0, min(c0 + length, cols - 1))
            rr = np.full(cc.size, r0)
        new = ~walls[rr, cc]
        rr, cc = rr[new], cc[new]
        rr, cc = rr[: target - placed], cc[: target - placed]
        if rr.size == 0:
            continue
        walls[rr, cc] = True
        _, n = ndimage.label(~walls, structure=_FOUR)
        if n == 1:
            placed += rr.size
        else:
            walls[rr, cc] = False
    if placed < target:
        raise ValueError(
            f"could not place {target} wall cells (wall_density={wall_density}) on a "
            f"{rows}x{cols} grid with all free cells connected in {max_tries} tries"
        )
    grid = np.where(walls, WALL, FREE).astype(np.int8)
    free = np.flatnonzero(~walls)
    cells = rng.choice(free, size=2 * n_types, replace=False)
    pts = np.stack(np.unravel_index(cells, (rows, cols)), axis=1)
    procure, assemble = pts[:n_types], pts[n_types:]
    grid[procure[:, 0], procure[:, 1]] = PROCURE
    grid[assemble[:, 0], assemble[:, 1]] = ASSEMBLE
    return Layout(grid, procure, assemble, name="random")


def parse_layout(text: str, *, name: str | None = None) -> Layout:
    r"""Parse a plain-text map (legend: :data:`LEGEND`, ``data/layouts/README.md``).

    One line per grid row, one character per cell, all rows the same length.  A row ends at
    ``\n`` or ``\r\n`` only: any other character (a lone ``\r``, ``\x0b``, ``\x0c``,
    ``\x85``, ``\u2028``, ...) is a cell, and so an unknown symbol.  A leading byte-order
    mark (``\ufeff``) is skipped, and blank lines at the end (empty, or spaces and tabs
    only) are ignored.  Types must run from ``a``/``A`` without gaps, each with exactly one
    procurement point (lower case) and one assembly point (upper case), and every non-wall
    cell must be reachable from every other.

    Parameters
    ----------
    text : str
        The map.
    name : str, optional
        Stored as ``Layout.name``.

    Returns
    -------
    Layout

    Raises
    ------
    LayoutError
        A ``ValueError`` whose message (and ``line``, ``column`` attributes, 1-based) locates
        the first fault: a ragged row, an unknown symbol, a type given twice or without its
        partner, a gap in the types, or a cell cut off from the others.
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    # Rows end at "\n" or "\r\n" only (str.splitlines also splits at \x0b, \x0c, \x1c-\x1e,
    # \x85, \u2028, \u2029 and a lone \r): those stay in the row, as unknown symbols.
    *lines, last = text.removeprefix(_BOM).split("\n")
    lines = [line.removesuffix("\r") for line in lines] + [last]  # "\r\n" ends a row too
    while lines and not lines[-1].strip(" \t"):
        lines.pop()
    if not lines:
        raise LayoutError("the map is empty")
    width = len(lines[0])
    if width == 0:
        raise LayoutError("empty row", 1, 1)
    grid = np.full((len(lines), width), FREE, dtype=np.int8)
    found: dict[str, tuple[int, int]] = {}
    for i, line in enumerate(lines):
        # The first fault in reading order: a bad cell before the row's end is reported first.
        for j, ch in enumerate(line[: width + 1]):
            if j == width:
                raise LayoutError(
                    f"row is too long: {len(line)} cells where the first row has {width}",
                    i + 1,
                    j + 1,
                )
            if ch == "#":
                grid[i, j] = WALL
            elif ch == ".":
                continue
            elif ch in string.ascii_letters:
                if ch in found:
                    r0, c0 = found[ch]
                    kind = "procurement" if ch.islower() else "assembly"
                    raise LayoutError(
                        f"second {kind} point {ch!r} (the first is at line {r0 + 1}, "
                        f"column {c0 + 1})",
                        i + 1,
                        j + 1,
                    )
                found[ch] = (i, j)
                grid[i, j] = PROCURE if ch.islower() else ASSEMBLE
            else:
                raise LayoutError(
                    f"unknown symbol {ch!r}; the legend is '#' wall, '.' free, a-z "
                    "procurement points, A-Z assembly points",
                    i + 1,
                    j + 1,
                )
        if len(line) < width:
            raise LayoutError(
                f"row ends early: {len(line)} cells where the first row has {width}",
                i + 1,
                len(line) + 1,
            )
    letters = sorted({ch.lower() for ch in found}, key=string.ascii_lowercase.index)
    for ch in letters:
        low, up = ch, ch.upper()
        if low not in found or up not in found:
            have, miss = (low, up) if low in found else (up, low)
            r, c = found[have]
            raise LayoutError(f"{have!r} has no partner {miss!r}", r + 1, c + 1)
    for k, ch in enumerate(letters):
        if ch != string.ascii_lowercase[k]:
            r, c = found[ch]
            raise LayoutError(
                f"type {ch!r} is used but {string.ascii_lowercase[k]!r} is not; types must "
                "run from 'a' without gaps",
                r + 1,
                c + 1,
            )
    if not found:
        raise LayoutError("the map has no procurement or assembly points")
    labels, n = ndimage.label(grid != WALL, structure=_FOUR)
    if n == 0:
        raise LayoutError("the map has no free cells")
    if n > 1:
        sizes = np.bincount(labels.ravel())[1:]
        main = int(np.argmax(sizes)) + 1
        r, c = np.argwhere((labels != main) & (labels > 0))[0]
        r1, c1 = np.argwhere(labels == main)[0]
        raise LayoutError(
            f"cell cannot be reached from the cell at line {r1 + 1}, column {c1 + 1}; all "
            "non-wall cells must be connected",
            int(r) + 1,
            int(c) + 1,
        )
    procure = np.array([found[ch] for ch in letters], dtype=np.int64).reshape(-1, 2)
    assemble = np.array([found[ch.upper()] for ch in letters], dtype=np.int64).reshape(-1, 2)
    return Layout(grid, procure, assemble, name=name)


def list_layouts() -> list[str]:
    """Names of the shipped hand-made maps, from every folder of :func:`layout_dirs`."""
    names = set()
    for d in layout_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.txt"))
    return sorted(names)


def load_layout(name: str | Path) -> Layout:
    """Load a shipped map by name (see :func:`list_layouts`) or any map file by path.

    Parameters
    ----------
    name : str or Path
        A name such as ``"rooms"`` (looked up as ``rooms.txt`` in the folders of
        :func:`layout_dirs`, in order: the source tree's ``data/layouts/``, then the
        installed ``share/bayes_featsel/layouts``), or a path.

    Returns
    -------
    Layout

    Raises
    ------
    FileNotFoundError
        When neither a file nor a shipped map of that name exists; the message lists the
        folders searched.
    LayoutError
        When the map is malformed, or the file is not UTF-8 text (a byte-order mark is
        allowed); the message starts with the file's path, and gives the line and column.
    """
    if not isinstance(name, str | Path):
        raise TypeError(f"name must be a str or Path, got {type(name).__name__}")
    path = Path(name)
    if not path.is_file():
        dirs = layout_dirs()
        shipped = next((d / f"{name}.txt" for d in dirs if (d / f"{name}.txt").is_file()), None)
        if shipped is None:
            looked = ", ".join(str(d) for d in dirs)
            raise FileNotFoundError(
                f"no layout file {str(name)!r} and no shipped map of that name (looked for "
                f"'{name}.txt' in: {looked}); shipped maps: {list_layouts()}"
            )
        path = shipped
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")  # parse_layout skips a byte-order mark
    except UnicodeDecodeError as err:
        line, column = _position(data, err.start)
        raise LayoutError(
            f"the file is not UTF-8 text: byte 0x{data[err.start]:02x} at offset {err.start} "
            f"({err.reason})",
            line,
            column,
            source=str(path),
        ) from err
    try:
        return parse_layout(text, name=path.stem)
    except LayoutError as err:
        raise LayoutError(err.message, err.line, err.column, source=str(path)) from None


def _position(data: bytes, offset: int) -> tuple[int, int]:
    r"""1-based (line, column) of byte ``offset``: lines end at ``\n``, columns are characters."""
    start = data.rfind(b"\n", 0, offset) + 1
    prefix = data[start:offset].decode("utf-8", errors="replace")
    if start == 0:
        prefix = prefix.removeprefix(_BOM)
    return data.count(b"\n", 0, offset) + 1, len(prefix) + 1
