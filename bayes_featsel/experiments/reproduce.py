"""``bayes-featsel reproduce``: run the figures, save figN.nc/png and summary.md.

The figures are those of the figure registry (:func:`~bayes_featsel.experiments.figures.figures`)
and the domains those of the domain registry (:func:`~bayes_featsel.domains.get_spec`):
``domain=`` (``--domain``) picks a domain (default: the registry's default domain) and
``feature_set=`` (``--feature-set``) its φ_full (default: the domain's first).  Each figure
runs on the domain's :class:`~bayes_featsel.domains.FigureSettings`; the summary names the
domain and judges the claims of the domains that have them.  The studies beyond the figures
(``sensitivity``, ``calibrate``) run on the domains whose spec lists them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import xarray as xr

from bayes_featsel._checks import check_choice, check_int
from bayes_featsel.domains import DomainSpec, default_name, domain_names, get_domain, get_spec
from bayes_featsel.domains.registry import specs
from bayes_featsel.experiments.common import SCALES
from bayes_featsel.experiments.figures import Figure, RunContext, figures
from bayes_featsel.experiments.presets import configured, get_preset
from bayes_featsel.experiments.run_store import RunStore
from bayes_featsel.experiments.runner import make_executor
from bayes_featsel.experiments.summary import render_summary

__all__ = ["FIGURES", "RUNS_FOLDER", "STUDIES", "TARGETS", "reproduce", "resolve_settings"]

#: The registered figures, each saved as ``figN.nc`` / ``figN.png``.
FIGURES = tuple(figures())
#: The studies beyond the figures (each domain's spec lists those it runs).
STUDIES = ("sensitivity", "calibrate")
#: What ``reproduce`` runs: one figure, all of them, or a study.
TARGETS = (*FIGURES, "all", *STUDIES)
#: The folder of ``out`` that keeps the finished runs until the figures are written.
RUNS_FOLDER = "runs"


def resolve_settings(scale: str = "quick", **overrides: Any) -> dict[str, int]:
    """The sizes of a scale, with explicit (non-None) overrides on top."""
    check_choice(scale, "scale", tuple(SCALES))
    settings = dict(SCALES[scale])
    for key, value in overrides.items():
        if value is None:
            continue
        check_choice(key, "setting", tuple(settings))
        settings[key] = check_int(value, key, 1)
    return settings


def _write_text(path: Path, text: str) -> None:
    from bayes_featsel.io import write_atomic

    write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _save_nc(ds: xr.Dataset, path: Path, key: str) -> None:
    from bayes_featsel.experiments.figure_file import save_figure

    save_figure(ds, path, key)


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


def _save_png(figure: Figure, ds: xr.Dataset, path: Path, band: str) -> None:
    """Draw a registered figure and write it as PNG atomically."""
    import matplotlib.pyplot as plt

    from bayes_featsel.io import write_atomic

    fig = figure.draw(ds, band)
    try:
        write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    finally:
        plt.close(fig)


def studied(what: str) -> list[tuple[str, str]]:
    """The (domain, φ_full) pairs a study runs on: its domains' default φ_full."""
    return [(name, spec.full_sets[0]) for name, spec in specs().items() if what in spec.studies]


