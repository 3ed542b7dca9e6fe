"""Calibration: where the paper's claims hold, over the choices the paper leaves open.

The paper does not give its grid size, wall form and density, number of component types, the
exact meaning of Items or the learner's annealing, and the sensitivity study shows that these
decide its results.  This study searches those choices in stages (a full grid does not fit):

1. **screen**: each choice of :data:`CHOICES` one at a time, every other at the ``segments``
   preset's value, at the study's small sizes on ``seeds`` search seeds;
2. **factorial**: every combination of the (at most three) choices whose best level raised
   the number of claims holding in the screen, at the same sizes and seeds;
3. **pick**: the configuration holding the most claims on average over the search seeds;
   ties go to the simplest (fewest choices away from ``segments``), then to the larger mean
   margin;
4. **confirm**: the picked configuration and the ``segments`` preset at the paper's sizes on a
   seed the search never used (choosing and reporting on the same seeds would overfit).

Every claim is judged by :func:`bayes_featsel.experiments.summary.claims`, the code that
writes ``summary.md``, with its signed margin.  The sensitivity of each claim's margin to each
choice is the least-squares coefficient of that choice's level (one-hot, the ``segments``
level as reference) over every evaluation of the study.

Each evaluation (one configuration, one seed) is saved as it finishes under
``<out>/calibration_runs/``, so an interrupted study resumes where it stopped: a checked file
recording what it evaluated, reused only when it reads cleanly, records the evaluation wanted
and holds valid values, else computed again
(:mod:`~bayes_featsel.experiments.calibration_runs`).  The study holds the lock of that
folder from start to end: a second study on the same folder fails at once.  The figures'
runs go through the executor (local processes or dask) as in the other experiments.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int
from bayes_featsel.domains import get_spec
from bayes_featsel.experiments.calibration_runs import (
    evaluation_record,
    reuse_or_evaluate,
    study_lock,
)
from bayes_featsel.experiments.common import SCALES
from bayes_featsel.experiments.fig2 import fig2 as run_fig2
from bayes_featsel.experiments.fig3 import fig3 as run_fig3
from bayes_featsel.experiments.fig4 import fig4_dataset
from bayes_featsel.experiments.fig5 import fig5_dataset
from bayes_featsel.experiments.figure_file import FLOAT, INT, STR, FileLayout, index, labels
from bayes_featsel.experiments.online import online
from bayes_featsel.experiments.runner import Executor
from bayes_featsel.experiments.summary import claims, format_margin
from bayes_featsel.io.schema import Var

__all__ = [
    "CHOICES",
    "LAYOUT",
    "SIZES",
    "calibrate",
    "evaluate",
    "plot_calibration",
    "render_calibration",
    "sensitivity_table",
]

#: The choices searched: name → (where it goes: ``"task"`` options of ``sample_task`` or
#: ``"q"`` options of ``q_learning``, the option's key, its levels).  The first level of each
#: is the ``segments`` preset's.
CHOICES: dict[str, tuple[str, str, tuple]] = {
    "grid": ("task", "shape", ((15, 15), (20, 20), (25, 25))),
    "walls": ("task", "segment_length", ((2, 6), (1, 1))),
    "wall_density": ("task", "wall_density", (0.2, 0.12, 0.3)),
    "n_types": ("task", "n_types", (8, 14)),
    "items": ("task", "items", ("stage", "next")),
    "epsilon_decay": ("q", "epsilon_decay", (0.99, 0.95)),
}

_SEARCH, _CONFIRM = ("config", "seed", "claim"), ("preset", "claim")
#: What ``calibration.nc`` holds (:mod:`~bayes_featsel.experiments.figure_file`): along
#: ``config``, its stage and the level of each choice it varies (``choice_<name>``).
LAYOUT = FileLayout(
    coords={"config": labels("config"), "seed": index("seed"), "claim": labels("claim"),
            "preset": labels("preset"), "stage": Var(("config",), "U", itemsize=None),
            **{f"choice_{name}": Var(("config",), "U", itemsize=None, optional=True)
               for name in CHOICES}},
    data_vars={"margin": Var(_SEARCH, "f"), "holds": Var(_SEARCH, "b"),
               "confirm_margin": Var(_CONFIRM, "f"), "confirm_holds": Var(_CONFIRM, "b")},
    attrs={"picked": STR, "picked_task_options": STR, "picked_q_options": STR, "size": STR,
           "search_sizes": STR, "confirm_sizes": STR, "search_seeds": STR,
           "confirm_seed": INT, "evaluations": INT, "wall_seconds": FLOAT, "choices": STR},
)  # fmt: skip

#: Sizes of the search evaluations and of the confirmation, per study size.
SIZES: dict[str, dict[str, Any]] = {
    "default": {
        "search": {"runs": 3, "training_policies": 40, "tasks": 20, "episodes": 60},
        "confirm": dict(SCALES["paper"]),
        "seeds": 3,
        "factorial": 3,
    },
    "quick": {
        "search": {"runs": 2, "training_policies": 6, "tasks": 4, "episodes": 10},
        "confirm": {"runs": 2, "training_policies": 8, "tasks": 5, "episodes": 12},
        "seeds": 1,
        "factorial": 1,
        "choices": ("walls", "wall_density"),
    },
}

#: Root seeds of the search (one per search seed) and of the confirmation (never searched).
SEARCH_SEED, CONFIRM_SEED = 1000, 2026

Config = tuple[tuple[str, int], ...]  # (choice, level index) of the choices off the preset


def _label(config: Config) -> str:
    if not config:
        return "segments (baseline)"
    return ", ".join(f"{name}={_level_text(name, CHOICES[name][2][i])}" for name, i in config)


def _level_text(name: str, value: Any) -> str:
    """A level as text: ``15x15`` for a grid, ``segments``/``cells`` for the walls."""
    if name == "grid":
        return "x".join(map(str, value))
    if name == "walls":
        return "cells" if tuple(value) == (1, 1) else "segments"
    return str(value)


def _digest(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode()).hexdigest()[:10]


def options(config: Config) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``task_options`` and ``q_options`` of a configuration."""
    task: dict[str, Any] = dict(get_spec().presets["segments"].task_options)
    q: dict[str, Any] = dict(get_spec().presets["segments"].q_options)
    for name, i in config:
        where, key, levels = CHOICES[name]
        (task if where == "task" else q)[key] = levels[i]
    return task, q


