"""Seaborn figures in the paper's style for the experiments' Datasets (a leaf module).

Each function takes ``ax=None`` (a new figure when None) and returns the axes, as seaborn
does.  matplotlib and seaborn are imported inside the functions, so importing the library
does not pull in a plotting backend.

Figures 2 and 4 summarise the runs at each episode or task by a line and a band, chosen with
``band=`` from :data:`BANDS` (:func:`band_description` says what each one is).  Every band is
clipped to the range of the runs at each x, so it never reaches values no run took: on these
heavy-tailed returns the paper's mean ± 1 sd would otherwise reach far above the best run.
Their return axis is chosen from the values drawn (linear when they all lie within ±100, else
symmetric-logarithmic), and its label names the scale as drawn.  Priors, feature sets and
learners are coloured by :data:`PRIOR_COLORS` (:func:`prior_palette`), one fixed
colour-blind-safe colour each in every figure; features by :func:`feature_palette`, one fixed
colour per feature of the default domain.
"""

from __future__ import annotations

import colorsys
from collections.abc import Iterable
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import SeedLike, check_choice, check_int, check_seed
from bayes_featsel._docstrings import fill_doc

__all__ = [
    "BANDS", "OKABE_ITO", "PRIOR_COLORS", "band_description", "band_interval", "feature_palette",
    "plot_fig2", "plot_fig3", "plot_fig4", "plot_fig5", "plot_history", "plot_importance",
    "prior_palette",
]  # fmt: skip

LABELS = {
    "uniform": "uniform", "phi1": "φ1", "phi2": "φ2", "phi3": "φ3", "phi4": "φ4",
    "phi4_pooled": "φ4 pooled", "phi5x5": "5×5", "phi5x5_pooled": "5×5 pooled",
}  # fmt: skip

#: The bands of Figs. 2 and 4: ``"ci"`` (default) the mean with a 95 % bootstrap interval of
#: the mean, ``"quantile"`` the median with the 10–90 % quantile band of the runs, ``"sd"`` the
#: paper's mean ± 1 sd (clipped to the runs' range).
BANDS: tuple[str, ...] = ("ci", "quantile", "sd")

_CI_LEVEL = 95.0  # per cent, as seaborn's errorbar=("ci", 95)
_QUANTILES = (0.1, 0.9)

_DESCRIPTIONS = {
    "ci": (
        "mean over runs with a 95 % bootstrap interval of the mean (2.5–97.5 % percentiles "
        "of the means of the runs resampled with replacement)"
    ),
    "quantile": "median over runs with the band from the 10 % to the 90 % quantile of the runs",
    "sd": (
        "mean over runs ± 1 standard deviation of the runs (the paper's band), clipped to "
        "the runs' range"
    ),
}

_AXIS_LABELS = {
    "ci": "mean and 95 % CI of the mean over {n} runs",
    "quantile": "median and 10–90 % quantile band of {n} runs",
    "sd": "mean ± 1 sd over {n} runs (clipped to the runs' range)",
}

#: Width of the linear part of the symlog return axis of Figs. 2 and 4.
_LINTHRESH = 100

#: Okabe & Ito's eight colours ("Color Universal Design", 2008), chosen to stay apart under
#: the common colour-vision deficiencies (protan-, deuteran- and tritanopia).
OKABE_ITO: dict[str, str] = {
    "black": "#000000", "orange": "#E69F00", "sky blue": "#56B4E9", "bluish green": "#009E73",
    "yellow": "#F0E442", "blue": "#0072B2", "vermillion": "#D55E00",
    "reddish purple": "#CC79A7",
}  # fmt: skip

