"""The hierarchical Δ_f (``method="hierarchical"``, model (c)) against issue 19's goals 1-3, 6.

    python benchmarks/bench_hierarchical.py --part readme|structural|heldout|robust|speed
        [--seeds 20] [--first-seed 100] [--sizes 4000 16000]

- ``readme``: the README's example (800 states), every method's mean ± sd in bits.
- ``structural``: every ``datasets.STRUCTURAL`` case at the sizes the suite pins, seeds 0, 1:
  whether every relevant feature's mean is above every irrelevant one's ("ok"), and the
  largest lower HDI end of an irrelevant feature (shrinkage: ≤ 0.01 bits).
- ``heldout``: the held-out generators (mixed cardinalities ``plugin_bias`` at each size,
  a pure XOR at 2 000): the share of seeds ranked right, for the leave-one-out from the full
  set (``given=None``) and conditioned on the set ``rule="bayes"`` keeps (``given="bayes"``).
- ``robust``: the hyperprior's scale s × 0.1 and × 10: the ranking, and the largest relative
  move of a relevant feature's mean and of any mean.
- ``speed``: the φ4 benchmark tensor (as ``bench_core.py``): mean and sd, then 1 000 draws,
  each with its ratio to model (b)'s mean and sd measured in the same run; dense against
  sparse counts.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import bayes_featsel as bfs
from bayes_featsel.datasets import STRUCTURAL, plugin_bias, synthetic_policy, xor_features


def ranked_right(imp, relevant) -> bool:
    """Every relevant feature's mean above every irrelevant one's."""
    d = imp["delta"].to_series()
    irrelevant = [f for f in d.index if f not in relevant]
    return bool(d[list(relevant)].min() > d[irrelevant].max()) if irrelevant else True


def readme_counts():
    cards = {"north": 4, "east": 4, "here": 4, "items": 3, "noise": 12}
    obs, opt = synthetic_policy(800, cards, relevant=["north", "east"], n_actions=6,
                                noise=0.15, ties=0.1, seed=0)  # fmt: skip
    return bfs.count_actions(obs, opt), ["north", "east"]


def part_readme(args) -> None:
    counts, relevant = readme_counts()
    print("README example (800 states): mean ± sd in bits; ok = relevant ranked first")
    for label, kw in (
        ("plug-in", {}),
        ("posterior, model (b), α⁰ 0.5", {"method": "posterior"}),
        ("hierarchical, model (c)", {"method": "hierarchical", "draws": 1000, "seed": 1}),
    ):
        t0 = time.perf_counter()
        imp = bfs.feature_importance(counts, **kw)
        took = time.perf_counter() - t0
        cells = "  ".join(
            f"{f} {m:.4f}" + (f"±{s:.4f}" if "delta_sd" in imp else "")
            for f, m, s in zip(imp.feature.values, imp["delta"].values,
                               imp.get("delta_sd", imp["delta"]).values, strict=True)
        )  # fmt: skip
        print(f"  {label:32s} ok={ranked_right(imp, relevant)!s:5s} {cells}  ({took:.1f} s)")
        if "log_kappa" in imp:
            print(f"  {'':32s} E[log κ_f] {np.round(imp['log_kappa'].values, 2).tolist()}; "
                  f"lower HDI ends {np.round(imp['delta_hdi'].sel(hdi='lower').values, 4)}")


def part_structural(args) -> None:
    print("STRUCTURAL cases, seeds 0 and 1: ok, max lower HDI end of an irrelevant feature")
    for name, make in STRUCTURAL.items():
        for seed in (0, 1):
            obs, opt = make(seed=seed)
            counts = bfs.count_actions(obs, opt, sparse=True)
            relevant = list(obs.attrs["relevant"])
            t0 = time.perf_counter()
            imp = bfs.feature_importance(counts, method="hierarchical", draws=200, seed=seed)
            took = time.perf_counter() - t0
            lower = imp["delta_hdi"].sel(hdi="lower").to_series()
            worst = lower.drop(relevant).max() if len(lower) > len(relevant) else 0.0
            print(f"  {name:14s} seed {seed} ({obs.sizes['state']:5d} states): "
                  f"ok={ranked_right(imp, relevant)!s:5s} max irrelevant HDI lower "
                  f"{worst:.4f} bits  ({took:.1f} s)", flush=True)  # fmt: skip


def part_heldout(args) -> None:
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    cases = [(f"plugin_bias {n}", lambda s, n=n: plugin_bias(n, seed=s)) for n in args.sizes]
    cases.append(("xor 2000", lambda s: xor_features(2000, seed=s)))
    print(f"held-out generators, seeds {seeds[0]}..{seeds[-1]}: share ranked right")
    for label, make in cases:
        hits = {"given=None": 0, "given='bayes'": 0}
        times = {k: 0.0 for k in hits}
        for s in seeds:
            obs, opt = make(s)
            counts = bfs.count_actions(obs, opt, sparse=True)
            relevant = list(obs.attrs["relevant"])
            for key, given in (("given=None", None), ("given='bayes'", "bayes")):
                t0 = time.perf_counter()
                imp = bfs.feature_importance(counts, method="hierarchical", given=given)
                times[key] += time.perf_counter() - t0
                hits[key] += ranked_right(imp, relevant)
        n = len(seeds)
        line = "  ".join(f"{k} {v}/{n} ({100 * v / n:.0f} %, {times[k] / n:.1f} s each)"
                         for k, v in hits.items())  # fmt: skip
        print(f"  {label:18s} {line}", flush=True)


def part_robust(args) -> None:
    cases = [("README", *readme_counts())]
    for name in ("many_valued", "xor", "small_effect", "identifying"):
        obs, opt = STRUCTURAL[name](seed=1)
        cases.append((name, bfs.count_actions(obs, opt, sparse=True), list(obs.attrs["relevant"])))
    print("hyperprior scale s × 0.1 and × 10 (s = |A|): ranking kept, largest relative move")
    for label, counts, relevant in cases:
        base = bfs.feature_importance(counts, method="hierarchical")
        s = base.attrs["kappa_scale"]
        parts = []
        for factor in (0.1, 10.0):
            other = bfs.feature_importance(counts, method="hierarchical", kappa_scale=s * factor)
            same = bool(np.array_equal(np.argsort(-other["delta"].values),
                                       np.argsort(-base["delta"].values)))  # fmt: skip
            move = (np.abs(other["delta"] - base["delta"]) / base["delta"]).to_series()
            ok = ranked_right(other, relevant)
            parts.append(f"s×{factor:g}: order kept {same!s:5s} ok {ok!s:5s} relevant ≤ "
                         f"{move[relevant].max():.3f}, any ≤ {move.max():.3f}")  # fmt: skip
        print(f"  {label:12s} " + " | ".join(parts), flush=True)


def part_speed(args) -> None:
    from bayes_featsel.datasets import synthetic_counts

    phi4 = {f"Pos{y}{x}": 4 for y in "UMD" for x in "LMR"} | {"Items": 3}
    counts = synthetic_counts(20_000, phi4, ["PosUM", "PosML", "PosMR", "PosDM"], n_actions=6,
                              seed=0)  # fmt: skip
    from bayes_featsel.counts._sparse import as_sparse

    sparse = as_sparse(counts)
    bfs.feature_importance(counts, method="hierarchical")  # compile
    t0 = time.perf_counter()
    bfs.feature_importance(counts, method="posterior")
    t_base = time.perf_counter() - t0
    t0 = time.perf_counter()
    imp = bfs.feature_importance(counts, method="hierarchical")
    t_mean = time.perf_counter() - t0
    t0 = time.perf_counter()
    bfs.feature_importance(counts, method="hierarchical", draws=1000, seed=0)
    t_draws = time.perf_counter() - t0
    print(f"φ4 tensor ({counts.size:,} cells): model (b) mean+sd {t_base:.2f} s (baseline)")
    print(f"  hierarchical mean+sd {t_mean:.2f} s ({t_mean / t_base:.0f}× baseline); "
          f"with 1000 draws {t_draws:.1f} s ({t_draws / t_base:.0f}×)")
    print(f"  MC error of the means / sd: max {(imp['delta_mcse'] / imp['delta_sd']).max():.3f}")
    other = bfs.feature_importance(sparse, method="hierarchical")
    gap = max(float(np.abs(other[v] - imp[v]).max()) for v in ("delta", "delta_sd"))
    print(f"  dense against sparse counts: largest difference {gap:.1e}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--part", required=True,
                   choices=["readme", "structural", "heldout", "robust", "speed"])  # fmt: skip
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=100)
    p.add_argument("--sizes", type=int, nargs="+", default=[4000, 16000])
    args = p.parse_args()
    globals()[f"part_{args.part}"](args)


if __name__ == "__main__":
    main()
