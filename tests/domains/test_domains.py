"""The factory domain: layouts, the parser, MDP tables against the reward rules, observations."""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import sys
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from bayes_featsel.domains import Domain, TaskSampler, factory
from bayes_featsel.domains.factory import (
    ACTIONS,
    FEATURE_SETS,
    FEATURES,
    ITEMS,
    LAYOUT_DIR,
    TERRAIN,
    FactoryDomain,
    Layout,
    LayoutError,
    layout_dirs,
    list_layouts,
    load_layout,
    parse_layout,
    random_layout,
    sample_task,
    sample_tasks,
)
from bayes_featsel.domains.factory import layout as layout_module

WALL = TERRAIN.index("wall")


# --------------------------------------------------------------------- a plain-Python model
def plain_step(grid_text: str, components, status, row, col, action):
    """The paper's rules (Section V-A), written directly: → (row, col, status, reward, done)."""
    grid = grid_text.splitlines()
    rows, cols = len(grid), len(grid[0])
    status = list(status)
    name = ACTIONS[action]
    if name in ("N", "S", "E", "W"):
        dr, dc = {"N": (-1, 0), "S": (1, 0), "E": (0, 1), "W": (0, -1)}[name]
        r, c = row + dr, col + dc
        if not (0 <= r < rows and 0 <= c < cols) or grid[r][c] == "#":
            return row, col, tuple(status), -100.0, False
        return r, c, tuple(status), -1.0, False
    ch = grid[row][col]
    if name == "Procure":
        if ch.islower() and (ord(ch) - ord("a")) in components:
            j = components.index(ord(ch) - ord("a"))
            if status[j] == 0:
                status[j] = 1
                return row, col, tuple(status), 10.0, False
        return row, col, tuple(status), -10.0, False
    if ch.isupper() and (ord(ch) - ord("A")) in components:
        j = components.index(ord(ch) - ord("A"))
        if status[j] == 1:
            status[j] = 2
            done = all(v == 2 for v in status)
            return row, col, tuple(status), 10.0 + (100.0 if done else 0.0), done
    return row, col, tuple(status), -10.0, False


