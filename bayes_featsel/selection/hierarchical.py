r"""The hierarchical Δ_f, model (c): fine contexts shrink toward their coarse context.

Model (c), per feature f and per coarse context c of Φ−f where f takes m_c ≥ 2 observed
values (the children v, fine contexts with mass):

- θ_c ~ Dir(m_c·α⁰): the coarse context's action distribution (the aggregate of its
  observed children's priors);
- θ_cv | θ_c, κ_f ~ Dir(α⁰ + κ_f θ_c): each child's action distribution, pulled toward θ_c
  with strength κ_f (large κ_f: f's values do not change the actions; κ_f → 0: every child
  is its own Dir(α⁰), as in the evidence's fine model);
- n_cv | θ_cv ~ Mult: the optimal actions counted in the child;
- κ_f/(κ_f + s) ~ Uniform(0, 1): a scale-free hyperprior (log κ_f − log s is standard
  logistic), s = the number of actions by default (``kappa_scale``): one pseudo-count per
  action.

The α⁰ in θ_cv's prior is an offset that a plain Dir(κ_f θ_c) lacks: without it a
child seen once has likelihood θ_ca at every κ_f, so thin data (most children seen once or
twice) would say nothing about κ_f.  Coarse contexts where f takes one observed value add 0
to Δ_f (the value's weight is 1) and carry no information on how the values differ, so they
are left out of κ_f's likelihood.

θ_cv is integrated in closed form and θ_c exactly (:mod:`bayes_featsel._kernels.
hierarchical`: a polynomial expansion) up to 400 counts per coarse context; beyond, by
importance sampling from a t proposal at the Laplace mode of θ_c's posterior (fixed seeds,
common to every κ).  κ_f is integrated by quadrature on a uniform grid of log κ_f
(``kappa_grid``: offsets from log s and a number of points), evaluated where the posterior
has mass and refined where it is narrower than the grid step (:func:`_adaptive_grid`):
deterministic, and exact to the grid where θ_c's integral is exact.

Δ_f = Σ_c (n_c/N) I_c(A; F), I_c = H(Σ_v p_v θ_cv) − Σ_v p_v H(θ_cv), p_v = n_cv/n_c (the
data's weights, as in model (b)): a conditional mutual information, ≥ 0 in every joint draw
of (κ_f, θ_c, θ_cv).  Given κ_f the coarse contexts are independent, so
E[Δ_f] = Σ_k w_k Σ_c (n_c/N) E[I_c | κ_k] and, by the law of total variance,
Var[Δ_f] = Σ_k w_k Σ_c (n_c/N)² Var[I_c | κ_k] + Σ_k w_k (E[Δ_f | κ_k] − E[Δ_f])², w_k the
grid posterior of κ_f.  The conditional moments of I_c are Monte Carlo averages over joint
draws of (θ_c, θ_cv) with a fixed seed, computed once per distinct count pattern.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bayes_featsel._kernels import hierarchical as kernels
from bayes_featsel._kernels import tables

__all__ = [
    "DEFAULT_GRID",
    "FITS",
    "KappaPosterior",
    "check_grid",
    "check_scale",
    "fit_kappa",
    "hierarchical_draws",
    "hierarchical_moments",
    "log_prior",
]

#: How κ_f is integrated: by quadrature on the grid, or by sampling model (c) with NUTS.
FITS = ("quadrature", "nuts")

#: Default grid of log κ_f: offsets from log s (lowest, highest) and the number of points.
DEFAULT_GRID = (-15.0, 15.0, 61)

#: The adaptive grid (:func:`_adaptive_grid`): the coarse pass's stride, the log posterior
#: below the top that counts as no mass, the fewest effective points before a zoom, and
#: the points of a zoom.
_COARSE = 4
_NEGLIGIBLE = 40.0
_MIN_POINTS = 12
_ZOOM = 32

#: Added to a pattern's seed for its moments (its likelihood's IS uses the seed itself).
_MOMENT_SEED = 20_020_101

#: Grid points whose posterior weight is below this carry no moments (their mass is
#: renormalised away; 61 such points hold < 1e-7 in all).
_ACTIVE = 1e-9

#: The Monte Carlo of the conditional moments: a distinct count pattern shared by contexts
#: of total weight W_p (Σ w_c²: V_p) gets N_p = W_p²/V_p "effective contexts" and
#: _MOMENT_PER_CONTEXT·N_p draws (at least _MOMENT_SAMPLES[0], at most [1]), so that the
#: Monte Carlo error of E[Δ_f] is about 1/√_MOMENT_PER_CONTEXT = 5 % of its posterior sd;
#: they are shared out over the grid in proportion to κ_f's posterior (at least
#: _MOMENT_FLOOR at every active point).  Above _MOMENT_BUDGET child draws per feature, every
#: pattern's share is scaled down alike (the error then grows as the square root).
_MOMENT_PER_CONTEXT = 1000
_MOMENT_SAMPLES = (256, 1 << 16)
_MOMENT_FLOOR = 16
_MOMENT_BUDGET = 1 << 23


def check_scale(scale: object, n_actions: int) -> float:
    """The hyperprior's scale s: None → the number of actions; else a finite number > 0."""
    from bayes_featsel._checks import check_real

    if scale is None:
        return float(n_actions)
    return check_real(scale, "kappa_scale", 0.0, np.inf, closed="neither")


