"""The paper's experiments (Section V, Figures 2–5), each a function returning an xr.Dataset.

Every experiment is a set of independent runs; run ``r`` gets its own integer seed from
``np.random.SeedSequence(seed).spawn(runs)``, and the runs go through an
:class:`~bayes_featsel.experiments.runner.Executor` (serial, local processes or dask), so the
results depend on the seed only.  Each run returns a small Dataset, and the runs are joined
with ``xr.concat(..., dim="run")``.  The policy counted from a solved task is its exact optimal
policy (value iteration: a learner that converged) at every non-terminal state unless an
experiment says otherwise (``policy=`` / ``states=``).  ``task_options`` are the options of
the domain's ``sample_task`` (the factory's :func:`~bayes_featsel.sample_task`: grid,
walls, component types, Items).

``domain=`` names the domain (:data:`~bayes_featsel.experiments.registry.DOMAINS`: the
factory by default, or ``"keydoor"``) and ``feature_set=`` its φ_full (the factory's
``"phi4"`` by default, or ``"phi5x5"``); the figures' priors, feature sets and feature order
come from its registry entry.  The factory's φ4 computes what it did before domains were
registered, bit for bit, and its Datasets carry no ``domain`` attr (the others record
``attrs["domain"]`` and ``attrs["feature_set"]``).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice, check_int
from bayes_featsel.counts._count import keep
from bayes_featsel.experiments.registry import ExperimentDomain, get_domain
from bayes_featsel.experiments.runner import Executor, spawn_seeds
from bayes_featsel.multitask import POLICIES, counts_and_states, policy_counts, task_prior
from bayes_featsel.online.loop import LEARNERS
from bayes_featsel.pooled.model import KappaEdgeWarning, pooled_prior
from bayes_featsel.rl import q_learning
from bayes_featsel.selection.importance import feature_importance
from bayes_featsel.selection.predictive import task_predictive
from bayes_featsel.selection.select import apply_rule, select_features

__all__ = [
    "LEARNERS",
    "MIN_TASKS",
    "PRIORS",
    "REFERENCE_SETS",
    "SCALES",
    "fig2",
    "fig3",
    "fig4",
    "fig5",
    "online",
    "training_counts",
]

#: The priors of Figure 2 on the factory's φ4: none (plain ε-greedy), the four feature sets,
#: and beyond the paper the pooled φ4 (φ4 pooled under φ3 under φ2, :func:`pooled_prior`)
#: (other domains and φ_full: their registry entry's ``priors``).
PRIORS: tuple[str, ...] = ("uniform", "phi1", "phi2", "phi3", "phi4", "phi4_pooled")

#: Fixed feature sets whose held-out-task predictive :func:`online` reports beside the
#: selections' on the factory's φ4 (the paper's φ2 = N/S/E/W, φ3, and φ4 = all ten; other
#: domains: their registry entry's ``reference_sets``).
REFERENCE_SETS: tuple[str, ...] = ("phi2", "phi3", "phi4")

#: The fewest successive tasks of Figs. 4–5: the first task has no prior for any learner,
#: so Fig. 4 compares the priors from the second task on.
MIN_TASKS = 2

#: Sizes of each scale; the paper's are 10 runs, 80 training policies, 30 tasks.
SCALES: dict[str, dict[str, int]] = {
    "quick": {"runs": 5, "training_policies": 40, "tasks": 20, "episodes": 100},
    "paper": {"runs": 10, "training_policies": 80, "tasks": 30, "episodes": 100},
}


def _serial() -> Executor:
    return Executor("serial")


def _domain_attrs(spec: ExperimentDomain) -> dict[str, str]:
    """``domain`` and ``feature_set`` attrs: none for the factory's φ4 (files as before)."""
    if spec.name == "factory" and spec.full_set == "phi4":
        return {}
    return {"domain": spec.name, "feature_set": spec.full_set}


