"""Figures 4 and 5's shared run: online feature selection (Algorithm 3) over successive tasks."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice, check_int
from bayes_featsel.domains import FigureSettings, get_domain
from bayes_featsel.experiments.common import (
    MIN_TASKS,
    _concat_runs,
    _domain_attrs,
    _sampling,
    _serial,
)
from bayes_featsel.experiments.figure_file import INT, PROVENANCE, STR
from bayes_featsel.experiments.runner import Executor, spawn_seeds
from bayes_featsel.multitask import POLICIES, counts_and_states
from bayes_featsel.online.loop import LEARNERS
from bayes_featsel.selection.predictive import task_predictive
from bayes_featsel.selection.select import select_features

__all__ = ["LEARNERS", "ONLINE_ATTRS", "online", "shared_run"]

#: The attributes of :func:`online`'s Dataset, as Figs. 4 and 5's file layouts allow them
#: (:mod:`~bayes_featsel.experiments.figure_file`), beside ``figure`` and the provenance.
ONLINE_ATTRS = {
    "seed": INT, "episodes_per_task": INT, "counted_policy": STR, "counted_states": STR,
    "selector": STR, "rule": STR, "task_options": STR, "q_options": STR, **PROVENANCE,
}  # fmt: skip


def _online_run(
    *,
    seed: int,
    tasks: int,
    episodes: int,
    task_options: Mapping[str, Any],
    q_options: Mapping[str, Any],
    selector: Mapping[str, Any],
    policy: str,
    states: str,
    heldout: int,
    domain: str | None = None,
    feature_set: str | None = None,
) -> xr.Dataset:
    from bayes_featsel.online.loop import run_online
    from bayes_featsel.online.selector import OnlineFeatureSelector

    spec = get_domain(domain, feature_set)
    features = list(spec.features)

    rule, prior = selector.get("rule", "mean"), selector.get("prior")
    rules = [str(rule)] + ([] if rule == "bayes" else ["bayes"])
    bayes: list[np.ndarray] = []
    inclusion: list[np.ndarray] = []

    def select_bayes(run: Any) -> None:
        # what OnlineFeatureSelector(rule="bayes") fed the same tasks selects: the rule on
        # the same per-task counts (tests/test_online.py checks the two agree)
        kept, p = select_features(
            run.selector.task_counts_, rule="bayes", prior=prior, return_inclusion=True
        )
        names = run.selector.history_["feature"].values
        bayes.append(np.isin(names, kept))
        inclusion.append(p.sel(feature=names).values)

    run = run_online(
        tasks, seed=seed, selector=OnlineFeatureSelector(**selector), learners=LEARNERS,
        policy=policy, states=states, episodes=episodes, learning_options=q_options,
        callback=None if rule == "bayes" else select_bayes, **_sampling(spec, task_options),
    )  # fmt: skip
    history = run.selector.history_
    counts = run.selector.counts_
    sizes = np.array([counts.sizes[f] for f in features], dtype=np.int64)
    out = xr.Dataset(
        {
            "returns": run.results["returns"].reset_coords(drop=True),
            "selected": history["selected"].sel(feature=features),
            "n_configurations": history["n_configurations"],
        }
    )
    if rule != "bayes":
        order = _feature_order(history, features)
        per_task = np.array(bayes)[:, order]
        out["selected_bayes"] = out["selected"].copy(data=per_task)
        out["n_configurations_bayes"] = out["n_configurations"].copy(
            data=np.where(out["selected_bayes"].values, sizes, 1).prod(axis=-1)
        )
        included = np.array(inclusion, dtype=np.float64)[:, order]
    else:  # the selector's own rule: its history records the inclusion
        included = history["inclusion"].sel(feature=features).values.astype(np.float64)
    out["inclusion_bayes"] = out["selected"].copy(data=included).astype(np.float64)
    if heldout:
        chosen = [out["selected"]] + ([out["selected_bayes"]] if rule != "bayes" else [])
        final = xr.concat(chosen, dim="rule").isel(task=-1).assign_coords(rule=rules)
        out = out.merge(_heldout(run, final, seed, heldout, task_options, states, prior, spec))
    return out.drop_attrs()


def _feature_order(history: xr.Dataset, features: list[str]) -> list[int]:
    """Positions of ``features`` (φ_full, in the figures' order) among a history's features."""
    names = history["feature"].values.tolist()
    return [names.index(f) for f in features]


def _heldout(
    run: Any,
    final: xr.DataArray,
    seed: int,
    n: int,
    task_options: Mapping[str, Any],
    states: str,
    prior: Any,
    spec: FigureSettings,
) -> xr.Dataset:
    """The held-out-task predictive of each rule's final selection and of the fixed sets.

    ``n`` fresh tasks from a stream of the run's seed that the run never draws from (a
    spawned child), scored with the run's prior from all its tasks' counts
    (``task_predictive(scheme="heldout")``, exact with ties: the tasks' states are given).
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
    fresh = spec.sample_tasks(n, rng, **dict(task_options))
    features = run.selector.history_["feature"].values.tolist()
    _, held = counts_and_states(fresh, features, states=states, task=list(range(n)))
    counts = run.selector.task_counts_

    def score(kept: list) -> tuple[float, float]:
        out = task_predictive(counts, kept, prior=prior, scheme="heldout", task_states=held)
        return float(out["mean"]), float(out["se"])

    by_rule = [score([f for f in spec.features if bool(final.sel(rule=r, feature=f))])
               for r in final["rule"].values]  # fmt: skip
    by_set = [score(list(spec.feature_sets[name])) for name in spec.reference_sets]
    sizes = {f: run.selector.counts_.sizes[f] for f in spec.features}
    return xr.Dataset(
        {
            "heldout_predictive": ("rule", [m for m, _ in by_rule]),
            "heldout_se": ("rule", [e for _, e in by_rule]),
            "reference_predictive": ("feature_set", [m for m, _ in by_set]),
            "reference_se": ("feature_set", [e for _, e in by_set]),
            "reference_configurations": (
                "feature_set",
                np.array([np.prod([sizes[f] for f in spec.feature_sets[k]])
                          for k in spec.reference_sets], dtype=np.int64),
            ),  # fmt: skip
        },
        coords={"rule": final["rule"].values, "feature_set": list(spec.reference_sets)},
    )


def online(
    *,
    runs: int = 10,
    tasks: int = 30,
    episodes: int = 30,
    seed: int | None = 0,
    task_options: Mapping[str, Any] | None = None,
    q_options: Mapping[str, Any] | None = None,
    selector: Mapping[str, Any] | None = None,
    policy: str = "optimal",
    states: str = "all",
    heldout: int = 10,
    executor: Executor | None = None,
    domain: str | None = None,
    feature_set: str | None = None,
) -> xr.Dataset:
    """Figures 4 and 5: online feature selection (Algorithm 3) over successive tasks.

    Each run is one :func:`~bayes_featsel.run_online` over ``tasks`` random
    tasks.  Each task is learned for ``episodes`` episodes three times, with the same seed:
    plain ε-greedy (``uniform``), ε-QPAP with the prior over all ten features counted from the
    earlier tasks (``full``), and ε-QPAP with the online-selected, marginalised prior θ^{t-1}
    (``adaptive``).  Then the task's policy is counted into θ_full (Algorithm 3, line 6) and
    the features re-selected (line 7).

    Beside the selector's rule (the paper's ω = mean by default), each run records what
    ``rule="bayes"`` selects after each task from the same tasks' per-task counts (the
    threshold-free search on the task-level predictive, the state-level fNML after task 1)
    and each feature's posterior inclusion probability from the sets that search scored
    (:func:`~bayes_featsel.selection.search.inclusion`): exactly what an
    ``OnlineFeatureSelector(rule="bayes")`` fed the same policies selects.  The learners'
    priors come from the selector's rule only.  At the end, each rule's final selection, and
    the fixed sets of :data:`REFERENCE_SETS`, are scored by their held-out-task predictive:
    the mean log probability that an action drawn from the prior of all the run's tasks (α⁰
    = the selector's ``prior``, default 0.5) is optimal in ``heldout`` fresh tasks.

    Parameters
    ----------
    runs, tasks, episodes : int
        Independent runs (paper 10), successive tasks (paper 30), episodes per task (the
        paper reports the 1st and the 30th).
    seed : int, optional
        Root seed.
    task_options, q_options : Mapping, optional
        Options of ``sample_task`` and ``q_learning``.
    selector : Mapping, optional
        Options of :class:`~bayes_featsel.OnlineFeatureSelector` (default: the
        paper's ω = mean plug-in Δ_f).
    policy : {"optimal", "qlearning"}
        Which policy of a solved task is counted: its optimal policy (value iteration), or
        the adaptive learner's greedy policy at the states whose Q-values it updated.
    states : {"all", "visited"}
        Which states are counted.
    heldout : int, default 10
        Fresh tasks per run on which the final selections are scored (0: none).
    executor : Executor, optional
        Where the runs go (default: serially here).
    domain, feature_set : str, optional
        A registered domain and its φ_full (None: the defaults,
        :mod:`~bayes_featsel.experiments.common`): the selector runs over φ_full and the
        fixed sets are its settings' reference sets.

    Returns
    -------
    xr.Dataset
        ``returns`` (``learner``, ``run``, ``task``, ``phase``) with phase ``start`` (first
        episode) and ``end`` (last episode); ``selected`` (``rule``, ``run``, ``task``,
        ``feature``) after each task by the selector's rule; ``n_configurations`` (``run``,
        ``task``): ∏K_f of the kept features; ``selected_bayes`` and
        ``n_configurations_bayes``: the same for ``rule="bayes"`` on the same per-task counts
        (absent when the selector's rule is ``"bayes"``); ``inclusion_bayes`` (``run``,
        ``task``, ``feature``): ``rule="bayes"``'s inclusion probabilities after each task.
        With ``heldout``:
        ``heldout_predictive`` and ``heldout_se`` (``rule``, ``run``; nats; ``rule`` is the
        selector's rule, then ``"bayes"``): the mean over the fresh tasks of each final
        selection's held-out log predictive, and its standard error over them;
        ``reference_predictive``, ``reference_se`` and ``reference_configurations``
        (``feature_set``, ``run``) for the fixed sets.
    """
    check_choice(policy, "policy", POLICIES)
    runs = check_int(runs, "runs", 1)
    tasks = check_int(tasks, f"tasks (Fig. 4 compares the priors from task {MIN_TASKS} on)",
                      MIN_TASKS)  # fmt: skip
    episodes = check_int(episodes, "episodes", 1)
    heldout = check_int(heldout, "heldout", 0)
    spec = get_domain(domain, feature_set)
    task_options = spec.options(task_options)
    q_options = dict(q_options or {})
    selector = dict(selector or {})
    jobs = [
        {"seed": s, "tasks": tasks, "episodes": episodes, "task_options": task_options,
         "q_options": q_options, "selector": selector, "policy": policy, "states": states,
         "heldout": heldout, "domain": spec.name, "feature_set": spec.full_set}
        for s in spawn_seeds(seed, runs)
    ]  # fmt: skip
    results = (executor or _serial()).map(_online_run, jobs, desc="online runs")
    ds = _concat_runs(results)
    ds["returns"] = ds["returns"].transpose("learner", "run", "task", "phase")
    for name in ("selected", "selected_bayes", "inclusion_bayes"):
        if name in ds:
            ds[name] = ds[name].transpose("run", "task", "feature")
    for name in ("n_configurations", "n_configurations_bayes"):
        if name in ds:
            ds[name] = ds[name].transpose("run", "task")
    ds["returns"].attrs = {"long_name": "undiscounted return", "episodes_per_task": episodes}
    ds["selected"].attrs = {
        "description": "feature kept after each task by the selector's rule (the paper's "
        "omega = mean by default)"
    }
    if "selected_bayes" in ds:
        ds["selected_bayes"].attrs = {
            "description": "feature kept after each task by rule='bayes' on the same "
            "per-task counts"
        }
    ds["inclusion_bayes"].attrs = {
        "description": "posterior inclusion probability of each feature after each task, "
        "from the sets rule='bayes' scored on the same per-task counts (Occam's window)"
    }
    if heldout:
        for name in ("heldout_predictive", "heldout_se", "reference_predictive", "reference_se"):
            ds[name].attrs = {"units": "nats", "heldout_tasks": heldout}
        ds["heldout_predictive"].attrs["description"] = (
            "mean over fresh tasks of the log probability that an action drawn from the "
            "prior of all the run's tasks over the final selection is optimal"
        )
    ds.attrs = {
        "seed": -1 if seed is None else seed,
        "episodes_per_task": episodes,
        "counted_policy": "optimal (value iteration)" if policy == "optimal"
        else "Q-learned greedy policy at updated states (adaptive learner)",
        "counted_states": states,
        "selector": repr(selector or {"rule": "mean", "method": "plugin"}),
        "rule": str(selector.get("rule", "mean")),
        "task_options": repr(task_options),
        "q_options": repr(q_options),
        **_domain_attrs(spec),
    }  # fmt: skip
    return ds


def shared_run(ctx: Any) -> xr.Dataset:
    """The one online run of Figs. 4 and 5 in ``reproduce`` (computed once, timed as both)."""
    return ctx.compute(
        "fig4+fig5", online, runs=ctx.settings["runs"], tasks=ctx.settings["tasks"],
        seed=ctx.seed, executor=ctx.executor, **ctx.on, **ctx.q_on,
        **({"policy": "qlearning"} if ctx.learned else {}),
    )  # fmt: skip
