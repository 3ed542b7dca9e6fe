"""Faults of the domain and RL layers: memory guard, interruptible kernels, overflow, huge
integers, bad env actions, layout line ends, encodings, and a fuzz of the parser.

The chunked kernels are checked against the bytes of a reference implementation, the same
kernels run whole (one chunk): ``EXPECTED`` holds SHA-256 digests of the outputs of
``_runs()`` of this module as that reference gave them on x86-64 Linux (``_print_digests()``
prints them for the code in use).
"""

from __future__ import annotations

import hashlib
import os
import queue
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
import tracemalloc
import warnings
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from bayes_featsel.domains.factory import (
    ENV_ID,
    FactoryDomain,
    FactoryEnv,
    LayoutError,
    load_layout,
    parse_layout,
    random_layout,
    sample_task,
    sample_tasks,
)
from bayes_featsel.memory import MemoryBudgetError, temporary_memory_budget
from bayes_featsel.rl import evaluate_greedy, greedy_rollout, q_learning, value_iteration

MAP = "#####\n#aA.#\n#.bB#\n#####\n"


def chain(**overrides) -> SimpleNamespace:
    """States 0 → 1 → 2 (terminal) with action 0; action 1 stays."""
    tables = {
        "next_state": np.array([[1, 0], [2, 1], [2, 2]]),
        "reward": np.array([[-1.0, -2.0], [10.0, -2.0], [0.0, 0.0]]),
        "terminal": np.array([False, False, True]),
        "start_states": np.array([0]),
        "actions": ("go", "stay"),
    }
    return SimpleNamespace(**{**tables, **overrides})


# ------------------------------------------------------------------------- memory guard
def test_domain_tables_are_refused_before_they_are_built(monkeypatch):
    layout = random_layout(0, n_types=12)
    n_cells = int((layout.grid != 1).sum())
    monkeypatch.setattr(FactoryDomain, "_build", lambda self: pytest.fail("tables built"))
    with temporary_memory_budget(2**20), pytest.raises(MemoryBudgetError) as info:
        FactoryDomain(layout, list(range(6)))
    message = str(info.value)
    states = n_cells * 3**6
    assert f"{states:,} states = {n_cells} cells x 3**6" in message
    assert "MiB, over the memory budget of 1.0 MiB" in message
    assert "use fewer components" in message
    assert isinstance(info.value, MemoryError) and isinstance(info.value, ValueError)
    with temporary_memory_budget(2**20), pytest.raises(MemoryBudgetError, match="3\\*\\*7"):
        sample_task(0, n_types=12, n_components=7)


def test_env_refuses_a_task_before_building_the_domain(monkeypatch):
    layout = random_layout(0, n_types=8)
    n_states = int((layout.grid != 1).sum()) * 3**5
    budget = n_states * 300  # the domain's tables fit (122 B a state), the env's lists do not
    FactoryDomain(layout, list(range(5)))
    with temporary_memory_budget(budget):
        FactoryDomain(layout, list(range(5)))
        monkeypatch.setattr(FactoryDomain, "_build", lambda self: pytest.fail("domain built"))
        with pytest.raises(MemoryBudgetError, match="FactoryEnv tables.*use fewer components"):
            FactoryEnv(layout=layout, n_components=5)
        with pytest.raises(MemoryBudgetError, match="FactoryEnv"):
            FactoryEnv(seed=0, n_components=5)
    monkeypatch.undo()
    env = FactoryEnv(seed=0, n_components=2)
    with temporary_memory_budget(2**16), pytest.raises(MemoryBudgetError, match="FactoryEnv"):
        env.reset(seed=0, options={"new_task": True})


