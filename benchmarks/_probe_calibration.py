"""Fault probe of the calibration's resume: a table of outcomes, one row per kind of fault.

:func:`probe` runs the quick study once with a cheap stand-in for ``evaluate`` (the study,
its files and their checks are the real ones), keeps its six saved evaluations, then per
trial damages a fresh copy of one of them and resumes the study:

- ``truncation``: the file cut at evenly spread lengths (0 … size−1);
- ``flip``: one bit flipped at a random offset (header and payload);
- ``edit``: the file rewritten through the checked path with a new, valid header (a forged
  edit: the validation must refuse it): each claim's margin set to 99, −99, 51, NaN, ±inf
  or 1e308 (its verdict kept on the margin's side, and not), each verdict inverted, each
  claim's text with one bit flipped, the claims reordered, dropped or repeated, an extra
  variable or attribute, CF attributes, other dtypes, and each key of the record changed;
- ``swap``: another evaluation's file copied over it (every ordered pair);
- ``old_format``: the plain netCDF file that earlier versions wrote;
- ``concurrent``: a second study on the folder while one runs.

Columns: ``tried``; ``crashes`` (an exception escaped the resume, or a second study was not
refused); ``silent_wrong`` (the damaged file was reused without a warning and the study's
result differs from the undamaged one's); ``recomputed`` (the damaged file was computed
again, with a warning naming it, and the result is the undamaged one's); ``reused_same`` (it
was reused and the result is unchanged: a damage that changes nothing); ``errors_naming_file``
(warnings or errors naming the damaged file, or the folder for ``concurrent``).

    python benchmarks/_probe_calibration.py [--truncations 20 --flips 200 --seed 0]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel.experiments import calibrate as cal
from bayes_featsel.experiments import calibration_runs as runs_file

COLUMNS = ("tried", "crashes", "silent_wrong", "recomputed", "reused_same",
           "errors_naming_file")  # fmt: skip


def _fake_evaluate(calls: list) -> Callable:
    def evaluate(task_options, q_options, *, seed, sizes, executor=None):
        key = json.dumps([task_options, q_options, seed, sizes], sort_keys=True)
        calls.append(key)
        rng = np.random.default_rng(int(hashlib.sha256(key.encode()).hexdigest()[:12], 16))
        m = rng.uniform(-1, 1, len(runs_file.CLAIMS))
        m[1], m[4], m[9] = max(m[0], m[1]), max(m[3], m[4]), min(m[9], 0.05)
        m[10:] = rng.integers(0, 3, 2) / 2 - 0.8
        return xr.Dataset({"margin": ("claim", m), "holds": ("claim", m >= 0)},
                          coords={"claim": list(runs_file.CLAIMS)})  # fmt: skip

    return evaluate


def _root(path: Path) -> xr.Dataset:
    formats = {runs_file.FORMAT: runs_file.FORMAT_VERSION}
    return io.load_checked(path, formats).groups["/"].copy(deep=True)


def _forge(path: Path, ds: xr.Dataset) -> None:
    io.save_groups(path, {"/": ds}, format_name=runs_file.FORMAT,
                   format_version=runs_file.FORMAT_VERSION)  # fmt: skip


def _edits(root: xr.Dataset) -> list[tuple[str, Callable[[xr.Dataset], xr.Dataset]]]:
    """(name, edit) of every forged edit of the catalogue."""
    out = []

    def setter(name, i, value):
        def edit(ds):
            values = ds[name].values.copy()
            values[i] = value
            return ds.assign({name: ("claim", values)})

        return edit

    n = root.sizes["claim"]
    for i in range(n):
        for value in (99.0, -99.0, 51.0, np.nan, np.inf, -np.inf, 1e308):
            out.append((f"margin[{i}]={value}", setter("margin", i, value)))
            verdict = bool(value >= 0) if np.isfinite(value) else True
            out.append((f"margin[{i}]={value}, holds {verdict}",
                        lambda ds, i=i, v=value, h=verdict: setter("holds", i, h)(
                            setter("margin", i, v)(ds))))  # fmt: skip
        out.append((f"holds[{i}] inverted",
                    lambda ds, i=i: setter("holds", i, not bool(ds["holds"][i]))(ds)))

        def flip_text(ds, i=i):
            claims = ds["claim"].values.astype(str).tolist()
            text = claims[i]
            j = max(k for k, c in enumerate(text) if c.isalpha() and c.isascii())
            claims[i] = text[:j] + chr(ord(text[j]) ^ 1) + text[j + 1 :]
            return ds.assign_coords(claim=claims)

        out.append((f"claim[{i}] one bit", flip_text))
    out += [
        ("holds all inverted", lambda ds: ds.assign(holds=~ds["holds"])),
        ("claims reversed", lambda ds: ds.isel(claim=slice(None, None, -1))),
        ("first claim dropped", lambda ds: ds.isel(claim=slice(1, None))),
        ("last claim dropped", lambda ds: ds.isel(claim=slice(None, -1))),
        ("a claim repeated", lambda ds: ds.isel(claim=[0, *range(n)])),
        ("extra variable", lambda ds: ds.assign(extra=ds["margin"])),
        ("extra attribute", lambda ds: ds.assign_attrs(note="x")),
        ("no record", lambda ds: ds.drop_attrs()),
        ("margin float32", lambda ds: ds.assign(margin=ds["margin"].astype(np.float32))),
        ("holds int8", lambda ds: ds.assign(holds=ds["holds"].astype(np.int8))),
        ("holds float", lambda ds: ds.assign(holds=ds["holds"].astype(float))),
        ("margin as text", lambda ds: ds.assign(margin=ds["margin"].astype(str))),
        ("scale_factor", lambda ds: ds.assign(margin=ds["margin"].assign_attrs(scale_factor=2.0))),
        ("add_offset", lambda ds: ds.assign(margin=ds["margin"].assign_attrs(add_offset=1.0))),
        ("_FillValue", lambda ds: ds.assign(margin=ds["margin"].assign_attrs(_FillValue=0.0))),
        ("time units", lambda ds: ds.assign(margin=ds["margin"].assign_attrs(
            units="hours since 2000-01-01"))),
        ("record not JSON", lambda ds: ds.assign_attrs(evaluation="{")),
        ("record nested", lambda ds: ds.assign_attrs(evaluation="[" * 100 + "]" * 100)),
        ("record a list", lambda ds: ds.assign_attrs(evaluation="[]")),
        ("format_version 1", lambda ds: ds.assign_attrs(format_version=np.int64(1))),
        ("format other", lambda ds: ds.assign_attrs(format="bayes_featsel.run_online")),
    ]  # fmt: skip
    record = json.loads(root.attrs["evaluation"])
    for key, value in record.items():
        changed = dict(record)
        changed[key] = value + 1 if isinstance(value, int) else (
            "x" if isinstance(value, str) else ({} if value else {"a": 1}))  # fmt: skip
        text = json.dumps(changed, sort_keys=True)
        out.append((f"record {key}", lambda ds, t=text: ds.assign_attrs(evaluation=t)))
    return out


def probe(*, truncations: int = 20, flips: int = 200, seed: int = 0) -> list[dict]:
    """Run every trial; one row of :data:`COLUMNS` per kind (with ``kind``)."""
    rng = np.random.default_rng(seed)
    rows: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "study"
        calls: list = []
        cal.evaluate = _fake_evaluate(calls)
        base = cal.calibrate(size="quick", out=out).drop_attrs()
        folder = out / "calibration_runs"
        pristine = {p.name: p.read_bytes() for p in folder.glob("*.nc")}
        names = sorted(pristine)
        target = folder / next(n for n in names if "baseline" in n)

        def trial(kind: str, damage: Callable[[], None], path: Path = target) -> None:
            row = rows.setdefault(kind, dict.fromkeys(COLUMNS, 0))
            row["tried"] += 1
            for name, data in pristine.items():
                (folder / name).write_bytes(data)
            try:
                damage()
            except Exception as err:  # a damage the writer itself refuses: not a trial
                row["tried"] -= 1
                rows.setdefault("(not written)", dict.fromkeys(COLUMNS, 0))["tried"] += 1
                print(f"  {kind}: not written ({type(err).__name__}: {err})", file=sys.stderr)
                return
            before = len(calls)
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    ds = cal.calibrate(size="quick", out=out).drop_attrs()
            except Exception as err:
                row["crashes"] += 1
                print(f"  {kind}: crash {type(err).__name__}: {err}", file=sys.stderr)
                return
            notes = [str(w.message) for w in caught
                     if issubclass(w.category, runs_file.RecomputedWarning)]  # fmt: skip
            named = [m for m in notes if str(path) in m]
            row["errors_naming_file"] += bool(named)
            same = ds.identical(base)
            if named and same and len(calls) == before + 1:
                row["recomputed"] += 1
            elif not named and same:
                row["reused_same"] += 1
            else:
                row["silent_wrong"] += 1
                print(f"  {kind}: used ({notes})", file=sys.stderr)

        size = len(pristine[target.name])
        for n in np.linspace(0, size - 1, truncations).astype(int):
            trial("truncation", lambda n=n: target.write_bytes(pristine[target.name][:n]))
        for _ in range(flips):
            at, bit = int(rng.integers(size)), int(rng.integers(8))

            def flip(at=at, bit=bit):
                data = bytearray(pristine[target.name])
                data[at] ^= 1 << bit
                target.write_bytes(bytes(data))

            trial("flip", flip)
        root = _root(target)
        for _, edit in _edits(root):
            trial("edit", lambda edit=edit: _forge(target, edit(root.copy(deep=True))))
        for a in names:
            for b in names:
                if a != b:
                    trial("swap", lambda a=a, b=b: shutil.copyfile(folder / a, folder / b),
                          path=folder / b)
        trial("old_format", lambda: io.save_dataset(
            runs_file.read_evaluation(target, json.loads(root.attrs["evaluation"])), target))

        row = rows.setdefault("concurrent", dict.fromkeys(COLUMNS, 0))
        for name, data in pristine.items():
            (folder / name).write_bytes(data)
        with runs_file.study_lock(out, folder):
            row["tried"] += 1
            before = len(calls)
            try:
                cal.calibrate(size="quick", out=out)
                row["crashes"] += 1  # not refused
            except io.LockedError as err:
                row["errors_naming_file"] += str(out) in str(err)
                row["crashes"] += len(calls) != before  # refused, but after computing
    return [{"kind": k, **v} for k, v in rows.items()]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--truncations", type=int, default=20)
    parser.add_argument("--flips", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = probe(truncations=args.truncations, flips=args.flips, seed=args.seed)
    print("| kind | " + " | ".join(COLUMNS) + " |")
    print("|---|" + "---|" * len(COLUMNS))
    for row in rows:
        print(f"| {row['kind']} | " + " | ".join(str(row[c]) for c in COLUMNS) + " |")
    bad = sum(r["crashes"] + r["silent_wrong"] for r in rows)
    print("all clear" if bad == 0 else f"{bad} faults")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
