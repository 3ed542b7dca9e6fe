"""The closed-form posterior of Δ_f (model (b)) against an independent Monte Carlo of the model.

Model (b) makes the coarse contexts independent Dirichlets, so Var[Δ_f] = Σ_c w_c² Var[I_c]
and E[Δ_f] = Σ_c w_c E[I_c].  For each feature, every distinct context (its count matrix,
the same up to a permutation of values and, with equal α⁰, of actions) is drawn here with
numpy's Gamma sampler, ``--draws`` times, and the context moments are summed with their
weights; the result is compared with ``feature_importance(method="posterior")`` (mean in
Monte Carlo standard errors, sd as a ratio).  Tables: the φ4-sized benchmark of
``bench_core.py`` (19 754 thin contexts), and the factory domain's φ2, φ3 and φ4 counted
over 30 tasks.

    python benchmarks/check_posterior_mc.py [--draws 100000] [--tasks 30]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.special import xlogy

import bayes_featsel as bfs
from bayes_featsel.counts._table import prepare
from bayes_featsel.datasets import synthetic_counts
from bayes_featsel.domains import factory
from bayes_featsel.selection._delta import partitions

PHI4 = {f"Pos{y}{x}": 4 for y in "UMD" for x in "LMR"} | {"Items": 3}


def context_mc(rows: np.ndarray, n_values: int, a0: float, n: int, rng) -> tuple[float, float]:
    """Mean and variance of I_c over ``n`` numpy draws of one context's Dirichlet."""
    beta = np.vstack([rows + a0, np.full((n_values - len(rows), rows.shape[1]), a0)])
    out = np.empty(n)
    chunk = max(1, 2_000_000 // beta.size)
    for lo in range(0, n, chunk):
        m = min(chunk, n - lo)
        p = rng.gamma(beta, size=(m, *beta.shape))
        p /= p.sum(axis=(1, 2), keepdims=True)
        r, c = p.sum(axis=2), p.sum(axis=1)
        cells = xlogy(p, p).sum(axis=(1, 2))
        out[lo : lo + m] = cells - xlogy(r, r).sum(1) - xlogy(c, c).sum(1)
    return out.mean(), out.var(ddof=1)


def check(name: str, counts, a0: float, n: int, seed: int) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    imp = bfs.feature_importance(counts, method="posterior", prior=a0, base=np.e)
    c, features, table = prepare(counts)
    worst_z, worst_ratio = 0.0, 1.0
    for j, part in enumerate(partitions(c, table, features)):
        w = part.weights
        cache: dict[tuple, tuple[float, float]] = {}
        weight: dict[tuple, float] = {}
        mean = var = 0.0
        for g in range(len(part.starts) - 1):
            rows = part.rows[part.starts[g] : part.starts[g + 1]]
            # the matrix after sorting its rows, then its columns: a permutation of it, so
            # equal keys have equal distributions of I_c (α⁰ is the same for every action)
            m = rows[np.lexsort(rows.T[::-1])]
            m = m[:, np.lexsort(m[::-1])]
            key = (m.shape, m.tobytes())
            if key not in cache:
                cache[key] = context_mc(rows, part.n_values, a0, n, rng)
                weight[key] = 0.0
            m, v = cache[key]
            mean += w[g] * m
            var += w[g] ** 2 * v
            weight[key] += w[g]
        # contexts sharing a key share their draws: the MC error of the mean adds up per key
        se2 = sum(weight[k] ** 2 * cache[k][1] / n for k in cache)
        z = abs(float(imp["delta"][j]) - mean) / np.sqrt(se2)
        ratio = float(imp["delta_sd"][j]) / np.sqrt(var)
        worst_z = max(worst_z, z)
        worst_ratio = ratio if abs(ratio - 1) > abs(worst_ratio - 1) else worst_ratio
    print(
        f"{name:38s} {len(features):2d} features: |mean − MC| ≤ {worst_z:4.2f} se, "
        f"worst sd ratio {worst_ratio:.4f}  ({time.perf_counter() - t0:.0f} s)"
    )
    return worst_z, worst_ratio


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--draws", type=int, default=100_000)
    parser.add_argument("--tasks", type=int, default=30)
    args = parser.parse_args()
    results = []
    bench = synthetic_counts(20_000, PHI4, ["PosUM", "PosML", "PosMR", "PosDM"], n_actions=6,
                             seed=0)  # fmt: skip
    results.append(check("φ4 benchmark (20 000 states)", bench, 0.5, args.draws, 1))
    tasks = factory.sample_tasks(args.tasks, 0)
    for fs in ("phi2", "phi3", "phi4"):
        counts = bfs.policy_counts(tasks, fs)
        results.append(check(f"factory {fs}, {args.tasks} tasks", counts, 0.5, args.draws, 2))
    z = max(r[0] for r in results)
    ratio = max((r[1] for r in results), key=lambda x: abs(x - 1))
    print(f"worst case: mean {z:.2f} MC se, sd ratio {ratio:.4f} (MC relative se of an sd "
          f"≈ {1 / np.sqrt(2 * args.draws):.4f})")  # fmt: skip


if __name__ == "__main__":
    main()
