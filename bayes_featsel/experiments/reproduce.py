"""``bayes-featsel reproduce``: run the paper's experiments, save figN.nc/png and summary.md.

``domain=`` (``--domain``) picks a domain of :data:`~bayes_featsel.experiments.registry.DOMAINS`
(default the factory) and ``feature_set=`` (``--feature-set``) its φ_full (the factory's
``phi4``, or ``phi5x5``); the figures run on its registry entry, and the summary names the
domain and judges the paper's claims only on the factory.  The factory's φ4 writes the same
``figN.nc`` bytes as before domains were registered.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import xarray as xr

from bayes_featsel._checks import check_choice, check_int
from bayes_featsel.experiments import paper
from bayes_featsel.experiments.presets import get_preset
from bayes_featsel.experiments.registry import DOMAINS, get_domain
from bayes_featsel.experiments.runner import make_executor
from bayes_featsel.experiments.sensitivity import render_sensitivity, sensitivity
from bayes_featsel.experiments.summary import render_summary

__all__ = ["FIGURES", "TARGETS", "reproduce", "resolve_settings"]

#: The paper's figures, each saved as ``figN.nc`` / ``figN.png``.
FIGURES = ("fig2", "fig3", "fig4", "fig5")
#: What ``reproduce`` runs: one figure, all four, the sensitivity study or the calibration.
TARGETS = (*FIGURES, "all", "sensitivity", "calibrate")
#: Figures drawn with a band over runs (``band=``).
BANDED = ("fig2", "fig4")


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


def _save_figure(draw: Any, path: Path, size: tuple[float, float]) -> None:
    """Draw with ``draw(ax)`` on a new figure and write it as PNG atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bayes_featsel.io import write_atomic

    fig, ax = plt.subplots(figsize=size, layout="constrained")
    draw(ax)
    try:
        write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    finally:
        plt.close(fig)


