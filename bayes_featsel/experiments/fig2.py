"""Figure 2: learning curves of ε-greedy Q-learning under each action prior."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int
from bayes_featsel.counts._count import keep
from bayes_featsel.domains import FigureSettings, get_domain
from bayes_featsel.experiments.common import (
    _concat_runs,
    _counted,
    _dense,
    _domain_attrs,
    _serial,
    _training_options,
    training_counts,
)
from bayes_featsel.experiments.figure_file import INT, PROVENANCE, STR, FileLayout, index, labels
from bayes_featsel.experiments.figures import Figure, RunContext, new_figure
from bayes_featsel.experiments.runner import Executor, spawn_seeds
from bayes_featsel.io.schema import Var, attr_str
from bayes_featsel.multitask import policy_counts, task_prior
from bayes_featsel.pooled.model import KappaEdgeWarning, pooled_prior
from bayes_featsel.rl import q_learning

__all__ = ["FIGURE", "fig2"]


def _fig2_run(
    *,
    seed: int,
    training_policies: int,
    episodes: int,
    task_options: Mapping[str, Any],
    q_options: Mapping[str, Any],
    states: str,
    domain: str | None = None,
    feature_set: str | None = None,
    policy: str = "optimal",
    policy_episodes: int = 100,
) -> xr.Dataset:
    spec = get_domain(domain, feature_set)
    rng = np.random.default_rng(seed)
    if spec.pooled:  # the pooled priors fit κ on per-task counts: count the tasks once so
        tasks = spec.sample_tasks(training_policies, rng, **spec.options(task_options))
        per_task = policy_counts(tasks, spec.counted_features, states=states, sparse=True,
                                 task=list(range(training_policies)),
                                 **_training_options(policy, policy_episodes, rng))  # fmt: skip
        counts = per_task.sum("task")  # integer counts: the same α, exactly
    else:
        counts = training_counts(
            training_policies, rng, task_options=task_options, states=states, domain=domain,
            feature_set=feature_set, policy=policy, policy_episodes=policy_episodes,
        )  # fmt: skip
    test = spec.sample_task(rng, **task_options)
    q_seed = int(rng.integers(2**63))
    learned = []
    for name in spec.priors:
        if name == "uniform":
            theta = None
        elif name in spec.pooled:
            theta = _pooled_table(per_task, spec, spec.pooled[name], test)
        else:
            theta = task_prior(_dense(keep(counts, spec.feature_sets[name])), test)
        # the same seed for every prior: common random numbers sharpen the comparison
        learned.append(q_learning(test, episodes, theta=theta, seed=q_seed, **q_options))
    dims = ("prior", "episode")
    return xr.Dataset(
        {
            "returns": (dims, np.stack([r.returns for r in learned])),
            "steps": (dims, np.stack([r.steps for r in learned]).astype(np.int64)),
            "collisions": (dims, np.stack([r.collisions for r in learned]).astype(np.int64)),
        },
        coords={"prior": list(spec.priors), "episode": np.arange(1, episodes + 1)},
    )


def _pooled_table(per_task: Any, spec: FigureSettings, chain: Any, test: Any) -> Any:
    """θ̄ of the pooled prior over the chain of feature-set names, for the test task.

    κ is fitted by the leave-one-task-out predictive (``fit="predictive"``: in the factory
    it beats empirical Bayes on held-out tasks, ``benchmarks/bench_pooled.py``); with one
    training task, by empirical Bayes; with no counts, None (uniform).  The chain is the
    figure's, fixed by design, so a level whose κ lands at the edge of its range (it adds
    nothing to its parent, :class:`~bayes_featsel.KappaEdgeWarning`) stays in it
    without a warning.
    """
    if per_task.n_observed == 0:
        return None
    fit = "predictive" if per_task.sizes["task"] >= 2 else "empirical_bayes"
    levels = [list(spec.feature_sets[name]) for name in chain]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", KappaEdgeWarning)
        prior = pooled_prior(per_task, chain=[[], *levels], fit=fit)
    return prior.table(test.observations)


def fig2(
    *,
    runs: int = 10,
    training_policies: int = 80,
    episodes: int = 100,
    seed: int | None = 0,
    task_options: Mapping[str, Any] | None = None,
    q_options: Mapping[str, Any] | None = None,
    states: str = "all",
    executor: Executor | None = None,
    domain: str | None = None,
    feature_set: str | None = None,
    policy: str = "optimal",
    policy_episodes: int = 100,
) -> xr.Dataset:
    """Figure 2: learning curves of ε-greedy Q-learning with uniform and φ1–φ4 priors.

    Each run draws ``training_policies`` random tasks, counts their optimal policies (Eq. 2)
    into α over φ4, marginalises to φ1–φ3, then learns one new random task (4 components)
    with ε-QPAP (Algorithm 1) under each prior θ = α/Σα (α⁰ = 0, uniform where unseen), and
    with plain ε-greedy ("uniform").  Beyond the paper, ``"phi4_pooled"`` is the pooled φ4
    prior of :func:`~bayes_featsel.pooled_prior` (chain φ2 → φ3 → φ4, κ by the
    leave-one-task-out predictive over the training tasks' per-task counts).

    Parameters
    ----------
    runs, training_policies, episodes : int
        Independent runs (paper 10), training policies (paper 80), episodes per task.
    seed : int, optional
        Root seed.
    task_options : Mapping, optional
        Options of the domain's ``sample_task`` (the factory's
        :func:`~bayes_featsel.domains.factory.sample_task`: ``shape``, ``wall_density``,
        ``n_types``, ``items``, ...).
    q_options : Mapping, optional
        Options of :func:`~bayes_featsel.q_learning` (paper: ε = 0.9, α^Q = 0.5, γ = 0.99).
    states : {"all", "visited"}
        Which states of the training policies are counted.
    executor : Executor, optional
        Where the runs go (default: serially here).
    domain, feature_set : str, optional
        A registered domain and its φ_full (None: the defaults,
        :mod:`~bayes_featsel.experiments.common`); the priors are its settings' (the
        factory's ``phi5x5`` adds a ``phi5x5`` curve).
    policy : {"optimal", "qlearning"}, default "optimal"
        How the training tasks are solved: exactly (value iteration), or by the paper's
        learner, ε-greedy Q-learning for ``policy_episodes`` episodes, its greedy policy
        counted over its tried actions at the states it updated.
    policy_episodes : int, default 100
        Q-learning episodes per training task (``policy="qlearning"``).

    Returns
    -------
    xr.Dataset
        ``returns``, ``steps`` and ``collisions`` (the steps of the episode that were
        collisions, ``QLearningResult.collisions``; zeros in a domain without a
        ``collision`` table) with dims (``prior``, ``run``, ``episode``).
    """
    spec = get_domain(domain, feature_set)
    runs = check_int(runs, "runs", 1)
    training_policies = check_int(training_policies, "training_policies", 0)
    episodes = check_int(episodes, "episodes", 1)
    task_options = spec.options(task_options)
    q_options = dict(q_options or {})
    seeds = spawn_seeds(seed, runs)
    jobs = [
        {"seed": s, "training_policies": training_policies, "episodes": episodes,
         "task_options": task_options, "q_options": q_options, "states": states,
         "domain": spec.name, "feature_set": spec.full_set, "policy": policy,
         "policy_episodes": policy_episodes}
        for s in seeds
    ]  # fmt: skip
    _training_options(policy, policy_episodes, np.random.default_rng(0))  # checks only
    results = (executor or _serial()).map(_fig2_run, jobs, desc="fig2 runs")
    ds = _concat_runs(results).transpose("prior", "run", "episode")
    ds["returns"].attrs = {"long_name": "undiscounted return per episode"}
    ds["collisions"].attrs = {"long_name": "collisions per episode (the domain's collision "
                              "table: the factory's moves into a wall, reward -100)"}  # fmt: skip
    ds.attrs = {
        "figure": "fig2",
        "training_policies": training_policies,
        "seed": -1 if seed is None else seed,
        "counted_policy": _counted(policy, policy_episodes),
        "counted_states": states,
        "task_options": repr(task_options),
        "q_options": repr(q_options),
        **_domain_attrs(spec),
    }
    return ds


def _run(ctx: RunContext) -> xr.Dataset:
    return ctx.compute(
        "fig2", fig2, runs=ctx.settings["runs"],
        training_policies=ctx.settings["training_policies"], episodes=ctx.settings["episodes"],
        seed=ctx.seed, executor=ctx.executor, **ctx.on, **ctx.q_on, **ctx.learned,
    )  # fmt: skip


def _draw(ds: xr.Dataset, band: str) -> Any:
    from bayes_featsel.plots import plot_fig2

    fig, (ax,) = new_figure()
    plot_fig2(ds, ax, band=band)
    return fig


def _describe(ds: xr.Dataset) -> str:
    policies = ds.attrs.get("training_policies", "the")
    return (f"return of each episode of ε-greedy Q-learning on a new task under each "
            f"action prior learnt from {policies} training policies, one colour per "
            "prior with its line and band over runs (below): higher is better, and a "
            "prior helps where its line lies above uniform's (black, no prior), "
            "above all in the first episodes")  # fmt: skip


def _measure(ds: xr.Dataset, settings: FigureSettings) -> list[str]:
    mean = ds["returns"].mean(("run", "episode")).to_series()
    return ["", "- Fig. 2, mean return over all episodes: "
            + ", ".join(f"{p} {v:,.1f}" for p, v in mean.items())]  # fmt: skip


_DIMS = ("prior", "run", "episode")
#: What ``fig2.nc`` holds (:mod:`~bayes_featsel.experiments.figure_file`).
LAYOUT = FileLayout(
    coords={"prior": labels("prior"), "run": index("run"), "episode": index("episode")},
    data_vars={
        "returns": Var(_DIMS, "f", {"long_name": STR}),
        "steps": Var(_DIMS, "i"),
        "collisions": Var(_DIMS, "i", {"long_name": STR}),
    },
    attrs={"figure": attr_str(choices=("fig2",)), "training_policies": INT,
           "seed": INT, "counted_policy": STR, "counted_states": STR,
           "task_options": STR, "q_options": STR, **PROVENANCE},
    optional_attrs=tuple(PROVENANCE),
)  # fmt: skip

FIGURE = Figure("fig2", _run, _draw, _describe, _measure,
                uses=("runs", "training_policies", "episodes"), layout=LAYOUT,
                banded=True)  # fmt: skip
