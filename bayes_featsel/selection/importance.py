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
    predictive or a search on them.  (Drawing the coarse table independently of the fine
    one would not give a posterior of Δ_f: its sd would be too wide for irrelevant features
    and its sign would come from the prior.)
``"evidence"``
    the natural-log Bayes factor of the fine contexts Dir(α⁰·1) against the coarse contexts
    Dir(K_f·α⁰·1) (BDeu-consistent); log BF_f > 0 favours keeping f.

Each method is one function of the reduced counts in the registry
:data:`bayes_featsel.selection.methods.METHODS` (keyed by ``(method, model)``), which
:func:`feature_importance` dispatches to; each selection rule is one function in
:data:`bayes_featsel.selection.rules.RULES`, which :func:`apply_rule` (behind
:func:`select_features` and :func:`select_from_importance`) dispatches to, and which also
returns the threshold ω it used.  A new method or rule is one function and one line there.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice, check_real
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.counts._table import (
    MODELS,
    ContextTable,
    as_table,
    check_base,
    check_draws,
    coarse_tables,
    prior_attr,
    refuse_sparse_joint,
    resolve_prior,
    units,
)
from bayes_featsel.selection.methods import METHODS, Method, Tables

__all__ = ["IMPORTANCE_METHODS", "feature_importance", "to_inference_data"]


def _method_names() -> tuple[str, ...]:
    """The importance methods, in the order of their registry (read at each call)."""
    return tuple(dict.fromkeys(name for name, _ in METHODS))


#: The importance methods, in the order of their registry
#: (:data:`bayes_featsel.selection.methods.METHODS`).
IMPORTANCE_METHODS = _method_names()


def feature_importance(
    counts: xr.DataArray | SparseCounts | ContextTable,
    *,
    method: str = "plugin",
    model: str = "context",
    prior: Any = None,
    draws: int = 0,
    hdi_prob: float = 0.94,
    seed: int | np.random.Generator | None = None,
    base: float = 2,
    kappa_scale: float | None = None,
    kappa_grid: tuple[float, float, int] | None = None,
    fit: str | None = None,
    given: Any = None,
) -> xr.Dataset:
    r"""Leave-one-out importance Δ_f of every feature (Algorithm 2, lines 1–6).

    Parameters
    ----------
    counts : xr.DataArray, SparseCounts or ContextTable
        Count tensor α, dims ``(*features, "action")`` (a ``task`` dim is summed out),
        dense or sparse.  The context table of validated counts
        (``bayes_featsel.counts._table.ContextTable``, as the online selector keeps it while
        its counts grow) is used as it is, neither validated nor reduced again.
    method : {"plugin", "posterior", "evidence", "hierarchical"}
        See the module docstring.  ``"hierarchical"`` is the recommended ranking with
        uncertainty (model (c), :mod:`bayes_featsel.selection.hierarchical`).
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
    kappa_scale : float, optional
        ``method="hierarchical"`` only: the scale s of the hyperprior κ_f/(κ_f + s) ~
        U(0, 1) (default: the number of actions).
    kappa_grid : (float, float, int), optional
        ``method="hierarchical"`` only: the quadrature grid of log κ_f, as the lowest and
        highest offsets from log s and a number of points (default (−15, 15, 61)).
    fit : {"quadrature", "nuts"}, optional
        ``method="hierarchical"`` only: integrate κ_f by quadrature (default; deterministic)
        or sample model (c) with pymc's NUTS (a cross-check; ``draws`` of them, 1000 if 0).
    given : list or "bayes", optional
        ``method="hierarchical"`` only: condition each Δ_f on these features instead of on
        all the others (a feature in the list on the rest of it): ``"bayes"`` is the set
        that ``select_features(counts, rule="bayes")`` keeps.  With many features and thin
        data every coarse context of all the others holds one fine context, and the
        leave-one-out from the full set has nothing to compare (see the Notes of
        :mod:`bayes_featsel.selection.hierarchical`).

    Returns
    -------
    xr.Dataset
        Dim ``feature`` (one entry per feature dim, in order) and variables

        - ``delta``: Δ_f (plug-in value, posterior mean, or log BF for ``"evidence"``);
        - ``delta_sd``: posterior sd (closed form for model ``"context"``, from the draws for
          the joint model; absent where neither is available);
        - ``delta_hdi`` (``feature``, ``hdi``) and ``delta_draws`` (``chain``, ``draw``,
          ``feature``), when ``draws > 0``;
        - ``log_kappa``, ``log_kappa_sd`` and ``log_kappa_hdi`` (``feature``, ``hdi``), for
          ``method="hierarchical"``: the posterior of each feature's log κ_f (natural log),
          and ``delta_mcse``: the Monte Carlo standard error of ``delta`` (about 5 % of its
          sd; the quadrature in κ_f is deterministic, the moments of I_c given κ_f are
          averages over a fixed-seed Monte Carlo).  Under model ``"context"`` each feature's draws
          come from its own partition of the counts: compare two features by their own
          posteriors, not draw by draw.

        attrs: ``H_full`` (H(A|Φ) of the full set: the plug-in value, the posterior mean
        under the model, or the fine log evidence for ``"evidence"``; for model
        ``"context"`` it is the per-context posterior mean of :func:`posterior_entropy`,
        θ_i ~ Dir(n_i + α⁰) weighted by n_i/N, and not a quantity of model (b), which has
        no single fine table, so Δ_f is not H(A|Φ−f) minus it), ``method``, ``model``,
        ``prior``, ``units``.
    """
    checked = _check_options(method, model, draws, hdi_prob, base)
    if isinstance(given, str) and given == "bayes" and method == "hierarchical":
        from bayes_featsel.selection.select import select_features

        given = select_features(
            counts.counts if isinstance(counts, ContextTable) else counts, rule="bayes"
        )
    given = {"kappa_scale": kappa_scale, "kappa_grid": kappa_grid, "fit": fit, "given": given}
    reduced = counts if isinstance(counts, ContextTable) else as_table(counts)
    options = _method_options(checked[0], method, given, len(reduced.actions))
    options.update(draws=checked[1], hdi_prob=checked[2], seed=seed)
    return _estimate(reduced, method, model, prior, seed, base, *checked, options)


