"""Random variates for compiled kernels, one 64-bit stream per (seed, draw) (floor 0).

Generator: xoshiro256** (Blackman & Vigna 2018; period 2²⁵⁶ − 1, passes BigCrush), its state
four ``np.uint64`` words in an array that the functions below update in place.
:func:`stream` derives a state from a (seed, draw) pair by SplitMix64 (Steele, Lea & Flood
2014): key = mix(mix(seed) + draw·γ), γ = 0x9E3779B97F4A7C15 the golden-ratio increment and
mix the SplitMix64 finaliser (a bijection of 64-bit words), then the four words are the
next four SplitMix64 outputs from the key.  For one seed, distinct draws get distinct keys
(γ is odd); two states' output sequences overlap only if one state is within the other's
next few million of a 2²⁵⁶-long cycle, which does not happen in practice.  A draw's
variates so depend only on (seed, draw), not on the thread that computes it nor on how
many threads there are.  Usage inside a ``prange`` over draws::

    for d in prange(n_draws):
        state = stream(seed, d)  # or stream(seeds[d], d) with one seed per draw
        x = gamma(a, state)

Variates: :func:`uniform` in [0, 1) and :func:`uniform_pos` in (0, 1], both on the 53-bit
grid k·2⁻⁵³; :func:`normal` by the 256-layer ziggurat (Marsaglia & Tsang 2000, in the
layout of numpy's ``random_standard_normal``: one 64-bit word for 99 % of variates,
Marsaglia's exponential method in the tail beyond r ≈ 3.654); :func:`gamma` by Marsaglia &
Tsang (2000), with the shortcut Z²/2 at a = 1/2 and the boost U^(1/a) below 1;
:func:`log_gamma`, the log of a Gamma(a) variate, accurate where Gamma(a) itself
underflows (at a = 1e-3 a plain variate is exactly 0 about half of the time).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["gamma", "log_gamma", "next_u64", "normal", "stream", "uniform", "uniform_pos"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


def _ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Layers of the 256-layer normal ziggurat (Marsaglia & Tsang 2000, their ``zigset``).

    Every layer (the base one with the tail beyond r) has area v under f(x) = exp(−x²/2);
    layer i (1 … 255) spans [0, x_i], x_255 = r, x_0 = 0 at the top.  ``wi[i] · 2⁵²`` is its
    width, ``ki[i] / 2⁵²`` the fraction of it inside the layer above (a 52-bit integer below
    ``ki[i]`` lands under the curve for sure), ``fi[i] = f(x_i)``.  The results equal numpy's
    ``ziggurat_constants.h`` to ~1e-13 relative.
    """
    r = 3.6541528853610088
    v = r * math.exp(-0.5 * r * r) + math.sqrt(math.pi / 2.0) * math.erfc(r / math.sqrt(2.0))
    scale = 2.0**52
    ki = np.zeros(256, dtype=np.uint64)
    wi = np.zeros(256)
    fi = np.zeros(256)
    q = v / math.exp(-0.5 * r * r)
    ki[0] = np.uint64(r / q * scale)
    wi[0] = q / scale
    wi[255] = r / scale
    fi[0] = 1.0
    fi[255] = math.exp(-0.5 * r * r)
    x = prev = r
    for i in range(254, 0, -1):
        x = math.sqrt(-2.0 * math.log(v / x + math.exp(-0.5 * x * x)))
        ki[i + 1] = np.uint64(x / prev * scale)
        prev = x
        fi[i] = math.exp(-0.5 * x * x)
        wi[i] = x / scale
    return ki, wi, fi, r


_ZIG_K, _ZIG_W, _ZIG_F, _ZIG_R = _ziggurat_tables()
_ZIG_INV_R = 1.0 / _ZIG_R