def documented_states(grid_text: str, m: int):
    """The documented encoding: s = cell * 3**m + Σ status_j 3**j, cells row-major non-wall."""
    cells = [
        (r, c)
        for r, line in enumerate(grid_text.splitlines())
        for c, ch in enumerate(line)
        if ch != "#"
    ]
    out = {}
    for k, (r, c) in enumerate(cells):
        for code in range(3**m):
            st = tuple((code // 3**j) % 3 for j in range(m))
            out[(r, c, st)] = k * 3**m + code
    return out


def bfs_connected(walkable: np.ndarray) -> bool:
    cells = list(zip(*np.nonzero(walkable), strict=True))
    if not cells:
        return False
    seen = {cells[0]}
    queue = deque([cells[0]])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (r + dr, c + dc)
            inside = 0 <= n[0] < walkable.shape[0] and 0 <= n[1] < walkable.shape[1]
            if inside and walkable[n] and n not in seen:
                seen.add(n)
                queue.append(n)
    return len(seen) == len(cells)


# --------------------------------------------------------------------------- MDP tables
@pytest.mark.parametrize(
    ("text", "components"),
    [(None, [0, 1, 2]), (None, [2, 0]), ("a.A\n.Bb\n", [1, 0])],
    ids=["three", "unsorted-two", "borderless"],
)
def test_tables_match_plain_python_step_on_every_state_action(text, components, small_layout):
    text = small_layout if text is None else text
    domain = FactoryDomain(parse_layout(text), components)
    states = documented_states(text, len(components))
    assert domain.n_states == len(states)
    seen_rewards = set()
    for (r, c, st), s in states.items():
        done_here = all(v == 2 for v in st)
        assert domain.terminal[s] == done_here
        for a in range(len(ACTIONS)):
            if done_here:  # absorbing, reward 0
                assert domain.next_state[s, a] == s and domain.reward[s, a] == 0.0
                continue
            r2, c2, st2, rew, done = plain_step(text, components, st, r, c, a)
            assert domain.next_state[s, a] == states[(r2, c2, st2)], (r, c, st, ACTIONS[a])
            assert domain.reward[s, a] == rew, (r, c, st, ACTIONS[a])
            assert domain.terminal[domain.next_state[s, a]] == done
            seen_rewards.add(rew)
    assert seen_rewards == {-100.0, -1.0, 10.0, -10.0, 110.0}


@pytest.mark.parametrize(
    ("text", "components"),
    [(None, [0, 1, 2]), ("a.A\n.Bb\n", [1, 0])],
    ids=["walls", "borderless"],
)
def test_collision_table_marks_exactly_the_moves_into_walls_or_off_the_grid(
    text, components, small_layout
):
    text = small_layout if text is None else text
    domain = FactoryDomain(parse_layout(text), components)
    grid = text.splitlines()
    expected = np.zeros((domain.n_states, len(ACTIONS)), dtype=bool)
    for (r, c, st), s in documented_states(text, len(components)).items():
        if all(v == 2 for v in st):  # terminal: absorbing, reward 0, no collision
            continue
        for a, (dr, dc) in enumerate(((-1, 0), (1, 0), (0, 1), (0, -1))):  # N, S, E, W
            r2, c2 = r + dr, c + dc
            expected[s, a] = not (0 <= r2 < len(grid) and 0 <= c2 < len(grid[0])) or (
                grid[r2][c2] == "#"
            )
    table = domain.collision
    assert table.dtype == bool and table.shape == domain.reward.shape
    np.testing.assert_array_equal(table, expected)
    np.testing.assert_array_equal(table, domain.reward == -100.0)  # the collision reward
    assert table.any() and not table[:, 4:].any()  # Procure and Assemble never collide
    assert not table.flags.writeable
    assert domain.collision is table  # built once


def test_start_states_are_every_walkable_cell_with_nothing_procured(small_layout):
    domain = FactoryDomain(parse_layout(small_layout), [0, 1])
    states = documented_states(small_layout, 2)
    expected = sorted(s for (r, c, st), s in states.items() if st == (0, 0))
    assert domain.start_states.tolist() == expected
    assert len(expected) == (np.array([list(x) for x in small_layout.split()]) != "#").sum()
    assert domain.terminal.sum() == domain.n_cells


def test_state_index_and_decode_round_trip(small_layout):
    domain = FactoryDomain(parse_layout(small_layout), [2, 0, 1])
    for s in range(domain.n_states):
        r, c, st = domain.decode(s)
        assert domain.state_index(r, c, st) == s
    assert domain.state_index(1, 1, 0) == domain.start_states[0]
    with pytest.raises(ValueError, match="not a non-wall cell"):
        domain.state_index(0, 0)
    with pytest.raises(ValueError, match="status"):
        domain.state_index(1, 1, [0, 3, 0])
    with pytest.raises(ValueError, match="state"):
        domain.decode(domain.n_states)


def test_tables_are_read_only(small_layout):
    domain = FactoryDomain(parse_layout(small_layout), [0])
    with pytest.raises(ValueError, match="read-only"):
        domain.reward[0, 0] = 5.0


# ------------------------------------------------------------------------- observations
def plain_items(status, items):
    needed = sum(v == 0 for v in status)
    held = sum(v == 1 for v in status)
    if items == "stage":
        return "assemble" if needed == 0 else ("procure" if held == 0 else "both")
    if items == "next":
        return "done" if needed == held == 0 else ("assemble" if held else "procure")
    return ["none", "one", "several"][min(held, 2)]


@pytest.mark.parametrize("items", list(ITEMS))
def test_observations_are_the_3x3_terrain_and_items(items):
    text = "a.A\n.Bb\n"  # no border: off-grid cells must read as walls
    domain = FactoryDomain(parse_layout(text), [0, 1], items=items)
    obs = domain.observations
    assert obs.dims == ("state", "feature")
    assert obs["feature"].values.tolist() == list(FEATURES)
    assert obs.attrs["values"]["Items"] == list(ITEMS[items])
    assert all(obs.attrs["values"][f] == list(TERRAIN) for f in FEATURES[:-1])
    grid = text.splitlines()
    kind = {"#": "wall", ".": "free"}
    for (r, c, st), s in documented_states(text, 2).items():
        for k, (dr, dc) in enumerate(itertools.product((-1, 0, 1), (-1, 0, 1))):
            rr, cc = r + dr, c + dc
            if 0 <= rr < len(grid) and 0 <= cc < len(grid[0]):
                ch = grid[rr][cc]
                label = kind.get(ch, "procure" if ch.islower() else "assemble")
            else:
                label = "wall"
            assert TERRAIN[obs.values[s, k]] == label, (r, c, FEATURES[k])
        assert ITEMS[items][obs.values[s, -1]] == plain_items(st, items)


def test_default_items_takes_all_three_values_in_non_terminal_states():
    domain = sample_task(0)
    items = domain.observations.sel(feature="Items").values[~domain.terminal]
    assert set(items.tolist()) == {0, 1, 2}
    holding = FactoryDomain(domain.layout, domain.components, items="holding")
    assert set(holding.observation_codes[~holding.terminal, -1].tolist()) == {0, 1, 2}
    nxt = FactoryDomain(domain.layout, domain.components, items="next")
    assert set(nxt.observation_codes[~nxt.terminal, -1].tolist()) == {0, 1}
    assert set(nxt.observation_codes[nxt.terminal, -1].tolist()) == {2}


def test_feature_sets_are_the_papers():
    assert FEATURE_SETS["phi1"] == ["PosMM", "Items"]
    assert FEATURE_SETS["phi2"] == ["PosUM", "PosML", "PosMR", "PosDM"]
    assert set(FEATURE_SETS["phi3"]) == set(FEATURE_SETS["phi1"]) | set(FEATURE_SETS["phi2"])
    assert FEATURE_SETS["phi4"] == list(FEATURES) and len(FEATURES) == 10
    for names in FEATURE_SETS.values():  # the order of the ten-list inside each set
        assert names == sorted(names, key=FEATURES.index)


def test_observation_subset_keeps_labels():
    sub = sample_task(1).observations.sel(feature=FEATURE_SETS["phi2"])
    assert sub.shape[1] == 4 and "values" in sub.attrs


# ------------------------------------------------------------------------ random layouts
@pytest.mark.parametrize(
    "options",
    [
        {},
        {"shape": (20, 20), "wall_density": 0.3},
        {"shape": (9, 12), "n_types": 4, "segment_length": (1, 1)},
        {"wall_density": 0.0},
    ],
)
def test_random_layouts_are_connected_with_one_point_per_type(options):
    for seed in range(25):
        lay = random_layout(seed, **options)
        rows, cols = options.get("shape", (15, 15))
        n_types = options.get("n_types", 8)
        assert lay.shape == (rows, cols) and lay.n_types == n_types
        g = lay.grid
        assert (g[[0, -1], :] == WALL).all() and (g[:, [0, -1]] == WALL).all()
        interior_walls = (g[1:-1, 1:-1] == WALL).sum()
        assert interior_walls == round(options.get("wall_density", 0.2) * (rows - 2) * (cols - 2))
        assert (g == TERRAIN.index("procure")).sum() == n_types
        assert (g == TERRAIN.index("assemble")).sum() == n_types
        assert len({tuple(p) for p in np.vstack([lay.procure, lay.assemble])}) == 2 * n_types
        assert bfs_connected(g != WALL), seed
        assert lay.is_connected()


def test_random_layout_walls_come_in_segments():
    lay = random_layout(3, shape=(30, 30), wall_density=0.15, segment_length=(4, 4))
    inner = lay.grid[1:-1, 1:-1] == WALL
    # every interior wall cell has a wall neighbour (a run of >= 2 cells; isolated singles
    # would mean single-cell walls)
    padded = np.pad(inner, 1)
    neighbours = padded[:-2, 1:-1] | padded[2:, 1:-1] | padded[1:-1, :-2] | padded[1:-1, 2:]
    assert (neighbours[inner]).mean() > 0.9


def test_random_layout_takes_numpy_numbers(small_layout):
    plain = random_layout(4, shape=(12, 12), wall_density=0.25, n_types=3)
    numpy = random_layout(
        4, shape=(np.int64(12), np.int32(12)), wall_density=np.float32(0.25), n_types=np.int8(3)
    )
    assert numpy == plain
    task = sample_task(4, n_components=np.int64(2), wall_density=np.float64(0.1))
    assert len(task.components) == 2
    with pytest.raises(TypeError, match="wall_density"):
        random_layout(0, wall_density=True)
    with pytest.raises(TypeError, match="wall_density"):
        random_layout(0, wall_density="0.2")
    domain = FactoryDomain(parse_layout(small_layout), [0])
    assert domain.decode(np.int64(3)) == domain.decode(3)
    assert domain.state_index(1, 1, np.int64(2)) == domain.state_index(1, 1, 2)
    with pytest.raises(TypeError, match="state"):
        domain.decode(1.0)


def test_random_layout_is_seeded():
    assert random_layout(5) == random_layout(5)
    assert random_layout(5) != random_layout(6)
    assert random_layout(np.random.default_rng(5)) == random_layout(5)


def test_random_layout_rejects_bad_arguments():
    with pytest.raises(ValueError, match="wall_density"):
        random_layout(0, wall_density=1.0)
    with pytest.raises(ValueError, match="n_types"):
        random_layout(0, shape=(5, 5), n_types=6)
    with pytest.raises(ValueError, match="n_types"):
        random_layout(0, n_types=27)
    with pytest.raises(TypeError, match="shape"):
        random_layout(0, shape=15)
    with pytest.raises(ValueError, match="shape"):
        random_layout(0, shape=(2, 15))
    with pytest.raises(TypeError, match="seed"):
        random_layout("seed")
    with pytest.raises(ValueError, match="segment_length"):
        random_layout(0, segment_length=(3, 2))
    with pytest.raises(ValueError, match="connected"):  # 85 wall cells cannot fit in 3 segments
        random_layout(0, wall_density=0.5, max_tries=3)


# ----------------------------------------------------------------------------- parser
def test_parse_round_trips_and_reads_the_legend(small_layout):
    lay = parse_layout(small_layout, name="small")
    assert lay.to_text() == small_layout
    assert lay.n_types == 3 and lay.name == "small"
    assert lay.procure.tolist() == [[1, 1], [2, 3], [3, 5]]
    assert lay.assemble.tolist() == [[3, 1], [1, 5], [4, 3]]
    rand = random_layout(2)
    assert parse_layout(rand.to_text()) == rand


@pytest.mark.parametrize(
    ("text", "line", "column", "match"),
    [
        ("####\n#aA#\n#..\n####\n", 3, 4, "ends early"),
        ("####\n#aA#\n#...#\n####\n", 3, 5, "too long"),
        ("####\n#aA#\n#.?#\n####\n", 3, 3, r"unknown symbol '\?'"),
        ("#####\n#aA.#\n#.a.#\n#####\n", 3, 3, "second procurement point 'a'"),
        ("#####\n#aA.#\n#..b#\n#####\n", 3, 4, "'b' has no partner 'B'"),
        ("#####\n#aA.#\n#cC.#\n#####\n", 3, 2, "types must run from 'a'"),
        ("#####\n#aA.#\n#####\n#..##\n#####\n", 4, 2, "cannot be reached"),
        ("#####\n#...#\n#####\n", None, None, "no procurement"),
        ("\n\n", None, None, "empty"),
    ],
)
def test_parser_rejects_malformed_maps_with_line_and_column(text, line, column, match):
    with pytest.raises(LayoutError, match=match) as info:
        parse_layout(text)
    assert isinstance(info.value, ValueError)
    assert (info.value.line, info.value.column) == (line, column)
    if line is not None:
        assert f"line {line}, column {column}" in str(info.value)


def test_shipped_layouts_parse_and_are_documented(tmp_path):
    names = list_layouts()
    assert len(names) >= 3
    legend = (LAYOUT_DIR / "README.md").read_text()
    for name in names:
        lay = load_layout(name)
        assert lay.is_connected() and lay.n_types == 8 and lay.name == name
        assert name in legend
        assert load_layout(LAYOUT_DIR / f"{name}.txt") == lay
        FactoryDomain(lay, list(range(4)))
    bad = tmp_path / "bad.txt"
    bad.write_text("####\n#aA#\n#?.#\n####\n")
    with pytest.raises(LayoutError, match=r"bad\.txt: line 3, column 2"):
        load_layout(bad)
    with pytest.raises(FileNotFoundError, match="no-such-map"):
        load_layout("no-such-map")


def test_shipped_layouts_come_from_the_source_tree_first():
    source = Path(__file__).resolve().parents[2] / "data" / "layouts"
    assert LAYOUT_DIR == source == layout_dirs()[0]
    assert layout_dirs()[1] == Path(sys.prefix) / "share" / "bayes_featsel" / "layouts"


@pytest.fixture
def installed(tmp_path, monkeypatch):
    """A non-editable install: no source tree, the maps under <prefix>/share (data-files)."""
    # the package's source tree would be tmp_path/src: src/data/layouts beside src/pyproject.toml
    monkeypatch.setattr(layout_module, "_SOURCE_LAYOUT_DIR", tmp_path / "src" / "data" / "layouts")
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "prefix"))
    monkeypatch.setattr(layout_module.site, "getuserbase", lambda: str(tmp_path / "user"))
    share = tmp_path / "prefix" / "share" / "bayes_featsel" / "layouts"
    return tmp_path, share


