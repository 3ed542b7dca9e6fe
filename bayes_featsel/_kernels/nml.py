r"""Normalized maximum likelihood: the multinomial regret and the grouping of contexts (floor 0).

The regret of a categorical variable with M values over n draws is

.. math::
    C(n, M) = \sum_{h_1 + \dots + h_M = n} \frac{n!}{h_1! \cdots h_M!}
    \prod_{k} \left(\frac{h_k}{n}\right)^{h_k},

the normaliser of the NML distribution (Shtarkov 1987).  Through the generating function
:math:`\sum_h h^h z^h / h! = 1/(1 - W(z))` (W the tree function, W = z e^W) and Lagrange
inversion it is the finite sum of positive terms

.. math::
    C(n, M) = \frac{M\, n!}{n^{n+1}} \sum_{k=0}^{n-1} \binom{M+k}{k}
    \frac{n^{\,n-1-k}}{(n-1-k)!},

exact for any M (qNML needs M = ∏K_f, far past what the recurrence of Kontkanen & Myllymäki
2007 reaches), evaluated here in log space: n terms, each a log-binomial built from
``log1p``-accurate factors.  The tests check it against the definition's sum and against that
recurrence.

The search's local scores (fNML, the likelihood part of qNML) change, when a feature leaves a
set, only in the coarse contexts that merge two or more fine ones; :func:`merged_groups` finds
them by hashing the coarse keys (the fine keys with the feature's bits cleared), with no sort.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["collapse", "group_ids", "log_regret", "merged_groups", "split_groups"]


@njit(cache=True)
def _softplus(x: float) -> float:
    """ln(1 + eˣ) without overflow."""
    if x > 0.0:
        return x + math.log1p(math.exp(-x))
    return math.log1p(math.exp(x))


@njit(cache=True)
def log_regret(n: int, log_m: float) -> float:  # pragma: no cover - compiled
    r"""Ln C(n, M): the multinomial NML regret of n draws over M = exp(log_m) values.

    The terms a_k of the sum have the ratio a_{k+1}/a_k = (M+k+1)/(k+1) · (n−1−k)/n, which
    falls with k: they rise to one peak and then fall geometrically, so the sum stops once a
    term is :data:`_TAIL` nats below the peak and falling (the rest adds less than 1e-20 of it).

    Parameters
    ----------
    n : int
        Number of draws, ≥ 0 (C(0, M) = 1).
    log_m : float
        ln M, M ≥ 1 (C(n, 1) = 1).

    Returns
    -------
    float
        ln C(n, M), in nats.
    """
    if n <= 0 or log_m <= 0.0:
        return 0.0
    log_n = math.log(n)
    top = -np.inf
    acc = 0.0  # Σ exp(t_k − top), rescaled whenever the peak rises
    lbin = 0.0  # ln binom(M+k, k) = Σ_{j≤k} ln(1 + M/j)
    previous = -np.inf
    for k in range(n):
        if k > 0:
            lbin += _softplus(log_m - math.log(k))
        t = lbin + (n - 1 - k) * log_n - math.lgamma(n - k)
        if t > top:
            acc = acc * math.exp(top - t) + 1.0
            top = t
        else:
            acc += math.exp(t - top)
            if t < previous and t < top - _TAIL:
                break
        previous = t
    return log_m + math.lgamma(n + 1.0) - (n + 1.0) * log_n + top + math.log(acc)


#: Nats below the peak at which :func:`log_regret` stops summing (past the peak).
_TAIL = 60.0


@njit(cache=True)
def _mix(h: np.uint64, v: np.uint64) -> np.uint64:  # pragma: no cover - compiled
    h = (h ^ v) * np.uint64(0xBF58476D1CE4E5B9)
    return h ^ (h >> np.uint64(31))


@njit(cache=True)
def group_ids(
    keys: np.ndarray, word: int, mask: np.uint64
) -> tuple[np.ndarray, int]:  # pragma: no cover - compiled
    """Group key rows by their value with ``mask`` applied to word ``word`` (hashing, no sort).

    Parameters
    ----------
    keys : np.ndarray
        uint64 ``(n, W)`` key rows.
    word : int
        The word that ``mask`` clears bits of (-1: none; the keys grouped as they are).
    mask : np.uint64
        Bits kept in that word.

    Returns
    -------
    (gid, n_groups)
        int64 ``(n,)`` group of each row, numbered in order of first appearance.
    """
    n, w = keys.shape
    size = 2
    while size < 2 * n:
        size *= 2
    slot_row = np.full(size, -1, np.int64)
    slot_gid = np.empty(size, np.int64)
    gid = np.empty(n, np.int64)
    mod = np.uint64(size - 1)
    g = 0
    for i in range(n):
        h = np.uint64(0x9E3779B97F4A7C15)
        for k in range(w):
            v = keys[i, k]
            if k == word:
                v = v & mask
            h = _mix(h, v)
        s = np.int64(h & mod)
        while True:
            r = slot_row[s]
            if r < 0:
                slot_row[s] = i
                slot_gid[s] = g
                gid[i] = g
                g += 1
                break
            same = True
            for k in range(w):
                a = keys[i, k]
                b = keys[r, k]
                if k == word:
                    a = a & mask
                    b = b & mask
                if a != b:
                    same = False
                    break
            if same:
                gid[i] = slot_gid[s]
                break
            s = (s + 1) & np.int64(size - 1)
    return gid, g


@njit(cache=True)
def _multi(
    gid: np.ndarray, n_groups: int, rows: np.ndarray, terms: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """The groups of two or more rows: their summed rows, member terms and sizes."""
    n, n_cols = rows.shape
    size = np.zeros(n_groups, np.int64)
    for i in range(n):
        size[gid[i]] += 1
    index = np.full(n_groups, -1, np.int64)
    m = 0
    for g in range(n_groups):
        if size[g] >= 2:
            index[g] = m
            m += 1
    sums = np.zeros((m, n_cols))
    member = np.zeros(m)
    sizes = np.zeros(m, np.int64)
    for i in range(n):
        j = index[gid[i]]
        if j >= 0:
            for c in range(n_cols):
                sums[j, c] += rows[i, c]
            member[j] += terms[i]
            sizes[j] += 1
    return sums, member, sizes


def merged_groups(
    keys: np.ndarray, rows: np.ndarray, terms: np.ndarray, word: int, mask: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """The coarse contexts that merge two or more rows when a feature's bits are cleared.

    Parameters
    ----------
    keys : np.ndarray
        uint64 ``(n, W)`` fine context keys (distinct).
    rows : np.ndarray
        float64 ``(n, |A|)`` their counts.
    terms : np.ndarray
        float64 ``(n,)`` a per-row value to add up within each merged group.
    word, mask : int
        The feature's word, and the bits of that word kept (the feature's cleared).

    Returns
    -------
    (sums, member_terms, n_groups)
        The merged groups' summed rows ``(G, |A|)`` and the sums of their members' ``terms``
        ``(G,)``, and the number of coarse contexts (merged or not).
    """
    gid, n_groups = group_ids(keys, int(word), np.uint64(mask))
    sums, member, _ = _multi(gid, n_groups, rows, terms)
    return sums, member, int(n_groups)


@njit(cache=True)
def collapse(
    gid: np.ndarray, n_groups: int, keys: np.ndarray, rows: np.ndarray, word: int, mask: np.uint64
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """The coarse table of :func:`group_ids`: each group's key (masked) and summed rows.

    Groups come in the order of :func:`group_ids` (first appearance), each row added in
    the order of the rows.
    """
    n, n_words = keys.shape
    n_cols = rows.shape[1]
    out_keys = np.zeros((n_groups, n_words), keys.dtype)
    out_rows = np.zeros((n_groups, n_cols))
    seen = np.zeros(n_groups, np.bool_)
    for i in range(n):
        g = gid[i]
        if not seen[g]:
            seen[g] = True
            for k in range(n_words):
                v = keys[i, k]
                if k == word:
                    v = v & mask
                out_keys[g, k] = v
        for c in range(n_cols):
            out_rows[g, c] += rows[i, c]
    return out_keys, out_rows


def split_groups(
    parent: np.ndarray, codes: np.ndarray, n_values: int, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The fine contexts of adding a feature: entries' rows summed by (parent context, value).

    Parameters
    ----------
    parent : np.ndarray
        int64 ``(n,)`` each entry's context in the smaller set, in ``[0, n_parents)``.
    codes : np.ndarray
        int ``(n,)`` each entry's value of the added feature, in ``[0, n_values)``.
    n_values : int
        K of the added feature.
    rows : np.ndarray
        float64 ``(n, |A|)`` the entries' counts.

    Returns
    -------
    (child_rows, owner, value, gid)
        Each fine context's rows, parent context and value of the feature (in order of first
        appearance), and each entry's fine context.
    """
    parent = np.asarray(parent, dtype=np.int64)
    codes = np.asarray(codes, dtype=np.int64)
    n_parents = int(parent.max()) + 1 if len(parent) else 0
    if n_parents * int(n_values) <= 4 * len(parent) + 64:  # a direct address per pair
        gid, n_groups = _direct_ids(parent * int(n_values) + codes, n_parents * int(n_values))
    else:
        key = (parent * int(n_values) + codes).astype(np.uint64)
        gid, n_groups = group_ids(key[:, None], -1, np.uint64(0))
    out, owner, value = _split(gid, n_groups, parent, codes, rows)
    return out, owner, value, gid


@njit(cache=True)
def _direct_ids(key: np.ndarray, size: int) -> tuple[np.ndarray, int]:  # pragma: no cover
    """Group small integer keys in ``[0, size)`` by direct addressing (first appearance)."""
    slot = np.full(size, -1, np.int64)
    gid = np.empty(len(key), np.int64)
    g = 0
    for i in range(len(key)):
        k = key[i]
        if slot[k] < 0:
            slot[k] = g
            g += 1
        gid[i] = slot[k]
    return gid, g


@njit(cache=True)
def _split(
    gid: np.ndarray, n_groups: int, parent: np.ndarray, codes: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    n, n_cols = rows.shape
    out = np.zeros((n_groups, n_cols))
    owner = np.empty(n_groups, np.int64)
    value = np.empty(n_groups, np.int64)
    for i in range(n):
        g = gid[i]
        owner[g] = parent[i]
        value[g] = codes[i]
        for c in range(n_cols):
            out[g, c] += rows[i, c]
    return out, owner, value
