"""The pooled action prior in the factory domain: held-out-task score of each prior.

Trains on the optimal policies of ``--train`` random tasks, scores ``--heldout`` fresh tasks
with the mean over their states of ln Σ_{a optimal} θ(a) (task_predictive, scheme="heldout",
ties exact), for per-context φ2/φ3/φ4 (α⁰ = 0.5) and the pooled φ4 priors of each chain and
fit, and prints each fit's time.

    python benchmarks/bench_pooled.py --train 30 --heldout 10 --seed 0
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import bayes_featsel as bfs
from bayes_featsel.domains import FEATURE_SETS, sample_tasks
from bayes_featsel.multitask import counts_and_states

PHI2, PHI3, PHI4 = FEATURE_SETS["phi2"], FEATURE_SETS["phi3"], FEATURE_SETS["phi4"]
CHAINS = {
    "[[], φ4]": [[], PHI4],
    "[[], φ2, φ4]": [[], PHI2, PHI4],
    "[[], φ2, φ3, φ4]": [[], PHI2, PHI3, PHI4],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", type=int, default=30)
    ap.add_argument("--heldout", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    train = sample_tasks(args.train, rng)
    held = sample_tasks(args.heldout, rng)
    counts, _ = counts_and_states(train, "phi4", task=list(range(args.train)))
    _, states = counts_and_states(held, "phi4", task=list(range(args.heldout)))
    print(f"{args.train} training tasks, {args.heldout} held-out tasks, seed {args.seed}")
    print(f"{'prior':34s} {'score':>8s} {'se':>6s} {'fit s':>6s}  kappa")
    for name, feats in (("per-context φ2", PHI2), ("per-context φ3", PHI3),
                        ("per-context φ4", PHI4)):  # fmt: skip
        out = bfs.task_predictive(counts, feats, prior=0.5, scheme="heldout", states=states)
        print(f"{name:34s} {float(out['mean']):8.3f} {float(out['se']):6.3f}")
    for label, chain in CHAINS.items():
        for fit in ("empirical_bayes", "predictive"):
            t0 = time.perf_counter()
            pooled = bfs.pooled_prior(counts, chain=chain, fit=fit)
            dt = time.perf_counter() - t0
            out = bfs.task_predictive(counts, prior=pooled, scheme="heldout", states=states)
            kappa = ", ".join(f"{k:.3g}" for k in pooled.kappa.values)
            print(f"pooled {label:18s} {fit[:9]:9s} {float(out['mean']):8.3f} "
                  f"{float(out['se']):6.3f} {dt:6.2f}  [{kappa}]")  # fmt: skip


if __name__ == "__main__":
    main()
