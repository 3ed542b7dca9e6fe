"""Feature selection (paper Algorithm 2, line 7): apply a rule to the importance Δ_f."""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping
from numbers import Real
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_alpha0_kind, check_choice, refuse_unused
from bayes_featsel.counts import SparseCounts
from bayes_featsel.selection.importance import _method_names, feature_importance
from bayes_featsel.selection.rules import (
    RULES,
    THRESHOLD,
    Rule,
    RuleInput,
    Verdict,
    bayes_criterion,
)


class Selection(NamedTuple):
    """The outcome of a selection rule (:func:`apply_rule`)."""

    #: The kept features φ̃*, in the order of ``importance.feature``.
    features: list[Hashable]
    #: bool mask of the kept features over ``importance.feature``.
    support: np.ndarray
    #: The threshold ω the rule used: mean Δ_f for ``"mean"``, the float itself, 0 for
    #: ``"evidence"`` (the boundary log BF_f = 0); NaN for ``"mean"`` without features.
    omega: float
    #: The score the rule selected by (``"predictive"`` or ``"evidence"`` for ``"bayes"``),
    #: or ``"none"`` for a rule on Δ_f alone.
    criterion: str = "none"
    #: That score of the kept set and its standard error (NaN where there is none).
    score: float = math.nan
    score_se: float = math.nan
    #: Posterior inclusion probability of each feature over ``importance.feature``, for a
    #: rule that searches subsets (``"bayes"``); None for the others.
    inclusion: np.ndarray | None = None
    #: Every feature of ``importance.feature`` (the order of ``support`` and ``inclusion``).
    feature_names: tuple[Hashable, ...] = ()


def select_features(
    counts: xr.DataArray | SparseCounts | xr.Dataset,
    /,
    *,
    rule: str | float = "mean",
    method: str | None = None,
    return_inclusion: bool = False,
    **kwargs: Any,
) -> list[Hashable] | tuple[list[Hashable], xr.DataArray]:
    r"""Select features by their importance Δ_f (Algorithm 2, line 7).

    Every rule works from the counts or from an importance already computed: pass the
    Dataset of :func:`feature_importance` as ``counts`` and the rule is applied to it (a
    rule that works on the counts, ``"bayes"``, then needs them as ``counts=``).

    Parameters
    ----------
    counts : xr.DataArray, SparseCounts or xr.Dataset
        Count tensor α (``rule="bayes"`` uses a ``task`` dim when it has one), or the result
        of :func:`feature_importance` (positional: ``counts=`` then names the counts the
        importance came from).
    rule : {"mean", "evidence", "bayes"} or float
        ``"mean"``: the paper's automatic threshold ω = mean Δ_f, keep Δ_f ≥ ω;
        a float: that ω; ``"evidence"``: keep log BF_f > 0 (forces ``method="evidence"``),
        judging each feature alone; ``"bayes"``: threshold-free, a subset search that stops
        where no move improves the score — backward on the task-level predictive
        (:func:`~bayes_featsel.task_predictive`, leave one task out) when the counts have a
        ``task`` dim of ≥ 2 tasks, else stepwise on the state-level fNML; its path is
        :func:`~bayes_featsel.search_features` with that score (see
        :func:`bayes_featsel.selection.rules.bayes`).
    method : str, optional
        Importance method (default ``"plugin"``, or ``"evidence"`` for the evidence and
        bayes rules).  Given an importance, it must be the importance's method or None.
    return_inclusion : bool, default False
        Also return each feature's posterior inclusion probability, from the subsets the
        rule's search scored (``rule="bayes"`` only: the other rules score no subsets, and
        asking them is a ``ValueError``).
    **kwargs
        Passed to :func:`feature_importance` (``prior``, ``model``, ...); ``prior`` also to
        the task-level search of ``rule="bayes"`` (the state-level fNML takes none).  A
        prior with the plug-in method (the default of ``"mean"`` and a float rule) is a
        ``ValueError``, a θ table a ``TypeError``.  Given
        an importance: ``counts=`` (the counts it came from) and ``prior`` (for the search
        of ``"bayes"``) only.

    Returns
    -------
    list, or (list, xr.DataArray)
        The kept features φ̃*, in the order of the counts' dims; with ``return_inclusion``
        also their inclusion probabilities, a DataArray over ``feature`` (every feature).

    Raises
    ------
    ValueError
        For an unknown rule or method, a rule that needs another method, ``return_inclusion``
        with a rule that searches no subsets, and what the importance or the search refuses.
    TypeError
        For a rule of the wrong kind, or options an importance given as ``counts`` cannot
        use.
    """
    if not isinstance(return_inclusion, bool | np.bool_):
        raise TypeError(f"return_inclusion must be True or False, got {return_inclusion!r}")
    if isinstance(counts, xr.Dataset):
        given = counts
        if return_inclusion:
            _check_searches(resolve_rule(rule, given.attrs.get("method"))[0])
        selection = _from_importance(given, rule, method, kwargs)
    else:
        rule, method = resolve_rule(rule, method)
        if return_inclusion:
            _check_searches(rule)
        importance = feature_importance(counts, method=method, **kwargs)
        selection = apply_rule(importance, rule, counts=counts, options=kwargs)
    if not return_inclusion:
        return selection.features
    return selection.features, inclusion_of(selection)


