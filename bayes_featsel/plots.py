"""Seaborn figures in the paper's style for the experiments' Datasets (a leaf module).

Each function takes ``ax=None`` (a new figure when None) and returns the axes, as seaborn
does.  matplotlib and seaborn are imported inside the functions, so importing the library
does not pull in a plotting backend.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

__all__ = ["plot_fig2", "plot_fig3", "plot_fig4", "plot_fig5", "plot_history", "plot_importance"]

LABELS = {"uniform": "uniform", "phi1": "φ1", "phi2": "φ2", "phi3": "φ3", "phi4": "φ4"}


def _axes(ax: Any, figsize: tuple[float, float] = (6.4, 4.2)):
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def _palette(n: int):
    import seaborn as sns

    return sns.color_palette("colorblind", n)


def plot_fig2(ds: xr.Dataset, ax: Any = None, *, smooth: int = 1):
    """Figure 2: mean return per episode ±1 sd over runs, one curve per prior.

    Parameters
    ----------
    ds : xr.Dataset
        Result of :func:`bayes_featsel.experiments.fig2`.
    ax : matplotlib.axes.Axes, optional
        Where to draw.
    smooth : int
        Width of a moving average over episodes (1: none).
    """
    ax = _axes(ax)
    returns = ds["returns"]
    if smooth > 1:
        returns = returns.rolling(episode=smooth, min_periods=1).mean()
    mean, sd = returns.mean("run"), returns.std("run")
    for color, prior in zip(_palette(ds.sizes["prior"]), ds["prior"].values, strict=True):
        m, s = mean.sel(prior=prior), sd.sel(prior=prior)
        ax.plot(ds["episode"], m, color=color, label=LABELS.get(prior, prior))
        ax.fill_between(ds["episode"], m - s, m + s, color=color, alpha=0.2, linewidth=0)
    ax.set_xlabel("episode")
    ax.set_ylabel("return (undiscounted)")
    ax.set_yscale("symlog", linthresh=100)
    ax.set_title(f"Action priors from {ds.attrs.get('training_policies', '?')} training policies")
    ax.legend(title="prior")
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
        The paper's plug-in Δ_f, or the posterior mean with ±1 sd error bars.
    """
    ax = _axes(ax, (8.0, 4.2))
    sets = ds["feature_set"].values.tolist()
    features = ds["feature"].values.tolist()
    width = 0.8 / len(sets)
    x = np.arange(len(features))
    for k, (color, fs) in enumerate(zip(_palette(len(sets)), sets, strict=True)):
        vals = ds[variable].sel(feature_set=fs).values
        err = ds["posterior_sd"].sel(feature_set=fs).values if variable == "posterior" else None
        ax.bar(x + (k - (len(sets) - 1) / 2) * width, np.nan_to_num(vals), width, yerr=err,
               color=color, label=LABELS.get(fs, fs), capsize=2)  # fmt: skip
    ax.axhline(0, color="0.3", linewidth=0.8)
    ax.set_xticks(x, features, rotation=45, ha="right")
    ax.set_ylabel("Δ_f (bits)")
    title = "plug-in Δ_f (Eq. 5)" if variable == "plugin" else "posterior Δ_f ± 1 sd"
    ax.set_title(f"Feature importance: {title}")
    ax.legend(title="feature set")
    return ax


def plot_fig3(ds: xr.Dataset, ax: Any = None, *, variable: str = "plugin"):
    """Figure 3 (alias of :func:`plot_importance`)."""
    return plot_importance(ds, ax, variable=variable)


def plot_fig4(ds: xr.Dataset, ax: Any = None):
    """Figure 4: return in the first and last episode of each task, mean ±1 sd over runs.

    Parameters
    ----------
    ds : xr.Dataset
        Result of :func:`bayes_featsel.experiments.fig4`.
    ax : matplotlib.axes.Axes, optional
        Where to draw.
    """
    ax = _axes(ax)
    returns = ds["returns"]
    mean, sd = returns.mean("run"), returns.std("run")
    tasks = ds["task"].values
    colors = _palette(ds.sizes["learner"])
    for color, learner in zip(colors, ds["learner"].values, strict=True):
        for phase, style in zip(ds["phase"].values, ("-", "--"), strict=False):
            m = mean.sel(learner=learner, phase=phase)
            s = sd.sel(learner=learner, phase=phase)
            ax.plot(tasks, m, style, color=color, label=f"{learner} ({phase})")
            ax.fill_between(tasks, m - s, m + s, color=color, alpha=0.15, linewidth=0)
    ax.set_xlabel("task")
    ax.set_ylabel("return (undiscounted)")
    ax.set_yscale("symlog", linthresh=100)
    ax.set_title("Online feature selection: first and last episode of each task")
    ax.legend(fontsize="small")
    return ax


def plot_fig5(ds: xr.Dataset, ax: Any = None):
    """Figure 5: share of runs selecting each feature after each task (a heatmap).

    Parameters
    ----------
    ds : xr.Dataset
        Result of :func:`bayes_featsel.experiments.fig5` (``selected``: run, task, feature).
    ax : matplotlib.axes.Axes, optional
        Where to draw.
    """
    import seaborn as sns

    ax = _axes(ax, (7.5, 3.8))
    share = ds["selected"].astype(float).mean("run").transpose("feature", "task")
    sns.heatmap(
        share.to_pandas(), ax=ax, vmin=0, vmax=1, cmap="gray", cbar_kws={"label": "share of runs"}
    )
    ax.set_xlabel("task")
    ax.set_ylabel("feature")
    ax.set_title("Features selected during online feature selection")
    return ax


def plot_history(history: xr.Dataset, ax: Any = None):
    """Δ_f of each feature after each task of an online selector, ±1 sd where known.

    Parameters
    ----------
    history : xr.Dataset
        ``OnlineFeatureSelector.history_`` (``delta``, optional ``delta_sd``, ``omega``).
    ax : matplotlib.axes.Axes, optional
        Where to draw.
    """
    ax = _axes(ax, (7.5, 4.2))
    tasks = history["task"].values
    features = history["feature"].values.tolist()
    for color, f in zip(_palette(len(features)), features, strict=True):
        d = history["delta"].sel(feature=f).values
        ax.plot(tasks, d, color=color, label=f)
        if "delta_sd" in history:
            s = history["delta_sd"].sel(feature=f).values
            ax.fill_between(tasks, d - s, d + s, color=color, alpha=0.15, linewidth=0)
    if "omega" in history:
        ax.plot(tasks, history["omega"].values, "k--", label="ω")
    ax.set_xlabel("task")
    ax.set_ylabel("Δ_f")
    ax.set_title("Feature importance after each task (Algorithm 3)")
    ax.legend(fontsize="small", ncol=2)
    return ax
