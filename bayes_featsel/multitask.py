r"""Where policies meet counts: many tasks' policies → the count tensor α (paper Eq. 1–2).

The RL layer (:mod:`bayes_featsel.rl`) knows nothing of counts, and :mod:`bayes_featsel.counts`
nothing of RL; this module joins them:

- :func:`solve_task` — a task's policy: exact (value iteration, standing in for a learner that
  converged) or Q-learned (ε-greedy or ε-QPAP), with the states where it may be counted;
- :func:`policy_counts` — one call from a set of tasks to α over any feature set φ1–φ4;
- :func:`counts_and_states` — per-task counts and the states they were counted from, for the
  task-level predictive (:func:`bayes_featsel.task_predictive`, exact when actions tie);
- :func:`task_prior` — the per-state table θ_φ(s) of a new task, for ε-QPAP (Algorithm 1);
- :func:`learn_task` — Algorithm 1 on a new task with the prior of some counts.

A task is any :class:`~bayes_featsel.Domain` (the protocol of
:mod:`bayes_featsel.domains.base`: MDP tables, start states, action labels, observations),
checked by its attributes, not its class; :class:`~bayes_featsel.FactoryDomain` is
one.  Feature sets are validated against the features of the tasks' observations: a name of
a feature set is one of the default domain's (:func:`~bayes_featsel.domains.get_domain`: the
sets of its first φ_full, the factory's ``"phi1"`` … ``"phi4"``), and names its features.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import (
    SeedLike,
    check_alpha0_kind,
    check_choice,
    check_seed,
    describe,
    refuse_unused,
)
from bayes_featsel.counts._count import checked, count_actions, is_counts, labels_of
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.domains import Domain, get_domain
from bayes_featsel.priors import prior_table
from bayes_featsel.rl import (
    QLearningResult,
    evaluate_greedy,
    optimal_actions,
    q_learning,
    value_iteration,
)

__all__ = [
    "POLICIES",
    "STATES",
    "TIES",
    "SolvedTask",
    "counts_and_states",
    "feature_list",
    "learn_task",
    "policy_counts",
    "solve_task",
    "task_prior",
]

#: How a task's policy is computed (:func:`solve_task`).
POLICIES: tuple[str, ...] = ("optimal", "qlearning")
#: Which states of a task are counted (:meth:`SolvedTask.optimal`).
STATES: tuple[str, ...] = ("all", "visited")
#: How a tied arg-max set is counted (:meth:`SolvedTask.optimal`).
TIES: tuple[str, ...] = ("all", "first")


@dataclass(frozen=True)
class SolvedTask:
    """A task with a policy to count.

    Attributes
    ----------
    domain : Domain
        The task (any :class:`~bayes_featsel.Domain`).
    Q : xr.DataArray
        Action values (``state``, ``action``); the policy is their tie-aware arg-max set.
    counted : np.ndarray or None
        bool ``(n_states,)``: the states at which the policy may be counted — for a Q-learned
        policy, the states whose Q-values were updated; None means every state.
    policy : str
        ``"optimal"`` (value iteration) or ``"qlearning"``.
    learning : QLearningResult or None
        The learning run, for a Q-learned policy; its ``tried`` mask limits each state's
        arg-max set to the actions tried there (see :meth:`optimal`).
    """

    domain: Domain
    Q: xr.DataArray
    counted: np.ndarray | None = None
    policy: str = "optimal"
    learning: QLearningResult | None = None

    @classmethod
    def from_qlearning(cls, domain: Domain, result: QLearningResult) -> SolvedTask:
        """Wrap a :func:`~bayes_featsel.q_learning` run (counted where ``.updated``)."""
        return cls(domain, result.Q, result.updated, "qlearning", result)

    def optimal(
        self, *, states: str = "all", ties: str = "all", atol: float = 1e-6
    ) -> xr.DataArray:
        """The (``state``, ``action``) mask that gets counted: Eq. 1's arg-max sets.

        Rows are all False at terminal states, at states outside ``counted`` and, with
        ``states="visited"``, at states no greedy rollout from a start state passes through.
        With ``ties="first"`` only the first action of a tied arg-max set is kept (one count
        per state, as a deterministic policy would give); ``"all"`` counts each tied action
        (Eq. 1 as written).

        For a Q-learned policy (``learning`` given) the arg-max set of a state is taken over
        the actions tried there only (``learning.tried``): an untried action still holds its
        initial Q-value, which says nothing of the action and would otherwise beat the
        tried ones (rewards are mostly negative).  A state with no tried action is not
        counted.
        """
        check_choice(states, "states", STATES)
        check_choice(ties, "ties", TIES)
        allowed = None if self.learning is None else self.learning.tried
        opt = optimal_actions(self.Q, terminal=self.domain.terminal, atol=atol, allowed=allowed)
        if ties == "first":
            opt = opt & (opt.cumsum("action") == 1)
        keep = np.ones(len(self.domain.terminal), dtype=bool)
        if self.counted is not None:
            keep &= self.counted
        if states == "visited":
            keep &= evaluate_greedy(self.domain, self.Q).visited
        return opt & xr.DataArray(keep, dims="state")


def solve_task(
    domain: Domain,
    *,
    policy: str = "optimal",
    gamma: float = 0.99,
    episodes: int | None = None,
    theta: np.ndarray | None = None,
    seed: SeedLike = None,
    **q_options: Any,
) -> SolvedTask:
    """Compute a task's policy.

    Parameters
    ----------
    domain : Domain
        The task: a :class:`~bayes_featsel.FactoryDomain` or any other object with
        the attributes of the :class:`~bayes_featsel.Domain` protocol.
    policy : {"optimal", "qlearning"}, default "optimal"
        ``"optimal"``: Q* by :func:`~bayes_featsel.value_iteration`, counted at every
        state.  ``"qlearning"``: :func:`~bayes_featsel.q_learning` for ``episodes``
        episodes (ε-QPAP when ``theta`` is given), counted where Q was updated, each
        state's arg-max set over the actions tried there (:meth:`SolvedTask.optimal`).
    gamma : float, default 0.99
        Discount factor γ.
    episodes : int, optional
        Episodes of Q-learning; required with ``policy="qlearning"``.
    theta : np.ndarray, optional
        θ table for ε-QPAP, float ``(n_states, n_actions)`` (see :func:`task_prior`); only
        with ``policy="qlearning"`` (with ``"optimal"`` it would have no effect and is a
        ``ValueError``).  α⁰ (a scalar or pseudo-counts), a count tensor or a fitted prior
        is a ``TypeError`` (:func:`~bayes_featsel.q_learning`).
    seed : int, np.random.Generator or None
        For Q-learning.
    **q_options
        Further options of :func:`~bayes_featsel.q_learning` (``epsilon``,
        ``learning_rate``, ``max_steps``, …).

    Returns
    -------
    SolvedTask
    """
    _check_domain(domain, "domain")
    check_choice(policy, "policy", POLICIES)
    if policy == "optimal":
        if episodes is not None or theta is not None or q_options:
            extra = [k for k, v in (("episodes", episodes), ("theta", theta)) if v is not None]
            raise ValueError(f"{extra + sorted(q_options)} apply to policy='qlearning' only")
        return SolvedTask(domain, value_iteration(domain, gamma))
    if episodes is None:
        raise ValueError("episodes is required with policy='qlearning'")
    result = q_learning(domain, episodes, theta=theta, gamma=gamma, seed=seed, **q_options)
    return SolvedTask.from_qlearning(domain, result)


def feature_list(
    features: str | Sequence[str] | None,
    name: str = "features",
    *,
    known: Sequence[Hashable] | None = None,
) -> list:
    """Normalise a feature set to a list of feature names in the domain's order.

    Parameters
    ----------
    features : str, sequence of str or None
        The name of one of the default domain's feature sets (those of its first φ_full,
        :func:`~bayes_featsel.domains.get_domain`: the factory's ``"phi1"`` … ``"phi4"``),
        distinct names of ``known``, or None for all of ``known``.
    name : str, default "features"
        The argument name used in error messages.
    known : sequence, optional
        The domain's features, in its order: the ``feature`` coord of its observations
        (default: the default domain's first φ_full).  A named feature set must name
        features of ``known``.

    Returns
    -------
    list
        The features, in the order of ``known`` whatever order they were given in.
    """
    default = get_domain()
    known = list(default.features) if known is None else list(known)
    if features is None:
        return known
    if isinstance(features, str):
        if features not in default.feature_sets:
            raise ValueError(
                f"{name} must be a feature set of the {default.name} domain "
                f"{list(default.feature_sets)} or a list of features, got {features!r}"
            )
        task = f"{name}={features!r} is a feature set of the {default.name} domain, but a task"
        return _observed_features(default.feature_sets[features], known, task)
    if not isinstance(features, Sequence):
        raise TypeError(f"{name} must be a str or a sequence of str, got {features!r}")
    names = list(features)
    unknown = [f for f in names if f not in known]
    if unknown or not names or len(set(names)) != len(names):
        raise ValueError(f"{name} must list distinct features of {known}, got {names}")
    return [f for f in known if f in names]


def _observed_features(features: Sequence, observed: Sequence, task: str, hint: str = "") -> list:
    """``features`` as a list when each is in ``observed`` (a task's features), else a ValueError.

    The error reads ``"<task> has no features [...] in its observations (it has [...])<hint>"``.
    """
    missing = [f for f in features if f not in observed]
    if missing:
        have = list(observed)
        raise ValueError(
            f"{task} has no features {missing} in its observations (it has {have}){hint}"
        )
    return list(features)


def _check_domain(domain: Any, name: str) -> None:
    """A :class:`~bayes_featsel.Domain` (by its attributes), else a TypeError."""
    if not isinstance(domain, Domain):
        missing = [
            a
            for a in ("next_state", "reward", "terminal", "start_states", "actions",
                      "observations")
            if not hasattr(domain, a)
        ]  # fmt: skip
        raise TypeError(
            f"{name} must be a Domain (a FactoryDomain, or any object with the attributes "
            f"next_state, reward, terminal, start_states, actions and observations), got "
            f"{type(domain).__name__} without {missing}"
        )


def policy_counts(
    tasks: Domain | SolvedTask | Sequence[Domain | SolvedTask],
    feature_set: str | Sequence[str] = "phi4",
    *,
    policy: str = "optimal",
    states: str = "all",
    ties: str = "all",
    counts: xr.DataArray | None = None,
    task: Sequence[Hashable] | None = None,
    sparse: bool = False,
    gamma: float = 0.99,
    atol: float = 1e-6,
    episodes: int | None = None,
    seed: SeedLike = None,
    **q_options: Any,
) -> xr.DataArray | SparseCounts:
    r"""Count the policies of a set of tasks into α over a feature set (Eq. 1–2).

    For each task, every action of the tie-aware arg-max set at every counted state adds +1
    to :math:`\alpha_{\phi(s)}(a)`.  Terminal states are never counted.

    Parameters
    ----------
    tasks : Domain, SolvedTask, or a sequence of them
        Tasks; a bare :class:`~bayes_featsel.Domain` (a
        :class:`~bayes_featsel.FactoryDomain` or any object of the protocol) is
        solved here with ``policy``; a :class:`SolvedTask` (e.g.
        ``SolvedTask.from_qlearning(domain, result)``) is counted as it is.
    feature_set : str or list of str, default "phi4"
        The name of one of the default domain's feature sets (the factory's ``"phi1"`` …
        ``"phi4"``) or feature names of the tasks' observations (the count dims follow the
        order of the first task's ``feature`` coord; see :func:`feature_list`).
    policy : {"optimal", "qlearning"}, default "optimal"
        How bare domains are solved (see :func:`solve_task`); ``episodes``, ``seed`` and
        ``q_options`` apply to ``"qlearning"`` only (an error otherwise).
    states : {"all", "visited"}, default "all"
        ``"all"``: every non-terminal state (Eq. 2's sum over each equivalence class
        :math:`[s]_\phi`).  ``"visited"``: only the states that greedy rollouts from every
        start state pass through.
    ties : {"all", "first"}, default "all"
        Count every action of a tied arg-max set (Eq. 1), or only the first.
    counts : xr.DataArray, optional
        Counts to add into (same features, e.g. from an earlier call).
    task : sequence of hashable, optional
        One label per task: the result gets a ``task`` dim with one slice per task.
    sparse : bool, default False
        Count into :class:`~bayes_featsel.SparseCounts` (observed contexts only): per-task
        counts of φ4 over 30 tasks hold 1.4·10⁸ cells when dense.  Counting into a
        ``SparseCounts`` ``counts=`` is sparse by itself.
    gamma, atol : float
        Discount of the solver; tie tolerance of the arg-max sets.
    episodes : int, optional
        Q-learning episodes per task (``policy="qlearning"``).
    seed : int, np.random.Generator or None
        One generator for all tasks' Q-learning runs.
    **q_options
        Further options of :func:`~bayes_featsel.q_learning`.

    Returns
    -------
    xr.DataArray or SparseCounts
        α, dims ``(*feature_set, "action")`` (``("task", …)`` with ``task``), as
        :func:`bayes_featsel.count_actions` returns; ``attrs["n_policies"]`` counts the
        policies added.
    """
    features, task, observations, masks = _masks(
        tasks, feature_set, policy=policy, states=states, ties=ties, task=task, gamma=gamma,
        atol=atol, episodes=episodes, seed=seed, **q_options,
    )  # fmt: skip
    if task is not None:
        for label, obs, mask in zip(task, observations, masks, strict=True):
            counts = count_actions(obs, mask, counts=counts, task=label, sparse=sparse)
    elif all(
        all(o.attrs["values"][f] == observations[0].attrs["values"][f] for f in features)
        for o in observations
    ):
        # Eq. 2 sums over states and policies alike: one count over all tasks' states at once
        before = 0 if counts is None else int(counts.attrs.get("n_policies", 0))
        stacked = xr.DataArray(
            np.concatenate([o.values for o in observations]),
            dims=("state", "feature"),
            coords={"feature": features},
            attrs={"values": {f: observations[0].attrs["values"][f] for f in features}},
        )
        optimal = xr.DataArray(
            np.concatenate([m.values for m in masks]),
            dims=("state", "action"),
            coords={"action": masks[0]["action"].values},
        )
        counts = count_actions(stacked, optimal, counts=counts, sparse=sparse)
        counts.attrs["n_policies"] = before + len(observations)
    else:  # tasks with different Items definitions: labels map task by task
        for obs, mask in zip(observations, masks, strict=True):
            counts = count_actions(obs, mask, counts=counts, sparse=sparse)
    counts.attrs["feature_set"] = feature_set if isinstance(feature_set, str) else "custom"
    counts.attrs["states"] = states
    return counts


def _masks(
    tasks: Any,
    feature_set: str | Sequence[str],
    *,
    policy: str,
    states: str,
    ties: str,
    task: Sequence[Hashable] | None,
    gamma: float,
    atol: float,
    episodes: int | None,
    seed: SeedLike,
    **q_options: Any,
) -> tuple[list[str], list | None, list[xr.DataArray], list[xr.DataArray]]:
    """Check the arguments of :func:`policy_counts` and solve bare domains.

    Returns the features, the task labels, and each task's observations over the features
    and its counted optimal-action mask.
    """
    if isinstance(tasks, SolvedTask | Domain):
        tasks = [tasks]
    tasks = list(tasks)
    if not tasks:
        raise ValueError("tasks is empty")
    first = tasks[0].domain if isinstance(tasks[0], SolvedTask) else tasks[0]
    known = first.observations["feature"].values.tolist() if isinstance(first, Domain) else None
    features = feature_list(feature_set, "feature_set", known=known)
    check_choice(states, "states", STATES)
    check_choice(ties, "ties", TIES)
    check_choice(policy, "policy", POLICIES)
    if policy == "optimal" and (episodes is not None or seed is not None or q_options):
        extra = [k for k, v in (("episodes", episodes), ("seed", seed)) if v is not None]
        raise ValueError(f"{extra + sorted(q_options)} apply to policy='qlearning' only")
    if task is not None:
        task = list(task)
        if len(task) != len(tasks):
            raise ValueError(f"task has {len(task)} labels for {len(tasks)} tasks")
    rng = check_seed(seed, "seed")
    observations, masks = [], []
    for i, item in enumerate(tasks):
        if isinstance(item, SolvedTask):
            solved = item
        elif isinstance(item, Domain):
            if policy == "optimal":
                solved = solve_task(item, gamma=gamma)
            else:
                solved = solve_task(
                    item, policy=policy, gamma=gamma, episodes=episodes, seed=rng, **q_options
                )
        else:
            raise TypeError(
                f"tasks[{i}] must be a Domain (e.g. a FactoryDomain) or a SolvedTask, got "
                f"{type(item).__name__}"
            )
        observations.append(solved.domain.observations.sel(feature=features))
        masks.append(solved.optimal(states=states, ties=ties, atol=atol))
    return features, task, observations, masks


def counts_and_states(
    tasks: Domain | SolvedTask | Sequence[Domain | SolvedTask],
    feature_set: str | Sequence[str] = "phi4",
    *,
    task: Sequence[Hashable] | None = None,
    sparse: bool = True,
    policy: str = "optimal",
    states: str = "all",
    ties: str = "all",
    gamma: float = 0.99,
    atol: float = 1e-6,
    episodes: int | None = None,
    seed: SeedLike = None,
    **q_options: Any,
) -> tuple[xr.DataArray | SparseCounts, dict[Hashable, tuple[xr.DataArray, xr.DataArray]]]:
    """Per-task counts and the states they were counted from, from one solve of each task.

    What :func:`bayes_featsel.task_predictive` needs to score ties exactly: counts with a
    ``task`` dim, and each task's observations and optimal masks (a context row ``[1, 1]``
    of counts may be one state with a tie or two states; the masks say which).

    Parameters
    ----------
    tasks : Domain, SolvedTask, or a sequence of them
        As in :func:`policy_counts`.
    feature_set : str or list of str, default "phi4"
        The features counted (and kept in the observations).
    task : sequence of hashable, optional
        One label per task (default ``0 .. n-1``).
    sparse : bool, default True
        Counts as :class:`~bayes_featsel.SparseCounts` (observed contexts only).
    policy, states, ties, gamma, atol, episodes, seed, **q_options
        As in :func:`policy_counts`.

    Returns
    -------
    counts : xr.DataArray or SparseCounts
        α with a ``task`` dim, as ``policy_counts(tasks, feature_set, task=task, ...)``.
    states : dict
        Task label → ``(observations, optimal)``: the task's observations over
        ``feature_set`` (value labels in ``attrs["values"]``) and the mask that was counted
        (all-False rows at terminal and uncounted states).

    Examples
    --------
    >>> import bayes_featsel as bfs
    >>> from bayes_featsel.multitask import counts_and_states
    >>> train, _ = counts_and_states(bfs.sample_tasks(3, 0, shape=(8, 8), n_components=2))
    >>> _, held_out = counts_and_states(
    ...     bfs.sample_tasks(2, 1, shape=(8, 8), n_components=2), task=["new0", "new1"]
    ... )
    >>> out = bfs.task_predictive(train, ["PosMM"], scheme="heldout", task_states=held_out)
    >>> out["task"].values.tolist()
    ['new0', 'new1']
    """
    n = 1 if isinstance(tasks, SolvedTask | Domain) else len(tasks)
    labels = list(range(n)) if task is None else task
    features, labels, observations, masks = _masks(
        tasks, feature_set, policy=policy, states=states, ties=ties, task=labels, gamma=gamma,
        atol=atol, episodes=episodes, seed=seed, **q_options,
    )  # fmt: skip
    counts = None
    for label, obs, mask in zip(labels, observations, masks, strict=True):
        counts = count_actions(obs, mask, counts=counts, task=label, sparse=sparse)
    counts.attrs["feature_set"] = feature_set if isinstance(feature_set, str) else "custom"
    counts.attrs["states"] = states
    return counts, dict(zip(labels, zip(observations, masks, strict=True), strict=True))


def task_prior(
    counts: xr.DataArray | None, domain: Domain, *, prior: Any = None
) -> np.ndarray | None:
    """θ_φ(s) of every state of a task, from counts α: the ``theta`` of ε-QPAP.

    Parameters
    ----------
    counts : xr.DataArray, SparseCounts, fitted prior or None
        α over any subset of the domain's features (a ``task`` dim is summed out), dense or
        sparse, or a fitted prior with ``table`` and ``actions`` (a
        :class:`~bayes_featsel.PooledPrior`).  None gives None (uniform exploration).
    domain : Domain
        The new task (any :class:`~bayes_featsel.Domain`).
    prior : float or array_like, optional
        Hyperprior α⁰ of count tensors (see :func:`bayes_featsel.prior_table`); contexts
        without mass get the normalised α⁰ (uniform for a scalar).  None: 0 per cell.  With
        a fitted prior it must be None or 0, and with ``counts=None`` it must be None: there
        it would have no effect.

    Returns
    -------
    np.ndarray or None
        float ``(n_states, n_actions)``, rows summing to 1, actions in ``domain.actions``
        order.

    Raises
    ------
    TypeError
        When ``counts`` is not a count tensor or a fitted prior, or ``prior`` is not α⁰ (a θ
        table, a count tensor, a fitted prior).
    ValueError
        When ``counts`` is invalid or its ``action`` labels are not the domain's actions,
        or ``prior`` is out of range or would have no effect.
    """
    check_alpha0_kind(prior, "prior")
    if counts is None:
        refuse_unused(
            prior,
            "prior",
            "without counts (counts=None) there is no action prior for α⁰ to smooth: the "
            "task is learnt by plain ε-greedy",
            "pass the earlier tasks' counts= (e.g. from policy_counts) or leave prior=None",
        )
        return None
    if prior is None:
        prior = 0.0
    _check_domain(domain, "domain")
    if is_counts(counts):
        counts = checked(counts)
        labels = labels_of(counts, "action")
    elif callable(getattr(counts, "table", None)) and hasattr(counts, "actions"):
        labels = list(counts.actions)  # a fitted prior, e.g. a PooledPrior
    else:
        theta = isinstance(counts, np.ndarray) and counts.ndim == 2
        raise TypeError(
            "counts must be a count tensor (xr.DataArray or SparseCounts) or a fitted prior "
            f"with table() and actions, got {describe(counts)}"
            + (" (a θ table goes to q_learning(theta=...) as it is)" if theta else "")
        )
    actions = list(domain.actions)
    if len(labels) != len(set(labels)) or set(labels) != set(actions):
        raise ValueError(
            f"counts must have the domain's actions {actions} on its 'action' dim, got {labels}"
        )
    if isinstance(counts, xr.DataArray) and labels != actions:
        counts = counts.sel(action=actions)
    table = prior_table(counts, domain.observations, prior=prior)
    if not isinstance(counts, xr.DataArray) and labels != actions:
        table = np.ascontiguousarray(table[:, [labels.index(a) for a in actions]])
    return table


def learn_task(
    domain: Domain,
    episodes: int,
    *,
    counts: xr.DataArray | None = None,
    prior: Any = None,
    seed: SeedLike = None,
    **q_options: Any,
) -> QLearningResult:
    """Learn a new task with ε-QPAP on the action prior of ``counts`` (Algorithm 1).

    Parameters
    ----------
    domain : Domain
        The new task (any :class:`~bayes_featsel.Domain`).
    episodes : int
        Episodes of Q-learning.
    counts : xr.DataArray, SparseCounts or fitted prior, optional
        α from earlier tasks (or a fitted prior, as in :func:`task_prior`); None learns
        with uniform exploration (plain ε-greedy).
    prior : float or array_like, optional
        Hyperprior α⁰ of :func:`task_prior` (None: 0 per cell).  Only with ``counts``: with
        ``counts=None`` it would have no effect and is a ``ValueError``; a θ table is a
        ``TypeError`` (it goes to :func:`~bayes_featsel.q_learning` as ``theta=``).
    seed : int, np.random.Generator or None
        Seed of the run.
    **q_options
        Options of :func:`~bayes_featsel.q_learning` (``epsilon``, ``learning_rate``,
        ``gamma``, ``max_steps``, …).

    Returns
    -------
    QLearningResult
    """
    theta = task_prior(counts, domain, prior=prior)
    return q_learning(domain, episodes, theta=theta, seed=seed, **q_options)
