"""How much the factory's selection results (the paper's) depend on choices it leaves open.

Online selection (Algorithm 3, counting each task's optimal policy) is rerun under each
configuration of :data:`CONFIGS` — wall form and density, grid size, number of component
types, the Items definition, tie counting, and counting all states against only the visited
ones — and
the final selection and Δ_f are compared with the paper's (N/S/E/W only).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int
from bayes_featsel.domains.factory import DIAGONALS, FEATURE_SETS, FEATURES
from bayes_featsel.experiments.runner import Executor, spawn_seeds
from bayes_featsel.selection.select import select_features

__all__ = ["CONFIGS", "render_sensitivity", "sensitivity"]

#: name → (task options of ``sample_task``, counting options of ``run_online``); each row
#: changes one choice of the default configuration (the ``cells`` preset: single-cell walls
#: over 20 % of a 15×15 interior, 8 component types, Items = stage).
CONFIGS: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    "default": ({}, {}),
    "wall segments of 2–6 cells": ({"preset": "segments"}, {}),
    "walls 10 %": ({"wall_density": 0.1}, {}),
    "walls 30 %": ({"wall_density": 0.3}, {}),
    "single-cell walls 12 %": ({"wall_density": 0.12, "segment_length": (1, 1)}, {}),
    "grid 20×20": ({"shape": (20, 20)}, {}),
    "grid 20×20, single-cell walls 12 %": (
        {"shape": (20, 20), "wall_density": 0.12, "segment_length": (1, 1)},
        {},
    ),
    "14 component types": ({"n_types": 14}, {}),
    "Items = next": ({"items": "next"}, {}),
    "Items = holding": ({"items": "holding"}, {}),
    "ties: first arg-max only": ({}, {"ties": "first"}),
    "visited states only": ({}, {"states": "visited"}),
}


def _selection_run(
    *, seed: int, tasks: int, task_options: Mapping[str, Any], counting: Mapping[str, Any]
) -> dict[str, np.ndarray]:
    from bayes_featsel.online.loop import run_online

    # selection only needs the counted optimal policies: one plain ε-greedy episode per task
    # is the cheapest learner run_online accepts
    run = run_online(
        tasks, seed=seed, learners="uniform", episodes=1, task_options=dict(task_options),
        **counting,
    )
    sel = run.selector
    last = sel.history_.isel(task=-1)
    # the threshold-free rule on the run's per-task counts: the task-level predictive
    bayes = select_features(sel.task_counts_, rule="bayes")
    return {
        "delta": last["delta"].sel(feature=list(FEATURES)).values,
        "omega": float(last["omega"]),
        "selected": last["selected"].sel(feature=list(FEATURES)).values,
        "selected_bayes": np.isin(FEATURES, bayes),
    }


def sensitivity(
    *,
    configs: Mapping[str, tuple[dict[str, Any], dict[str, Any]]] | None = None,
    seeds: int = 5,
    tasks: int = 30,
    seed: int | None = 0,
    executor: Executor | None = None,
) -> xr.Dataset:
    """Final online selection and Δ_f under each configuration.

    Parameters
    ----------
    configs : Mapping, optional
        name → (``sample_task`` options, ``SolvedTask.optimal`` options); default
        :data:`CONFIGS`.
    seeds, tasks : int
        Independent runs per configuration and tasks per run.
    seed : int, optional
        Root seed; every configuration sees the same run seeds.
    executor : Executor, optional
        Where the runs go (default: serially here).

    Returns
    -------
    xr.Dataset
        ``delta`` and ``selected`` (``config``, ``seed``, ``feature``) after the last task,
        ``omega`` (``config``, ``seed``), and ``selected_bayes``: ``rule="bayes"`` on the
        run's per-task counts (the threshold-free backward search on the leave-one-task-out
        predictive, α⁰ = 0.5), the same tasks as the paper's rule saw.
    """
    configs = dict(CONFIGS if configs is None else configs)
    if not configs:
        raise ValueError("configs is empty")
    seeds = check_int(seeds, "seeds", 1)
    tasks = check_int(tasks, "tasks", 1)
    run_seeds = spawn_seeds(seed, seeds)
    jobs = [
        {"seed": s, "tasks": tasks, "task_options": dom, "counting": cnt}
        for dom, cnt in configs.values()
        for s in run_seeds
    ]
    res = (executor or Executor("serial")).map(_selection_run, jobs, desc="sensitivity")
    shape = (len(configs), seeds)
    delta = np.array([r["delta"] for r in res]).reshape(*shape, len(FEATURES))
    selected = np.array([r["selected"] for r in res]).reshape(*shape, len(FEATURES))
    bayes = np.array([r["selected_bayes"] for r in res]).reshape(*shape, len(FEATURES))
    omega = np.array([r["omega"] for r in res]).reshape(shape)
    ds = xr.Dataset(
        {
            "delta": (("config", "seed", "feature"), delta),
            "selected": (("config", "seed", "feature"), selected),
            "selected_bayes": (("config", "seed", "feature"), bayes),
            "omega": (("config", "seed"), omega),
        },
        coords={"config": list(configs), "seed": np.arange(seeds), "feature": list(FEATURES)},
    )
    ds.attrs = {"tasks": tasks, "root_seed": -1 if seed is None else seed,
                "configs": repr(configs)}  # fmt: skip
    return ds


def render_sensitivity(ds: xr.Dataset) -> str:
    """The markdown table of ``sensitivity.md``."""
    nsew = np.isin(FEATURES, FEATURE_SETS["phi2"])
    n = ds.sizes["seed"]
    lines = [
        "# Sensitivity of online feature selection",
        "",
        f"Algorithm 3 with the paper's ω = mean plug-in Δ_f, counting each task's optimal "
        f"policy, after {ds.attrs['tasks']} tasks; {n} seeds per row (the same seeds in every "
        "row). Δ/ω is the mean over seeds of a feature's Δ_f divided by the threshold ω. "
        "The rule=bayes columns are the threshold-free selection on the same runs' per-task "
        "counts (a backward search on the leave-one-task-out predictive, α⁰ = 0.5).",
        "",
        "| configuration | exactly N/S/E/W selected | top four Δ_f = N/S/E/W | mean # selected "
        "| PosMM Δ/ω | Items Δ/ω | max diagonal Δ/ω | exactly N/S/E/W, rule=bayes "
        "| mean # selected, rule=bayes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for cfg in ds["config"].values:
        sub = ds.sel(config=cfg)
        sel = sub["selected"].values
        exact = int((sel == nsew).all(axis=1).sum())
        bayes = sub["selected_bayes"].values
        exact_bayes = int((bayes == nsew).all(axis=1).sum())
        top4 = 0
        for d in sub["delta"].values:
            top4 += set(np.argsort(-d)[:4]) == set(np.flatnonzero(nsew))
        # ω = 0 only when every Δ_f is 0: report the ratio as 0 there rather than inf/NaN
        omega = sub["omega"].where(sub["omega"] > 0)
        ratio = (sub["delta"] / omega).fillna(0.0).mean("seed")
        diag = ratio.sel(feature=list(DIAGONALS)).max()
        lines.append(
            f"| {cfg} | {exact}/{n} | {top4}/{n} | {sel.sum(axis=1).mean():.1f} | "
            f"{float(ratio.sel(feature='PosMM')):.2f} | {float(ratio.sel(feature='Items')):.2f}"
            f" | {float(diag):.2f} | {exact_bayes}/{n} | {bayes.sum(axis=1).mean():.1f} |"
        )
    return "\n".join(lines) + "\n"
