"""The collector's visit buffers: feature codes and optimal masks, grown in budget-checked steps.

Every visit of every policy is one row: its features' integer codes (int64) and its mask of
optimal actions (bool), written into preallocated arrays.  The arrays grow by doubling, and
every growth is first checked by :func:`bayes_featsel.memory.check_allocation` against the
whole of what the collector holds: the buffers at their new size and the value tables of the
features.  A run that cannot fit is refused while it holds about the budget (the last buffers
and, during a growth's copy, the half before), and a run of more episodes than the budget
holds visits is refused at its first visit, since every episode has at least one.
"""

from __future__ import annotations

import numpy as np

from bayes_featsel.memory import check_allocation, memory_budget

#: Rows of the first allocation (when the run's minimum, one visit per episode, is smaller).
FIRST_ROWS = 4096
#: Value-table growth, in bytes, between two budget checks of the tables.
TABLE_CHECK_BYTES = 64 * 1024

_REMEDY = (
    "run fewer episodes, end them sooner with max_steps, or raise the budget "
    "(bayes_featsel.set_memory_budget)"
)


class _Visits:
    """Rows ``(codes, mask)`` of every visit, in arrays whose growth the budget checks."""

    def __init__(self, n_actions: int, minimum: int):
        self.n_actions = n_actions
        self.minimum = minimum  # visits the run has at least: one per episode and policy
        self.n = 0
        self.codes = np.zeros((0, 0), np.int64)
        self.masks = np.zeros((0, n_actions), bool)
        self.table_bytes = 0
        self._table_checked = 0

    @property
    def nbytes(self) -> int:
        """Bytes held: the buffers at their current size and the value tables."""
        return self.codes.nbytes + self.masks.nbytes + self.table_bytes

    def add(self, codes: list[int], mask: np.ndarray) -> np.ndarray:
        """Store one visit (copying its mask) and return the stored mask."""
        if self.n == len(self.masks):
            self._grow(len(codes))
        i = self.n
        self.codes[i] = codes
        self.masks[i] = mask
        self.n = i + 1
        return self.masks[i]

    def charge_tables(self, nbytes: int) -> None:
        """Count ``nbytes`` more of the features' value tables; check every few KiB."""
        self.table_bytes += nbytes
        if self.table_bytes - self._table_checked >= TABLE_CHECK_BYTES:
            self._table_checked = self.table_bytes
            self._check(self.codes.nbytes + self.masks.nbytes + self.table_bytes, len(self.masks))

    def _grow(self, width: int) -> None:
        rows = len(self.masks)
        row_bytes = 8 * width + self.n_actions
        needed = max(rows + 1, self.minimum)
        # double (the first time: room for the minimum), but not past what the budget
        # allows, so that a run which fits is never refused for the doubling's slack
        fits = max(0, memory_budget() - self.table_bytes) // row_bytes
        target = max(needed, min(max(2 * rows, FIRST_ROWS), fits))
        self._check(target * row_bytes + self.table_bytes, target, width)
        codes = np.zeros((target, width), np.int64)
        masks = np.zeros((target, self.n_actions), bool)
        if rows:
            codes[:rows] = self.codes
            masks[:rows] = self.masks
        self.codes, self.masks = codes, masks

    def _check(self, nbytes: int, rows: int, width: int | None = None) -> None:
        width = self.codes.shape[1] if width is None else width
        check_allocation(
            nbytes,
            f"collect_counts' visit buffers for {rows:,} visits ({width} int64 feature codes "
            f"and {self.n_actions} bool mask entries each; the run has at least "
            f"{self.minimum:,}, one per episode of each policy) with {self.table_bytes:,} "
            "bytes of feature value tables",
            _REMEDY,
        )

    def rows(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        """The codes and masks of visits ``start:stop`` (views)."""
        return self.codes[start:stop], self.masks[start:stop]
