r"""Greedy search over feature subsets: backward, forward, and stepwise with restarts.

The paper's Algorithm 2 judges each feature alone, against the full set.  A search judges a
feature within the set it would leave or join, one step at a time, so features that matter
only together (a backward search keeps both) and distractors whose apparent importance is a
small-sample bias of the full set (a backward search removes them one by one, the remaining
contexts filling up) are handled where the one-shot rule fails.

Each step moves the feature whose move is best by the score.  The score of moving f,
``delta``, is always the importance of f in the larger of the two sets (the set before a
backward step, after a forward step), so ``delta > 0`` says f helps.  The scores are those of
:mod:`bayes_featsel.selection.scores`: ``"plugin"``, ``"posterior"`` (Δ_f within the set, no
stopping point: the path is the result), ``"evidence"`` (the BDeu-consistent log Bayes
factor of each move, α⁰ anchored per move or at the counts' full set), ``"predictive"``
(the mean task-level log predictive, counts with a ``task`` dim) and the scores of every set
on its own, ``"bds"``, ``"qnml"`` and ``"fnml"``.

``direction="backward"`` and ``"forward"`` walk from every feature to none, or from none to
every feature; the evidence-like scores stop at the first step at which the best move does
not improve the score (``delta > 0`` for a removal: a removal that leaves the score unchanged
is taken, the smaller set winning a tie; ``delta ≤ 0`` for an addition).  That step is
``attrs["stop"]``, ``stopped`` marks the steps past it, and the path goes on to the end so
that the caller sees the scores there.  With the anchor ``"counts"`` (one log evidence per
set, α⁰·∏_{f∉S} K_f per cell of a set S) the equivalent sample size grows with every feature
the counts hold, so with less data than that the prior dominates the small sets and the
search keeps distractors (``benchmarks/bench_selection.py`` shows it).

A greedy forward search from the empty set cannot see features that matter only jointly
(XOR: each alone says nothing of the action, so adding either one lowers the evidence); a
backward search from the full set, where removing either one loses the joint effect, keeps
both.  But with many features every context of the full set holds one state, every removal
changes a regular score by nothing, and a backward search is blind until enough features
are gone (30 features, 16 000 states: nearly every context a singleton).

``direction="stepwise"`` (scores of every set on its own) is a hill climb with restarts, from
the empty set and from the full set.  Each step takes the best move of the climb's own kind
(additions from the empty set, removals from the full set) while it raises the score (a
removal that leaves it unchanged is taken); when none does, the best move of the other kind
if it raises the score (a floating search: a feature added early may leave, one removed
early may come back); the climb stops when neither does, at a local optimum under single
additions and removals.  The better of the two stops (the smaller set on a tie) is selected,
and the path is its climb; the other's stop is in the attrs.  Moves that tie exactly (no
context merges: every removal from a full set of singleton contexts) go to the removal of
the feature whose marginal score gain, alone against no feature, is smallest (the addition
of the one whose gain is largest); then to the first in the counts' order.

Every stopping score also gives each feature a posterior inclusion probability
(:func:`inclusion`): the weighted share of the sets the search scored that contain it, over
Occam's window of those sets.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.selection.scores import ANCHORS, SCORERS, SCORES, _Scorer

__all__ = [
    "ANCHORS", "DIRECTIONS", "OCCAM_ODDS", "SCORES", "inclusion", "inclusion_orders",
    "search_features",
]  # fmt: skip

#: Search directions.
DIRECTIONS: tuple[str, ...] = ("backward", "forward", "stepwise")
#: Occam's window: a set whose weight is below the best one's by more than these odds is
#: left out of the inclusion probabilities (Madigan & Raftery 1994).
OCCAM_ODDS: float = 20.0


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
    r"""Backward elimination, forward selection or a stepwise climb; the path over ``step``.

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Count tensor α, dense or sparse (a ``task`` dim is summed out, except for
        ``score="predictive"``, which needs one).
    direction : {"backward", "forward", "stepwise"}, default "backward"
        Start from every feature and remove one per step, from none and add one, or climb
        from both ends with additions and removals (scores of every set on its own:
        ``"bds"``, ``"qnml"``, ``"fnml"``, ``"predictive"``; module docstring).
    score : {"plugin", "posterior", "evidence", "predictive", "bds", "qnml", "fnml"}
        What a move is judged by (:mod:`bayes_featsel.selection.scores`), default
        ``"evidence"``.
    prior : float, array_like or object, optional
        α⁰: none for ``"plugin"``, ``"qnml"`` and ``"fnml"`` (passing one is an error), else
        0.5 per cell by default (> 0 for the evidence, BDs, whose equivalent sample size is
        Σα⁰, and the predictive); a prior object (``table(observations)``) for the predictive
        is refused, as it cannot be refitted for each set, and a θ table or a count tensor
        (two dims or more) is a ``TypeError``.
    anchor : {"move", "counts"}, optional
        Where the evidence's α⁰ per cell is anchored (default ``"move"``); evidence only.
    scheme : {"loo", "sequential"}, optional
        The predictive's scheme (default ``"loo"``, see
        :func:`~bayes_featsel.task_predictive`); predictive only.
    task_states : Mapping, optional
        Per-task states for an exact predictive with ties (as in
        :func:`~bayes_featsel.task_predictive`); predictive only.
    base : float, default 2
        Logarithm base of the plug-in and posterior entropies (the other scores are in
        nats).

    Returns
    -------
    xr.Dataset
        Dims ``step`` (0: the starting set; one move per step after it) and ``feature``
        (the counts' features).  Variables:

        - ``moved`` (``step``, object): the feature that left or joined; NaN at step 0
          (xarray stores a missing object as NaN);
        - ``move`` (``step``, object; stepwise only): ``"add"`` or ``"remove"``;
        - ``delta`` (``step``): the moved feature's score in the larger of the two sets (Δ_f,
          log Bayes factor, or predictive gain); ``delta > 0`` says it helps;
        - ``score`` (``step``): the set's score after the step: H(A|Φ) for plugin and
          posterior, the log evidence relative to the starting set (the sum of the moves'
          log Bayes factors) for the evidence, the set's own log score for BDs, qNML and
          fNML, the mean task predictive for the predictive;
        - ``runner_up`` and ``gap`` (``step``): the second-best move and how far behind the
          chosen one it was, in ``delta`` (≥ 0); NaN at step 0 and with a single candidate;
        - ``delta_sd`` (``step``): the posterior sd of Δ_f (``"posterior"``, when
          :func:`~bayes_featsel.feature_importance` gives one);
        - ``delta_se``, ``score_se`` (``step``): standard errors over tasks of the paired
          per-task gain and of the mean score (``"predictive"``);
        - ``selected`` (``step``, ``feature``): the set after each step;
        - ``stopped`` (``step``): True past the stopping point (stopping scores);
        - ``inclusion`` (``feature``): the posterior inclusion probability of each feature
          (:func:`inclusion`; stopping scores).

        attrs: ``score``, ``direction``, ``prior``, ``units``; ``anchor`` (evidence),
        ``scheme`` and ``ties`` (predictive), ``equivalent_sample_size`` (BDs); ``stop``
        (the step whose set is selected) and ``selected`` (that set) for the stopping
        scores, with ``visited`` (sets scored) and ``window`` (sets in Occam's window);
        stepwise: ``start`` (``"empty"`` or ``"full"``, where the selected climb began) and
        ``selected_from_empty``, ``score_from_empty``, ``selected_from_full``,
        ``score_from_full`` (both climbs' stops).

    Raises
    ------
    ValueError
        For an unknown direction, score, anchor or scheme; options given to a score that
        takes none (``anchor`` outside the evidence, ``scheme``/``task_states`` outside the
        predictive); ``"stepwise"`` with a score that is not one of every set; a predictive
        without a ``task`` dim or with fewer than 2 tasks; a prior the score refuses (any
        prior for ``"plugin"``, ``"qnml"``, ``"fnml"``); counts that are not integers for
        ``"qnml"`` and ``"fnml"``.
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
    >>> bfs.search_features(counts, direction="stepwise", score="fnml").attrs["selected"]
    ['x', 'z']
    """
    direction = check_choice(direction, "direction", DIRECTIONS)
    score = check_choice(score, "score", SCORES)
    if anchor is not None and score != "evidence":
        raise ValueError(f"anchor: only score='evidence' has an anchor, not score={score!r}")
    if (scheme is not None or task_states is not None) and score != "predictive":
        raise ValueError(
            f"scheme, task_states: only score='predictive' takes them, not score={score!r}"
        )
    if direction == "stepwise" and not SCORERS[score].absolute:
        absolute = [name for name, s in SCORERS.items() if s.absolute]
        raise ValueError(
            f"direction='stepwise' compares the stops of two climbs, so it needs a score of "
            f"every set on its own ({absolute}), not score={score!r}, whose set scores are "
            "relative to a path"
        )
    scorer = SCORERS[score](
        counts, prior=prior, anchor=anchor, scheme=scheme, states=task_states, base=base
    )
    if direction == "stepwise":
        return stepwise(scorer)
    return walk(scorer, direction)


# ------------------------------------------------------------------------------ the walk
def walk(scorer: _Scorer, direction: str, *, to_stop: bool = False) -> xr.Dataset:
    """The backward or forward path of ``scorer`` (:func:`search_features`).

    The path goes to the end, or with ``to_stop`` (a stopping score) ends at its stop: the
    moves from there are not scored, nor are their sets among the visited ones.
    """
    features = scorer.features
    backward = direction == "backward"
    current = list(features) if backward else []
    value, value_se = scorer.set_score(current)
    rows = [_row(None, None, np.nan, np.nan, np.nan, value, value_se, current)]
    visited = {frozenset(current): scorer.log_weight(value)}
    while current if backward else len(current) < len(features):
        if backward:
            candidates = list(current)
            delta, unc = scorer.importance(current, candidates)
        else:
            candidates = [f for f in features if f not in current]
            pairs = [scorer.importance(_ordered(features, [*current, f]), [f]) for f in candidates]
            delta = np.array([d[0] for d, _ in pairs])
            unc = np.array([u[0] for _, u in pairs])
        for f, d in zip(candidates, delta, strict=True):
            moved = {*current} - {f} if backward else {*current, f}
            after = value + (-d if backward else d)
            visited.setdefault(frozenset(moved), scorer.log_weight(after))
        # backward removes the least useful feature, forward adds the most useful; ties go
        # to the first in the counts' order (a stable sort)
        order = np.argsort(delta if backward else -delta, kind="stable")
        best = int(order[0])
        if to_stop and scorer.stops and not (delta[best] <= 0 if backward else delta[best] > 0):
            break  # the stop: the best move does not improve the score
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
        visited[frozenset(current)] = scorer.log_weight(value)
        rows.append(_row(moved, runner, delta[best], gap, unc[best], value, value_se, current))
    return _dataset(scorer, direction, rows, visited)


def stepwise(scorer: _Scorer) -> xr.Dataset:
    """Hill climbs from the empty and the full set; the better stop (:func:`search_features`)."""
    features = scorer.features
    visited: dict[frozenset, float] = {}
    marginal = {f: scorer.delta_add([], f) for f in features}
    climbs = {start: _climb(scorer, begin, marginal, visited, primary)
              for start, begin, primary in (("empty", [], "add"),
                                            ("full", list(features), "remove"))}  # fmt: skip
    # the better stop; on a tie the smaller set, then the climb from the empty set
    start = max(
        climbs, key=lambda s: (climbs[s][-1]["score"], -len(climbs[s][-1]["selected"]),
                               s == "empty"),
    )  # fmt: skip
    out = _dataset(scorer, "stepwise", climbs[start], visited)
    out.attrs["start"] = start
    for name, rows in climbs.items():
        out.attrs[f"selected_from_{name}"] = list(rows[-1]["selected"])
        out.attrs[f"score_from_{name}"] = float(rows[-1]["score"])
    return out


def _climb(
    scorer: _Scorer, current: list, marginal: dict, visited: dict[frozenset, float], primary: str
) -> list[dict[str, Any]]:
    """One hill climb from ``current``, to a local optimum under additions and removals.

    Moves of the ``primary`` kind while one helps; when none does, the other kind's best if
    it helps; the climb stops when neither does.
    """
    features = scorer.features
    value, value_se = scorer.set_score(current)
    visited[frozenset(current)] = scorer.log_weight(value)
    rows = [_row(None, None, np.nan, np.nan, np.nan, value, value_se, current, move=None)]
    other = "remove" if primary == "add" else "add"
    while True:
        for kind in (primary, other):
            moves = _moves(scorer, current, value, marginal, visited, kind)
            # a removal that leaves the score unchanged is taken (the smaller set wins a tie)
            if moves and (-moves[0][0] > 0 or (kind == "remove" and moves[0][0] == 0)):
                break
        else:
            return rows
        best = moves[0]
        f, delta = best[3], best[4]
        runner, gap = None, np.nan
        if len(moves) > 1:
            runner, gap = moves[1][3], abs(moves[1][0] - best[0])
        if kind == "remove":
            current = [g for g in current if g != f]
        else:
            current = _ordered(features, [*current, f])
        value, value_se = scorer.set_score(current)
        visited[frozenset(current)] = scorer.log_weight(value)
        rows.append(_row(f, runner, delta, gap, np.nan, value, value_se, current, move=kind))


def _moves(
    scorer: _Scorer, current: list, value: float, marginal: dict, visited: dict, kind: str
) -> list[tuple]:
    """The moves of one kind from ``current``, best first: (-gain, tie, position, f, delta).

    Exact ties go to the removal of the feature of least marginal gain, or the addition of
    the one of most, then to the first in the counts' order.
    """
    out = []
    for position, f in enumerate(scorer.features):
        if (f in current) != (kind == "remove"):
            continue
        if kind == "remove":
            delta = scorer.delta_remove(current, f)
            gain, tie, after = -delta, marginal[f], frozenset(current) - {f}
        else:
            delta = scorer.delta_add(current, f)
            gain, tie, after = delta, -marginal[f], frozenset(current) | {f}
        visited.setdefault(after, scorer.log_weight(value + gain))
        out.append((-gain, tie, position, f, delta))
    out.sort(key=lambda m: m[:3])
    return out


def _row(moved, runner, delta, gap, unc, score, score_se, selected, move=False) -> dict[str, Any]:
    out = {
        "moved": moved,
        "runner_up": runner,
        "delta": float(delta),
        "gap": float(gap),
        "unc": float(unc),
        "score": float(score),
        "score_se": float(score_se),
        "selected": list(selected),
    }
    if move is not False:
        out["move"] = move
    return out


def _ordered(features: list, subset: list) -> list:
    return [f for f in features if f in subset]


# ---------------------------------------------------------------------------- inclusion
def inclusion(
    visited: dict[frozenset, float], features: list, *, odds: float = OCCAM_ODDS
) -> tuple[np.ndarray, int]:
    r"""Posterior inclusion probabilities over Occam's window of the sets a search scored.

    Each scored set S has a log weight L(S): its log evidence (the evidence's log marginal
    likelihood relative to the starting set, a visited neighbour's being its parent's plus
    the move's log Bayes factor; the log marginal likelihood of BDs; the log NML
    probability of qNML and fNML; for the predictive the mean task score times the scored
    states, :meth:`~bayes_featsel.selection.scores._Predictive.log_weight`), a uniform prior
    over sets.  Occam's window (Madigan & Raftery 1994) keeps the sets within ``odds`` of the
    best, L(S) ≥ max L − ln(odds), less those that hold a kept strict subset of higher
    weight (the data favour the simpler set, so the larger one is discarded).  The weights
    exp(L) are normalised over the window, and a feature's inclusion is the weight of the
    window's sets that contain it.

    Parameters
    ----------
    visited : dict
        frozenset of features → L (nats).
    features : list
        The features, in the order of the output.
    odds : float, default :data:`OCCAM_ODDS`
        The window's odds against the best set.

    Returns
    -------
    (probabilities, n_window)
        float64 ``(len(features),)`` and the number of sets in the window.
    """
    sets = [s for s, v in visited.items() if np.isfinite(v)]
    if not sets:
        return np.full(len(features), np.nan), 0
    weight = np.array([visited[s] for s in sets])
    top = weight.max()
    kept = [i for i in range(len(sets)) if weight[i] >= top - math.log(odds)]
    window = [
        i for i in kept
        if not any(sets[j] < sets[i] and weight[j] > weight[i] for j in kept)
    ]  # fmt: skip
    w = np.exp(weight[window] - top)
    w /= w.sum()
    member = np.array([[f in sets[i] for f in features] for i in window], dtype=np.float64)
    return w @ member.reshape(len(window), len(features)), len(window)


def inclusion_orders(probabilities: Any, kept: Any) -> np.ndarray:
    """Whether every kept feature's inclusion probability is above every dropped one's.

    Parameters
    ----------
    probabilities : array_like
        Inclusion probabilities, ``(..., feature)``.
    kept : array_like of bool
        The selection, the same shape.

    Returns
    -------
    np.ndarray of bool
        One per leading index (a scalar for 1-D input): True where the smallest kept
        probability is strictly above the largest dropped one, or where every feature, or
        none, is kept.

    Raises
    ------
    ValueError
        For shapes that differ, or a NaN probability.
    """
    p = np.asarray(probabilities, dtype=np.float64)
    k = np.asarray(kept)
    if p.shape != k.shape or p.ndim == 0:
        raise ValueError(
            f"probabilities and kept must have one shape (..., feature), got {p.shape} and "
            f"{k.shape}"
        )
    if k.dtype != np.bool_:
        raise TypeError(f"kept must be boolean, got dtype {k.dtype}")
    if np.isnan(p).any():
        raise ValueError("probabilities: NaN (a rule without a search has no inclusion)")
    low = np.where(k, p, np.inf).min(axis=-1)
    high = np.where(k, -np.inf, p).max(axis=-1)
    return low > high


# ------------------------------------------------------------------------------ the path
def _dataset(
    scorer: _Scorer, direction: str, rows: list[dict], visited: dict[frozenset, float]
) -> xr.Dataset:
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
    if "move" in rows[0]:
        data["move"] = ("step", column("move", object))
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
        if direction == "stepwise":  # a climb ends at its stop
            stop = len(rows) - 1
        else:
            delta = column("delta")
            # a removal that leaves the score as it was is taken (on a tie the smaller set wins)
            improves = delta[1:] <= 0 if direction == "backward" else delta[1:] > 0
            fails = np.flatnonzero(~improves)
            stop = int(fails[0]) if fails.size else len(rows) - 1
        out["stopped"] = ("step", steps > stop)
        attrs["stop"] = stop
        attrs["selected"] = list(rows[stop]["selected"])
        probability, n_window = inclusion(visited, list(features))
        out["inclusion"] = ("feature", probability)
        out["inclusion"].attrs = {
            "description": "posterior inclusion probability: the weight of the sets in "
            "Occam's window that contain the feature",
            "odds": OCCAM_ODDS,
        }
        attrs["visited"] = len(visited)
        attrs["window"] = n_window
    out.attrs = attrs
    return out
