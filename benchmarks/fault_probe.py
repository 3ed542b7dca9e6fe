"""The fault probes of issue 10 at full size, as one table (a script, not a test).

Each probe feeds the library damaged or hostile input and counts what happened:

- checkpoints: truncated at 20 offsets, 150 single-byte flips, 100 edited checkpoints;
- count tensors: 1 000 random tensors (odd dtypes, huge, NaN, negative, duplicate labels);
- layouts: 500 fuzzed layout texts;
- PooledPrior and SparseCounts files: truncated at 20 offsets, 200 bit flips each, every edit
  of a catalogue (raw, signed and bare), devices, a FIFO and a directory
  (``_probe_files.py``; a hang or an exception that is not the library's is a crash there,
  and a forged but consistent file is not counted as silently wrong).
- the calibration's resume: an evaluation file truncated at 20 offsets, 200 bit flips,
  forged edits with a valid header, swapped files, the old format and a concurrent study
  (``_probe_calibration.py``; a file used although damaged is silently wrong there).

A *crash* is a process killed by a signal or an exception that is not the library's own
``ValueError``/``TypeError``/``OSError`` family; *silent wrong* is input that was accepted and
gave a wrong result (NaN, a resume that diverges, a layout that does not round-trip); *lost*
is finished work that a failed write lost.  The goal is zero in all three columns.

    python benchmarks/fault_probe.py [--seed 0] [--quick]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

COLUMNS = ("kind", "tried", "crashes", "silent_wrong", "lost_progress", "named")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="a tenth of the sizes")
    args = parser.parse_args()
    scale = 10 if args.quick else 1

    import _probe_calibration
    import _probe_checkpoints
    import _probe_files
    import _probe_inputs
    import _probe_layouts

    def files() -> list[dict]:
        rows = _probe_files.probe(truncations=max(2, 20 // scale), flips=200 // scale,
                                  seed=args.seed)  # fmt: skip
        return [{"kind": f"{r['surface']} {r['kind']}", "tried": r["tried"],
                 "crashes": r["unclean"] + r["hangs"], "silent_wrong": r["silent_wrong"],
                 "errors_naming_file": r["refused"]} for r in rows]  # fmt: skip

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
    ):  # fmt: skip
        t0 = time.perf_counter()
        rows += run()
        timings.append((name, time.perf_counter() - t0))

    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for row in rows:
        named = row.get("errors_naming_file", row.get("errors_naming_argument",
                                                     row.get("errors_naming_position", "")))
        cells = [row["kind"], row["tried"], row["crashes"], row["silent_wrong"],
                 row.get("lost_progress", 0), named]  # fmt: skip
        print("| " + " | ".join(str(c) for c in cells) + " |")
    print()
    for name, seconds in timings:
        print(f"{name}: {seconds:.1f} s")
    bad = sum(r["crashes"] + r["silent_wrong"] + r.get("lost_progress", 0) for r in rows)
    print("all clear" if bad == 0 else f"{bad} faults")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