def _check_searches(rule: str | float) -> None:
    if not _rule_entry(rule).searches:
        searching = [name for name, entry in RULES.items() if entry.searches]
        raise ValueError(
            f"return_inclusion: rule={rule!r} judges each feature alone and scores no "
            f"subsets, so it has no inclusion probabilities; use rule={searching[0]!r}"
        )


def inclusion_of(selection: Selection) -> xr.DataArray:
    """The inclusion probabilities of a searching rule's selection, over ``feature``."""
    return xr.DataArray(
        np.asarray(selection.inclusion, dtype=np.float64),
        dims=["feature"],
        coords={"feature": list(selection.feature_names)},
        name="inclusion",
        attrs={
            "description": "posterior inclusion probability: the weight, over Occam's window "
            "of the feature sets the search scored, of those that contain the feature",
            "criterion": selection.criterion,
        },
    )


def _from_importance(
    importance: xr.Dataset, rule: Any, method: Any, options: dict[str, Any]
) -> Selection:
    """``select_features`` given an importance: check the options, apply the rule."""
    unknown = sorted(set(options) - {"counts", "prior"})
    if unknown:
        raise TypeError(
            f"select_features got an importance, which is computed already: {unknown} would "
            "have no effect (only counts= and prior= go to a rule that works on the counts)"
        )
    given = importance.attrs.get("method")
    if method is not None and method != given:
        raise ValueError(
            f"method={method!r}, but the importance was computed with method={given!r}"
        )
    counts = options.pop("counts", None)
    resolved, _ = resolve_rule(rule, given)
    if not _rule_entry(resolved).needs_counts:
        why = f"rule={resolved!r} works on Δ_f alone"
        refuse_unused(counts, "counts", why, "pass the importance only")
        refuse_unused(options.get("prior"), "prior", why, "its prior is in the importance")
    elif resolved == "bayes" and counts is not None and bayes_criterion(counts) != "predictive":
        check_alpha0_kind(options.get("prior"), "prior")  # a θ table: the kind's TypeError
        refuse_unused(
            options.get("prior"), "prior",
            f"rule='bayes' searches these counts (no task dim of 2 or more tasks) by "
            f"score={bayes_criterion(counts)!r}, which has no equivalent sample size",
            "pass prior=None (the importance's prior is in the importance)",
        )  # fmt: skip
    return apply_rule(importance, rule, counts=counts, options=options)


def _rule_entry(rule: str | float) -> Rule:
    return RULES[rule] if isinstance(rule, str) else THRESHOLD


