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

``--scores`` prints instead the table of every search score (BDeu's evidence backward; BDs,
qNML and fNML backward and stepwise) on the structural suite at its pinned sizes (20 seeds),
the redundant-sensor cases (exact, relabelled and 95 %-agreeing copy at 2 000 and 8 000
states) and three held-out generators (seeds 100-119: mixed cardinalities at 4 000, 8 000
and 16 000, a noiseless XOR at 2 000, 80 % random actions at 16 000): exact recovery (a
minimal set for the copies), the seeds whose inclusion probabilities are sharp and right,
and each search's time over one evidence leave-one-out pass (the table of
:func:`bayes_featsel.selection.rules.bayes`' Notes; ``--quick``: 3 seeds a case).

    python benchmarks/bench_selection.py --scores

``--wide`` measures the wide case (:func:`wide_policy`: 3 relevant features of 2-4 values
and 27 distractors of 2-6 values, 5 actions, 16 000 states, ``--seeds`` seeds): exact
recovery by ``rule="bayes"`` (the stepwise fNML search), the search alone and the BDeu
backward search, with each one's time over one evidence leave-one-out pass of the same
counts (median over seeds).

    python benchmarks/bench_selection.py --wide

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
from bayes_featsel.datasets import PLUGIN_BIAS_SEEDS, REDUNDANT, STRUCTURAL, synthetic_policy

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


# ------------------------------------------------------------------ every score, every case
#: Cardinalities of the held-out mixed-cardinality generator: 3 relevant features of 2, 4
#: and 6 values and 7 distractors of 2-10 values (``synthetic_policy``, 5 actions).
MIXED = {"r0": 2, "r1": 4, "r2": 6, "d0": 2, "d1": 3, "d2": 4, "d3": 5, "d4": 6, "d5": 8,
         "d6": 10}  # fmt: skip
#: The wide case: 3 relevant features of 2-4 values, 27 distractors of 2-6 values.
WIDE_RELEVANT = {"r0": 2, "r1": 3, "r2": 4}


def wide_policy(n_states: int, seed: int, noise: float = 0.5):
    """The wide case: 30 features (distractors' cardinalities drawn from the seed)."""
    rng = np.random.default_rng(seed)
    card = dict(WIDE_RELEVANT) | {f"d{i}": int(rng.integers(2, 7)) for i in range(27)}
    return _relevant(synthetic_policy(
        n_states, card, list(WIDE_RELEVANT), n_actions=5, noise=noise, ties=0.1, seed=rng
    ))


def _relevant(drawn, relevant=("r0", "r1", "r2")):
    obs, opt = drawn
    obs.attrs["relevant"] = list(relevant)
    return obs, opt


def suite_cases():
    """(label, seeds, draw(seed) -> (observations, optimal)) of the score table."""
    pinned = range(20)
    held = range(100, 120)
    cases = [
        ("many_valued 2k", pinned, lambda s: STRUCTURAL["many_valued"](seed=s)),
        ("fresh_noise 300x10", pinned, lambda s: STRUCTURAL["fresh_noise"](seed=s)),
        ("xor 2k", pinned, lambda s: STRUCTURAL["xor"](seed=s)),
        ("identifying 3k", pinned, lambda s: STRUCTURAL["identifying"](seed=s)),
        ("small_effect 8k", pinned, lambda s: STRUCTURAL["small_effect"](seed=s)),
        ("plugin_bias 16k", pinned, lambda s: STRUCTURAL["plugin_bias"](seed=s)),
    ]
    for name in REDUNDANT:
        for n in (2000, 8000):
            cases.append((f"{name} {n // 1000}k", pinned,
                          lambda s, name=name, n=n: STRUCTURAL[name](n, seed=s)))  # fmt: skip
    for n in (4000, 8000, 16000):
        cases.append((f"held: mixed {n // 1000}k", held, lambda s, n=n: _relevant(synthetic_policy(
            n, MIXED, ["r0", "r1", "r2"], n_actions=5, noise=0.5, ties=0.1, seed=s))))  # fmt: skip
    cases.append(("held: xor pure 2k", held, lambda s: STRUCTURAL["xor"](2000, noise=0.0, seed=s)))
    cases.append(("held: 80% random 16k", held,
                  lambda s: STRUCTURAL["plugin_bias"](16000, noise=0.8, seed=s)))  # fmt: skip
    return cases


def score_methods():
    """Label -> (score, direction) of the score table."""
    out = {"evidence backward (BDeu)": ("evidence", "backward")}
    for score in ("bds", "qnml", "fnml"):
        for direction in ("backward", "stepwise"):
            out[f"{score} {direction}"] = (score, direction)
    return out


