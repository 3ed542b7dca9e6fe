r"""Checks of ``feature_importance(method="hierarchical")`` (issue 19's goals 4 and 5).

    python benchmarks/bench_hierarchical_checks.py --part nuts [--chains 4] [--draws 500]
        [--tune 500] [--cases readme xor fresh_noise]
    python benchmarks/bench_hierarchical_checks.py --part sbc [--sims 170] [--L 199]
        [--designs thin mid thick] [--first-seed 0]
    python benchmarks/bench_hierarchical_checks.py --part moments [--cases ...]

``--part nuts`` (goal 5): the quadrature's posterior of log κ_f against pymc NUTS on the
same model (c) (:mod:`bayes_featsel.selection.hierarchical_nuts`), per feature: the means
must agree within 3 MCSE (``arviz.mcse``) and the sds within 5 %.  The table also gives
Δ_f's mean under both (NUTS ± its MCSE) as a check of the θ_c integral and the draws.

``--part moments`` (information, no NUTS): the Monte Carlo error of the quadrature's own
E[Δ_f] and sd[Δ_f] (its conditional moments are Monte Carlo averages with a fixed seed):
the library's value against other seeds and against 8 × the draws.

``--part sbc`` (goal 4): simulation-based calibration (Talts et al. 2018).  Each data set is
drawn from model (c)'s own prior for one feature f of K values over C coarse contexts with
a fixed design n_cv· (how many counts each fine context holds):

    log κ − log s ~ Logistic(0, 1);  θ_c ~ Dir(m_c·α⁰);  θ_cv ~ Dir(α⁰ + κθ_c);
    n_cv ~ Mult(n_cv·, θ_cv)

with m_c the number of children with counts (here every child has counts, so m_c = K).
The counts are a dense DataArray (``c``, ``f``, ``action``), the true Δ_f =
Σ_c (n_c/N) I_c(θ) with the data's weights p_v = n_cv·/n_c, and each is fitted with
``feature_importance(method="hierarchical", draws=L)``.  Reported per design and pooled:
the rank of the true Δ_f (and log κ) among the L posterior draws, its χ² uniformity
p-value over the L + 1 ranks in bins, and the coverage of the 94 % HDIs ``delta_hdi`` and
``log_kappa_hdi``.  Draws of log κ for the ranks come from the grid posterior (the
quadrature's; the result holds its mean, sd and HDI, not draws).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np
import xarray as xr
from scipy import stats

import bayes_featsel as bfs
from bayes_featsel.counts._table import as_table
from bayes_featsel.datasets import structural_counts, synthetic_policy
from bayes_featsel.selection import hierarchical as hier
from bayes_featsel.selection import hierarchical_nuts as hn

A0 = 0.5


# ----------------------------------------------------------------------------- nuts
def readme_counts() -> xr.DataArray:
    """The README's ranking example: 800 states, ``north`` and ``east`` relevant."""
    cards = {"north": 4, "east": 4, "here": 4, "items": 3, "noise": 12}
    obs, opt = synthetic_policy(
        800, cards, relevant=["north", "east"], n_actions=6, noise=0.15, ties=0.1, seed=0
    )
    return bfs.count_actions(obs, opt)


def nuts_cases(names: list[str]) -> dict[str, xr.DataArray]:
    """The cross-check's count tensors: the README example and STRUCTURAL cases (seed 0)."""
    return {n: readme_counts() if n == "readme" else structural_counts(n, seed=0) for n in names}