def check_grid(grid: object) -> tuple[float, float, int]:
    """``kappa_grid``: (lowest, highest) offsets of log κ from log s and a number of points."""
    if grid is None:
        return DEFAULT_GRID
    try:
        lo, hi, n = grid  # type: ignore[misc]
    except (TypeError, ValueError):
        raise TypeError(
            "kappa_grid must be (lowest, highest, points): offsets of log κ from log s and "
            f"a number of grid points, got {grid!r}"
        ) from None
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise TypeError(f"kappa_grid: the number of points must be an int, got {n!r}")
    lo_f, hi_f = float(lo), float(hi)
    if not (np.isfinite(lo_f) and np.isfinite(hi_f)) or not lo_f < hi_f:
        raise ValueError(
            f"kappa_grid: need finite lowest < highest offsets of log κ, got {lo!r}, {hi!r}"
        )
    if not 8 <= int(n) <= 2001:
        raise ValueError(f"kappa_grid: the number of points must be in [8, 2001], got {n}")
    if lo_f > -4.0 or hi_f < 4.0:
        raise ValueError(
            "kappa_grid: the grid must cover at least log s ± 4 (the hyperprior's central "
            f"96 %), got offsets {lo_f:g} to {hi_f:g}"
        )
    if max(-lo_f, hi_f) > 60.0:
        raise ValueError(
            f"kappa_grid: offsets beyond ±60 of log s overflow κ, got {lo_f:g} to {hi_f:g}"
        )
    return lo_f, hi_f, int(n)


def check_options(options: dict, n_actions: int) -> dict:
    """The checked options of ``feature_importance(method="hierarchical")``."""
    from bayes_featsel._checks import check_choice

    fit = "quadrature" if options.get("fit") is None else options["fit"]
    check_choice(fit, "fit", FITS)
    given = options.get("given")
    if given is not None and not isinstance(given, str):
        if not isinstance(given, (list, tuple, set, frozenset)):
            raise TypeError(
                "given must be None, 'bayes' or a list of feature names, got "
                f"{type(given).__name__}"
            )
        given = list(given)
    elif isinstance(given, str) and given != "bayes":
        raise ValueError(
            f"given must be None, 'bayes' or a list of feature names, got {given!r} (a "
            "single feature is given=[name])"
        )
    return {
        "kappa_scale": check_scale(options.get("kappa_scale"), n_actions),
        "kappa_grid": check_grid(options.get("kappa_grid")),
        "fit": fit,
        "given": given,
    }


def conditioning_sets(features: list, given: list | None) -> list[list]:
    """The features each Δ_f is conditioned on: all others, or ``given`` (without f).

    Feature f ∈ given is compared with given − f, a feature outside it with given.
    """
    if given is None:
        return [[g for g in features if g != f] for f in features]
    unknown = [g for g in given if g not in features]
    if unknown:
        raise ValueError(f"given: {unknown} are not feature dims of the counts {features}")
    return [[g for g in features if g in given and g != f] for f in features]


def kappa_variables(kappa: np.ndarray) -> dict:
    """The result's variables of log κ_f from rows (mean, sd, HDI lower, HDI higher)."""
    return {
        "log_kappa": ("feature", kappa[:, 0]),
        "log_kappa_sd": ("feature", kappa[:, 1]),
        "log_kappa_hdi": (("feature", "hdi"), kappa[:, 2:4]),
    }


