"""Figure 4: first- and last-episode returns over successive tasks of online selection."""

from __future__ import annotations

from typing import Any

import xarray as xr

from bayes_featsel.domains import FigureSettings, get_spec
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

__all__ = ["FIGURE", "fig4", "fig4_dataset"]


def fig4_dataset(ds: xr.Dataset) -> xr.Dataset:
    """Figure 4's part of :func:`online`'s result: the returns, with the run's attrs."""
    out = ds[["returns"]]
    out.attrs = dict(ds.attrs, figure="fig4")
    return out


def fig4(**kwargs: Any) -> xr.Dataset:
    """Figure 4: first- and last-episode returns over successive tasks; see :func:`online`."""
    return fig4_dataset(online(**kwargs))


def _run(ctx: RunContext) -> xr.Dataset:
    return fig4_dataset(shared_run(ctx))


def _draw(ds: xr.Dataset, band: str) -> Any:
    from bayes_featsel.plots import plot_fig4

    fig, (ax,) = new_figure()
    plot_fig4(ds, ax, band=band)
    return fig


def _describe(ds: xr.Dataset) -> str:
    full = ds.attrs.get("feature_set", get_spec().full_sets[0])
    return ("return in the first (solid) and the last (dashed) episode of each task of "
            "online feature selection, for plain ε-greedy (uniform, black), the prior "
            f"over every feature of φ_full = {full} (full) and the "
            "online-selected prior (adaptive), with bands over runs (below): higher "
            "is better; the "
            "solid lines are what a prior gives on a new task before any learning, "
            "the dashed ones where learning has got to by the task's end")  # fmt: skip


def _measure(ds: xr.Dataset, settings: FigureSettings) -> list[str]:
    later = ds["returns"].isel(task=slice(1, None))
    lines = []
    for phase in ("start", "end"):
        mean = later.sel(phase=phase).mean(("run", "task")).to_series()
        lines.append(f"- Fig. 4, mean {phase}-phase return, tasks 2…: "
                     + ", ".join(f"{m} {v:,.1f}" for m, v in mean.items()))  # fmt: skip
    return lines


#: What ``fig4.nc`` holds (:mod:`~bayes_featsel.experiments.figure_file`).
LAYOUT = FileLayout(
    coords={"learner": labels("learner"), "run": index("run"), "task": index("task"),
            "phase": labels("phase")},
    data_vars={"returns": Var(("learner", "run", "task", "phase"), "f",
                              {"long_name": STR, "episodes_per_task": INT})},
    attrs={"figure": attr_str(choices=("fig4",)), **ONLINE_ATTRS},
    optional_attrs=tuple(PROVENANCE),
)  # fmt: skip

FIGURE = Figure("fig4", _run, _draw, _describe, _measure, uses=("runs", "tasks"),
                layout=LAYOUT, banded=True)  # fmt: skip
