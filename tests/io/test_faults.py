"""Faults of a long-lived agent's memory: checkpoints and selector files that fail cleanly.

A failed write (a file-size limit, at several points of the write) is an ``OSError`` naming
the file, in a process that survives, with the previous checkpoint intact and the unsaved
task in ``err.run``; two runs on one checkpoint cannot both write it; truncated, flipped
and edited files fail at load, naming the file, before any task is computed, and never
load silently wrong.  The write failures run in a subprocess, so that a segfault fails the
test rather than the test run.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr
from conftest import rewrite

from bayes_featsel import io
from bayes_featsel.datasets import synthetic_policy
from bayes_featsel.online import loop as online_loop
from bayes_featsel.online.loop import CheckpointError, run_online
from bayes_featsel.online.selector import OnlineFeatureSelector

SMALL = {
    "features": "phi3",
    "episodes": 4,
    "task_options": {"shape": (7, 7), "n_types": 3, "n_components": 2},
}
SEED = 13


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A checkpoint of 2 tasks (its bytes), and the uninterrupted run of 3."""
    path = tmp_path_factory.mktemp("base") / "run.nc"
    run_online(2, seed=SEED, checkpoint=path, **SMALL)
    straight = run_online(3, seed=SEED, **SMALL)
    return {"bytes": path.read_bytes(), "straight": straight}


@pytest.fixture
def checkpoint(base, tmp_path):
    path = tmp_path / "run.nc"
    path.write_bytes(base["bytes"])
    return path


@pytest.fixture
def tasks_computed(monkeypatch):
    """The tasks that run_online draws (so that a test can say none was computed)."""
    calls = []
    real = online_loop._draw_task

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(online_loop, "_draw_task", counted)
    return calls


def assert_same_run(run, straight):
    xr.testing.assert_identical(run.results, straight.results)
    xr.testing.assert_identical(run.history, straight.history)
    xr.testing.assert_identical(run.selector.counts_, straight.selector.counts_)
    assert run.rng.bit_generator.state == straight.rng.bit_generator.state


def assert_refused(path, tasks_computed, error=io.InvalidFileError, match=None):
    """Resuming from ``path`` fails at load, naming it; the file is left as it was."""
    before = path.read_bytes()
    with pytest.raises(error, match=match) as err:
        run_online(3, seed=SEED, checkpoint=path, **SMALL)
    assert str(path) in str(err.value)
    assert tasks_computed == []  # it failed before any task was computed
    assert path.read_bytes() == before  # nothing was lost
    return err.value


# ------------------------------------------------------------------ write failures
WRITE_FAILURES = """
import errno, json, os, resource, signal, sys
import xarray as xr
from bayes_featsel import io
from bayes_featsel.online.loop import CheckpointError, run_online

signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # past RLIMIT_FSIZE, write() fails: EFBIG
path, small, seed = sys.argv[1], {small!r}, {seed}
run_online(1, seed=seed, checkpoint=path, **small)
before = open(path, "rb").read()
straight = run_online(2, seed=seed, **small)  # compiles every kernel before the limits
soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
size = len(before)
report = []
for limit in (0, 511, 512, size // 3, size // 2, size - 1):
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        run_online(2, seed=seed, checkpoint=path, **small)
        caught = None
    except CheckpointError as err:
        caught = err
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert caught is not None, limit
    assert caught.errno == errno.EFBIG and caught.filename == path, caught
    assert path in str(caught)
    assert open(path, "rb").read() == before  # the previous checkpoint is intact...
    assert run_online(1, seed=seed, checkpoint=path, **small).n_tasks == 1  # ...and loads
    assert caught.run.n_tasks == 2  # the unsaved task is in the error
    xr.testing.assert_identical(caught.run.results, straight.results)
    xr.testing.assert_identical(caught.run.selector.counts_, straight.selector.counts_)
    left = [n for n in os.listdir(os.path.dirname(path)) if n.endswith(".tmp")]
    assert not left, left
    report.append({{"limit": limit, "error": str(caught)}})
# nothing learned is lost: the run in the error saves elsewhere, and resumes from there
other = path + ".elsewhere"
caught.run.save(other)
done = []
resumed = run_online(2, seed=seed, checkpoint=other, callback=done.append, **small)
assert done == []
xr.testing.assert_identical(resumed.results, straight.results)
print(json.dumps(report))
"""