def cross_check(counts: xr.DataArray, *, chains: int, draws: int, tune: int, seed: int) -> list:
    """Per feature: the quadrature's and NUTS's posterior of log κ_f and of Δ_f."""
    import arviz as az

    ctab = as_table(counts)
    tab = ctab.table
    n_act = tab.rows.shape[1]
    a0 = np.full(n_act, A0)
    scale = float(n_act)
    n_total = float(tab.rows.sum())
    rng = np.random.default_rng(seed)
    out = []
    for j, f in enumerate(ctab.features):
        post = hier.fit_kappa(tab, j, a0, scale=scale)
        q_mean, q_var, _ = hier.hierarchical_moments(post, a0, n_total)
        q_se = _moment_spread(post, a0, n_total)
        rows, starts = hier.children(tab, j)
        t0 = time.perf_counter()
        fit = hn.fit_feature(
            rows, starts, a0, scale=scale, draws=draws, chains=chains, tune=tune,
            seed=int(rng.integers(2**31 - 1)),
        )  # fmt: skip
        secs = time.perf_counter() - t0
        lk = fit.log_kappa
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mcse = _stat(az.mcse, lk, method="mean")
            mcse_sd = _mcse_sd(az, lk)
            ess = _stat(az.ess, lk, method="bulk")
            rhat = _stat(az.rhat, lk)
        flat_t = fit.log_theta.reshape(-1, len(starts) - 1, n_act)
        d = hn.delta_from_draws(rows, starts, a0, lk.reshape(-1), flat_t, n_total, rng)
        d_chains = d.reshape(lk.shape)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d_mcse = _stat(az.mcse, d_chains, method="mean") if d.any() else 0.0
        div = 0 if fit.idata is None else int(fit.idata.sample_stats["diverging"].sum())
        out.append(
            dict(
                feature=f, children=len(rows), contexts=len(starts) - 1,
                q_mean=post.mean, n_mean=float(lk.mean()), mcse=mcse,
                q_sd=post.sd, n_sd=float(lk.std(ddof=1)), mcse_sd=mcse_sd,
                ess=ess, rhat=rhat, div=div, secs=secs,
                q_delta=q_mean, q_se=q_se, n_delta=float(d.mean()), d_mcse=d_mcse,
                q_delta_sd=float(np.sqrt(q_var)), n_delta_sd=float(d.std(ddof=1)),
            )
        )  # fmt: skip
    return out


def _reseeded(
    post: hier.KappaPosterior, a0: np.ndarray, n_total: float, seeds: range, factor: int = 1
) -> np.ndarray:
    """The quadrature's (E[Δ_f], sd[Δ_f]) under other seeds of its moments' Monte Carlo
    (and ``factor`` times its draws per context and grid point): ``(len(seeds), 2)``."""
    seed, per_point = hier._MOMENT_SEED, hier._samples
    out = []
    try:
        hier._samples = lambda p, w1, w2: factor * per_point(p, w1, w2)
        for k in seeds:
            hier._MOMENT_SEED = seed + k
            mean, var, _ = hier.hierarchical_moments(post, a0, n_total)
            out.append((mean, np.sqrt(var)))
    finally:
        hier._MOMENT_SEED, hier._samples = seed, per_point
    return np.array(out)


def _moment_spread(post: hier.KappaPosterior, a0: np.ndarray, n_total: float) -> float:
    """The Monte Carlo sd of the quadrature's E[Δ_f]: its spread over 4 other moment seeds."""
    return float(_reseeded(post, a0, n_total, range(1, 5))[:, 0].std(ddof=1))


