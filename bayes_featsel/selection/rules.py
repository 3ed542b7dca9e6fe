r"""The selection rules of :func:`~bayes_featsel.select_features`, one function each.

A rule takes a :class:`RuleInput` (the importance Dataset of
:func:`~bayes_featsel.feature_importance`, the rule as given, and the counts and
importance options when the caller has them) and returns the bool mask of the kept
features over ``importance.feature`` and the threshold ω it used (Algorithm 2, line 7).  A
:class:`Rule` record says which importance method the rule needs; :data:`RULES` names them,
and a float rule is :data:`THRESHOLD` with that ω.

Adding a rule is one function here and one line in :data:`RULES`: the name then becomes a
choice of ``rule=`` in ``select_features``, ``select_from_importance``,
:func:`~bayes_featsel.selection.select.apply_rule` and ``OnlineFeatureSelector``, and the
selector's history records the ω it returns.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from bayes_featsel.selection.search import search_features

__all__ = ["RULES", "THRESHOLD", "Rule", "RuleInput"]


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


#: A rule: ``RuleInput -> (keep, omega)``, ``keep`` a bool mask over ``importance.feature``
#: and ``omega`` the threshold ω used, a finite float the selector's history records (a
#: threshold-free rule returns the boundary its criterion has, as the evidence's 0).
RuleFn = Callable[[RuleInput], tuple[np.ndarray, float]]


class Rule(NamedTuple):
    """A registered rule: its function and what it needs from the caller."""

    select: RuleFn
    #: The importance method the rule needs (asking for another is an error); None: any.
    method: str | None = None
    #: What the rule does, for that error: ``rule='evidence' <reason> and needs ...``.
    reason: str = ""
    #: The method used when the caller names none (and ``method`` is None).
    default_method: str = "plugin"
    #: Whether the rule works on the counts (e.g. a subset search), not only on Δ_f:
    #: ``select_from_importance`` / ``apply_rule`` then need ``counts=``.
    needs_counts: bool = False


def mean(given: RuleInput) -> tuple[np.ndarray, float]:
    """Algorithm 2, line 7: the paper's automatic ω = mean Δ_f, keep Δ_f ≥ ω."""
    delta = given.delta
    omega = float(delta.mean()) if delta.size else math.nan  # no feature: nothing to keep
    return delta >= omega, omega


def threshold(given: RuleInput) -> tuple[np.ndarray, float]:
    """A given ω (the float rule): keep Δ_f ≥ ω."""
    omega = float(given.rule)
    return given.delta >= omega, omega


def evidence(given: RuleInput) -> tuple[np.ndarray, float]:
    """Keep log BF_f > 0: the evidence favours keeping f (its boundary ω = 0)."""
    return given.delta > 0, 0.0


def bayes_criterion(counts: Any) -> str:
    """The score ``rule="bayes"`` searches on: task-level with ≥ 2 tasks, else state-level."""
    sizes = getattr(counts, "sizes", {})
    return "predictive" if sizes.get("task", 0) >= 2 else "evidence"


def bayes(given: RuleInput) -> tuple[np.ndarray, float]:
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
    score gain.
    """
    path = search_features(
        given.counts,
        direction="backward",
        score=bayes_criterion(given.counts),
        prior=given.options.get("prior"),
    )
    kept = set(path.attrs["selected"])
    features = given.importance["feature"].values.tolist()
    return np.array([f in kept for f in features], dtype=bool), 0.0


#: Rule name → its record; ``rule=`` offers them in this order, and a float besides.
RULES: dict[str, Rule] = {
    "mean": Rule(mean),
    "evidence": Rule(evidence, method="evidence", reason="keeps log Bayes factors > 0"),
    "bayes": Rule(bayes, default_method="evidence", needs_counts=True),
}

#: The rule of a float ω.
THRESHOLD = Rule(threshold)
