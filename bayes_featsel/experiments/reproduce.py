"""``bayes-featsel reproduce``: run the paper's experiments, save figN.nc/png and summary.md."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import xarray as xr

from bayes_featsel._checks import check_choice, check_int
from bayes_featsel.experiments import paper
from bayes_featsel.experiments.runner import make_executor
from bayes_featsel.experiments.sensitivity import render_sensitivity, sensitivity
from bayes_featsel.experiments.summary import render_summary

__all__ = ["TARGETS", "reproduce", "resolve_settings"]

TARGETS = ("fig2", "fig3", "fig4", "fig5", "all", "sensitivity")


def resolve_settings(scale: str = "quick", **overrides: Any) -> dict[str, int]:
    """The sizes of a scale, with explicit (non-None) overrides on top."""
    check_choice(scale, "scale", tuple(paper.SCALES))
    settings = dict(paper.SCALES[scale])
    for key, value in overrides.items():
        if value is None:
            continue
        check_choice(key, "setting", tuple(settings))
        settings[key] = check_int(value, key, 1)
    return settings


def _write_text(path: Path, text: str) -> None:
    from bayes_featsel.io import write_atomic

    write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _save_nc(ds: xr.Dataset, path: Path) -> None:
    from bayes_featsel.io import save_dataset

    save_dataset(ds, path)


def _save_png(key: str, ds: xr.Dataset, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bayes_featsel import plots
    from bayes_featsel.io import write_atomic

    if key == "fig3":
        fig, axes = plt.subplots(1, 2, figsize=(15, 4.5), layout="constrained")
        plots.plot_fig3(ds, axes[0])
        plots.plot_fig3(ds, axes[1], variable="posterior")
    else:
        fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
        getattr(plots, f"plot_{key}")(ds, ax)
    try:
        write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    finally:
        plt.close(fig)


def reproduce(
    what: str = "all",
    *,
    scale: str = "quick",
    runs: int | None = None,
    training_policies: int | None = None,
    tasks: int | None = None,
    episodes: int | None = None,
    seed: int = 0,
    out: str | Path = "results",
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
) -> dict[str, xr.Dataset]:
    """Run one figure, all of them, or the sensitivity study, writing results to ``out``.

    Parameters
    ----------
    what : {"fig2", "fig3", "fig4", "fig5", "all", "sensitivity"}
        What to run.
    scale : {"quick", "paper"}
        Default sizes (paper: 10 runs, 80 training policies, 30 tasks); explicit sizes
        override them.
    runs, training_policies, tasks, episodes : int, optional
        Sizes: runs per figure, training policies (Figs 2–3), successive tasks (Figs 4–5;
        also the tasks per run of the sensitivity study), episodes per task of Fig. 2.
    seed : int
        Root seed.
    out : path
        Output folder (created).
    workers : int, optional
        Local processes (1: serial in this process).
    scheduler : str, optional
        Address of a dask.distributed scheduler: runs go there instead.
    progress : bool
        Show progress bars.

    Returns
    -------
    dict
        The Datasets computed, by name.
    """
    check_choice(what, "what", TARGETS)
    settings = resolve_settings(
        scale, runs=runs, training_policies=training_policies, tasks=tasks, episodes=episodes
    )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    executor = make_executor(workers, scheduler, progress=progress)
    results: dict[str, xr.Dataset] = {}
    timings: dict[str, float] = {}

    def timed(name: str, fn, **kw):
        t0 = time.perf_counter()
        ds = fn(**kw)
        timings[name] = time.perf_counter() - t0
        return ds

    if what == "sensitivity":
        ds = timed(
            "sensitivity", sensitivity, seeds=runs or 5, tasks=tasks or 30, seed=seed,
            executor=executor,
        )  # fmt: skip
        _save_nc(ds, out / "sensitivity.nc")
        _write_text(out / "sensitivity.md", render_sensitivity(ds))
        return {"sensitivity": ds}

    if what in ("fig2", "all"):
        results["fig2"] = timed(
            "fig2", paper.fig2, runs=settings["runs"],
            training_policies=settings["training_policies"], episodes=settings["episodes"],
            seed=seed, executor=executor,
        )  # fmt: skip
    if what in ("fig3", "all"):
        results["fig3"] = timed(
            "fig3", paper.fig3, training_policies=settings["training_policies"], seed=seed
        )
    if what in ("fig4", "fig5", "all"):
        both = timed(
            "fig4+fig5", paper.online, runs=settings["runs"], tasks=settings["tasks"],
            seed=seed, executor=executor,
        )  # fmt: skip
        if what in ("fig4", "all"):
            results["fig4"] = both[["returns"]].assign_attrs(both.attrs, figure="fig4")
        if what in ("fig5", "all"):
            results["fig5"] = both[["selected", "n_configurations"]].assign_attrs(
                both.attrs, figure="fig5"
            )
    for key, ds in results.items():
        _save_nc(ds, out / f"{key}.nc")
        _save_png(key, ds, out / f"{key}.png")
    shown = dict(settings, scale=scale, seed=seed)
    if what != "all":
        shown = {k: v for k, v in shown.items() if k in ("scale", "seed") or _used(k, what)}
    sens = (out / "sensitivity.md").exists()
    text = render_summary(results, settings=shown, timings=timings, sensitivity=sens)
    _write_text(out / "summary.md", text)
    return results


def _used(setting: str, what: str) -> bool:
    uses = {
        "fig2": {"runs", "training_policies", "episodes"},
        "fig3": {"training_policies"},
        "fig4": {"runs", "tasks"},
        "fig5": {"runs", "tasks"},
    }
    return setting in uses.get(what, set())