def evaluate(
    task_options: Mapping[str, Any],
    q_options: Mapping[str, Any],
    *,
    seed: int,
    sizes: Mapping[str, int],
    executor: Executor | None = None,
) -> xr.Dataset:
    """Run Figs. 2–5 under one configuration and judge the paper's claims.

    Returns
    -------
    xr.Dataset
        ``margin`` and ``holds`` over ``claim`` (the claims' texts), as
        :func:`~bayes_featsel.experiments.summary.claims` judges them.
    """
    runs, policies = sizes["runs"], sizes["training_policies"]
    fig2 = run_fig2(runs=runs, training_policies=policies, episodes=sizes["episodes"],
                      seed=seed, task_options=task_options, q_options=q_options,
                      executor=executor)  # fmt: skip
    fig3 = run_fig3(training_policies=policies, seed=seed, task_options=task_options)
    both = online(runs=runs, tasks=sizes["tasks"], seed=seed, task_options=task_options,
                        q_options=q_options, executor=executor)  # fmt: skip
    results = {"fig2": fig2, "fig3": fig3, "fig4": fig4_dataset(both),
               "fig5": fig5_dataset(both)}  # fmt: skip
    rows = claims(results)
    return xr.Dataset(
        {
            "margin": ("claim", np.array([r.margin for r in rows], dtype=np.float64)),
            "holds": ("claim", np.array([r.holds for r in rows], dtype=bool)),
        },
        coords={"claim": [r.claim for r in rows]},
    )


def calibrate(
    *,
    size: str = "default",
    out: str | Path = "results",
    executor: Executor | None = None,
    progress: Callable[[str], None] | None = None,
) -> xr.Dataset:
    """Run the staged calibration study (module docstring); resumable.

    Parameters
    ----------
    size : {"default", "quick"}
        The study's sizes (:data:`SIZES`): ``"quick"`` searches two choices on one seed at
        tiny sizes, in a minute or two (what the tests run).
    out : path
        Output folder; evaluations are kept in ``<out>/calibration_runs/``.
    executor : Executor, optional
        Where the figures' runs go.
    progress : callable, optional
        Called with a line for each evaluation.

    Returns
    -------
    xr.Dataset
        ``margin``/``holds`` (config, seed, claim) of the search, each configuration's
        ``stage`` and level of every choice, ``confirm_margin``/``confirm_holds`` (preset,
        claim) at the confirmation sizes on the held-out seed; attrs: the pick, sizes,
        seeds, the number of evaluations and their wall time.

    Raises
    ------
    LockedError
        Another study runs on ``out`` (the message names it and the holder's pid); nothing
        is computed.

    Warns
    -----
    RecomputedWarning
        For each saved evaluation that is not reused (unreadable, of another evaluation, or
        holding invalid values; :mod:`~bayes_featsel.experiments.calibration_runs`), naming
        the file and the reason; it is computed again and overwritten.
    """
    if size not in SIZES:
        raise ValueError(f"size must be one of {sorted(SIZES)}, got {size!r}")
    cache = Path(out) / "calibration_runs"
    cache.mkdir(parents=True, exist_ok=True)
    with study_lock(out, cache):
        return _study(size, cache, executor, progress)


