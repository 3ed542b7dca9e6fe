"""The paper's claims about the factory domain, judged on the figures' Datasets.

:func:`claims` gives a :class:`~bayes_featsel.domains.spec.Claim` for each claim of the paper
whose figure ran; :func:`summary_lines` adds the measurements beyond the paper (the pooled φ4
prior of Fig. 2, the threshold-free rule of Fig. 5) to ``summary.md``.  Margins are signed
and scaled per claim (0 at the boundary; a claim holds when its margin is ≥ 0, > 0 for strict
comparisons): differences of returns over the magnitude of the uniform learner's, differences
of Δ_f over ω (the mean Δ_f over φ4; for the consistency of Fig. 3, the smallest difference by
which a clearly ordered pair keeps its order), shares of runs minus :data:`CLAIM_SHARE`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from bayes_featsel.domains.factory.tasks import (
    DIAGONALS,
    FEATURE_SETS,
    FEATURES,
    OUTER_RING,
    REWARDS,
)
from bayes_featsel.domains.spec import Claim, ClaimChecks

__all__ = [
    "CLAIM_CHECKS",
    "CLAIM_SHARE",
    "CLAIMS_NOTE",
    "claims",
    "pooled_lines",
    "rule_lines",
    "summary_lines",
]

NSEW = FEATURE_SETS["phi2"]
FULL_CONFIGURATIONS = 4**9 * 3
#: The paper's own priors in Fig. 2 (the claims compare these; ``phi4_pooled`` is ours).
PAPER_PRIORS = ("uniform", "phi1", "phi2", "phi3", "phi4")
#: A claim about every run (Fig. 5's convergence, the storage) holds when at least this share
#: of the runs satisfies it: 10 runs of a random domain are not all alike, and the paper
#: reports one curve per setting, not a count of runs.
CLAIM_SHARE = 0.8

#: What a saved judgement of these claims must hold to be trusted again (the calibration's
#: resume): the claims in the order they are judged; the ranges their margins' definitions
#: allow (a share of runs minus :data:`CLAIM_SHARE` for Fig. 5 and the storage; ``0.1 −
#: spread / gap`` for "about the same return", a spread being ≥ 0); and the pairs their
#: definitions order (the same gap over the same scale, against the maximum over a larger
#: set for the first: Fig. 2's φ4 is one of the priors "most beneficial" beats, Fig. 3's
#: diagonals are among the non-N/S/E/W).
CLAIM_CHECKS = ClaimChecks(
    claims=(
    "Fig. 2: φ2 and φ3 are the most beneficial priors",
    "Fig. 2: φ4 is below φ2 and φ3 (too many contexts for the data)",
    "Fig. 2: every feature-set prior beats uniform (plain ε-greedy)",
    "Fig. 3: N, S, E, W neighbours (PosUM, PosDM, PosML, PosMR) are the most important",
    "Fig. 3: the diagonal cells are relatively unimportant (each below every N/S/E/W)",
    "Fig. 3: the own cell (PosMM) and Items are not among the relevant features",
    "Fig. 3: relative importance is consistent across φ2, φ3, φ4",
    "Fig. 4: in the first episode, adaptive (selected) prior ≥ full 10-feature prior",
    "Fig. 4: both priors are considerably better than none at the start",
    "Fig. 4: at the last episode all three reach about the same return",
    "Fig. 5: online selection converges to φ2's four features (N/S/E/W)",
    "Storage: 4⁹·3 = 786,432 configurations → 256 (0.033 %)",
),
    ranges={
        9: (-math.inf, 0.1 + 1e-12),
        10: (-CLAIM_SHARE, 1.0 - CLAIM_SHARE),
        11: (-CLAIM_SHARE, 1.0 - CLAIM_SHARE),
    },
    ordered=((0, 1), (3, 4)),
)


def _fmt(x: float) -> str:
    return f"{x:,.1f}"


def _fig2_claims(ds: xr.Dataset) -> list[Claim]:
    ds = ds.sel(prior=[p for p in PAPER_PRIORS if p in ds["prior"].values.tolist()])
    mean = ds["returns"].mean(("run", "episode")).to_series()
    early = ds["returns"].isel(episode=slice(0, 10)).mean(("run", "episode")).to_series()
    scale = abs(float(mean["uniform"])) or 1.0
    scale_early = abs(float(early["uniform"])) or 1.0
    others = [p for p in mean.index if p not in ("phi2", "phi3")]
    top2 = (min(mean["phi2"], mean["phi3"]) - max(mean[others])) / scale
    phi4_below = (min(mean["phi2"], mean["phi3"]) - mean["phi4"]) / scale
    priors = [p for p in early.index if p != "uniform"]
    above = (min(early[priors]) - early["uniform"]) / scale_early
    measured = ", ".join(f"{p} {_fmt(v)}" for p, v in mean.items())
    measured_early = ", ".join(f"{p} {_fmt(v)}" for p, v in early.items())
    return [
        Claim("Fig. 2: φ2 and φ3 are the most beneficial priors",
              f"mean return over all episodes: {measured}", float(top2), bool(top2 > 0)),
        Claim("Fig. 2: φ4 is below φ2 and φ3 (too many contexts for the data)",
              f"mean return over all episodes: φ4 {_fmt(mean['phi4'])} vs φ2 "
              f"{_fmt(mean['phi2'])}, φ3 {_fmt(mean['phi3'])}",
              float(phi4_below), bool(phi4_below > 0)),
        Claim("Fig. 2: every feature-set prior beats uniform (plain ε-greedy)",
              f"mean return over the first 10 episodes: {measured_early}"
              + ("" if above > 0 else _collision_reason(ds, early)), float(above),
              bool(above > 0)),
    ]  # fmt: skip


def _collision_reason(ds: xr.Dataset, early: pd.Series) -> str:
    """Why priors lose to uniform early, measured: their collisions (reward −100 each).

    Mean collisions per episode over the first 10 episodes for each prior, whether each
    prior below uniform collides more than uniform, and its return without the collisions'
    cost (return + 100 · collisions) beside uniform's.  Empty for a Dataset without
    ``collisions`` (files written before they were recorded).
    """
    if "collisions" not in ds:
        return ""
    hits = ds["collisions"].isel(episode=slice(0, 10)).mean(("run", "episode")).to_series()
    rest = early - REWARDS["collision"] * hits  # the return less the collisions' cost
    losers = [p for p in early.index if p != "uniform" and early[p] <= early["uniform"]]
    more = [p for p in losers if hits[p] > hits["uniform"]]
    text = ("; measured reason, mean collisions per episode (first 10 episodes, −100 each): "
            + ", ".join(f"{p} {_fmt(v)}" for p, v in hits.items()))  # fmt: skip
    for p in losers:
        verdict = "more" if p in more else "no more"
        text += (f"; {p} collides {verdict} than uniform ({_fmt(hits[p])} vs "
                 f"{_fmt(hits['uniform'])}), and without the collisions' cost its return "
                 f"would be {_fmt(rest[p])} vs uniform {_fmt(rest['uniform'])}")  # fmt: skip
    if losers and len(more) == len(losers) and all(rest[p] > rest["uniform"] for p in losers):
        text += ": the collisions explain the gap"
    elif losers:
        text += ": the collisions do not explain the whole gap"
    return text


def _clear_pairs(within: xr.DataArray, reference: xr.DataArray, margin: float = 0.1):
    """Count feature pairs ordered the same way in ``within`` as in ``reference``.

    Only pairs whose Δ_f in ``reference`` differ by more than ``margin`` (relative) are
    judged; near-ties are not.  Returns (agreeing pairs, judged pairs, closest), where
    ``closest`` is the smallest signed difference in ``within`` over the judged pairs, taken
    in the order of ``reference`` (the higher minus the lower there): > 0 exactly when every
    judged pair keeps its order, ``inf`` when none is judged.
    """
    names = [f for f in within.feature.values if np.isfinite(float(within.sel(feature=f)))]
    agree = total = 0
    closest = np.inf
    for a_i, a in enumerate(names):
        for b in names[a_i + 1 :]:
            ra, rb = float(reference.sel(feature=a)), float(reference.sel(feature=b))
            if abs(ra - rb) <= margin * max(abs(ra), abs(rb)):
                continue
            total += 1
            wa, wb = float(within.sel(feature=a)), float(within.sel(feature=b))
            agree += (ra > rb) == (wa > wb)
            closest = min(closest, (wa - wb) if ra > rb else (wb - wa))
    return agree, total, closest


def _fig3_claims(ds: xr.Dataset) -> list[Claim]:
    plug = ds["plugin"]
    phi4 = plug.sel(feature_set="phi4", feature=list(FEATURES)).to_series()
    phi4 = phi4.sort_values(ascending=False)
    omega = float(phi4.mean()) or 1.0  # Algorithm 2's ω on φ4
    top4 = list(phi4.index[:4])
    others = [f for f in phi4.index if f not in NSEW]
    diag_max = phi4[list(DIAGONALS)].max()
    nsew_min = phi4[NSEW].min()
    order = ", ".join(f"{f} {v:.4f}" for f, v in phi4.items())
    kept = [f for f in FEATURES if bool(ds["selected"].sel(feature_set="phi4", feature=f))]
    agree = total = 0
    closest = np.inf
    for fs in ("phi2", "phi3"):
        a, t, c = _clear_pairs(plug.sel(feature_set=fs), plug.sel(feature_set="phi4"))
        agree, total, closest = agree + a, total + t, min(closest, c)
    top_margin = (nsew_min - phi4[others].max()) / omega
    diag_margin = (nsew_min - diag_max) / omega
    # Algorithm 2 keeps f iff Δ_f ≥ ω: the margin of leaving both out
    own_margin = (omega - max(phi4["PosMM"], phi4["Items"])) / omega
    # the smallest Δ_f difference by which a clearly ordered pair keeps (> 0) or reverses
    # (< 0) its φ4 order within φ2 or φ3, over ω; 0 when no pair is clearly ordered
    pair_margin = closest / omega if total else 0.0
    return [
        Claim("Fig. 3: N, S, E, W neighbours (PosUM, PosDM, PosML, PosMR) are the most "
              "important", f"φ4 plug-in Δ_f (bits), high to low: {order}", float(top_margin),
              set(top4) == set(NSEW)),
        Claim("Fig. 3: the diagonal cells are relatively unimportant (each below every "
              "N/S/E/W)", f"φ4 plug-in Δ_f (bits): max diagonal {diag_max:.4f} vs min "
              f"N/S/E/W {nsew_min:.4f}",
              float(diag_margin), bool(diag_max < nsew_min)),
        Claim("Fig. 3: the own cell (PosMM) and Items are not among the relevant features",
              f"Algorithm 2 (ω = mean Δ_f) on φ4 keeps {kept}", float(own_margin),
              "PosMM" not in kept and "Items" not in kept),
        Claim("Fig. 3: relative importance is consistent across φ2, φ3, φ4",
              f"{agree} of {total} clearly ordered pairs (Δ differing by > 10 % in φ4) keep "
              "their order within φ2 and φ3"
              + (f"; the closest of these pairs differs by {closest:+.4f} bits within φ2/φ3 "
                 "(positive: in φ4's order)" if total else ""), float(pair_margin),
              agree == total),
    ] + _outer_ring_fig3(ds)  # fmt: skip


def _outer_ring_fig3(ds: xr.Dataset) -> list[Claim]:
    """Under phi5x5: whether the outer ring comes out below the 3×3 N/S/E/W cells.

    Not a claim of the paper (its features are the 3×3 cells): what is expected
    for the larger neighbourhood, measured on the ``phi5x5`` row of Fig. 3.
    """
    if "phi5x5" not in ds["feature_set"].values.tolist():
        return []
    row = ds["plugin"].sel(feature_set="phi5x5").to_series()
    outer, nsew = row[list(OUTER_RING)].max(), row[NSEW].min()
    kept = [f for f in ds["feature"].values.tolist()
            if bool(ds["selected"].sel(feature_set="phi5x5", feature=f))]  # fmt: skip
    omega = float(row.mean()) or 1.0
    return [
        Claim("phi5x5 (ours, not the paper's): the outer ring's cells come out below the "
              "3×3 N/S/E/W cells in Fig. 3",
              f"phi5x5 plug-in Δ_f: max outer ring {outer:.4f} vs min N/S/E/W {nsew:.4f}; "
              f"Algorithm 2 on phi5x5 keeps {kept}", float((nsew - outer) / omega),
              bool(outer < nsew)),
    ]  # fmt: skip


def _fig4_claims(ds: xr.Dataset) -> list[Claim]:
    later = ds["returns"].isel(task=slice(1, None))  # task 1 has no prior for anyone
    start = later.sel(phase="start").mean(("run", "task")).to_series()
    end = later.sel(phase="end").mean(("run", "task")).to_series()
    spread_end = float(end.max() - end.min())
    scale = float(abs(start["uniform"] - start["full"])) or 1.0
    unit = abs(float(start["uniform"])) or 1.0
    first = (start["adaptive"] - start["full"]) / unit
    better = (min(start["adaptive"], start["full"]) - start["uniform"]) / unit
    same = (0.1 * scale - spread_end) / scale
    tasks = "tasks 2… (task 1 has no earlier task to learn a prior from)"
    starts = ", ".join(f"{m} {_fmt(v)}" for m, v in start.items())
    return [
        Claim("Fig. 4: in the first episode, adaptive (selected) prior ≥ full 10-feature prior",
              f"mean first-episode return over runs and {tasks}: adaptive "
              f"{_fmt(start['adaptive'])}, full {_fmt(start['full'])}", float(first),
              bool(first >= 0)),
        Claim("Fig. 4: both priors are considerably better than none at the start",
              f"mean first-episode return, tasks 2…: {starts} (uniform: no prior)",
              float(better), bool(better > 0)),
        Claim("Fig. 4: at the last episode all three reach about the same return",
              "mean last-episode return, tasks 2…: "
              + ", ".join(f"{m} {_fmt(v)}" for m, v in end.items())
              + f"; their spread (highest minus lowest) is {_fmt(spread_end)}, against a start "
              f"gap of {_fmt(scale)} (|full − uniform| in mean first-episode return: what the "
              "full prior gains at the start); about the same means a spread below 10 % of "
              "the start gap" + ("" if same > 0 else _fig4_reason(ds)),
              float(same), bool(same > 0)),
    ]  # fmt: skip


def _fig4_reason(ds: xr.Dataset) -> str:
    """Why the learners have not met by the last episode: how much they still explore."""
    import ast

    try:
        q = ast.literal_eval(str(ds.attrs.get("q_options", "{}")))
    except (ValueError, SyntaxError):
        q = {}
    episodes = ds["returns"].attrs.get("episodes_per_task")
    if not isinstance(q, dict) or episodes is None:
        return ""
    eps0, decay = float(q.get("epsilon", 0.9)), float(q.get("epsilon_decay", 0.99))
    eps_last = eps0 * decay ** (int(episodes) - 1)
    return (f"; measured reason: ε is annealed ×{decay:g} an episode from {eps0:g}, so in "
            f"episode {int(episodes)} every learner still explores with ε = {eps_last:.2f} "
            "and none has converged (the calibration study finds this claim's margin rising "
            "most with faster annealing, ×0.95, yet holding on every search seed in none of "
            "its configurations)")  # fmt: skip


def _fig5_claims(ds: xr.Dataset) -> list[Claim]:
    final = ds["selected"].isel(task=-1)
    exact = final.sel(feature=list(FEATURES)).values == np.isin(FEATURES, NSEW)
    n_exact = int(exact.all(axis=1).sum())
    share = final.astype(float).mean("run").to_series()
    shares = ", ".join(f"{f} {v:.0%}" for f, v in share.items())
    conf = ds["n_configurations"].isel(task=-1)
    runs = ds.sizes["run"]
    outer = [f for f in OUTER_RING if f in ds["feature"].values.tolist()]
    extra = []
    if outer:  # phi5x5: a selection with an outer-ring cell is not N/S/E/W
        n_exact = int((exact.all(axis=1) & ~final.sel(feature=outer).values.any(axis=1)).sum())
        rings = [("paper's rule", ds["selected"])] + (
            [("bayes", ds["selected_bayes"])] if "selected_bayes" in ds else [])
        ring_share = {name: float(sel.isel(task=-1).sel(feature=outer).any("feature").mean())
                      for name, sel in rings}  # fmt: skip
        extra = [
            Claim("phi5x5 (ours, not the paper's): online selection keeps no outer-ring "
                  "cell", "share of runs whose final selection holds an outer-ring cell: "
                  + ", ".join(f"{k} {v:.0%}" for k, v in ring_share.items()),
                  -max(ring_share.values()), all(v == 0 for v in ring_share.values())),
        ]  # fmt: skip
    exact_share = n_exact / runs
    n_256 = int((conf == 256).sum())
    need = f"holds when ≥ {CLAIM_SHARE:.0%} of the runs do"
    return [
        Claim("Fig. 5: online selection converges to φ2's four features (N/S/E/W)",
              f"exactly those four after task {int(ds['task'][-1])} in {n_exact} of {runs} "
              f"runs ({exact_share:.0%}; {need}); share of runs selecting each feature: "
              f"{shares}", float(exact_share - CLAIM_SHARE), exact_share >= CLAIM_SHARE),
        Claim("Storage: 4⁹·3 = 786,432 configurations → 256 (0.033 %)",
              "configurations kept after the last task (∏ K_f over the selected features: "
              f"the contexts the prior stores): 256 in {n_256} of {runs} runs "
              f"({need}); median {int(np.median(conf)):,} "
              f"({np.median(conf) / FULL_CONFIGURATIONS:.3%}), range {int(conf.min()):,}–"
              f"{int(conf.max()):,}", float(n_256 / runs - CLAIM_SHARE),
              n_256 / runs >= CLAIM_SHARE),
    ] + extra  # fmt: skip


def _mean_se(values: np.ndarray) -> str:
    values = np.asarray(values, dtype=np.float64)
    se = values.std(ddof=1) / np.sqrt(values.size) if values.size > 1 else np.nan
    return f"{values.mean():.3f} ± {se:.3f}" if np.isfinite(se) else f"{values.mean():.3f}"


def _nsew_exact(selected: xr.DataArray) -> int:
    final = selected.isel(task=-1).sel(feature=list(FEATURES)).values
    return int((final == np.isin(FEATURES, NSEW)).all(axis=-1).sum())


def pooled_lines(ds: xr.Dataset) -> list[str]:
    """summary.md's row on Fig. 2's pooled φ4 prior (not a claim of the paper).

    It *closes the gap* to φ2/φ3 when its mean return over all episodes is not below the
    better of the two by more than two paired standard errors over runs (common random
    numbers: each run learns the same task with every prior); it *narrows* it when it is at
    least above the per-context φ4.  Empty for a ``fig2.nc`` without the pooled prior.
    """
    priors = ds["prior"].values.tolist()
    if "phi4_pooled" not in priors or not {"phi2", "phi3", "phi4"} <= set(priors):
        return []
    per_run = ds["returns"].mean("episode")
    early = ds["returns"].isel(episode=slice(0, 10)).mean(("run", "episode"))
    mean = per_run.mean("run")
    best = max(("phi2", "phi3"), key=lambda p: float(mean.sel(prior=p)))
    diff = (per_run.sel(prior="phi4_pooled") - per_run.sel(prior=best)).values
    se = float(np.std(diff, ddof=1) / np.sqrt(diff.size)) if diff.size > 1 else float("nan")
    gap = float(np.mean(diff))
    closes = bool(gap >= -2 * se) if np.isfinite(se) else bool(gap >= 0)
    above_phi4 = float(mean.sel(prior="phi4_pooled")) > float(mean.sel(prior="phi4"))
    verdict = "yes" if closes else ("narrows it" if above_phi4 else "**no**")
    fmt = {p: _fmt(float(mean.sel(prior=p))) for p in ("phi4_pooled", "phi2", "phi3", "phi4")}
    fmt_early = {p: _fmt(float(early.sel(prior=p))) for p in ("phi4_pooled", "phi2", "phi3",
                                                                "phi4")}  # fmt: skip
    return [
        "",
        "| beyond the paper | measured | holds |",
        "|---|---|---|",
        "| Fig. 2: the pooled φ4 prior (`pooled_prior`, φ2 → φ3 → φ4) closes the gap to "
        "φ2/φ3 (not more than 2 paired se below the better of them) | mean return over all "
        f"episodes: pooled φ4 {fmt['phi4_pooled']}, φ2 {fmt['phi2']}, φ3 {fmt['phi3']}, "
        f"per-context φ4 {fmt['phi4']}; pooled − {best} {_fmt(gap)} ± {_fmt(se)} (paired se: "
        "the standard error over runs of each run's difference, every run learning the same "
        "task under both priors); mean return over the first 10 episodes: pooled φ4 "
        f"{fmt_early['phi4_pooled']}, φ2 {fmt_early['phi2']}, φ3 {fmt_early['phi3']}, "
        f"φ4 {fmt_early['phi4']} | {verdict} |",
    ]


def rule_lines(ds: xr.Dataset) -> list[str]:
    """summary.md's table of Fig. 5's selections, one row per rule and per fixed set.

    Each row: how often the final selection is exactly N/S/E/W, the features selected in at
    least half of the runs, the median number of configurations ∏K_f, and the held-out-task
    predictive (mean ± standard error over runs, nats).  Empty for a ``fig5.nc`` of an
    earlier run, which has one rule and no held-out scores.
    """
    held = "heldout_predictive" in ds
    if "selected_bayes" not in ds and not held:
        return []
    own = str(ds.attrs.get("rule", "mean"))
    rows = [(own, ds["selected"], ds["n_configurations"])]
    if "selected_bayes" in ds:
        rows.append(("bayes", ds["selected_bayes"], ds["n_configurations_bayes"]))
    runs = ds.sizes["run"]
    n_held = ds["heldout_predictive"].attrs.get("heldout_tasks", "?") if held else 0
    lines = [
        "",
        "## Threshold-free selection beside the paper's (Fig. 5)",
        "",
        f"After task {int(ds['task'][-1])}, over {runs} runs. `bayes` is `rule=\"bayes\"` on "
        "the same runs' per-task counts (a backward search on the leave-one-task-out "
        "predictive; the learners' priors come from the paper's rule). The held-out "
        f"predictive is the mean log probability (nats) over {n_held} fresh tasks per run that "
        "an action drawn from the prior of all the run's tasks over that feature set is "
        "optimal: higher is better (mean ± se over runs).",
        "",
        "| selection | exactly N/S/E/W | selected in ≥ half the runs | configurations (median) "
        "| held-out predictive |",
        "|---|---|---|---|---|",
    ]
    for rule, selected, configurations in rows:
        share = selected.isel(task=-1).astype(float).mean("run")
        common = [f for f in FEATURES if float(share.sel(feature=f)) >= 0.5]
        conf = int(np.median(configurations.isel(task=-1)))
        score = (
            _mean_se(ds["heldout_predictive"].sel(rule=rule).values) if held else "not computed"
        )
        lines.append(
            f"| rule={rule} | {_nsew_exact(selected)}/{runs} | {', '.join(common) or '—'} "
            f"| {conf:,} | {score} |"
        )
    if "reference_predictive" in ds:
        for name in ds["feature_set"].values.tolist():
            sub = ds.sel(feature_set=name)
            conf = int(np.median(sub["reference_configurations"]))
            lines.append(
                f"| {name} (fixed) | — | {', '.join(FEATURE_SETS[name])} | {conf:,} | "
                f"{_mean_se(sub['reference_predictive'].values)} |"
            )
    if held and {"mean", "bayes"} <= set(ds["rule"].values.tolist()):
        diff = ds["heldout_predictive"].sel(rule="bayes") - ds["heldout_predictive"].sel(
            rule="mean"
        )
        better = int((diff >= 0).sum())
        lines += [
            "",
            f"`bayes` minus the paper's rule, held-out predictive per run: "
            f"{_mean_se(diff.values)} nats; `bayes` at least as good in {better} of {runs} "
            "runs.",
        ]
    if "inclusion_bayes" in ds:
        last = ds["inclusion_bayes"].isel(task=-1).sel(feature=list(FEATURES))
        kept = rows[-1][1].isel(task=-1).sel(feature=list(FEATURES)).values
        p = last.values  # selection.search.inclusion_orders, which this floor cannot import
        low, high = np.where(kept, p, np.inf).min(-1), np.where(kept, -np.inf, p).max(-1)
        ordered = int((low > high).sum())
        mean = last.mean("run")
        lines += [
            "",
            "`bayes`'s posterior inclusion probability of each feature (Occam's window over "
            "the sets its search scored), mean over runs: "
            + ", ".join(f"{f} {float(mean.sel(feature=f)):.2f}" for f in FEATURES)
            + f". Every feature it keeps has a higher inclusion than every feature it drops "
            f"in {ordered} of {runs} runs.",
        ]
    return lines


#: The paragraph above the claims' table of ``summary.md``.
CLAIMS_NOTE = (
    "The margin is signed (≥ 0 where a claim holds, 0 at the boundary) and scaled per "
    "claim: differences of returns over the magnitude of the uniform learner's, "
    "differences of Δ_f over ω (the mean Δ_f over φ4; for the consistency across "
    "feature sets, the smallest difference by which a clearly ordered pair keeps its "
    f"order), shares of runs minus {CLAIM_SHARE:.0%} for the claims about every run "
    f"(they hold when at least {CLAIM_SHARE:.0%} of the runs satisfy them)."
)

_BY_FIGURE = {"fig2": _fig2_claims, "fig3": _fig3_claims, "fig4": _fig4_claims,
              "fig5": _fig5_claims}  # fmt: skip


def claims(key: str, ds: xr.Dataset) -> list[Claim]:
    """The paper's claims judged on the factory's figure ``key`` (none for another key)."""
    fn = _BY_FIGURE.get(key)
    return [] if fn is None else fn(ds)


def summary_lines(results: Mapping[str, Any]) -> list[str]:
    """The factory's lines beyond the paper's claims: Fig. 2's pooled prior, Fig. 5's rules.

    ``results`` are the factory's figures by key; the pooled prior's row needs φ_full = φ4.
    """
    lines: list[str] = []
    if "fig2" in results and results["fig2"].attrs.get("feature_set", "phi4") == "phi4":
        lines += pooled_lines(results["fig2"])
    if "fig5" in results:
        lines += rule_lines(results["fig5"])
    return lines
