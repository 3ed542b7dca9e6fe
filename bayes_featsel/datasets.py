"""Synthetic observations and optimal-action masks shared by docs, tests and benchmarks.

The optimal action of a state depends on a few "relevant" features only, so the ranking a
method should recover is known by construction (as ``xarray_einstats.tutorial`` makes data
that docs and tests share).

Besides the general :func:`synthetic_policy`, structural cases in which selection rules are
known to differ, each with its relevant set in ``observations.attrs["relevant"]``:

- :func:`many_valued_distractors` — irrelevant features with many values (the plug-in bias);
- :func:`fresh_noise_distractors` — states visited many times, an irrelevant feature drawn
  afresh at every visit (a state contributes under random values);
- :func:`xor_features` — two features that matter only jointly;
- :func:`identifying_features` — features that together identify the state, the action an
  arbitrary function of it;
- :func:`small_effect` — one relevant feature whose effect is small;
- :func:`plugin_bias` — the pinned case where the plug-in bias decides (seeds
  :data:`PLUGIN_BIAS_SEEDS`).

:data:`STRUCTURAL` maps a name to each, and :func:`structural_counts` counts one.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import SeedLike, check_choice, check_int, check_real, check_seed
from bayes_featsel.memory import check_allocation

__all__ = [
    "PLUGIN_BIAS",
    "PLUGIN_BIAS_SEEDS",
    "STRUCTURAL",
    "fresh_noise_distractors",
    "identifying_features",
    "layered_tasks",
    "many_valued_distractors",
    "plugin_bias",
    "small_effect",
    "structural_counts",
    "synthetic_counts",
    "synthetic_policy",
    "xor_features",
]


def synthetic_policy(
    n_states: int = 2000,
    cardinalities: Mapping[str, int] | None = None,
    relevant: Sequence[str] | None = None,
    *,
    n_actions: int = 4,
    noise: float = 0.1,
    ties: float = 0.1,
    seed: int | np.random.Generator | None = None,
) -> tuple[xr.DataArray, xr.DataArray]:
    """Random observations and an optimal-action mask that depends on ``relevant`` features.

    The optimal action of a state is (Σ of its relevant codes) mod ``n_actions``; with
    probability ``noise`` it is a uniformly random action instead, and with probability
    ``ties`` a second, random action ties with it.

    Parameters
    ----------
    n_states : int
        Number of states.
    cardinalities : Mapping[str, int], optional
        Feature → number of values K_f (default: four features "f0"–"f3" with 3 values).
    relevant : Sequence[str], optional
        Features the optimal action depends on (default: the first two).
    n_actions : int
        Number of actions ``|A|``.
    noise, ties : float
        Probabilities of a random optimal action and of a tied second action.
    seed : int or np.random.Generator, optional
        Randomness.

    Returns
    -------
    observations : xr.DataArray
        (``state``, ``feature``) integer codes with ``attrs["values"]``.
    optimal : xr.DataArray
        Boolean (``state``, ``action``).
    """
    rng = check_seed(seed, "seed")
    n_states = check_int(n_states, "n_states", 0)
    n_actions = check_int(n_actions, "n_actions", 1)
    noise = check_real(noise, "noise", 0.0, 1.0)
    ties = check_real(ties, "ties", 0.0, 1.0)
    if cardinalities is None:
        cardinalities = {f"f{i}": 3 for i in range(4)}
    if not isinstance(cardinalities, Mapping):
        raise TypeError(
            f"cardinalities must map feature -> number of values, "
            f"got {type(cardinalities).__name__}"
        )
    cardinalities = {f: check_int(k, f"cardinalities[{f!r}]", 1) for f, k in cardinalities.items()}
    names = list(cardinalities)
    if relevant is None:
        relevant = names[:2]
    unknown = [f for f in relevant if f not in cardinalities]
    if unknown:
        raise ValueError(f"relevant: unknown features {unknown}; features are {names}")
    check_allocation(
        n_states * (8 * len(names) + n_actions),
        f"synthetic observations and optimal actions of {n_states:,} states",
        "ask for fewer states or actions",
    )
    codes = np.column_stack([rng.integers(0, cardinalities[f], n_states) for f in names])
    idx = [names.index(f) for f in relevant]
    best = codes[:, idx].sum(axis=1) % n_actions if idx else np.zeros(n_states, np.int64)
    random_best = rng.random(n_states) < noise
    best = np.where(random_best, rng.integers(0, n_actions, n_states), best)
    optimal = np.zeros((n_states, n_actions), dtype=bool)
    optimal[np.arange(n_states), best] = True
    tied = rng.random(n_states) < ties
    optimal[np.flatnonzero(tied), rng.integers(0, n_actions, int(tied.sum()))] = True
    actions = [f"a{k}" for k in range(n_actions)]
    observations = xr.DataArray(
        codes,
        dims=("state", "feature"),
        coords={"state": np.arange(n_states), "feature": names},
        attrs={"values": {f: list(range(cardinalities[f])) for f in names}},
    )
    mask = xr.DataArray(
        optimal, dims=("state", "action"), coords={"state": np.arange(n_states), "action": actions}
    )
    return observations, mask


def synthetic_counts(
    n_states: int = 2000,
    cardinalities: Mapping[str, int] | None = None,
    relevant: Sequence[str] | None = None,
    **kwargs,
) -> xr.DataArray:
    """Count tensor α of :func:`synthetic_policy` (Eq. 2); keyword arguments pass through."""
    from bayes_featsel.counts._count import count_actions

    return count_actions(*synthetic_policy(n_states, cardinalities, relevant, **kwargs))


# ------------------------------------------------------------------------ structural cases
def _labelled(
    codes: np.ndarray,
    cardinalities: Mapping[str, int],
    optimal: np.ndarray,
    relevant: Sequence[str],
    case: str,
) -> tuple[xr.DataArray, xr.DataArray]:
    """Observations and mask as :func:`synthetic_policy` returns them, the truth in attrs."""
    names = list(cardinalities)
    n_states, n_actions = optimal.shape
    observations = xr.DataArray(
        codes,
        dims=("state", "feature"),
        coords={"state": np.arange(n_states), "feature": names},
        attrs={
            "values": {f: list(range(cardinalities[f])) for f in names},
            "relevant": list(relevant),
            "case": case,
        },
    )
    mask = xr.DataArray(
        optimal,
        dims=("state", "action"),
        coords={"state": np.arange(n_states), "action": [f"a{k}" for k in range(n_actions)]},
        attrs={"relevant": list(relevant), "case": case},
    )
    return observations, mask


def layered_tasks(
    n_tasks: int,
    n_states: int,
    seed: SeedLike,
    *,
    depths: Sequence[int] = (2, 4, 6),
    n_features: int = 8,
    values: int | Sequence[int] = 3,
    keep: float = 0.6,
    noise: float = 0.1,
    ties: float = 0.1,
    n_actions: int = 4,
    rule_seed: SeedLike = 0,
    prefix: str = "t",
) -> dict[str, tuple[xr.DataArray, xr.DataArray]]:
    """Tasks of one layered policy: per task, random states and their optimal-action masks.

    A policy whose feature sets nest, as a pooled prior's chain does: features f0, f1, …
    (``values`` values each).  The preferred action is a random table over the first
    ``depths[0]`` features, refined over the first ``depths[1]``, and so on: each finer
    context keeps its parent's action with probability ``keep``, else draws its own.  The
    tables come from ``rule_seed`` and are shared by every task; the features past
    ``depths[-1]`` are irrelevant.  Each state's optimal action is the preferred one,
    uniformly random with probability ``noise``, with a tied second action with probability
    ``ties`` (as :func:`synthetic_policy`).

    Parameters
    ----------
    n_tasks, n_states : int
        Tasks, and states drawn uniformly per task.
    seed : int, np.random.Generator or None
        The states, noise and ties.
    depths : sequence of int, default (2, 4, 6)
        Increasing numbers of leading features each level of the policy reads.
    n_features : int, default 8
        Features in all (at least ``depths[-1]``).
    values : int or sequence of int, default 3
        Values of every feature, or of each.
    keep : float, default 0.6
        Probability that a finer context keeps its parent's action, in [0, 1].
    noise, ties : float, default 0.1
        Probabilities in [0, 1], as :func:`synthetic_policy`'s.
    n_actions : int, default 4
        Actions, at least 2.
    rule_seed : int, np.random.Generator or None, default 0
        The policy's tables.
    prefix : str, default "t"
        Task labels are ``f"{prefix}{t}"``.

    Returns
    -------
    dict
        Task label → (observations, optimal) as :func:`synthetic_policy` returns them
        (``attrs["relevant"]``: the first ``depths[-1]`` features).
    """
    n_tasks = check_int(n_tasks, "n_tasks", 0)
    n_states, n_actions, noise, ties = _check_common(n_states, n_actions, noise, ties)
    n_features = check_int(n_features, "n_features", 1)
    depths = [check_int(d, "depths", 1, n_features) for d in depths]
    if not depths or any(b <= a for a, b in zip(depths, depths[1:], strict=False)):
        raise ValueError(f"depths must be increasing and non-empty, got {depths}")
    card = [values] * n_features if isinstance(values, numbers.Integral) else list(values)
    if len(card) != n_features:
        raise ValueError(f"values must give one number per feature ({n_features}), got {card}")
    card = [check_int(k, "values", 1) for k in card]
    keep = check_real(keep, "keep", 0.0, 1.0)
    names = [f"f{i}" for i in range(n_features)]
    rules = check_seed(rule_seed, "rule_seed")
    table = rules.integers(0, n_actions, tuple(card[: depths[0]]))
    for depth in depths[1:]:
        shape = tuple(card[:depth])
        parent = np.broadcast_to(table.reshape(table.shape + (1,) * (depth - table.ndim)), shape)
        table = np.where(rules.random(shape) < keep, parent, rules.integers(0, n_actions, shape))
    rng = check_seed(seed, "seed")
    cardinalities = dict(zip(names, card, strict=True))
    out = {}
    for t in range(n_tasks):
        codes = _draw_codes(rng, cardinalities, n_states)
        optimal = _optimal(table[tuple(codes[:, : depths[-1]].T)], n_actions, noise, ties, rng)
        out[f"{prefix}{t}"] = _labelled(codes, cardinalities, optimal, names[: depths[-1]],
                                        "layered")  # fmt: skip
    return out


def _draw_codes(rng: np.random.Generator, cardinalities: Mapping[str, int], n: int) -> np.ndarray:
    return np.column_stack([rng.integers(0, k, n) for k in cardinalities.values()])


def _optimal(
    best: np.ndarray, n_actions: int, noise: float, ties: float, rng: np.random.Generator
) -> np.ndarray:
    """One optimal action per state, with noise and ties.

    The action is uniformly random with probability ``noise``, and with probability ``ties``
    a second random action ties with it.
    """
    n = best.shape[0]
    best = np.where(rng.random(n) < noise, rng.integers(0, n_actions, n), best)
    optimal = np.zeros((n, n_actions), dtype=bool)
    optimal[np.arange(n), best] = True
    tied = np.flatnonzero(rng.random(n) < ties)
    optimal[tied, rng.integers(0, n_actions, tied.size)] = True
    return optimal


def _check_common(n_states: Any, n_actions: Any, noise: Any, ties: Any, low_actions: int = 2):
    n_states = check_int(n_states, "n_states", 0)
    n_actions = check_int(n_actions, "n_actions", low_actions)
    noise = check_real(noise, "noise", 0.0, 1.0)
    ties = check_real(ties, "ties", 0.0, 1.0)
    return n_states, n_actions, noise, ties


def _table(rng: np.random.Generator, shape: tuple[int, ...], n_actions: int) -> np.ndarray:
    """A random preferred action per relevant context, in which every relevant feature matters.

    Along every axis, each line of the table holds at least two actions: changing any one
    feature changes the action somewhere, whatever the others are.
    """
    while True:
        table = rng.integers(0, n_actions, shape)
        if all((np.ptp(table, axis=ax) > 0).all() for ax in range(len(shape))):
            return table


def many_valued_distractors(
    n_states: int = 2000,
    *,
    n_actions: int = 4,
    noise: float = 0.3,
    ties: float = 0.1,
    seed: SeedLike = None,
) -> tuple[xr.DataArray, xr.DataArray]:
    """Two relevant features of 2 and 3 values, two irrelevant ones of 12 and 20 values.

    The plug-in Δ_f of an irrelevant feature is biased upwards by
    ≈ ``(K_f−1)(|A|−1)|C| / (2N ln 2)`` bits (DESIGN §3), so with little data the paper's
    ω = mean(Δ) rule keeps the many-valued distractors.

    Relevant by construction: ``r0`` (2 values), ``r1`` (3); irrelevant: ``d0`` (12),
    ``d1`` (20).  The preferred action is a random table over (r0, r1) in which both matter
    (drawn from ``seed``); with probability ``noise`` a state's optimal action is uniform
    instead, and with probability ``ties`` a second random action ties with it.

    Parameters
    ----------
    n_states : int, default 2000
        Number of states (independent draws).
    n_actions : int, default 4
        Number of actions ``|A|``.
    noise, ties : float
        Probabilities of a random optimal action and of a tied second action.
    seed : int or np.random.Generator, optional
        Randomness.

    Returns
    -------
    observations, optimal : xr.DataArray
        As :func:`synthetic_policy`; ``observations.attrs["relevant"]`` is ``["r0", "r1"]``.
    """
    rng = check_seed(seed, "seed")
    n_states, n_actions, noise, ties = _check_common(n_states, n_actions, noise, ties)
    card = {"r0": 2, "r1": 3, "d0": 12, "d1": 20}
    codes = _draw_codes(rng, card, n_states)
    table = _table(rng, (2, 3), n_actions)
    optimal = _optimal(table[codes[:, 0], codes[:, 1]], n_actions, noise, ties, rng)
    return _labelled(codes, card, optimal, ["r0", "r1"], "many_valued")


def fresh_noise_distractors(
    n_states: int = 300,
    *,
    visits: int = 10,
    n_actions: int = 4,
    noise: float = 0.3,
    ties: float = 0.1,
    distractor: str = "fresh",
    seed: SeedLike = None,
) -> tuple[xr.DataArray, xr.DataArray]:
    """States visited many times, with irrelevant features drawn afresh at every visit.

    ``n_states`` states each have relevant values (``r0``, ``r1``: 3 values each) and one
    optimal-action set, fixed for the state (the preferred action of a random table over
    (r0, r1), uniformly random with probability ``noise``, a tie with probability
    ``ties``).  Each state is counted ``visits`` times, and at every visit the irrelevant
    features ``d0`` (4 values) and ``d1`` (6 values) take fresh uniformly random values, so a
    state contributes its same optimal actions under random distractor values.  The counts
    are then not independent draws (a state's idiosyncratic action is counted ``visits``
    times), but the distractors carry no information about any of them.

    With ``distractor="static"`` the distractors are drawn once per state instead (like a
    layout feature that identifies states): repeated visits then make them look relevant at
    the state level, the case that task-level criteria exist for.

    Relevant by construction: ``r0``, ``r1``.

    Parameters
    ----------
    n_states : int, default 300
        Number of distinct states.
    visits : int, default 10
        Observations per state (the ``state`` dim of the result has ``n_states·visits``
        rows, one per visit).
    n_actions : int, default 4
        Number of actions.
    noise, ties : float
        Per-state probabilities of a random optimal action and of a tie.
    distractor : {"fresh", "static"}, default "fresh"
        Distractor values drawn at every visit, or once per state.
    seed : int or np.random.Generator, optional
        Randomness.

    Returns
    -------
    observations, optimal : xr.DataArray
        One row per visit; ``observations.attrs["relevant"]`` is ``["r0", "r1"]``.
    """
    rng = check_seed(seed, "seed")
    n_states, n_actions, noise, ties = _check_common(n_states, n_actions, noise, ties)
    visits = check_int(visits, "visits", 1)
    distractor = check_choice(distractor, "distractor", ("fresh", "static"))
    check_allocation(
        n_states * visits * (8 * 4 + n_actions),
        f"{n_states:,} states × {visits} visits",
        "ask for fewer states or visits",
    )
    card = {"r0": 3, "r1": 3, "d0": 4, "d1": 6}
    states = _draw_codes(rng, card, n_states)
    table = _table(rng, (3, 3), n_actions)
    per_state = _optimal(table[states[:, 0], states[:, 1]], n_actions, noise, ties, rng)
    codes = np.repeat(states, visits, axis=0)
    if distractor == "fresh":
        codes[:, 2:] = _draw_codes(rng, {"d0": 4, "d1": 6}, n_states * visits)
    optimal = np.repeat(per_state, visits, axis=0)
    return _labelled(codes, card, optimal, ["r0", "r1"], f"{distractor}_noise")


def xor_features(
    n_states: int = 2000,
    *,
    n_actions: int = 3,
    noise: float = 0.2,
    ties: float = 0.0,
    seed: SeedLike = None,
) -> tuple[xr.DataArray, xr.DataArray]:
    """Two binary features that matter only jointly: the preferred action is ``x XOR y``.

    Each of ``x`` and ``y`` alone says nothing of the action (P(a | x) = P(a) exactly, in
    expectation), so any criterion judging a feature within a set lacking its partner sees
    nothing: a greedy forward search from the empty set stops there, while a backward search
    keeps both.

    Relevant by construction: ``x``, ``y`` (2 values each); irrelevant: ``d0`` (2),
    ``d1`` (3).  The preferred action is action ``x XOR y`` (0 or 1), uniformly random with
    probability ``noise``; a tie with probability ``ties``.

    Parameters
    ----------
    n_states : int, default 2000
        Number of states (independent draws).
    n_actions : int, default 3
        Number of actions (≥ 2).
    noise, ties : float
        Probabilities of a random optimal action and of a tied second action.
    seed : int or np.random.Generator, optional
        Randomness.

    Returns
    -------
    observations, optimal : xr.DataArray
        ``observations.attrs["relevant"]`` is ``["x", "y"]``.
    """
    rng = check_seed(seed, "seed")
    n_states, n_actions, noise, ties = _check_common(n_states, n_actions, noise, ties)
    card = {"x": 2, "y": 2, "d0": 2, "d1": 3}
    codes = _draw_codes(rng, card, n_states)
    optimal = _optimal(codes[:, 0] ^ codes[:, 1], n_actions, noise, ties, rng)
    return _labelled(codes, card, optimal, ["x", "y"], "xor")


def identifying_features(
    n_states: int = 3000,
    *,
    n_actions: int = 4,
    noise: float = 0.1,
    ties: float = 0.1,
    seed: SeedLike = None,
) -> tuple[xr.DataArray, xr.DataArray]:
    """Three features that together identify the state; the action is arbitrary per state.

    ``u`` (4 values), ``v`` (3) and ``w`` (3) together name one of 36 states, and each
    state's preferred action is drawn at random (a table over (u, v, w) in which every
    feature matters): no one feature, nor any two, predicts the action as well as all
    three, and their marginal information is weak, so all three must be kept.

    Relevant by construction: ``u``, ``v``, ``w``; irrelevant: ``d0`` (3 values), ``d1``
    (4).  With probability ``noise`` an observation's optimal action is uniformly random, and
    with probability ``ties`` a second random action ties with it.

    Parameters
    ----------
    n_states : int, default 3000
        Number of observations (states drawn with replacement from the 36 × 12 contexts).
    n_actions : int, default 4
        Number of actions.
    noise, ties : float
        Probabilities of a random optimal action and of a tied second action.
    seed : int or np.random.Generator, optional
        Randomness.

    Returns
    -------
    observations, optimal : xr.DataArray
        ``observations.attrs["relevant"]`` is ``["u", "v", "w"]``.
    """
    rng = check_seed(seed, "seed")
    n_states, n_actions, noise, ties = _check_common(n_states, n_actions, noise, ties)
    card = {"u": 4, "v": 3, "w": 3, "d0": 3, "d1": 4}
    codes = _draw_codes(rng, card, n_states)
    table = _table(rng, (4, 3, 3), n_actions)
    best = table[codes[:, 0], codes[:, 1], codes[:, 2]]
    optimal = _optimal(best, n_actions, noise, ties, rng)
    return _labelled(codes, card, optimal, ["u", "v", "w"], "identifying")


def small_effect(
    n_states: int = 8000,
    *,
    effect: float = 0.2,
    n_actions: int = 4,
    noise: float = 0.2,
    ties: float = 0.1,
    seed: SeedLike = None,
) -> tuple[xr.DataArray, xr.DataArray]:
    """Two strong relevant features and one whose effect is small.

    The preferred action is a random table over (``r0``, ``r1``: 3 values each); where the
    binary ``r2`` is 1, with probability ``effect``, it is another table's action instead (a
    table differing from the first in every context).  So r2 changes the distribution of the
    optimal action by ``effect·(1 − noise)`` in total variation, in half of the states: a
    rule that needs a large effect drops it.

    Relevant by construction: ``r0``, ``r1``, ``r2``; irrelevant: ``d0`` (3 values), ``d1``
    (4).

    Parameters
    ----------
    n_states : int, default 8000
        Number of states (independent draws).
    effect : float, default 0.2
        Probability that r2 = 1 switches the preferred action.
    n_actions : int, default 4
        Number of actions.
    noise, ties : float
        Probabilities of a random optimal action and of a tied second action.
    seed : int or np.random.Generator, optional
        Randomness.

    Returns
    -------
    observations, optimal : xr.DataArray
        ``observations.attrs["relevant"]`` is ``["r0", "r1", "r2"]``.
    """
    rng = check_seed(seed, "seed")
    n_states, n_actions, noise, ties = _check_common(n_states, n_actions, noise, ties)
    effect = check_real(effect, "effect", 0.0, 1.0)
    card = {"r0": 3, "r1": 3, "r2": 2, "d0": 3, "d1": 4}
    codes = _draw_codes(rng, card, n_states)
    first = _table(rng, (3, 3), n_actions)
    other = (first + rng.integers(1, n_actions, first.shape)) % n_actions  # differs everywhere
    best = first[codes[:, 0], codes[:, 1]]
    switch = (codes[:, 2] == 1) & (rng.random(n_states) < effect)
    best = np.where(switch, other[codes[:, 0], codes[:, 1]], best)
    optimal = _optimal(best, n_actions, noise, ties, rng)
    return _labelled(codes, card, optimal, ["r0", "r1", "r2"], "small_effect")


#: Feature cardinalities of :func:`plugin_bias`: 3 relevant features of 2–3 values and 7
#: distractors of 4–5 values (10 features, 5 actions).
PLUGIN_BIAS: dict[str, int] = {
    "r0": 2, "r1": 3, "r2": 3,
    "d0": 4, "d1": 5, "d2": 4, "d3": 5, "d4": 4, "d5": 5, "d6": 4,
}  # fmt: skip

#: The seeds at which :func:`plugin_bias` is measured (``benchmarks/bench_selection.py``).
PLUGIN_BIAS_SEEDS: tuple[int, ...] = tuple(range(20))


def plugin_bias(
    n_states: int = 16_000,
    *,
    noise: float = 0.6,
    ties: float = 0.1,
    seed: SeedLike = 0,
) -> tuple[xr.DataArray, xr.DataArray]:
    """The pinned case where the plug-in bias decides the paper's rule.

    :data:`PLUGIN_BIAS` features: relevant ``r0`` (2 values), ``r1``, ``r2`` (3 each);
    distractors ``d0``–``d6`` (4 or 5 values), 5 actions.  The preferred action is
    ``(r0 + r1 + r2) mod 5`` (every relevant feature matters in every context), uniformly
    random with probability ``noise`` (a modest effect: at the default 0.6 the preferred
    action is optimal in 52 % of states against 20 % by chance), with a tied second action
    with probability ``ties``.  At 16 000 states the full set has 1.15·10⁶ contexts, so
    almost every observed one holds one state, and the plug-in Δ_f of a 4–5-valued
    distractor (whose removal merges more contexts) exceeds that of a relevant feature.

    Over :data:`PLUGIN_BIAS_SEEDS` at 16 000 states (``python
    benchmarks/bench_selection.py`` prints it): the paper's
    ``select_features(rule="mean")`` recovers the relevant set exactly in 0 of 20 seeds; a
    backward evidence search (``search_features(score="evidence")``, α⁰ = 0.5) in 20 of 20.

    Parameters
    ----------
    n_states : int, default 16000
        Number of states (independent draws).
    noise, ties : float
        Probabilities of a random optimal action and of a tied second action.
    seed : int or np.random.Generator, default 0
        Randomness; the pinned seeds are :data:`PLUGIN_BIAS_SEEDS`.

    Returns
    -------
    observations, optimal : xr.DataArray
        ``observations.attrs["relevant"]`` is ``["r0", "r1", "r2"]``.
    """
    obs, mask = synthetic_policy(
        n_states, PLUGIN_BIAS, ["r0", "r1", "r2"], n_actions=5, noise=noise, ties=ties, seed=seed
    )
    for array in (obs, mask):
        array.attrs.update(relevant=["r0", "r1", "r2"], case="plugin_bias")
    return obs, mask


#: Name → structural generator (each returns observations with ``attrs["relevant"]``).
STRUCTURAL: dict[str, Callable[..., tuple[xr.DataArray, xr.DataArray]]] = {
    "many_valued": many_valued_distractors,
    "fresh_noise": fresh_noise_distractors,
    "xor": xor_features,
    "identifying": identifying_features,
    "small_effect": small_effect,
    "plugin_bias": plugin_bias,
}


def structural_counts(name: str, n_states: int | None = None, **kwargs: Any) -> xr.DataArray:
    """Count tensor α of the structural generator ``name`` (a key of :data:`STRUCTURAL`).

    Parameters
    ----------
    name : str
        Which generator.
    n_states : int, optional
        Passed on (each generator's default otherwise).
    **kwargs
        Passed on (``seed``, ``noise``, ...).

    Returns
    -------
    xr.DataArray
        α (Eq. 2); ``attrs["relevant"]`` is the relevant set by construction and
        ``attrs["case"]`` the name.
    """
    from bayes_featsel.counts._count import count_actions

    check_choice(name, "name", tuple(STRUCTURAL))
    if n_states is not None:
        kwargs["n_states"] = n_states
    obs, mask = STRUCTURAL[name](**kwargs)
    counts = count_actions(obs, mask)
    counts.attrs.update(relevant=list(obs.attrs["relevant"]), case=name)
    return counts
