"""Synthetic policies: a few relevant features decide the optimal action."""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence

import numpy as np
import xarray as xr

from bayes_featsel._checks import SeedLike, check_int, check_real, check_seed
from bayes_featsel._docstrings import fill_doc
from bayes_featsel.datasets._draws import (
    _NOISE_TIES_SEED,
    _check_common,
    _draw_codes,
    _labelled,
    _optimal,
)
from bayes_featsel.memory import check_allocation


@fill_doc(noise_ties_seed=_NOISE_TIES_SEED)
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
    {noise_ties_seed}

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
    codes = _draw_codes(rng, cardinalities, n_states)
    idx = [names.index(f) for f in relevant]
    best = codes[:, idx].sum(axis=1) % n_actions if idx else np.zeros(n_states, np.int64)
    optimal = _optimal(best, n_actions, noise, ties, rng)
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
