"""The draws every synthetic dataset shares: codes, tables, optimal masks, labels."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int, check_real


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


#: The ``noise``, ``ties`` and ``seed`` entries of a synthetic case's docstring.
_NOISE_TIES_SEED = """\
noise, ties : float
    Probabilities of a random optimal action and of a tied second action.
seed : int or np.random.Generator, optional
    Randomness."""


def _case_returns(relevant: Sequence[str]) -> str:
    """The Returns section of a structural case's docstring, naming its relevant set.

    Parameters
    ----------
    relevant : sequence of str
        The case's relevant features by construction.

    Returns
    -------
    str
        Docstring text for :func:`~bayes_featsel._docstrings.fill_doc`.
    """
    names = ", ".join(f'"{f}"' for f in relevant)
    return f"""\
Returns
-------
observations, optimal : xr.DataArray
    As :func:`synthetic_policy` returns them; ``observations.attrs["relevant"]`` is
    ``[{names}]``."""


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