#: The one colour of each prior (Fig. 2), feature set (Fig. 3) and learner (Fig. 4), from
#: :data:`OKABE_ITO`.  A learner has the colour of its prior: ``uniform`` (plain ε-greedy) that
#: of the uniform prior, ``full`` (the prior over all ten features) that of φ4.  The pooled
#: priors of φ4 and of phi5x5 share one colour: each is the pooled prior of its φ_full, and a
#: figure holds only one of them.  Other names get :func:`prior_palette`'s free colours.
PRIOR_COLORS: dict[str, str] = {
    "uniform": OKABE_ITO["black"], "phi1": OKABE_ITO["sky blue"], "phi2": OKABE_ITO["blue"],
    "phi3": OKABE_ITO["bluish green"], "phi4": OKABE_ITO["reddish purple"],
    "phi4_pooled": OKABE_ITO["vermillion"], "phi5x5_pooled": OKABE_ITO["vermillion"],
    "phi5x5": OKABE_ITO["yellow"], "full": OKABE_ITO["reddish purple"],
    "adaptive": OKABE_ITO["orange"],
}  # fmt: skip

#: The order in which names outside :data:`PRIOR_COLORS` take the colours no name holds
#: (black stays the uniform prior's).
_FREE_ORDER = ("sky blue", "blue", "bluish green", "reddish purple", "vermillion", "orange",
               "yellow")  # fmt: skip


def _axes(ax: Any, figsize: tuple[float, float] = (6.4, 4.2)):
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def _palette(n: int):
    import seaborn as sns

    return sns.color_palette("colorblind", n)


def _golden_hue(k: int) -> tuple[float, float, float]:
    """The ``k``-th of a fixed sequence of hues: golden-ratio steps round the hue circle."""
    return colorsys.hls_to_rgb((0.11 + 0.618034 * k) % 1.0, 0.45, 0.7)


def prior_palette(names: Iterable[str]) -> dict[str, tuple[float, float, float]]:
    """The colour of each prior, feature set or learner in ``names``, the same in every figure.

    A name of :data:`PRIOR_COLORS` gets its colour there, unless an earlier name in ``names``
    already holds that colour; the other names get, in the order given, the Okabe–Ito colours
    that no name in ``names`` holds (sky blue, blue, bluish green, reddish purple, vermillion,
    orange, yellow; black is the uniform prior's), then further hues from a fixed sequence.
    So every colour of one call is distinct, and a name keeps its colour across figures.

    Parameters
    ----------
    names : iterable of str
        Prior names (Fig. 2's ``prior``), feature-set names (Fig. 3's ``feature_set``) or
        learner names (Fig. 4's ``learner``).

    Returns
    -------
    dict
        Name → RGB tuple, in the order of ``names`` (duplicates dropped).
    """
    from matplotlib.colors import to_rgb

    order = list(dict.fromkeys(str(n) for n in names))
    palette: dict[str, tuple[float, float, float]] = {}
    held: set[str] = set()
    for name in order:
        color = PRIOR_COLORS.get(name)
        if color is not None and color not in held:
            palette[name] = to_rgb(color)
            held.add(color)
    free = [OKABE_ITO[c] for c in _FREE_ORDER if OKABE_ITO[c] not in held]
    extra = 0
    for name in order:
        if name in palette:
            continue
        if free:
            palette[name] = to_rgb(free.pop(0))
        else:
            palette[name] = _golden_hue(extra)
            extra += 1
    return {name: palette[name] for name in order}


def band_description(band: str) -> str:
    """One sentence saying what the line and the band of ``band`` are (for summary.md).

    Parameters
    ----------
    band : {"ci", "quantile", "sd"}
        One of :data:`BANDS`.

    Returns
    -------
    str
        A lower-case phrase without a final full stop, to be set into a sentence, e.g.
        ``"mean over runs with a 95 % bootstrap interval of the mean (...)"``.
    """
    return _DESCRIPTIONS[check_choice(band, "band", BANDS)]


def _band_label(band: str, n_runs: int) -> str:
    return _AXIS_LABELS[band].format(n=n_runs)


