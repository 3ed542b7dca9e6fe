"""The pooled prior's fits against known truth, and their speed (issue 11's goals).

1. Data simulated from the two-level model (``--contexts`` contexts, known κ and m): the
   empirical-Bayes κ against the truth, and the NUTS posterior mean against empirical Bayes.
2. NUTS on a two-level model of 300 contexts × 6 actions: r̂, bulk ESS and the time of a fit
   after the first (compiled) one.
3. The empirical-Bayes fit of the chain ``[[], φ4]`` on the φ4 benchmark tensor of
   bench_core.py (≈ 20 000 observed contexts), best of 3, beside the time of summing the
   tensor to its observed contexts; and the default ``pooled_prior(counts)`` on it (no
   ``task`` dim: the evidence search's chain, empirical Bayes), best of 3.

    python benchmarks/check_pooled.py
"""

from __future__ import annotations

import argparse
import time
import warnings

import arviz as az
import numpy as np

import bayes_featsel as bfs
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.datasets import synthetic_counts
from bayes_featsel.pooled.model import KappaEdgeWarning


def simulate(n_contexts: int, kappa: float, m: np.ndarray, rng: np.random.Generator):
    totals = rng.integers(2, 30, n_contexts)
    theta = rng.dirichlet(kappa * m, size=n_contexts)
    n = np.array([rng.multinomial(t, p) for t, p in zip(totals, theta, strict=True)])
    codes = np.arange(n_contexts)[:, None]
    values = {"context": list(range(n_contexts))}
    return SparseCounts(codes, n, values, [f"a{i}" for i in range(len(m))])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--contexts", type=int, default=2000)
    ap.add_argument("--kappa", type=float, default=8.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    m = rng.dirichlet(np.full(6, 3.0))
    counts = simulate(args.contexts, args.kappa, m, rng)
    one_level = {"chain": [[], ["context"]]}
    eb = bfs.pooled_prior(counts, **one_level, fit="empirical_bayes")
    k_eb = float(eb.kappa[0])
    print(f"1. {args.contexts} contexts, true κ {args.kappa}: empirical Bayes κ {k_eb:.3f} "
          f"({100 * (k_eb / args.kappa - 1):+.1f} %), max |m − m_true| "
          f"{np.abs(eb.m.values - m).max():.4f}")  # fmt: skip
    t0 = time.perf_counter()
    nuts = bfs.pooled_prior(counts, **one_level, fit="nuts", draws=1000, chains=2, seed=1)
    first = time.perf_counter() - t0
    k_nuts = float(nuts.kappa[0])
    print(f"   NUTS posterior mean κ {k_nuts:.3f} ({100 * (k_nuts / k_eb - 1):+.1f} % of "
          f"empirical Bayes), first fit {first:.1f} s (compiles)")  # fmt: skip

    small = simulate(300, args.kappa, m, rng)
    t0 = time.perf_counter()
    fit = bfs.pooled_prior(small, **one_level, fit="nuts", draws=1000, chains=2, seed=2)
    dt = time.perf_counter() - t0
    summary = az.summary(fit.idata, var_names=["kappa_1"])
    rhat, ess = float(summary["r_hat"].iloc[0]), float(summary["ess_bulk"].iloc[0])
    print(f"2. 300 contexts x 6 actions, NUTS after compile: {dt:.1f} s, r_hat "
          f"{rhat:.3f}, bulk ESS {ess:.0f}, "
          f"κ {float(fit.kappa[0]):.3f} (true {args.kappa})")  # fmt: skip

    phi4 = {f"Pos{y}{x}": 4 for y in "UMD" for x in "LMR"} | {"Items": 3}
    dense = synthetic_counts(20_000, phi4, ["PosUM", "PosML", "PosMR", "PosDM"], n_actions=6,
                             seed=0)  # fmt: skip
    sparse = SparseCounts.from_dataarray(dense)
    times, default_times = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        with warnings.catch_warnings():  # the one-level κ is at the upper edge here
            warnings.simplefilter("ignore", KappaEdgeWarning)
            one = bfs.pooled_prior(sparse, chain=[[], list(phi4)], fit="empirical_bayes")
        times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        default = bfs.pooled_prior(sparse)
        default_times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    SparseCounts.from_dataarray(dense)
    base = time.perf_counter() - t0
    print(f"3. φ4 benchmark ({sparse.n_observed:,} observed contexts): empirical Bayes "
          f"{min(times):.3f} s (best of 3); baseline dense→sparse {base:.3f} s, ratio "
          f"{min(times) / base:.2f}; κ {float(one.kappa[0]):.3g}, edge "
          f"{one.attrs['edges'][0]}")  # fmt: skip
    print(f"   default pooled_prior(counts): {min(default_times):.3f} s (best of 3), chain of "
          f"{len(default.chain) - 1} levels, dropped {len(default.attrs['dropped'])}")  # fmt: skip


if __name__ == "__main__":
    main()