def training_counts(
    n_policies: int,
    seed: int | np.random.Generator | None,
    *,
    task_options: Mapping[str, Any] | None = None,
    states: str = "all",
    domain: str = "factory",
    feature_set: str | None = None,
    policy: str = "optimal",
    policy_episodes: int = 100,
) -> xr.DataArray:
    """α over φ_full (the factory's ten features, φ4) from the policies of random tasks.

    Every smaller feature set's counts are a named sum of these (``keep``), which equals
    counting that set directly.  ``domain`` and ``feature_set`` pick the domain and its
    φ_full (:func:`~bayes_featsel.experiments.registry.get_domain`); a φ_full whose dense
    tensor is too large (the factory's ``phi5x5``) is counted sparse.  ``policy`` and
    ``policy_episodes`` as in :func:`_training_options`.
    """
    spec = get_domain(domain, feature_set)
    tasks = spec.sample_tasks(n_policies, seed, **spec.options(task_options))
    # the learner's seed: from the same generator after the tasks, or a spawned child of an
    # integer seed (never the tasks' own stream restarted)
    rng = (seed if isinstance(seed, np.random.Generator) else np.random.default_rng(
        None if seed is None else np.random.SeedSequence(seed).spawn(1)[0]))  # fmt: skip
    return policy_counts(tasks, spec.counted_features, states=states, sparse=spec.sparse,
                         **_training_options(policy, policy_episodes, rng))  # fmt: skip


def _training_options(policy: str, episodes: int, rng: np.random.Generator) -> dict[str, Any]:
    """How the training tasks are solved: exactly, or by the paper's learner.

    ``policy="optimal"`` (default): value iteration, every non-terminal state counted.
    ``"qlearning"``: ε-greedy Q-learning for ``episodes`` episodes per task (the paper's
    learner and settings), its greedy policy counted over the tried actions at the states it
    updated; the learner's seed is drawn from the run's generator.
    """
    check_choice(policy, "policy", POLICIES)
    if policy == "optimal":
        return {}
    return {"policy": "qlearning", "episodes": check_int(episodes, "policy_episodes", 1),
            "seed": int(rng.integers(2**63))}  # fmt: skip


def _fig2_run(
    *,
    seed: int,
    training_policies: int,
    episodes: int,
    task_options: Mapping[str, Any],
    q_options: Mapping[str, Any],
    states: str,
    domain: str = "factory",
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
        learned.append(q_learning(test, episodes, prior=theta, seed=q_seed, **q_options))
    dims = ("prior", "episode")
    return xr.Dataset(
        {
            "returns": (dims, np.stack([r.returns for r in learned])),
            "steps": (dims, np.stack([r.steps for r in learned]).astype(np.int64)),
            "collisions": (dims, np.stack([r.collisions for r in learned]).astype(np.int64)),
        },
        coords={"prior": list(spec.priors), "episode": np.arange(1, episodes + 1)},
    )


def _pooled_table(per_task: Any, spec: ExperimentDomain, chain: Any, test: Any) -> Any:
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
    domain: str = "factory",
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
        Options of :func:`~bayes_featsel.sample_task` (``shape``, ``wall_density``,
        ``n_types``, ``items``, ...).
    q_options : Mapping, optional
        Options of :func:`~bayes_featsel.q_learning` (paper: ε = 0.9, α^Q = 0.5, γ = 0.99).
    states : {"all", "visited"}
        Which states of the training policies are counted.
    executor : Executor, optional
        Where the runs go (default: serially here).
    domain, feature_set : str, optional
        The domain and its φ_full (see the module notes); the priors are the registry
        entry's (the factory's ``phi5x5`` adds a ``phi5x5`` curve).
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


def _counted(policy: str, episodes: int) -> str:
    """The ``counted_policy`` attr of Figs. 2–3."""
    if policy == "optimal":
        return "optimal (value iteration)"
    return f"Q-learned greedy policy after {episodes} episodes (tried actions, updated states)"


def _dense(counts: Any) -> xr.DataArray:
    """Counts as a DataArray: sparse counts (phi5x5's) marginalised to a set that fits."""
    return counts if isinstance(counts, xr.DataArray) else counts.to_dataarray()


