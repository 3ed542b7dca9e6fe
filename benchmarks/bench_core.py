"""Algorithm 2 on a count tensor the size of the paper's φ4 (4⁹·3 contexts × 6 actions).

Prints each absolute time and its ratio against a dense-numpy baseline run in the same
process (the ratio is what is compared between runs: this machine is shared and noisy).

    python benchmarks/bench_core.py [--draws 1000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.special import xlogy

import bayes_featsel as bfs
from bayes_featsel.datasets import synthetic_counts

PHI4 = {f"Pos{y}{x}": 4 for y in "UMD" for x in "LMR"} | {"Items": 3}


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def dense_plugin(values):
    """Baseline: Algorithm 2 on the dense array, one numpy sum per feature."""

    def h(a):
        m = a.sum(-1)
        return (xlogy(m, m).sum() - xlogy(a, a).sum()) / m.sum()

    full = h(values)
    delta = np.array([h(values.sum(axis=f)) for f in range(values.ndim - 1)]) - full
    return delta / np.log(2)  # bits


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--draws", type=int, default=1000)
    parser.add_argument("--states", type=int, default=20_000)
    args = parser.parse_args()
    counts = synthetic_counts(
        args.states, PHI4, ["PosUM", "PosML", "PosMR", "PosDM"], n_actions=6, seed=0
    )
    observed = int((counts.sum("action") > 0).sum())
    print(f"counts: {counts.size:,} cells, {observed:,} observed contexts")
    base, ref = best_of(lambda: dense_plugin(counts.values))
    print(f"{'dense numpy plug-in (baseline)':42s} {base:8.4f} s   1.00x")
    rows = [
        ("plug-in (method='plugin')", lambda: bfs.feature_importance(counts)),
        (
            "posterior closed form, model (b) (draws=0)",
            lambda: bfs.feature_importance(counts, method="posterior"),
        ),
        ("evidence", lambda: bfs.feature_importance(counts, method="evidence")),
        ("select_features(rule='mean')", lambda: bfs.select_features(counts)),
    ]
    for name, fn in rows:
        t, out = best_of(fn)
        print(f"{name:42s} {t:8.4f} s   {t / base:5.2f}x")
        if name.startswith("plug-in"):
            assert np.allclose(out["delta"].values, ref, atol=1e-12), (
                "plug-in differs from baseline"
            )
    if args.draws:
        bfs.feature_importance(counts, method="posterior", draws=2, seed=0)  # compile
        t0 = time.perf_counter()
        post = bfs.feature_importance(counts, method="posterior", draws=args.draws, seed=0)
        t = time.perf_counter() - t0
        print(f"{f'posterior, {args.draws} model-(b) draws':42s} {t:8.4f} s   {t / base:5.1f}x")
        # the closed forms against the draws of the same model (an independent code path)
        d = post["delta_draws"].values[0]
        se = d.std(axis=0, ddof=1) / np.sqrt(len(d))
        z = np.abs(post["delta"].values - d.mean(axis=0)) / se
        ratio = post["delta_sd"].values / d.std(axis=0, ddof=1)
        print(
            f"closed form vs draws: |mean diff| ≤ {z.max():.2f} MC se; sd ratio "
            f"{ratio.min():.4f}..{ratio.max():.4f} (MC relative se of an sd ≈ "
            f"{1 / np.sqrt(2 * len(d)):.3f}); min draw {d.min():.4g} bits"
        )


if __name__ == "__main__":
    main()
