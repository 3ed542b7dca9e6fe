r"""The coherent posterior of Δ_f under model (b) (floor 1: plain arrays in, plain arrays out).

Model (b) (DESIGN §3): within each coarse context c of Φ−f, one Dirichlet over the fine
(value, action) cells, p_c ~ Dir(n_c·· + α⁰) with α⁰ on every cell (K_f·|A| of them,
observed values or not).  Δ_f = Σ_c w_c I_c(A; F), w_c = n_c/N, is then a conditional mutual
information in every draw, so every draw is ≥ 0, and by aggregation the coarse row is
Dir(n_c· + K_f·α⁰), the evidence's prior mass.  Each feature has its own coarse partition, so
the Δ_f of two features are not one joint draw.

The moments are closed forms (:mod:`bayes_featsel._kernels.mutual`); the draws draw each
coarse context's cells once and compute its I_c from that one draw.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable, Sequence

import numpy as np

from bayes_featsel._kernels import tables
from bayes_featsel._kernels.mutual import (
    mutual_information_draws,
    mutual_information_moments,
    new_cache,
)
from bayes_featsel._kernels.patterns import pattern_keys
from bayes_featsel.counts._table import PerFeature

__all__ = ["Partition", "Partitions", "delta_draws", "delta_moments", "partitions"]


class Partition:
    """The observed fine contexts grouped by their coarse context of Φ−f.

    Attributes
    ----------
    rows : np.ndarray
        ``(m, |A|)`` counts of the observed fine contexts, grouped.
    starts : np.ndarray
        ``(G + 1,)`` int64 bounds of the G observed coarse contexts in ``rows``.
    n_values : int
        K_f.
    """

    __slots__ = ("n_values", "rows", "starts")

    def __init__(self, rows: np.ndarray, starts: np.ndarray, n_values: int) -> None:
        self.rows = np.ascontiguousarray(rows, dtype=np.float64)
        self.starts = np.ascontiguousarray(starts, dtype=np.int64)
        self.n_values = int(n_values)

    @property
    def weights(self) -> np.ndarray:
        """w_c = n_c / N of each coarse context."""
        mass = np.add.reduceat(self.rows.sum(axis=1), self.starts[:-1]) if len(self.rows) else (
            np.zeros(0)
        )
        return mass / mass.sum()


class Partitions(PerFeature):
    """One :class:`Partition` per feature, built on access (one at a time in memory).

    The grouping is :func:`bayes_featsel._kernels.tables.leave_out_groups`: coarse contexts
    in row-major order, each group's rows in their own order.
    """

    def _build(self, j: int) -> Partition:
        order, starts = self.groups(j)
        return Partition(self._table.rows[order], starts, self.cardinality(j))


def partitions(table: tables.Table, features: list[Hashable]) -> Partitions:
    """One :class:`Partition` per feature: the table's rows grouped by their Φ−f context.

    ``table`` is what :func:`bayes_featsel.counts._table.prepare` returns; the rows keep
    their order within a group.
    """
    return Partitions(table, features)


#: Lattice caches of the crossed terms, by (K_f, α⁰ of every action): an entry's parameters
#: are its counts plus offsets in α⁰, K_f·α⁰_a and Σα⁰ − α⁰_a.  A few MB each, the most
#: recently used kept.
_CACHES: OrderedDict[tuple, np.ndarray] = OrderedDict()
_CACHES_KEPT = 8


def _cache(n_values: int, a0: np.ndarray, classes: tuple[float, ...]) -> np.ndarray:
    key = (n_values, tuple(float(x) for x in a0))
    if key in _CACHES:
        _CACHES.move_to_end(key)
        return _CACHES[key]
    cache = new_cache(len(classes))
    _CACHES[key] = cache
    while len(_CACHES) > _CACHES_KEPT:
        _CACHES.popitem(last=False)
    return cache


def _classes(a0: np.ndarray) -> tuple[np.ndarray, int]:
    """Actions with equal α⁰ share one lattice cache."""
    values, inverse = np.unique(a0, return_inverse=True)
    return inverse.astype(np.int64), tuple(float(v) for v in values)


def delta_moments(
    parts: Sequence[Partition], a0: np.ndarray, *, variance: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """E[Δ_f] and Var[Δ_f] (nats, nats²) of every feature under model (b).

    E[Δ_f] = Σ_c w_c E[I_c], Var[Δ_f] = Σ_c w_c² Var[I_c] (coarse contexts are independent
    Dirichlets).
    """
    a0 = np.ascontiguousarray(a0, dtype=np.float64)
    cls, values = _classes(a0)
    mean = np.zeros(len(parts))
    var = np.zeros(len(parts))
    for j, part in enumerate(parts):
        w = part.weights
        m, v = _context_moments(part, a0, cls, values, variance)
        mean[j] = w @ m
        var[j] = (w * w) @ v
    return mean, var


def _context_moments(
    part: Partition, a0: np.ndarray, cls: np.ndarray, values: tuple, variance: bool
) -> tuple[np.ndarray, np.ndarray]:
    """E[I_c], Var[I_c] of every coarse context, computed once per distinct count pattern.

    Thin contexts (a few counts each, as in the paper's φ4) repeat the same few patterns up
    to a permutation of values and of equally weighted actions: 19 000 contexts of the φ4
    benchmark hold about a hundred patterns.
    """
    keys = pattern_keys(part.rows, part.starts, len(values) == 1)
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    sizes = np.diff(part.starts)
    lo = part.starts[first]
    index = np.repeat(lo - np.r_[0, np.cumsum(sizes[first])[:-1]], sizes[first]) + np.arange(
        sizes[first].sum()
    )
    rows = part.rows[index]
    starts = np.r_[0, np.cumsum(sizes[first])].astype(np.int64)
    cache = _cache(part.n_values, a0, values) if variance else new_cache(0)
    m, v = mutual_information_moments(rows, starts, part.n_values, a0, cls, cache, variance)
    return m[inverse], v[inverse]


def delta_draws(parts: Sequence[Partition], a0: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Draws (D, F) of Δ_f (nats) under model (b), one kernel pass over every feature.

    Draw d of feature f draws every coarse context's cells once (its K_f values × |A|
    actions) from the stream keyed by ``(seeds[d], d)``, so the draws do not depend on the
    number of threads.
    """
    a0 = np.ascontiguousarray(a0, dtype=np.float64)
    parts = list(parts)  # every feature's groups at once: the kernel draws them all per draw
    rows = np.concatenate([p.rows for p in parts]) if parts else np.zeros((0, len(a0)))
    offsets = np.cumsum([0] + [len(p.rows) for p in parts])
    starts = np.concatenate(
        [p.starts[:-1] + off for p, off in zip(parts, offsets, strict=False)] + [offsets[-1:]]
    ).astype(np.int64)
    sizes = [len(p.starts) - 1 for p in parts]
    values = np.repeat([p.n_values for p in parts], sizes).astype(np.int64)
    feature = np.repeat(np.arange(len(parts)), sizes).astype(np.int64)
    weight = np.concatenate([p.weights for p in parts]) if parts else np.zeros(0)
    return mutual_information_draws(
        np.ascontiguousarray(rows), starts, values, weight, feature, len(parts), a0,
        np.ascontiguousarray(seeds, dtype=np.uint64),
    )