def test_shipped_layouts_are_found_in_an_installed_package(installed, small_layout):
    tmp_path, share = installed
    with pytest.raises(FileNotFoundError, match="rooms") as info:
        load_layout("rooms")
    message = str(info.value)  # it says where it looked
    assert str(share) in message and str(tmp_path / "user") in message
    assert str(tmp_path / "src") not in message  # not a source tree: no pyproject.toml
    assert list_layouts() == []
    share.mkdir(parents=True)
    for path in LAYOUT_DIR.glob("*.txt"):  # what [tool.setuptools.data-files] installs
        shutil.copy(path, share)
    assert list_layouts() == sorted(p.stem for p in LAYOUT_DIR.glob("*.txt"))
    lay = load_layout("rooms")
    assert lay == load_layout(LAYOUT_DIR / "rooms.txt") and lay.name == "rooms"
    # the source tree, when there is one, comes first
    source = tmp_path / "src" / "data" / "layouts"
    source.mkdir(parents=True)
    (source / "rooms.txt").write_text(small_layout)
    assert load_layout("rooms") == load_layout(LAYOUT_DIR / "rooms.txt")  # no pyproject.toml
    (tmp_path / "src" / "pyproject.toml").write_text("")
    assert layout_dirs()[0] == source
    assert load_layout("rooms") == parse_layout(small_layout)
    # a --user install: <user base>/share/bayes_featsel/layouts
    user = tmp_path / "user" / "share" / "bayes_featsel" / "layouts"
    user.mkdir(parents=True)
    (user / "tiny.txt").write_text(small_layout)
    assert "tiny" in list_layouts() and load_layout("tiny") == parse_layout(small_layout)


