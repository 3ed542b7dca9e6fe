"""Held-out-task scores of the per-context and pooled action priors (the README's numbers).

One command prints every held-out score the README quotes. **Factory** (the default ``cells``
preset): counts of the optimal policies of ``--train`` tasks (``sample_tasks(train, seed)``)
with a ``task`` dim, scored on ``--heldout`` fresh tasks (``sample_tasks(heldout,
heldout_seed)``) by the mean over their states of ln Σ_{a optimal} θ(a) (``task_predictive(...,
scheme="heldout", task_states=...)``, ties exact): per-context priors (α⁰ = 0.5) of no features,
φ1–φ4, N/S/E/W+PosMM and the set ``select_features(rule="bayes")`` keeps; the pooled default
``pooled_prior(counts)`` (its chain, κ and time, with the time of its search alone); the
README's chain ``[[], φ2, φ3, φ4]`` and the one-level ``[[], φ4]`` under both scipy fits.
**Synthetic**: a layered policy (:func:`bayes_featsel.datasets.layered_tasks`: 8 features, the
action a table over f0, f1 refined by f2, f3 and by f4, f5; f6, f7 irrelevant),
``--synthetic-train`` tasks of each of ``--synthetic-states`` states per task against 10
held-out tasks of the same policy: the best per-context set over all 256 subsets, every feature
per context, the one-level pooled prior and the pooled default. In both, the chains the default
was chosen over (the search's whole path, its coarse part up to the selected set, the selected
set with the finer path sets, and ``[[], selected, every]``, all by the predictive fit). Times
are wall-clock on this machine (BLAS threads: set ``OMP_NUM_THREADS=1`` on a loaded machine).

    python benchmarks/bench_pooled.py --train 30 --heldout 10 --seed 0 --heldout-seed 1
"""

from __future__ import annotations

import argparse
import itertools
import time
import warnings

import numpy as np
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel.datasets import layered_tasks
from bayes_featsel.domains.factory import FEATURE_SETS, sample_tasks
from bayes_featsel.multitask import counts_and_states

PHI2, PHI3, PHI4 = FEATURE_SETS["phi2"], FEATURE_SETS["phi3"], FEATURE_SETS["phi4"]
NSEW_MM = [f for f in PHI4 if f in {*PHI2, "PosMM"}]
CHAINS = {"[[], φ2, φ3, φ4]": [[], PHI2, PHI3, PHI4], "[[], φ4]": [[], PHI4]}


def task_counts(states: dict) -> bfs.SparseCounts:
    """Counts with a ``task`` dim of per-task (observations, optimal) pairs."""
    counts = None
    for label, (obs, opt) in states.items():
        counts = bfs.count_actions(obs, opt, counts=counts, task=label, sparse=True)
    return counts


def _row(name: str, out: xr.Dataset, extra: str = "") -> None:
    print(f"  {name:44s} {float(out['mean']):8.3f} {float(out['se']):6.3f}  {extra}")


def _pooled(counts, held, name: str, **options) -> None:
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        pooled = bfs.pooled_prior(counts, **options)
    seconds = time.perf_counter() - t0
    out = bfs.task_predictive(counts, prior=pooled, scheme="heldout", task_states=held)
    kappa = ", ".join(f"{k:.3g}" for k in pooled.kappa.values)
    edge = f"  ({len(caught)} edge warning(s))" if caught else ""
    _row(name, out, f"{seconds:5.2f} s  κ [{kappa}]{edge}")
    return pooled


def path_chains(counts) -> dict[str, list[list]]:
    """The default's chain and the alternatives it was chosen over, from the search's path.

    The backward path of ``search_features`` (the predictive score, as the default uses),
    read coarse to fine, and the set it selects: the whole path (the default, before it drops
    the levels whose κ is at the upper edge), its coarse part up to the selected set, the
    selected set and the finer path sets up to every feature, and [[], selected, every].
    """
    path = bfs.search_features(counts, direction="backward", score="predictive")
    names = path["feature"].values.tolist()
    rows = path["selected"].values[::-1]
    levels = [[f for f, kept in zip(names, row, strict=True) if kept] for row in rows]
    cut = len(levels) - 1 - path.attrs["stop"]  # the selected set's index in `levels`
    out = {
        "whole path": levels,
        "path [] … selected": levels[: cut + 1],
        "path selected … every": [[], *levels[cut:]],
        "[[], selected, every]": [[], levels[cut], levels[-1]],
    }
    return {k: [lv for i, lv in enumerate(v) if i == 0 or lv] for k, v in out.items()}


