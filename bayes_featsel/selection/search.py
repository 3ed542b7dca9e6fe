r"""Greedy search over feature subsets: backward elimination and forward selection.

The paper's Algorithm 2 judges each feature alone, against the full set.  A search judges a
feature within the set it would leave or join, one step at a time, so features that matter
only together (a backward search keeps both) and distractors whose apparent importance is a
small-sample bias of the full set (a backward search removes them one by one, the remaining
contexts filling up) are handled where the one-shot rule fails.

Each step moves the feature whose move is best by the score, and the whole path is returned.
The score of moving f, ``delta``, is always the importance of f in the larger of the two sets
(the set before a backward step, after a forward step), so ``delta > 0`` says f helps:

``"plugin"``, ``"posterior"``
    Δ_f within the set: :func:`~bayes_featsel.feature_importance` on
    ``keep(counts, set)``.  Always ≥ 0 (a conditional mutual information), so they have no
    stopping point: the path is the result, and the caller chooses (``score`` is H(A|Φ) of
    the set, in bits unless ``base=`` says otherwise).
``"evidence"``
    the natural-log Bayes factor of the set with f against the set without it
    (Dirichlet–multinomial, BDeu-consistent: the coarse contexts get K_f times the fine
    contexts' α⁰ per cell).  Where the α⁰ per cell is anchored is ``anchor``:

    - ``"move"`` (default): each move compares its two sets with α⁰ per cell on the larger
      and K_f·α⁰ on the smaller, exactly
      ``feature_importance(keep(counts, larger), method="evidence")``: a backward search stops
      at the first set in which ``select_features(rule="evidence")`` keeps every feature;
    - ``"counts"``: one log evidence per set, α⁰·∏_{f∉S} K_f per cell of a set S (α⁰ on the
      counts' full set; the total prior mass ``α⁰·|A|·∏_f K_f`` is the same for every set).
      Its equivalent sample size grows with every feature the counts hold (1.4·10⁶
      pseudo-counts for 10 features of 2–5 values and 5 actions), so with less data than that
      the prior dominates the small sets: their contexts are smoothed towards uniform, and
      splitting them by a distractor relieves the smoothing, so the search keeps distractors
      (``benchmarks/bench_selection.py`` shows it).
``"predictive"``
    the change in the mean task-level log predictive (:func:`~bayes_featsel.task_predictive`,
    counts with a ``task`` dim): what a new task's agent gains from f.

The evidence and the predictive have a natural stopping point: the first step at which the
best move does not improve the score (``delta > 0`` for a removal: a removal that leaves the
score unchanged is taken, the smaller set winning a tie; ``delta ≤ 0`` for an addition).
It is ``attrs["stop"]`` (the step whose set is selected) and the ``stopped`` variable marks the
steps past it; the path goes on to the end so that the caller sees the scores there.

A greedy forward search from the empty set cannot see features that matter only jointly
(XOR: each alone says nothing of the action, so adding either one lowers the evidence, and the
search stops at the empty set; its path then adds one and the other with a large gain, past the
stopping point).  A backward search starts from the full set, where removing either one loses
the joint effect, and keeps both.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_alpha0_kind, check_choice
from bayes_featsel._kernels import tables
from bayes_featsel._validate import MAX_TOTAL_COUNT, check_prior
from bayes_featsel.counts._count import checked, keep
from bayes_featsel.counts._sparse import SparseCounts, as_sparse
from bayes_featsel.counts._table import check_prior_use, prior_attr, units
from bayes_featsel.entropy import conditional_entropy
from bayes_featsel.selection.importance import feature_importance
from bayes_featsel.selection.methods import METHODS, default_prior
from bayes_featsel.selection.predictive import PredictiveProblem

__all__ = ["ANCHORS", "DIRECTIONS", "SCORES", "search_features"]

#: Search directions.
DIRECTIONS: tuple[str, ...] = ("backward", "forward")
#: Where the evidence's α⁰ per cell is anchored (module docstring).
ANCHORS: tuple[str, ...] = ("move", "counts")


def search_features(
    counts: xr.DataArray | SparseCounts,
    *,
    direction: str = "backward",
    score: str = "evidence",
    prior: Any = None,
    anchor: str | None = None,
    scheme: str | None = None,
    task_states: Any = None,
    base: float = 2,
) -> xr.Dataset:
    r"""Backward elimination or forward selection of features; the path over ``step``.

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Count tensor α, dense or sparse (a ``task`` dim is summed out, except for
        ``score="predictive"``, which needs one).
    direction : {"backward", "forward"}, default "backward"
        Start from every feature and remove one per step, or from none and add one.
    score : {"plugin", "posterior", "evidence", "predictive"}, default "evidence"
        What a move is judged by (module docstring).
    prior : float, array_like or object, optional
        α⁰: none for ``"plugin"`` (passing one is an error), else 0.5 per cell by default
        (> 0 for the evidence and the predictive); a prior object (``table(observations)``)
        for the predictive is refused, as it cannot be refitted for each set, and a θ table
        or a count tensor (two dims or more) is a ``TypeError``.
    anchor : {"move", "counts"}, optional
        Where the evidence's α⁰ per cell is anchored (default ``"move"``); evidence only.
    scheme : {"loo", "sequential"}, optional
        The predictive's scheme (default ``"loo"``, see
        :func:`~bayes_featsel.task_predictive`); predictive only.
    task_states : Mapping, optional
        Per-task states for an exact predictive with ties (as in
        :func:`~bayes_featsel.task_predictive`); predictive only.
    base : float, default 2
        Logarithm base of the plug-in and posterior entropies (the evidence and the
        predictive are in nats).

    Returns
    -------
    xr.Dataset
        Dims ``step`` (0: the starting set; one move per step after it, until no feature
        is left to move) and ``feature`` (the counts' features).  Variables:

        - ``moved`` (``step``, object): the feature that left (backward) or joined
          (forward); NaN at step 0 (xarray stores a missing object as NaN);
        - ``delta`` (``step``): the moved feature's score in the larger of the two sets (Δ_f,
          log BF, or predictive gain); ``delta > 0`` says it helps;
        - ``score`` (``step``): the set's score after the step: H(A|Φ) for plugin and
          posterior, the log evidence relative to the starting set (the sum of the moves'
          log Bayes factors) for the evidence, the mean task predictive for the predictive;
        - ``runner_up`` and ``gap`` (``step``): the second-best move and how far behind the
          chosen one it was, in ``delta`` (≥ 0); NaN at step 0 and with a single candidate;
        - ``delta_sd`` (``step``): the posterior sd of Δ_f (``"posterior"``, when
          :func:`~bayes_featsel.feature_importance` gives one);
        - ``delta_se``, ``score_se`` (``step``): standard errors over tasks of the paired
          per-task gain and of the mean score (``"predictive"``);
        - ``selected`` (``step``, ``feature``): the set after each step;
        - ``stopped`` (``step``): True past the stopping point (evidence and predictive).

        attrs: ``score``, ``direction``, ``prior``, ``units``; ``anchor`` (evidence),
        ``scheme`` and ``ties`` (predictive); ``stop`` (the step whose set is selected) and
        ``selected`` (that set) for the evidence and the predictive.

    Raises
    ------
    ValueError
        For an unknown direction, score, anchor or scheme; options given to a score that
        takes none (``anchor`` outside the evidence, ``scheme``/``task_states`` outside the
        predictive); a predictive without a ``task`` dim or with fewer than 2 tasks; a prior
        the score refuses (any prior for ``"plugin"``, where it would have no effect).
    TypeError
        For counts of the wrong kind, or a ``prior`` that is not α⁰.

    Examples
    --------
    >>> import bayes_featsel as bfs
    >>> from bayes_featsel.datasets import synthetic_counts
    >>> counts = synthetic_counts(
    ...     4000, {"x": 3, "y": 2, "z": 4, "w": 2}, ["x", "z"], n_actions=4, seed=0
    ... )
    >>> path = bfs.search_features(counts, score="evidence")
    >>> path.attrs["selected"]
    ['x', 'z']
    >>> path["moved"].values[1:].tolist()
    ['y', 'w', 'x', 'z']
    """
    direction = check_choice(direction, "direction", DIRECTIONS)
    score = check_choice(score, "score", tuple(SCORERS))
    if anchor is not None and score != "evidence":
        raise ValueError(f"anchor: only score='evidence' has an anchor, not score={score!r}")
    if (scheme is not None or task_states is not None) and score != "predictive":
        raise ValueError(
            f"scheme, task_states: only score='predictive' takes them, not score={score!r}"
        )
    scorer = SCORERS[score](
        counts, prior=prior, anchor=anchor, scheme=scheme, states=task_states, base=base
    )
    return _walk(scorer, direction)


# ------------------------------------------------------------------------------ the walk
def _walk(scorer: _Scorer, direction: str) -> xr.Dataset:
    features = scorer.features
    backward = direction == "backward"
    current = list(features) if backward else []
    value, value_se = scorer.set_score(current)
    rows = [_row(None, None, np.nan, np.nan, np.nan, value, value_se, current)]
    while current if backward else len(current) < len(features):
        if backward:
            candidates = list(current)
            delta, unc = scorer.importance(current, candidates)
        else:
            candidates = [f for f in features if f not in current]
            pairs = [scorer.importance(_ordered(features, [*current, f]), [f]) for f in candidates]
            delta = np.array([d[0] for d, _ in pairs])
            unc = np.array([u[0] for _, u in pairs])
        # backward removes the least useful feature, forward adds the most useful; ties go
        # to the first in the counts' order (a stable sort)
        order = np.argsort(delta if backward else -delta, kind="stable")
        best = int(order[0])
        moved = candidates[best]
        runner, gap = None, np.nan
        if len(order) > 1:
            runner = candidates[int(order[1])]
            gap = abs(delta[best] - delta[int(order[1])])
        if backward:
            current = [f for f in current if f != moved]
        else:
            current = _ordered(features, [*current, moved])
        change = -delta[best] if backward else delta[best]
        value, value_se = scorer.set_score(current, previous=rows[-1]["score"], change=change)
        rows.append(_row(moved, runner, delta[best], gap, unc[best], value, value_se, current))
    return _dataset(scorer, direction, rows)


def _row(moved, runner, delta, gap, unc, score, score_se, selected) -> dict[str, Any]:
    return {
        "moved": moved,
        "runner_up": runner,
        "delta": float(delta),
        "gap": float(gap),
        "unc": float(unc),
        "score": float(score),
        "score_se": float(score_se),
        "selected": list(selected),
    }


def _ordered(features: list, subset: list) -> list:
    return [f for f in features if f in subset]


def _dataset(scorer: _Scorer, direction: str, rows: list[dict]) -> xr.Dataset:
    features = scorer.features
    steps = np.arange(len(rows))

    def column(key: str, dtype: Any = np.float64) -> np.ndarray:
        return np.array([r[key] for r in rows], dtype=dtype)

    selected = np.array([[f in r["selected"] for f in features] for r in rows], dtype=bool)
    data: dict[str, Any] = {
        "moved": ("step", column("moved", object)),
        "delta": ("step", column("delta")),
        "score": ("step", column("score")),
        "runner_up": ("step", column("runner_up", object)),
        "gap": ("step", column("gap")),
        "selected": (("step", "feature"), selected.reshape(len(rows), len(features))),
    }
    if scorer.uncertainty is not None:
        data[scorer.uncertainty] = ("step", column("unc"))
    if scorer.has_score_se:
        data["score_se"] = ("step", column("score_se"))
    out = xr.Dataset(data, coords={"step": steps, "feature": list(features)})
    attrs: dict[str, Any] = {
        "score": scorer.name,
        "direction": direction,
        "prior": scorer.prior_attr,
        "units": scorer.units,
        **scorer.attrs,
    }
    if scorer.stops:
        delta = column("delta")
        # a removal that leaves the score as it was is taken (on a tie the smaller set wins)
        improves = delta[1:] <= 0 if direction == "backward" else delta[1:] > 0
        fails = np.flatnonzero(~improves)
        stop = int(fails[0]) if fails.size else len(rows) - 1
        out["stopped"] = ("step", steps > stop)
        attrs["stop"] = stop
        attrs["selected"] = list(rows[stop]["selected"])
    out.attrs = attrs
    return out


# ------------------------------------------------------------------------------ scorers
class _Scorer:
    """One score of a search: the importance of moves and the score of a set."""

    name = ""
    stops = False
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
        actions = sparse.coords["action"]
        dummy = xr.DataArray(np.zeros(len(actions)), dims=["action"], coords={"action": actions})
        evidence = METHODS["evidence", "context"]  # the importance's evidence: its α⁰
        a0 = evidence.default_prior if prior is None else prior
        self.a0 = check_prior(a0, dummy, positive=evidence.positive_prior)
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

    def _per_task(self, subset) -> np.ndarray:
        key = frozenset(subset)
        if key not in self._scores:
            sums, n = self.problem.log_predictive(self.problem.feature_index(list(subset)))
            with np.errstate(invalid="ignore", divide="ignore"):
                self._scores[key] = np.where(n > 0, sums / np.where(n > 0, n, 1.0), np.nan)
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


#: Score name → its scorer (a new score is one class and one line here).
SCORERS: dict[str, type[_Scorer]] = {
    "plugin": _Plugin,
    "posterior": _Posterior,
    "evidence": _Evidence,
    "predictive": _Predictive,
}
#: Scores of :func:`search_features`.
SCORES: tuple[str, ...] = tuple(SCORERS)


def _prior_record(prior: Any, default: float) -> Any:
    if prior is None:
        return default
    if np.ndim(prior) == 0 and not isinstance(prior, xr.DataArray):
        return float(prior)
    return np.asarray(prior, dtype=np.float64).tolist()