def test_layout_validates_its_arrays():
    g = np.array([[0, 2], [3, 0]])
    Layout(g, [[0, 1]], [[1, 0]])
    with pytest.raises(ValueError, match="procure"):
        Layout(g, [[0, 0]], [[1, 0]])
    with pytest.raises(ValueError, match="same number"):
        Layout(np.array([[0, 2], [0, 0]]), [[0, 1]], np.zeros((0, 2)))


# ------------------------------------------------------------------------------ tasks
def test_sample_task_is_seeded_and_draws_distinct_components():
    a, b = sample_task(11), sample_task(np.random.default_rng(11))
    assert a.layout == b.layout and a.components == b.components
    np.testing.assert_array_equal(a.next_state, b.next_state)
    np.testing.assert_array_equal(a.reward, b.reward)
    assert sample_task(12).layout != a.layout
    assert len(set(a.components)) == 4 and a.n_states == a.n_cells * 81
    fixed = sample_task(3, layout=a.layout, n_components=8)
    assert fixed.layout is a.layout and fixed.components == tuple(range(8))
    tasks = sample_tasks(3, 4, shape=(10, 12), n_components=2)
    assert [t.layout.shape for t in tasks] == [(10, 12)] * 3
    assert len({t.layout for t in tasks}) == 3