def part_moments(args: argparse.Namespace) -> bool:
    """The Monte Carlo error of the quadrature's E[Δ_f] and sd[Δ_f] (no NUTS; information).

    The library's value (its fixed seed) against 8 other seeds (mean ± sd over them) and
    against 8 × the draws per context and grid point (mean of 4 seeds: the converged value).
    """
    print(
        "The quadrature's moments of Δ_f (nats): the library's fixed seed, 8 other seeds "
        "(mean ± sd), and 8 × its draws (4 seeds)\n"
    )
    head = (
        f"{'case':<12}{'feature':<8}{'pat':>5}  {'E lib':>8} {'E 8 seeds':>17} {'E ×8':>8}  "
        f"{'sd lib':>8} {'sd 8 seeds':>17} {'sd ×8':>8} {'lib/×8−1':>9}"
    )
    print(head)
    print("-" * len(head))
    for name, counts in nuts_cases(args.cases).items():
        ctab = as_table(counts)
        tab = ctab.table
        a0 = np.full(tab.rows.shape[1], A0)
        n_total = float(tab.rows.sum())
        for j, f in enumerate(ctab.features):
            post = hier.fit_kappa(tab, j, a0, scale=float(len(a0)))
            lib = _reseeded(post, a0, n_total, range(1))[0]
            other = _reseeded(post, a0, n_total, range(1, 9))
            big = _reseeded(post, a0, n_total, range(11, 15), factor=8).mean(axis=0)
            print(
                f"{name:<12}{f:<8}{len(post.pattern_starts) - 1:>5}  {lib[0]:8.5f} "
                f"{other[:, 0].mean():8.5f} ± {other[:, 0].std(ddof=1):.5f} {big[0]:8.5f}  "
                f"{lib[1]:8.5f} {other[:, 1].mean():8.5f} ± {other[:, 1].std(ddof=1):.5f} "
                f"{big[1]:8.5f} {100 * (lib[1] / big[1] - 1):8.1f}%",
                flush=True,
            )
    return True


def _stat(fn, draws: np.ndarray, **kwargs) -> float:  # noqa: ANN001
    """An arviz diagnostic of ``(chain, draw)`` draws, as a float."""
    ds = xr.Dataset({"x": (("chain", "draw"), draws)})
    return float(fn(ds, **kwargs)["x"])


def _mcse_sd(az, draws: np.ndarray) -> float:  # noqa: ANN001
    """MCSE of the sd: the delta method on the mean of the squared deviations z.

    Var(mean z) = var(z)/ESS(z), and sd = √(mean z), so MCSE(sd) = MCSE(mean z)/(2 sd).
    (arviz 0.23's ``mcse(method="sd")`` fails under numpy 2.4: it calls ``float`` on a
    1-element array.)
    """
    z = (draws - draws.mean()) ** 2
    ess = _stat(az.ess, z, method="mean")
    return float(np.sqrt(z.var(ddof=1) / ess) / (2.0 * np.sqrt(z.mean())))


def part_nuts(args: argparse.Namespace) -> bool:
    """Goal 5's table; True when every feature passes."""
    print(
        f"NUTS: {args.chains} chains × {args.draws} draws, {args.tune} tuning steps each; "
        f"α⁰ = {A0}, s = |A|, default grid {hier.DEFAULT_GRID}\n"
    )
    head = (
        f"{'case':<12}{'feature':<8}{'ctx':>5}{'kids':>6}  {'E quad':>7} {'E nuts':>7} "
        f"{'mcse':>6} {'z':>6}  {'sd quad':>7} {'sd nuts':>7} {'Δsd%':>6} {'mcse%':>6} "
        f"{'ess':>6} {'r̂':>5} {'div':>4}  {'Δ_f quad':>9} {'Δ_f nuts ± mcse':>17}"
        f" {'zΔ':>5} {'sd quad':>8} {'sd nuts':>8} {'secs':>5}  ok"
    )
    print(head)
    print("-" * len(head))
    all_ok = True
    for name, counts in nuts_cases(args.cases).items():
        for r in cross_check(
            counts, chains=args.chains, draws=args.draws, tune=args.tune, seed=args.seed
        ):
            z = (r["n_mean"] - r["q_mean"]) / r["mcse"]
            dsd = r["n_sd"] / r["q_sd"] - 1
            se = np.hypot(r["d_mcse"], r["q_se"])
            z_delta = (r["n_delta"] - r["q_delta"]) / se if se > 0 else 0.0
            ok = abs(z) <= 3 and abs(dsd) <= 0.05
            all_ok &= ok
            print(
                f"{name:<12}{r['feature']:<8}{r['contexts']:>5}{r['children']:>6}  "
                f"{r['q_mean']:7.3f} {r['n_mean']:7.3f} {r['mcse']:6.3f} {z:6.2f}  "
                f"{r['q_sd']:7.3f} {r['n_sd']:7.3f} {100 * dsd:6.1f} "
                f"{100 * r['mcse_sd'] / r['q_sd']:6.1f} {r['ess']:6.0f} {r['rhat']:5.3f} "
                f"{r['div']:4d}  {r['q_delta']:9.5f} {r['n_delta']:9.5f} ± {r['d_mcse']:.5f} "
                f"{z_delta:5.1f}"
                f" {r['q_delta_sd']:8.5f} {r['n_delta_sd']:8.5f} {r['secs']:5.0f}  "
                f"{'yes' if ok else 'NO'}",
                flush=True,
            )
    print(
        "\nok: |E nuts − E quad| ≤ 3 mcse and |sd nuts / sd quad − 1| ≤ 5 % (log κ_f); "
        "Δ_f in nats.  mcse% is NUTS's MCSE of the sd, in % of the sd; zΔ is the "
        "difference of Δ_f's means over √(NUTS mcse² + the quadrature's own Monte Carlo sd²), "
        "the latter from 4 other seeds of its moments (for information: not in ok)."
    )
    print("all ok" if all_ok else "SOME FAIL")
    return all_ok