def _bootstrap_ci(x: np.ndarray, rng: np.random.Generator, n_boot: int):
    """Percentile interval of the mean over the last axis, from ``n_boot`` resamples.

    The same ``n_boot`` resamples of the runs serve every other index (whole curves are
    resampled); at each x the interval is that of seaborn's ``errorbar=("ci", 95)``.
    """
    n = x.shape[-1]
    idx = rng.integers(0, n, size=(n_boot, n))
    weights = np.zeros((n_boot, n))
    np.add.at(weights, (np.arange(n_boot)[:, None], idx), 1.0 / n)
    means = x @ weights.T  # (..., n_boot): the mean of each resample
    half = _CI_LEVEL / 2
    return np.percentile(means, [50 - half, 50 + half], axis=-1)


def band_interval(
    da: xr.DataArray,
    band: str = "ci",
    *,
    dim: str = "run",
    seed: SeedLike = 0,
    n_boot: int = 1000,
) -> xr.Dataset:
    """The line and band of Figs. 2 and 4: a centre and a band over ``dim`` at each point.

    Parameters
    ----------
    da : xr.DataArray
        Values with a ``dim`` dim (the runs).
    band : {"ci", "quantile", "sd"}
        ``"ci"``: the mean, with the 95 % percentile bootstrap interval of the mean (``n_boot``
        resamples of the runs with replacement, drawn once from ``seed`` and shared by every
        point; seaborn's ``errorbar=("ci", 95)``).  ``"quantile"``: the median, with the
        10 % and 90 % quantiles of the runs (numpy's linear interpolation).  ``"sd"``: the
        mean ± 1 standard deviation of the runs (ddof=1; 0 for a single run).
    dim : str
        The dim summarised.
    seed : int, np.random.Generator or None
        Seed of the bootstrap (``"ci"`` only).
    n_boot : int
        Number of bootstrap resamples (``"ci"`` only).

    Returns
    -------
    xr.Dataset
        ``center``, ``lower`` and ``upper``, with ``dim`` gone.  ``lower`` and ``upper`` are
        clipped to the minimum and maximum over ``dim`` at each point, so the band never
        leaves the range of the runs (the sd band does otherwise on skewed data).
    """
    check_choice(band, "band", BANDS)
    n_boot = check_int(n_boot, "n_boot", 1)
    if dim not in da.dims:
        raise ValueError(f"da must have the dim {dim!r}, got dims {list(da.dims)}")
    x = np.asarray(da.transpose(..., dim).values, dtype=float)
    n = x.shape[-1]
    if band == "ci":
        center = x.mean(axis=-1)
        lower, upper = _bootstrap_ci(x, check_seed(seed), n_boot)
    elif band == "quantile":
        center = np.median(x, axis=-1)
        lower, upper = np.quantile(x, _QUANTILES, axis=-1)
    else:
        center = x.mean(axis=-1)
        sd = x.std(axis=-1, ddof=1 if n > 1 else 0)
        lower, upper = center - sd, center + sd
    lower = np.clip(lower, x.min(axis=-1), x.max(axis=-1))
    upper = np.clip(upper, x.min(axis=-1), x.max(axis=-1))
    template = da.isel({dim: 0}, drop=True).transpose(*[d for d in da.dims if d != dim])
    out = xr.Dataset(
        {
            name: template.copy(data=values)
            for name, values in (("center", center), ("lower", lower), ("upper", upper))
        }
    )
    out.attrs = {"band": band, "description": band_description(band), "n_runs": n}
    return out


def _format_return(value: float, _pos: Any = None) -> str:
    """``-20000`` → ``"−20 000"`` (thin-space thousands, a true minus)."""
    text = f"{abs(value):,.0f}".replace(",", "\u2009")
    return text if value >= 0 else f"\u2212{text}"


