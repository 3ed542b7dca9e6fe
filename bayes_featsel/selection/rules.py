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

from bayes_featsel.selection.scores import SCORERS
from bayes_featsel.selection.search import search_features, walk

__all__ = ["RULES", "STATE_SCORE", "THRESHOLD", "Rule", "RuleInput", "Verdict"]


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
    #: Posterior inclusion probability of each feature over ``importance.feature``, for a
    #: rule that searches subsets (None for the others).
    inclusion: np.ndarray | None = None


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
    #: Whether the rule scores subsets and so gives inclusion probabilities.
    searches: bool = False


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


#: The state-level score of ``rule="bayes"`` (the best of those measured: :func:`bayes`).
STATE_SCORE = "fnml"


def bayes_criterion(counts: Any) -> str:
    """The score ``rule="bayes"`` searches on: task-level with ≥ 2 tasks, else state-level."""
    sizes = getattr(counts, "sizes", {})
    return "predictive" if sizes.get("task", 0) >= 2 else STATE_SCORE


def bayes(given: RuleInput) -> Verdict:
    r"""Threshold-free: a subset search that stops where no move improves the score.

    With a ``task`` dim of at least two tasks, the score of a feature set is the task-level
    predictive (:func:`~bayes_featsel.task_predictive`, leave one task out: the
    mean over tasks of the mean log probability, under the other tasks' posterior-mean
    prior, that an action drawn from it is optimal).  States of one task share a layout and
    are not independent draws, so this is the measure that counts for a new task.  The search
    is backward (:func:`~bayes_featsel.search_features`, ``direction="backward"``, its path
    up to the stop): it starts from every feature and removes, at each step, the feature
    whose removal raises the score most, until none does; features that matter only
    jointly (XOR-like) stay together, which a forward search from nothing cannot see.
    α⁰ = 0.5 per cell by default (``prior=``).

    Without one (or with a single task) the score is the state-level fNML, the factorized
    normalized maximum likelihood of the actions given the set's contexts
    (:mod:`bayes_featsel.selection.scores`; no equivalent sample size, so ``prior=`` goes
    to the importance only), searched stepwise (``direction="stepwise"``): hill climbs from
    the empty and the full set with additions and removals, the better local optimum
    selected.  A backward search alone is blind when nearly every context of the full set
    holds one state (every removal then changes a regular score by nothing), a forward one
    cannot see XOR; the climbs cover both.  ω is 0, the boundary of a log Bayes factor or
    of a score gain.  The verdict's score is the search's score at its stop (the mean
    predictive of the kept set and its standard error, or the kept set's fNML, nats), and
    its inclusion the features' posterior inclusion probabilities
    (:func:`~bayes_featsel.selection.search.inclusion`).

    Notes
    -----
    The state-level score was chosen by ``python benchmarks/bench_selection.py --scores``
    (shared 2-core machine, 161 s): exact recovery of the relevant set (for the copies, of a
    minimal set; ``b``: seeds that kept both sensors) over 20 seeds (0–19; held-out
    generators 100–119) at each case's size, by each score and search.  BDeu is the
    ``"evidence"`` of the backward search this rule used before; BDs at its default
    equivalent sample size Σα⁰ = 0.5·|A|.  The last row is each search's time over one
    evidence leave-one-out pass (``feature_importance(counts, method="evidence")``) of the
    same counts, the median over every case and seed.

    =====================  ========  =====  =====  =====  =====  =====  =====
    case                   BDeu      BDs           qNML          fNML
    ---------------------  --------  ------------  ------------  ------------
    search                 backward  back   step   back   step   back   step
    =====================  ========  =====  =====  =====  =====  =====  =====
    many_valued 2k         20        20     20     20     20     20     20
    fresh_noise 300×10     20        20     20     20     20     20     20
    xor 2k                 20        20     20     20     20     20     20
    identifying 3k         20        20     20     20     20     20     20
    small_effect 8k        20        20     20     20     20     20     20
    plugin_bias 16k        20        0      20     0      20     0      20
    exact copy 2k          8 (b12)   20     20     20     20     20     20
    exact copy 8k          18 (b2)   20     20     20     20     20     20
    relabelled copy 2k     10 (b10)  20     20     20     20     20     20
    relabelled copy 8k     19 (b1)   20     20     20     20     20     20
    95 % copy 2k           20        20     20     20     20     20     20
    95 % copy 8k           20        20     20     20     20     20     20
    held: mixed K 4k       20        0      0      0      8      19     20
    held: mixed K 8k       20        0      4      2      20     20     20
    held: mixed K 16k      20        0      20     0      20     20     20
    held: XOR, no noise    20        20     20     20     20     20     20
    held: 80 % random 16k  20        0      20     0      0      20     20
    time / one LOO pass    4.3       2.7    1.6    1.9    2.4    1.5    2.2
    =====================  ========  =====  =====  =====  =====  =====  =====

    Every regular score drops an exact or relabelled copy (BDs and fNML score the pair as
    one sensor exactly, qNML charges for the copy's unobserved contexts), and every score
    drops the 95 % copy.  The backward search alone fails wherever the full set's contexts
    are nearly all singletons (``plugin_bias``, 1.15·10⁶ contexts for 16 000 states); BDs
    needs a larger equivalent sample size on mixed cardinalities (4 000 states: 0 of 5
    seeds at 1 and 10, 4 of 5 at 50); qNML keeps distractors when 80 % of the actions are
    random.  fNML searched stepwise recovers every case, and its inclusion probabilities
    are ≥ 0.95 for every relevant feature and ≤ 0.05 for every other in 20 of 20 seeds of
    each of the first six cases.  On 30 features (3 relevant of 2–4 values, 27 distractors
    of 2–6), 16 000 states (``bench_selection.py --wide``) it recovers the relevant set in
    20 of 20 seeds, in 1.9 times one evidence leave-one-out pass (median; 0.67 s), where the
    BDeu backward search recovers 12 of 20 in 25.8 times (9.1 s).
    """
    criterion = bayes_criterion(given.counts)
    if criterion == "predictive":
        # the path to its stop: the steps past it would not change the selection
        scorer = SCORERS[criterion](
            given.counts, prior=given.options.get("prior"), anchor=None, scheme=None,
            states=None, base=2,
        )  # fmt: skip
        path = walk(scorer, "backward", to_stop=True)
    else:
        path = search_features(given.counts, direction="stepwise", score=criterion)
    kept = set(path.attrs["selected"])
    features = given.importance["feature"].values.tolist()
    at_stop = path.isel(step=path.attrs["stop"])
    se = float(at_stop["score_se"]) if "score_se" in at_stop else math.nan
    keep = np.array([f in kept for f in features], dtype=bool)
    inclusion = path["inclusion"].sel(feature=features).values
    return Verdict(keep, 0.0, criterion, float(at_stop["score"]), se, inclusion)


#: Rule name → its record; ``rule=`` offers them in this order, and a float besides.
RULES: dict[str, Rule] = {
    "mean": Rule(mean),
    "evidence": Rule(evidence, method="evidence", reason="keeps log Bayes factors > 0"),
    "bayes": Rule(bayes, default_method="evidence", needs_counts=True, searches=True),
}

#: The rule of a float ω.
THRESHOLD = Rule(threshold)