def _concat_runs(results: list[xr.Dataset]) -> xr.Dataset:
    """Join the runs' Datasets along a new ``run`` dim (coord 0, 1, ...)."""
    return xr.concat(results, dim="run").assign_coords(run=np.arange(len(results)))


def fig3(
    *,
    training_policies: int = 80,
    seed: int | None = 0,
    task_options: Mapping[str, Any] | None = None,
    states: str = "all",
    prior: float = 0.5,
    domain: str = "factory",
    feature_set: str | None = None,
    policy: str = "optimal",
    policy_episodes: int = 100,
) -> xr.Dataset:
    """Figure 3: importance Δ_f of each feature within each of φ1–φ4 (Algorithm 2).

    Parameters
    ----------
    training_policies : int
        Optimal policies of random tasks counted into α (paper 80).
    seed : int, optional
        Seed of the tasks.
    task_options : Mapping, optional
        Options of :func:`~bayes_featsel.sample_task`.
    states : {"all", "visited"}
        Which states are counted.
    prior : float
        α⁰ of the posterior of Δ_f (model (b), on every cell).
    domain, feature_set : str, optional
        The domain and its φ_full (see the module notes): the sets are the registry
        entry's importance sets (the factory's ``phi5x5`` adds a ``phi5x5`` row over all
        26 features).
    policy, policy_episodes
        How the training tasks are solved, as in :func:`fig2`.

    Returns
    -------
    xr.Dataset
        Dims (``feature_set``, ``feature``) over all of φ_full (the factory's ten):
        ``plugin`` (the paper's Δ_f), ``posterior`` and ``posterior_sd`` (mean and sd of the
        coherent posterior of Δ_f, model (b): ≥ 0 in every draw, a band rather than a test),
        ``member`` (bool: the feature is in the set; other cells are NaN), ``selected``
        (Algorithm 2, ω = mean).
    """
    spec = get_domain(domain, feature_set)
    training_policies = check_int(training_policies, "training_policies", 1)
    task_options = spec.options(task_options)
    counts = training_counts(training_policies, seed, task_options=task_options, states=states,
                             domain=domain, feature_set=feature_set, policy=policy,
                             policy_episodes=policy_episodes)  # fmt: skip
    sets = list(spec.importance_sets)
    per_set = []
    for name in sets:
        sub = keep(counts, spec.feature_sets[name])
        plug = feature_importance(sub)
        post = feature_importance(sub, method="posterior", prior=prior)
        per_set.append(
            xr.Dataset(
                {
                    "plugin": plug["delta"],
                    "posterior": post["delta"],
                    "posterior_sd": post["delta_sd"],
                    "selected": ("feature", apply_rule(plug, "mean").support),  # Algorithm 2
                }
            )
        )
    # outer join over the features: a feature outside a set is NaN there
    ds = xr.concat(per_set, dim="feature_set", join="outer").assign_coords(feature_set=sets)
    ds = ds.reindex(feature=list(spec.features)).drop_attrs()
    ds["member"] = ds["plugin"].notnull()
    ds["selected"] = ds["selected"].fillna(False).astype(bool)
    ds = ds[["plugin", "posterior", "posterior_sd", "member", "selected"]]
    ds["plugin"].attrs = {"long_name": "plug-in Δ_f (Eq. 5)", "units": "bits"}
    ds["posterior"].attrs = {
        "long_name": "posterior mean Δ_f (model (b): one Dirichlet per coarse context)",
        "units": "bits",
    }
    ds["posterior_sd"].attrs = {"long_name": "posterior sd of Δ_f", "units": "bits"}
    ds.attrs = {
        "figure": "fig3",
        "training_policies": training_policies,
        "seed": -1 if seed is None else seed,
        "prior": prior,
        "counted_policy": _counted(policy, policy_episodes),
        "counted_states": states,
        "task_options": repr(task_options),
        "n_observed_contexts": _observed_contexts(counts),
        **_domain_attrs(spec),
    }
    return ds


