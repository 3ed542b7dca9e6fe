r"""Feature importance Δ_f and feature selection (paper Algorithm 2, and Bayesian rules).

Δ_f = H(A|Φ−f) − H(A|Φ): how much the action set's entropy grows when feature f is
marginalised out.  Three methods:

``"plugin"``
    Eq. 5 as the paper computes it; Δ_f is then the plug-in conditional mutual information
    I(A; F | Φ−f) ≥ 0.
``"posterior"``
    the posterior of Δ_f under one named model, so that every draw of H(A|Φ−f) and H(A|Φ)
    comes from the same draw and Δ_f = I(A; F | Φ−f) ≥ 0 in each.  Model ``"context"``
    (model (b) of DESIGN §3): within each coarse context c of Φ−f, one Dirichlet over its
    K_f·|A| fine (value, action) cells, Dir(n_c·· + α⁰), observed values or not; by
    aggregation the coarse row is Dir(n_c· + K_f·α⁰), the evidence's prior mass, and
    Δ_f = Σ_c (n_c/N) I_c.  Its mean and sd are closed forms (exact; for contexts with more
    than 10⁵ counts the variance is Hutter & Zaffalon's second-order expansion), tested
    against an independent Monte Carlo of the model; the draws come from the same model.
    Each feature has its own coarse partition, so the Δ_f of two features are not one joint
    draw.  Model ``"joint"``: p(φ, a) ~ Dir(n + α⁰) over every cell, the coarse table the
    sum of the same draw (sd from draws).  The joint model puts α⁰ on every cell: on a sparse
    table (the paper's φ4 has 4.7 M cells) its K_Φ·|A|·α⁰ pseudo-counts swamp the data and
    Δ_f tends to the prior's own value; give it a small ``prior`` (e.g. 1e-3) there.  Its
    draws cost O(cells) each.

    A posterior of Δ_f ≥ 0 is an uncertainty band, not a test: where data are thin its mean
    is mostly the prior's (it grows with K_f), so select with the evidence, the task-level
    predictive or a search on them.  (An earlier version drew the coarse table independently
    of the fine one; that difference is not a posterior of Δ_f, its sd was ≈ 4.8× too wide
    for irrelevant features and its sign came from the prior, and it is gone.)
``"evidence"``
    the natural-log Bayes factor of the fine contexts Dir(α⁰·1) against the coarse contexts
    Dir(K_f·α⁰·1) (BDeu-consistent); log BF_f > 0 favours keeping f.

Each method is one function of the reduced counts in the registry
:data:`bayes_featsel._importance.METHODS` (keyed by ``(method, model)``), which
:func:`feature_importance` dispatches to; each selection rule is one function in
:data:`bayes_featsel._rules.RULES`, which :func:`apply_rule` (behind
:func:`select_features` and :func:`select_from_importance`) dispatches to, and which also
returns the threshold ω it used.  A new method or rule is one function and one line there.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from numbers import Real
from typing import Any, NamedTuple

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice, check_real
from bayes_featsel._importance import METHODS, Tables
from bayes_featsel._rules import RULES, THRESHOLD, Rule, RuleInput
from bayes_featsel._shared import (
    MODELS,
    check_base,
    check_draws,
    coarse_tables,
    prepare,
    prior_attr,
    refuse_sparse_joint,
    resolve_prior,
    units,
)

__all__ = [
    "Selection",
    "apply_rule",
    "feature_importance",
    "resolve_rule",
    "select_features",
    "select_from_importance",
    "to_inference_data",
]


def _method_names() -> tuple[str, ...]:
    """The importance methods, in the order of their registry (read at each call)."""
    return tuple(dict.fromkeys(name for name, _ in METHODS))


#: The importance methods, in the order of their registry
#: (:data:`bayes_featsel._importance.METHODS`).
IMPORTANCE_METHODS = _method_names()


def feature_importance(
    counts: xr.DataArray,
    *,
    method: str = "plugin",
    model: str = "context",
    prior: Any = None,
    draws: int = 0,
    hdi_prob: float = 0.94,
    seed: int | np.random.Generator | None = None,
    base: float = 2,
) -> xr.Dataset:
    r"""Leave-one-out importance Δ_f of every feature (Algorithm 2, lines 1–6).

    Parameters
    ----------
    counts : xr.DataArray
        Count tensor α, dims ``(*features, "action")`` (a ``task`` dim is summed out).
    method : {"plugin", "posterior", "evidence"}
        See the module docstring.
    model : {"context", "joint"}
        Posterior model for ``method="posterior"``.
    prior : float or array_like, optional
        Hyperprior α⁰, a scalar per cell or pseudo-counts over ``action``: none for the
        plug-in (passing one would have no effect and is a ``ValueError``), 0.5 per cell by
        default otherwise; it must be > 0 for the evidence.  A θ table, a count tensor or a
        fitted prior is a ``TypeError``.
    draws : int, default 0
        Posterior draws of every Δ_f (``method="posterior"`` only).
    hdi_prob : float, default 0.94
        Probability of the highest-density interval (arviz 0.23's default).
    seed : int or np.random.Generator, optional
        Randomness for the draws.
    base : float, default 2
        Logarithm base of the entropies (the evidence is always in nats).

    Returns
    -------
    xr.Dataset
        Dim ``feature`` (one entry per feature dim, in order) and variables

        - ``delta``: Δ_f (plug-in value, posterior mean, or log BF for ``"evidence"``);
        - ``delta_sd``: posterior sd (closed form for model ``"context"``, from the draws for
          the joint model; absent where neither is available);
        - ``delta_hdi`` (``feature``, ``hdi``) and ``delta_draws`` (``chain``, ``draw``,
          ``feature``), when ``draws > 0``.  Under model ``"context"`` each feature's draws
          come from its own partition of the counts: compare two features by their own
          posteriors, not draw by draw.

        attrs: ``H_full`` (H(A|Φ) of the full set: the plug-in value, the posterior mean
        under the model, or the fine log evidence for ``"evidence"``; for model
        ``"context"`` it is the per-context posterior mean of :func:`posterior_entropy`,
        θ_i ~ Dir(n_i + α⁰) weighted by n_i/N, and not a quantity of model (b), which has
        no single fine table, so Δ_f is not H(A|Φ−f) minus it), ``method``, ``model``,
        ``prior``, ``units``.
    """
    check_choice(method, "method", _method_names())
    check_choice(model, "model", MODELS)
    entry = METHODS.get((method, model))
    if entry is None:
        models = [m for name, m in METHODS if name == method]
        if models == ["context"]:
            raise ValueError(
                f"model: method={method!r} has no posterior model; use model='context'"
            )
        raise ValueError(f"model: method={method!r} has models {models}, not {model!r}")
    n_draws = check_draws(draws)
    if n_draws and entry.draws is None:
        with_draws = " or ".join(
            repr(m) for m in dict.fromkeys(n for (n, _), e in METHODS.items() if e.draws)
        )
        raise ValueError(f"draws: only method={with_draws} has posterior draws, not {method!r}")
    hdi_prob = check_real(hdi_prob, "hdi_prob", 0.0, 1.0, closed="neither")
    ln_base = 1.0 if entry.units else check_base(base)
    counts, fdims, table = prepare(counts)
    refuse_sparse_joint(counts, model)
    a0 = resolve_prior(prior, counts, method, table)
    shape = counts.shape[:-1]
    reduced = Tables(counts, fdims, table, coarse_tables(counts, table, fdims), a0, shape)
    est = entry.estimate(reduced)

    data: dict[str, Any] = {"delta": ("feature", est.delta / ln_base)}
    if est.sd is not None:
        data["delta_sd"] = ("feature", est.sd / ln_base)
    if n_draws:
        draws_delta = entry.draws(reduced, n_draws, seed) / ln_base
        if est.sd is None:  # no closed form: the sd of the draws
            data["delta_sd"] = ("feature", draws_delta.std(axis=0, ddof=1))
        data["delta_draws"] = (("chain", "draw", "feature"), draws_delta[None])
    out = xr.Dataset(data, coords={"feature": list(fdims)})
    if n_draws:
        out = out.assign_coords(chain=[0], draw=np.arange(n_draws))
        out["delta_hdi"] = _hdi(out["delta_draws"], hdi_prob)
    out.attrs = {
        "H_full": float(est.full / ln_base),
        "method": method,
        "model": model,
        "prior": prior_attr(a0),
        "units": entry.units or units(base),
    }
    return out


def _hdi(draws: xr.DataArray, hdi_prob: float) -> xr.DataArray:
    """``arviz.hdi`` over (chain, draw): dims (feature, hdi), ``hdi_prob`` in attrs.

    arviz is imported here, on the first call with draws (a few seconds once); its
    computation is as fast as a copy of its algorithm (measured: 1000 draws × 26 features,
    about 1 ms either way; 10⁵ × 10, 12 ms against 24 ms for the copy).
    """
    import warnings

    with warnings.catch_warnings():  # arviz 0.23 announces its 1.0 refactor on import
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az

    interval = az.hdi(xr.Dataset({"delta": draws}), hdi_prob=hdi_prob)["delta"]
    interval = interval.transpose("feature", "hdi").drop_attrs()
    interval.attrs["hdi_prob"] = float(hdi_prob)
    return interval


class Selection(NamedTuple):
    """The outcome of a selection rule (:func:`apply_rule`)."""

    #: The kept features φ̃*, in the order of ``importance.feature``.
    features: list[Hashable]
    #: bool mask of the kept features over ``importance.feature``.
    support: np.ndarray
    #: The threshold ω the rule used: mean Δ_f for ``"mean"``, the float itself, 0 for
    #: ``"evidence"`` (the boundary log BF_f = 0); NaN for ``"mean"`` without features.
    omega: float


def select_features(
    counts: xr.DataArray,
    *,
    rule: str | float = "mean",
    method: str | None = None,
    **kwargs: Any,
) -> list[Hashable]:
    r"""Select features by their importance Δ_f (Algorithm 2, line 7).

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Count tensor α (``rule="bayes"`` uses a ``task`` dim when it has one).
    rule : {"mean", "evidence", "bayes"} or float
        ``"mean"``: the paper's automatic threshold ω = mean Δ_f, keep Δ_f ≥ ω;
        a float: that ω; ``"evidence"``: keep log BF_f > 0 (forces ``method="evidence"``),
        judging each feature alone; ``"bayes"``: threshold-free, a backward subset search
        that stops where no removal improves the score — the task-level predictive
        (:func:`~bayes_featsel.predictive.task_predictive`, leave one task out) when the
        counts have a ``task`` dim of ≥ 2 tasks, else the state-level evidence; its path is
        :func:`~bayes_featsel.search.search_features` with that score (see
        :func:`bayes_featsel._rules.bayes`).
    method : str, optional
        Importance method (default ``"plugin"``, or ``"evidence"`` for the evidence and
        bayes rules).
    **kwargs
        Passed to :func:`feature_importance` (``prior``, ``model``, ...); ``prior`` also to
        the search of ``rule="bayes"``.  A prior with the plug-in method (the default of
        ``"mean"`` and a float rule) is a ``ValueError``, a θ table a ``TypeError``.

    Returns
    -------
    list
        The kept features φ̃*, in the order of the counts' dims.
    """
    rule, method = resolve_rule(rule, method)
    importance = feature_importance(counts, method=method, **kwargs)
    return apply_rule(importance, rule, counts=counts, options=kwargs).features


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
    it (the rules are the functions of :data:`bayes_featsel._rules.RULES`).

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
    keep, omega = entry.select(RuleInput(importance, rule, counts, dict(options or {})))
    keep = np.asarray(keep, dtype=bool)
    features = importance["feature"].values.tolist()
    kept = [f for f, k in zip(features, keep, strict=True) if k]
    return Selection(kept, keep, float(omega))


def select_from_importance(importance: xr.Dataset, rule: str | float = "mean") -> list[Hashable]:
    """Apply a selection rule to Δ_f already computed by :func:`feature_importance`.

    Parameters
    ----------
    importance : xr.Dataset
        A result of :func:`feature_importance`.
    rule : {"mean", "evidence", "bayes"} or float
        As in :func:`select_features`; ``"evidence"`` needs an evidence result.

    Returns
    -------
    list
        The kept features, in the order of ``importance.feature``.
    """
    return apply_rule(importance, rule).features


def to_inference_data(importance: xr.Dataset):
    """Wrap the posterior draws of Δ_f as ``arviz.InferenceData``.

    The posterior group holds ``delta`` with dims (``chain``, ``draw``, ``feature``), so
    ``arviz.summary`` and ``arviz.plot_forest`` work unchanged.  The draws are independent
    Monte Carlo (one chain): arviz's r_hat is NaN there by nature, and ``arviz.summary``
    logs a warning about the single chain unless called with ``kind="stats"``.

    Under model ``"context"`` (model (b)) each feature's draws come from its own partition
    of the counts into coarse contexts, so the draws of two features are not one joint draw:
    per-feature summaries (mean, sd, HDI, forest plots) are right, but a difference of two
    features' draws, or their correlation, is not a posterior quantity.  The attrs say so
    (``joint_across_features``).

    Parameters
    ----------
    importance : xr.Dataset
        A result of :func:`feature_importance` with ``draws > 0``.

    Returns
    -------
    arviz.InferenceData
    """
    if not isinstance(importance, xr.Dataset):
        raise TypeError(
            "importance must be the Dataset of feature_importance, "
            f"got {type(importance).__name__}"
        )
    if "delta_draws" not in importance:
        raise ValueError(
            "importance has no 'delta_draws'; call feature_importance(..., method='posterior', "
            "draws=N) with N > 0"
        )
    import arviz as az

    posterior = xr.Dataset({"delta": importance["delta_draws"]})
    posterior.attrs = dict(importance.attrs)
    # the joint model draws every Δ_f from one draw of θ; model (b) does not
    posterior.attrs["joint_across_features"] = int(importance.attrs.get("model") == "joint")
    return az.InferenceData(posterior=posterior)
