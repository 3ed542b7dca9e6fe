r"""A hierarchical (pooled) action prior: rich feature sets without the sparsity penalty.

The paper's action prior θ_φ (Eq. 1–2) is one Dirichlet per context of φ, so a rich φ (its
φ4 has 4⁹·3 contexts) sees too few samples per context and loses to a coarser one (Fig. 2).
Here a thin context borrows strength from the coarser context it belongs to.

**The model.**  A chain of nested feature sets, coarse to fine, ``[L_0 = [], L_1, ...,
L_K]`` (``L_{ℓ−1} ⊂ L_ℓ``).  A context c of level ℓ is a value of the features L_ℓ, and its
parent p(c) is c projected onto L_{ℓ−1}; the root (level 0, no features) has the domain-wide
m.  Then

.. math::

    θ_c \sim \mathrm{Dir}(κ_1 m) \;\; (c \in L_1), \qquad
    θ_c \sim \mathrm{Dir}(κ_ℓ\, θ_{p(c)}) \;\; (c \in L_ℓ,\ ℓ ≥ 2), \qquad
    n_c \mid θ_c \sim \mathrm{Mult}(N_c, θ_c),

with n_c the counts of optimal actions in c (Eq. 2) and N_c = Σ_a n_ca.  The posterior mean of
a context is

.. math::

    \bar θ_c = \frac{n_c + κ_ℓ\, \bar θ_{p(c)}}{N_c + κ_ℓ},

so a context never seen gets its parent's θ, and one seen often keeps its own counts.

**How it is fitted (level by level, empirical-Bayes parents).**  Only the finest level can be
integrated analytically given its parent, so the levels are fitted coarse to fine:

1. Level 1: κ_1 and m maximise the Dirichlet–multinomial marginal
   Σ_c ln p(n_c | κ_1 m) of the level-1 contexts' counts (θ integrated out; with a chain
   ``[[], F]`` this is the whole model and the fit is exact empirical Bayes).
2. Level ℓ ≥ 2: each parent is fixed at its posterior mean, and κ_ℓ maximises
   Σ_c ln p(n_c | κ_ℓ q_c) with q_c the parent's mean *without the context's own counts*,
   q_c = (n_{p(c)} − n_c + κ_{ℓ−1} θ̄_{p(p(c))}) / (N_{p(c)} − N_c + κ_{ℓ−1}) (a parent that
   already holds its child's counts would pull κ_ℓ up, all the more where a parent has one
   child).

The coarser θ are thus not sampled (they are few and well determined: each parent pools
many children); what is uncertain, and what the fits differ in, is κ.

**The fits** (``fit=``):

- ``"empirical_bayes"``: the maxima above (scipy: L-BFGS-B in log β = log κ_1 m with the
  exact gradient, then a grid and Brent's method in log κ_ℓ, each β_a and κ_ℓ in
  :data:`~bayes_featsel.pooled.fits.KAPPA_BOUNDS`).  Observed contexts only, one pass each:
  seconds on 10⁵ contexts.  The default without a ``task`` dim of ≥ 2 tasks.
- ``"predictive"``: κ maximises the leave-one-task-out predictive score (counts with a
  ``task`` dim, ≥ 2 tasks): for each task, θ from the other tasks' counts with these κ, and
  the mean over the task's counted (state, action) pairs of ln θ(a), as
  :func:`bayes_featsel.task_predictive` scores from counts (L-BFGS-B in log κ with the exact
  gradient, each κ_ℓ in :data:`~bayes_featsel.pooled.fits.PREDICTIVE_BOUNDS`).  States of one
  task share a layout and tied actions each add +1, so the state-level marginal likelihood
  is overconfident about κ in the way it keeps every feature; a new task is what the prior is
  for.  m is the root's posterior mean under Dir(1, …, 1).  The default with such a dim.
- ``"nuts"`` and ``"advi"``: pymc, with the Dirichlet–multinomial likelihood of each level
  (θ integrated out, parents as in 2.), priors m ~ Dir(1, …, 1) and ln κ_ℓ ~ Logistic(0, 1)
  (κ_ℓ/(1 + κ_ℓ) uniform: the prior weight a context of one count gives its parent).  θ̄ is
  averaged over the draws of κ.  At most :data:`~bayes_featsel.pooled.pymc_fits.MAX_CONTEXTS`
  observed contexts; the result carries ``.idata``.

**κ at an edge.**  A κ_ℓ within a factor 10 of an end of the range its scipy fit searches
is at that range's edge, where the score is flat and the maximum may lie beyond it.  At the
upper edge (κ_ℓ ≫ every N_c) the level's contexts equal their parent's θ̄: the level adds
nothing.  At the lower edge (κ_ℓ ≪ N_c) its observed contexts keep their own counts.
:func:`pooled_prior` warns about both (the lower edge under empirical Bayes only) and, for
the chain it chooses itself, drops the levels at the upper edge.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import SeedLike, check_choice, check_int, check_seed
from bayes_featsel._validate import check_observations
from bayes_featsel.counts._encode import observation_positions
from bayes_featsel.counts._sparse import SparseCounts, as_sparse
from bayes_featsel.pooled.fits import (
    KappaEdgeWarning,
    chain_means,
    empirical_bayes,
    kappa_edges,
    predictive_fit,
    warn_edges,
)
from bayes_featsel.selection._hierarchy import Hierarchy, check_chain
from bayes_featsel.selection.rules import bayes_criterion
from bayes_featsel.selection.search import search_features

__all__ = ["FITS", "KappaEdgeWarning", "PooledPrior", "pooled_prior"]

#: The fits of :func:`pooled_prior`.
FITS: tuple[str, ...] = ("empirical_bayes", "predictive", "nuts", "advi")


class PooledPrior:
    r"""A fitted pooled action prior θ̄ over a chain of nested feature sets.

    Built by :func:`pooled_prior` (or :meth:`load`); see :mod:`bayes_featsel.pooled.model` for the
    model.  Anything with a ``table(observations)`` method is accepted as a prior by
    :func:`bayes_featsel.prior_table` and :func:`bayes_featsel.task_predictive`.

    Attributes
    ----------
    chain : list of list
        The levels' features, root (``[]``) first, coarse to fine.
    kappa : xr.DataArray
        κ_ℓ of each non-root level (dim ``level``, 1 … K; coord ``features``: the level's
        features joined by ``,``); the posterior mean for the pymc fits.
    m : xr.DataArray
        The root θ (dim ``action``).
    fit : str
        How κ was fitted (one of :data:`FITS`).
    idata : arviz.InferenceData or None
        The posterior draws of the pymc fits (None otherwise, and after :meth:`load`).
    attrs : dict
        Provenance: the fit's score (``loglik`` or ``predictive``, nats) and sizes;
        ``chain_rule`` (how the chain was chosen), and for the default chain ``selected``
        (the search's set) and ``dropped`` (the levels left out); ``edges`` (each level's
        κ at the ``"upper"`` or ``"lower"`` edge of its range, or None; the scipy fits).
    """

    def __init__(
        self,
        chain: list[list[Hashable]],
        counts: list[SparseCounts],
        theta: list[np.ndarray],
        kappa: np.ndarray,
        m: np.ndarray,
        fit: str,
        *,
        idata: Any = None,
        attrs: Mapping[str, Any] | None = None,
    ):
        self.chain = [list(level) for level in chain]
        self._counts = list(counts)
        self._theta = [
            c.with_rows(np.asarray(t, np.float64)) for c, t in zip(counts, theta, strict=True)
        ]
        actions = counts[0].coords["action"] if counts else []
        self.kappa = xr.DataArray(
            np.asarray(kappa, dtype=np.float64),
            dims="level",
            coords={
                "level": np.arange(1, len(self.chain)),
                "features": ("level", [",".join(map(str, lv)) for lv in self.chain[1:]]),
            },
            name="kappa",
            attrs={"long_name": "pooling concentration κ_ℓ"},
        )
        self.m = xr.DataArray(np.asarray(m, np.float64), dims="action", name="m",
                              coords={"action": list(actions)})  # fmt: skip
        self.fit = fit
        self.idata = idata
        self.attrs: dict[str, Any] = dict(attrs or {})

    # ------------------------------------------------------------------ lookups
    @property
    def features(self) -> list[Hashable]:
        """The finest level's features (what :meth:`table` needs of observations)."""
        return list(self.chain[-1])

    @property
    def actions(self) -> list:
        """Action labels, in the column order of :meth:`table`."""
        return self.m["action"].values.tolist()

    def counts(self, level: int = -1) -> SparseCounts:
        """The counts of one level's observed contexts (default: the finest)."""
        return self._counts[_level_index(level, len(self._counts))]

    def _lookup(self, positions: Mapping[Hashable, np.ndarray], n: int) -> np.ndarray:
        """θ̄ of ``n`` contexts given as positions along each finest feature's labels."""
        out = np.tile(self.m.values, (n, 1))
        for names, theta in zip(self.chain[1:], self._theta, strict=True):
            codes = (
                np.column_stack([positions[f] for f in names]) if names
                else np.zeros((n, 0), np.int64)
            )  # fmt: skip
            found_rows = theta.lookup(codes)
            found = found_rows.sum(axis=1) > 0  # an observed context's θ̄ sums to 1
            out[found] = found_rows[found]
        return out

    def table(self, observations: xr.DataArray) -> np.ndarray:
        r"""θ̄_{φ(s)} of every state: an ``(n_states, |A|)`` table for the RL kernels.

        Each state's context is looked up at the finest level; a context never observed
        there falls back to its parent's θ̄ (its posterior mean with no counts), and so on to
        m at the root.

        Parameters
        ----------
        observations : xr.DataArray
            Dims (``state``, ``feature``) of integer codes holding every feature of the
            finest level (others are ignored); codes go through
            ``observations.attrs["values"]`` labels when present.

        Returns
        -------
        np.ndarray
            float64 ``(n_states, |A|)``, rows summing to 1, actions in :attr:`actions` order.
        """
        obs = check_observations(observations)
        fine = self._counts[-1]
        labels = {f: fine.coords[f] for f in self.features}
        at = observation_positions(obs, labels, what="the pooled prior")
        positions = {f: at[:, j] for j, f in enumerate(self.features)}
        return np.ascontiguousarray(self._lookup(positions, obs.sizes["state"]))

    def theta(self, context: Mapping[Hashable, Any] | None = None, **values: Any) -> xr.DataArray:
        r"""θ̄ of one context of the finest level, observed or not.

        Parameters
        ----------
        context : Mapping, optional
            Feature → value label, for every finest feature (or give them as keywords).

        Returns
        -------
        xr.DataArray
            Dim ``action``; attrs ``level``: the level whose observed context gave it (0: m).
        """
        given = {**dict(context or {}), **values}
        unknown = [f for f in given if f not in self.features]
        lacking = [f for f in self.features if f not in given]
        if unknown or lacking:
            raise ValueError(
                f"context must give a value of each of {self.features}"
                + (f"; unknown feature(s) {unknown}" if unknown else "")
                + (f"; missing {lacking}" if lacking else "")
            )
        fine = self._counts[-1]
        positions = {}
        for f, label in given.items():
            labels = fine.coords[f]
            if label not in labels:
                raise ValueError(f"context[{f!r}] = {label!r} is not one of {labels}")
            positions[f] = np.array([labels.index(label)])
        level = 0
        pairs = zip(self.chain[1:], self._theta, strict=True)
        for ell, (names, theta) in enumerate(pairs, start=1):
            codes = np.column_stack([positions[f] for f in names])
            if theta.lookup(codes).sum() > 0:
                level = ell
        return xr.DataArray(
            self._lookup(positions, 1)[0],
            dims="action",
            coords={"action": self.actions},
            name="theta",
            attrs={"level": level},
        )

    def __repr__(self) -> str:
        kappa = ", ".join(f"{k:.4g}" for k in self.kappa.values)
        sizes = ", ".join(str(c.n_observed) for c in self._counts)
        return (
            f"PooledPrior(fit={self.fit!r}, levels={[len(lv) for lv in self.chain]} features, "
            f"observed contexts [{sizes}], kappa=[{kappa}])"
        )

    # ------------------------------------------------------------------ persistence
    def to_groups(self, group: str = "pooled") -> dict[str, xr.Dataset]:
        """The prior as netCDF groups under ``group`` (for a file of several objects).

        The layout and what reading it checks: :mod:`bayes_featsel.pooled.prior_file`.
        """
        from bayes_featsel.pooled import prior_file

        return prior_file.to_groups(self, group)

    @classmethod
    def from_groups(cls, groups: Mapping[str, xr.Dataset], group: str = "pooled") -> PooledPrior:
        """Invert :meth:`to_groups` (group paths with or without a leading ``/``).

        Every group, variable and attribute is checked as user input: κ finite and > 0, m
        and every θ row on the simplex, the chain nested and matching each level's
        features, a known fit, each level's labels those of the finest level, its counts
        the finest counts summed onto it and θ their posterior mean
        (:mod:`bayes_featsel.pooled.prior_file`).

        Raises
        ------
        ValueError, TypeError
            Naming the group and what is wrong.
        """
        from bayes_featsel.pooled import prior_file

        return prior_file.read_prior(cls, groups, group)

    def to_netcdf(self, path: Any) -> None:
        """Write to a checked netCDF file atomically (``.idata`` is not written: use its own).

        The file is written whole in memory, behind a header holding its SHA-256
        (``docs/file_format.md``).
        """
        from bayes_featsel.pooled import prior_file

        prior_file.save(self, path)

    @classmethod
    def load(cls, path: Any) -> PooledPrior:
        """Read a file written by :meth:`to_netcdf`, checked as user input.

        Only a regular file is read; its header and checksum are verified before any byte
        is parsed, it is read with CF decoding off, and its groups are checked as
        :meth:`from_groups` checks them.

        Raises
        ------
        bayes_featsel.io.InvalidFileError
            A corrupt, truncated, edited or foreign file, one of another format version or
            without the header (fit the prior again); the message names the file.
        FileNotFoundError, OSError
            The file cannot be read (naming it).
        """
        from bayes_featsel.pooled import prior_file

        return prior_file.load(cls, path)