def _check_study(what: str, spec: DomainSpec, feature_set: str | None, domain: Any) -> None:
    """Refuse a study on a domain (or φ_full) whose spec does not list it."""
    on = studied(what)
    if (spec.name, get_domain(spec.name, feature_set).full_set) in on:
        return
    owners = " or ".join(f"{name}'s" for name, _ in on) or "no domain's"
    if what == "calibrate":
        sets = " or ".join(f"{name}'s ({fs})" for name, fs in on) or "no domain's"
        raise ValueError(f"the calibration study varies the {sets} configuration only")
    allowed = " or ".join(f"domain={name!r} and feature_set={fs!r}" for name, fs in on)
    raise ValueError(
        f"the {what} study varies the {owners} options: {allowed} only, got "
        f"domain={domain!r}, feature_set={feature_set!r}"
    )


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
    domain: str | None = None,
    feature_set: str | None = None,
    preset: str | None = None,
    quick: bool = False,
    training_policy: str = "optimal",
    policy_episodes: int = 100,
    run_timeout: float | None = None,
) -> dict[str, xr.Dataset]:
    """Run one figure, all of them, the sensitivity study or the calibration, into ``out``.

    ``summary.md`` is rebuilt from every ``figN.nc`` in ``out``, so that running one figure
    into a folder that holds a full run keeps the other figures' claims; each figure's
    origin (the command and settings that made it, recorded in its ``attrs["reproduce"]``)
    is listed there.

    Parameters
    ----------
    what : str
        What to run: a key of the figure registry (``"fig2"`` … ``"fig5"``), ``"all"``, or
        a study of :data:`STUDIES`.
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
        Local processes (1: serial in this process).  Each finished run is kept under
        ``out/runs/`` until the figures are written, so that a run stopped by a dead worker
        (:class:`~bayes_featsel.experiments.runner.RunsLost`) or a killed process resumes
        from its finished runs when the same call is made again.
    scheduler : str or distributed.Client, optional
        Address of a dask.distributed scheduler (or a connected Client): runs go there.
    progress : bool
        Show progress bars (tqdm turns them off by itself when stderr is not a terminal).
    band : {"ci", "quantile", "sd"}
        The band over runs of Figs 2 and 4 (:data:`bayes_featsel.plots.BANDS`): the 95 %
        bootstrap interval of the mean (default), the 10–90 % quantiles of the runs, or the
        paper's ±1 sd.
    domain : str, optional
        A registered domain (:func:`~bayes_featsel.domains.domain_names`; default the
        registry's default domain).  A study runs on the domains whose spec lists it.
    feature_set : str, optional
        φ_full of the domain (default its first).
    preset : str, optional
        One of the domain's presets (:attr:`~bayes_featsel.domains.DomainSpec.presets`;
        default its ``default_preset``, for the domains that have presets).
    quick : bool
        ``what="calibrate"``: the study's quick form (a minute or two) instead of its
        default size.
    training_policy : {"optimal", "qlearning"}, default "optimal"
        The policies counted: exact (value iteration), or the paper's learner — Figs. 2–3's
        training tasks Q-learned for ``policy_episodes`` episodes, and Figs. 4–5's tasks
        counted from the adaptive learner's own greedy policy (``online(policy=...)``).
    policy_episodes : int, default 100
        Q-learning episodes per training task of Figs. 2–3 (``training_policy="qlearning"``).
    run_timeout : float, optional
        Seconds the worker processes (local, or the dask cluster's) may go without
        finishing a run before the call stops with ``RunsLost`` (a stopped or hung
        worker); None waits for ever.  On a dask cluster a run whose worker dies is run
        again by dask; one whose workers die on every try stops the call with ``RunsLost``,
        the finished runs kept.

    Returns
    -------
    dict
        The Datasets computed, by name.
    """
    from bayes_featsel.plots import BANDS

    check_choice(what, "what", TARGETS)
    check_choice(band, "band", BANDS)
    if domain is not None:
        check_choice(domain, "domain", domain_names())
    owner = get_spec(domain)
    spec = get_domain(owner.name, feature_set)
    if what in STUDIES:
        _check_study(what, owner, feature_set, domain)
    if preset is not None and not owner.presets:
        raise ValueError(
            f"preset: the presets configure the {configured()} domain, not {domain!r}"
        )
    chosen = get_preset(preset, owner.name)
    on: dict[str, Any] = {"domain": spec.name, "feature_set": spec.full_set}
    if chosen is not None and chosen.task_options:
        on["task_options"] = dict(chosen.task_options)
    settings = resolve_settings(
        scale, runs=runs, training_policies=training_policies, tasks=tasks, episodes=episodes
    )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    store = RunStore(out / RUNS_FOLDER)
    executor = make_executor(workers, scheduler, progress=progress, store=store,
                             timeout=run_timeout)  # fmt: skip
    if what in STUDIES:
        with executor:  # every map of the study shares the processes
            study = _STUDIES[what](out=out, executor=executor, seed=seed, runs=runs,
                                   tasks=tasks, quick=quick, progress=progress,
                                   domain=owner.name)  # fmt: skip
        store.clear()
        return study

    check_choice(training_policy, "training_policy", ("optimal", "qlearning"))
    learned = ({} if training_policy == "optimal" else
               {"policy": "qlearning", "policy_episodes": check_int(
                   policy_episodes, "policy_episodes", 1)})  # fmt: skip
    ctx = RunContext(
        settings=settings, seed=seed, executor=executor, on=on, learned=learned,
        q_on={"q_options": dict(chosen.q_options)} if chosen and chosen.q_options else {},
    )  # fmt: skip
    registry = figures()
    with executor:  # the figures' runs share the processes
        results = {key: figure.run(ctx) for key, figure in registry.items()
                   if what in (key, "all")}  # fmt: skip
    for key, ds in results.items():
        figure = registry[key]
        origin = {"command": _command(what, spec, preset), "scale": scale, "seed": seed}
        if chosen is not None:
            origin["preset"] = chosen.name
        if learned:
            origin["training_policy"] = f"qlearning, {policy_episodes} episodes"
        origin |= {k: v for k, v in settings.items() if k in figure.uses}
        if figure.banded:
            origin["band"] = band
        ds.attrs["reproduce"] = origin
        _save_nc(ds, out / f"{key}.nc", key)
        _save_png(figure, ds, out / f"{key}.png", band)
    merged, unreadable = _figures_in(out, results)
    sens = (out / "sensitivity.md").exists()
    text = render_summary(
        merged, timings=ctx.timings, sensitivity=sens, fresh=set(results),
        unreadable=unreadable,
    )  # fmt: skip
    _write_text(out / "summary.md", text)
    store.clear()  # the runs live on in the figures' files
    return results