def _alternatives(counts, held) -> None:
    for name, chain in path_chains(counts).items():
        if len(chain) > 1 and all(len(a) < len(b) for a, b in zip(chain, chain[1:], strict=False)):
            _pooled(counts, held, f"pooled {name} predictive", chain=chain, fit="predictive")


def factory(args: argparse.Namespace) -> None:
    counts, _ = counts_and_states(sample_tasks(args.train, args.seed), "phi4",
                                  task=list(range(args.train)))  # fmt: skip
    _, held = counts_and_states(sample_tasks(args.heldout, args.heldout_seed), "phi4",
                                task=list(range(args.heldout)))  # fmt: skip
    print(f"factory: {args.train} training tasks (seed {args.seed}), {args.heldout} held-out "
          f"tasks (seed {args.heldout_seed})")  # fmt: skip
    print(f"  {'prior':44s} {'score':>8s} {'se':>6s}  fit")
    t0 = time.perf_counter()
    selected = bfs.select_features(counts, rule="bayes")
    search = time.perf_counter() - t0
    sets = {"no features": [], "φ1": FEATURE_SETS["phi1"], "φ2": PHI2, "φ3": PHI3,
            "φ4": PHI4, "N/S/E/W+PosMM": NSEW_MM,
            f"rule='bayes' ({len(selected)} features)": selected}  # fmt: skip
    for name, feats in sets.items():
        out = bfs.task_predictive(counts, feats, prior=0.5, scheme="heldout", task_states=held)
        _row(f"per-context {name}", out)
    pooled = _pooled(counts, held, "pooled default: pooled_prior(counts)")
    pairs = zip(pooled.chain[:-1], pooled.chain[1:], strict=True)
    added = [",".join(str(f) for f in fine if f not in coarse) for coarse, fine in pairs]
    print(f"    its search alone {search:.2f} s; chain (features added per level): "
          + " → ".join(added) + f"; dropped {pooled.attrs['dropped']}")
    _alternatives(counts, held)
    for label, chain in CHAINS.items():
        for fit in ("predictive", "empirical_bayes"):
            _pooled(counts, held, f"pooled {label} {fit}", chain=chain, fit=fit)


def synthetic(args: argparse.Namespace, n_states: int) -> None:
    train = layered_tasks(args.synthetic_train, n_states, 1)
    held = layered_tasks(10, n_states, 2, prefix="h")
    counts = task_counts(train)
    print(f"synthetic layered policy: {args.synthetic_train} training tasks of {n_states} "
          "states, 10 held-out tasks")  # fmt: skip
    features = list(counts.features)
    best, best_set = -np.inf, None
    for r in range(len(features) + 1):
        for subset in itertools.combinations(features, r):
            out = bfs.task_predictive(counts, list(subset), prior=0.5, scheme="heldout",
                                      task_states=held)  # fmt: skip
            if float(out["mean"]) > best:
                best, best_set, best_out = float(out["mean"]), list(subset), out
    _row(f"per-context best of 256: {','.join(best_set)}", best_out)
    out = bfs.task_predictive(counts, features, prior=0.5, scheme="heldout", task_states=held)
    _row("per-context every feature", out)
    _pooled(counts, held, "pooled [[], every feature] empirical_bayes",
            chain=[[], features], fit="empirical_bayes")  # fmt: skip
    pooled = _pooled(counts, held, "pooled default: pooled_prior(counts)")
    print(f"    chain: {[len(level) for level in pooled.chain]} features per level; selected "
          f"{pooled.attrs['selected']}; dropped {pooled.attrs['dropped']}")  # fmt: skip
    _alternatives(counts, held)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", type=int, default=30)
    ap.add_argument("--heldout", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--heldout-seed", type=int, default=1)
    ap.add_argument("--synthetic-train", type=int, default=15)
    ap.add_argument("--synthetic-states", type=int, nargs="+", default=[20, 40, 60, 100])
    args = ap.parse_args()
    factory(args)
    for n_states in args.synthetic_states:
        synthetic(args, n_states)


if __name__ == "__main__":
    main()