# ----------------------------------------------------------------------------- sbc
@dataclass(frozen=True)
class Design:
    """A fixed SBC design: C coarse contexts × K values of f, n_cv· counts per child."""

    name: str
    contexts: int
    values: int
    n_actions: int
    #: counts per child: drawn once per design from this range (inclusive), fixed after.
    low: int
    high: int
    #: seeds the draw of the sizes
    seed: int


DESIGNS = {
    "thin": Design("thin", 60, 3, 3, 1, 3, seed=1),
    "mid": Design("mid", 30, 4, 4, 2, 8, seed=2),
    "thick": Design("thick", 12, 3, 3, 25, 60, seed=3),
}


def design_sizes(d: Design) -> np.ndarray:
    """The fixed n_cv· of design ``d``, ``(C, K)`` (its own seed)."""
    rng = np.random.default_rng(d.seed)
    return rng.integers(d.low, d.high + 1, size=(d.contexts, d.values))


def mutual(theta: np.ndarray, sizes: np.ndarray) -> float:
    """Δ_f = Σ_c (n_c/N) I_c(θ), I_c = H(Σ_v p_v θ_cv) − Σ_v p_v H(θ_cv), p_v = n_v/n_c."""

    def h(p: np.ndarray) -> np.ndarray:
        return -np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0).sum(-1)

    n_c = sizes.sum(axis=1)
    p = sizes / n_c[:, None]
    info = h((p[..., None] * theta).sum(axis=1)) - (p * h(theta)).sum(axis=1)
    return float(np.maximum(info, 0.0) @ n_c / n_c.sum())


def simulate(
    d: Design, sizes: np.ndarray, scale: float, rng: np.random.Generator
) -> tuple[xr.DataArray, float, float]:
    """One data set from model (c)'s prior: counts (c, f, action), true Δ_f, true log κ."""
    a0 = np.full(d.n_actions, A0)
    u = rng.random()
    log_kappa = np.log(scale) + np.log(u) - np.log1p(-u)
    kappa = np.exp(log_kappa)
    theta_c = rng.dirichlet(d.values * a0, size=d.contexts)
    alpha = a0 + kappa * theta_c[:, None, :] * np.ones((1, d.values, 1))  # (C, K, A) ≥ α⁰
    g = rng.standard_gamma(alpha)
    theta = g / g.sum(-1, keepdims=True)
    n = rng.multinomial(sizes, theta)
    counts = xr.DataArray(n.astype(float), dims=("c", "f", "action"))
    return counts, mutual(theta, sizes), float(log_kappa)


