"""Exact recovery of the relevant features: the paper's rule against evidence and searches.

On a structural generator of :mod:`bayes_featsel.datasets` (default: the pinned
``plugin_bias`` case, 3 relevant features of 2-3 values among 7 distractors of 4-5 values, 5
actions, seeds ``PLUGIN_BIAS_SEEDS``), for each data size and seed, counts the states
(sparse) and asks each method for a feature set; a method scores when its set is exactly the
relevant one.  Methods:

- ``mean``: the paper's ``select_features(rule="mean")`` (Algorithm 2, plug-in Δ_f);
- ``evidence a0``: ``select_features(rule="evidence", prior=a0)`` (each feature alone against
  the full set);
- ``search evidence <direction> a0``: ``search_features(score="evidence")``, anchor "move";
- ``search evidence backward, anchor=counts``: α⁰ anchored at the full set (one log evidence
  per set; its equivalent sample size grows with ∏K_f);
- ``search predictive backward``: the states split into ``--tasks`` tasks (a ``task`` dim),
  ``search_features(score="predictive", task_states=...)`` (leave one task out, ties exact).

Prints a table of recovery rates (k of n seeds) and, per method, the mean time per call and
its ratio to the paper's rule timed in the same run (the ratio is what is compared between
runs: this machine is shared and noisy).  ``--plot PATH`` saves a seaborn figure of recovery
against size.

    python benchmarks/bench_selection.py [--case plugin_bias] [--sizes 1000 4000 16000 64000]
        [--seeds 20] [--first-seed 0] [--noise 0.6] [--tasks 10] [--plot recovery.png]

``--first-seed`` and ``--noise`` give held-out checks on other generators of the same kind
(the pinned case is the default noise and ``PLUGIN_BIAS_SEEDS``).

Measured here (shared 2-core machine, the default run, 359 s in all): exact recovery over
the 20 pinned seeds at 1 000 / 4 000 / 16 000 / 64 000 observations — ``mean`` 0/0/0/0,
``evidence`` (α⁰ 0.5 and 1) 0/0/0/0, every evidence search (backward and forward, α⁰ 0.5 and
1, anchor "move") 20/20/20/20, the backward search anchored at the counts 2/4/7/9, the
backward predictive search over 10 tasks 17/20/20/20.  Held out, at 16 000 (``--tasks 0``):
seeds 100-119 with noise 0.5 and seeds 200-219 with noise 0.7 give ``mean`` 0/20 and 0/20,
``evidence`` 0/20 and 0/20, every "move" evidence search 20/20 and 20/20, anchor "counts"
5/20 and 3/20.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

import bayes_featsel as bfs
from bayes_featsel.datasets import PLUGIN_BIAS_SEEDS, STRUCTURAL

BASELINE = "mean"


def methods(with_tasks: bool):
    """Method name → function of (counts without task dim, counts with task dim) → set."""
    out = {
        "mean": lambda c, t: bfs.select_features(c),
        "evidence a0=0.5": lambda c, t: bfs.select_features(c, rule="evidence", prior=0.5),
        "evidence a0=1": lambda c, t: bfs.select_features(c, rule="evidence", prior=1.0),
    }
    for direction in ("backward", "forward"):
        for a0 in (0.5, 1.0):
            out[f"search evidence {direction} a0={a0:g}"] = lambda c, t, d=direction, a=a0: (
                bfs.search_features(c, direction=d, prior=a)
            )
    out["search evidence backward a0=0.5 anchor=counts"] = lambda c, t: bfs.search_features(
        c, anchor="counts"
    )
    if with_tasks:
        out["search predictive backward (tasks)"] = lambda c, t: bfs.search_features(
            t[0], score="predictive", task_states=t[1]
        )
    return out


def selected(result) -> list:
    return list(result.attrs["selected"]) if hasattr(result, "attrs") else list(result)


def counts_for(case: str, n_states: int, seed: int, n_tasks: int, options: dict):
    """Sparse counts of one draw; the same states split into n_tasks tasks, and their states."""
    obs, opt = STRUCTURAL[case](n_states=n_states, seed=seed, **options)
    relevant = list(obs.attrs["relevant"])
    counts = bfs.count_actions(obs, opt, sparse=True)
    if not n_tasks:
        return counts, None, relevant
    per_task, states = None, {}
    for k, chunk in enumerate(np.array_split(np.arange(obs.sizes["state"]), n_tasks)):
        states[k] = (obs.isel(state=chunk), opt.isel(state=chunk))
        per_task = bfs.count_actions(*states[k], counts=per_task, task=k, sparse=True)
    return counts, (per_task, states), relevant


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="plugin_bias", choices=list(STRUCTURAL))
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000, 64000])
    parser.add_argument("--seeds", type=int, default=len(PLUGIN_BIAS_SEEDS))
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--noise", type=float, default=None, help="the generator's default")
    parser.add_argument("--tasks", type=int, default=10, help="0: no predictive search")
    parser.add_argument("--plot", default=None, help="save a recovery-vs-size figure here")
    args = parser.parse_args()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    pinned = args.case == "plugin_bias" and args.noise is None and seeds == [*PLUGIN_BIAS_SEEDS]
    options = {} if args.noise is None else {"noise": args.noise}
    table = methods(bool(args.tasks))
    hits = defaultdict(int)
    times = defaultdict(list)
    t_start = time.perf_counter()
    for n in args.sizes:
        for seed in seeds:
            counts, tasks, relevant = counts_for(args.case, n, seed, args.tasks, options)
            for name, fn in table.items():
                t0 = time.perf_counter()
                got = selected(fn(counts, tasks))
                times[name, n].append(time.perf_counter() - t0)
                hits[name, n] += got == relevant
    total = time.perf_counter() - t_start

    label = f"{args.case!r}{' (pinned)' if pinned else ''}"
    label += f", noise {args.noise}" if options else ""
    print(
        f"case {label}: exact recovery of the relevant set over {len(seeds)} seeds "
        f"(seeds {seeds[0]}..{seeds[-1]}); time per call, and its ratio to rule='mean'"
    )
    width = max(len(m) for m in table)
    head = "".join(f"{n:>10,}" for n in args.sizes)
    print(f"{'method':{width}s}  {head}   {'time/call':>10s} {'ratio':>7s}")
    base = np.mean([t for n in args.sizes for t in times[BASELINE, n]])
    rows = []
    for name in table:
        rates = "".join(f"{hits[name, n]:>7d}/{len(seeds):<2d}" for n in args.sizes)
        t = np.mean([t for n in args.sizes for t in times[name, n]])
        print(f"{name:{width}s}  {rates}   {t:9.4f}s {t / base:6.1f}x")
        rows += [(name, n, hits[name, n] / len(seeds)) for n in args.sizes]
    split = f"; '(tasks)': the states split into {args.tasks} tasks" if args.tasks else ""
    print(f"(total {total:.0f} s{split})")
    if args.plot:
        plot(rows, args.plot, args.case, len(seeds))


def plot(rows, path, case, n_seeds):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd
    import seaborn as sns

    data = pd.DataFrame(rows, columns=["method", "observations", "recovery"])
    fig, ax = plt.subplots(figsize=(8, 4.5))
    sns.lineplot(
        data=data, x="observations", y="recovery", hue="method", style="method", markers=True,
        ax=ax,
    )  # fmt: skip
    ax.set_xscale("log")
    ax.set_ylim(-0.03, 1.03)
    ax.set_ylabel(f"exact recovery (share of {n_seeds} seeds)")
    ax.set_title(f"datasets.{case}: relevant set recovered exactly")
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"saved {path}")


if __name__ == "__main__":
    main()
