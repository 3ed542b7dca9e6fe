r"""The contexts of a chain of nested feature sets: each level's observed contexts and parents.

A chain ``[[], L_1, ..., L_{K}]`` of feature sets, coarse to fine (``L_{k-1} ⊂ L_k``), groups
the observed contexts of counts α at every level: a context ``c`` of level ``k`` is a value
of the features ``L_k``, its counts are the named sum of α over the other features, and its
parent is ``c`` projected onto ``L_{k-1}`` (level 0, the empty set, is one root context).
Only observed contexts are ever formed (packed keys, :mod:`bayes_featsel.counts._sparse`), so this
works where the dense tensor does not fit.  Used by :mod:`bayes_featsel.pooled.model`.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from bayes_featsel._kernels.keys import key_order, pack_codes
from bayes_featsel.counts._sparse import SparseCounts

__all__ = ["Hierarchy", "Level", "check_chain", "group_rows"]


def group_rows(keys: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group equal key rows: (unique sorted keys, summed rows, group of each input row).

    ``keys`` is ``(n, n_words)`` uint64 (or any integer matrix); ``rows`` is ``(n, |A|)``.
    """
    n = keys.shape[0]
    if n == 0:
        return keys, rows, np.zeros(0, np.int64)
    order = key_order(keys)
    sk = keys[order]
    change = np.r_[True, np.any(sk[1:] != sk[:-1], axis=1)]
    starts = np.flatnonzero(change)
    inverse = np.empty(n, np.int64)
    inverse[order] = np.cumsum(change) - 1
    return sk[starts], np.add.reduceat(rows[order], starts, axis=0), inverse


def check_chain(chain: object, features: Sequence[Hashable]) -> list[list[Hashable]]:
    """Validate a chain of nested feature sets; return it with the root ``[]`` first.

    Each level is a list of feature names of the counts; each must contain the one before it
    (strictly: two equal levels pool a context with itself).  ``None`` means
    ``[[], features]`` (:func:`~bayes_featsel.pooled_prior` chooses its own default before
    it gets here).  A chain that does not start with ``[]`` gets it prepended (the root,
    whose θ is the domain-wide m).
    """
    if chain is None:
        return [[], list(features)]
    if isinstance(chain, str | bytes) or not isinstance(chain, Sequence):
        raise TypeError(
            f"chain must be a list of feature-name lists (coarse to fine), got {chain!r}"
        )
    levels: list[list[Hashable]] = []
    for i, level in enumerate(chain):
        if isinstance(level, str | bytes) or not isinstance(level, Sequence):
            raise TypeError(
                f"chain[{i}] must be a list of feature names, got {level!r} (a single name "
                "goes in a list: ['PosMM'])"
            )
        names = list(level)
        missing = [f for f in names if f not in features]
        if missing:
            raise ValueError(
                f"chain[{i}] names feature(s) {missing} absent from counts, which has "
                f"{list(features)}"
            )
        if len(set(names)) != len(names):
            raise ValueError(f"chain[{i}] repeats a feature: {names}")
        levels.append(names)
    if not levels:
        raise ValueError("chain is empty: give at least one feature set")
    if levels[0]:
        levels.insert(0, [])
    for i in range(1, len(levels)):
        coarse, fine = set(levels[i - 1]), set(levels[i])
        if not coarse < fine:
            extra = sorted(map(str, coarse - fine))
            raise ValueError(
                f"chain is not nested coarse to fine: level {i - 1} {levels[i - 1]} is not a "
                f"strict subset of level {i} {levels[i]}"
                + (f" (it has {extra} that the finer level lacks)" if extra else "")
            )
    return levels


@dataclass
class Level:
    """The observed contexts of one level of a chain.

    Attributes
    ----------
    features : list
        The level's features, in the counts' dim order.
    counts : SparseCounts
        α summed onto the level's observed contexts (rows in key order).
    parent : np.ndarray
        int64 ``(C,)``: each context's parent among the previous level's contexts (0 at the
        first level: the root).
    of_entry : np.ndarray
        int64 ``(n_entries,)``: the context of each stored entry of the source counts.
    """

    features: list
    counts: SparseCounts
    parent: np.ndarray
    of_entry: np.ndarray

    @property
    def n(self) -> np.ndarray:
        """``(C, |A|)`` counts of each context."""
        return self.counts.rows


class Hierarchy:
    """The levels of a chain over sparse counts (a ``task`` dim, if any, is kept aside).

    Parameters
    ----------
    counts : SparseCounts
        α over some features (with or without a ``task`` dim).
    chain : list of list
        Checked by :func:`check_chain` (root first).

    Attributes
    ----------
    chain : list of list
        The levels' features, root first, each in the counts' dim order.
    levels : list of Level
        One per non-root level, coarse to fine.
    total : np.ndarray
        ``(|A|,)``: the root's counts (α summed over everything).
    rows, task : np.ndarray
        The stored entries' counts ``(n_entries, |A|)`` and task index (None without a task
        dim).
    """

    def __init__(self, counts: SparseCounts, chain: list[list[Hashable]]):
        features = counts.features
        values = dict(zip(features, (counts.coords[f] for f in features), strict=True))
        cards = dict(zip(features, counts.cardinalities, strict=True))
        codes = counts.codes()
        self.rows = counts.rows
        self.task = counts.task_index() if "task" in counts.dims else None
        self.actions = counts.coords["action"]
        self.total = self.rows.sum(axis=0)
        self.chain = [[f for f in features if f in set(level)] for level in chain]
        self.levels: list[Level] = []
        previous = np.zeros(len(self.rows), np.int64)  # every entry in the root context
        for names in self.chain[1:]:
            idx = [features.index(f) for f in names]
            keys = pack_codes(codes[:, idx], [cards[f] for f in names])
            ukeys, urows, inverse = group_rows(keys, self.rows)
            parent = np.zeros(len(ukeys), np.int64)
            parent[inverse] = previous  # every entry of a context has the same parent
            level_counts = SparseCounts._from_parts(
                ukeys, urows, {f: values[f] for f in names}, self.actions, None, {}
            )
            self.levels.append(Level(names, level_counts, parent, inverse))
            previous = inverse

    @property
    def n_actions(self) -> int:
        """``|A|``."""
        return len(self.actions)
