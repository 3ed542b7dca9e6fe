r"""The scores of :func:`~bayes_featsel.search_features`, one class each, and their registry.

A scorer gives the importance of a move (``delta``: the score of the larger of the two sets
minus that of the smaller, > 0 when the feature helps) and the score of a set.  A new score is
one class here and one line in :data:`SCORERS`.

- ``"plugin"``, ``"posterior"``: Δ_f of :func:`~bayes_featsel.feature_importance` within the
  set; the set's score is H(A|Φ).  No stopping point.
- ``"evidence"``: the BDeu-consistent log Bayes factor of each move (α⁰ per fine cell, K_f·α⁰
  per coarse: ``anchor="move"``, or α⁰ anchored at the full set: ``anchor="counts"``); the
  path's score is the sum of the moves' factors, relative to the starting set.
- ``"predictive"``: the mean task-level log predictive of the set
  (:func:`~bayes_featsel.task_predictive`, leave one task out).
- ``"bds"``, ``"qnml"``, ``"fnml"``: a score of every set on its own (:class:`_SetScore`), in
  nats, for the actions given the set's contexts (N draws, r actions, n_j the count of
  observed context j, n_ja its count of action a, q = ∏_{f∈S} K_f and q̃ the observed contexts):

  - BDs (Scutari 2016), the Bayesian Dirichlet *sparse* marginal likelihood: the equivalent
    sample size Σα⁰ is spread over the *observed* contexts only, α⁰_a/q̃ per cell,
    :math:`\sum_j [\ln\Gamma(A^0/\tilde q) - \ln\Gamma(n_j + A^0/\tilde q) + \sum_a
    (\ln\Gamma(n_{ja} + \alpha^0_a/\tilde q) - \ln\Gamma(\alpha^0_a/\tilde q))]`.  A feature
    that only relabels or copies the contexts of the others leaves the score unchanged, where
    BDeu's prior concentration changes (Suzuki 2017).  pgmpy 1.1's ``BDs`` equals it when every
    context is observed; where some are not, it gives each observed cell
    ESS/(r·q) instead of ESS/(r·q̃) and subtracts (q − q̃)·lnΓ(ESS/q̃), so it is not this
    score there (``tests/selection/test_scores.py`` shows both);
  - qNML (Silander, Leppä-aho, Jääsaari & Roos 2018), the quotient NML:
    :math:`\ln P_{NML}(A, \Phi) - \ln P_{NML}(\Phi) = \sum_{ja} n_{ja}\ln(n_{ja}/n_j) -
    \ln C(N, r q) + \ln C(N, q)`, treating the set's q contexts, observed or not, as the
    values of one variable (no equivalent sample size);
  - fNML (Silander, Roos, Kontkanen & Myllymäki 2008), the factorized NML:
    :math:`\sum_j [\sum_a n_{ja}\ln(n_{ja}/n_j) - \ln C(n_j, r)]`, one NML code per observed
    context (unobserved contexts cost nothing, C(0, ·) = 1).

  C(n, M) is the multinomial regret (:func:`bayes_featsel._kernels.nml.log_regret`, exact).
  The NML scores count draws: they need integer counts.  qNML and fNML are sums of one term
  per observed context (plus, for qNML, a term of q), so the change of a move is a sum over
  the contexts that the move merges or splits alone; their moves are computed that way
  (:mod:`bayes_featsel.selection._subsets`).  Setting a scorer's ``plain`` to True scores
  every set from the counts instead (the reference the tests compare with).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr
from scipy.special import xlogy

from bayes_featsel._checks import check_alpha0_kind, check_choice, refuse_unused
from bayes_featsel._kernels import nml, tables
from bayes_featsel._validate import MAX_TOTAL_COUNT, check_prior
from bayes_featsel.counts._count import checked, keep
from bayes_featsel.counts._sparse import SparseCounts, as_sparse
from bayes_featsel.counts._table import check_prior_use, prior_attr, units
from bayes_featsel.entropy import conditional_entropy
from bayes_featsel.selection._subsets import Subsets, SubsetTable
from bayes_featsel.selection.importance import feature_importance
from bayes_featsel.selection.methods import METHODS, default_prior
from bayes_featsel.selection.predictive import PredictiveProblem

__all__ = ["ANCHORS", "SCORERS", "SCORES", "SET_SCORES"]

#: Where the evidence's α⁰ per cell is anchored (module docstring).
ANCHORS: tuple[str, ...] = ("move", "counts")


class _Scorer:
    """One score of a search: the importance of moves and the score of a set."""

    name = ""
    #: Whether the score has a stopping point (the evidence-like scores).
    stops = False
    #: Whether a set's score is its own, comparable between any two sets (not a path sum).
    absolute = False
    uncertainty: str | None = None
    has_score_se = False

    def __init__(self, counts, *, prior, anchor, scheme, states, base):
        self.attrs: dict[str, Any] = {}

    def importance(self, larger: list, moving: list) -> tuple[np.ndarray, np.ndarray]:
        """``delta`` of each feature of ``moving`` within ``larger`` (and its uncertainty)."""
        raise NotImplementedError

    def set_score(self, subset: list, previous: float | None = None, change: float = 0.0):
        """The score of ``subset`` (and its standard error, NaN where it has none)."""
        raise NotImplementedError

    def delta_remove(self, larger: list, f: Any) -> float:
        """``delta`` of removing ``f`` from ``larger`` (absolute scores only)."""
        return self.importance(larger, [f])[0][0]

    def delta_add(self, smaller: list, f: Any) -> float:
        """``delta`` of adding ``f`` to ``smaller``: its importance in the larger set."""
        larger = [g for g in self.features if g in smaller or g == f]
        return self.importance(larger, [f])[0][0]

    def log_weight(self, score: float) -> float:
        """A set's log evidence for inclusion weights, from its score (nats)."""
        return score


