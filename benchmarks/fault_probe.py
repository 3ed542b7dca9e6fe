"""The fault probes of issue 10 at full size, as one table (a script, not a test).

Each probe feeds the library damaged or hostile input and counts what happened:

- checkpoints: truncated at 20 offsets, 150 single-byte flips, 100 edited checkpoints;
- count tensors: 1 000 random tensors (odd dtypes, huge, NaN, negative, duplicate labels);
- layouts: 500 fuzzed layout texts;
- PooledPrior, SparseCounts and figure files (``figN.nc``): truncated at 20 offsets, 200 bit
  flips each, every edit of a catalogue (raw, signed and bare: CF attributes, other dtypes,
  dims or labels, unknown parts, nested JSON, ...), devices, a FIFO and a directory
  (``_probe_files.py``; an exception that is not the library's is a crash there, and a
  forged but consistent file is not counted as silently wrong).
- the calibration's resume: an evaluation file truncated at 20 offsets, 200 bit flips,
  forged edits with a valid header, swapped files, the old format and a concurrent study
  (``_probe_calibration.py``; a file used although damaged is silently wrong there).
- worker kills: ``reproduce fig2`` with one worker process killed, or stopped under
  ``--run-timeout``, in the local pool and on a real dask cluster, once some runs are kept
  (``_probe_workers.py``; 3 trials per kind, 1 with ``--quick``): a run kept before the
  fault and gone after it is lost; a resumed ``fig2.nc`` that is not the reference's is
  silently wrong;
- the collector: masks refilled in one buffer, runs too large for the memory budget,
  episodes that never end, labels equal in Python but of other kinds in either order
  (``_probe_collector.py``; 40 trials of each kind but the endless ones, 10).

A *crash* is a process killed by a signal or an exception that is not the library's own
``ValueError``/``TypeError``/``OSError`` family (for the worker kills: another exit status, a
traceback, or a process left behind); a *hang* is a trial with no answer in its time;
*silent wrong* is input that was accepted and gave a wrong result (NaN, a resume that
diverges, a layout that does not round-trip); *lost* is finished work that a failed write
or a dead worker lost.  The goal is zero in all four columns.

    python benchmarks/fault_probe.py [--seed 0] [--quick]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

#: ``named``: errors naming the file, argument or position (where a probe refuses input);
#: for the worker kills and the collector, the trials with the expected outcome.
COLUMNS = ("kind", "tried", "crashes", "hangs", "silent_wrong", "lost_progress", "named")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="a tenth of the sizes")
    args = parser.parse_args()
    scale = 10 if args.quick else 1

    import _probe_calibration
    import _probe_checkpoints
    import _probe_collector
    import _probe_files
    import _probe_inputs
    import _probe_layouts
    import _probe_workers

    def files() -> list[dict]:
        rows = _probe_files.probe(truncations=max(2, 20 // scale), flips=200 // scale,
                                  seed=args.seed)  # fmt: skip
        return [{"kind": f"{r['surface']} {r['kind']}", "tried": r["tried"],
                 "crashes": r["unclean"], "hangs": r["hangs"],
                 "silent_wrong": r["silent_wrong"], "errors_naming_file": r["refused"]}
                for r in rows]  # fmt: skip

    def workers() -> list[dict]:
        rows = _probe_workers.probe(trials=3 if scale == 1 else 1, seed=args.seed)
        return [{"kind": f"workers: {r['kind']}", "tried": r["tried"], "crashes": r["crashes"],
                 "hangs": r["hangs"], "silent_wrong": r["silent_wrong"],
                 "lost_progress": r["lost_runs"], "ok": r["ok"]} for r in rows]  # fmt: skip

    def collector() -> list[dict]:
        rows = _probe_collector.probe(trials=40 // scale, seed=args.seed)
        return [{"kind": f"collector: {r['kind']}", "tried": r["tried"],
                 "crashes": r["unclean"], "hangs": r["hangs"],
                 "silent_wrong": r["silent_wrong"], "ok": r["ok"]} for r in rows]  # fmt: skip

    rows: list[dict] = []
    timings: list[tuple[str, float]] = []
    for name, run in (
        ("checkpoints", lambda: _probe_checkpoints.probe(
            truncations=max(2, 20 // scale), flips=150 // scale, edits=100 // scale,
            seed=args.seed)),
        ("count tensors", lambda: _probe_inputs.probe(tensors=1000 // scale, seed=args.seed)),
        ("layouts", lambda: _probe_layouts.probe(layouts=500 // scale, seed=args.seed)),
        ("files", files),
        ("calibration", lambda: [
            {**r, "kind": f"calibration {r['kind']}"}
            for r in _probe_calibration.probe(truncations=max(2, 20 // scale),
                                              flips=200 // scale, seed=args.seed)]),
        ("workers", workers),
        ("collector", collector),
    ):  # fmt: skip
        t0 = time.perf_counter()
        rows += run()
        timings.append((name, time.perf_counter() - t0))

    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for row in rows:
        named = row.get("errors_naming_file", row.get("errors_naming_argument",
                                                     row.get("errors_naming_position",
                                                             row.get("ok", ""))))
        cells = [row["kind"], row["tried"], row["crashes"], row.get("hangs", 0),
                 row["silent_wrong"], row.get("lost_progress", 0), named]  # fmt: skip
        print("| " + " | ".join(str(c) for c in cells) + " |")
    print()
    for name, seconds in timings:
        print(f"{name}: {seconds:.1f} s")
    bad = sum(r["crashes"] + r.get("hangs", 0) + r["silent_wrong"] + r.get("lost_progress", 0)
              for r in rows)  # fmt: skip
    print("all clear" if bad == 0 else f"{bad} faults")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
