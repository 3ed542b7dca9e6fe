"""Context keys: the feature codes of a context packed into unsigned 64-bit words (floor 0).

Each feature takes ⌈log₂ K_f⌉ bits and never straddles two words, so ∏K_f may pass 2⁶³.
Features fill the words in dim order, an earlier feature in higher bits, so the lexicographic
order of keys (word 0 first) is the row-major order of the dense tensor.  Dense and sparse
counts reduce to tables keyed this way (:class:`bayes_featsel._kernels.tables.Table`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

__all__ = [
    "comparable",
    "find",
    "key_order",
    "merge",
    "pack_codes",
    "plan_words",
    "unpack",
]


def plan_words(cardinalities: Sequence[int]) -> tuple[np.ndarray, np.ndarray, int]:
    """Where each feature's code goes in the packed key.

    Features fill the words in dim order, and within a word an earlier feature takes higher
    bits, so that the lexicographic order of keys (word 0 first) is the row-major order of the
    dense tensor: sparse rows come in the order of the dense array's observed contexts.

    Parameters
    ----------
    cardinalities : sequence of int
        K_f of each feature, in dim order (each ≥ 1).

    Returns
    -------
    (word, shift, n_words)
        ``word[f]`` and ``shift[f]`` (int64 arrays): feature f occupies bits
        ``shift .. shift + bits - 1`` of word ``word[f]``; ``n_words`` ≥ 1.
    """
    bits = []
    for f, k in enumerate(cardinalities):
        b = max(1, int(k - 1).bit_length())
        if b > 64:
            raise ValueError(f"feature {f} has {k} values: more than 2**64 cannot be packed")
        bits.append(b)
    word = np.zeros(len(bits), dtype=np.int64)
    shift = np.zeros(len(bits), dtype=np.int64)
    current, used, members = 0, 0, []
    groups: list[list[int]] = []
    for f, b in enumerate(bits):
        if used + b > 64:
            groups.append(members)
            current, used, members = current + 1, 0, []
        word[f] = current
        members.append(f)
        used += b
    groups.append(members)
    for members in groups:
        low = 0
        for f in reversed(members):  # the last feature of a word takes its lowest bits
            shift[f] = low
            low += bits[f]
    return word, shift, len(groups)


def pack_codes(codes: np.ndarray, cardinalities: Sequence[int]) -> np.ndarray:
    """Pack an ``(n, F)`` code matrix into ``(n, n_words)`` uint64 context keys."""
    codes = np.asarray(codes)
    word, shift, n_words = plan_words(cardinalities)
    keys = np.zeros((codes.shape[0], n_words), dtype=np.uint64)
    for f in range(codes.shape[1]):
        keys[:, word[f]] |= codes[:, f].astype(np.uint64) << np.uint64(shift[f])
    return keys


def unpack(keys: np.ndarray, cardinalities: Sequence[int]) -> np.ndarray:
    """Invert :func:`pack_codes`: ``(n, F)`` int64 codes."""
    word, shift, _ = plan_words(cardinalities)
    # one contiguous row per feature, then a transposed view: writing the columns of a
    # C-order (n, F) array one by one is five times slower
    out = np.empty((len(cardinalities), keys.shape[0]), dtype=np.int64)
    for f, k in enumerate(cardinalities):
        bits = max(1, int(k - 1).bit_length())
        mask = np.uint64((1 << bits) - 1)
        out[f] = (keys[:, word[f]] >> np.uint64(shift[f])) & mask
    return out.T


def key_order(keys: np.ndarray) -> np.ndarray:
    """Stable lexicographic order of key rows (word 0 most significant)."""
    if keys.shape[1] == 1:
        return np.argsort(keys[:, 0], kind="stable")
    return np.lexsort(keys.T[::-1])


def merge(keys: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sort key rows (stable, lexicographic) and add up the rows of equal keys, in order.

    Equal keys' rows are added in their stable sorted order, one after another (as
    ``np.add.reduceat`` adds them), so fractional rows sum the same on every call.
    """
    if keys.shape[0] == 0:
        return keys, rows
    return _merge_sorted(keys, rows, key_order(keys))


@njit(cache=True)
def _merge_sorted(
    keys: np.ndarray, rows: np.ndarray, order: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Walk the keys in ``order``: each new key starts a row, an equal one adds into it."""
    n, n_words = keys.shape
    n_cols = rows.shape[1]
    out_keys = np.empty((n, n_words), dtype=keys.dtype)
    out_rows = np.empty((n, n_cols), dtype=rows.dtype)
    g = -1
    for i in range(n):
        j = order[i]
        new = g < 0
        if not new:
            for w in range(n_words):
                if keys[j, w] != out_keys[g, w]:
                    new = True
                    break
        if new:
            g += 1
            for w in range(n_words):
                out_keys[g, w] = keys[j, w]
            for c in range(n_cols):
                out_rows[g, c] = rows[j, c]
        else:
            for c in range(n_cols):
                out_rows[g, c] += rows[j, c]
    if g + 1 < n:  # release the unused tail
        return out_keys[: g + 1].copy(), out_rows[: g + 1].copy()
    return out_keys, out_rows


def comparable(keys: np.ndarray) -> np.ndarray:
    """Key rows as one sortable scalar each, in the rows' lexicographic order.

    One word is itself (uint64, fast to search); several are viewed as big-endian bytes,
    which compare as the words do, word 0 first.
    """
    keys = np.asarray(keys, dtype=np.uint64)
    if keys.shape[1] == 1:
        return keys[:, 0].copy()
    keys = np.ascontiguousarray(keys.astype(">u8"))
    return keys.view(np.dtype((np.void, 8 * keys.shape[1]))).ravel()


def find(keys: np.ndarray, wanted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each wanted key row sits among sorted distinct ``keys``: ``(at, found)``.

    ``at[i]`` indexes ``keys`` where ``found[i]``; elsewhere it is a valid but wrong index.
    """
    if not len(keys) or not len(wanted):
        return np.zeros(len(wanted), dtype=np.int64), np.zeros(len(wanted), dtype=bool)
    ours, theirs = comparable(keys), comparable(wanted)
    at = np.minimum(np.searchsorted(ours, theirs), len(ours) - 1)
    return at, ours[at] == theirs
