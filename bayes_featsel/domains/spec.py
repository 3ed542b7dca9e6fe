"""What a domain registers: a :class:`DomainSpec`, read by the library, experiments and CLI.

A domain folder ``domains/<name>/`` defines a module-level ``SPEC`` (a :class:`DomainSpec`) in
its ``__init__``; :mod:`bayes_featsel.domains.registry` collects them.  The spec holds:

- the figure settings of each φ_full the domain offers (:class:`FigureSettings`: the task
  sampler, the features, the feature sets, which sets each figure uses); the default
  domain's first φ_full is also what :func:`~bayes_featsel.policy_counts` and
  :func:`~bayes_featsel.run_online` use without a domain of their own;
- its presets (:class:`Preset`: named task and learner options, ``--preset``);
- the claims judged on its figures (functions returning :class:`Claim` records) and the
  extra lines it adds to ``summary.md``;
- what the CLI offers for it (a help line, the studies it runs, the settings of its
  sensitivity study, :class:`Sensitivity`).

A folder whose tasks are a benchmark of a study rather than of the figures defines
``BENCHMARK`` instead: a record of the study's type (:class:`ViewBenchmark`), which the
study finds by that type (:func:`~bayes_featsel.domains.registry.get_benchmark`).

Nothing here knows of counts, entropies or selection (DESIGN.md §1): the claims are
functions of the figures' Datasets.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

__all__ = [
    "Claim",
    "ClaimChecks",
    "DomainSpec",
    "FigureSettings",
    "Preset",
    "Sensitivity",
    "ViewBenchmark",
]


class Claim(NamedTuple):
    """One claim judged on a run.

    ``margin`` is signed and scaled per claim (0 at the boundary; the claim holds when it is
    ≥ 0, > 0 for strict comparisons).
    """

    claim: str
    measured: str
    margin: float
    holds: bool


@dataclass(frozen=True)
class Preset:
    """A named configuration of a domain and its learner (``reproduce --preset``).

    Attributes
    ----------
    name : str
        The key in :attr:`DomainSpec.presets`.
    description : str
        One line for ``summary.md``.
    task_options : Mapping
        Options of the domain's ``sample_task``.
    q_options : Mapping
        Options of :func:`~bayes_featsel.q_learning` (ε and α^Q annealing, step cap).
    """

    name: str
    description: str
    task_options: Mapping[str, Any] = field(default_factory=dict)
    q_options: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class FigureSettings:
    """What the figures need of a domain with one φ_full.

    Attributes
    ----------
    name : str
        The domain's registry key (``--domain``).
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
        Whether the domain's claims are judged on the results.
    task_options : Mapping
        Options given to ``sample_task`` by default (under the caller's own).
    default_sampler : bool
        The online runs use :func:`~bayes_featsel.run_online`'s own sampler (with
        ``task_options``), rather than ``task_sampler=``: true only of the default domain's
        first φ_full, whose ``sample_task`` that sampler is.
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