class _Importance(_Scorer):
    """Δ_f of :func:`feature_importance` on ``keep(counts, set)``: plug-in or posterior."""

    method = "plugin"

    def __init__(self, counts, *, prior, anchor, scheme, states, base):
        super().__init__(
            counts, prior=prior, anchor=anchor, scheme=scheme, states=states, base=base
        )
        counts = checked(counts)
        if "task" in counts.dims:
            counts = counts.sum("task")
        self.counts = counts
        self.features = [d for d in counts.dims if d not in ("task", "action")]
        self.prior, self.base = prior, base
        default = default_prior(self.method)
        check_prior_use(prior, self.method, "score='posterior'", default=default)
        self.units = units(base)
        self.prior_attr = "none" if default is None else _prior_record(prior, default)

    def importance(self, larger, moving):
        imp = feature_importance(
            keep(self.counts, larger), method=self.method, prior=self.prior, base=self.base
        )
        names = imp["feature"].values.tolist()
        sel = imp.isel(feature=[names.index(f) for f in moving])
        sd = sel["delta_sd"].values if "delta_sd" in sel else np.full(len(moving), np.nan)
        return sel["delta"].values.astype(np.float64), sd.astype(np.float64)

    def set_score(self, subset, previous=None, change=0.0):
        h = conditional_entropy(
            keep(self.counts, subset), method=self.method, prior=self.prior, base=self.base
        )
        return float(h), np.nan


class _Plugin(_Importance):
    name = "plugin"
    method = "plugin"


class _Posterior(_Importance):
    name = "posterior"
    method = "posterior"
    uncertainty = "delta_sd"


def _state_counts(counts: Any) -> SparseCounts:
    """The counts as observed contexts, a ``task`` dim summed out, with mass."""
    sparse = as_sparse(counts)
    if "task" in sparse.dims:
        sparse = sparse.sum("task")
    if float(sparse.rows.sum()) <= 0:
        raise ValueError("counts: total mass is zero, so the evidence is undefined")
    return sparse


def _alpha0(prior: Any, sparse: SparseCounts) -> np.ndarray:
    """α⁰ over the actions, the evidence's default and check (> 0)."""
    actions = sparse.coords["action"]
    dummy = xr.DataArray(np.zeros(len(actions)), dims=["action"], coords={"action": actions})
    evidence = METHODS["evidence", "context"]  # the importance's evidence: its α⁰
    a0 = evidence.default_prior if prior is None else prior
    return check_prior(a0, dummy, positive=evidence.positive_prior)