def _observed_contexts(counts: Any) -> int:
    """Contexts φ with some count (the stored rows of sparse counts hold mass)."""
    if isinstance(counts, xr.DataArray):
        return int((counts.sum("action") > 0).sum())
    return int((counts.rows.sum(1) > 0).sum())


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
    domain: str = "factory",
    feature_set: str | None = None,
) -> xr.Dataset:
    from bayes_featsel.online.loop import run_online
    from bayes_featsel.online.selector import OnlineFeatureSelector

    spec = get_domain(domain, feature_set)
    features = list(spec.features)

    rule, prior = selector.get("rule", "mean"), selector.get("prior")
    rules = [str(rule)] + ([] if rule == "bayes" else ["bayes"])
    bayes: list[np.ndarray] = []

    def select_bayes(run: Any) -> None:
        # what OnlineFeatureSelector(rule="bayes") fed the same tasks selects: the rule on
        # the same per-task counts (tests/test_online.py checks the two agree)
        kept = select_features(run.selector.task_counts_, rule="bayes", prior=prior)
        bayes.append(np.isin(run.selector.history_["feature"].values, kept))

    # the factory's φ4 through run_online's own sampler (its runs as before), others by name
    sampling: dict[str, Any] = (
        {"task_options": task_options} if spec.default_sampler
        else {"task_sampler": spec.sampler(task_options), "features": features}
    )  # fmt: skip
    run = run_online(
        tasks, seed=seed, selector=OnlineFeatureSelector(**selector), learners=LEARNERS,
        policy=policy, states=states, episodes=episodes, learning_options=q_options,
        callback=None if rule == "bayes" else select_bayes, **sampling,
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
        per_task = np.array(bayes)[:, _feature_order(history, features)]
        out["selected_bayes"] = out["selected"].copy(data=per_task)
        out["n_configurations_bayes"] = out["n_configurations"].copy(
            data=np.where(out["selected_bayes"].values, sizes, 1).prod(axis=-1)
        )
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
    spec: ExperimentDomain,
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
        out = task_predictive(counts, kept, prior=prior, scheme="heldout", states=held)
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
    domain: str = "factory",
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
    threshold-free search on the task-level predictive, the state-level evidence after
    task 1): exactly what an ``OnlineFeatureSelector(rule="bayes")`` fed the same policies
    selects.  The learners' priors come from the selector's rule only.  At the end, each
    rule's final selection, and the fixed sets of :data:`REFERENCE_SETS`, are scored by
    their held-out-task predictive: the mean log probability that an action drawn from the
    prior of all the run's tasks (α⁰ = the selector's ``prior``, default 0.5) is optimal
    in ``heldout`` fresh tasks.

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
        The domain and its φ_full (see the module notes): the selector runs over φ_full
        and the fixed sets are the registry entry's reference sets.

    Returns
    -------
    xr.Dataset
        ``returns`` (``learner``, ``run``, ``task``, ``phase``) with phase ``start`` (first
        episode) and ``end`` (last episode); ``selected`` (``rule``, ``run``, ``task``,
        ``feature``) after each task by the selector's rule; ``n_configurations`` (``run``,
        ``task``): ∏K_f of the kept features; ``selected_bayes`` and
        ``n_configurations_bayes``: the same for ``rule="bayes"`` on the same per-task counts
        (absent when the selector's rule is ``"bayes"``).  With ``heldout``:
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
    for name in ("selected", "selected_bayes"):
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


def fig4_dataset(ds: xr.Dataset) -> xr.Dataset:
    """Figure 4's part of :func:`online`'s result: the returns, with the run's attrs."""
    out = ds[["returns"]]
    out.attrs = dict(ds.attrs, figure="fig4")
    return out


def fig4(**kwargs: Any) -> xr.Dataset:
    """Figure 4: first- and last-episode returns over successive tasks; see :func:`online`."""
    return fig4_dataset(online(**kwargs))


#: The variables of Figure 5's Dataset (those that :func:`online` computed).
FIG5_VARIABLES: tuple[str, ...] = (
    "selected", "n_configurations", "selected_bayes", "n_configurations_bayes",
    "heldout_predictive", "heldout_se",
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