def test_sample_task_and_domain_reject_bad_arguments(small_layout):
    lay = parse_layout(small_layout)
    with pytest.raises(ValueError, match="n_components"):
        sample_task(0, layout=lay, n_components=4)
    with pytest.raises(ValueError, match="layout is given"):
        sample_task(0, layout=lay, n_types=3)
    with pytest.raises(TypeError, match="seed"):
        sample_task(1.5)
    with pytest.raises(ValueError, match="distinct"):
        FactoryDomain(lay, [0, 0])
    with pytest.raises(ValueError, match="components"):
        FactoryDomain(lay, [3])
    with pytest.raises(ValueError, match="items"):
        FactoryDomain(lay, [0], items="ternary")
    with pytest.raises(TypeError, match="layout"):
        FactoryDomain(small_layout, [0])


def test_factory_domain_satisfies_the_domain_protocol(small_layout):
    domain = FactoryDomain(parse_layout(small_layout), [0, 2])
    assert isinstance(domain, Domain)
    assert isinstance(sample_task(0, shape=(8, 8), n_types=3, n_components=2), Domain)
    assert not isinstance(parse_layout(small_layout), Domain)
    assert not isinstance(object(), Domain)
    # what the protocol documents: shapes and dtypes of the tables
    n, k = domain.next_state.shape
    assert domain.reward.shape == (n, k) and domain.terminal.shape == (n,)
    assert domain.terminal.dtype == bool and len(domain.actions) == k
    assert domain.observations.dims == ("state", "feature")
    assert set(domain.observations.attrs["values"]) == set(FEATURES)
    assert not domain.terminal[domain.start_states].any()
    sampler: TaskSampler = sample_task
    task = sampler(np.random.default_rng(0), shape=(8, 8), n_types=3, n_components=2)
    assert isinstance(task, Domain)