class _Evidence(_Scorer):
    """Dirichlet–multinomial log evidence of the actions given a set (BDeu-consistent)."""

    name = "evidence"
    stops = True

    def __init__(self, counts, *, prior, anchor, scheme, states, base):
        super().__init__(
            counts, prior=prior, anchor=anchor, scheme=scheme, states=states, base=base
        )
        self.anchor = check_choice("move" if anchor is None else anchor, "anchor", ANCHORS)
        sparse = as_sparse(counts)
        if "task" in sparse.dims:
            sparse = sparse.sum("task")
        self.counts = sparse
        self.features = list(sparse.features)
        self.k = dict(zip(self.features, sparse.cardinalities, strict=True))
        self.a0 = _alpha0(prior, sparse)
        if self.anchor == "counts":
            mass = float(self.a0.sum()) * float(np.prod([float(k) for k in self.k.values()]))
            if not mass < MAX_TOTAL_COUNT:
                raise ValueError(
                    f"anchor='counts': the prior mass α⁰·|A|·∏K_f = {mass:.6g} is not below "
                    "MAX_TOTAL_COUNT = 2**53; use anchor='move' or fewer features"
                )
        if float(sparse.rows.sum()) <= 0:
            raise ValueError("counts: total mass is zero, so the evidence is undefined")
        self.units = "nats (log evidence)"
        self.prior_attr = prior_attr(self.a0)
        self.attrs = {"anchor": self.anchor}
        self._rows: dict[frozenset, np.ndarray] = {}

    def _table(self, subset) -> np.ndarray:
        key = frozenset(subset)
        if key not in self._rows:
            drop = [f for f in self.features if f not in key]
            self._rows[key] = (self.counts.sum(drop) if drop else self.counts).rows
        return self._rows[key]

    def _log_evidence(self, subset, scale: float) -> float:
        return tables.log_evidence(self._table(subset), self.a0 * scale)

    def _scale(self, subset) -> float:
        """α⁰ per cell of ``subset`` under ``anchor="counts"``: ∏ K_f of the other features."""
        return float(np.prod([float(self.k[f]) for f in self.features if f not in subset]))

    def importance(self, larger, moving):
        out = []
        for f in moving:
            smaller = [g for g in larger if g != f]
            if self.anchor == "move":
                fine, coarse = 1.0, float(self.k[f])
            else:
                fine, coarse = self._scale(larger), self._scale(smaller)
            out.append(self._log_evidence(larger, fine) - self._log_evidence(smaller, coarse))
        return np.array(out), np.full(len(moving), np.nan)

    def set_score(self, subset, previous=None, change=0.0):
        return (0.0 if previous is None else previous + change), np.nan


class _Predictive(_Scorer):
    """Mean task-level log predictive (:func:`task_predictive`) of a set."""

    name = "predictive"
    stops = True
    absolute = True
    uncertainty = "delta_se"
    has_score_se = True

    def __init__(self, counts, *, prior, anchor, scheme, states, base):
        super().__init__(
            counts, prior=prior, anchor=anchor, scheme=scheme, states=states, base=base
        )
        scheme = check_choice("loo" if scheme is None else scheme, "scheme", ("loo", "sequential"))
        if hasattr(prior, "table"):
            raise ValueError(
                "prior: a search scores many feature sets, and a prior object fits one; pass "
                "α⁰ (a number or pseudo-counts over 'action')"
            )
        check_alpha0_kind(prior, "prior")
        self.problem = PredictiveProblem(counts, prior=prior, scheme=scheme, states=states)
        self.features = list(self.problem.features)
        self.units = "nats"
        self.prior_attr = prior_attr(self.problem.a0)
        self.attrs = {
            "scheme": scheme,
            "ties": "exact (states given)" if states is not None else "count-only",
        }
        self._scores: dict[frozenset, np.ndarray] = {}
        self._states: float | None = None

    def _per_task(self, subset) -> np.ndarray:
        key = frozenset(subset)
        if key not in self._scores:
            sums, n = self.problem.log_predictive(self.problem.feature_index(list(subset)))
            with np.errstate(invalid="ignore", divide="ignore"):
                self._scores[key] = np.where(n > 0, sums / np.where(n > 0, n, 1.0), np.nan)
            if self._states is None:  # the scored states do not depend on the set
                scored = np.isfinite(self._scores[key])
                self._states = float(n[scored].sum())
        return self._scores[key]

    def importance(self, larger, moving):
        big = self._per_task(larger)
        delta, se = [], []
        for f in moving:
            diff = big - self._per_task([g for g in larger if g != f])
            diff = diff[np.isfinite(diff)]
            delta.append(float(diff.mean()) if diff.size else np.nan)
            se.append(float(diff.std(ddof=1) / np.sqrt(diff.size)) if diff.size > 1 else np.nan)
        return np.array(delta), np.array(se)

    def set_score(self, subset, previous=None, change=0.0):
        score = self._per_task(subset)
        finite = score[np.isfinite(score)]
        mean = float(finite.mean()) if finite.size else np.nan
        se = float(finite.std(ddof=1) / np.sqrt(finite.size)) if finite.size > 1 else np.nan
        return mean, se

    def log_weight(self, score: float) -> float:
        """The mean over tasks as a total over the scored states: mean × their number.

        Every task counts as the mean number of states of a task, as the search's mean over
        tasks weighs them equally (the pseudo-marginal likelihood of leave-one-task-out
        predictions, Geisser & Eddy 1979).
        """
        return score * (self._states or 0.0)