def resolve_rule(rule: Any, method: Any = None) -> tuple[str | float, str]:
    """Check a selection rule and the importance method it goes with.

    Parameters
    ----------
    rule : {"mean", "evidence", "bayes"} or float
        See :func:`select_features`.
    method : str, optional
        Importance method; None picks the rule's default: ``"plugin"``, or ``"evidence"``
        for that rule.

    Returns
    -------
    (rule, method)
        ``rule`` as given (a float ω as float) and the resolved method.
    """
    if isinstance(rule, bool) or not isinstance(rule, str | Real):
        names = ", ".join(repr(name) for name in RULES)
        raise TypeError(f"rule must be {names} or a float ω, got {rule!r}")
    if isinstance(rule, str):
        check_choice(rule, "rule", tuple(RULES))
    elif not np.isfinite(rule):
        raise ValueError(f"rule: the threshold ω must be finite, got {rule}")
    else:
        rule = float(rule)
    if method is not None:
        check_choice(method, "method", _method_names())
    entry = _rule_entry(rule)
    if entry.method is not None:
        if method not in (None, entry.method):
            raise ValueError(
                f"rule={rule!r} {entry.reason} and needs method={entry.method!r}, "
                f"not method={method!r}"
            )
        return rule, entry.method
    return rule, entry.default_method if method is None else method


def apply_rule(
    importance: xr.Dataset,
    rule: str | float = "mean",
    *,
    counts: Any = None,
    options: Mapping[str, Any] | None = None,
) -> Selection:
    """Apply a selection rule to Δ_f: the kept features, their mask and the threshold ω.

    The one place where a rule is applied: :func:`select_features`,
    :func:`select_from_importance`, the online selector's history and the experiments call
    it (the rules are the functions of :data:`bayes_featsel.selection.rules.RULES`).

    Parameters
    ----------
    importance : xr.Dataset
        A result of :func:`feature_importance`.
    rule : {"mean", "evidence", "bayes"} or float
        As in :func:`select_features`; ``"evidence"`` needs an evidence result.
    counts : xr.DataArray or SparseCounts, optional
        The counts the importance came from, as the caller holds them (a ``task`` dim
        kept); needed by rules that work on the counts, not only on Δ_f.
    options : Mapping, optional
        The options the importance was computed with (``prior``, ``model``, ...), for such
        rules.

    Returns
    -------
    Selection
        ``features`` (in the order of ``importance.feature``), ``support`` (bool mask over
        ``importance.feature``) and ``omega``.
    """
    if not isinstance(importance, xr.Dataset) or "delta" not in importance:
        raise TypeError("importance must be the Dataset of feature_importance")
    rule, _ = resolve_rule(rule, importance.attrs.get("method"))
    entry = _rule_entry(rule)
    if entry.needs_counts and counts is None:
        raise ValueError(
            f"rule={rule!r} works on the counts, not only on Δ_f: pass counts= (the counts "
            "the importance came from)"
        )
    verdict = Verdict(*entry.select(RuleInput(importance, rule, counts, dict(options or {}))))
    keep = np.asarray(verdict.keep, dtype=bool)
    features = importance["feature"].values.tolist()
    kept = [f for f, k in zip(features, keep, strict=True) if k]
    inclusion = None if verdict.inclusion is None else np.asarray(verdict.inclusion, float)
    return Selection(
        kept,
        keep,
        float(verdict.omega),
        verdict.criterion,
        float(verdict.score),
        float(verdict.score_se),
        inclusion,
        tuple(features),
    )


def select_from_importance(
    importance: xr.Dataset, rule: str | float = "mean", **kwargs: Any
) -> list[Hashable]:
    """Apply a selection rule to Δ_f already computed: ``select_features(importance, ...)``.

    Parameters
    ----------
    importance : xr.Dataset
        A result of :func:`feature_importance`.
    rule : {"mean", "evidence", "bayes"} or float
        As in :func:`select_features`; ``"evidence"`` needs an evidence result, ``"bayes"``
        the counts (``counts=``).
    **kwargs
        ``counts=`` and ``prior=``, as in :func:`select_features`.

    Returns
    -------
    list
        The kept features, in the order of ``importance.feature``.
    """
    return _from_importance(importance, rule, None, dict(kwargs)).features