def _return_axis(ax: Any, band: str, n_runs: int, values: np.ndarray) -> None:
    """Return axis fitted to ``values`` (every centre and band edge drawn), labelled as drawn.

    Values all within ±100 (``_LINTHRESH``): a linear axis.  Otherwise a symlog axis (linear
    within ±100, logarithmic beyond) with labelled ticks at 1, 2, 5 × 10^k and minor ticks
    between, its limits the values' range padded by 5 % in the axis' own coordinates; the
    label says which part is drawn: both (the linear part is in view), or only the
    logarithmic part, where the axis is a plain log scale of the returns' magnitude.
    """
    from matplotlib.ticker import FuncFormatter, NullFormatter, SymmetricalLogLocator

    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
    if max(abs(lo), abs(hi)) <= _LINTHRESH:
        ax.set_yscale("linear")
        scale = "linear scale"
    else:
        ax.set_yscale("symlog", linthresh=_LINTHRESH)
        ax.yaxis.set_major_locator(
            SymmetricalLogLocator(linthresh=_LINTHRESH, base=10, subs=(1.0, 2.0, 5.0))
        )
        ax.yaxis.set_minor_locator(SymmetricalLogLocator(
            linthresh=_LINTHRESH, base=10, subs=(3.0, 4.0, 6.0, 7.0, 8.0, 9.0)))  # fmt: skip
        ax.yaxis.set_major_formatter(FuncFormatter(_format_return))
        ax.yaxis.set_minor_formatter(NullFormatter())
        forward = ax.yaxis.get_transform()
        a, b = forward.transform(np.array([lo, hi]))
        pad = 0.05 * (b - a) if b > a else 0.5
        bottom, top = forward.inverted().transform(np.array([a - pad, b + pad]))
        ax.set_ylim(bottom, top)
        if top <= -_LINTHRESH:
            scale = "all negative: log scale of the magnitude"
        elif bottom >= _LINTHRESH:
            scale = "log scale"
        else:
            scale = f"linear within ±{_LINTHRESH}, log scale beyond"
    ax.set_ylabel(f"return (undiscounted)\n{scale}\n{_band_label(band, n_runs)}")
    ax.grid(True, which="major", axis="y", color="0.9", linewidth=0.8)
    ax.set_axisbelow(True)


def _drawn(stats: xr.Dataset) -> np.ndarray:
    """Every value a line or band of ``stats`` draws (centre, lower and upper edges)."""
    return np.concatenate([stats[v].values.ravel() for v in ("center", "lower", "upper")])


#: The ``band``, ``seed``, ``n_boot`` entries and Returns of Figs. 2 and 4 (``{x}``: their x).
_BAND_PARAMETERS = """\
band : {"ci", "quantile", "sd"}
    What line and band to draw (:func:`band_interval`, :func:`band_description`): by
    default the mean with a 95 % bootstrap interval of the mean; the paper's captions use
    ``"sd"``.  Every band is clipped to the runs' range at each {x}.
seed : int, np.random.Generator or None
    Seed of the bootstrap (``band="ci"``).
n_boot : int
    Bootstrap resamples (``band="ci"``).

Returns
-------
matplotlib.axes.Axes"""


@fill_doc(band=_BAND_PARAMETERS.replace("{x}", "episode"))
def plot_fig2(
    ds: xr.Dataset,
    ax: Any = None,
    *,
    smooth: int = 1,
    band: str = "ci",
    seed: SeedLike = 0,
    n_boot: int = 1000,
):
    """Figure 2: return per episode over runs, a line and a band per prior.

    Parameters
    ----------
    ds : xr.Dataset
        Result of :func:`bayes_featsel.experiments.fig2` (``returns``: prior, run, episode).
    ax : matplotlib.axes.Axes, optional
        Where to draw.
    smooth : int
        Width of a moving average over episodes (1: none), taken in each run before the runs
        are summarised.
    {band}
    """
    check_choice(band, "band", BANDS)
    smooth = check_int(smooth, "smooth", 1)
    ax = _axes(ax)
    returns = ds["returns"]
    if smooth > 1:
        returns = returns.rolling(episode=smooth, min_periods=1).mean()
    stats = band_interval(returns, band, dim="run", seed=seed, n_boot=n_boot)
    episodes = ds["episode"].values
    for prior, color in prior_palette(ds["prior"].values.tolist()).items():
        s = stats.sel(prior=prior)
        ax.plot(episodes, s["center"].values, color=color, label=LABELS.get(prior, prior),
                gid=f"center:{prior}")  # fmt: skip
        ax.fill_between(episodes, s["lower"].values, s["upper"].values, color=color,
                        alpha=0.2, linewidth=0, gid=f"band:{prior}")  # fmt: skip
    ax.set_xlabel("episode" if smooth == 1 else f"episode (moving average over {smooth})")
    _return_axis(ax, band, ds.sizes["run"], _drawn(stats))
    ax.set_title(f"Action priors from {ds.attrs.get('training_policies', '?')} training policies")
    ax.legend(title="prior", loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0)
    return ax