def _save_png(key: str, ds: xr.Dataset, path: Path, band: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bayes_featsel import plots
    from bayes_featsel.io import write_atomic

    if key == "fig3":
        fig, axes = plt.subplots(1, 2, figsize=(15, 4.5), layout="constrained")
        plots.plot_fig3(ds, axes[0])
        plots.plot_fig3(ds, axes[1], variable="posterior")
    elif key == "fig5" and "selected_bayes" in ds:  # the paper's rule and "bayes"
        fig, axes = plt.subplots(1, 2, figsize=(15, 4.5), layout="constrained")
        plots.plot_fig5(ds, axes[0])
        plots.plot_fig5(ds, axes[1], rule="bayes")
    else:
        fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
        options = {"band": band} if key in BANDED else {}
        getattr(plots, f"plot_{key}")(ds, ax, **options)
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
    scheduler: Any = None,
    progress: bool = True,
    band: str = "ci",
    domain: str = "factory",
    feature_set: str | None = None,
    preset: str | None = None,
    quick: bool = False,
    training_policy: str = "optimal",
    policy_episodes: int = 100,
) -> dict[str, xr.Dataset]:
    """Run one figure, all of them, the sensitivity study or the calibration, into ``out``.

    ``summary.md`` is rebuilt from every ``figN.nc`` in ``out``, so that running one figure
    into a folder that holds a full run keeps the other figures' claims; each figure's
    origin (the command and settings that made it, recorded in its ``attrs["reproduce"]``)
    is listed there.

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
    scheduler : str or distributed.Client, optional
        Address of a dask.distributed scheduler (or a connected Client): runs go there.
    progress : bool
        Show progress bars (tqdm turns them off by itself when stderr is not a terminal).
    band : {"ci", "quantile", "sd"}
        The band over runs of Figs 2 and 4 (:data:`bayes_featsel.plots.BANDS`): the 95 %
        bootstrap interval of the mean (default), the 10–90 % quantiles of the runs, or the
        paper's ±1 sd.
    domain : str, default "factory"
        A key of :data:`~bayes_featsel.experiments.registry.DOMAINS`: ``"factory"`` (the
        paper's) or ``"keydoor"``.  The sensitivity study is the factory's only.
    feature_set : str, optional
        φ_full of the domain (default its first: the factory's ``"phi4"``); the factory's
        ``"phi5x5"`` runs Figs. 2–5 over the 5×5 cells around the robot and Items.
    preset : str, optional
        The factory's configuration (:data:`~bayes_featsel.experiments.presets.PRESETS`;
        default :data:`~bayes_featsel.experiments.presets.DEFAULT_PRESET`, the one the
        calibration study picked).  Factory only.
    quick : bool
        ``what="calibrate"``: the study's quick form (a minute or two) instead of its
        default size.
    training_policy : {"optimal", "qlearning"}, default "optimal"
        The policies counted: exact (value iteration), or the paper's learner — Figs. 2–3's
        training tasks Q-learned for ``policy_episodes`` episodes, and Figs. 4–5's tasks
        counted from the adaptive learner's own greedy policy (``online(policy=...)``).
    policy_episodes : int, default 100
        Q-learning episodes per training task of Figs. 2–3 (``training_policy="qlearning"``).

    Returns
    -------
    dict
        The Datasets computed, by name.
    """
    from bayes_featsel.plots import BANDS

    check_choice(what, "what", TARGETS)
    check_choice(band, "band", BANDS)
    check_choice(domain, "domain", tuple(DOMAINS))
    spec = get_domain(domain, feature_set)
    if what == "calibrate" and (spec.name, spec.full_set) != ("factory", "phi4"):
        raise ValueError("the calibration study varies the factory's (phi4) configuration only")
    if what == "sensitivity" and (spec.name, spec.full_set) != ("factory", "phi4"):
        raise ValueError(
            f"the sensitivity study varies the factory's options: domain='factory' and "
            f"feature_set='phi4' only, got domain={domain!r}, feature_set={feature_set!r}"
        )
    if preset is not None and spec.name != "factory":
        raise ValueError(f"preset: the presets configure the factory domain, not {domain!r}")
    chosen = get_preset(preset)
    on: dict[str, Any] = {"domain": spec.name, "feature_set": spec.full_set}
    if spec.name == "factory" and chosen.task_options:
        on["task_options"] = dict(chosen.task_options)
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

    if what == "calibrate":
        from bayes_featsel.experiments.calibrate import (
            calibrate,
            plot_calibration,
            render_calibration,
        )

        ds = timed("calibrate", calibrate, size="quick" if quick else "default", out=out,
                   executor=executor, progress=print if progress else None)  # fmt: skip
        _save_nc(ds, out / "calibration.nc")
        _write_text(out / "calibration.md", render_calibration(ds))
        _save_figure(lambda ax: plot_calibration(ds, ax), out / "calibration.png",
                     size=(1.1 * ds.sizes["config"] + 6, 0.45 * ds.sizes["claim"] + 3))
        return {"calibration": ds}

    if what == "sensitivity":
        ds = timed(
            "sensitivity", sensitivity, seeds=runs or 5, tasks=tasks or 30, seed=seed,
            executor=executor,
        )  # fmt: skip
        _save_nc(ds, out / "sensitivity.nc")
        _write_text(out / "sensitivity.md", render_sensitivity(ds))
        return {"sensitivity": ds}

    q_on = ({"q_options": dict(chosen.q_options)}
            if spec.name == "factory" and chosen.q_options else {})  # fmt: skip
    check_choice(training_policy, "training_policy", ("optimal", "qlearning"))
    learned = ({} if training_policy == "optimal" else
               {"policy": "qlearning", "policy_episodes": check_int(
                   policy_episodes, "policy_episodes", 1)})  # fmt: skip
    if what in ("fig2", "all"):
        results["fig2"] = timed(
            "fig2", paper.fig2, runs=settings["runs"],
            training_policies=settings["training_policies"], episodes=settings["episodes"],
            seed=seed, executor=executor, **on, **q_on, **learned,
        )  # fmt: skip
    if what in ("fig3", "all"):
        results["fig3"] = timed(
            "fig3", paper.fig3, training_policies=settings["training_policies"], seed=seed,
            **on, **learned,
        )  # fmt: skip
    if what in ("fig4", "fig5", "all"):
        both = timed(
            "fig4+fig5", paper.online, runs=settings["runs"], tasks=settings["tasks"],
            seed=seed, executor=executor, **on, **q_on,
            **({"policy": "qlearning"} if learned else {}),
        )  # fmt: skip
        if what in ("fig4", "all"):
            results["fig4"] = paper.fig4_dataset(both)
        if what in ("fig5", "all"):
            results["fig5"] = paper.fig5_dataset(both)
    for key, ds in results.items():
        origin = {"command": _command(what, spec, preset), "scale": scale, "seed": seed}
        if spec.name == "factory":
            origin["preset"] = chosen.name
        if learned:
            origin["training_policy"] = f"qlearning, {policy_episodes} episodes"
        origin |= {k: v for k, v in settings.items() if _used(k, key)}
        if key in BANDED:
            origin["band"] = band
        ds.attrs["reproduce"] = origin
        _save_nc(ds, out / f"{key}.nc")
        _save_png(key, ds, out / f"{key}.png", band)
    merged, unreadable = _figures_in(out, results)
    sens = (out / "sensitivity.md").exists()
    text = render_summary(
        merged, timings=timings, sensitivity=sens, fresh=set(results), unreadable=unreadable
    )
    _write_text(out / "summary.md", text)
    return results


def _figures_in(
    out: Path, fresh: dict[str, xr.Dataset]
) -> tuple[dict[str, xr.Dataset], dict[str, str]]:
    """Return this run's figures, and every other ``figN.nc`` in ``out`` (with read errors)."""
    from bayes_featsel.io import load_dataset

    merged: dict[str, xr.Dataset] = {}
    unreadable: dict[str, str] = {}
    for key in FIGURES:
        if key in fresh:
            merged[key] = fresh[key]
            continue
        path = out / f"{key}.nc"
        if not path.exists():
            continue
        try:
            ds = load_dataset(path)
        except (OSError, ValueError, TypeError, KeyError) as err:
            unreadable[key] = f"{type(err).__name__}: {err}".splitlines()[0]
            continue
        if "method" in ds.dims:  # saved before the learner dim was renamed
            ds = ds.rename(method="learner")
        merged[key] = ds
    return merged, unreadable


def _command(what: str, spec: Any, preset: str | None = None) -> str:
    """The command line that made a figure (the factory's φ4 needs no flag)."""
    flags = "" if spec.name == "factory" else f" --domain {spec.name}"
    if spec.full_set != get_domain(spec.name).full_set:
        flags += f" --feature-set {spec.full_set}"
    if preset is not None:
        flags += f" --preset {preset}"
    return f"reproduce {what}{flags}"


def _used(setting: str, what: str) -> bool:
    uses = {
        "fig2": {"runs", "training_policies", "episodes"},
        "fig3": {"training_policies"},
        "fig4": {"runs", "tasks"},
        "fig5": {"runs", "tasks"},
    }
    return setting in uses.get(what, set())