class _SetScore(_Scorer):
    """A score of every feature set on its own, in nats (module docstring)."""

    stops = True
    absolute = True
    #: Whether the score is a sum of one term per observed context plus a term of ∏K_f.
    local = False
    #: Whether the score needs integer counts.
    integer = False

    def __init__(self, counts, *, prior, anchor, scheme, states, base):
        super().__init__(
            counts, prior=prior, anchor=anchor, scheme=scheme, states=states, base=base
        )
        sparse = _state_counts(counts)
        self.sparse = sparse
        self.features = list(sparse.features)
        self.index = {f: j for j, f in enumerate(self.features)}
        self.k = list(sparse.cardinalities)
        self.n_actions = sparse.rows.shape[1]
        if self.integer and not np.array_equal(sparse.rows, np.round(sparse.rows)):
            raise ValueError(
                f"counts: score={self.name!r} counts draws (its NML regret sums over "
                "integer counts), and these counts are not integers; use score='bds' or "
                "score='evidence'"
            )
        self.total = float(sparse.rows.sum())
        self.subsets = Subsets(sparse)
        self.plain = False
        self.units = "nats (log score)"
        self._scores: dict[frozenset, float] = {}
        self._terms: dict[frozenset, np.ndarray] = {}
        self._regret = np.zeros(0)

    def _key(self, subset) -> frozenset:
        return frozenset(self.index[f] for f in subset)

    # ---------------------------------------------------------------- set scores
    def score_of(self, subset) -> float:
        """The score of ``subset`` (feature names)."""
        key = self._key(subset)
        if key not in self._scores:
            rows = self.subsets.scratch(key) if self.plain else self.subsets.table(key).rows
            self._scores[key] = self._score(rows, key)
        return self._scores[key]

    def _score(self, rows: np.ndarray, key: frozenset) -> float:
        return float(self.terms(rows).sum()) + self._global(key)

    def terms(self, rows: np.ndarray) -> np.ndarray:
        """The per-context terms of a local score."""
        raise NotImplementedError

    def _global(self, key: frozenset) -> float:
        """The term of a local score that depends on the set's ∏K_f only."""
        return 0.0

    def set_score(self, subset, previous=None, change=0.0):
        return self.score_of(subset), np.nan

    def importance(self, larger, moving):
        delta = [self.delta_remove(larger, f) for f in moving]
        return np.array(delta, dtype=np.float64), np.full(len(moving), np.nan)

    # --------------------------------------------------------------------- moves
    def delta_remove(self, larger, f) -> float:
        smaller = [g for g in larger if g != f]
        if self.plain or not self.local:
            return self.score_of(larger) - self.score_of(smaller)
        key, j = self._key(larger), self.index[f]
        table = self.subsets.table(key)
        word, mask = self.subsets.mask(j)
        terms = self._table_terms(key, table)
        sums, member, _ = nml.merged_groups(table.keys, table.rows, terms, word, mask)
        local = float(member.sum() - self.terms(sums).sum()) if len(sums) else 0.0
        return local + self._global(key) - self._global(key - {j})

    def delta_add(self, smaller, f) -> float:
        larger = [g for g in self.features if g in smaller or g == f]
        if self.plain or not self.local:
            return self.score_of(larger) - self.score_of(smaller)
        key, j = self._key(smaller), self.index[f]
        table = self.subsets.table(key)
        rows, owner, _, _ = self.subsets.addition(table, j)
        children = np.bincount(owner, minlength=table.rows.shape[0])
        split = children >= 2
        local = 0.0
        if split.any():
            fine = self.terms(rows[split[owner]]).sum()
            local = float(fine - self._table_terms(key, table)[split].sum())
        return local + self._global(key | {j}) - self._global(key)

    def _table_terms(self, key: frozenset, table: SubsetTable) -> np.ndarray:
        if key not in self._terms:
            self._terms[key] = self.terms(table.rows)
            while len(self._terms) > 8:
                self._terms.pop(next(iter(self._terms)))
        return self._terms[key]

    # ------------------------------------------------------------------- helpers
    def log_regrets(self, n: np.ndarray, log_m: float) -> np.ndarray:
        """The regret ln C(n, M) of each total in ``n`` (from a table by n when M = |A|)."""
        n = np.rint(n).astype(np.int64)
        if log_m != math.log(self.n_actions):
            return np.array([nml.log_regret(int(v), log_m) for v in n])
        top = int(n.max()) + 1 if len(n) else 0
        if top > len(self._regret):
            grown = np.full(max(top, 2 * len(self._regret)), np.nan)
            grown[: len(self._regret)] = self._regret
            self._regret = grown
        out = self._regret[n]
        missing = np.isnan(out)
        if missing.any():
            for v in np.unique(n[missing]).tolist():
                self._regret[v] = nml.log_regret(v, log_m)
            out = self._regret[n]
        return out

    def _log_q(self, key: frozenset) -> float:
        return float(sum(math.log(self.k[j]) for j in key))