def test_write_failure_at_several_points_leaves_the_previous_checkpoint(tmp_path):
    script = textwrap.dedent(WRITE_FAILURES.format(small=SMALL, seed=SEED))
    path = tmp_path / "run.nc"
    proc = subprocess.run(
        [sys.executable, "-c", script, str(path)], capture_output=True, timeout=300
    )
    err = proc.stderr.decode()[-3000:]
    assert proc.returncode == 0, f"exit {proc.returncode} (negative: killed by a signal)\n{err}"
    report = json.loads(proc.stdout.decode().strip().splitlines()[-1])
    assert len(report) == 6
    assert all("File too large" in r["error"] and str(path) in r["error"] for r in report)


def test_checkpoint_error_carries_the_run_and_pickles(tmp_path, monkeypatch):
    import errno
    import pickle

    def no_room(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "run.nc"))

    monkeypatch.setattr(online_loop.io, "save_groups", no_room)
    with pytest.raises(CheckpointError) as err:
        run_online(2, seed=SEED, checkpoint=tmp_path / "run.nc", **SMALL)
    assert isinstance(err.value, OSError) and err.value.errno == errno.ENOSPC
    assert err.value.run.n_tasks == 1 and "task 1" in str(err.value)
    back = pickle.loads(pickle.dumps(err.value))
    assert back.errno == errno.ENOSPC and back.run.n_tasks == 1


# ------------------------------------------------------------------ one writer at a time
HOLDER = """
import sys
from bayes_featsel.online.loop import run_online

def hold(run):
    if run.n_tasks == 1:
        print("holding", flush=True)
        sys.stdin.readline()

run_online(2, seed={seed}, checkpoint=sys.argv[1], callback=hold, **{small!r})
"""