def _level_index(level: int, n: int) -> int:
    """Level 1 … n (or −1 … −n from the finest) → list index."""
    level = check_int(level, "level", -n, n)
    if level == 0:
        raise ValueError("level 0 is the root, which has no contexts: give 1 … K or -1")
    return level - 1 if level > 0 else level


def pooled_prior(
    counts: xr.DataArray | SparseCounts,
    *,
    chain: Iterable[Iterable[Hashable]] | None = None,
    fit: str | None = None,
    draws: int = 1000,
    chains: int = 2,
    tune: int = 1000,
    seed: SeedLike = None,
) -> PooledPrior:
    r"""Fit a pooled (hierarchical) action prior over a chain of nested feature sets.

    See :mod:`bayes_featsel.pooled.model` for the model, the level-by-level fit and the equations.

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Action counts α (Eq. 2), dense or sparse, with or without a ``task`` dim (summed,
        except by ``fit="predictive"`` and the default chain's search, which use it).
    chain : list of list of str, optional
        Nested feature sets, coarse to fine, e.g. ``[[], PHI2, PHI4]``; a chain that does
        not start with ``[]`` gets it (the root, m).  Features of ``counts`` outside the
        finest set are summed out.  Default: the data choose it (Notes).
    fit : {"empirical_bayes", "predictive", "nuts", "advi"}, optional
        How κ is fitted (module docstring).  Default ``"predictive"`` when ``counts`` has a
        ``task`` dim of at least 2 tasks, else ``"empirical_bayes"``.
    draws, chains, tune : int
        Posterior draws per chain, chains and NUTS tuning steps (``"nuts"``, ``"advi"``).
    seed : int, np.random.Generator or None
        Randomness of the pymc fits (the scipy fits are deterministic).

    Returns
    -------
    PooledPrior
        ``attrs["chain_rule"]`` says how the chain was chosen (``"given"``, or the default's
        search and the levels it dropped, ``attrs["dropped"]``).

    Raises
    ------
    ValueError
        For a chain that is not nested or names a feature absent from ``counts``; an unknown
        fit; ``fit="predictive"`` without a ``task`` dim of ≥ 2 tasks; ``fit="nuts"`` or
        ``"advi"`` on more than 5 000 observed contexts (use ``"empirical_bayes"``) or on
        non-integer counts; counts with no mass, or (default chain) no feature dims.
    TypeError
        For counts that are not a count tensor, or a malformed chain.

    Warns
    -----
    KappaEdgeWarning
        A RuntimeWarning, when a fitted κ_ℓ of ``"empirical_bayes"`` or ``"predictive"``
        lies at the upper edge of the range its fit searches (module docstring): the
        level's contexts are indistinguishable from their parent's and the level adds
        nothing (drop it from the chain).  Under ``"empirical_bayes"`` also at the lower
        edge: its observed contexts keep their own counts, so an action a context never had
        gets a prior of about 0 in a new task (fit by ``"predictive"``).  Under
        ``"predictive"`` a lower edge was chosen by the other tasks' actions and is only
        recorded.  Each level's edge (``"upper"``, ``"lower"`` or None) is in
        ``attrs["edges"]``.

    Notes
    -----
    **The default chain** is the nested sets of the backward path of
    :func:`~bayes_featsel.search_features` on ``counts``: with the score that
    ``select_features(rule="bayes")`` uses, the task-level predictive (leave one task out, α⁰ =
    0.5), when ``counts`` has a ``task`` dim of at least 2 tasks; else with the state-level
    evidence (BDeu), as ``rule="bayes"`` there climbs stepwise on fNML, which gives no path from
    every feature to none.  The path removes one feature per step, from every feature to none, so
    read backwards it is a chain ``[[], S_{F−1}, …, S_1, S_0]`` (S_0 all features) in which each
    level adds the feature the search found most useful given the coarser ones; the set the search
    selects is one of its levels.  The whole path is used, not only its part up to the selected
    set: the search judges a feature by whether it pays for its own contexts in a per-context
    prior, and a feature that does not (thin data: the search drops it, relevant or not) can still
    refine a pooled prior, whose thin contexts fall back to their parent.  On held-out tasks
    (``benchmarks/bench_pooled.py``: the factory, and a synthetic layered policy at several sizes)
    the whole path scored as well as the best of the alternatives (its coarse part up to the
    selected set; the selected set with the finer sets of the path; ``[[], selected, all]``) or
    better, and clearly better where the selected set lacked a relevant feature.  The chain is then
    fitted, and the levels whose κ lies at the upper edge (they add nothing: θ̄_c = θ̄_{p(c)}) are
    dropped and the rest refitted, until none is (at least the coarsest level is kept).

    An explicit ``chain=`` and ``fit=`` fit exactly that chain, and warn about an edge κ
    instead of dropping its level.

    Examples
    --------
    >>> import bayes_featsel as bfs
    >>> from bayes_featsel.datasets import synthetic_counts
    >>> counts = synthetic_counts(2000, {"f0": 3, "f1": 2, "f2": 5}, ["f0", "f1"], seed=0)
    >>> bfs.pooled_prior(counts).chain  # no task dim: the evidence's path, empirical Bayes
    [[], ['f0'], ['f0', 'f1'], ['f0', 'f1', 'f2']]
    >>> pooled = bfs.pooled_prior(counts, chain=[[], ["f0"], ["f0", "f1", "f2"]])
    >>> pooled.kappa.sizes["level"]
    2
    """
    sp = as_sparse(counts)
    if fit is not None:
        fit = check_choice(fit, "fit", FITS)
    levels = None if chain is None else check_chain(chain, sp.features)
    if levels is not None and len(levels) < 2:
        raise ValueError("chain needs at least one level with features under the root")
    total = sp.rows.sum()
    if not total > 0:
        raise ValueError("counts hold no mass: nothing to fit a prior to")
    draws = check_int(draws, "draws", 1)
    chains = check_int(chains, "chains", 1)
    tune = check_int(tune, "tune", 0)
    if fit is None:
        fit = "predictive" if bayes_criterion(sp) == "predictive" else "empirical_bayes"
    # the scipy fit that gives the result (or, for pymc, the parents and the default chain)
    base_fit = fit if fit in ("empirical_bayes", "predictive") else "empirical_bayes"
    if levels is None:
        levels, result, chain_attrs = _data_chain(sp, base_fit)
    else:
        result = _fit_scipy(Hierarchy(sp, levels), base_fit)
        chain_attrs = {"chain_rule": "given"}
    h, kappa, thetas = result.h, result.kappa, result.thetas
    m = result.m
    attrs: dict[str, Any] = {**result.attrs, **chain_attrs}
    idata = None
    if fit in ("nuts", "advi"):
        from bayes_featsel.pooled.pymc_fits import MAX_CONTEXTS, fit_pymc

        ns = [lv.n for lv in h.levels]
        n_ctx = sum(n.shape[0] for n in ns)
        if n_ctx > MAX_CONTEXTS:
            raise ValueError(
                f"fit={fit!r}: {n_ctx:,} observed contexts are too many for pymc (at most "
                f"{MAX_CONTEXTS:,}); use fit='empirical_bayes', the same model's κ by maximum "
                "marginal likelihood, which takes seconds on 10^5 contexts"
            )
        if any(not np.array_equal(n, np.round(n)) for n in ns):
            raise ValueError(
                f"fit={fit!r}: the Dirichlet-multinomial likelihood needs integer counts; "
                "use fit='empirical_bayes' for weighted counts"
            )
        rng = check_seed(seed)
        kappa_draws, m_draws, idata = fit_pymc(
            ns, result.qs, fit=fit, draws=draws, chains=chains, tune=tune,
            seed=int(rng.integers(2**31 - 1)),
        )  # fmt: skip
        m = m_draws.mean(axis=0)
        kappa = kappa_draws.mean(axis=0)
        thetas = chain_means(ns, [lv.parent for lv in h.levels], m, list(kappa_draws.T))
        attrs["draws"] = int(kappa_draws.shape[0])
    else:
        attrs["edges"] = warn_edges(h.chain, kappa, fit, h.n_actions)
    return PooledPrior(
        h.chain, [lv.counts for lv in h.levels], thetas, kappa, m, fit, idata=idata, attrs=attrs
    )