def _likelihood_terms(rows: np.ndarray) -> np.ndarray:
    """Σ_a n_a ln(n_a / n) of each row (the maximised log likelihood, nats)."""
    mass = rows.sum(axis=1)
    return xlogy(rows, rows).sum(axis=1) - xlogy(mass, mass)


class _BDs(_SetScore):
    """BDs: the Bayesian Dirichlet sparse marginal likelihood (Scutari 2016)."""

    name = "bds"

    def __init__(self, counts, *, prior, anchor, scheme, states, base):
        super().__init__(
            counts, prior=prior, anchor=anchor, scheme=scheme, states=states, base=base
        )
        self.a0 = _alpha0(prior, self.sparse)
        self.prior_attr = prior_attr(self.a0)
        self.attrs = {"equivalent_sample_size": float(self.a0.sum())}

    def _score(self, rows, key):
        return tables.log_evidence(rows, self.a0 / rows.shape[0])


class _NML(_SetScore):
    """An NML score: no equivalent sample size, so no prior."""

    local = integer = True

    def __init__(self, counts, *, prior, anchor, scheme, states, base):
        check_alpha0_kind(prior, "prior")
        refuse_unused(
            prior, "prior", f"score={self.name!r} is a normalized maximum likelihood with no "
            "equivalent sample size", "pass prior=None or choose score='bds' or 'evidence'",
        )  # fmt: skip
        super().__init__(
            counts, prior=prior, anchor=anchor, scheme=scheme, states=states, base=base
        )
        self.prior_attr = "none"


class _QNML(_NML):
    """qNML: the quotient normalized maximum likelihood (Silander et al. 2018)."""

    name = "qnml"

    def __init__(self, counts, *, prior, anchor, scheme, states, base):
        super().__init__(
            counts, prior=prior, anchor=anchor, scheme=scheme, states=states, base=base
        )
        self._penalty: dict[float, float] = {}

    def terms(self, rows):
        return _likelihood_terms(rows)

    def _global(self, key):
        log_q = self._log_q(key)
        if log_q not in self._penalty:
            n = int(round(self.total))
            fine = nml.log_regret(n, log_q + math.log(self.n_actions))
            self._penalty[log_q] = -(fine - nml.log_regret(n, log_q))
        return self._penalty[log_q]


class _FNML(_NML):
    """fNML: the factorized normalized maximum likelihood (Silander et al. 2008)."""

    name = "fnml"

    def terms(self, rows):
        regret = self.log_regrets(rows.sum(axis=1), math.log(self.n_actions))
        return _likelihood_terms(rows) - regret


#: Score name → its scorer (a new score is one class and one line here).
SCORERS: dict[str, type[_Scorer]] = {
    "plugin": _Plugin,
    "posterior": _Posterior,
    "evidence": _Evidence,
    "predictive": _Predictive,
    "bds": _BDs,
    "qnml": _QNML,
    "fnml": _FNML,
}
#: Scores of :func:`~bayes_featsel.search_features`.
SCORES: tuple[str, ...] = tuple(SCORERS)
#: The scores of every set on its own at the state level (no ``task`` dim needed).
SET_SCORES: tuple[str, ...] = ("bds", "qnml", "fnml")


def _prior_record(prior: Any, default: float) -> Any:
    if prior is None:
        return default
    if np.ndim(prior) == 0 and not isinstance(prior, xr.DataArray):
        return float(prior)
    return np.asarray(prior, dtype=np.float64).tolist()
