"""Save and load time of a φ4 selector file and of a run_online checkpoint.

The selector is fitted on the optimal policies of ``--tasks`` factory tasks (default 30)
over the ten features (φ4: 4⁹·3 contexts × 6 actions, a dense 4.7 M-cell count tensor);
the run checkpoint is that of ``run_online(--run-tasks, features="phi4")``.  Each time is
the best of ``--repeat`` (this machine is shared and noisy).

The script uses the public API only (``save``, ``load``, ``OnlineRun.save`` and a
``run_online`` that resumes a finished checkpoint, which only loads it), so the same command
measures another tree of the package: ``PYTHONPATH=<that tree> python
benchmarks/bench_checkpoint.py``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import bayes_featsel as bfs
from bayes_featsel.domains import factory
from bayes_featsel.online import loop as online_loop
from bayes_featsel.online.selector import OnlineFeatureSelector


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def fitted_selector(n_tasks: int, seed: int) -> OnlineFeatureSelector:
    sel = OnlineFeatureSelector()
    for task in factory.sample_tasks(n_tasks, seed):
        sel.partial_fit(task.observations, bfs.solve_task(task).optimal())
    return sel


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tasks", type=int, default=30)
    parser.add_argument("--run-tasks", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"bayes_featsel from {Path(bfs.__file__).parent}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sel = fitted_selector(args.tasks, args.seed)
        path = tmp / "selector.nc"
        save = best_of(lambda: sel.save(path), args.repeat)
        load = best_of(lambda: OnlineFeatureSelector.load(path), args.repeat)
        back = OnlineFeatureSelector.load(path)
        assert back.counts_.equals(sel.counts_) and back.history_.equals(sel.history_)  # same
        cells = sel.counts_.size
        print(
            f"selector, {args.tasks} tasks, {cells:,} cells: save {save:.3f} s  "
            f"load {load:.3f} s  ({path.stat().st_size / 1e6:.2f} MB)"
        )

        ckpt = tmp / "run.nc"
        options = {"seed": args.seed, "features": "phi4", "episodes": 10, "checkpoint": ckpt}
        run = online_loop.run_online(args.run_tasks, **options)
        save = best_of(lambda: run.save(ckpt), args.repeat)
        # the run is finished: run_online only loads (verifies and validates) its checkpoint
        load = best_of(lambda: online_loop.run_online(args.run_tasks, **options), args.repeat)
        print(
            f"run_online checkpoint, {args.run_tasks} tasks: save {save:.3f} s  "
            f"load {load:.3f} s  ({ckpt.stat().st_size / 1e6:.2f} MB)"
        )


if __name__ == "__main__":
    main()