def score_table(quick: bool = False) -> None:
    """Exact recovery (a minimal set for the copies) of every score on every case."""
    methods = score_methods()
    cases = suite_cases()
    hits, both, sharp, times = defaultdict(int), defaultdict(int), defaultdict(int), []
    t_start = time.perf_counter()
    for label, seeds, draw in cases:
        seeds = list(seeds)[:3] if quick else list(seeds)
        for seed in seeds:
            obs, opt = draw(seed)
            counts = bfs.count_actions(obs, opt, sparse=True)
            relevant = list(obs.attrs["relevant"])
            minimal = [list(m) for m in obs.attrs.get("minimal", [relevant])]
            t0 = time.perf_counter()
            bfs.feature_importance(counts, method="evidence")
            loo = time.perf_counter() - t0
            for name, (score, direction) in methods.items():
                t0 = time.perf_counter()
                path = bfs.search_features(counts, direction=direction, score=score)
                times.append((name, (time.perf_counter() - t0) / loo))
                got = list(path.attrs["selected"])
                hits[name, label] += got in minimal
                both[name, label] += set(got) == {"r0", "r0_copy", "r1"}
                p = path["inclusion"].values
                right = np.isin(path["feature"].values, relevant)
                sharp[name, label] += bool((p[right] >= 0.95).all() and (p[~right] <= 0.05).all())
        print(f"  ... {label} ({time.perf_counter() - t_start:.0f} s)", flush=True)
    n_seeds = {label: len(list(seeds)[:3] if quick else list(seeds)) for label, seeds, _ in cases}
    width = max(len(label) for label, _, _ in cases)
    print("\nexact recovery (a minimal set for the copies; 'b': seeds that kept both sensors)")
    print(f"{'case':{width}s}  " + "  ".join(f"{m:>14.14s}" for m in methods))
    for label, _, _ in cases:
        cells = []
        for m in methods:
            cell = f"{hits[m, label]}/{n_seeds[label]}"
            if label.startswith(("exact", "relabelled", "agreeing")) and both[m, label]:
                cell += f" b{both[m, label]}"
            cells.append(f"{cell:>14s}")
        print(f"{label:{width}s}  " + "  ".join(cells))
    print("\ninclusion >= 0.95 for every relevant and <= 0.05 for every other feature, seeds")
    for label, _, _ in cases[:6]:
        cells = "  ".join(f"{sharp[m, label]:>11d}/{n_seeds[label]:<2d}" for m in methods)
        print(f"{label:{width}s}  {cells}")
    ratio = defaultdict(list)
    for name, r in times:
        ratio[name].append(r)
    print("\nsearch time / one evidence leave-one-out pass (median over every case and seed):")
    print("  " + "  ".join(f"{m}: {np.median(ratio[m]):.1f}x" for m in methods))
    print(f"(total {time.perf_counter() - t_start:.0f} s)")


def wide_table(n_seeds: int = 20, n_states: int = 16000) -> None:
    """The wide case: recovery and time over one evidence leave-one-out pass, per seed."""
    runs = {
        "rule='bayes' (stepwise fNML)": lambda c: bfs.select_features(c, rule="bayes"),
        "search stepwise fnml": lambda c: bfs.search_features(
            c, direction="stepwise", score="fnml"
        ).attrs["selected"],
        "search backward evidence (BDeu)": lambda c: bfs.search_features(c).attrs["selected"],
    }
    hits, ratio, seconds = defaultdict(int), defaultdict(list), defaultdict(list)
    t_start = time.perf_counter()
    for seed in range(n_seeds):
        obs, opt = wide_policy(n_states, seed)
        counts = bfs.count_actions(obs, opt, sparse=True)
        t0 = time.perf_counter()
        bfs.feature_importance(counts, method="evidence")
        loo = time.perf_counter() - t0
        seconds["one evidence leave-one-out pass"].append(loo)
        for name, run in runs.items():
            t0 = time.perf_counter()
            got = run(counts)
            took = time.perf_counter() - t0
            hits[name] += list(got) == list(WIDE_RELEVANT)
            ratio[name].append(took / loo)
            seconds[name].append(took)
    print(
        f"wide case: {len(WIDE_RELEVANT)} relevant of 30 features, {n_states:,} states, "
        f"{n_seeds} seeds; exact recovery, and time as a multiple of one evidence "
        "leave-one-out pass over the same counts (median over seeds, measured in the same run)"
    )
    width = max(len(n) for n in seconds)
    print(f"  {'':{width}s}  {'recovery':>9s}  {'ratio':>7s}  {'seconds':>8s}")
    for name in seconds:
        rec = f"{hits[name]}/{n_seeds}" if name in runs else ""
        r = f"{np.median(ratio[name]):6.1f}x" if name in runs else ""
        print(f"  {name:{width}s}  {rec:>9s}  {r:>7s}  {np.median(seconds[name]):7.3f}s")
    print(f"(total {time.perf_counter() - t_start:.0f} s)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="plugin_bias", choices=list(STRUCTURAL))
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 16000, 64000])
    parser.add_argument("--seeds", type=int, default=len(PLUGIN_BIAS_SEEDS))
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--noise", type=float, default=None, help="the generator's default")
    parser.add_argument("--tasks", type=int, default=10, help="0: no predictive search")
    parser.add_argument("--plot", default=None, help="save a recovery-vs-size figure here")
    parser.add_argument("--scores", action="store_true", help="the score table instead")
    parser.add_argument("--quick", action="store_true", help="3 seeds a case (--scores)")
    parser.add_argument("--wide", action="store_true", help="the 30-feature case instead")
    args = parser.parse_args()
    if args.scores:
        return score_table(args.quick)
    if args.wide:
        return wide_table(args.seeds)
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
