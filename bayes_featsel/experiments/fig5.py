"""Figure 5: the features online selection keeps after each task, by each rule."""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel.domains import FigureSettings
from bayes_featsel.experiments.figure_file import (
    INT,
    PROVENANCE,
    STR,
    FileLayout,
    index,
    labels,
)
from bayes_featsel.experiments.figures import Figure, RunContext, new_figure
from bayes_featsel.experiments.online import ONLINE_ATTRS, online, shared_run
from bayes_featsel.io.schema import Var, attr_str
from bayes_featsel.selection.search import inclusion_orders

__all__ = ["FIG5_VARIABLES", "FIGURE", "fig5", "fig5_dataset", "mean_se"]


#: The variables of Figure 5's Dataset (those that :func:`online` computed).
FIG5_VARIABLES: tuple[str, ...] = (
    "selected", "n_configurations", "selected_bayes", "n_configurations_bayes",
    "inclusion_bayes", "heldout_predictive", "heldout_se",
    "reference_predictive", "reference_se", "reference_configurations",
)  # fmt: skip


def fig5_dataset(ds: xr.Dataset) -> xr.Dataset:
    """Figure 5's part of :func:`online`'s result: selections, configurations, held-out scores."""
    out = ds[[v for v in FIG5_VARIABLES if v in ds]]
    out.attrs = dict(ds.attrs, figure="fig5")
    return out


def fig5(**kwargs: Any) -> xr.Dataset:
    """Figure 5: features selected after each task, by the paper's rule and by ``"bayes"``.

    See :func:`online`: ``selected`` and ``n_configurations`` over (``run``, ``task``),
    ``selected_bayes`` and ``n_configurations_bayes`` beside them, and the held-out-task
    predictive of each final selection.
    """
    return fig5_dataset(online(**kwargs))


def _run(ctx: RunContext) -> xr.Dataset:
    return fig5_dataset(shared_run(ctx))


def _draw(ds: xr.Dataset, band: str) -> Any:
    from bayes_featsel.plots import plot_fig5

    if "selected_bayes" not in ds:
        fig, (ax,) = new_figure()
        plot_fig5(ds, ax)
        return fig
    panels = 3 if "inclusion_bayes" in ds else 2
    fig, axes = new_figure(panels)  # the paper's rule, "bayes" and its inclusion
    plot_fig5(ds, axes[0])
    plot_fig5(ds, axes[1], rule="bayes")
    if panels == 3:
        plot_fig5(ds, axes[2], inclusion=True)
    return fig


def _panels(ds: xr.Dataset) -> str:
    """The rules of fig5.png's panels, in words."""
    rule = str(ds.attrs.get("rule", "mean"))
    own = f"rule={rule!r}" + (", the paper's ω = mean Δ_f" if rule == "mean" else "")
    if "selected_bayes" in ds and "inclusion_bayes" in ds:
        return (f"the selector's own rule ({own}) on the left, rule='bayes' in the middle "
                "and, on the right, rule='bayes''s posterior inclusion probability (mean "
                "over runs, same scale)")  # fmt: skip
    if "selected_bayes" in ds:
        return f"the selector's own rule ({own}) on the left and rule='bayes' on the right"
    return f"the selector's own rule ({own})"


def _describe(ds: xr.Dataset) -> str:
    return ("the share of runs selecting each feature (rows) after each task "
            f"(columns), from black (no run) to white (every run), under "
            f"{_panels(ds)}: a row that turns white is a feature every run "
            "keeps, one that turns black a feature every run drops")  # fmt: skip


def mean_se(values: np.ndarray) -> str:
    """``mean ± se`` of ``values`` over runs, three decimals (the mean alone for one run)."""
    values = np.asarray(values, dtype=np.float64)
    se = values.std(ddof=1) / np.sqrt(values.size) if values.size > 1 else np.nan
    return f"{values.mean():.3f} ± {se:.3f}" if np.isfinite(se) else f"{values.mean():.3f}"


