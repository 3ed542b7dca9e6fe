"""One way to turn a seed argument into a ``np.random.Generator`` (no module-level state)."""

from __future__ import annotations

import numbers

import numpy as np

SeedLike = int | np.random.Generator | None


def as_generator(seed: SeedLike, name: str = "seed") -> np.random.Generator:
    """Return a Generator for ``seed``: an int seeds a new one, a Generator is used as is.

    Parameters
    ----------
    seed : int, np.random.Generator or None
        ``None`` draws fresh entropy from the operating system.
    name : str
        Argument name used in error messages.

    Returns
    -------
    np.random.Generator
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        return np.random.default_rng()
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(
            f"{name} must be an int, a numpy.random.Generator or None, got {type(seed).__name__}"
        )
    if seed < 0:
        raise ValueError(f"{name} must be a non-negative int, got {seed}")
    return np.random.default_rng(int(seed))


def kernel_seed(rng: np.random.Generator) -> int:
    """Draw a 63-bit seed for a compiled kernel's own generator from ``rng``."""
    return int(rng.integers(0, 2**63 - 1, dtype=np.int64))
