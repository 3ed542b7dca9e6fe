"""Save and load time of a φ4 selector file and of a run_online checkpoint.

The selector is fitted on the optimal policies of ``--tasks`` factory tasks (default 30)
over the ten features (φ4: 4⁹·3 contexts × 6 actions, a dense 4.7 M-cell count tensor);
the run checkpoint is that of ``run_online(--run-tasks, features="phi4")``.  Each time is
the best of ``--repeat`` (this machine is shared and noisy).

The script uses only what both the old (format 1) and the new (format 2) code have, so the
same command measures both: for the old code, from a worktree of the previous commit,

    git worktree add /tmp/base_ckpt HEAD
    PYTHONPATH=/tmp/base_ckpt python benchmarks/bench_checkpoint.py
    git worktree remove /tmp/base_ckpt
    python benchmarks/bench_checkpoint.py
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from pathlib import Path

import h5py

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


def run_params(path: Path) -> dict:
    """The settings a checkpoint was written with (read with h5py: any format version)."""
    with h5py.File(path, "r") as fh:
        return json.loads(fh.attrs["run_params"])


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
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load = best_of(lambda: OnlineFeatureSelector.load(path), args.repeat)
            back = OnlineFeatureSelector.load(path)
        assert back.counts_.equals(sel.counts_) and back.history_.equals(sel.history_)  # same
        cells = sel.counts_.size
        print(
            f"selector, {args.tasks} tasks, {cells:,} cells: save {save:.3f} s  "
            f"load {load:.3f} s  ({path.stat().st_size / 1e6:.2f} MB)"
        )

        ckpt = tmp / "run.nc"
        run = online_loop.run_online(
            args.run_tasks, seed=args.seed, features="phi4", episodes=10, checkpoint=ckpt
        )
        params = run_params(ckpt)
        save = best_of(lambda: online_loop._save_checkpoint(ckpt, run, params), args.repeat)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load = best_of(lambda: online_loop._load_checkpoint(ckpt, params), args.repeat)
        print(
            f"run_online checkpoint, {args.run_tasks} tasks: save {save:.3f} s  "
            f"load {load:.3f} s  ({ckpt.stat().st_size / 1e6:.2f} MB)"
        )


if __name__ == "__main__":
    main()