def test_a_factory_task_pickles_to_an_equal_task():
    import pickle

    import bayes_featsel.domains.factory as dom

    task = dom.sample_task(0, shape=(7, 7), n_types=3, n_components=2)
    assert type(task).__module__ == "bayes_featsel.domains.factory.tasks"
    again = pickle.loads(pickle.dumps(task))
    assert again.layout == task.layout
    np.testing.assert_array_equal(again.next_state, task.next_state)


def test_phi5x5_codes_match_a_plain_loop_over_states_and_phi4_is_inside_it():
    from bayes_featsel.domains.factory import FEATURES_5X5, OUTER_RING

    rows = {-2: "UU", -1: "U", 0: "M", 1: "D", 2: "DD"}
    cols = {-2: "LL", -1: "L", 0: "M", 1: "R", 2: "RR"}
    assert set(FEATURES) <= set(FEATURES_5X5) and len(FEATURES_5X5) == 26
    assert [f for f in FEATURES_5X5 if f in FEATURES] == list(FEATURES)  # same order
    assert len(OUTER_RING) == 16 and not set(OUTER_RING) & set(FEATURES)
    for seed, shape in ((0, (7, 9)), (1, (5, 5))):  # (5, 5): most outer cells off the grid
        small = sample_task(seed, shape=shape, n_types=2, n_components=2)
        big = sample_task(seed, shape=shape, n_types=2, n_components=2, neighbourhood=5)
        assert big.layout == small.layout and big.components == small.components
        np.testing.assert_array_equal(big.next_state, small.next_state)
        obs = big.observations
        assert obs["feature"].values.tolist() == list(FEATURES_5X5)
        assert set(obs.attrs["values"]) == set(FEATURES_5X5)
        grid = big.layout.grid
        for s in range(big.n_states):
            r, c, _ = big.decode(s)
            for dr in range(-2, 3):
                for dc in range(-2, 3):
                    rr, cc = r + dr, c + dc
                    inside = 0 <= rr < grid.shape[0] and 0 <= cc < grid.shape[1]
                    want = grid[rr, cc] if inside else TERRAIN.index("wall")
                    assert obs.sel(feature=f"Pos{rows[dr]}{cols[dc]}").values[s] == want
        np.testing.assert_array_equal(
            obs.sel(feature=list(FEATURES)).values, small.observations.values
        )


def test_the_default_observations_are_the_ten_features_of_phi4():
    task = sample_task(3, shape=(8, 8), n_types=3, n_components=2)
    assert task.observations["feature"].values.tolist() == list(FEATURES)
    assert task.observation_codes.shape == (task.n_states, 10)
    assert task.observations.attrs == {"values": task.values, "items": "stage"}
    assert task.features == FEATURES and "neighbourhood" not in repr(task)
    with pytest.raises(ValueError, match="neighbourhood"):
        sample_task(3, neighbourhood=4)


# ----------------------------------------------------------------------------- presets
def _same_task(a, b) -> bool:
    return (np.array_equal(a.layout.grid, b.layout.grid)
            and list(a.components) == list(b.components))  # fmt: skip


