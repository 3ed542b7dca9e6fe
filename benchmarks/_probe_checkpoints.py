"""Fault probe of run_online checkpoints: a table of outcomes, one row per kind of fault.

:func:`probe` makes a checkpoint of 2 tasks and the uninterrupted run of 3, then, in a worker
subprocess (restarted after a crash), damages a fresh copy of the checkpoint per trial and
resumes ``run_online`` to 3 tasks from it:

- ``truncation``: the file cut at evenly spread lengths (0 … size−1);
- ``flip``: one bit flipped at a random offset (header and payload);
- ``edit``: a random edit from a catalogue (parameters such as ``rule``, format versions,
  nested or non-finite JSON, generator states, CF attributes such as ``scale_factor``,
  unknown attributes, external storage, external / soft / repeated hard links, virtual
  datasets, filters, extra or missing groups, NaN / negative / infinite values, task
  numbers, labels, counts that disagree), made with h5py on the HDF5 payload and written
  with the old header (the checksum fails), with a new header (a forged edit: the
  validation must refuse it), or without a header (a plain HDF5 file: refused);
- ``write_failure``: the resume under ``RLIMIT_FSIZE`` at spread sizes (SIGXFSZ ignored);
- ``concurrent``: a second run while another holds the checkpoint.

Columns: ``tried``; ``crashes`` (the worker died by a signal or hung, or an exception that
is not the library's — not a ``ValueError``, ``TypeError`` or ``OSError`` — escaped);
``silent_wrong`` (resumed without error, results differ from the uninterrupted run's);
``lost_progress`` (the failed resume changed or removed the file, a resume started over,
an error came only after a task was computed, a write failure lost the previous
checkpoint or the unsaved task, or concurrent runs ended with fewer tasks);
``errors_naming_file`` (library errors whose message names the file).

    python benchmarks/_probe_checkpoints.py [--truncations 20 --flips 150 --edits 100]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np

SMALL = {
    "features": "phi3",
    "episodes": 4,
    "task_options": {"shape": (7, 7), "n_types": 3, "n_components": 2},
}
RUN_SEED = 5
KINDS = ("truncation", "flip", "edit", "write_failure", "concurrent")
COLUMNS = ("tried", "crashes", "silent_wrong", "lost_progress", "errors_naming_file")


# --------------------------------------------------------------------------- the parent
def probe(
    *,
    truncations: int = 20,
    flips: int = 150,
    edits: int = 100,
    seed: int = 0,
    write_failures: int = 8,
    concurrent: int = 2,
    verbose: bool = False,
) -> list[dict]:
    """Run the fault probe; one row per kind (see the module docstring for the columns).

    Parameters
    ----------
    truncations, flips, edits, write_failures, concurrent : int
        Trials of each kind.
    seed : int
        Seed of the flips' offsets and bits and of the edits drawn.
    verbose : bool
        Print the trials that loaded, crashed or lost progress to stderr.

    Returns
    -------
    list of dict
        ``{"kind", "tried", "crashes", "silent_wrong", "lost_progress",
        "errors_naming_file"}`` per kind.
    """
    from bayes_featsel import io
    from bayes_featsel.online.loop import run_online

    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory(prefix="bfs_probe_") as tmp:
        work = Path(tmp)
        base = work / "base.nc"
        run_online(2, seed=RUN_SEED, checkpoint=base, **SMALL)
        straight = run_online(3, seed=RUN_SEED, **SMALL)
        io.save_groups(
            work / "reference.nc",
            {"results": straight.results, "history": straight.history},
        )
        size = base.stat().st_size
        trials: list[dict[str, Any]] = []
        for length in np.linspace(0, size - 1, truncations).astype(int):
            trials.append({"kind": "truncation", "length": int(length)})
        for _ in range(flips):
            trials.append(
                {"kind": "flip", "offset": int(rng.integers(size)), "bit": int(rng.integers(8))}
            )
        names = sorted(EDITS)
        for i in range(edits):
            trials.append(
                {
                    "kind": "edit",
                    "edit": names[int(rng.integers(len(names)))],
                    "variant": ("signed", "bare", "raw")[i % 3],
                    "seed": int(rng.integers(2**32)),
                }
            )
        for fraction in np.linspace(0, 0.999, write_failures):
            trials.append({"kind": "write_failure", "fraction": float(fraction)})
        trials += [{"kind": "concurrent"} for _ in range(concurrent)]
        outcomes = _run_trials(trials, work)
    rows = []
    for kind in KINDS:
        mine = [o for t, o in zip(trials, outcomes, strict=True) if t["kind"] == kind]
        row = {"kind": kind, **dict.fromkeys(COLUMNS, 0)}
        row["tried"] = len(mine)
        for o in mine:
            row["crashes"] += o["crash"]
            row["silent_wrong"] += o["silent_wrong"]
            row["lost_progress"] += o["lost_progress"]
            row["errors_naming_file"] += o["names_file"]
        rows.append(row)
    if verbose:
        for t, o in zip(trials, outcomes, strict=True):
            if o.get("detail") == "loaded" or o["crash"] or o["silent_wrong"] or (
                o["lost_progress"]
            ):
                print(f"probe: {t} -> {o}", file=sys.stderr)
    return rows


def _run_trials(trials: list[dict], work: Path) -> list[dict]:
    """Run every trial in a worker subprocess, restarted after the trial that crashed it."""
    (work / "trials.json").write_text(json.dumps(trials))
    outcomes: dict[int, dict] = {}
    start = 0
    while start < len(trials):
        proc = subprocess.Popen(
            [sys.executable, __file__, "--worker", str(work), str(start)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            stdout, stderr = proc.communicate(timeout=120 + 10 * (len(trials) - start))
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
        begun = None
        for line in stdout.splitlines():
            if not line.startswith("{"):
                continue
            msg = json.loads(line)
            if "outcome" in msg:
                outcomes[msg["i"]] = msg["outcome"]
            else:
                begun = msg["i"]
        if len(outcomes) == len(trials):
            break
        crashed = begun if begun is not None and begun not in outcomes else start
        outcomes[crashed] = {
            "crash": 1, "silent_wrong": 0, "lost_progress": 0, "names_file": 0,
            "detail": f"worker exit {proc.returncode}: {stderr[-500:]}",
        }  # fmt: skip
        print(f"probe: trial {crashed} {trials[crashed]} crashed the worker", file=sys.stderr)
        start = crashed + 1
    return [outcomes[i] for i in range(len(trials))]


# --------------------------------------------------------------------------- edits
def _json_edit(where: str, attr: str, key: list, value: Any):
    def edit(f, rng):
        record = json.loads(f[where].attrs[attr])
        target = record
        for k in key[:-1]:
            target = target[k]
        target[key[-1]] = value(rng) if callable(value) else value
        f[where].attrs[attr] = json.dumps(record)

    return edit


def _attr_edit(where: Any, name: Any, value: Any):
    def edit(f, rng):
        w = where(f, rng) if callable(where) else where
        n = name(rng) if callable(name) else name
        f[w].attrs[n] = value(rng) if callable(value) else value

    return edit


def _datasets(f) -> list[str]:
    out: list[str] = []
    f.visititems(lambda name, obj: out.append(name) if hasattr(obj, "dtype") else None)
    return sorted(out)


def _random_cell(f, rng, name):
    shape = f[name].shape
    return tuple(int(rng.integers(s)) for s in shape)


def _set_value(names, value):
    def edit(f, rng):
        candidates = [n for n in names if n in f]
        name = candidates[int(rng.integers(len(candidates)))]
        f[name][_random_cell(f, rng, name)] = value(rng) if callable(value) else value

    return edit


def _external(f, rng):
    secret = Path(f.filename).with_name("secret.bin")
    secret.write_bytes(b"private data")
    group = ("results", "selector", "selector/counts")[int(rng.integers(3))]
    f.create_dataset(f"{group}/leak", shape=(12,), dtype="u1", external=[(str(secret), 0, 12)])
    if rng.random() < 0.5:  # pretend to be a variable of the results
        f[f"{group}/leak"].attrs["long_name"] = "leak"


def _link(kind: str):
    def edit(f, rng):
        import h5py

        group = ("results", "selector/history", "/")[int(rng.integers(3))]
        datasets = _datasets(f)
        target = datasets[int(rng.integers(len(datasets)))]
        name = f"{group.rstrip('/')}/alias"
        if kind == "external":
            f[name] = h5py.ExternalLink("other.h5", "/" + target)
        elif kind == "soft":
            f[name] = h5py.SoftLink("/" + target)
        else:
            f[name] = f[target]

    return edit


def _virtual(f, rng):
    import h5py

    layout = h5py.VirtualLayout(shape=(2,), dtype="i8")
    layout[:] = h5py.VirtualSource(".", "results/n_states", shape=(2,))
    f.create_virtual_dataset("results/virtual", layout)


def _filter(f, rng):
    f.create_dataset("results/packed", data=np.arange(50.0), compression="lzf")


def _delete(f, rng):
    names = ["selector/history", "selector/counts", "results", "selector"]
    del f[names[int(rng.integers(len(names)))]]


def _renumber(name):
    def edit(f, rng):
        values = f[name][()]
        values[int(rng.integers(values.size))] += int(rng.choice([-2, -1, 1, 5]))
        f[name][...] = values

    return edit


def _rename_label(f, rng):
    names = [n for n in ("results/learner", "results/phase", "selector/history/feature") if n in f]
    name = names[int(rng.integers(len(names)))]
    f[name][0] = "zzz"


def _nested(where, attr):
    def edit(f, rng):
        depth = int(rng.integers(40, 20000))
        text = ("[" * depth + "]" * depth) if rng.random() < 0.5 else (
            '{"a": ' * depth + "1" + "}" * depth)  # fmt: skip
        f[where].attrs[attr] = text

    return edit


_CF = ["scale_factor", "add_offset", "_Unsigned", "_FillValue", "missing_value", "valid_max"]
_FLOATS = ["selector/counts/counts", "results/returns", "selector/history/delta"]
EDITS = {
    "rule in the selector": _json_edit(
        "selector", "params", ["rule"], lambda r: float(np.round(r.random(), 3))
    ),
    "rule in the selector and the settings": lambda f, r: (
        _json_edit("selector", "params", ["rule"], 0.5)(f, r),
        _json_edit("/", "run_params", ["selector", "rule"], 0.5)(f, r),
    ),
    "settings": _json_edit("/", "run_params", ["gamma"], 0.5),
    "format_version": _attr_edit(
        lambda f, r: ("/", "selector")[int(r.integers(2))], "format_version",
        lambda r: [1.9, 2.0, np.int64(3), "2", np.int64(0), True][int(r.integers(6))],
    ),  # fmt: skip
    "nested JSON rng_state": _nested("/", "rng_state"),
    "nested JSON params": _nested("selector", "params"),
    "non-finite JSON": _json_edit("/", "run_params", ["atol"], float("nan")),
    "rng bit_generator": _json_edit("/", "rng_state", ["bit_generator"], "MT19937"),
    "rng state range": _json_edit("selector", "rng_state", ["state", "inc"], 2**130),
    "CF attribute": _attr_edit(
        lambda f, r: _FLOATS[int(r.integers(len(_FLOATS)))],
        lambda r: _CF[int(r.integers(len(_CF)))], 1000.0,
    ),  # fmt: skip
    "time units": _attr_edit("selector/history/omega", "units", "days since 2000-01-01"),
    "dtype bool": _attr_edit("selector/counts/counts", "dtype", "bool"),
    "unknown attribute": _attr_edit(
        lambda f, r: ("/", "selector", "results", "results/returns")[int(r.integers(4))],
        lambda r: f"note{int(r.integers(100))}", "x",
    ),  # fmt: skip
    "external storage": _external,
    "external link": _link("external"),
    "soft link": _link("soft"),
    "hard link twice": _link("hard"),
    "virtual dataset": _virtual,
    "filter": _filter,
    "extra group": lambda f, r: f.create_group(("extra", "selector/extra")[int(r.integers(2))]),
    "missing group": _delete,
    "NaN": _set_value(_FLOATS + ["results/episode_returns"], np.nan),
    "negative counts": _set_value(["selector/counts/counts"], lambda r: -float(r.integers(1, 9))),
    "infinite": _set_value(_FLOATS, np.inf),
    "history tasks": _renumber("selector/history/task"),
    "results tasks": _renumber("results/task"),
    "n_tasks_done": _attr_edit("/", "n_tasks_done", np.int64(3)),
    "selector n_tasks": _attr_edit("selector", "n_tasks", np.int64(1)),
    "n_policies": _attr_edit("selector/counts/counts", "n_policies", np.int64(5)),
    "selected": _set_value(["selector/history/selected"], 2),
    "n_configurations": _set_value(["selector/history/n_configurations"], 7),
    "returns vs episode_returns": _set_value(["results/returns"], 123.0),
    "labels": _rename_label,
}


# --------------------------------------------------------------------------- the worker
def _edited(data: bytes, spec: dict, folder: Path) -> bytes:
    import h5py

    from bayes_featsel import io

    header, _ = io.header.split_header(data, folder / "base.nc")
    tmp = folder / "payload.h5"
    tmp.write_bytes(data[io.header.HEADER_SIZE :])
    rng = np.random.default_rng(spec["seed"])
    with h5py.File(tmp, "r+") as f:
        EDITS[spec["edit"]](f, rng)
    payload = tmp.read_bytes()
    tmp.unlink()
    if spec["variant"] == "raw":
        return header.to_bytes() + payload
    if spec["variant"] == "signed":
        signed = io.header.Header.for_payload(header.format, header.format_version, payload)
        return signed.to_bytes() + payload
    return payload


def _same(run, reference) -> bool:
    import xarray as xr

    try:
        xr.testing.assert_identical(run.results, reference["/results"])
        xr.testing.assert_identical(run.history, reference["/history"])
    except AssertionError:
        return False
    return True


HOLDER = """
import sys
from bayes_featsel.online.loop import run_online