@dataclass
class _Fit:
    """A scipy fit of one chain: κ, m and θ̄ per level, the parents q, and provenance."""

    h: Hierarchy
    kappa: np.ndarray
    m: np.ndarray
    thetas: list[np.ndarray]
    qs: list[np.ndarray | None]
    attrs: dict[str, Any]


def _fit_scipy(h: Hierarchy, fit: str) -> _Fit:
    """Empirical Bayes, then (``fit="predictive"``) the predictive κ from its start."""
    ns = [lv.n for lv in h.levels]
    parents = [lv.parent for lv in h.levels]
    kappa, m, thetas, qs, loglik = empirical_bayes(ns, parents)
    attrs: dict[str, Any] = {
        "n_contexts": [int(n.shape[0]) for n in ns],
        "loglik": float(loglik),
    }
    if fit == "predictive":
        kappa, m, score, se = predictive_fit(h, kappa)
        thetas = chain_means(ns, parents, m, [np.array([k]) for k in kappa])
        attrs.update(predictive=score, predictive_se=se)
    return _Fit(h, kappa, m, thetas, qs, attrs)


def _data_chain(sp: SparseCounts, fit: str) -> tuple[list[list[Hashable]], _Fit, dict[str, Any]]:
    """The default chain (the search's backward path, edge levels dropped) and its fit."""
    if not sp.features:
        raise ValueError(
            "counts have no feature dims (only 'action'): there is no chain of feature sets "
            "to pool over"
        )
    # a chain needs the whole backward path: the state-level score of the path is BDeu's
    score = "predictive" if bayes_criterion(sp) == "predictive" else "evidence"
    path = search_features(sp, direction="backward", score=score)
    names = path["feature"].values.tolist()
    # the path from every feature to none, read backwards: [], one feature, ..., all
    levels = [[f for f, kept in zip(names, row, strict=True) if kept]
              for row in path["selected"].values[::-1]]  # fmt: skip
    dropped: list[list[Hashable]] = []
    while True:
        result = _fit_scipy(Hierarchy(sp, levels), fit)
        flags = kappa_edges(result.kappa, fit, result.h.n_actions)
        upper = {ell for ell, flag in enumerate(flags, start=1) if flag == "upper"}
        if not upper or len(levels) == 2:
            break
        kept = [lv for ell, lv in enumerate(levels) if ell not in upper]
        if len(kept) == 1:  # every level adds nothing: keep the coarsest, and say so
            kept.append(levels[1])
        dropped += [lv for lv in levels if lv not in kept]
        levels = kept
    attrs = {
        "chain_rule": f"search_features backward path (score={score!r}), edge levels dropped",
        "dropped": dropped,
        "selected": list(path.attrs["selected"]),
    }
    return result.h.chain, result, attrs
