"""Structural cases in which selection rules are known to differ (relevant sets known)."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import SeedLike, check_choice, check_int, check_real, check_seed
from bayes_featsel._docstrings import fill_doc
from bayes_featsel.datasets._draws import (
    _NOISE_TIES_SEED,
    _case_returns,
    _check_common,
    _draw_codes,
    _labelled,
    _optimal,
    _table,
)
from bayes_featsel.datasets.synthetic import synthetic_policy
from bayes_featsel.memory import check_allocation


@fill_doc(noise_ties_seed=_NOISE_TIES_SEED, returns=_case_returns(["r0", "r1"]))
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
    {noise_ties_seed}

    {returns}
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


@fill_doc(noise_ties_seed=_NOISE_TIES_SEED, returns=_case_returns(["x", "y"]))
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
    {noise_ties_seed}

    {returns}
    """
    rng = check_seed(seed, "seed")
    n_states, n_actions, noise, ties = _check_common(n_states, n_actions, noise, ties)
    card = {"x": 2, "y": 2, "d0": 2, "d1": 3}
    codes = _draw_codes(rng, card, n_states)
    optimal = _optimal(codes[:, 0] ^ codes[:, 1], n_actions, noise, ties, rng)
    return _labelled(codes, card, optimal, ["x", "y"], "xor")


@fill_doc(noise_ties_seed=_NOISE_TIES_SEED, returns=_case_returns(["u", "v", "w"]))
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
    {noise_ties_seed}

    {returns}
    """
    rng = check_seed(seed, "seed")
    n_states, n_actions, noise, ties = _check_common(n_states, n_actions, noise, ties)
    card = {"u": 4, "v": 3, "w": 3, "d0": 3, "d1": 4}
    codes = _draw_codes(rng, card, n_states)
    table = _table(rng, (4, 3, 3), n_actions)
    best = table[codes[:, 0], codes[:, 1], codes[:, 2]]
    optimal = _optimal(best, n_actions, noise, ties, rng)
    return _labelled(codes, card, optimal, ["u", "v", "w"], "identifying")


@fill_doc(noise_ties_seed=_NOISE_TIES_SEED, returns=_case_returns(["r0", "r1", "r2"]))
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
    {noise_ties_seed}

    {returns}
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


#: The copies :func:`redundant_sensors` makes.
COPIES: tuple[str, ...] = ("exact", "relabelled", "agreeing")


@fill_doc(noise_ties_seed=_NOISE_TIES_SEED)
def redundant_sensors(
    n_states: int = 2000,
    *,
    copy: str = "exact",
    agreement: float = 0.95,
    n_actions: int = 4,
    noise: float = 0.3,
    ties: float = 0.1,
    seed: SeedLike = None,
) -> tuple[xr.DataArray, xr.DataArray]:
    """Two sensors that read the same cell: one of them is enough.

    The preferred action is a random table over ``r0`` (3 values) and ``r1`` (4 values) in
    which both matter, uniformly random with probability ``noise``, with a tied second action
    with probability ``ties``.  ``r0_copy`` is a second reading of ``r0``'s cell:

    - ``copy="exact"``: the same code;
    - ``copy="relabelled"``: the same partition under other labels (r0 + s mod 3, with a
      random shift s of 1 or 2, so no value keeps its label);
    - ``copy="agreeing"``: the same code in a share ``agreement`` of the states, another
      value (uniformly) elsewhere: a noisy second sensor, which adds nothing once ``r0`` is
      kept.

    Irrelevant: ``d0`` (3 values), ``d1`` (5).  A minimal sufficient set is ``[r0, r1]``, or
    for an exact or relabelled copy ``[r0_copy, r1]`` as well (the two sets have the same
    contexts); ``observations.attrs["minimal"]`` lists them, in the features' order.  A
    score that is not regular (BDeu, Suzuki 2017) can keep both sensors: the finer
    contexts of the pair differ from those of one sensor only in their prior concentration.

    Parameters
    ----------
    n_states : int, default 2000
        Number of states (independent draws).
    copy : {"exact", "relabelled", "agreeing"}, default "exact"
        What ``r0_copy`` reads.
    agreement : float, default 0.95
        The share of states where an agreeing copy equals ``r0``.
    n_actions : int, default 4
        Number of actions.
    {noise_ties_seed}

    Returns
    -------
    observations, optimal : xr.DataArray
        As :func:`synthetic_policy` returns them; ``attrs["relevant"]`` is ``["r0", "r1"]``,
        ``attrs["minimal"]`` the minimal sufficient sets and ``attrs["case"]``
        ``"<copy>_copy"``.
    """
    rng = check_seed(seed, "seed")
    n_states, n_actions, noise, ties = _check_common(n_states, n_actions, noise, ties)
    copy = check_choice(copy, "copy", COPIES)
    agreement = check_real(agreement, "agreement", 0.0, 1.0)
    card = {"r0": 3, "r0_copy": 3, "r1": 4, "d0": 3, "d1": 5}
    codes = _draw_codes(rng, card, n_states)
    if copy == "exact":
        codes[:, 1] = codes[:, 0]
    elif copy == "relabelled":
        codes[:, 1] = (codes[:, 0] + rng.integers(1, 3)) % 3
    else:
        other = (codes[:, 0] + rng.integers(1, 3, n_states)) % 3
        codes[:, 1] = np.where(rng.random(n_states) < agreement, codes[:, 0], other)
    table = _table(rng, (3, 4), n_actions)
    optimal = _optimal(table[codes[:, 0], codes[:, 2]], n_actions, noise, ties, rng)
    obs, mask = _labelled(codes, card, optimal, ["r0", "r1"], f"{copy}_copy")
    minimal = [["r0", "r1"]] + ([] if copy == "agreeing" else [["r0_copy", "r1"]])
    obs.attrs["minimal"] = minimal
    return obs, mask


#: Feature cardinalities of :func:`plugin_bias`: 3 relevant features of 2–3 values and 7
#: distractors of 4–5 values (10 features, 5 actions).
PLUGIN_BIAS: dict[str, int] = {
    "r0": 2, "r1": 3, "r2": 3,
    "d0": 4, "d1": 5, "d2": 4, "d3": 5, "d4": 4, "d5": 5, "d6": 4,
}  # fmt: skip

#: The seeds at which :func:`plugin_bias` is measured (``benchmarks/bench_selection.py``).
PLUGIN_BIAS_SEEDS: tuple[int, ...] = tuple(range(20))


@fill_doc(returns=_case_returns(["r0", "r1", "r2"]))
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

    {returns}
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
    "exact_copy": partial(redundant_sensors, copy="exact"),
    "relabelled_copy": partial(redundant_sensors, copy="relabelled"),
    "agreeing_copy": partial(redundant_sensors, copy="agreeing"),
}
#: The redundant-sensor cases of :data:`STRUCTURAL` (:func:`redundant_sensors`).
REDUNDANT: tuple[str, ...] = ("exact_copy", "relabelled_copy", "agreeing_copy")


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
        ``attrs["case"]`` the name (``attrs["minimal"]``: the minimal sufficient sets, for
        the redundant-sensor cases).
    """
    from bayes_featsel.counts._count import count_actions

    check_choice(name, "name", tuple(STRUCTURAL))
    if n_states is not None:
        kwargs["n_states"] = n_states
    obs, mask = STRUCTURAL[name](**kwargs)
    counts = count_actions(obs, mask)
    counts.attrs.update(relevant=list(obs.attrs["relevant"]), case=name)
    if "minimal" in obs.attrs:
        counts.attrs["minimal"] = [list(m) for m in obs.attrs["minimal"]]
    return counts
