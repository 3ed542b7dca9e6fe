"""The observed contexts of feature subsets, each built from a neighbouring subset's.

A search moves one feature at a time, so the table of the next set is one grouping away from
the current one: removing a feature merges the rows whose keys agree once its bits are
cleared, adding one splits each row by the feature's value among the counts' entries.
:class:`Subsets` keeps every table in the layout of the full set's keys (a feature outside
the subset has code 0), so that a removal is a hash grouping of the current rows
(:func:`bayes_featsel._kernels.nml.group_ids`, no sort), and it remembers, for every entry
of the counts, its row in the table, so that an addition is a grouping of the entries by
(row, value).  :meth:`Subsets.scratch` builds a table from the counts alone, as a reference.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import NamedTuple

import numpy as np

from bayes_featsel._kernels import nml
from bayes_featsel._kernels.keys import merge, pack_codes, plan_words
from bayes_featsel.counts._sparse import SparseCounts

__all__ = ["SubsetTable", "Subsets"]

#: Tables kept (the current set and its latest neighbours).
KEEP = 8


class SubsetTable(NamedTuple):
    """The observed contexts of one subset."""

    #: uint64 ``(n, W)`` keys in the full set's layout, features outside the subset at 0.
    keys: np.ndarray
    #: float64 ``(n, |A|)`` the counts of each observed context.
    rows: np.ndarray
    #: int64 ``(m,)`` each entry of the counts: its row here.
    ids: np.ndarray


class Subsets:
    """Tables of feature subsets (features by position), each derived from a neighbour's.

    Parameters
    ----------
    counts : SparseCounts
        The counts, without a ``task`` dim.
    """

    def __init__(self, counts: SparseCounts):
        self.cardinalities = list(counts.cardinalities)
        self.word, self.shift, _ = plan_words(self.cardinalities) if self.cardinalities else (
            np.zeros(0, np.int64), np.zeros(0, np.int64), 1
        )
        self.codes = counts.codes().astype(np.int64, copy=False)
        self.rows = counts.rows
        n = self.rows.shape[0]
        keys = counts.keys if self.cardinalities else np.zeros((n, 1), np.uint64)
        full = frozenset(range(len(self.cardinalities)))
        self._tables: OrderedDict[frozenset, SubsetTable] = OrderedDict(
            {full: SubsetTable(keys, self.rows, np.arange(n, dtype=np.int64))}
        )

    # --------------------------------------------------------------------------- masks
    def mask(self, j: int) -> tuple[int, np.uint64]:
        """Feature ``j``'s word and the bits of that word that are not its."""
        bits = max(1, int(self.cardinalities[j] - 1).bit_length())
        own = ((1 << bits) - 1) << int(self.shift[j])
        return int(self.word[j]), np.uint64(~own & 0xFFFF_FFFF_FFFF_FFFF)

    # -------------------------------------------------------------------------- moves
    def removal(self, table: SubsetTable, j: int) -> tuple[np.ndarray, int]:
        """Group the rows of ``table`` by their context without feature ``j``."""
        word, mask = self.mask(j)
        return nml.group_ids(table.keys, word, mask)

    def remove(self, table: SubsetTable, j: int) -> SubsetTable:
        """The table without feature ``j``."""
        gid, n_groups = self.removal(table, j)
        word, mask = self.mask(j)
        keys, rows = nml.collapse(gid, n_groups, table.keys, table.rows, word, mask)
        return SubsetTable(keys, rows, gid[table.ids])

    def addition(self, table: SubsetTable, j: int) -> tuple[np.ndarray, ...]:
        """Split the rows of ``table`` by feature ``j`` (:func:`~nml.split_groups`)."""
        return nml.split_groups(table.ids, self.codes[:, j], self.cardinalities[j], self.rows)

    def add(self, table: SubsetTable, j: int) -> SubsetTable:
        """The table with feature ``j``."""
        rows, owner, value, gid = self.addition(table, j)
        keys = table.keys[owner].copy()
        keys[:, self.word[j]] |= value.astype(np.uint64) << np.uint64(int(self.shift[j]))
        return SubsetTable(keys, rows, gid)

    # ------------------------------------------------------------------------- tables
    def table(self, subset: frozenset) -> SubsetTable:
        """The table of ``subset`` (positions): kept, from a kept neighbour, or from scratch."""
        if subset in self._tables:
            self._tables.move_to_end(subset)
            return self._tables[subset]
        out = None
        for known, table in reversed(self._tables.items()):
            if len(known) == len(subset) + 1 and subset < known:
                out = self.remove(table, next(iter(known - subset)))
                break
            if len(known) + 1 == len(subset) and known < subset:
                out = self.add(table, next(iter(subset - known)))
                break
        if out is None:
            out = self._build(subset)
        self._tables[subset] = out
        while len(self._tables) > KEEP:
            self._tables.popitem(last=False)
        return out

    def _build(self, subset: frozenset) -> SubsetTable:
        codes = np.where(np.isin(np.arange(self.codes.shape[1]), list(subset)), self.codes, 0)
        keys = pack_codes(codes, self.cardinalities) if self.cardinalities else (
            np.zeros((len(self.rows), 1), np.uint64)
        )
        gid, n_groups = nml.group_ids(keys, -1, np.uint64(0))
        keys, rows = nml.collapse(gid, n_groups, keys, self.rows, -1, np.uint64(0))
        return SubsetTable(keys, rows, gid)

    def scratch(self, subset: frozenset) -> np.ndarray:
        """The rows of ``subset``'s observed contexts, summed from the counts (sorted)."""
        index = sorted(subset)
        if not index:
            return self.rows.sum(axis=0, keepdims=True)
        keys = pack_codes(self.codes[:, index], [self.cardinalities[j] for j in index])
        return merge(keys, self.rows)[1]