def test_the_size_estimates_match_the_measured_peaks():
    """Within 2 % from 10⁵ states on (fixed costs of about 100 kB aside, 0.1 % at 10⁶)."""
    from bayes_featsel.domains.factory import table_nbytes
    from bayes_featsel.domains.factory.env import ENV_BYTES_PER_STATE

    n_components = 6
    layout = random_layout(1, n_types=8)
    n_cells = int((layout.grid != 1).sum())
    tracemalloc.start()
    try:
        FactoryDomain(layout, list(range(n_components)))
        domain_peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        env = FactoryEnv(layout=layout, n_components=n_components)
        env_peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    estimate = table_nbytes(n_cells, n_components)
    assert 0.98 * estimate <= domain_peak <= 1.02 * estimate
    env_estimate = estimate + n_cells * 3**n_components * ENV_BYTES_PER_STATE
    assert 0.98 * env_estimate <= env_peak <= 1.02 * env_estimate
    assert env.domain.n_states == n_cells * 3**n_components


def test_arrays_sized_by_user_numbers_are_guarded():
    with temporary_memory_budget(2**20):
        with pytest.raises(MemoryBudgetError, match="returns and steps of 100000 episodes"):
            q_learning(chain(), 100_000, seed=0)
        assert len(q_learning(chain(), 1000, seed=0).returns) == 1000
        with pytest.raises(MemoryBudgetError, match="random 1000x1000 layout.*smaller layout"):
            random_layout(0, shape=(1000, 1000))
    with temporary_memory_budget(2**34), pytest.raises(MemoryBudgetError, match="32.0 GiB"):
        q_learning(chain(), 2**31 - 1, seed=0)  # the most episodes: 32 GiB of per-episode rows


# ----------------------------------------------------------- chunked kernels, same bytes
def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype}{a.shape}".encode() + a.tobytes())
    return h.hexdigest()[:16]


