"""Fault probe of PooledPrior, SparseCounts and figure files: a table of outcomes per surface
and kind.

:func:`probe` saves a pooled prior (three levels, empirical Bayes), sparse counts with a
``task`` dim and a figure file (a small real Fig. 2, as ``reproduce`` saves it), then, in a
worker subprocess (restarted after a crash or a hang), damages a fresh copy per trial and
loads it (``PooledPrior.load``, ``SparseCounts.load``, ``experiments.load_figure``):

- ``truncation``: the file cut at evenly spread lengths (0 … size−1);
- ``flip``: one bit flipped at a random offset (header and payload);
- ``edit``: an edit from a catalogue, made with h5py on the HDF5 payload and written with
  the old header (``raw``: the checksum fails), a new one (``signed``: a forged edit, which
  the validation must refuse) or none (``bare``: a plain HDF5 file, refused);
- ``path``: a device (``/dev/zero``, ``/dev/urandom``), a FIFO, a directory.

An edit is either a corruption (κ of −1, 0, NaN or inf or a string; m NaN, negative or
doubled; θ rows doubled, zeroed or permuted; labels reversed in one group; a reordered
chain; an unknown fit; CF attributes; a deleted ``task_index``; repeated or NaN task
labels; a figure's variable of another dtype or dims, its ``figure`` or ``contents`` changed,
repeated labels; missing, extra or nested parts ...), which must be refused, or a *forged
valid* file (a count changed, every group's labels of one feature reversed alike, the
provenance changed, the fit named another of the same θ, a figure's return or label or
attribute changed): such a file is consistent, so no reader can
tell it from a saved one once it is re-signed; its ``raw`` and ``bare`` variants are
refused, and its ``signed`` variant is counted apart (``forged_valid``), not as silently
wrong.

Columns: ``tried``; ``refused`` (an ``InvalidFileError`` or another ``ValueError`` /
``TypeError`` / ``OSError`` naming the file); ``unclean`` (another exception, or one that
does not name the file); ``loaded_same`` (it loaded, and is the saved object: an edit
that changed nothing it holds); ``hangs`` (no answer within 30 s, or the worker died);
``silent_wrong`` (it loaded, and is not the saved object, though it was a corruption);
``forged_valid``; ``probe_error`` (the probe's own edit failed: to fix in the probe).

    python benchmarks/_probe_files.py [--truncations 20 --flips 200 --edits N]
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

#: Each surface's file, as :func:`_make` writes it.
FILES = {"pooled prior": "pooled.nc", "sparse counts": "sparse.nc", "figure file": "fig2.nc"}
SURFACES = tuple(FILES)
KINDS = ("truncation", "flip", "edit", "path")
COLUMNS = ("tried", "refused", "loaded_same", "unclean", "hangs", "silent_wrong",
           "forged_valid", "probe_error")
TRIAL_TIMEOUT = 30.0


# --------------------------------------------------------------------------- the files
def _make(work: Path) -> None:
    import bayes_featsel as bfs
    from bayes_featsel.counts import SparseCounts
    from bayes_featsel.datasets import synthetic_counts

    counts = synthetic_counts(3000, {"f0": 3, "f1": 2, "f2": 4}, ["f0", "f1"], seed=1)
    prior = bfs.pooled_prior(counts, chain=[[], ["f0"], ["f0", "f1"], ["f0", "f1", "f2"]],
                             fit="empirical_bayes")  # fmt: skip
    prior.to_netcdf(work / "pooled.nc")
    sparse = SparseCounts(
        np.array([[0, 1], [2, 0], [1, 1], [0, 1]]),
        np.array([[1.0, 0.0], [2.0, 3.0], [0.0, 4.0], [5.0, 1.0]]),
        {"f": ["p", "q", "r"], "g": [0, 1]}, ["L", "R"], tasks=np.array([0, 0, 1, 1]),
        task_labels=[10, 20], attrs={"n_policies": 2, "note": "probe"},
    )  # fmt: skip
    sparse.to_netcdf(work / "sparse.nc")
    from bayes_featsel.experiments import fig2, save_figure

    small = {"shape": (9, 9), "n_types": 4, "n_components": 2}
    ds = fig2(runs=2, training_policies=2, episodes=3, seed=1, task_options=small)
    ds.attrs["reproduce"] = {"command": "reproduce fig2", "scale": "quick", "seed": 1}
    save_figure(ds, work / "fig2.nc")


def _loader(surface: str):
    import bayes_featsel as bfs
    from bayes_featsel.counts import SparseCounts
    from bayes_featsel.experiments import load_figure

    return {"pooled prior": bfs.PooledPrior.load, "sparse counts": SparseCounts.load,
            "figure file": load_figure}[surface]  # fmt: skip


def _same(surface: str, a: Any, b: Any) -> bool:
    if surface == "sparse counts":
        return a == b and a.attrs == b.attrs
    if surface == "figure file":
        return a.identical(b) and a.attrs == b.attrs
    fine = b.counts(-1)
    codes = np.array(np.meshgrid(*[np.arange(k) for k in fine.cardinalities],
                                 indexing="ij")).reshape(len(fine.cardinalities), -1).T
    obs = _observations(codes, fine)
    return (
        a.chain == b.chain and a.fit == b.fit and a.attrs == b.attrs
        and np.array_equal(a.kappa.values, b.kappa.values)
        and np.array_equal(a.m.values, b.m.values) and a.actions == b.actions
        and all(a.counts(ell) == b.counts(ell) for ell in range(1, len(b.chain)))
        and np.array_equal(a.table(obs), b.table(obs))
    )  # fmt: skip


def _observations(codes: np.ndarray, fine: Any):
    import xarray as xr

    return xr.DataArray(
        codes, dims=("state", "feature"), coords={"feature": fine.features},
        attrs={"values": {f: fine.coords[f] for f in fine.features}},
    )  # fmt: skip


# --------------------------------------------------------------------------- edits
def _attr(where: str, name: str, value: Any):
    def edit(f, rng):
        f[where].attrs[name] = value

    return edit


def _value(where: str, fn):
    def edit(f, rng):
        data = f[where][()]
        f[where][...] = fn(data, rng)

    return edit


def _replace(where: str, data: Any):
    """Replace a variable with other data of the same shape, keeping its dimension scales."""

    def edit(f, rng):
        import h5py

        old = f[where]
        dims = [old.dims[i][0] for i in range(old.ndim) if len(old.dims[i])]
        del f[where]
        values = np.asarray(data)
        if values.dtype.kind == "U":
            values = values.astype(object)
        kind = h5py.string_dtype() if values.dtype.kind == "O" else None
        new = f.create_dataset(where, data=values, dtype=kind)
        for i, scale in enumerate(dims):
            new.dims[i].attach_scale(scale)

    return edit


def _json(where: str, name: str, fn):
    def edit(f, rng):
        f[where].attrs[name] = json.dumps(fn(json.loads(f[where].attrs[name])))

    return edit


def _all_labels_reversed(f, rng):
    for group in ("pooled/level_1", "pooled/level_2", "pooled/level_3"):
        for part in ("counts", "theta"):
            name = f"{group}/{part}/values_0"
            f[name][...] = f[name][()][::-1]


def _rows_permuted(where):
    def edit(f, rng):
        data = f[where][()]
        order = np.roll(np.arange(data.shape[0]), 1)
        f[where][...] = data[order]

    return edit


def _row_shuffled(where):
    def edit(f, rng):
        data = f[where][()]
        data[0] = data[0][::-1]
        f[where][...] = data

    return edit


def _delete(where):
    def edit(f, rng):
        del f[where]

    return edit


P, L1, L2, L3 = "pooled", "pooled/level_1", "pooled/level_2", "pooled/level_3"
_NESTED = "[" * 5000 + "]" * 5000
#: (surface, name) -> (edit, "refuse" or "valid").
EDITS: dict[tuple[str, str], tuple[Any, str]] = {}
for _name, _edit in {
    "kappa -1": _value(f"{P}/kappa", lambda d, r: np.where(np.arange(d.size) == 0, -1.0, d)),
    "kappa 0": _value(f"{P}/kappa", lambda d, r: np.where(np.arange(d.size) == 1, 0.0, d)),
    "kappa NaN": _value(f"{P}/kappa", lambda d, r: d * np.nan),
    "kappa inf": _value(f"{P}/kappa", lambda d, r: np.where(np.arange(d.size) == 2, np.inf, d)),
    "kappa string": _replace(f"{P}/kappa", ["a", "b", "c"]),
    "kappa x1.01": _value(f"{P}/kappa", lambda d, r: d * 1.01),
    "m NaN": _value(f"{P}/m", lambda d, r: np.where(np.arange(d.size) == 0, np.nan, d)),
    "m negative": _value(f"{P}/m", lambda d, r: d - d.max()),
    "m doubled": _value(f"{P}/m", lambda d, r: d * 2),
    "m zeroed": _value(f"{P}/m", lambda d, r: d * 0),
    "m permuted": _value(f"{P}/m", lambda d, r: d[::-1]),
    "theta rows doubled": _value(f"{L2}/theta/rows", lambda d, r: d * 2),
    "theta row zeroed": _value(f"{L3}/theta/rows", lambda d, r: np.where(
        np.arange(d.shape[0])[:, None] == 0, 0.0, d)),
    "theta rows permuted": _rows_permuted(f"{L3}/theta/rows"),
    "theta row reversed": _row_shuffled(f"{L1}/theta/rows"),
    "theta NaN": _value(f"{L1}/theta/rows", lambda d, r: d * np.nan),
    "counts +1": _value(f"{L3}/counts/rows", lambda d, r: d + (np.arange(d.size).reshape(
        d.shape) == 0)),
    "counts negative": _value(f"{L2}/counts/rows", lambda d, r: -d),
    "codes moved": _value(f"{L3}/counts/codes", lambda d, r: np.roll(d, 1, axis=0)),
    "code out of range": _value(f"{L1}/counts/codes", lambda d, r: d + 7),
    "labels reversed in one group": _value(f"{L2}/counts/values_1", lambda d, r: d[::-1]),
    "theta labels reversed": _value(f"{L3}/theta/values_2", lambda d, r: d[::-1]),
    "actions reversed": _value(f"{P}/action", lambda d, r: d[::-1]),
    "chain reordered": _json(P, "chain", lambda c: [c[0], c[2], c[1], c[3]]),
    "chain levels swapped in a level": _json(P, "chain", lambda c: [*c[:2], c[2][::-1], c[3]]),
    "chain shortened": _json(P, "chain", lambda c: c[:3]),
    "chain renamed": _json(P, "chain", lambda c: [[x.upper() for x in lv] for lv in c]),
    "chain nested": _attr(P, "chain", _NESTED),
    "provenance nested": _attr(P, "provenance", '{"a": ' * 3000 + "1" + "}" * 3000),
    "fit bogus": _attr(P, "fit", "bogus"),
    "format_version 1": _attr(P, "format_version", np.int64(1)),
    "format_version 2.0": _attr(P, "format_version", 2.0),
    "scale_factor": _attr(f"{P}/kappa", "scale_factor", 10.0),
    "add_offset": _attr(f"{L3}/theta/rows", "add_offset", 1.0),
    "_FillValue": _attr(f"{P}/m", "_FillValue", 0.0),
    "time units": _attr(f"{L1}/counts/rows", "units", "hours since 2000-01-01"),
    "unknown attribute": _attr(f"{L2}/theta", "note", "x"),
    "missing theta": _delete(f"{L2}/theta"),
    "missing level": _delete(L3),
    "missing pooled": _delete(P),
    "missing m": _delete(f"{P}/m"),
    "extra group": lambda f, r: f.create_group(f"{P}/level_9"),
    "extra variable": lambda f, r: f[f"{L1}/counts"].create_dataset("x", data=np.zeros(3)),
    "root attribute": _attr("/", "note", "x"),
}.items():
    EDITS[("pooled prior", _name)] = (_edit, "refuse")
for _name, _edit in {
    "all groups' labels of f0 reversed": _all_labels_reversed,
    # a point κ's θ is what a pymc fit gives for a posterior concentrated at κ
    "fit nuts": _attr(P, "fit", "nuts"),
    "fit predictive": _attr(P, "fit", "predictive"),  # both fits' θ is the point κ's
    "provenance loglik": _json(P, "provenance", lambda p: {**p, "loglik": 0.0}),
}.items():
    EDITS[("pooled prior", _name)] = (_edit, "valid")
for _name, _edit in {
    "units since on rows": _attr("rows", "units", "hours since 2000-01-01"),
    "calendar": _attr("rows", "calendar", "noleap"),
    "scale_factor": _attr("rows", "scale_factor", 1e6),
    "add_offset": _attr("rows", "add_offset", 1.0),
    "_FillValue": _attr("codes", "_FillValue", np.int64(0)),
    "task_index deleted": _delete("task_index"),
    "task deleted": _delete("task"),
    "task_dim 0": _attr("/", "task_dim", np.int64(0)),
    "task_dim 2": _attr("/", "task_dim", np.int64(2)),
    "task labels repeated": _value("task", lambda d, r: np.full_like(d, d[0])),
    "task labels NaN": _replace("task", [np.nan, 1.0]),
    "rows NaN": _value("rows", lambda d, r: d * np.nan),
    "rows negative": _value("rows", lambda d, r: -d),
    "code out of range": _value("codes", lambda d, r: d + 5),
    "entries repeated": _value("codes", lambda d, r: np.repeat(d[:1], len(d), axis=0)),
    "task index out of range": _value("task_index", lambda d, r: d + 3),
    "labels repeated": _value("values_0", lambda d, r: np.repeat(d[:1], len(d))),
    "features repeated": _value("feature", lambda d, r: np.repeat(d[:1], len(d))),
    "n_features 1": _attr("/", "n_features", np.int64(1)),
    "provenance nested": _attr("/", "provenance", _NESTED),
    "provenance a list": _attr("/", "provenance", "[1, 2]"),
    "format_version 2": _attr("/", "format_version", np.int64(2)),
    "unknown attribute": _attr("/", "note", "x"),
    "extra variable": lambda f, r: f.create_dataset("x", data=np.zeros(3)),
    "extra group": lambda f, r: f.create_group("more"),
    "codes float": _replace("codes", np.zeros((4, 2))),
}.items():
    EDITS[("sparse counts", _name)] = (_edit, "refuse")
for _name, _edit in {
    "a count changed": _value("rows", lambda d, r: d + 1),
    "labels reversed": _value("values_0", lambda d, r: d[::-1]),
    "provenance changed": _json("/", "provenance", lambda p: {**p, "note": "other"}),
}.items():
    EDITS[("sparse counts", _name)] = (_edit, "valid")


def _string_returns(f, rng):
    import h5py

    shape = f["returns"].shape
    del f["returns"]
    f.create_dataset("returns", data=np.full(shape, "a", dtype=object),
                     dtype=h5py.string_dtype())  # fmt: skip


for _name, _edit in {
    "scale_factor": _attr("returns", "scale_factor", 10.0),
    "add_offset": _attr("returns", "add_offset", 1.0),
    "_FillValue": _attr("steps", "_FillValue", np.int64(0)),
    "missing_value": _attr("returns", "missing_value", 0.0),
    "valid_max": _attr("collisions", "valid_max", np.int64(0)),
    "units since": _attr("returns", "units", "hours since 2000-01-01"),
    "calendar": _attr("episode", "calendar", "noleap"),
    "_Unsigned": _attr("steps", "_Unsigned", "true"),
    "unknown root attribute": _attr("/", "note", "x"),
    "unknown variable attribute": _attr("steps", "long_name", "x"),
    "figure changed": _attr("/", "figure", "fig3"),
    "contents unknown": _attr("/", "contents", "fig9"),
    "contents another figure": _attr("/", "contents", "fig3"),
    "format changed": _attr("/", "format", "bayes_featsel.run"),
    "format_version 2": _attr("/", "format_version", np.int64(2)),
    "format_version 1.0": _attr("/", "format_version", 1.0),
    "seed a string": _attr("/", "seed", "zero"),
    "seed a float": _attr("/", "seed", 0.5),
    "training_policies an array": _attr("/", "training_policies", np.arange(3)),
    "reproduce nested": _attr("/", "reproduce", '{"a": ' * 3000 + "1" + "}" * 3000),
    "reproduce a list": _attr("/", "reproduce", "[1, 2]"),
    "reproduce of objects": _attr("/", "reproduce", '{"a": {"b": 1}}'),
    "reproduce NaN": _attr("/", "reproduce", '{"a": NaN}'),
    "json_attrs emptied": _attr("/", "json_attrs", "[]"),
    "json_attrs naming a missing one": _attr("/", "json_attrs", '["reproduce", "zzz"]'),
    "returns as strings": _string_returns,
    "steps as floats": lambda f, r: _replace("steps", np.zeros(f["steps"].shape))(f, r),
    "returns as int32": lambda f, r: _replace("returns", f["returns"][()].astype(np.int32))(f, r),
    "prior labels repeated": _value("prior", lambda d, r: np.repeat(d[:1], len(d))),
    "run labels repeated": _value("run", lambda d, r: np.zeros_like(d)),
    "missing returns": _delete("returns"),
    "missing coord": _delete("prior"),
    "extra variable": lambda f, r: f.create_dataset("x", data=np.zeros(3)),
    "extra group": lambda f, r: f.create_group("more"),
    "soft link": lambda f, r: f.__setitem__("alias", __import__("h5py").SoftLink("/returns")),
    "external link": lambda f, r: f.__setitem__("ext", __import__("h5py").ExternalLink(
        "other.h5", "/x")),
}.items():
    EDITS[("figure file", _name)] = (_edit, "refuse")
for _name, _edit in {
    "a return changed": _value("returns", lambda d, r: d + 1),
    "a count of steps changed": _value("steps", lambda d, r: d + 1),
    "prior labels reversed": _value("prior", lambda d, r: d[::-1]),
    "counted_states changed": _attr("/", "counted_states", "visited"),
    "seed changed": _attr("/", "seed", np.int64(7)),
}.items():
    EDITS[("figure file", _name)] = (_edit, "valid")


# --------------------------------------------------------------------------- the parent
def probe(
    *, truncations: int = 20, flips: int = 200, edits: int | None = None, seed: int = 0,
    verbose: bool = False,
) -> list[dict]:
    """Run the probe; one row per surface and kind (module docstring for the columns).

    ``edits`` trials per surface go through the catalogue in turn, each edit signed, then
    raw, then bare; None: each edit in each variant once.
    """
    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory(prefix="bfs_probe_files_") as tmp:
        work = Path(tmp)
        _make(work)
        trials: list[dict[str, Any]] = []
        for surface, file in FILES.items():
            size = (work / file).stat().st_size
            for length in np.linspace(0, size - 1, truncations).astype(int):
                trials.append({"surface": surface, "kind": "truncation", "length": int(length)})
            for _ in range(flips):
                trials.append({"surface": surface, "kind": "flip",
                               "offset": int(rng.integers(size)), "bit": int(rng.integers(8))})
            names = sorted(n for s, n in EDITS if s == surface)
            n_edits = 3 * len(names) if edits is None else edits
            for i in range(n_edits):  # every edit in turn, each variant in turn
                trials.append({"surface": surface, "kind": "edit", "edit": names[i % len(names)],
                               "variant": ("signed", "raw", "bare")[(i // len(names)) % 3]})
            for target in ("/dev/zero", "/dev/urandom", "fifo", "directory"):
                trials.append({"surface": surface, "kind": "path", "target": target})
        outcomes = _run_trials(trials, work)
    rows = []
    for surface in SURFACES:
        for kind in KINDS:
            mine = [o for t, o in zip(trials, outcomes, strict=True)
                    if t["surface"] == surface and t["kind"] == kind]  # fmt: skip
            row = {"surface": surface, "kind": kind, **dict.fromkeys(COLUMNS, 0)}
            row["tried"] = len(mine)
            for o in mine:
                row[o["outcome"]] = row.get(o["outcome"], 0) + 1
            rows.append(row)
    if verbose:
        for t, o in zip(trials, outcomes, strict=True):
            if o["outcome"] != "refused":
                print(f"probe: {t} -> {o}", file=sys.stderr)
    return rows


def _reader(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)


def _run_trials(
    trials: list[dict], work: Path, script: str = __file__, timeout: float = TRIAL_TIMEOUT
) -> list[dict]:
    """Every trial in a worker subprocess, restarted after one that crashed or hung it.

    The worker is ``script --worker WORK START``: it reads ``WORK/trials.json`` and prints
    one JSON line ``{"i": i}`` as it begins trial ``i`` and ``{"i": i, "outcome": ...}`` as
    it ends it; a trial that gives no answer within ``timeout`` seconds (or kills the
    worker) is a hang, and the worker is started again after it.
    """
    (work / "trials.json").write_text(json.dumps(trials))
    outcomes: dict[int, dict] = {}
    start = 0
    while start < len(trials):
        proc = subprocess.Popen(
            [sys.executable, script, "--worker", str(work), str(start)],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        )  # fmt: skip
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=_reader, args=(proc.stdout, lines), daemon=True).start()
        begun, dead = None, False
        while True:
            try:
                line = lines.get(timeout=timeout + (60 if begun is None else 0))
            except queue.Empty:
                dead = True
                break
            if line is None:
                dead = True
                break
            msg = json.loads(line)
            if "outcome" in msg:
                outcomes[msg["i"]] = msg
            else:
                begun = msg["i"]
            if "outcome" in msg and msg["i"] == len(trials) - 1:
                break
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        if not dead or len(outcomes) == len(trials):
            break
        hung = begun if begun is not None and begun not in outcomes else start
        outcomes[hung] = {"i": hung, "outcome": "hangs", "detail": "no answer, or died"}
        start = hung + 1
    return [outcomes[i] for i in range(len(trials))]


# --------------------------------------------------------------------------- the worker
def _edited(data: bytes, surface: str, name: str, variant: str, folder: Path) -> bytes:
    import h5py

    from bayes_featsel import io

    header, _ = io.header.split_header(data, folder / "x.nc")
    tmp = folder / "payload.h5"
    tmp.write_bytes(data[io.header.HEADER_SIZE :])
    with h5py.File(tmp, "r+") as f:
        EDITS[(surface, name)][0](f, np.random.default_rng(0))
    payload = tmp.read_bytes()
    tmp.unlink()
    if variant == "raw":
        return header.to_bytes() + payload
    if variant == "signed":
        signed = io.header.Header.for_payload(header.format, header.format_version, payload)
        return signed.to_bytes() + payload
    return payload


def _trial(spec: dict, folder: Path, bases: dict, saved: dict) -> dict:
    surface, kind = spec["surface"], spec["kind"]
    base = bases[surface]
    path = folder / "file.nc"
    if kind == "path":
        target = spec["target"]
        if target == "fifo":
            os.mkfifo(path)
        elif target == "directory":
            path.mkdir()
        else:
            path = Path(target)
    else:
        data = base
        if kind == "truncation":
            data = base[: spec["length"]]
        elif kind == "flip":
            flipped = bytearray(base)
            flipped[spec["offset"]] ^= 1 << spec["bit"]
            data = bytes(flipped)
        elif kind == "edit":
            data = _edited(base, surface, spec["edit"], spec["variant"], folder)
        path.write_bytes(data)
    try:
        loaded = _loader(surface)(path)
    except (ValueError, TypeError, OSError) as err:
        named = str(path) in str(err)
        return {"outcome": "refused" if named else "unclean",
                "detail": f"{type(err).__name__}: {err}"[:300]}  # fmt: skip
    except Exception as err:  # not the library's error
        return {"outcome": "unclean", "detail": f"{type(err).__name__}: {err}"[:300]}
    if _same(surface, loaded, saved[surface]):
        return {"outcome": "loaded_same", "detail": "loaded, the saved object"}
    expected = EDITS.get((surface, spec.get("edit")), (None, "refuse"))[1]
    valid = kind == "edit" and spec["variant"] == "signed" and expected == "valid"
    return {"outcome": "forged_valid" if valid else "silent_wrong", "detail": "loaded, other"}


def _worker(work: Path, start: int) -> None:
    trials = json.loads((work / "trials.json").read_text())
    bases = {s: (work / f).read_bytes() for s, f in FILES.items()}
    saved = {s: _loader(s)(work / f) for s, f in FILES.items()}
    for i in range(start, len(trials)):
        print(json.dumps({"i": i}), flush=True)
        folder = work / f"trial{i}"
        folder.mkdir(exist_ok=True)
        try:
            outcome = _trial(trials[i], folder, bases, saved)
        except Exception as err:  # the probe's own edit failed: not the library's
            outcome = {"outcome": "probe_error", "detail": f"{type(err).__name__}: {err}"}
        print(json.dumps({"i": i, **outcome}), flush=True)
        for p in sorted(folder.rglob("*"), reverse=True):
            p.rmdir() if p.is_dir() else p.unlink()
        folder.rmdir()


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        _worker(Path(sys.argv[2]), int(sys.argv[3]))
        return
    parser = argparse.ArgumentParser(description=__doc__)
    for name, default in (("truncations", 20), ("flips", 200), ("edits", None), ("seed", 0)):
        parser.add_argument(f"--{name}", type=int, default=default)
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args()
    t0 = time.perf_counter()
    rows = probe(truncations=args.truncations, flips=args.flips, edits=args.edits,
                 seed=args.seed, verbose=args.verbose)  # fmt: skip
    print(f"{'surface':15s}{'kind':12s}" + "".join(f"{c:>14s}" for c in COLUMNS))
    for row in rows:
        print(f"{row['surface']:15s}{row['kind']:12s}"
              + "".join(f"{row[c]:>14d}" for c in COLUMNS))  # fmt: skip
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