def _measure(ds: xr.Dataset, settings: FigureSettings) -> list[str]:
    """Each rule's final selections and held-out predictive, and the fixed sets'."""
    relevant = list(settings.relevant)
    features = ds["feature"].values.tolist()
    runs = ds.sizes["run"]
    rows = [(str(ds.attrs.get("rule", "mean")), ds["selected"])]
    if "selected_bayes" in ds:
        rows.append(("bayes", ds["selected_bayes"]))
    lines = ["", f"Fig. 5, after task {int(ds['task'][-1])}, over {runs} runs:", "",
             "| selection | exactly the relevant features | share of runs keeping each "
             "feature | held-out predictive |", "|---|---|---|---|"]  # fmt: skip
    for rule, selected in rows:
        final = selected.isel(task=-1).sel(feature=features)
        exact = int((final.values == np.isin(features, relevant)).all(axis=-1).sum())
        share = final.astype(float).mean("run").to_series()
        score = (mean_se(ds["heldout_predictive"].sel(rule=rule).values)
                 if "heldout_predictive" in ds else "not computed")  # fmt: skip
        lines.append(f"| rule={rule} | {exact}/{runs} | "
                     + ", ".join(f"{f} {v:.0%}" for f, v in share.items()) + f" | {score} |")
    if "reference_predictive" in ds:
        for name in ds["feature_set"].values.tolist():
            sub = ds.sel(feature_set=name)
            score = mean_se(sub["reference_predictive"].values)
            lines.append(f"| {name} (fixed) | — | — | {score} |")
    if "inclusion_bayes" in ds:
        lines += _inclusion_lines(ds, features)
    return lines


def _inclusion_lines(ds: xr.Dataset, features: list[str]) -> list[str]:
    """rule='bayes''s inclusion after the last task, and whether it orders the selection."""
    last = ds["inclusion_bayes"].isel(task=-1).sel(feature=features)
    kept = (ds["selected_bayes"] if "selected_bayes" in ds else ds["selected"]).isel(task=-1)
    kept = kept.sel(feature=features).values
    ordered = int(inclusion_orders(last.values, kept).sum())
    mean = last.mean("run").to_series()
    return ["", f"rule='bayes''s posterior inclusion probability after task "
            f"{int(ds['task'][-1])} (mean over runs): "
            + ", ".join(f"{f} {v:.2f}" for f, v in mean.items())
            + f". Every kept feature's is above every dropped one's in {ordered} of "
            f"{ds.sizes['run']} runs."]  # fmt: skip


_SELECTED = ("run", "task", "feature")
_NATS = {"units": STR, "heldout_tasks": INT, "description": STR}
#: What ``fig5.nc`` holds (:mod:`~bayes_featsel.experiments.figure_file`): the variables of
#: :data:`FIG5_VARIABLES`, those beyond the paper's rule's optional.
LAYOUT = FileLayout(
    coords={"run": index("run"), "task": index("task"), "feature": labels("feature"),
            "rule": labels("rule", optional=True),
            "feature_set": labels("feature_set", optional=True)},
    data_vars={
        "selected": Var(_SELECTED, "b", {"description": STR}),
        "n_configurations": Var(("run", "task"), "i"),
        "selected_bayes": Var(_SELECTED, "b", {"description": STR}, optional=True),
        "n_configurations_bayes": Var(("run", "task"), "i", optional=True),
        "inclusion_bayes": Var(_SELECTED, "f", {"description": STR}, optional=True),
        "heldout_predictive": Var(("run", "rule"), "f", _NATS, optional=True),
        "heldout_se": Var(("run", "rule"), "f", _NATS, optional=True),
        "reference_predictive": Var(("run", "feature_set"), "f", _NATS, optional=True),
        "reference_se": Var(("run", "feature_set"), "f", _NATS, optional=True),
        "reference_configurations": Var(("run", "feature_set"), "i", optional=True),
    },
    attrs={"figure": attr_str(choices=("fig5",)), **ONLINE_ATTRS},
    optional_attrs=tuple(PROVENANCE),
)  # fmt: skip

FIGURE = Figure("fig5", _run, _draw, _describe, _measure, uses=("runs", "tasks"),
                layout=LAYOUT)  # fmt: skip
