"""Pattern keys of coarse contexts: equal keys, equal moments of I_c (floor 0).

Under model (b) (:mod:`bayes_featsel._kernels.mutual`) the moments of a coarse context's
mutual information depend on its count matrix up to a permutation of its rows (values are
exchangeable) and, with one α⁰ for every action, of its columns; contexts sharing a key share
their moments, which are then computed once.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["pattern_keys"]


#: Bits per count in a context's pattern key, and the most counts a key holds.
_KEY_BITS = 4
_KEY_ENTRIES = 14


@njit(cache=True)
def _pack(rows: np.ndarray, lo: int, r: int, perm: np.ndarray, swap: bool) -> int:
    """Pack the counts of rows lo..lo+r (columns in ``perm`` order) and r into one int64."""
    key = 0
    n_act = rows.shape[1]
    for ii in range(r):
        i = lo + (r - 1 - ii if swap else ii)
        for jj in range(n_act):
            key = (key << _KEY_BITS) | int(rows[i, perm[jj]])
    return (key << 3) | r


@njit(cache=True)
def pattern_keys(rows: np.ndarray, starts: np.ndarray, exchangeable: bool) -> np.ndarray:
    """A key per coarse context such that equal keys have equal moments under model (b).

    A key is the context's count matrix packed into an int64 after permuting its rows (values
    are exchangeable) and, when every action has the same α⁰ (``exchangeable``), its columns:
    permuting values or exchangeable actions does not change the distribution of I_c.  One or
    two rows are put in a canonical order (so that equivalent contexts share a key); more rows
    keep their order (still a valid key, with fewer matches).  A context whose counts are not
    small integers (or too many) gets the key −1 − c of its own.
    """
    n_groups = starts.shape[0] - 1
    n_act = rows.shape[1]
    keys = np.empty(n_groups, dtype=np.int64)
    limit = (1 << _KEY_BITS) - 1
    perm = np.empty(n_act, dtype=np.int64)
    score = np.empty(n_act)
    ident = np.arange(n_act)
    for c in range(n_groups):
        lo = starts[c]
        r = starts[c + 1] - lo
        ok = 0 < r < 8 and r * n_act <= _KEY_ENTRIES
        if ok:
            for i in range(lo, lo + r):
                for a in range(n_act):
                    x = rows[i, a]
                    if not (x >= 0.0 and x <= limit and x == np.floor(x)):
                        ok = False
        if not ok:
            keys[c] = -1 - c
            continue
        best = -1
        for turn in range(2 if r == 2 else 1):
            swap = turn == 1
            if exchangeable:
                # columns in descending lexicographic order of their (row…) entries, by an
                # insertion sort on at most _KEY_ENTRIES columns (no allocation per context)
                for a in range(n_act):
                    s = 0.0
                    for ii in range(r):
                        i = lo + (r - 1 - ii if swap else ii)
                        s = s * (limit + 1) + rows[i, a]
                    score[a] = s
                    perm[a] = a
                for a in range(1, n_act):
                    pa = perm[a]
                    b = a - 1
                    while b >= 0 and score[perm[b]] < score[pa]:
                        perm[b + 1] = perm[b]
                        b -= 1
                    perm[b + 1] = pa
            else:
                perm[:] = ident
            k = _pack(rows, lo, r, perm, swap)
            if best < 0 or k < best:
                best = k
        keys[c] = best
    return keys
