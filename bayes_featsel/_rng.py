"""Seeds for compiled kernels, derived from a ``np.random.Generator`` passed from the top.

There is no module-level random state: a caller's seed becomes a Generator through
:func:`bayes_featsel._checks.check_seed`, and the kernels get integer seeds drawn from it.
"""

from __future__ import annotations

import numpy as np

from bayes_featsel._checks import SeedLike, check_seed

__all__ = ["kernel_seed", "make_seeds"]


def kernel_seed(rng: np.random.Generator) -> int:
    """Draw a 63-bit seed for a compiled kernel's own generator from ``rng``."""
    return int(rng.integers(0, 2**63 - 1, dtype=np.int64))


def make_seeds(seed: SeedLike, n: int) -> tuple[np.random.Generator, np.ndarray]:
    """A Generator from ``seed`` (int, Generator or None) and ``n`` per-draw kernel seeds.

    The seeds are uint64, drawn from the Generator (one 64-bit word each, so the first ``k``
    of ``n`` seeds are those of ``make_seeds(seed, k)``); a kernel gives draw ``d`` the
    stream ``bayes_featsel._kernels.rng.stream(seeds[d], d)``, distinct for distinct ``d``
    even if two seeds were equal.
    """
    rng = check_seed(seed, "seed")
    return rng, rng.integers(0, 2**64, size=n, dtype=np.uint64)