def _study(
    size: str, cache: Path, executor: Executor | None, progress: Callable[[str], None] | None
) -> xr.Dataset:
    """The study of :func:`calibrate`, its folder locked."""
    spec = SIZES[size]
    names = tuple(spec.get("choices", tuple(CHOICES)))
    n_seeds = check_int(spec["seeds"], "seeds", 1)
    seeds = [SEARCH_SEED + i for i in range(n_seeds)]
    t0 = time.perf_counter()
    evaluated: dict[Config, list[xr.Dataset]] = {}
    stage: dict[Config, str] = {}

    def run(config: Config, what: str) -> list[xr.Dataset]:
        if config in evaluated:
            return evaluated[config]
        task, q = options(config)
        key = json.dumps({"size": size, "config": list(map(list, config))}, sort_keys=True)
        tag = "".join(c if c.isalnum() else "_" for c in _label(config))[:80]
        results = []
        for s in seeds:
            path = cache / f"{size}-{tag}-{_digest(key)}-seed{s}.nc"
            record = evaluation_record(size=size, config=config, task_options=task,
                                       q_options=q, seed=s, sizes=spec["search"])
            results.append(reuse_or_evaluate(path, record, lambda s=s: evaluate(
                task, q, seed=s, sizes=spec["search"], executor=executor)))  # fmt: skip
            if progress is not None:
                held = int(results[-1]["holds"].sum())
                progress(f"{what}: {_label(config)}, seed {s}: {held} claims hold")
        evaluated[config], stage[config] = results, what
        return results

    def score(config: Config) -> tuple[float, float]:
        ds = xr.concat(evaluated[config], dim="seed", join="exact")
        return float(ds["holds"].sum("claim").mean()), float(
            ds["margin"].clip(-1, 1).sum("claim").mean()
        )

    baseline: Config = ()
    run(baseline, "screen")
    gains = []
    for name in names:
        levels = CHOICES[name][2]
        best = None
        for i in range(1, len(levels)):
            config = ((name, i),)
            run(config, "screen")
            if best is None or score(config) > score(best):
                best = config
        if best is not None and score(best) > score(baseline):
            gains.append((score(best), best[0]))
    chosen = [level for _, level in sorted(gains, reverse=True)[: spec["factorial"]]]
    for k in range(2, len(chosen) + 1):
        for combo in itertools.combinations(chosen, k):
            run(tuple(sorted(combo, key=lambda c: list(CHOICES).index(c[0]))), "factorial")
    configs = list(evaluated)
    pick = max(configs, key=lambda c: (score(c)[0], -len(c), score(c)[1]))

    confirm = {}
    for preset, config in (("picked", pick), ("segments", baseline)):
        task, q = options(config)
        path = cache / f"{size}-confirm-{preset}-{_digest(repr((size, config)))}.nc"
        record = evaluation_record(size=size, config=config, task_options=task, q_options=q,
                                   seed=CONFIRM_SEED, sizes=spec["confirm"])
        confirm[preset] = reuse_or_evaluate(path, record, lambda task=task, q=q: evaluate(
            task, q, seed=CONFIRM_SEED, sizes=spec["confirm"], executor=executor))  # fmt: skip
        if progress is not None:
            progress(f"confirm: {preset} ({_label(config)}): "
                     f"{int(confirm[preset]['holds'].sum())} claims hold")  # fmt: skip

    search = xr.concat(
        [xr.concat(evaluated[c], dim="seed", join="exact") for c in configs], dim="config",
        join="exact",
    ).assign_coords(config=[_label(c) for c in configs], seed=seeds)
    search = search.assign_coords(stage=("config", [stage[c] for c in configs]))
    for name in names:
        where, key, levels = CHOICES[name]
        chosen_level = [dict(c).get(name, 0) for c in configs]
        search = search.assign_coords(
            {f"choice_{name}": ("config", [_level_text(name, levels[i]) for i in chosen_level])}
        )
    conf = xr.concat(list(confirm.values()), dim="preset", join="exact").assign_coords(
        preset=[f"picked: {_label(pick)}", "segments (baseline)"]
    )
    ds = search.assign(confirm_margin=conf["margin"], confirm_holds=conf["holds"])
    task, q = options(pick)
    ds.attrs = {
        "picked": _label(pick),
        "picked_task_options": repr(task),
        "picked_q_options": repr(q),
        "size": size,
        "search_sizes": json.dumps(spec["search"]),
        "confirm_sizes": json.dumps(spec["confirm"]),
        "search_seeds": json.dumps(seeds),
        "confirm_seed": CONFIRM_SEED,
        "evaluations": len(configs) * len(seeds) + len(confirm),
        "wall_seconds": round(time.perf_counter() - t0, 1),
        "choices": json.dumps({n: [_level_text(n, v) for v in CHOICES[n][2]] for n in names}),
    }
    return ds