def test_second_run_on_a_checkpoint_fails_at_once_naming_the_holder(
    tmp_path, base, tasks_computed
):
    path = tmp_path / "run.nc"
    script = textwrap.dedent(HOLDER.format(small=SMALL, seed=SEED))
    proc = subprocess.Popen(
        [sys.executable, "-c", script, str(path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        assert proc.stdout.readline().strip() == b"holding", proc.stderr.read().decode()
        assert io.locking.lock_path(path).read_text().strip() == str(proc.pid)
        start = time.monotonic()
        with pytest.raises(io.LockedError) as err:
            run_online(3, seed=SEED, checkpoint=path, **SMALL)
        assert time.monotonic() - start < 2  # at once, not after a task
        assert tasks_computed == []
        assert str(path) in str(err.value) and f"process {proc.pid}" in str(err.value)
        assert err.value.pid == proc.pid and isinstance(err.value, OSError)
        proc.stdin.write(b"\n")
        proc.stdin.flush()
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr.decode()[-2000:]
    # the holder finished (2 tasks): the next run resumes from it, nothing was lost
    resumed = run_online(3, seed=SEED, checkpoint=path, **SMALL)
    assert len(tasks_computed) == 1
    assert_same_run(resumed, base["straight"])
    assert io.locking.lock_path(path).read_text() == ""  # released, no stale pid


def test_saving_a_run_while_its_checkpoint_is_locked_fails(tmp_path):
    path = tmp_path / "run.nc"
    errors = []

    def save_again(run):
        try:
            run.save(path)
        except io.LockedError as err:
            errors.append(err)

    run_online(1, seed=SEED, checkpoint=path, callback=save_again, **SMALL)
    assert len(errors) == 1 and str(path) in str(errors[0])


def test_orphaned_temporary_files_are_removed_at_start(checkpoint):
    folder = checkpoint.parent
    orphans = [folder / ".run.nc.abcd_123.tmp", folder / ".run.nc.zz9y8x7w.tmp"]
    kept = [folder / ".run.nc.short.tmp", folder / ".other.nc.abcd1234.tmp", folder / "x.tmp"]
    for p in orphans + kept:
        p.write_bytes(b"\0" * 100)
    run_online(2, seed=SEED, checkpoint=checkpoint, **SMALL)  # nothing to do
    assert not any(p.exists() for p in orphans)
    assert all(p.exists() for p in kept)


def test_checkpoint_every(tmp_path, base):
    path = tmp_path / "run.nc"
    on_disk = []

    def saved(run):
        done = io.load_groups(path)["/"].attrs["n_tasks_done"] if path.exists() else None
        on_disk.append(None if done is None else int(done))

    run = run_online(3, seed=SEED, checkpoint=path, checkpoint_every=2, callback=saved, **SMALL)
    assert on_disk == [None, 2, 3]  # after every 2nd task and after the last
    assert_same_run(run, base["straight"])
    resumed = run_online(3, seed=SEED, checkpoint=path, checkpoint_every=5, **SMALL)
    assert_same_run(resumed, base["straight"])  # checkpoint_every is not a setting


# ------------------------------------------------------------------ truncated and flipped
@pytest.mark.parametrize("fraction", [0.0, 0.001, 0.0055, 0.5, 0.999])
def test_truncated_checkpoint_fails_at_load(checkpoint, tasks_computed, fraction):
    data = checkpoint.read_bytes()
    cut = {0.001: 7, 0.0055: io.header.HEADER_SIZE}.get(fraction, int(fraction * len(data)))
    checkpoint.write_bytes(data[:cut])
    err = assert_refused(checkpoint, tasks_computed)
    assert "truncated" in str(err) or "header" in str(err)
    with pytest.raises(io.InvalidFileError, match="cannot load"):
        OnlineFeatureSelector.load(checkpoint)


def test_byte_flips_fail_at_load(checkpoint, tasks_computed):
    data = checkpoint.read_bytes()
    rng = np.random.default_rng(0)
    offsets = [0, 5, 20, 40, 100, 200, 511, 512, 513, 520, *rng.integers(0, len(data), 14)]
    for offset in offsets:
        flipped = bytearray(data)
        flipped[offset] ^= 1 << int(rng.integers(8))
        checkpoint.write_bytes(bytes(flipped))
        assert_refused(checkpoint, tasks_computed)
        with pytest.raises(io.InvalidFileError, match="cannot load"):
            OnlineFeatureSelector.load(checkpoint)


# ------------------------------------------------------------------ edited files
def set_versions(version):
    """The format_version attribute of the root and the selector's group set to ``version``."""

    def edit(f):
        for group in (f, f["selector"]):
            if "format_version" in group.attrs:
                group.attrs["format_version"] = np.int64(version)

    return edit


def set_attr(where, name, value):
    def edit(f):
        f[where].attrs[name] = value

    return edit


def set_json(where, name, key, value):
    def edit(f):
        record = json.loads(f[where].attrs[name])
        target = record
        for k in key[:-1]:
            target = target[k]
        target[key[-1]] = value
        f[where].attrs[name] = json.dumps(record)

    return edit


def set_values(where, index, value):
    def edit(f):
        f[where][index] = value

    return edit


def both(*edits):
    def edit(f):
        for e in edits:
            e(f)

    return edit


def external_storage(f):
    secret = Path(f.filename).with_name("secret.bin")
    secret.write_bytes(b"private!")
    f.create_dataset("results/leak", shape=(8,), dtype="u1", external=[(str(secret), 0, 8)])


def virtual_dataset(f):
    layout = h5py.VirtualLayout(shape=(2,), dtype="i8")
    layout[:] = h5py.VirtualSource(".", "results/n_states", shape=(2,))
    f.create_virtual_dataset("results/virtual", layout)


def hard_link_twice(f):
    f["results/alias"] = f["results/n_states"]


def remove_history(f):
    del f["selector/history"]


COUNTS = "selector/counts/counts"
ORIGIN = (0,) * 7  # the first cell of the phi3 counts (6 features and the action)
EDITS = {
    "rule=0.5 in the selector": set_json("selector", "params", ["rule"], 0.5),
    "format_version=1.9": set_attr("/", "format_version", 1.9),
    "selector format_version=4": set_attr("selector", "format_version", np.int64(4)),
    "selector format_version=2": set_attr("selector", "format_version", np.int64(2)),
    "nested JSON rng_state": set_attr("/", "rng_state", "[" * 5000 + "]" * 5000),
    "nested JSON params": set_attr("selector", "params", '{"a": ' * 3000 + "1" + "}" * 3000),
    "NaN in JSON": set_json("/", "run_params", ["gamma"], float("nan")),
    "unknown bit generator": set_json("/", "rng_state", ["bit_generator"], "Bogus"),
    "rng state out of range": set_json("/", "rng_state", ["state", "state"], 2**200),
    "scale_factor": set_attr(COUNTS, "scale_factor", 1000.0),
    "add_offset": set_attr(COUNTS, "add_offset", 1.0),
    "_Unsigned": set_attr("selector/history/n_configurations", "_Unsigned", "true"),
    "_FillValue": set_attr(COUNTS, "_FillValue", 0.0),
    "missing_value": set_attr(COUNTS, "missing_value", 0.0),
    "time units": set_attr("selector/history/omega", "units", "days since 2000-01-01"),
    "dtype bool on counts": set_attr(COUNTS, "dtype", "bool"),
    "unknown attribute": set_attr("/", "note", "hello"),
    "external storage": external_storage,
    "external link": lambda f: f.__setitem__("results/ext", h5py.ExternalLink("x.h5", "/d")),
    "soft link": lambda f: f.__setitem__("results/alias", h5py.SoftLink("/results/n_states")),
    "hard link twice": hard_link_twice,
    "virtual dataset": virtual_dataset,
    "lzf filter": lambda f: f.create_dataset("results/z", data=np.zeros(9), compression="lzf"),
    "extra group": lambda f: f.create_group("extra"),
    "history removed": remove_history,
    "NaN counts": set_values(COUNTS, ORIGIN, np.nan),
    "negative counts": set_values(COUNTS, ORIGIN, -1.0),
    "n_policies": set_attr(COUNTS, "n_policies", np.int64(7)),
    "history tasks 1, 3": set_values("selector/history/task", slice(None), [1, 3]),
    "selected = 2": set_values("selector/history/selected", (0, 0), 2),
    "n_configurations": set_values("selector/history/n_configurations", 0, 5),
    "results tasks 0, 1": set_values("results/task", slice(None), [0, 1]),
    "infinite return": set_values("results/returns", (0, 0, 0), np.inf),
    "returns vs episode_returns": set_values("results/returns", (1, 0, 1), 12.5),
    "learner renamed": set_values("results/learner", 0, "zzz"),
    "n_tasks_done=3": set_attr("/", "n_tasks_done", np.int64(3)),
    "selector n_tasks=1": set_attr("selector", "n_tasks", np.int64(1)),
}
#: Edits that make a consistent file of other settings: refused as "other settings".
MISMATCH = {
    "rule=0.5 in the selector and the settings": both(
        set_json("selector", "params", ["rule"], 0.5),
        set_json("/", "run_params", ["selector", "rule"], 0.5),
    ),
    "episodes=3 in the settings": set_json("/", "run_params", ["episodes"], 3),
}


@pytest.mark.parametrize("name", list(EDITS))
def test_edited_checkpoint_fails_at_load(checkpoint, tasks_computed, name):
    rewrite(checkpoint, EDITS[name], "signed")
    assert_refused(checkpoint, tasks_computed)


@pytest.mark.parametrize("name", ["rule=0.5 in the selector", "scale_factor", "NaN counts"])
def test_edit_without_a_new_header_fails_the_checksum(checkpoint, tasks_computed, name):
    rewrite(checkpoint, EDITS[name], "raw")
    assert_refused(checkpoint, tasks_computed, match="checksum mismatch|truncated|extended")


@pytest.mark.parametrize("name", list(MISMATCH))
def test_edited_settings_are_other_settings(checkpoint, tasks_computed, name):
    rewrite(checkpoint, MISMATCH[name], "signed")
    assert_refused(checkpoint, tasks_computed, error=ValueError, match="other settings")


def test_rule_edit_message_names_the_parameter(checkpoint, tasks_computed):
    rewrite(checkpoint, EDITS["rule=0.5 in the selector"], "signed")
    err = assert_refused(checkpoint, tasks_computed)
    assert "rule" in str(err) and "differ from the run's settings" in str(err)


def test_header_and_attributes_must_agree(checkpoint, tasks_computed, base):
    rewrite(checkpoint, set_attr("/", "format_version", np.int64(1)), "signed")
    assert_refused(
        checkpoint, tasks_computed, match="format_version 1; this version of bayes_featsel "
        "reads format_version 3 only"
    )  # fmt: skip
    checkpoint.write_bytes(base["bytes"][io.header.HEADER_SIZE :])  # the payload, no header
    assert_refused(checkpoint, tasks_computed, match="has no bayes_featsel header")


@pytest.mark.parametrize("version", [1, 2, 4])
def test_other_format_versions_are_refused_naming_both(checkpoint, tasks_computed, version):
    """Only the current format version is read: a checkpoint of another version, header and
    attributes agreeing, is refused before any task, naming its version and the one read."""
    rewrite(checkpoint, set_versions(version), "signed", version=version)
    match = f"format_version {version}; this version of bayes_featsel reads format_version 3"
    assert_refused(checkpoint, tasks_computed, match=match)
    with pytest.raises(io.InvalidFileError, match=match):
        OnlineFeatureSelector.load(checkpoint)


def test_a_file_without_the_header_is_refused_naming_the_version_read(checkpoint, tasks_computed):
    rewrite(checkpoint, set_versions(1), "bare")
    assert checkpoint.read_bytes()[:8] == io.header.HDF5_SIGNATURE
    match = "no bayes_featsel header.*reads format_version 3 only"
    assert_refused(checkpoint, tasks_computed, match=match)
    with pytest.raises(io.InvalidFileError, match=match):
        OnlineFeatureSelector.load(checkpoint)


# ------------------------------------------------------------------ selector files
@pytest.fixture
def selector_file(tmp_path, card):
    sel = OnlineFeatureSelector(method="posterior", draws=10, seed=3)
    for t in range(2):
        sel.partial_fit(*synthetic_policy(300, card, ["x", "z"], ties=0.2, seed=t))
    return sel, sel.save(tmp_path / "sel.nc")


def test_selector_file_edits_and_corruption_fail_naming_it(selector_file):
    sel, path = selector_file
    data = path.read_bytes()
    for variant in ("raw", "signed", "bare"):
        path.write_bytes(data)
        rewrite(path, set_values("selector/counts/counts", (0, 0, 0, 0, 0), np.nan), variant)
        with pytest.raises(io.InvalidFileError, match="cannot load") as err:
            OnlineFeatureSelector.load(path)
        assert str(path) in str(err.value)
    path.write_bytes(data)
    rewrite(path, lambda f: f["/"].attrs.__setitem__("format", "x"), "signed")
    with pytest.raises(io.InvalidFileError, match="root group"):
        OnlineFeatureSelector.load(path)
    path.write_bytes(data[:1000])
    with pytest.raises(io.InvalidFileError, match="truncated"):
        OnlineFeatureSelector.load(path)


def test_selector_keeps_valid_per_task_counts(selector_file, tmp_path):
    sel, path = selector_file
    assert sel.task_counts_.sizes["task"] == 2  # kept for every rule, one task per call
    back = OnlineFeatureSelector.load(path)
    assert back.task_counts_ == sel.task_counts_
    assert back.task_counts_.attrs == sel.task_counts_.attrs == {"n_policies": 2}
    xr.testing.assert_identical(back.counts_, sel.counts_)
    group = "selector/task_counts"
    first = sel.task_counts_.rows[0]  # the first entry's row
    edits = {
        "tasks beyond n_tasks": (set_values(f"{group}/task", slice(None), [1, 5]), "1..2"),
        "tasks 2, 1": (set_values(f"{group}/task", slice(None), [2, 1]), "1..2"),
        "NaN": (set_values(f"{group}/rows", (0, 0), np.nan), "NaN or infinite"),
        "negative": (set_values(f"{group}/rows", (0, 0), -1.0), "negative"),
        "not the counts' sum": (
            set_values(f"{group}/rows", (0, 0), first[0] + 1), "do not sum to the counts"
        ),
        "code out of range": (set_values(f"{group}/codes", (0, 0), 99), "codes of feature"),
        "task index out of range": (set_values(f"{group}/task_index", 0, 7), "task_labels"),
        "a task without counts": (
            set_values(f"{group}/task_index", slice(None), 0), "every task must hold|repeat"
        ),
        "labels renamed": (set_values(f"{group}/values_0", 0, 99), "labels of 'x'"),
        "actions renamed": (set_values(f"{group}/action", 0, "zz"), "actions"),
        "features renamed": (set_values(f"{group}/feature", 0, "q"), "features"),
        "unknown attribute": (set_attr(group, "note", "hello"), "not allowed"),
        "n_policies": (set_attr(group, "n_policies", np.int64(3)), "n_policies"),
        "float codes": (
            lambda f: (f[group].__delitem__("task_index"),
                       f[group].create_dataset("task_index", data=np.zeros(3))),
            "task_index",
        ),  # fmt: skip
        "extra variable": (
            lambda f: f[group].create_dataset("extra", data=np.zeros(2)), "not allowed"
        ),
        "group removed": (lambda f: f.__delitem__(group), "missing"),
    }
    data = path.read_bytes()
    for name, (edit, match) in edits.items():
        path.write_bytes(data)
        rewrite(path, edit, "signed")
        with pytest.raises(io.InvalidFileError, match="task_counts") as err:
            OnlineFeatureSelector.load(path)
        assert str(path) in str(err.value)
        assert any(m in str(err.value) for m in match.split("|")), (name, str(err.value))
    path.write_bytes(data)
    rewrite(path, lambda f: f.create_group("selector/extra"), "signed")  # no other group
    with pytest.raises(io.InvalidFileError, match="not allowed"):
        OnlineFeatureSelector.load(path)


# ------------------------------------------------------------------ the reading layer
def test_load_errors_name_the_file(tmp_path):
    missing = tmp_path / "missing.nc"
    with pytest.raises(FileNotFoundError) as err:
        OnlineFeatureSelector.load(missing)
    assert err.value.filename == str(missing)
    bad = {"empty": b"", "text": b"hello world\n" * 50, "magic": io.header.MAGIC[:9]}
    for name, data in bad.items():
        path = tmp_path / f"{name}.nc"
        path.write_bytes(data)
        with pytest.raises(io.InvalidFileError) as err:
            OnlineFeatureSelector.load(path)
        assert err.value.path == str(path) and str(path) in str(err.value)
    # an HDF5 file that is not a selector: h5py and xarray errors name the file too
    other = tmp_path / "other.nc"
    io.save_dataset(xr.Dataset({"v": ("x", [1.0])}), other)
    with pytest.raises(io.InvalidFileError, match="cannot load") as err:
        OnlineFeatureSelector.load(other)
    assert str(other) in str(err.value)


def test_json_is_parsed_with_bounds():
    assert io.json.parse_json('{"a": [1, 2.5, "x"]}', "attr") == {"a": [1, 2.5, "x"]}
    assert io.json.parse_json('"[[[[" ', "attr") == "[[[["  # brackets inside strings do not nest
    for text, match in [
        ("[" * 40 + "]" * 40, "nests 40 levels"),
        ("x" * (io.json.MAX_JSON_CHARS + 1), "characters long"),
        ('{"a": NaN}', "not valid JSON"),
        ('{"a": 1, "a": 2}', "appears twice"),
        ("{", "not valid JSON"),
    ]:
        with pytest.raises(ValueError, match=match):
            io.json.parse_json(text, "attr")
    with pytest.raises(TypeError, match="JSON string"):
        io.json.parse_json(b"{}", "attr")


@pytest.mark.parametrize(
    "bit_generator", [np.random.PCG64, np.random.PCG64DXSM, np.random.Philox, np.random.SFC64,
                      np.random.MT19937],
)  # fmt: skip
def test_generator_state_is_parsed_exactly(bit_generator):
    rng = np.random.Generator(bit_generator(3))
    rng.random(5)
    rng.integers(0, 9, dtype=np.uint32)
    state = io.generator_state(rng)
    back = io.generator_from_state(state)
    np.testing.assert_array_equal(back.random(4), rng.random(4))
    parsed = json.loads(state)
    for bad in (
        {**parsed, "extra": 1},
        {**parsed, "bit_generator": "RandomState"},
        {k: v for k, v in parsed.items() if k != "state"},
        {**parsed, "state": {k: -1 for k in parsed["state"]}},
    ):
        with pytest.raises(ValueError, match="state"):
            io.generator_from_state(json.dumps(bad))


def test_header_is_checked_byte_for_byte(tmp_path):
    payload = io.netcdf.encode_groups({"/": xr.Dataset({"v": ("x", [1.0, 2.0])})})
    header = io.header.Header.for_payload("bayes_featsel.test", 2, payload)
    block = header.to_bytes()
    assert len(block) == io.header.HEADER_SIZE and block.startswith(io.header.MAGIC)
    path = tmp_path / "h.nc"
    assert io.header.split_header(block + payload, path) == (header, payload)
    formats = {"bayes_featsel.test": 2}
    for offset in range(io.header.HEADER_SIZE):  # the magic, every field and the padding
        bad = bytearray(block)
        bad[offset] ^= 1 << (offset % 8)
        path.write_bytes(bytes(bad) + payload)
        with pytest.raises(io.InvalidFileError, match="cannot load"):
            io.load_checked(path, formats)
    with pytest.raises(io.InvalidFileError, match="extended"):
        io.header.split_header(block + payload + b"\0", path)
    path.write_bytes(block + payload)
    assert io.load_groups(path)["/"]["v"].values.tolist() == [1.0, 2.0]
    with pytest.raises(io.InvalidFileError, match="not one of"):
        io.load_checked(path, {"bayes_featsel.other": 2})
    with pytest.raises(
        io.InvalidFileError, match="format_version 2; this version of bayes_featsel reads "
        "format_version 3 only"
    ):  # fmt: skip
        io.load_checked(path, {"bayes_featsel.test": 3})