def _runs(small_only: bool = False) -> dict[str, str]:
    """Digests of Q-learning, value iteration and greedy rollouts on a few seeds."""
    # the tasks the digests were recorded on: the "segments" wall form, named explicitly
    task = sample_task(3, shape=(10, 10), n_components=3, preset="segments")
    prior = np.random.default_rng(9).dirichlet(np.ones(6), size=task.n_states)
    out = {}

    def learned(name, result):
        out[name] = _digest(result.q_values, result.returns, result.steps, result.tried)

    for seed in (0, 1, 12345):
        learned(f"chain{seed}", q_learning(chain(), 50, seed=seed))
        learned(
            f"trunc{seed}",
            q_learning(task, 60, max_steps=7, epsilon_decay=1.0, learning_rate=0.3, gamma=0.9,
                       seed=seed),
        )  # fmt: skip
        if small_only:
            continue
        learned(f"plain{seed}", q_learning(task, 40, seed=seed))
        learned(f"qpap{seed}", q_learning(task, 40, theta=prior, seed=seed))
    if small_only:
        return out
    learned("big", q_learning(sample_task(11, preset="segments"), 30, seed=0))
    for gamma in (0.99, 0.5):
        Q = value_iteration(task, gamma)
        out[f"vi{gamma}"] = _digest(Q.values, np.array(Q.attrs["sweeps"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        Q = value_iteration(task, max_iter=3)
    out["vi_short"] = _digest(Q.values, np.array(Q.attrs["sweeps"]))
    for name, Q in (("vi", value_iteration(task, 0.9)), ("ql", q_learning(task, 20, seed=3).Q)):
        for max_steps in (None, 5):
            ev = evaluate_greedy(task, Q, max_steps=max_steps, gamma=0.95)
            out[f"greedy_{name}_{max_steps}"] = _digest(
                ev.returns, ev.discounted, ev.steps, ev.completed, ev.visited
            )
    return out


def _print_digests() -> None:  # pragma: no cover - how EXPECTED was recorded
    print("EXPECTED = {")
    for k, v in _runs().items():
        print(f'    "{k}": "{v}",')
    print("}")


#: Recorded from the reference implementation, the kernels run whole (module docstring).
EXPECTED = {
    "chain0": "01362261a21485da",
    "trunc0": "4781f3494ba51bb8",
    "plain0": "ce7e14d0157b2310",
    "qpap0": "b3feecf8adfd00a3",
    "chain1": "7eda1ae6ca1afd87",
    "trunc1": "cd0cd9548c99d73f",
    "plain1": "0d5c93f9ba5e7eed",
    "qpap1": "1abe38b3bf9a056e",
    "chain12345": "e290c7c270dede45",
    "trunc12345": "880106bf1f0642b3",
    "plain12345": "59018446508fc6b0",
    "qpap12345": "f97405a260f56c4d",
    "big": "ac383f10cb0de1d6",
    "vi0.99": "8316b0156435ab70",
    "vi0.5": "e35686f4000f2bf1",
    "vi_short": "827b7e3e85058e25",
    "greedy_vi_None": "ab3d18891c583ddc",
    "greedy_vi_5": "b1540a85c464d54b",
    "greedy_ql_None": "254579ae859ba0a1",
    "greedy_ql_5": "0702560e11aeebcc",
}


def _chunks(monkeypatch, steps: int, backups: int) -> None:
    monkeypatch.setattr("bayes_featsel.rl.qlearning.CHUNK_STEPS", steps)
    monkeypatch.setattr("bayes_featsel.rl.planning.CHUNK_STEPS", steps)
    monkeypatch.setattr("bayes_featsel.rl.planning.CHUNK_BACKUPS", backups)


@pytest.mark.parametrize(
    ("steps", "backups"), [(2**20, 2**23), (7, 6 * 100 + 5)], ids=["default", "small"]
)
def test_chunked_kernels_give_the_bytes_of_the_uncut_kernels(monkeypatch, steps, backups):
    _chunks(monkeypatch, steps, backups)
    assert _runs() == EXPECTED


def test_one_step_chunks_give_the_same_bytes(monkeypatch):
    _chunks(monkeypatch, 1, 1)
    got = _runs(small_only=True)
    assert got == {k: EXPECTED[k] for k in got}


# ---------------------------------------------------------------------------- Ctrl-C
CHILD = textwrap.dedent(
    """
    import signal, sys, time, warnings
    from types import SimpleNamespace
    import numpy as np
    from bayes_featsel.rl import q_learning, value_iteration

    signal.signal(signal.SIGINT, signal.default_int_handler)  # even if started ignoring it
    warnings.simplefilter("ignore")
    loop = SimpleNamespace(  # 0 <-> 1 forever: the terminal state 2 cannot be reached
        next_state=np.array([[1], [0], [2]]), reward=np.array([[-1.0], [-1.0], [0.0]]),
        terminal=np.array([False, False, True]), start_states=np.array([0]), actions=("go",))
    q_learning(loop, 1, max_steps=10, seed=0)  # load the compiled kernels first
    value_iteration(loop, max_iter=2)
    calls = {
        "q_learning": lambda: q_learning(loop, 1, max_steps=2**62, seed=0),
        "value_iteration": lambda: value_iteration(
            loop, 0.999999999, tol=1e-300, max_iter=2**31 - 1),
    }
    for name, call in calls.items():
        print("ready", name, flush=True)
        try:
            call()
        except KeyboardInterrupt:
            print("interrupted", name, flush=True)
        else:
            print("finished", name, flush=True)
    """
)


def test_ctrl_c_stops_a_long_kernel_call():
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    lines: queue.Queue[str] = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True)
    reader.start()
    try:
        for name in ("q_learning", "value_iteration"):
            assert lines.get(timeout=60).split() == ["ready", name]
            time.sleep(0.5)  # well inside the compiled loop
            t0 = time.perf_counter()
            proc.send_signal(signal.SIGINT)
            try:
                line = lines.get(timeout=10).split()
            except queue.Empty:
                pytest.fail(f"{name} ignored SIGINT for 10 s")
            waited = time.perf_counter() - t0
            assert line == ["interrupted", name]
            assert waited < 2.0, f"{name} took {waited:.2f} s to stop"
        assert proc.wait(timeout=30) == 0
    finally:
        proc.kill()
        proc.wait()
        reader.join(timeout=5)
        proc.stdout.close()


# ------------------------------------------------------------------------ non-finite Q
def test_rewards_too_large_for_float64_are_an_error_not_inf():
    huge = chain(reward=np.array([[1e308, 1e308], [1e308, 1e308], [0.0, 0.0]]))
    with pytest.raises(ValueError, match=r"q_learning: the learned Q holds non-finite") as info:
        q_learning(huge, 20, seed=0)
    assert "largest |r| = 1e+308" in str(info.value)
    assert "too large for float64 with gamma = 0.99" in str(info.value)
    with pytest.raises(ValueError, match=r"value_iteration: Q\* holds non-finite.*Rescale"):
        value_iteration(huge)
    big = chain(reward=np.array([[1e300, 0.0], [1e300, 0.0], [0.0, 0.0]]))  # finite: fine
    assert np.isfinite(value_iteration(big).values).all()
    assert np.isfinite(q_learning(big, 20, seed=0).q_values).all()
    extremes = np.array([[1.7e308, -1.7e308], [1.7e308, -1.7e308], [0.0, 0.0]])
    with pytest.raises(ValueError, match=r"q_init \(largest \|q_init\| = 1.7e\+308\)"):
        q_learning(chain(), 5, q_init=extremes, epsilon=1.0, seed=0)  # finite, but Q - target
    loop = chain(next_state=np.array([[1, 0], [0, 1], [2, 2]]),  # 0 <-> 1, forever
                 reward=np.array([[1e306, 0.0], [1e306, 0.0], [0.0, 0.0]]))  # fmt: skip
    with pytest.raises(ValueError, match=r"max \|r\| / \(1 - gamma\) = 1e\+309, and"):
        value_iteration(loop, 0.999)  # each reward is finite, their discounted sum is not


# ----------------------------------------------------------------------- huge integers
HUGE = [2**64, 2**63, -(2**63) - 1]


def _state_index(domain: FactoryDomain, code: int) -> int:
    row, col, _ = domain.decode(int(domain.start_states[0]))
    return domain.state_index(row, col, code)


@pytest.mark.parametrize("value", HUGE, ids=["2**64", "2**63", "-2**63-1"])
@pytest.mark.parametrize(
    ("name", "call"),
    [
        ("episodes", lambda v: q_learning(chain(), v, seed=0)),
        ("max_steps", lambda v: q_learning(chain(), 1, max_steps=v, seed=0)),
        ("max_iter", lambda v: value_iteration(chain(), max_iter=v)),
        ("max_steps", lambda v: evaluate_greedy(chain(), np.zeros((3, 2)), max_steps=v)),
        ("max_steps", lambda v: greedy_rollout(chain(), np.zeros((3, 2)), 0, max_steps=v)),
        ("start", lambda v: greedy_rollout(chain(), np.zeros((3, 2)), v)),
        ("n", lambda v: sample_tasks(v, 0)),
        ("shape", lambda v: random_layout(0, shape=(v, 5))),
        ("segment_length", lambda v: random_layout(0, segment_length=(2, v))),
        ("n_components", lambda v: sample_task(0, n_components=v)),
        ("n_components", lambda v: FactoryEnv(seed=0, n_components=v)),
        ("status code", lambda v: _state_index(sample_task(0), v)),
        ("state", lambda v: sample_task(0).decode(v)),
    ],
)
def test_huge_integers_get_the_librarys_range_error(name, call, value):
    with pytest.raises(ValueError, match=f"{name}[^,]* must be ") as info:
        call(value)
    assert not isinstance(info.value, OverflowError)


def test_the_bounds_themselves_are_accepted():
    assert q_learning(chain(), 2, max_steps=2**62, seed=2**64).steps.shape == (2,)
    assert value_iteration(chain(), max_iter=2**31 - 1).attrs["sweeps"] < 10
    assert evaluate_greedy(chain(), np.zeros((3, 2)), max_steps=2**62).steps.tolist() == [2]
    env = FactoryEnv(seed=2**64)
    env.reset(seed=2**64)
    with pytest.raises(ValueError, match=r"action must be in \[0, 6\)"):
        env.step(2**64)


# ------------------------------------------------------------------------ env actions
@pytest.mark.parametrize(
    "action",
    [2.7, 1.0, "1", True, False, np.True_, None, [1], np.array([1]), np.float64(2), 1 + 0j],
    ids=repr,
)
def test_env_step_refuses_what_is_not_an_int(action):
    env = FactoryEnv(seed=0)
    env.reset(seed=0)
    state = env.state
    with pytest.raises(TypeError, match=r"action must be an int in \[0, 6\)"):
        env.step(action)
    assert env.state == state


@pytest.mark.parametrize(
    "action", [3, np.int64(3), np.int8(3), np.uint64(3), np.array(3)], ids=repr
)
def test_env_step_takes_python_and_numpy_ints(action):
    env = FactoryEnv(seed=0)
    env.reset(seed=0)
    expected = env.domain.next_state[env.state, 3]
    env.step(action)
    assert env.state == expected


@pytest.mark.parametrize("action", [-1, 6, np.int64(6), 2**64])
def test_env_step_refuses_out_of_range_ints(action):
    env = FactoryEnv(seed=0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be in \[0, 6\)"):
        env.step(action)


@pytest.mark.parametrize("observation", ["state", "features"])
def test_env_still_passes_the_gymnasium_checker(observation):
    env = gym.make(ENV_ID, seed=0, observation=observation)
    check_env(env.unwrapped)
    env.close()


def test_env_layout_options_are_checked():
    with pytest.raises(TypeError, match="unknown layout option"):
        FactoryEnv(seed=0, wall_dens=0.1)
    with pytest.raises(ValueError, match="layout is given"):
        FactoryEnv(layout=parse_layout(MAP), shape=(5, 5))


# ------------------------------------------------------------------------- line ends
@pytest.mark.parametrize("end", ["\n", "\r\n"], ids=["LF", "CRLF"])
def test_rows_end_at_lf_or_crlf(end):
    text = MAP.replace("\n", end)
    assert parse_layout(text) == parse_layout(MAP)
    assert parse_layout(text.removesuffix(end)) == parse_layout(MAP)  # no final row end
    assert parse_layout("\ufeff" + text) == parse_layout(MAP)  # a byte-order mark


@pytest.mark.parametrize(
    "sep", ["\r", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029"], ids=repr
)
def test_other_line_separators_are_cells_named_by_line_and_column(sep):
    with pytest.raises(LayoutError) as info:  # between two rows: the first row grows
        parse_layout("#####" + sep + "#aA.#\n#####\n")
    assert (info.value.line, info.value.column) == (1, 6)
    with pytest.raises(LayoutError, match=re.escape(f"unknown symbol {sep!r}")) as info:
        parse_layout("#####\n#a" + sep + "A#\n#####\n")
    assert (info.value.line, info.value.column) == (2, 3)
    assert "line 2, column 3" in str(info.value)
    with pytest.raises(LayoutError, match="unknown symbol") as info:  # at the end of the map
        parse_layout(MAP + sep)
    assert info.value.line == 5


def test_a_lone_cr_at_the_end_of_a_row_is_a_cell():
    with pytest.raises(LayoutError, match="unknown symbol '\\\\r'") as info:
        parse_layout("#####\r\r\n#aA.#\n#####\n")  # "\r\r\n": the first "\r" is a cell
    assert (info.value.line, info.value.column) == (1, 6)
    with pytest.raises(LayoutError, match="too long") as info:
        parse_layout("#####\n#aA.#\r\r\n#####\n")
    assert (info.value.line, info.value.column) == (2, 6)
    with pytest.raises(LayoutError, match="unknown symbol '\\\\ufeff'"):
        parse_layout("\ufeff\ufeff" + MAP)  # one byte-order mark only


def test_a_bad_cell_is_reported_before_the_length_of_its_row():
    with pytest.raises(LayoutError, match="unknown symbol '\\?'") as info:
        parse_layout("#####\n#?\n#####\n")
    assert (info.value.line, info.value.column) == (2, 2)


# ------------------------------------------------------------------------ encodings
def test_files_with_a_bom_and_crlf_load(tmp_path):
    path = tmp_path / "bom.txt"
    path.write_bytes(b"\xef\xbb\xbf" + MAP.replace("\n", "\r\n").encode())
    assert load_layout(path) == parse_layout(MAP)


@pytest.mark.parametrize(
    ("data", "line", "column"),
    [
        (b"#####\n#a\xffA#\n#####\n", 2, 3),
        (b"\xef\xbb\xbf##\xe9##\n", 1, 3),  # latin-1 'é' after a BOM: the BOM is no column
        (b"#####\n#a\xe2\x82", 2, 3),  # a truncated 3-byte sequence
    ],
)
def test_a_file_that_is_not_utf8_is_a_layout_error_naming_it(tmp_path, data, line, column):
    path = tmp_path / "latin1.txt"
    path.write_bytes(data)
    with pytest.raises(LayoutError, match="not UTF-8 text") as info:
        load_layout(path)
    assert str(info.value).startswith(f"{path}: line {line}, column {column}: ")
    assert (info.value.line, info.value.column, info.value.source) == (line, column, str(path))
    assert isinstance(info.value.__cause__, UnicodeDecodeError)


# ------------------------------------------------------------------------ parser fuzz
JUNK = "\r\x0b\x0c\x1c\x85\u2028\u2029\ufeff? \té\x00@"
WHOLE_MAP = {"the map is empty", "the map has no procurement or assembly points"}


@st.composite
def layout_texts(draw) -> str:
    """A plausible map (border, walls, letter pairs) with damage, or random text."""
    rows, cols = draw(st.integers(1, 7)), draw(st.integers(1, 9))
    grid = [draw(st.lists(st.sampled_from("#...."), min_size=cols, max_size=cols))
            for _ in range(rows)]  # fmt: skip
    if draw(st.booleans()) and rows > 2 and cols > 2:
        grid = [["#"] * cols] + [["#", *r[1:-1], "#"] for r in grid[1:-1]] + [["#"] * cols]
    cells = draw(st.permutations(range(rows * cols)))[: 2 * draw(st.integers(0, 3))]
    for i, cell in enumerate(cells):
        letter = "abc"[i // 2]
        grid[cell // cols][cell % cols] = letter if i % 2 == 0 else letter.upper()
    for _ in range(draw(st.integers(0, 2))):  # damage: a cell replaced, inserted or deleted
        r = draw(st.integers(0, rows - 1))
        c = draw(st.integers(0, len(grid[r])))
        ch = draw(st.sampled_from(JUNK + "#.aAdD"))
        op = draw(st.sampled_from(["set", "insert", "delete"]))
        if op == "insert" or not grid[r]:
            grid[r].insert(c, ch)
        elif op == "set":
            grid[r][min(c, len(grid[r]) - 1)] = ch
        else:
            del grid[r][min(c, len(grid[r]) - 1)]
    ends = draw(st.lists(st.sampled_from(["\n", "\n", "\r\n", "\r", "\x85", "\u2028", "\x0c"]),
                         min_size=rows, max_size=rows))  # fmt: skip
    text = "".join("".join(row) + end for row, end in zip(grid, ends, strict=True))
    if draw(st.booleans()):
        text = draw(st.sampled_from(["", "\ufeff"])) + text + draw(st.sampled_from(["", "\n "]))
    return draw(st.one_of(st.just(text), st.text(st.sampled_from("#.aAbB\n" + JUNK))))


def _normalised(text: str) -> str:
    *lines, last = text.removeprefix("\ufeff").split("\n")
    lines = [line.removesuffix("\r") for line in lines] + [last]
    while lines and not lines[-1].strip(" \t"):
        lines.pop()
    return "".join(line + "\n" for line in lines)


@settings(max_examples=300, deadline=None)
@given(layout_texts())
def test_the_parser_round_trips_or_names_line_and_column(text):
    try:
        layout = parse_layout(text)
    except LayoutError as err:  # any other exception fails the test
        if err.line is None:
            assert err.message in WHOLE_MAP
            return
        rows = text.removeprefix("\ufeff").split("\n")
        assert 1 <= err.line <= len(rows)
        assert 1 <= err.column <= len(rows[err.line - 1]) + 1
        assert f"line {err.line}, column {err.column}: " in str(err)
        return
    assert parse_layout(layout.to_text()) == layout
    assert layout.to_text() == _normalised(text)  # nothing was read as something else
    domain = FactoryDomain(layout, list(range(min(layout.n_types, 2))))
    assert evaluate_greedy(domain, value_iteration(domain)).completed.all()
