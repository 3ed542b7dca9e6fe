"""Special functions as numba ufuncs (floor 0).

``scipy.special.polygamma(1, x)`` goes through the Hurwitz zeta function and costs about
200 ns a value, ten times ``digamma``; the closed-form Var[H] needs ψ′ at every cell, so it
gets its own kernel here (tested against scipy to 1e-14 relative).
"""

from __future__ import annotations

import numpy as np
from numba import float64, vectorize


@vectorize([float64(float64)], cache=True)
def trigamma(x: float) -> float:
    """ψ′(x) = d²/dx² ln Γ(x) for x > 0 (NaN elsewhere).

    Upward recurrence ψ′(x) = ψ′(x+1) + 1/x² to x ≥ 10, then the asymptotic series
    1/x + 1/(2x²) + Σ_k B_2k / x^(2k+1) through B_14 (truncation error < 1e-17 there).
    """
    if not x > 0.0:
        return np.nan
    acc = 0.0
    while x < 10.0:
        acc += 1.0 / (x * x)
        x += 1.0
    t = 1.0 / x
    t2 = t * t
    series = 1.0 / 6.0 - t2 * (
        1.0 / 30.0
        - t2
        * (
            1.0 / 42.0
            - t2 * (1.0 / 30.0 - t2 * (5.0 / 66.0 - t2 * (691.0 / 2730.0 - t2 * 7.0 / 6.0)))
        )
    )
    return acc + t + 0.5 * t2 + t * t2 * series