def log_prior(log_kappa: np.ndarray, scale: float) -> np.ndarray:
    r"""Log density of log κ when κ/(κ + s) ~ U(0, 1): log(s·κ/(κ + s)²)."""
    z = log_kappa - np.log(scale)
    return z - 2.0 * np.logaddexp(0.0, z)


def children(table: tables.Table, j: int) -> tuple[np.ndarray, np.ndarray]:
    """The fine contexts of the coarse contexts (Φ−f) with ≥ 2 of them: (rows, starts)."""
    order, starts = tables.leave_out_groups(table, j)
    sizes = np.diff(starts)
    multi = np.flatnonzero(sizes >= 2)
    if not multi.size:
        return np.zeros((0, table.rows.shape[1])), np.zeros(1, np.int64)
    size = sizes[multi]
    first = np.r_[0, np.cumsum(size)[:-1]]
    index = np.repeat(starts[multi] - first, size) + np.arange(int(size.sum()))
    rows = np.ascontiguousarray(table.rows[order[index]], dtype=np.float64)
    return rows, np.r_[first, size.sum()].astype(np.int64)


def patterns(
    rows: np.ndarray, starts: np.ndarray, exchangeable: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The distinct coarse contexts: rows, starts, seeds, and each context's pattern index.

    Model (c) is exchangeable in the children, and in the actions when every action has the
    same α⁰ (``exchangeable``): contexts equal up to those permutations have equal
    likelihoods and moments.  The canonical form sorts the children (and the actions);
    an imperfect one only shares less work.  A pattern's seed (of the Monte Carlo of its
    moments) is a checksum of its canonical form, so the estimate does not depend on the
    order of the data (dense and sparse counts agree).
    """
    seen: dict[bytes, int] = {}
    blocks: list[np.ndarray] = []
    seeds: list[int] = []
    index = np.empty(len(starts) - 1, dtype=np.int64)
    for g in range(len(starts) - 1):
        block = rows[starts[g] : starts[g + 1]]
        for _ in range(2 if exchangeable else 1):
            block = block[np.lexsort(block.T[::-1])]
            if exchangeable:
                block = block[:, np.lexsort(block[::-1])]
        block = block[np.lexsort(block.T[::-1])]
        key = block.shape[0].to_bytes(4, "little") + block.tobytes()
        at = seen.get(key)
        if at is None:
            at = seen[key] = len(blocks)
            blocks.append(block)
            seeds.append(zlib.crc32(key))
        index[g] = at
    if not blocks:
        return rows, starts, np.zeros(0, np.int64), index
    sizes = np.array([len(b) for b in blocks])
    return (
        np.ascontiguousarray(np.concatenate(blocks)),
        np.r_[0, np.cumsum(sizes)].astype(np.int64),
        np.array(seeds, dtype=np.int64),
        index,
    )


@dataclass(frozen=True)
class KappaPosterior:
    """The grid posterior of log κ_f of one feature, and the data it came from.

    Attributes
    ----------
    log_kappa : np.ndarray
        ``(K,)`` the grid of log κ_f.
    weight : np.ndarray
        ``(K,)`` posterior probabilities (sum 1).
    log_likelihood : np.ndarray
        ``(K,)`` Σ_c log p(n_c·· | κ) (action sequences).
    rows, starts : np.ndarray
        The children of the coarse contexts with ≥ 2 of them, grouped.
    pattern_rows, pattern_starts, pattern_seeds, pattern : np.ndarray
        The distinct contexts, their seeds, and each context's index among them.
    """

    log_kappa: np.ndarray
    weight: np.ndarray
    log_likelihood: np.ndarray
    rows: np.ndarray
    starts: np.ndarray
    pattern_rows: np.ndarray
    pattern_starts: np.ndarray
    pattern_seeds: np.ndarray
    pattern: np.ndarray

    @property
    def mean(self) -> float:
        """E[log κ_f]."""
        return float(self.weight @ self.log_kappa)

    @property
    def sd(self) -> float:
        """The posterior sd of log κ_f."""
        return float(np.sqrt(max(self.weight @ (self.log_kappa - self.mean) ** 2, 0.0)))

    def hdi(self, prob: float) -> tuple[float, float]:
        """The shortest interval of log κ_f holding ``prob`` of the posterior.

        The density is the grid's, linear between grid points (the quadrature's
        interpolant); the interval is found on 16 sub-points per grid cell.
        """
        u, w = self.log_kappa, self.weight
        fine = np.linspace(u[0], u[-1], 16 * (len(u) - 1) + 1)
        dens = np.interp(fine, u, w)
        cdf = np.r_[0.0, np.cumsum((dens[1:] + dens[:-1]) / 2)]
        cdf /= cdf[-1]
        # each left end's right end, by the CDF's linear interpolation: the width is then
        # a smooth function of the left end, and its minimum well placed
        target = cdf + prob
        ok = target <= 1.0
        right = np.interp(target[ok], cdf, fine)
        width = right - fine[ok]
        best = int(np.argmin(width))
        return float(fine[ok][best]), float(right[best])


def fit_kappa(
    table: tables.Table,
    j: int,
    a0: np.ndarray,
    *,
    scale: float,
    grid: tuple[float, float, int] = DEFAULT_GRID,
) -> KappaPosterior:
    """The grid posterior of log κ_f of feature ``j`` (the table's j-th feature)."""
    rows, starts = children(table, j)
    lo, hi, n = grid
    u = np.log(scale) + np.linspace(lo, hi, n)
    exchangeable = bool(np.all(a0 == a0[0]))
    p_rows, p_starts, p_seeds, pattern = patterns(rows, starts, exchangeable)
    if len(starts) > 1:
        count = np.bincount(pattern, minlength=len(p_starts) - 1).astype(np.float64)

        def log_likelihood(points: np.ndarray) -> np.ndarray:
            return count @ kernels.log_marginal(p_rows, p_starts, a0, points, p_seeds)

        u, ll = _adaptive_grid(u, log_likelihood, scale)
    else:  # f never varies within a coarse context: the data say nothing on κ_f
        ll = np.zeros(n)
    lp = ll + log_prior(u, scale)
    w = np.exp(lp - lp.max())
    return KappaPosterior(u, w / w.sum(), ll, rows, starts, p_rows, p_starts, p_seeds, pattern)


def _adaptive_grid(
    u: np.ndarray, log_likelihood: Callable[[np.ndarray], np.ndarray], scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """The part of the grid that holds κ_f's posterior, and the log likelihood there.

    Every ``_COARSE``-th point is evaluated first; the grid is then evaluated between the
    coarse neighbours of the points within ``_NEGLIGIBLE`` nats of the top (the rest holds
    less than e^-40 of the mass each).  Where that leaves fewer than ``_MIN_POINTS``
    effective points (1/Σw²: a posterior narrower than the grid step, as thick data give),
    the same span is evaluated on ``_ZOOM`` points instead, so that the quadrature resolves
    it.
    """
    n = len(u)
    coarse = np.unique(np.r_[np.arange(0, n, _COARSE), n - 1])
    lpc = log_likelihood(u[coarse]) + log_prior(u[coarse], scale)
    kept = np.flatnonzero(lpc >= lpc.max() - _NEGLIGIBLE)
    first = coarse[max(kept[0] - 1, 0)]
    last = coarse[min(kept[-1] + 1, len(coarse) - 1)]
    known = dict(zip(coarse.tolist(), (lpc - log_prior(u[coarse], scale)).tolist(), strict=True))
    span = np.arange(first, last + 1)
    todo = np.array([i for i in span if i not in known], dtype=np.int64)
    if todo.size:
        known.update(zip(todo.tolist(), log_likelihood(u[todo]).tolist(), strict=True))
    grid, ll = u[span], np.array([known[i] for i in span])
    lp = ll + log_prior(grid, scale)
    w = np.exp(lp - lp.max())
    w /= w.sum()
    if 1.0 / (w @ w) >= _MIN_POINTS:
        return grid, ll
    inside = np.flatnonzero(lp >= lp.max() - _NEGLIGIBLE)
    lo = grid[max(inside[0] - 1, 0)]
    hi = grid[min(inside[-1] + 1, len(grid) - 1)]
    zoom = np.linspace(lo, hi, _ZOOM)
    return zoom, log_likelihood(zoom)


def _context_weights(post: KappaPosterior, n_total: float) -> np.ndarray:
    """n_c / N of each multi-child coarse context."""
    if len(post.starts) == 1:
        return np.zeros(0)
    return np.add.reduceat(post.rows.sum(axis=1), post.starts[:-1]) / n_total


def hierarchical_moments(
    post: KappaPosterior, a0: np.ndarray, n_total: float, *, within_only: bool = False
) -> tuple[float, float, float]:
    """E[Δ_f], Var[Δ_f] (κ_f's uncertainty included: total variance) and E's MC error.

    In nats, nats² and nats.  The Monte Carlo standard error of E[Δ_f] is
    (Σ_k w_k² Σ_p W_p² Var_pk / n_pk)^½ over patterns p and grid points k.
    ``within_only`` drops the across-κ term Var_κ(E[Δ_f | κ]) (for tests: the variance is
    then too small wherever κ_f is uncertain).
    """
    if len(post.starts) == 1:
        return 0.0, 0.0, 0.0
    n_patterns = len(post.pattern_starts) - 1
    weight = _context_weights(post, n_total)
    w1 = np.bincount(post.pattern, weights=weight, minlength=n_patterns)
    w2 = np.bincount(post.pattern, weights=weight * weight, minlength=n_patterns)
    samples = _samples(post, w1, w2)
    w = np.where(samples.max(axis=0) >= 2, post.weight, 0.0)
    w /= w.sum()
    mean_p, var_p = kernels.context_moments(
        post.pattern_rows, post.pattern_starts, a0, post.log_kappa, samples,
        post.pattern_seeds + _MOMENT_SEED,
    )  # fmt: skip
    # Σ_c over contexts = Σ_patterns (Σ of their contexts' weights) × moments
    cond_mean = w1 @ mean_p  # (K,) E[Δ_f | κ_k]
    cond_var = w2 @ var_p  # (K,) Var[Δ_f | κ_k]
    mean = float(w @ cond_mean)
    var = float(w @ cond_var)
    if not within_only:
        var += float(w @ (cond_mean - mean) ** 2)
    ratio = np.where(samples >= 2, var_p / np.maximum(samples, 1), 0.0)
    mcse = float(np.sqrt((w * w) @ ((w1 * w1) @ ratio)))
    return mean, var, mcse


def _samples(post: KappaPosterior, w1: np.ndarray, w2: np.ndarray) -> np.ndarray:
    """Draws per distinct pattern and grid point, (P, K) (see ``_MOMENT_PER_CONTEXT``)."""
    effective = np.where(w2 > 0, w1 * w1 / np.where(w2 > 0, w2, 1.0), 1.0)
    per = np.clip(np.ceil(_MOMENT_PER_CONTEXT * effective), *_MOMENT_SAMPLES)
    children = np.diff(post.pattern_starts)
    work = float(per @ children)
    if work > _MOMENT_BUDGET:
        per = np.maximum(np.floor(per * (_MOMENT_BUDGET / work)), _MOMENT_SAMPLES[0])
    n = np.ceil(per[:, None] * post.weight[None, :]).astype(np.int64)
    return np.where(post.weight[None, :] > _ACTIVE, np.maximum(n, _MOMENT_FLOOR), 0)


def nuts_estimate(t):
    """``fit="nuts"``: :func:`bayes_featsel.selection.hierarchical_nuts.nuts_estimate`."""
    from bayes_featsel.selection.hierarchical_nuts import nuts_estimate

    return nuts_estimate(t)


def systematic(weight: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """The grid index of each of ``n`` draws of κ: systematic resampling of the weights."""
    c = np.cumsum(weight)
    c[-1] = 1.0
    return np.searchsorted(c, (rng.random() + np.arange(n)) / n).astype(np.int64)


def hierarchical_draws(
    post: KappaPosterior, a0: np.ndarray, n_total: float, n_draws: int, rng: np.random.Generator
) -> np.ndarray:
    """Joint draws of (κ_f, θ_c, θ_cv) → draws of Δ_f (nats), in random order."""
    if len(post.starts) == 1:
        return np.zeros(n_draws)
    idx = rng.permutation(systematic(post.weight, n_draws, rng))
    order = np.argsort(idx, kind="stable").astype(np.int64)
    kstart = np.searchsorted(idx[order], np.arange(len(post.log_kappa) + 1)).astype(np.int64)
    seed = int(rng.integers(2**31 - 1))
    out = kernels.context_draws(post.rows, post.starts, a0, post.log_kappa, order, kstart, seed)
    return out / n_total