def hold(run):
    if run.n_tasks == 1:
        print("holding", flush=True)
        sys.stdin.readline()

run_online(3, seed={seed}, checkpoint=sys.argv[1], callback=hold, **{small!r})
"""


def _trial(spec: dict, folder: Path, base: bytes, reference: dict) -> dict:
    import resource

    from bayes_featsel.online import loop as online_loop
    from bayes_featsel.online.loop import CheckpointError, run_online

    out = {"crash": 0, "silent_wrong": 0, "lost_progress": 0, "names_file": 0}
    path = folder / "run.nc"
    kind = spec["kind"]
    if kind == "concurrent":
        proc = subprocess.Popen(
            [sys.executable, "-c", textwrap.dedent(HOLDER.format(seed=RUN_SEED, small=SMALL)),
             str(path)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        )  # fmt: skip
        try:
            if proc.stdout.readline().strip() != b"holding":
                out["crash"] = 1
                return out
            try:
                run_online(3, seed=RUN_SEED, checkpoint=path, **SMALL)
                out["silent_wrong"] = 1  # two writers at once
            except (ValueError, TypeError, OSError) as err:
                out["names_file"] = int(str(path) in str(err) and str(proc.pid) in str(err))
            proc.stdin.write(b"\n")
            proc.stdin.flush()
            proc.communicate(timeout=300)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        if proc.returncode != 0:
            out["crash"] = 1
            return out
        done = []
        final = run_online(3, seed=RUN_SEED, checkpoint=path, callback=done.append, **SMALL)
        out["lost_progress"] = int(bool(done))
        out["silent_wrong"] |= int(not _same(final, reference))
        return out

    if kind == "write_failure":
        path.write_bytes(base)
        soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        limit = int(spec["fraction"] * len(base))
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
        caught = None
        try:
            run_online(3, seed=RUN_SEED, checkpoint=path, **SMALL)
        except CheckpointError as err:
            caught = err
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        if caught is None:  # written past the limit?
            out["silent_wrong"] = 1
            return out
        out["names_file"] = int(str(path) in str(caught))
        intact = path.read_bytes() == base
        kept = caught.run is not None and caught.run.n_tasks == 3 and _same(caught.run, reference)
        out["lost_progress"] = int(not (intact and kept))
        return out

    data = base
    if kind == "truncation":
        data = base[: spec["length"]]
    elif kind == "flip":
        flipped = bytearray(base)
        flipped[spec["offset"]] ^= 1 << spec["bit"]
        data = bytes(flipped)
    elif kind == "edit":
        data = _edited(base, spec, folder)
    path.write_bytes(data)
    computed = []
    real = online_loop._draw_task
    online_loop._draw_task = lambda *a, **k: computed.append(1) or real(*a, **k)
    try:
        run = run_online(3, seed=RUN_SEED, checkpoint=path, **SMALL)
    except (ValueError, TypeError, OSError) as err:
        out["names_file"] = int(str(path) in str(err))
        out["lost_progress"] = int(path.read_bytes() != data or bool(computed))
        out["detail"] = f"{type(err).__name__}: {err}"[:300]
        return out
    finally:
        online_loop._draw_task = real
    out["silent_wrong"] = int(not _same(run, reference))
    out["lost_progress"] = int(len(computed) != 1)  # it started over
    out["detail"] = "loaded"
    return out


def _worker(work: Path, start: int) -> None:
    import signal

    from bayes_featsel import io

    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    trials = json.loads((work / "trials.json").read_text())
    base = (work / "base.nc").read_bytes()
    reference = io.load_groups(work / "reference.nc")
    for i in range(start, len(trials)):
        print(json.dumps({"i": i}), flush=True)
        folder = work / f"trial{i}"
        folder.mkdir(exist_ok=True)
        try:
            outcome = _trial(trials[i], folder, base, reference)
        except Exception as err:  # not the library's error: a crash
            outcome = {"crash": 1, "silent_wrong": 0, "lost_progress": 0, "names_file": 0,
                       "detail": f"{type(err).__name__}: {err}"[:500]}  # fmt: skip
        print(json.dumps({"i": i, "outcome": outcome}), flush=True)
        for p in folder.iterdir():
            p.unlink()
        folder.rmdir()


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        _worker(Path(sys.argv[2]), int(sys.argv[3]))
        return
    parser = argparse.ArgumentParser(description=__doc__)
    for name, default in (("truncations", 20), ("flips", 150), ("edits", 100),
                          ("write-failures", 8), ("concurrent", 2), ("seed", 0)):  # fmt: skip
        parser.add_argument(f"--{name}", type=int, default=default)
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args()
    t0 = time.perf_counter()
    rows = probe(
        truncations=args.truncations, flips=args.flips, edits=args.edits, seed=args.seed,
        write_failures=args.write_failures, concurrent=args.concurrent, verbose=args.verbose,
    )  # fmt: skip
    print(f"{'kind':14s}" + "".join(f"{c:>20s}" for c in COLUMNS))
    for row in rows:
        print(f"{row['kind']:14s}" + "".join(f"{row[c]:>20d}" for c in COLUMNS))
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