@njit(cache=True)
def _mix(z: np.uint64) -> np.uint64:
    """The SplitMix64 finaliser (a bijection of 64-bit words)."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def stream(seed: int, draw: int) -> np.ndarray:
    """The generator state (uint64, 4 words) of draw ``draw`` under ``seed``.

    ``seed`` and ``draw`` are read as 64-bit words (an int64 or a uint64); see the module
    docstring for the derivation.
    """
    key = _mix(_mix(np.uint64(seed)) + np.uint64(draw) * _GOLDEN)
    state = np.empty(4, dtype=np.uint64)
    for i in range(4):
        key = key + _GOLDEN
        state[i] = _mix(key)
    return state


@njit(cache=True)
def next_u64(state: np.ndarray) -> np.uint64:
    """The next 64-bit word of xoshiro256** (``state`` updated in place)."""
    s0 = state[0]
    s1 = state[1]
    s2 = state[2]
    s3 = state[3]
    x = s1 * np.uint64(5)
    x = (x << np.uint64(7)) | (x >> np.uint64(57))
    out = x * np.uint64(9)
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << np.uint64(45)) | (s3 >> np.uint64(19))
    state[0] = s0
    state[1] = s1
    state[2] = s2
    state[3] = s3
    return out


@njit(cache=True)
def uniform(state: np.ndarray) -> float:
    """A uniform double in [0, 1): the top 53 bits of a word, times 2⁻⁵³."""
    return (next_u64(state) >> np.uint64(11)) * _TO_UNIT


@njit(cache=True)
def uniform_pos(state: np.ndarray) -> float:
    """A uniform double in (0, 1] (safe to take the log of)."""
    return ((next_u64(state) >> np.uint64(11)) + np.uint64(1)) * _TO_UNIT


@njit(cache=True)
def normal(state: np.ndarray) -> float:
    """A standard normal variate (256-layer ziggurat).

    One word gives the layer (8 bits), the sign (1 bit) and a 52-bit position; it is
    accepted at once when it lies inside the next layer up (≈ 99 % of the time).  Otherwise
    a wedge test against exp(−x²/2) with one more uniform, or, in the base layer beyond r,
    Marsaglia's tail method x = r + E₁/r, accepted when 2E₂ > (E₁/r)² (E exponential).
    """
    while True:
        word = next_u64(state)
        idx = np.intp(word & np.uint64(0xFF))
        negative = (word >> np.uint64(8)) & np.uint64(1)
        rabs = word >> np.uint64(12)
        x = rabs * _ZIG_W[idx]
        if rabs < _ZIG_K[idx]:
            return -x if negative else x
        if idx == 0:
            while True:
                xx = -_ZIG_INV_R * np.log(uniform_pos(state))
                yy = -np.log(uniform_pos(state))
                if yy + yy > xx * xx:
                    return -(_ZIG_R + xx) if negative else _ZIG_R + xx
        if (_ZIG_F[idx - 1] - _ZIG_F[idx]) * uniform(state) + _ZIG_F[idx] < np.exp(-0.5 * x * x):
            return -x if negative else x


@njit(cache=True)
def _gamma_big(a: float, state: np.ndarray) -> float:
    """Gamma(a) for a ≥ 1 (Marsaglia & Tsang 2000, squeeze then exact log test)."""
    d = a - 1.0 / 3.0
    c = 1.0 / np.sqrt(9.0 * d)
    while True:
        x = normal(state)
        v = 1.0 + c * x
        if v <= 0.0:
            continue
        v = v * v * v
        u = uniform(state)
        if u < 1.0 - 0.0331 * (x * x) * (x * x):
            return d * v
        if np.log(u) < 0.5 * x * x + d * (1.0 - v + np.log(v)):
            return d * v


@njit(cache=True)
def gamma(a: float, state: np.ndarray) -> float:
    """A Gamma(a, 1) variate for a > 0.

    Z²/2 at a = 1/2 (χ²₁/2; the default α⁰ of an empty cell), Marsaglia–Tsang for a ≥ 1,
    and Gamma(a+1) · U^(1/a) below 1 (U in (0, 1]).  For tiny a the boost underflows to
    exactly 0: use :func:`log_gamma` there.
    """
    if a == 0.5:
        z = normal(state)
        return 0.5 * z * z
    if a >= 1.0:
        return _gamma_big(a, state)
    return _gamma_big(a + 1.0, state) * uniform_pos(state) ** (1.0 / a)


@njit(cache=True)
def log_gamma(a: float, state: np.ndarray) -> float:
    """The log of a Gamma(a, 1) variate for a > 0, without underflow for tiny a.

    log Gamma(a+1) + log(U)/a below 1 (U in (0, 1]), 2 log|Z| − log 2 at a = 1/2, and the
    log of a Marsaglia–Tsang variate for a ≥ 1.
    """
    if a == 0.5:
        return 2.0 * np.log(abs(normal(state))) - np.log(2.0)
    if a >= 1.0:
        return np.log(_gamma_big(a, state))
    return np.log(_gamma_big(a + 1.0, state)) + np.log(uniform_pos(state)) / a