def plot_importance(ds: xr.Dataset, ax: Any = None, *, variable: str = "plugin"):
    """Figure 3: Δ_f of each feature within each feature set, as grouped bars.

    Parameters
    ----------
    ds : xr.Dataset
        Result of :func:`bayes_featsel.experiments.fig3`.
    ax : matplotlib.axes.Axes, optional
        Where to draw.
    variable : {"plugin", "posterior"}
        The paper's plug-in Δ_f, or the mean of the coherent posterior of Δ_f (model (b))
        with ±1 sd error bars: an uncertainty band (every draw is ≥ 0), not a test.

    Returns
    -------
    matplotlib.axes.Axes
        Each feature set's bars in its colour of :func:`prior_palette`.
    """
    ax = _axes(ax, (8.0, 4.2))
    sets = ds["feature_set"].values.tolist()
    features = ds["feature"].values.tolist()
    width = 0.8 / len(sets)
    x = np.arange(len(features))
    for k, (fs, color) in enumerate(prior_palette(sets).items()):
        vals = ds[variable].sel(feature_set=fs).values
        err = ds["posterior_sd"].sel(feature_set=fs).values if variable == "posterior" else None
        ax.bar(x + (k - (len(sets) - 1) / 2) * width, np.nan_to_num(vals), width, yerr=err,
               color=color, label=LABELS.get(fs, fs), capsize=2)  # fmt: skip
    ax.axhline(0, color="0.3", linewidth=0.8)
    ax.set_xticks(x, features, rotation=45, ha="right")
    ax.set_ylabel("Δ_f (bits)" if variable == "plugin" else "posterior mean of Δ_f ± 1 sd (bits)")
    title = "plug-in Δ_f (Eq. 5)" if variable == "plugin" else "posterior Δ_f ± 1 sd (model (b))"
    ax.set_title(f"Feature importance: {title}")
    ax.legend(title="feature set")
    return ax


def plot_fig3(ds: xr.Dataset, ax: Any = None, *, variable: str = "plugin"):
    """Figure 3 (alias of :func:`plot_importance`)."""
    return plot_importance(ds, ax, variable=variable)


_PHASES = {"start": "first episode", "end": "last episode"}


@fill_doc(band=_BAND_PARAMETERS.replace("{x}", "task"))
def plot_fig4(
    ds: xr.Dataset,
    ax: Any = None,
    *,
    band: str = "ci",
    seed: SeedLike = 0,
    n_boot: int = 1000,
):
    """Figure 4: return in the first and last episode of each task, a line and band per learner.

    A solid line is the first episode of each task, a dashed one the last.

    Parameters
    ----------
    ds : xr.Dataset
        Result of :func:`bayes_featsel.experiments.fig4` (``returns``: learner, run, task,
        phase).
    ax : matplotlib.axes.Axes, optional
        Where to draw.  The legend goes outside the axes, on the right: give the figure
        ``layout="constrained"`` (as a new one has) so that it is not cut off.
    {band}
    """
    from matplotlib.ticker import MaxNLocator

    check_choice(band, "band", BANDS)
    ax = _axes(ax, (8.0, 4.2))
    stats = band_interval(ds["returns"], band, dim="run", seed=seed, n_boot=n_boot)
    tasks = ds["task"].values
    for learner, color in prior_palette(ds["learner"].values.tolist()).items():
        for phase, style in zip(ds["phase"].values, ("-", "--"), strict=False):
            s = stats.sel(learner=learner, phase=phase)
            ax.plot(tasks, s["center"].values, style, color=color,
                    label=f"{learner}, {_PHASES.get(phase, phase)}",
                    gid=f"center:{learner}:{phase}")  # fmt: skip
            ax.fill_between(tasks, s["lower"].values, s["upper"].values, color=color,
                            alpha=0.15, linewidth=0, gid=f"band:{learner}:{phase}")  # fmt: skip
    ax.set_xlabel("task")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    _return_axis(ax, band, ds.sizes["run"], _drawn(stats))
    ax.set_title("Online feature selection: first and last episode of each task")
    ax.legend(title="learner, episode of the task", fontsize="small",
              loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0)  # fmt: skip
    return ax


