r"""The selection rules of :func:`~bayes_featsel.select_features`, one function each.

A rule takes a :class:`RuleInput` (the importance Dataset of
:func:`~bayes_featsel.feature_importance`, the rule as given, and the counts and
importance options when the caller has them) and returns a :class:`Verdict`: the bool mask
of the kept features over ``importance.feature``, the threshold ω it used (Algorithm 2,
line 7) and, for a rule that selects by a score, that score.  A :class:`Rule` record says
which importance method the rule needs; :data:`RULES` names them, and a float rule is
:data:`THRESHOLD` with that ω.

Adding a rule is one function here and one line in :data:`RULES`: the name then becomes a
choice of ``rule=`` in ``select_features`` (from counts or from an importance) and
``OnlineFeatureSelector``, and the selector's history records the ω and score it returns.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from bayes_featsel.selection.search import search_features

__all__ = ["RULES", "THRESHOLD", "Rule", "RuleInput", "Verdict"]


class RuleInput(NamedTuple):
    """What a rule gets."""

    #: The result of ``feature_importance`` (``delta`` over ``feature``, its attrs).
    importance: xr.Dataset
    #: The rule as resolved: its name, or the float ω of a threshold.
    rule: str | float
    #: The counts as the caller holds them (a ``task`` dim kept, which ``feature_importance``
    #: sums out), or None where the caller has only the importance (see ``Rule.needs_counts``).
    counts: Any
    #: The importance options the caller used (``prior``, ``model``, ``base``, ...).
    options: Mapping[str, Any]

    @property
    def delta(self) -> np.ndarray:
        """Δ_f per feature, in the order of ``importance.feature``."""
        return self.importance["delta"].values


class Verdict(NamedTuple):
    """What a rule returns: the kept features' mask, its threshold and its score."""

    #: bool mask of the kept features over ``importance.feature``.
    keep: np.ndarray
    #: The threshold ω used, a finite float the selector's history records (a
    #: threshold-free rule returns the boundary its criterion has, as the evidence's 0).
    omega: float
    #: The score the rule selected by (``"predictive"``, ``"evidence"``), or ``"none"``.
    criterion: str = "none"
    #: That score of the kept set, and its standard error (NaN where there is none).
    score: float = math.nan
    score_se: float = math.nan


#: A rule: ``RuleInput -> Verdict`` (or the pair ``(keep, omega)``, a verdict without a
#: score).
RuleFn = Callable[[RuleInput], "Verdict | tuple[np.ndarray, float]"]


class Rule(NamedTuple):
    """A registered rule: its function and what it needs from the caller."""

    select: RuleFn
    #: The importance method the rule needs (asking for another is an error); None: any.
    method: str | None = None
    #: What the rule does, for that error: ``rule='evidence' <reason> and needs ...``.
    reason: str = ""
    #: The method used when the caller names none (and ``method`` is None).
    default_method: str = "plugin"
    #: Whether the rule works on the counts (e.g. a subset search), not only on Δ_f: given
    #: an importance, ``select_features`` / ``apply_rule`` then need ``counts=``.
    needs_counts: bool = False


def mean(given: RuleInput) -> Verdict:
    """Algorithm 2, line 7: the paper's automatic ω = mean Δ_f, keep Δ_f ≥ ω."""
    delta = given.delta
    omega = float(delta.mean()) if delta.size else math.nan  # no feature: nothing to keep
    return Verdict(delta >= omega, omega)


def threshold(given: RuleInput) -> Verdict:
    """A given ω (the float rule): keep Δ_f ≥ ω."""
    omega = float(given.rule)
    return Verdict(given.delta >= omega, omega)


def evidence(given: RuleInput) -> Verdict:
    """Keep log BF_f > 0: the evidence favours keeping f (its boundary ω = 0)."""
    return Verdict(given.delta > 0, 0.0)


def bayes_criterion(counts: Any) -> str:
    """The score ``rule="bayes"`` searches on: task-level with ≥ 2 tasks, else state-level."""
    sizes = getattr(counts, "sizes", {})
    return "predictive" if sizes.get("task", 0) >= 2 else "evidence"


def bayes(given: RuleInput) -> Verdict:
    r"""Threshold-free: a backward subset search that stops where no removal improves.

    With a ``task`` dim of at least two tasks, the score of a feature set is the task-level
    predictive (:func:`~bayes_featsel.task_predictive`, leave one task out: the
    mean over tasks of the mean log probability, under the other tasks' posterior-mean
    prior, that an action drawn from it is optimal).  States of one task share a layout and
    are not independent draws, so this is the measure that counts for a new task.  Without
    one (or with a single task) it is the state-level Dirichlet–multinomial evidence, each
    move's log Bayes factor within the current set (α⁰ per fine cell, K_f·α⁰ per coarse;
    BDeu-consistent).  The search starts from every feature and removes, at each step, the
    feature whose removal raises the score most, until none does; features that matter only
    jointly (XOR-like) stay together, which a forward search from nothing cannot see.  Its
    path is :func:`~bayes_featsel.search_features` with the same score.  Defaults:
    α⁰ = 0.5 per cell (``prior=``).  ω is 0, the boundary of a log Bayes factor or of a
    score gain.  The verdict's score is the search's score at its stop (the mean predictive
    of the kept set and its standard error; or the log evidence relative to the full set).
    """
    criterion = bayes_criterion(given.counts)
    path = search_features(
        given.counts, direction="backward", score=criterion, prior=given.options.get("prior")
    )
    kept = set(path.attrs["selected"])
    features = given.importance["feature"].values.tolist()
    at_stop = path.isel(step=path.attrs["stop"])
    se = float(at_stop["score_se"]) if "score_se" in at_stop else math.nan
    keep = np.array([f in kept for f in features], dtype=bool)
    return Verdict(keep, 0.0, criterion, float(at_stop["score"]), se)


#: Rule name → its record; ``rule=`` offers them in this order, and a float besides.
RULES: dict[str, Rule] = {
    "mean": Rule(mean),
    "evidence": Rule(evidence, method="evidence", reason="keeps log Bayes factors > 0"),
    "bayes": Rule(bayes, default_method="evidence", needs_counts=True),
}

#: The rule of a float ω.
THRESHOLD = Rule(threshold)