def sbc_run(d: Design, n_sims: int, n_draws: int, first_seed: int) -> dict:
    """Ranks and HDI coverage of Δ_f and log κ over ``n_sims`` simulated data sets."""
    sizes = design_sizes(d)
    scale = float(d.n_actions)
    ranks_d, ranks_k, cover_d, cover_k, z = [], [], [], [], []
    from bayes_featsel.counts._table import as_table as _as_table

    for i in range(n_sims):
        rng = np.random.default_rng([first_seed + i, d.contexts, d.values])
        counts, true_d, true_k = simulate(d, sizes, scale, rng)
        imp = bfs.feature_importance(
            counts, method="hierarchical", draws=n_draws, seed=first_seed + i, base=np.e
        )
        fi = int(np.flatnonzero(imp.feature.values == "f")[0])
        draws = imp["delta_draws"].values[0, :, fi]
        z.append((true_d - float(imp["delta"][fi])) / float(imp["delta_sd"][fi]))
        ranks_d.append(_rank(draws, true_d, rng))
        lo, hi = imp["delta_hdi"].values[fi]
        cover_d.append(lo <= true_d <= hi)
        lo_k, hi_k = imp["log_kappa_hdi"].values[fi]
        cover_k.append(lo_k <= true_k <= hi_k)
        # log κ's ranks: L draws from the grid posterior (exact to the grid), jittered in
        # the cell so that ties do not pile ranks up
        tab = _as_table(counts).table
        post = hier.fit_kappa(tab, 1, np.full(d.n_actions, A0), scale=scale)
        step = post.log_kappa[1] - post.log_kappa[0]
        k = rng.choice(post.log_kappa, size=n_draws, p=post.weight)
        k = k + rng.uniform(-step / 2, step / 2, size=n_draws)
        ranks_k.append(_rank(k, true_k, rng))
    return dict(
        ranks_d=np.array(ranks_d), ranks_k=np.array(ranks_k),
        cover_d=np.array(cover_d), cover_k=np.array(cover_k), z=np.array(z),
    )  # fmt: skip


def _rank(draws: np.ndarray, truth: float, rng: np.random.Generator) -> int:
    """The number of draws below the truth, ties broken at random (0 … L)."""
    below = int((draws < truth).sum())
    ties = int((draws == truth).sum())
    return below + int(rng.integers(0, ties + 1))


def chi2_uniform(ranks: np.ndarray, n_draws: int, n_bins: int) -> float:
    """χ² p-value of the ranks 0 … L being uniform, in ``n_bins`` equal bins of ranks."""
    edges = np.linspace(0, n_draws + 1, n_bins + 1)
    hist, _ = np.histogram(ranks, bins=edges)
    return float(stats.chisquare(hist).pvalue)


def histogram_line(ranks: np.ndarray, n_draws: int, n_bins: int) -> str:
    """The rank histogram as counts per bin."""
    edges = np.linspace(0, n_draws + 1, n_bins + 1)
    hist, _ = np.histogram(ranks, bins=edges)
    return " ".join(f"{h:3d}" for h in hist)


