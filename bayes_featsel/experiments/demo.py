"""A short demonstration: rank features with uncertainty on synthetic counts."""

from __future__ import annotations

import numpy as np

from bayes_featsel._checks import check_int, check_seed
from bayes_featsel.counts._table import check_draws
from bayes_featsel.datasets import synthetic_counts
from bayes_featsel.selection.importance import feature_importance
from bayes_featsel.selection.select import select_features

#: Features of the demo: two decide the action; "noise" has many values and decides nothing.
DEMO_FEATURES = {"north": 4, "east": 4, "here": 4, "items": 3, "noise": 12}


def run_demo(n_states: int = 800, draws: int = 500, seed: int = 0) -> str:
    """Rank the demo features by Δ_f (plug-in, hierarchical posterior ± sd with HDI, log BF).

    The rows are ordered by the hierarchical posterior mean (model (c),
    ``feature_importance(method="hierarchical")``: κ_f integrated out).

    Parameters
    ----------
    n_states : int
        Number of synthetic states counted (>= 1).
    draws : int
        Posterior draws behind the 94 % HDI (0: no draws and no HDI; else >= 2).
    seed : int
        Seed of the data and the draws.

    Returns
    -------
    str
        The report, also printed by ``python -m bayes_featsel demo``.
    """
    n_states = check_int(n_states, "n_states", 1)
    draws = check_draws(draws)
    rng = check_seed(seed, "seed")
    counts = synthetic_counts(
        n_states, DEMO_FEATURES, ["north", "east"], n_actions=6, noise=0.15, ties=0.1, seed=rng
    )
    plug = feature_importance(counts)
    post = feature_importance(counts, method="hierarchical", draws=draws, seed=rng)
    ev = feature_importance(counts, method="evidence")
    lines = [
        f"Synthetic counts: {n_states} states, features {dict(DEMO_FEATURES)}; "
        "the optimal action depends on 'north' and 'east' only.",
        "",
        f"{'feature':>8} {'plug-in Δ':>10} {'posterior Δ':>12} {'sd':>7} "
        f"{'94% HDI':>17} {'log BF':>9}",
    ]
    order = np.argsort(-post["delta"].values, kind="stable")
    for j in order:
        f = post.feature.values[j]
        if "delta_hdi" in post:
            lo, hi = post["delta_hdi"].values[j]
            interval = f"[{lo:7.4f}, {hi:7.4f}]"
        else:
            interval = f"{'(no draws)':>18}"
        lines.append(
            f"{f:>8} {plug['delta'].values[j]:10.4f} {post['delta'].values[j]:12.4f} "
            f"{post['delta_sd'].values[j]:7.4f} {interval} "
            f"{ev['delta'].values[j]:9.1f}"
        )
    lines += [
        "",
        "(Δ_f in bits; log BF in nats.)",
        f"Algorithm 2, ω = mean plug-in Δ_f:  {select_features(counts)}",
        f"Bayes factor rule (log BF > 0):     {select_features(counts, rule='evidence')}",
        f"rule='bayes' (evidence search):     {select_features(counts, rule='bayes')}",
        "The posterior Δ_f is the hierarchical one (model (c)): each fine context shrinks",
        "toward its coarse one with a learned strength κ_f, integrated out; ≥ 0 in every draw.",
    ]
    return "\n".join(lines)
