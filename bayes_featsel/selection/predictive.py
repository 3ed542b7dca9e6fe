r"""Task-level predictive evidence: how well a feature set's action prior predicts a new task.

States of one task share a layout, so they are not independent draws, and the state-level
evidence of :func:`bayes_featsel.feature_importance` grows with every state counted (DESIGN §3:
thousands of nats for every factory feature after 30 tasks).  What matters to an agent is the
log probability that the exploration action it draws from the prior θ of *other* tasks is
optimal in a new one:

.. math::

    \text{score}(t) = \frac{1}{|S_t|} \sum_{s \in S_t} \ln \sum_{a \in \mathrm{opt}(s)}
    \theta_{\phi(s)}(a) \quad \text{(nats)},

with θ the posterior mean (α + α⁰)/Σ(α + α⁰) of the counts of the other tasks (``"loo"``,
leave one task out: totals minus that task's counts, linear in the number of tasks), of the
earlier tasks (``"sequential"``: Algorithm 3's order; the first task has no score), or of all
the counts, scored on tasks that were not counted (``"heldout"``).  Σ over the optimal set is
the chance that an action drawn from θ is optimal (a tie is one state with several optimal
actions, not several states).

Per-state optimal *sets* cannot be recovered from counts when actions tie: a context row
``[1, 1]`` may be one state with a tie or two states with one optimal action each.  So:

- with ``task_states=`` (each task's observations and optimal masks, e.g. from
  :func:`bayes_featsel.multitask.counts_and_states`) the score is exact, ties included;
- from counts alone every counted (state, action) pair is scored as a state of its own, by
  ln θ(a).  This is exact when every state has one optimal action, and below the exact score
  when states tie (ln θ(a) ≤ ln Σ_{a' ∈ opt} θ(a')).  The result's ``attrs["ties"]`` says
  which was computed.

Everything works on the observed contexts only (:class:`~bayes_featsel.SparseCounts`, or dense
counts reduced to theirs): per-task counts of the paper's φ4 over 30 tasks hold 1.4·10⁸ cells
when dense, almost all zero.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_alpha0_kind, check_choice
from bayes_featsel._kernels.keys import comparable, merge, pack_codes
from bayes_featsel._kernels.predictive import fold_posterior
from bayes_featsel._validate import (
    check_labels,
    check_observations,
    check_prior,
)
from bayes_featsel.counts._encode import observation_positions
from bayes_featsel.counts._sparse import SparseCounts, as_sparse
from bayes_featsel.counts._table import DEFAULT_PRIOR, prior_attr

__all__ = ["SCHEMES", "TaskStates", "task_predictive"]

#: Which tasks' counts make the prior θ of a scored task (:func:`task_predictive`).
SCHEMES: tuple[str, ...] = ("loo", "sequential", "heldout")

#: Per-task states: task label → (observations, optimal) of the states counted for that task.
TaskStates = Mapping[Hashable, tuple[xr.DataArray, Any]]


def task_predictive(
    counts: xr.DataArray | SparseCounts,
    features: Hashable | Iterable[Hashable] | None = None,
    *,
    prior: Any = None,
    scheme: str = "loo",
    task_states: TaskStates | None = None,
) -> xr.Dataset:
    r"""Task-level log predictive probability of optimal actions under a feature set's prior.

    For each scored task t, θ is the posterior-mean action prior over ``features`` (the other
    features summed out) from the counts of other tasks, and the task's score is the mean over
    its counted states of :math:`\ln \sum_{a \in \mathrm{opt}(s)} \theta_{\phi(s)}(a)` (nats;
    see the module docstring for the schemes and for ties).

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Count tensor α with a ``task`` dim (one slice per task's policy; at least 2 tasks) for
        ``"loo"`` and ``"sequential"``; any counts (a ``task`` dim is summed out) for
        ``"heldout"``.
    features : hashable or iterable of hashable, optional
        The feature set φ whose prior is scored: a feature name, a list of names (``[]``: no
        feature, one θ for every state), or None for every feature of ``counts``.
    prior : float, array_like or object, optional
        Hyperprior α⁰, > 0: a scalar per cell or pseudo-counts over ``action`` (default 0.5
        per cell, DESIGN §4); a context no other task visited gets the normalised α⁰ (uniform
        for a scalar).  Or any object with a ``table(observations)`` method returning θ per
        state (``(n_states, |A|)``, actions in the order of ``counts``), such as a pooled
        prior: θ then comes from it, ``features`` must be None (the object reads its own)
        and ``scheme`` must be ``"heldout"``, with ``task_states`` of tasks it was not fitted
        on (it has seen every task of its counts, so it cannot leave one out).  Not a θ table (an
        ``(n_states, |A|)`` array holds one task's states; pass the object that makes it).
    scheme : {"loo", "sequential", "heldout"}, default "loo"
        ``"loo"``: θ from every other task (totals minus the task's counts);
        ``"sequential"``: θ from the earlier tasks, in the order of the ``task`` dim (the
        first task's score is NaN); ``"heldout"``: θ from all of ``counts``, scored on the
        tasks of ``task_states``, which were not counted.
    task_states : Mapping, optional
        Task label → ``(observations, optimal)``: the task's observations (``state``,
        ``feature``; value labels in ``attrs["values"]``, as the domain gives them) and its
        optimal-action mask (``state``, ``action``; bool; rows that are all False, such as
        terminal states, are not counted).  Required for ``"heldout"``; for ``"loo"`` and
        ``"sequential"`` one entry per task of ``counts``, each with exactly that task's
        counted total (checked).  Makes the score exact when actions tie.

    Returns
    -------
    xr.Dataset
        Dim ``task`` (the tasks of ``counts``, or of ``task_states`` for ``"heldout"``), variables

        - ``score`` (``task``): the task's mean log predictive probability (nats); NaN for a
          task with no score (the first under ``"sequential"``, or one with no counted
          state);
        - ``n_states`` (``task``): the states scored (from counts alone: the counted
          (state, action) pairs);
        - ``mean``, ``se``: scalars, the mean of the finite scores and its standard error
          (sd with ddof=1 over √(tasks); NaN with fewer than two scores).

        attrs: ``scheme``, ``prior``, ``units`` ("nats"), ``features``, ``ties`` (how tied
        optimal actions were scored).

    Raises
    ------
    ValueError
        For an unknown scheme; ``"loo"``/``"sequential"`` on counts without a ``task`` dim or
        with fewer than 2 tasks; a feature not in ``counts``; ``task_states`` that miss or add
        tasks, lack a feature of ``counts``, or disagree with the counted totals; a prior
        that is not > 0; ``"heldout"`` without ``task_states``; a prior object under ``"loo"`` or
        ``"sequential"`` (the error names ``scheme="heldout"``).
    TypeError
        For counts or states of the wrong kind, or a prior that is neither α⁰ nor a prior
        object (a θ table or a count tensor: an array of two dims or more).

    Examples
    --------
    >>> import bayes_featsel as bfs
    >>> from bayes_featsel.multitask import counts_and_states
    >>> counts, states = counts_and_states(
    ...     bfs.sample_tasks(3, 0, shape=(8, 8), n_components=2), "phi2", task=[0, 1, 2]
    ... )
    >>> out = bfs.task_predictive(counts, bfs.FEATURE_SETS["phi2"], task_states=states)
    >>> out["score"].sizes["task"], out.attrs["ties"].startswith("exact")
    (3, True)
    """
    problem = PredictiveProblem(counts, prior=prior, scheme=scheme, states=task_states)
    if problem.prior_object is not None:
        if features is not None:
            raise ValueError(
                "features: a prior object reads its own features; pass features=None with "
                f"prior={type(problem.prior_object).__name__}"
            )
        index = None
    else:
        index = problem.feature_index(features)
    total, n = problem.log_predictive(index)
    return problem.dataset(total, n, index)


def _check_scheme(scheme: Any) -> str:
    return check_choice(scheme, "scheme", SCHEMES)


class PredictiveProblem:
    """Counts and states prepared once, scored for any feature subset (for searches).

    Parameters
    ----------
    counts, prior, scheme, states
        As in :func:`task_predictive`.

    Notes
    -----
    The counts are held as observed (context, task) entries.  For a subset of the features,
    the entries are keyed by (context over the subset, task) and sorted, and a running sum of
    each context's rows over tasks gives, at a ``searchsorted`` per state, the counts of
    every earlier task (``"sequential"``), of every task (``"heldout"``) and of the state's
    own task: ``"loo"`` is totals minus the own task's counts.  Each state's context is looked
    up once; the task is then searched on one int64 key, group·(T+1) + task.
    """

    def __init__(
        self,
        counts: xr.DataArray | SparseCounts,
        *,
        prior: Any = None,
        scheme: str = "loo",
        states: TaskStates | None = None,
    ):
        self.scheme = _check_scheme(scheme)
        sparse = as_sparse(counts)
        self.has_task = "task" in sparse.dims
        self.features = list(sparse.features)
        self.cardinalities = list(sparse.cardinalities)
        self.actions = list(sparse.coords["action"])
        self.coords = {f: list(sparse.coords[f]) for f in self.features}
        if self.scheme in ("loo", "sequential"):
            if not self.has_task:
                raise ValueError(
                    f"counts has no 'task' dim: scheme={self.scheme!r} scores each task under "
                    "the prior of the other tasks, so it needs per-task counts (e.g. "
                    "policy_counts(..., task=labels) or count_actions(..., task=label)); "
                    "use scheme='heldout' with task_states= to score uncounted tasks"
                )
            if sparse.sizes["task"] < 2:
                raise ValueError(
                    f"counts has {sparse.sizes['task']} task(s): scheme={self.scheme!r} needs "
                    "at least 2 (one to score, one to learn the prior from)"
                )
        self.counted_tasks = list(sparse.coords["task"]) if self.has_task else []
        self.codes = sparse.codes()
        self._columns: np.ndarray | None = None
        self.rows = sparse.rows
        self.entry_task = (
            sparse.task_index() if self.has_task else np.zeros(sparse.n_observed, np.int64)
        )
        self.n_counted_tasks = len(self.counted_tasks) if self.has_task else 1
        self.prior_object = None
        self.a0: np.ndarray | None = None
        if hasattr(prior, "table") and callable(prior.table):
            if self.scheme != "heldout":
                raise ValueError(
                    f"prior: a fitted prior ({type(prior).__name__}) has seen every task of "
                    f"the counts it was fitted on and cannot leave one out, so "
                    f"scheme={self.scheme!r} would score it on tasks it was fitted on; use "
                    "scheme='heldout' with task_states= of tasks it was not fitted on, e.g. "
                    "task_predictive(counts, prior=pooled, scheme='heldout', "
                    "task_states=held) with _, held = counts_and_states(new_tasks, ...) (a "
                    "pooled prior fitted by "
                    "fit='predictive' keeps its own leave-one-task-out score in "
                    "attrs['predictive'])"
                )
            self.prior_object = prior
        else:
            check_alpha0_kind(prior, "prior", fitted_ok=True)
            dummy = xr.DataArray(
                np.zeros(len(self.actions)), dims=["action"], coords={"action": self.actions}
            )
            self.a0 = check_prior(
                DEFAULT_PRIOR if prior is None else prior, dummy, "prior", positive=True
            )
        if self.scheme == "heldout" and states is None:
            raise ValueError(
                "task_states: scheme='heldout' scores tasks that were not counted, so it needs "
                "their states (task label -> (observations, optimal))"
            )
        self.states = None if states is None else self._prepare_states(states)
        if self.states is not None:
            self.task_labels = self.states["labels"]
        else:
            self.task_labels = self.counted_tasks

    # ------------------------------------------------------------------ preparation
    def _prepare_states(self, states: Any) -> dict[str, Any]:
        if not isinstance(states, Mapping):
            raise TypeError(
                "task_states must map task label -> (observations, optimal), got "
                f"{type(states).__name__}"
            )
        labels = check_labels(list(states), "task_states: task labels")
        if self.scheme in ("loo", "sequential"):
            missing = [t for t in self.counted_tasks if t not in labels]
            extra = [t for t in labels if t not in self.counted_tasks]
            if missing or extra:
                raise ValueError(
                    f"task_states must hold exactly the tasks of counts {self.counted_tasks} for "
                    f"scheme={self.scheme!r}: missing {missing}, not in counts {extra}"
                )
            labels = list(self.counted_tasks)  # scored in the counts' task order
        positions, masks, owner, observations = [], [], [], []
        for i, label in enumerate(labels):
            item = states[label]
            if not isinstance(item, tuple | list) or len(item) != 2:
                raise TypeError(
                    f"task_states[{label!r}] must be a pair (observations, optimal), got "
                    f"{type(item).__name__}"
                )
            obs, opt = item
            obs = check_observations(obs, f"task_states[{label!r}] observations")
            mask = self._mask(opt, obs.sizes["state"], label)
            counted = mask.any(axis=1)
            if self.scheme in ("loo", "sequential"):
                own = float(self.rows[self.entry_task == i].sum())
                if float(mask.sum()) != own:
                    raise ValueError(
                        f"task_states[{label!r}] has {int(mask.sum())} optimal (state, action) "
                        f"pairs but counts' task {label!r} holds {own:g}: states must be the "
                        "states counted into that task (the same states=, ties= and policy)"
                    )
            if self.prior_object is None:
                positions.append(self._positions(obs, label)[counted])
            else:
                observations.append(obs.isel(state=np.flatnonzero(counted)))
            masks.append(mask[counted])
            owner.append(np.full(int(counted.sum()), i, dtype=np.int64))
        return {
            "labels": labels,
            "positions": np.concatenate(positions) if positions else None,
            "masks": masks,
            "mask": np.concatenate(masks) if masks else np.zeros((0, len(self.actions)), bool),
            "owner": np.concatenate(owner) if owner else np.zeros(0, np.int64),
            "observations": observations,
        }

    def _mask(self, optimal: Any, n_states: int, label: Hashable) -> np.ndarray:
        name = f"task_states[{label!r}] optimal"
        if isinstance(optimal, xr.DataArray):
            if set(optimal.dims) != {"state", "action"}:
                raise ValueError(f"{name} must have dims ('state', 'action'), got {optimal.dims}")
            optimal = optimal.transpose("state", "action")
            if "action" in optimal.coords:
                theirs = check_labels(optimal.coords["action"].values, f"{name} coord 'action'")
                if sorted(map(repr, theirs)) != sorted(map(repr, self.actions)):
                    raise ValueError(
                        f"{name} has actions {theirs}, the counts have {self.actions}"
                    )
                optimal = optimal.isel(action=[theirs.index(a) for a in self.actions])
            optimal = optimal.values
        arr = np.asarray(optimal)
        if arr.shape != (n_states, len(self.actions)):
            raise ValueError(
                f"{name} must be (n_states, n_actions) = ({n_states}, {len(self.actions)}), "
                f"got shape {arr.shape}"
            )
        if arr.dtype != np.bool_:
            if arr.dtype.kind not in "biu" or not np.isin(arr, (0, 1)).all():
                raise TypeError(f"{name} must be boolean (or 0/1), got dtype {arr.dtype}")
            arr = arr.astype(bool)
        return arr

    def _positions(self, obs: xr.DataArray, label: Hashable) -> np.ndarray:
        """Each state's code of every counts feature, as a position along the counts' dim."""
        return observation_positions(obs, self.coords, name=f"task_states[{label!r}] observations")

    def feature_index(self, features: Hashable | Iterable[Hashable] | None) -> list[int]:
        """Positions of ``features`` among the counts' features (None: all), in dim order."""
        if features is None:
            return list(range(len(self.features)))
        if isinstance(features, str) or not isinstance(features, Iterable):
            features = [features]
        features = list(features)
        unknown = [f for f in features if f not in self.features]
        if unknown:
            raise ValueError(
                f"features: unknown feature(s) {unknown}; counts has features {self.features}"
            )
        if len(set(features)) != len(features):
            raise ValueError(f"features lists a feature more than once: {features}")
        return [j for j, f in enumerate(self.features) if f in features]

    # --------------------------------------------------------------------- scoring
    def _merged(
        self, index: list[int], cards: list[int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The entries summed by (context over the subset, task), sorted by that key.

        Returns each merged entry's context (one sortable scalar, :func:`comparable`), its
        task index and its rows.  When the context and the task fit in one 64-bit word
        together they are sorted as one key; otherwise as key rows (the same order).
        """
        task_bits = max(1, (self.n_counted_tasks - 1).bit_length())
        bits = [max(1, int(k - 1).bit_length()) for k in cards]
        if sum(bits) + task_bits <= 64:  # the key of pack_codes, as one word, then the task
            if self._columns is None:  # each feature's codes contiguous, as uint64
                self._columns = np.ascontiguousarray(self.codes.T, dtype=np.uint64)
            key = self.entry_task.astype(np.uint64)
            low = task_bits
            for j, b in zip(reversed(index), reversed(bits), strict=True):
                key |= self._columns[j] << np.uint64(low)
                low += b
            shift = np.uint64(task_bits)
            merged, rows = merge(key[:, None], self.rows)
            merged = merged[:, 0]
            return merged >> shift, (merged & np.uint64((1 << task_bits) - 1)).astype(
                np.int64
            ), rows
        context = pack_codes(self.codes[:, index], cards)
        keys, rows = merge(_with_task(context, self.entry_task), self.rows)
        return comparable(keys[:, :-1]), keys[:, -1].astype(np.int64), rows

    def log_predictive(self, index: Sequence[int] | None) -> tuple[np.ndarray, np.ndarray]:
        """Per scored task: the sum of the log predictive over its states, and their number.

        ``index`` lists the positions of the feature subset (None with a prior object).
        The first task of ``"sequential"`` gets a NaN sum.
        """
        n_out = len(self.task_labels)
        if self.prior_object is not None:
            return self._object_scores()
        index = list(index)
        cards = [self.cardinalities[j] for j in index]
        # entries keyed by (context over the subset, task), sorted; equal keys merged
        context, task, rows = self._merged(index, cards)
        keys = context  # one entry per (context, task), in their order
        first = np.r_[True, context[1:] != context[:-1]] if len(keys) else np.zeros(0, bool)
        if self.states is None:  # count-only: each counted (state, action) pair is a state
            post = fold_posterior(first, rows, self.a0, self.scheme == "loo")
            theta = post / post.sum(axis=1, keepdims=True)
            per_entry = (rows * np.log(theta)).sum(axis=1)
            sums = np.bincount(task, weights=per_entry, minlength=n_out)
            n = np.bincount(task, weights=rows.sum(axis=1), minlength=n_out)
        else:
            group = np.cumsum(first) - 1
            start = np.flatnonzero(first)
            cum = np.cumsum(rows, axis=0)
            # running sum of each context's rows over tasks, up to and including the entry
            running = cum - (cum[start] - rows[start])[group] if len(keys) else cum
            owner = self.states["owner"]
            # each state's context among the observed ones (once), then (group, task) as one
            # int64 key: group·(T+1) + task, ascending in the entries' order
            wanted = comparable(pack_codes(self.states["positions"][:, index], cards))
            uniq = context[start]
            g = np.searchsorted(uniq, wanted) if len(uniq) else np.zeros(len(wanted), int)
            found = g < len(uniq)
            found[found] = uniq[g[found]] == wanted[found]
            width = self.n_counted_tasks + 1
            code = group * width + task

            def prefix(task: np.ndarray) -> np.ndarray:
                """Rows of each state's context summed over the tasks before ``task``."""
                out = np.zeros((len(owner), rows.shape[1]))
                at = np.searchsorted(code, g * width + task, side="left") - 1
                ok = found & (at >= 0)
                ok[ok] = group[at[ok]] == g[ok]
                out[ok] = running[at[ok]]
                return out

            end = np.full(len(owner), self.n_counted_tasks)  # past every task: the total
            if self.scheme == "heldout":
                fold = prefix(end)
            elif self.scheme == "sequential":
                fold = prefix(owner)
            else:  # totals minus the own task's counts
                fold = np.maximum(prefix(end) - (prefix(owner + 1) - prefix(owner)), 0.0)
            theta = _theta(fold, self.a0)
            per_state = np.log(np.where(self.states["mask"], theta, 0.0).sum(axis=1))
            sums = np.bincount(owner, weights=per_state, minlength=n_out)
            n = np.bincount(owner, minlength=n_out).astype(np.float64)
        if self.scheme == "sequential":
            sums[0] = np.nan
        return sums, n

    def _object_scores(self) -> tuple[np.ndarray, np.ndarray]:
        n_out = len(self.task_labels)
        sums, n = np.zeros(n_out), np.zeros(n_out)
        for i, (obs, mask) in enumerate(
            zip(self.states["observations"], self.states["masks"], strict=True)
        ):
            theta = np.asarray(self.prior_object.table(obs), dtype=np.float64)
            if theta.shape != mask.shape:
                raise ValueError(
                    f"prior.table returned shape {theta.shape} for task "
                    f"{self.task_labels[i]!r}; expected {mask.shape} (states, actions)"
                )
            sums[i] = np.log(np.where(mask, theta, 0.0).sum(axis=1)).sum()
            n[i] = mask.shape[0]
        return sums, n

    def dataset(self, sums: np.ndarray, n: np.ndarray, index: Sequence[int] | None) -> xr.Dataset:
        """The result of :func:`task_predictive` from per-task sums and state counts."""
        with np.errstate(invalid="ignore", divide="ignore"):
            score = np.where(n > 0, sums / np.where(n > 0, n, 1.0), np.nan)
        mean, se = mean_se(score)
        if self.prior_object is not None:
            prior = f"object: {type(self.prior_object).__name__}"
            features: list = []
        else:
            prior = prior_attr(self.a0)
            features = [self.features[j] for j in index]
        out = xr.Dataset(
            {
                "score": ("task", score),
                "n_states": ("task", n.astype(np.int64) if np.all(n == np.round(n)) else n),
                "mean": mean,
                "se": se,
            },
            coords={"task": list(self.task_labels)},
        )
        out["score"].attrs = {"units": "nats", "description": "mean log P(optimal) per state"}
        out.attrs = {
            "scheme": self.scheme,
            "prior": prior,
            "units": "nats",
            "features": features,
            "ties": (
                "exact: per-state optimal sets from states="
                if self.states is not None
                else "count-only: each counted (state, action) pair scored as a state (exact "
                "when every state has one optimal action)"
            ),
        }
        return out


def mean_se(score: np.ndarray) -> tuple[float, float]:
    """Mean of the finite per-task scores and its standard error (NaN below two scores)."""
    finite = score[np.isfinite(score)]
    mean = float(finite.mean()) if finite.size else math.nan
    se = float(finite.std(ddof=1) / np.sqrt(finite.size)) if finite.size >= 2 else math.nan
    return mean, se


# ------------------------------------------------------------------------------ helpers
def _theta(fold: np.ndarray, a0: np.ndarray) -> np.ndarray:
    """Posterior mean (fold + α⁰)/Σ per row; α⁰ > 0, so an empty row gets α⁰/Σα⁰."""
    post = fold + a0
    return post / post.sum(axis=1, keepdims=True)


def _with_task(context: np.ndarray, task: np.ndarray) -> np.ndarray:
    return np.column_stack([context, np.asarray(task, dtype=np.int64).astype(np.uint64)])