def part_sbc(args: argparse.Namespace) -> bool:
    """Goal 4's table; True when every design and the pool pass."""
    n_bins = args.bins
    print(
        f"SBC: L = {args.L} draws per fit, {args.sims} data sets per design, ranks in "
        f"{n_bins} bins; α⁰ = {A0}, s = |A|, seeds {args.first_seed}…\n"
    )
    results = {}
    for name in args.designs:
        d = DESIGNS[name]
        sizes = design_sizes(d)
        t0 = time.perf_counter()
        results[name] = sbc_run(d, args.sims, args.L, args.first_seed)
        secs = time.perf_counter() - t0
        print(
            f"design {name}: C = {d.contexts} coarse contexts × K = {d.values} values, "
            f"|A| = {d.n_actions}, n_cv· in [{d.low}, {d.high}] (mean "
            f"{sizes.mean():.1f}, N = {sizes.sum()}), {secs:.0f} s",
            flush=True,
        )
    pooled = {
        k: np.concatenate([r[k] for r in results.values()]) for k in results[args.designs[0]]
    }
    results["pooled"] = pooled
    head = (
        f"{'design':<8}{'sims':>5}  {'p(Δ_f)':>7} {'mean rank':>9} {'p(logκ)':>8} "
        f"{'mean rank':>9}  {'HDI Δ_f':>8} {'HDI logκ':>9}  {'E[z²]':>12} {'E[z]':>6}  ok"
    )
    print("\n" + head)
    print("-" * len(head))
    all_ok = True
    for name, r in results.items():
        n = len(r["ranks_d"])
        p_d = chi2_uniform(r["ranks_d"], args.L, n_bins)
        p_k = chi2_uniform(r["ranks_k"], args.L, n_bins)
        cov_d, cov_k = r["cover_d"].mean(), r["cover_k"].mean()
        z2 = r["z"] ** 2
        z2_se = z2.std(ddof=1) / np.sqrt(n)
        # goal 4 holds on the pooled ≥ 500; each design is shown with the same test
        ok = p_d > 0.01 and p_k > 0.01 and abs(cov_d - 0.94) <= 0.03
        if name == "pooled":
            all_ok &= ok
        print(
            f"{name:<8}{n:>5}  {p_d:7.3f} {r['ranks_d'].mean() / args.L:9.3f} {p_k:8.3f} "
            f"{r['ranks_k'].mean() / args.L:9.3f}  {100 * cov_d:7.1f}% {100 * cov_k:8.1f}%  "
            f"{z2.mean():5.2f} ± {z2_se:4.2f} {r['z'].mean():6.2f}  "
            f"{'yes' if ok else 'NO'}"
        )
    print("\nrank histograms (Δ_f | log κ), pooled:")
    print("  Δ_f  :", histogram_line(pooled["ranks_d"], args.L, n_bins))
    print("  log κ:", histogram_line(pooled["ranks_k"], args.L, n_bins))
    for name in args.designs:
        print(f"  {name:<5}Δ_f:", histogram_line(results[name]["ranks_d"], args.L, n_bins))
    print(
        "\nmean rank: E[rank]/L, 0.5 when calibrated (> 0.5: the posterior is below the "
        "truth).  ok: χ² p > 0.01 for both, and the 94 % HDI of Δ_f covers 94 ± 3 %.  "
        "z = (Δ_true − delta)/delta_sd: E[z²] = 1 for calibrated moments whatever the "
        "posterior's shape (information, not in ok).  With L = 199 draws arviz's HDI "
        "spans ⌊0.94·L⌋ + 1 of them, so a calibrated posterior covers ≈ 187/200 = 93.5 %."
    )
    print("all ok (pooled)" if all_ok else "POOLED FAILS")
    return all_ok


def main() -> None:
    """Parse the arguments and run a part."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--part", choices=["nuts", "sbc", "moments"], required=True)
    p.add_argument("--chains", type=int, default=4)
    p.add_argument("--draws", type=int, default=500)
    p.add_argument("--tune", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cases", nargs="+", default=["readme", "xor", "fresh_noise"])
    p.add_argument("--sims", type=int, default=170)
    p.add_argument("--L", type=int, default=99)
    p.add_argument("--bins", type=int, default=20)
    p.add_argument("--designs", nargs="+", default=list(DESIGNS), choices=list(DESIGNS))
    p.add_argument("--first-seed", type=int, default=0)
    args = p.parse_args()
    print("$ python benchmarks/bench_hierarchical_checks.py " + " ".join(sys.argv[1:]) + "\n")
    t0 = time.perf_counter()
    ok = {"nuts": part_nuts, "sbc": part_sbc, "moments": part_moments}[args.part](args)
    print(f"\n{time.perf_counter() - t0:.0f} s")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