def plot_fig5(
    ds: xr.Dataset, ax: Any = None, *, rule: str | None = None, inclusion: bool = False
):
    """Figure 5: share of runs selecting each feature after each task (a heatmap).

    Parameters
    ----------
    ds : xr.Dataset
        Result of :func:`bayes_featsel.experiments.fig5` (``selected``: run, task, feature;
        optionally ``selected_bayes``, the same for ``rule="bayes"``).
    ax : matplotlib.axes.Axes, optional
        Where to draw.
    rule : str, optional
        ``"bayes"`` draws ``selected_bayes`` (the threshold-free rule on the same runs'
        per-task counts); None (default) draws ``selected``, the selector's own rule (the
        paper's ω = mean).  Draw both on two axes to compare; the title names the rule.
    inclusion : bool, default False
        Draw instead ``inclusion_bayes``, ``rule="bayes"``'s posterior inclusion
        probability of each feature after each task, averaged over runs (``rule`` must
        then be None or ``"bayes"``).

    Returns
    -------
    matplotlib.axes.Axes
    """
    import seaborn as sns

    if not isinstance(inclusion, bool | np.bool_):
        raise TypeError(f"inclusion must be True or False, got {inclusion!r}")
    if inclusion:
        return _plot_fig5_inclusion(ds, ax, rule)
    own = _fig5_rule(ds)
    if rule is None or rule == own:
        selected, rule = ds["selected"], own
    elif rule == "bayes" and "selected_bayes" in ds:
        selected = ds["selected_bayes"]
    else:
        rules = [own] + (["bayes"] if "selected_bayes" in ds else [])
        raise ValueError(f"rule: {rule!r} is not one of the rules drawn here, {rules}")
    ax = _axes(ax, (7.5, 3.8))
    share = selected.astype(float).mean("run").transpose("feature", "task")
    sns.heatmap(share.to_pandas(), ax=ax, vmin=0, vmax=1, cmap="gray",
                cbar_kws={"label": "share of runs selecting the feature"})  # fmt: skip
    ax.set_xlabel("task (the selection after it)")
    ax.set_ylabel("feature")
    title = "Features selected during online feature selection"
    ax.set_title(title if rule is None else f"{title}, rule={rule!r}")
    return ax


def _plot_fig5_inclusion(ds: xr.Dataset, ax: Any, rule: str | None) -> Any:
    """Fig. 5's inclusion panel: the mean over runs of ``inclusion_bayes``."""
    import seaborn as sns

    if rule not in (None, "bayes"):
        raise ValueError(f"rule: inclusion probabilities are rule='bayes''s, got {rule!r}")
    if "inclusion_bayes" not in ds:
        raise ValueError("inclusion: this Dataset has no 'inclusion_bayes' (an earlier run)")
    ax = _axes(ax, (7.5, 3.8))
    mean = ds["inclusion_bayes"].mean("run").transpose("feature", "task")
    label = "posterior inclusion probability (mean over runs)"
    sns.heatmap(mean.to_pandas(), ax=ax, vmin=0, vmax=1, cmap="gray", cbar_kws={"label": label})
    ax.set_xlabel("task (the selection after it)")
    ax.set_ylabel("feature")
    ax.set_title("Posterior inclusion probability, rule='bayes'")
    return ax