@pytest.mark.parametrize("seed", [0, 7, 123])
def test_presets_are_the_wall_forms_they_name(seed):
    from bayes_featsel.domains.factory import DEFAULT_PRESET, PRESETS

    assert DEFAULT_PRESET == "cells" and set(PRESETS) == {"cells", "segments"}
    default = factory.sample_task(seed)
    assert _same_task(default, factory.sample_task(seed, preset="cells"))
    assert _same_task(default, factory.sample_task(seed, segment_length=(1, 1)))
    segments = factory.sample_task(seed, preset="segments")
    assert _same_task(segments, factory.sample_task(seed, segment_length=(2, 6)))
    assert not np.array_equal(default.layout.grid, segments.layout.grid)
    lay = random_layout(seed, preset="segments")
    assert np.array_equal(lay.grid, random_layout(seed, segment_length=(2, 6)).grid)
    assert np.array_equal(random_layout(seed).grid, random_layout(seed, preset="cells").grid)
    many = factory.sample_tasks(3, seed, preset="segments")
    again = factory.sample_tasks(3, seed, segment_length=(2, 6))
    assert all(_same_task(a, b) for a, b in zip(many, again, strict=True))


def test_the_env_and_the_experiments_share_the_library_default():
    from bayes_featsel.domains import get_spec
    from bayes_featsel.domains.factory import DEFAULT_PRESET, PRESETS, FactoryEnv

    assert get_spec("factory").default_preset == DEFAULT_PRESET
    for name, preset in get_spec("factory").presets.items():
        assert _same_task(factory.sample_task(5, **preset.task_options),
                          factory.sample_task(5, preset=name))  # fmt: skip
        assert dict(preset.task_options) == PRESETS[name]
    env = FactoryEnv(seed=4)
    for name in PRESETS:
        named = FactoryEnv(seed=4, preset=name)
        same = np.array_equal(env.domain.layout.grid, named.domain.layout.grid)
        assert same == (name == DEFAULT_PRESET)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: random_layout(0, preset="maze"),
         r"preset must be one of \['cells', 'segments'\]"),
        (lambda: random_layout(0, preset=["cells"]), "preset must be one of"),
        (lambda: random_layout(0, preset="cells", segment_length=(2, 3)),
         "preset='cells' fixes segment_length"),
        (lambda: sample_task(0, preset="maze"), "preset must be one of"),
        (lambda: sample_task(0, layout=load_layout("rooms"), preset="cells"),
         r"layout is given, so \['preset'\] cannot"),
    ],
)
def test_bad_presets_are_refused(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_run_online_takes_a_preset_by_name():
    import bayes_featsel as bfs

    with pytest.raises(ValueError, match="preset must be one of"):
        bfs.run_online(1, seed=0, task_options={"preset": "maze"}, episodes=1)


# ----------------------------------------------------------------------------- the registry
PACKAGE = Path(__file__).resolve().parents[2] / "bayes_featsel"

#: Modules outside a domain's folder that name a domain, each with its reason: only the CLI's
#: one default.  Everything else reads the domains through the registry.
NAMED_OUTSIDE = {
    ("cli.py", "factory"): "the CLI's one default (--domain factory)",
}


def _domain_folders() -> list[str]:
    return sorted(p.name for p in (PACKAGE / "domains").iterdir() if (p / "__init__.py").exists())


def _names_of_domains(path: Path, names: list[str]) -> set[str]:
    """The domains a module names in code: string literals (not docstrings) and imports."""
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            first = node.body[0] if node.body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docs.add(id(first.value))
    found = set()
    for node in ast.walk(tree):
        for name in names:
            dotted, slashed = f"domains.{name}", f"domains/{name}"
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if id(node) not in docs and (node.value == name or dotted in node.value
                                             or slashed in node.value):  # fmt: skip
                    found.add(name)
            elif isinstance(node, ast.ImportFrom):
                module = node.module or ""
                if dotted in module or (module.endswith("domains")
                                        and any(a.name == name for a in node.names)):  # fmt: skip
                    found.add(name)
            elif isinstance(node, ast.Import):
                if any(dotted in a.name for a in node.names):
                    found.add(name)
            elif isinstance(node, ast.Attribute) and node.attr == name:
                if isinstance(node.value, ast.Attribute) and node.value.attr == "domains":
                    found.add(name)
    return found


def test_no_module_outside_a_domain_folder_names_a_domain():
    names = _domain_folders()
    assert {"factory", "keydoor", "minigrid"} <= set(names)
    named = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if any(rel.startswith(f"domains/{name}/") for name in names):
            continue
        named |= {(rel, name) for name in _names_of_domains(path, names)}
    assert named == set(NAMED_OUTSIDE)


def test_the_scan_sees_a_named_domain(tmp_path):
    module = tmp_path / "m.py"
    module.write_text('"""keydoor in a docstring is prose."""\nx = "keydoor"\n', encoding="utf-8")
    assert _names_of_domains(module, ["keydoor", "factory"]) == {"keydoor"}
    module.write_text("from bayes_featsel.domains import factory\n", encoding="utf-8")
    assert _names_of_domains(module, ["keydoor", "factory"]) == {"factory"}


def test_the_registry_lists_each_domain_folder_with_a_spec():
    from bayes_featsel.domains import default_name, domain_names, get_domain, get_spec

    assert domain_names() == ("factory", "keydoor")  # minigrid registers no figures
    assert default_name() == "factory" and get_spec().name == "factory"
    assert get_spec("keydoor").full_sets == ("all",) and not get_spec("keydoor").presets
    assert get_domain().full_set == "phi4" and get_domain("factory", "phi5x5").sparse
    with pytest.raises(ValueError, match="domain must be one of"):
        get_spec("maze")
    with pytest.raises(ValueError, match="feature_set must be one of"):
        get_domain("keydoor", "phi4")


def test_the_default_spec_names_its_default_preset():
    from bayes_featsel.domains import get_spec

    spec = get_spec()
    assert spec.named_preset({"shape": (8, 8)}) == {"shape": (8, 8), "preset": "cells"}
    for given in ({"preset": "segments"}, {"segment_length": (2, 3)}, {"layout": None}):
        assert spec.named_preset(given) == given  # a preset, or what one fixes, is given
    assert get_spec("keydoor").named_preset({"n": 1}) == {"n": 1}  # no presets


def test_a_spec_declares_the_sensitivity_study_it_lists():
    from bayes_featsel.domains import DomainSpec, get_spec

    assert get_spec().sensitivity.expected == tuple(FEATURE_SETS["phi2"])
    with pytest.raises(ValueError, match="sensitivity"):
        DomainSpec(name="maze", help="", settings={}, studies=("sensitivity",))


def test_a_study_finds_its_benchmark_by_type():
    from bayes_featsel.domains import DomainSpec, ViewBenchmark, get_benchmark

    bench = get_benchmark(ViewBenchmark)
    assert get_benchmark(ViewBenchmark, bench.name) is bench
    assert bench.features[-1] == bench.carry_feature and bench.cell_position("x") is None
    with pytest.raises(LookupError, match="named 'maze'"):
        get_benchmark(ViewBenchmark, "maze")
    with pytest.raises(LookupError, match="none is registered"):
        get_benchmark(DomainSpec)  # specs are SPEC, not BENCHMARK


#: Runs in a copy of the package without domains/keydoor/.
WITHOUT_KEYDOOR = """
import contextlib, io, sys, tempfile
import gymnasium as gym
import bayes_featsel
from bayes_featsel.cli import main
from bayes_featsel.domains import domain_names
from bayes_featsel.experiments import fig3, reproduce
assert bayes_featsel.__file__.startswith(sys.argv[1]), bayes_featsel.__file__
print("domains", *domain_names())
print("envs", *sorted(k for k in gym.registry if k.startswith("bayes_featsel/")))
with contextlib.redirect_stdout(io.StringIO()) as help_text, contextlib.suppress(SystemExit):
    main(["reproduce", "--help"])
print("help lists keydoor:", "keydoor" in help_text.getvalue())
small = {"shape": (7, 7), "n_types": 3, "n_components": 2}
ds = fig3(training_policies=2, seed=0, task_options=small)
print("fig3", ds.sizes["feature_set"], ds.sizes["feature"])
with tempfile.TemporaryDirectory() as out:
    reproduce("fig3", training_policies=2, out=out, workers=1, progress=False)
    print("summary", "Domain: factory." in open(out + "/summary.md", encoding="utf-8").read())
"""


def test_the_package_runs_without_the_keydoor_folder(tmp_path):
    copy = tmp_path / "bayes_featsel"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.rmtree(copy / "domains" / "keydoor")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", WITHOUT_KEYDOOR, str(copy)], env=env,
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert "domains factory" in lines
    assert "envs bayes_featsel/Factory-v0" in lines
    assert "help lists keydoor: False" in lines
    assert "fig3 4 10" in lines and "summary True" in lines