def _calibrate(*, out: Path, executor: Any, quick: bool, progress: bool, **_: Any) -> dict:
    """The calibration study: calibration.nc, calibration.md and calibration.png."""
    from bayes_featsel.experiments.calibrate import (
        calibrate,
        plot_calibration,
        render_calibration,
    )

    ds = calibrate(size="quick" if quick else "default", out=out, executor=executor,
                   progress=print if progress else None)  # fmt: skip
    _save_nc(ds, out / "calibration.nc", "calibration")
    _write_text(out / "calibration.md", render_calibration(ds))
    _save_figure(lambda ax: plot_calibration(ds, ax), out / "calibration.png",
                 size=(1.1 * ds.sizes["config"] + 6, 0.45 * ds.sizes["claim"] + 3))
    return {"calibration": ds}


def _sensitivity(*, out: Path, executor: Any, seed: int, runs: int | None, tasks: int | None,
                 domain: str, **_: Any) -> dict:  # fmt: skip
    """The sensitivity study of ``domain``: sensitivity.nc and sensitivity.md."""
    from bayes_featsel.experiments.sensitivity import render_sensitivity, sensitivity

    ds = sensitivity(seeds=runs or 5, tasks=tasks or 30, seed=seed, executor=executor,
                     domain=domain)  # fmt: skip
    _save_nc(ds, out / "sensitivity.nc", "sensitivity")
    _write_text(out / "sensitivity.md", render_sensitivity(ds))
    return {"sensitivity": ds}


_STUDIES = {"calibrate": _calibrate, "sensitivity": _sensitivity}


def _figures_in(
    out: Path, fresh: dict[str, xr.Dataset]
) -> tuple[dict[str, xr.Dataset], dict[str, str]]:
    """Return this run's figures, and every other ``figN.nc`` in ``out`` (with read errors)."""
    from bayes_featsel.experiments.figure_file import load_figure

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
            ds = load_figure(path, key)
        except (OSError, ValueError, TypeError, KeyError) as err:
            unreadable[key] = f"{type(err).__name__}: {err}".splitlines()[0]
            continue
        merged[key] = ds
    return merged, unreadable


def _command(what: str, spec: Any, preset: str | None = None) -> str:
    """The command line that made a figure (the default domain's first φ_full needs no flag)."""
    flags = "" if spec.name == default_name() else f" --domain {spec.name}"
    if spec.full_set != get_domain(spec.name).full_set:
        flags += f" --feature-set {spec.full_set}"
    if preset is not None:
        flags += f" --preset {preset}"
    return f"reproduce {what}{flags}"