@dataclass(frozen=True)
class Sensitivity:
    """A domain's sensitivity study (``reproduce sensitivity``): what it varies and reports.

    :func:`~bayes_featsel.experiments.sensitivity` reruns online selection under each
    configuration on the domain's first φ_full, and ``sensitivity.md`` compares each run's
    final selection with ``expected``.

    Attributes
    ----------
    configs : Mapping[str, tuple[Mapping, Mapping]]
        Configuration name → (options of the domain's ``sample_task``, counting options of
        :func:`~bayes_featsel.run_online`: ``ties``, ``states``); each changes one choice of
        the domain's default configuration.
    expected : tuple of str
        The selection each run's is compared with (features of the first φ_full).
    expected_label : str
        How the table names ``expected``.
    ratios : tuple of str
        Features whose Δ_f / ω the table gives a column each.
    max_ratios : Mapping[str, tuple of str]
        Column label → features: a column of the largest Δ_f / ω among them.
    """

    configs: Mapping[str, tuple[Mapping[str, Any], Mapping[str, Any]]]
    expected: tuple[str, ...]
    expected_label: str
    ratios: tuple[str, ...] = ()
    max_ratios: Mapping[str, tuple[str, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class ClaimChecks:
    """What a saved judgement of a domain's claims must hold to be trusted again.

    The calibration study (``reproduce calibrate``) reuses a saved evaluation only when its
    claims and margins agree with these.

    Attributes
    ----------
    claims : tuple of str
        The claims judged on the domain's figures, in the order they are judged.
    ranges : Mapping[int, tuple[float, float]]
        Claim index → (low, high): the range a margin's definition confines it to.
    ordered : tuple of (int, int)
        Pairs (i, j) whose definitions order their margins, margin i ≤ margin j.
    """

    claims: tuple[str, ...]
    ranges: Mapping[int, tuple[float, float]] = field(default_factory=dict)
    ordered: tuple[tuple[int, int], ...] = ()


#: ``claims(figure_key, ds) -> list[Claim]``: the claims judged on one figure of the domain.
ClaimsFn = Callable[[str, Any], list]
#: ``lines(results) -> list[str]``: lines a domain adds to ``summary.md`` after the claims.
LinesFn = Callable[[Mapping[str, Any]], list]


@dataclass(frozen=True)
class DomainSpec:
    """Everything the experiments, the CLI and the summary read of one domain.

    Attributes
    ----------
    name : str
        The registry key (``--domain``).
    help : str
        The CLI's line for the domain.
    settings : Mapping[str, callable]
        φ_full name → a builder of its :class:`FigureSettings` (the default first):
        ``--feature-set``.  Built on first use, so importing the registry stays cheap.
    default : bool
        The library's default domain (``reproduce`` without ``--domain``, the figures' files
        without a ``domain`` attr); exactly one registered domain is.
    presets : Mapping[str, Preset]
        Named configurations (``--preset``); empty where the domain has none.
    default_preset : str, optional
        The preset used without ``--preset`` (a key of ``presets``).
    studies : tuple of str
        The studies beyond the figures that run on the domain's default φ_full
        (``"sensitivity"``, ``"calibrate"``).
    claims : callable, optional
        ``claims(figure_key, ds)``: the claims judged on a figure (:class:`Claim` records);
        None where no claims are judged on the domain.
    claims_note : str
        How the claims' margins are scaled (the paragraph above the claims' table).
    summary_lines : callable, optional
        ``summary_lines(results)``: the domain's own sections of ``summary.md`` after the
        claims (measurements beyond its claims).
    counted_note : str
        A sentence under "What was counted" for the domain's figures.
    preset_option : str, optional
        The option of ``sample_task`` that names a preset (a key of ``presets``), which
        :func:`~bayes_featsel.run_online` sets to ``default_preset`` where its options leave
        the preset open (:meth:`named_preset`).
    preset_fixes : tuple of str
        The options of ``sample_task`` that fix what a preset names: with one of them given,
        no preset is named.
    sensitivity : Sensitivity, optional
        The settings of the sensitivity study, for a domain whose ``studies`` list it.
    claim_checks : ClaimChecks, optional
        What a saved judgement of the claims must hold, for a domain whose ``studies`` list
        the calibration.
    """

    name: str
    help: str
    settings: Mapping[str, Callable[[], FigureSettings]]
    default: bool = False
    presets: Mapping[str, Preset] = field(default_factory=dict)
    default_preset: str | None = None
    studies: tuple[str, ...] = ()
    claims: ClaimsFn | None = None
    claims_note: str = ""
    summary_lines: LinesFn | None = None
    counted_note: str = ""
    preset_option: str | None = None
    preset_fixes: tuple[str, ...] = ()
    sensitivity: Sensitivity | None = None
    claim_checks: ClaimChecks | None = None

    def __post_init__(self) -> None:
        if ("sensitivity" in self.studies) != (self.sensitivity is not None):
            raise ValueError(
                f"domain {self.name!r}: a spec lists the sensitivity study in studies exactly "
                "when it gives its settings (sensitivity=)"
            )

    @property
    def full_sets(self) -> tuple[str, ...]:
        """The φ_full names the domain offers, the default first."""
        return tuple(self.settings)

    def preset(self, name: str | None) -> Preset | None:
        """The preset ``name`` (None: the default; None where the domain has no presets)."""
        if name is None:
            name = self.default_preset
            if name is None:
                return None
        if name not in self.presets:
            raise ValueError(f"preset must be one of {sorted(self.presets)}, got {name!r}")
        return self.presets[name]

    def named_preset(self, task_options: Mapping[str, Any]) -> dict[str, Any]:
        """``task_options`` with the preset named: ``preset_option=default_preset`` added.

        Nothing is added where the domain has no preset option or default, or where the
        options name a preset or set an option of ``preset_fixes``.  A run that records its
        options so keeps meaning the same tasks whatever the default preset later becomes.
        """
        options = dict(task_options)
        if self.preset_option is None or self.default_preset is None:
            return options
        if any(key in options for key in (self.preset_option, *self.preset_fixes)):
            return options
        return {**options, self.preset_option: self.default_preset}


@dataclass(frozen=True)
class ViewBenchmark:
    """A benchmark of seeded layouts planned exactly, seen through an egocentric square view.

    What the view study (:mod:`bayes_featsel.experiments.minigrid`) reads of the domain that
    registers it as its folder's ``BENCHMARK``: each seed is one task, planned exactly, and
    played on its real gymnasium env.

    Attributes
    ----------
    name : str
        The benchmark's registry key.
    task_type : type
        The class of the planned tasks: a :class:`~bayes_featsel.Domain` with ``seed``,
        ``optimal`` (the tie-aware optimal-action mask, state × action), ``plan``,
        ``tie_share``, ``n_views``, ``seconds`` (planning time) and ``max_steps`` (the env's
        step limit), its observations' labels in ``observations.attrs["values"]``.
    plan : callable
        ``plan(seed, **options) -> task``.
    make_env : callable
        ``make_env(task) -> gymnasium.Env``: the task's real env, reset to its layout, whose
        ``info["state"]`` is the task's state.
    observer : callable
        ``observer(task) -> features``, ``features(obs, info) -> dict``: the labels of one
        observation of the task's env, as the task's observations have them.
    features : tuple of str
        The features, in the order of the tasks' observations.
    actions : tuple of str
        The action labels.
    env_id : callable
        ``env_id(size) -> str``: the gymnasium id of the benchmark's env of a size.
    view_size : int
        Side of the square view.
    agent : tuple of int
        The agent's (row, col) in the view.
    cell_position : callable
        ``cell_position(feature) -> (row, col)``, or None for a feature outside the view.
    carry_feature : str
        The one feature outside the view.
    reward_note : str
        What the tasks' reward is, for the study's attrs.
    """

    name: str
    task_type: type
    plan: Callable[..., Any]
    make_env: Callable[[Any], Any]
    observer: Callable[[Any], Callable[[Any, Any], dict]]
    features: tuple[str, ...]
    actions: tuple[str, ...]
    env_id: Callable[[int], str]
    view_size: int
    agent: tuple[int, int]
    cell_position: Callable[[Any], tuple[int, int] | None]
    carry_feature: str
    reward_note: str