def sensitivity_table(ds: xr.Dataset) -> xr.DataArray:
    """Least-squares effect of each choice's level on each claim's margin (claim, term).

    Over every (configuration, seed) of the search: margin ~ intercept + one-hot levels (the
    ``segments`` level of each choice as reference).  Terms no configuration varied are
    left out.
    """
    names = [str(c)[len("choice_"):] for c in ds.coords if str(c).startswith("choice_")]
    base = {n: _level_text(n, CHOICES[n][2][0]) for n in names}
    terms, columns = [], []
    for n in names:
        for level in dict.fromkeys(ds[f"choice_{n}"].values.tolist()):
            if level != base[n]:
                terms.append(f"{n}={level}")
                columns.append(ds[f"choice_{n}"].values == level)
    n_seeds = ds.sizes["seed"]
    design = np.column_stack([np.ones(ds.sizes["config"]), *columns]) if columns else np.ones(
        (ds.sizes["config"], 1)
    )
    design = np.repeat(design, n_seeds, axis=0)  # one row per (config, seed)
    y = ds["margin"].transpose("config", "seed", "claim").values.reshape(-1, ds.sizes["claim"])
    coef, *_ = np.linalg.lstsq(design, np.clip(y, -1, 1), rcond=None)
    return xr.DataArray(coef[1:].T, dims=("claim", "term"),
                        coords={"claim": ds["claim"].values, "term": terms},
                        name="effect")  # fmt: skip


def _claim_ids(ds: xr.Dataset) -> dict[str, str]:
    """Claim text → its short id (``C1``, ``C2``, … in the order of ``ds["claim"]``)."""
    return {str(c): f"C{i + 1}" for i, c in enumerate(ds["claim"].values)}


def _claim_label(claim: str, ident: str, width: int = 60) -> str:
    """``"C3: <the claim>"``, wrapped at word boundaries into lines of at most ``width``."""
    import textwrap

    return "\n".join(textwrap.wrap(f"{ident}: {claim}", width, break_long_words=False))


def plot_calibration(ds: xr.Dataset, ax: Any = None) -> Any:
    """Heatmap of the claims × configurations, coloured by the mean margin (clipped ±1).

    Each row is labelled with its claim's id (as in ``calibration.md``) and full text,
    wrapped at word boundaries; each cell holds the share of search seeds where it holds.
    """
    import matplotlib.pyplot as plt
    import seaborn as sns

    mean = ds["margin"].clip(-1, 1).mean("seed").transpose("claim", "config")
    share = ds["holds"].mean("seed").transpose("claim", "config")
    ids = _claim_ids(ds)
    labels = [_claim_label(c, ids[c]) for c in map(str, ds["claim"].values)]
    if ax is None:
        rows = sum(label.count("\n") + 1 for label in labels)
        _, ax = plt.subplots(figsize=(1.1 * ds.sizes["config"] + 6, 0.3 * rows + 2.5),
                             layout="constrained")  # fmt: skip
    sns.heatmap(
        mean.values, ax=ax, cmap="RdBu", vmin=-1, vmax=1,  # symmetric: 0 is the centre
        annot=np.vectorize(lambda v: f"{v:.0%}")(share.values), fmt="",
        xticklabels=[str(c) for c in ds["config"].values],
        yticklabels=labels,
        cbar_kws={"label": "margin (mean over seeds, clipped to ±1)"},
    )  # fmt: skip
    ax.set_title("Where the paper's claims hold: margin by configuration (cells: share of seeds)")
    ax.tick_params(axis="x", rotation=60)
    ax.tick_params(axis="y", rotation=0, labelsize="small")
    ax.set_xlabel("configuration")
    return ax


