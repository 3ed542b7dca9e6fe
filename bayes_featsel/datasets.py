"""Synthetic observations and optimal-action masks shared by docs, tests and benchmarks.

The optimal action of a state depends on a few "relevant" features only, so the ranking a
method should recover is known by construction (as ``xarray_einstats.tutorial`` makes data
that docs and tests share).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int, check_real, check_seed
from bayes_featsel._memory import check_allocation

__all__ = ["synthetic_counts", "synthetic_policy"]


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
    from bayes_featsel.counts import count_actions

    return count_actions(*synthetic_policy(n_states, cardinalities, relevant, **kwargs))
