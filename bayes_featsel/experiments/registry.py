"""The domains the experiments run on: a registry, name → what the figures need of a domain.

``reproduce --domain NAME`` and the ``domain=`` argument of :mod:`bayes_featsel.experiments.paper`
look a domain up here; a new domain is one :class:`ExperimentDomain` and one line in
:data:`DOMAINS`.  Each names its task sampler, its features (φ_full, the order of the figures'
``feature`` dim), its feature sets, which of them Figs. 2, 3 and 5 use, and whether the paper's
claims (made for the factory) are judged on it.  A domain may offer more than one φ_full (its
*feature sets of the full observation*, ``--feature-set``): the factory's ``phi4`` (the paper's
ten features, the default) and ``phi5x5`` (the 5×5 cells around the robot plus Items).

Everything a worker process needs is the domain's name and φ_full's name (two strings), so the
runs' jobs pickle as before; :func:`get_domain` rebuilds the rest where the run executes.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["DOMAINS", "ExperimentDomain", "get_domain"]


@dataclass(frozen=True)
class ExperimentDomain:
    """What the paper's experiments need of a domain.

    Attributes
    ----------
    name : str
        The registry key (``--domain``).
    description : str
        One line for the summary.
    sample_task : callable
        ``sample_task(rng, **task_options) -> Domain``.
    sample_tasks : callable
        ``sample_tasks(n, rng, **task_options) -> list[Domain]``, the same stream as ``n``
        calls of ``sample_task``.
    features : tuple of str
        φ_full: the features counted, in the order of the figures' ``feature`` dim.
    feature_sets : Mapping[str, list of str]
        Named subsets of ``features``.
    priors : tuple of str
        Fig. 2's priors: ``"uniform"`` (plain ε-greedy) and keys of ``feature_sets``.
    importance_sets : tuple of str
        Fig. 3's feature sets (keys of ``feature_sets``).
    reference_sets : tuple of str
        The fixed sets whose held-out predictive Fig. 5 reports.
    counted : str or tuple of str
        What :func:`~bayes_featsel.policy_counts` is given for φ_full.
    full_set : str
        The name of φ_full (``--feature-set``).
    relevant : tuple of str
        The features the domain documents as relevant (a fact of its dynamics), reported
        beside the selections; empty where the domain states none.
    paper_claims : bool
        Whether the paper's claims (about the factory's φ1–φ4) are judged on the results.
    task_options : Mapping
        Options given to ``sample_task`` by default (under the caller's own).
    default_sampler : bool
        The online runs use :func:`~bayes_featsel.run_online`'s own sampler (the factory's
        ``sample_task`` with ``task_options``), rather than ``task_sampler=``.
    sparse : bool
        Count φ_full into :class:`~bayes_featsel.SparseCounts` (its dense tensor is too large).
    pooled : Mapping[str, tuple of str]
        Fig. 2's pooled priors (:func:`~bayes_featsel.pooled_prior`): prior name → the chain
        of feature-set names, coarse to fine, whose finest is pooled under the others (each
        name must also be in ``priors``).
    """

    name: str
    description: str
    sample_task: Callable[..., Any]
    sample_tasks: Callable[..., list]
    features: tuple[str, ...]
    feature_sets: Mapping[str, Sequence[str]]
    priors: tuple[str, ...]
    importance_sets: tuple[str, ...]
    reference_sets: tuple[str, ...]
    counted: str | tuple[str, ...]
    full_set: str
    relevant: tuple[str, ...] = ()
    paper_claims: bool = False
    task_options: Mapping[str, Any] = field(default_factory=dict)
    default_sampler: bool = False
    sparse: bool = False
    pooled: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def options(self, task_options: Mapping[str, Any] | None) -> dict[str, Any]:
        """The domain's default ``task_options`` under the caller's."""
        return {**self.task_options, **dict(task_options or {})}

    def sampler(self, task_options: Mapping[str, Any]) -> Callable[..., Any]:
        """The :data:`~bayes_featsel.domains.TaskSampler` of the online runs."""
        if not task_options:
            return self.sample_task
        return functools.partial(self.sample_task, **task_options)

    @property
    def counted_features(self) -> str | list[str]:
        """``counted`` as :func:`~bayes_featsel.policy_counts` takes it."""
        return self.counted if isinstance(self.counted, str) else list(self.counted)


def _factory(full_set: str) -> ExperimentDomain:
    from bayes_featsel.domains import factory

    if full_set == "phi4":
        return ExperimentDomain(
            name="factory",
            description="the factory domain of the paper (Section V-A), φ_full = φ4 (ten "
            "features: the 3×3 cells around the robot and Items)",
            sample_task=factory.sample_task,
            sample_tasks=factory.sample_tasks,
            features=tuple(factory.FEATURES),
            feature_sets=factory.FEATURE_SETS,
            priors=("uniform", "phi1", "phi2", "phi3", "phi4", "phi4_pooled"),
            importance_sets=("phi1", "phi2", "phi3", "phi4"),
            reference_sets=("phi2", "phi3", "phi4"),
            counted="phi4",
            full_set="phi4",
            paper_claims=True,
            default_sampler=True,
            pooled={"phi4_pooled": ("phi2", "phi3", "phi4")},
        )
    return ExperimentDomain(
        name="factory",
        description="the factory domain of the paper (Section V-A), φ_full = phi5x5 (26 "
        "features: the 5×5 cells around the robot and Items; the 3×3 names as in φ4)",
        sample_task=factory.sample_task,
        sample_tasks=factory.sample_tasks,
        features=tuple(factory.FEATURES_5X5),
        feature_sets={**factory.FEATURE_SETS, "phi5x5": list(factory.FEATURES_5X5)},
        # phi1-phi4 marginalised from the 26 features' counts; the 26 features themselves
        # only pooled (one Dirichlet per 5x5 context sees almost no counts: almost every
        # context of a task is one state)
        priors=("uniform", "phi1", "phi2", "phi3", "phi4", "phi5x5_pooled"),
        importance_sets=("phi1", "phi2", "phi3", "phi4", "phi5x5"),
        reference_sets=("phi2", "phi3", "phi4", "phi5x5"),
        counted=tuple(factory.FEATURES_5X5),
        full_set="phi5x5",
        paper_claims=True,
        task_options={"neighbourhood": 5},
        sparse=True,
        pooled={"phi5x5_pooled": ("phi2", "phi3", "phi4", "phi5x5")},
    )


def _keydoor(full_set: str) -> ExperimentDomain:
    from bayes_featsel.domains import keydoor

    return ExperimentDomain(
        name="keydoor",
        description="the key-and-door gridworld (bayes_featsel.domains.keydoor): eight "
        "features, the dynamics read North/South/East/West, Here and HasKey",
        sample_task=keydoor.sample_task,
        sample_tasks=keydoor.sample_tasks,
        features=tuple(keydoor.FEATURES),
        feature_sets=keydoor.FEATURE_SETS,
        priors=("uniform", "here", "cross", "local", "all"),
        importance_sets=("here", "cross", "local", "all"),
        reference_sets=("cross", "local", "all"),
        counted=tuple(keydoor.FEATURES),
        full_set="all",
        relevant=tuple(keydoor.RELEVANT),
    )


#: Domain name → (the φ_full names it offers, the default first; a builder of its entry).
DOMAINS: dict[str, tuple[tuple[str, ...], Callable[[str], ExperimentDomain]]] = {
    "factory": (("phi4", "phi5x5"), _factory),
    "keydoor": (("all",), _keydoor),
}


@functools.cache
def get_domain(name: str = "factory", feature_set: str | None = None) -> ExperimentDomain:
    """The registry entry of domain ``name`` with φ_full ``feature_set`` (default: its first).

    Raises
    ------
    ValueError
        Naming the known domains, or the domain's feature sets.
    """
    if name not in DOMAINS:
        raise ValueError(f"domain must be one of {sorted(DOMAINS)}, got {name!r}")
    sets, build = DOMAINS[name]
    if feature_set is None:
        feature_set = sets[0]
    if feature_set not in sets:
        raise ValueError(
            f"feature_set must be one of {list(sets)} for domain {name!r}, got {feature_set!r}"
        )
    return build(feature_set)