def render_calibration(ds: xr.Dataset) -> str:
    """The text of ``calibration.md``."""
    sizes = json.loads(ds.attrs["search_sizes"])
    confirm_sizes = json.loads(ds.attrs["confirm_sizes"])
    seeds = json.loads(ds.attrs["search_seeds"])
    held = ds["holds"].sum("claim").mean("seed")
    lines = [
        "# Calibration: where the paper's claims hold",
        "",
        f"Study size `{ds.attrs['size']}`: {ds.attrs['evaluations']} evaluations (each runs "
        f"Figs. 2–5 once) in {float(ds.attrs['wall_seconds']) / 60:.1f} min.  Search sizes "
        f"{_sizes(sizes)} on seeds {seeds}; confirmation at {_sizes(confirm_sizes)} on seed "
        f"{ds.attrs['confirm_seed']}, which the search never used.  Choices searched (the "
        "first level of each is the `segments` preset's): "
        + "; ".join(f"{k}: {', '.join(v)}" for k, v in json.loads(ds.attrs["choices"]).items())
        + ".",
        "",
        "The claims are judged by the code that writes `summary.md`; a claim about every run "
        "(Fig. 5's convergence, the storage) holds when at least 80 % of the runs satisfy it.",
        "",
        "## Search (claims holding, mean over the search seeds)",
        "",
        "| configuration | stage | claims holding | " + " | ".join(
            f"C{i + 1}" for i in range(ds.sizes["claim"])) + " |",
        "|---|---|---|" + "---|" * ds.sizes["claim"],
    ]  # fmt: skip
    share = ds["holds"].mean("seed")
    for c in ds["config"].values:
        cells = " | ".join(f"{float(v):.0%}" for v in share.sel(config=c).values)
        lines.append(f"| {c} | {str(ds['stage'].sel(config=c).values)} | "
                     f"{float(held.sel(config=c)):.2f} | {cells} |")  # fmt: skip
    ids = _claim_ids(ds)
    lines += ["", "Claims:", ""] + [f"- {ident}: {c}" for c, ident in ids.items()] + [""]
    lines += [
        f"**Picked:** {ds.attrs['picked']} — the most claims on average over the search seeds"
        " (ties: the fewest choices away from `segments`, then the larger mean margin).",
        "",
        "## Confirmation on a held-out seed",
        "",
        "| claim | " + " | ".join(str(p) for p in ds["preset"].values) + " |",
        "|---|" + "---|" * ds.sizes["preset"],
    ]
    for claim in ds["claim"].values:
        cells = []
        for p in ds["preset"].values:
            m = float(ds["confirm_margin"].sel(preset=p, claim=claim))
            h = bool(ds["confirm_holds"].sel(preset=p, claim=claim))
            cells.append(f"{'yes' if h else '**no**'} ({format_margin(m)})")
        lines.append(f"| {ids[str(claim)]}: {claim} | " + " | ".join(cells) + " |")
    totals = ds["confirm_holds"].sum("claim")
    lines += ["", "Claims holding: " + ", ".join(
        f"{p}: {int(totals.sel(preset=p))} of {ds.sizes['claim']}" for p in ds["preset"].values
    ) + ".", ""]  # fmt: skip
    nowhere = [str(c) for c in ds["claim"].values
               if not bool(ds["holds"].sel(claim=c).any())]  # fmt: skip
    lines += ["## Claims that hold in no searched configuration", ""]
    if nowhere:
        for c in nowhere:
            best = ds["margin"].sel(claim=c).mean("seed")
            where = str(best.idxmax("config").values)
            lines.append(f"- {c}: best mean margin {format_margin(float(best.max()))} "
                         f"({where})")  # fmt: skip
    else:
        lines.append("None: every claim holds in some searched configuration.")
    effect = sensitivity_table(ds)
    if effect.sizes["term"]:
        lines += [
            "",
            "## What moves each claim",
            "",
            "Least-squares effect of each level on the claim's margin (clipped ±1), over every "
            "evaluation of the search (reference: the `segments` level); the largest effect "
            "of each claim in bold.",
            "",
            "| claim | " + " | ".join(str(t) for t in effect["term"].values) + " |",
            "|---|" + "---|" * effect.sizes["term"],
        ]
        for claim in effect["claim"].values:
            row = effect.sel(claim=claim).values
            top = int(np.argmax(np.abs(row)))
            cells = [f"**{v:+.2f}**" if j == top else f"{v:+.2f}" for j, v in enumerate(row)]
            claim = str(claim)
            lines.append(f"| {ids[claim]}: {claim} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _sizes(sizes: Mapping[str, int]) -> str:
    return ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in sizes.items())