def _method_options(
    entry: Method, method: str, given: dict[str, Any], n_actions: int
) -> dict[str, Any]:
    """The method's own options, checked; an option the method does not take is an error."""
    for name, value in given.items():
        if value is not None and name not in entry.options:
            takers = [n for (n, _), e in METHODS.items() if name in e.options]
            raise ValueError(
                f"{name}: only method={' or '.join(map(repr, takers))} takes it, not "
                f"{method!r} (it would have no effect)"
            )
    if entry.check_options is None:
        return {}
    return entry.check_options({k: given[k] for k in entry.options}, n_actions)


def _check_options(
    method: str, model: str, draws: int, hdi_prob: float, base: float
) -> tuple[Method, int, float, float]:
    """The registry entry of (method, model), the number of draws, hdi_prob and ln(base)."""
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
    return entry, n_draws, hdi_prob, ln_base


def _estimate(
    reduced: ContextTable,
    method: str,
    model: str,
    prior: Any,
    seed: int | np.random.Generator | None,
    base: float,
    entry: Method,
    n_draws: int,
    hdi_prob: float,
    ln_base: float,
    options: dict[str, Any] | None = None,
) -> xr.Dataset:
    """Δ_f of every feature from the table, as :func:`feature_importance` returns it."""
    counts, fdims, table = reduced.counts, reduced.features, reduced.table
    refuse_sparse_joint(counts, model)
    a0 = resolve_prior(
        prior, counts, method, table, default=entry.default_prior, positive=entry.positive_prior
    )
    shape = counts.shape[:-1]
    tabled = Tables(
        counts, fdims, table, coarse_tables(table, fdims), a0, shape, reduced.sparse,
        options=options or {},
    )  # fmt: skip
    est = entry.estimate(tabled)

    data: dict[str, Any] = {"delta": ("feature", est.delta / ln_base)}
    if est.sd is not None:
        data["delta_sd"] = ("feature", est.sd / ln_base)
    for name, (dims, values) in (est.extra or {}).items():
        # a Monte Carlo error is in Δ's units; log κ is not an entropy
        data[name] = (dims, values / ln_base if name == "delta_mcse" else values)
    if n_draws:
        draws_delta = entry.draws(tabled, n_draws, seed) / ln_base
        if est.sd is None:  # no closed form: the sd of the draws
            data["delta_sd"] = ("feature", draws_delta.std(axis=0, ddof=1))
        data["delta_draws"] = (("chain", "draw", "feature"), draws_delta[None])
    coords: dict[str, Any] = {"feature": list(fdims)}
    if any("hdi" in np.atleast_1d(dims) for dims, _ in data.values()):
        coords["hdi"] = ["lower", "higher"]
    out = xr.Dataset(data, coords=coords)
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
    for name in entry.options:  # the method's own options, as used
        value = (options or {})[name]
        if name == "given":  # netCDF attrs hold no None
            value = "all others" if value is None else [str(f) for f in value]
        out.attrs[name] = list(value) if isinstance(value, tuple) else value
    return out


def _hdi(draws: xr.DataArray, hdi_prob: float) -> xr.DataArray:
    """``arviz.hdi`` over (chain, draw): dims (feature, hdi), ``hdi_prob`` in attrs.

    arviz is imported here, on the first call with draws (its import takes a few seconds,
    once).
    """
    import warnings

    with warnings.catch_warnings():  # arviz 0.23 announces its 1.0 refactor on import
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az

    interval = az.hdi(xr.Dataset({"delta": draws}), hdi_prob=hdi_prob)["delta"]
    interval = interval.transpose("feature", "hdi").drop_attrs()
    interval.attrs["hdi_prob"] = float(hdi_prob)
    return interval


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