def _fig5_rule(ds: xr.Dataset) -> str | None:
    """The rule of Fig. 5's ``selected`` (``attrs["rule"]``; None for older files)."""
    rule = ds.attrs.get("rule")
    return None if rule is None else str(rule)


def feature_palette(features: Iterable[str] | None = None) -> dict[str, tuple]:
    """One fixed colour per feature, the same in every figure.

    The default domain's features (the factory's ten, PosUL … Items) always get the first
    colours of seaborn's ``"colorblind"`` palette, in that order.  Other features get, in
    the order given, the colorblind colours that no such feature in ``features`` holds, then
    further colours from a fixed sequence of hues; so a set of features that contains none
    of the default domain's is coloured like the plain colorblind palette.

    Parameters
    ----------
    features : iterable of str, optional
        The features to colour (default: the default domain's features).  Give the same features
        to every panel that shows other features.

    Returns
    -------
    dict
        Feature name → RGB tuple, in the order of ``features`` (duplicates dropped).
    """
    from bayes_featsel.domains import get_domain

    known = get_domain().features
    names = list(dict.fromkeys(str(f) for f in (known if features is None else features)))
    base = _palette(len(known))
    fixed = dict(zip(known, base, strict=True))
    free = [c for f, c in fixed.items() if f not in names]
    palette: dict[str, tuple] = {}
    extra = 0
    for name in names:
        if name in fixed:
            palette[name] = tuple(fixed[name])
        elif free:
            palette[name] = tuple(free.pop(0))
        else:  # golden-ratio steps round the hue circle: distinct and prefix-stable
            palette[name] = _golden_hue(extra)
            extra += 1
    return palette


_HISTORY = {
    "delta": ("Δ_f", "Feature importance after each task (Algorithm 3)"),
    "delta_sd": ("sd of Δ_f", "Posterior sd of Δ_f after each task (Algorithm 3)"),
}


def plot_history(history: xr.Dataset, ax: Any = None, *, variable: str = "delta"):
    """Δ_f (or its sd) of each feature after each task of an online selector.

    Each feature has its colour from :func:`feature_palette`, so two panels of one history
    (``variable="delta"`` and ``"delta_sd"``) colour a feature alike.

    Parameters
    ----------
    history : xr.Dataset
        ``OnlineFeatureSelector.history_`` (``delta``, optional ``delta_sd``, ``omega``).
    ax : matplotlib.axes.Axes, optional
        Where to draw.  The legend goes outside the axes, on the right (give the figure
        ``layout="constrained"``, as a new one has).
    variable : {"delta", "delta_sd"}
        ``"delta"``: Δ_f, with a ±1 sd band where ``delta_sd`` is known and ω dashed;
        ``"delta_sd"``: the sd of Δ_f.

    Returns
    -------
    matplotlib.axes.Axes
    """
    from matplotlib.ticker import MaxNLocator

    check_choice(variable, "variable", tuple(_HISTORY))
    if variable not in history:
        raise ValueError(
            f"history has no {variable!r} (its method gives none); it has {list(history)}"
        )
    ax = _axes(ax, (7.5, 4.2))
    tasks = history["task"].values
    palette = feature_palette(history["feature"].values.tolist())
    for f, color in palette.items():
        d = history[variable].sel(feature=f).values
        ax.plot(tasks, d, color=color, label=f, gid=f"{variable}:{f}")
        if variable == "delta" and "delta_sd" in history:
            s = history["delta_sd"].sel(feature=f).values
            ax.fill_between(tasks, d - s, d + s, color=color, alpha=0.15, linewidth=0)
    if variable == "delta" and "omega" in history:
        ax.plot(tasks, history["omega"].values, "k--", label="ω")
    ylabel, title = _HISTORY[variable]
    ax.set_xlabel("task")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0)
    return ax
