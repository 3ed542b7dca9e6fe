"""What the entropy and selection modules share (floor 1).

DESIGN §4's defaults (the posterior models, α⁰ = 0.5 per cell), the step from a labelled
count tensor to the plain observed-context table the kernels work on, and the records of a
result's prior and units in its attrs.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import Interval, check_alpha0_kind, check_int, refuse_unused
from bayes_featsel._kernels import tables
from bayes_featsel._kernels.keys import find, merge, pack_codes, unpack
from bayes_featsel._validate import (
    MAX_TOTAL_COUNT,
    action_last,
    check_counts,
    check_prior,
    check_total,
    dim_labels,
)
from bayes_featsel.counts._count import sum_out
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.memory import check_allocation

#: Posterior models of the entropies (DESIGN §3).
MODELS = ("context", "joint")

#: α⁰ per cell of the posterior and evidence methods when ``prior=None`` (DESIGN §4).
DEFAULT_PRIOR = 0.5


def check_base(base: Any) -> float:
    """Check a logarithm base (> 0, != 1) and return ln(base)."""
    positive = Interval("real", 0.0, None, closed="neither")
    if not positive.kind_ok(base):
        raise TypeError(f"base must be a number, got {type(base).__name__}")
    if not positive.contains(base) or base == 1:
        raise ValueError(f"base must be a positive number other than 1, got {base!r}")
    return float(np.log(float(base)))


def check_prior_use(
    prior: Any, method: str, choose: str = "method='posterior'", *, default: float | None
) -> None:
    """Check what needs no counts: ``prior`` is α⁰ by kind, and the method uses one.

    Parameters
    ----------
    prior : Any
        The ``prior`` argument (None: the method's default).
    method : str
        The method (or score) it goes with, for the messages.
    choose : str, default "method='posterior'"
        The alternative a refusal names.
    default : float or None
        The method's default α⁰ per cell, from its registry entry; None: the method takes
        no prior (the plug-in).

    Raises
    ------
    TypeError
        For a θ table, a count tensor or a fitted prior
        (:func:`~bayes_featsel._checks.check_alpha0_kind`).
    ValueError
        For a prior with the plug-in method, which would have no effect.
    """
    check_alpha0_kind(prior, "prior")
    if default is None:
        why = "the plug-in method uses no prior (Eq. 5 with α⁰ = 0)"
        if method != "plugin":
            why = f"method={method!r} uses no prior"
        refuse_unused(prior, "prior", why, f"pass prior=None or choose {choose}")


def resolve_prior(
    prior: Any,
    counts: xr.DataArray,
    method: str,
    table: tables.Table | None = None,
    *,
    default: float | None,
    positive: bool = False,
) -> np.ndarray | None:
    """Apply the method's default prior, as its registry entry gives it (DESIGN §4).

    ``default`` is the entry's α⁰ per cell for ``prior=None`` (None: the method takes no
    prior, and α⁰ is None); ``positive``: the method needs α⁰ > 0 (the evidence).  The
    prior is checked by :func:`check_prior_use` first, then its values by
    :func:`~bayes_featsel._validate.check_prior`.  With ``table`` (the counts' observed
    contexts), the posterior's whole mass, counts plus α⁰ over every context
    (N + K_Φ·Σα⁰, the joint model's total, which bounds every Dirichlet the methods use),
    must stay below :data:`MAX_TOTAL_COUNT`.
    """
    check_prior_use(prior, method, default=default)
    if default is None:
        return None
    if prior is None:
        prior = default
    if isinstance(counts, SparseCounts):
        # only the action labels matter to the prior; the per-context Dirichlets of sparse
        # counts each hold n_i + Σα⁰ (below the bound, as the total is), and the joint model
        # over every cell, which the whole-table bound is for, is refused for them
        actions = counts.coords["action"]
        counts = xr.DataArray(np.zeros(len(actions)), dims=["action"], coords={"action": actions})
        table = None
    a0 = check_prior(prior, counts, positive=positive)
    if table is not None:
        mass = float(table.rows.sum()) + table.n_contexts * float(a0.sum())
        if not mass < MAX_TOTAL_COUNT:
            raise ValueError(
                f"prior: counts plus the prior over all {table.n_contexts} contexts "
                f"(N + K_Φ·Σα⁰ = {mass:.6g}) are not below MAX_TOTAL_COUNT = 2**53 "
                f"(≈ {MAX_TOTAL_COUNT:.4g}), where float64 stops counting exactly; use a "
                "smaller prior"
            )
    return a0


def check_joint_draws(shape: tuple[int, ...]) -> None:
    """Refuse the joint model's draws when their dense work arrays pass the memory budget.

    Each draw holds about six arrays of the dense table's size (β, its Gamma variates and
    their logs, masks), whereas the per-context model works on observed contexts only.
    """
    cells = math.prod(shape)
    check_allocation(
        6 * 8 * cells,
        f"posterior draws of the joint model over dense tables of shape {shape} "
        f"({cells:,} cells, about 6 float64 arrays of that size)",
        "use model='context' (its draws work on the observed contexts only), or fewer "
        "features (bayes_featsel.keep)",
    )


def prior_attr(a0: np.ndarray | None) -> Any:
    """A netCDF-friendly record of α⁰ for attrs: a float when uniform, else a list."""
    if a0 is None:
        return "none"
    if np.all(a0 == a0[0]):
        return float(a0[0])
    return a0.tolist()


@dataclass(frozen=True, eq=False)
class ContextTable:
    """The one context table that dense and sparse counts both reduce to.

    Attributes
    ----------
    labels : dict
        Feature → value labels, in dim order.
    actions : list
        Action labels.
    table : tables.Table
        The observed contexts: packed keys (ascending, the dense row-major order), rows of
        action counts, K_Φ and the cardinalities.
    counts : xr.DataArray or SparseCounts or None
        The validated counts the table was reduced from (``task`` summed out; dense ones
        with ``action`` last); None for a table made by :meth:`keep`.
    """

    labels: dict[Hashable, list]
    actions: list
    table: tables.Table
    counts: xr.DataArray | SparseCounts | None = None

    @property
    def features(self) -> list[Hashable]:
        """The feature dims, in order."""
        return list(self.labels)

    @property
    def sparse(self) -> bool:
        """Whether the table was reduced from sparse counts (False for a kept table)."""
        return isinstance(self.counts, SparseCounts)

    @property
    def rows(self) -> np.ndarray:
        """``(m, |A|)`` counts of the observed contexts."""
        return self.table.rows

    def lookup(self, positions: np.ndarray) -> np.ndarray:
        """The count rows of contexts given as ``(n, F)`` positions (zeros where unobserved)."""
        out = np.zeros((positions.shape[0], len(self.actions)))
        wanted = pack_codes(positions, self.table.cardinalities)
        at, found = find(self.table.keys, wanted)
        out[found] = self.table.rows[at[found]]
        return out

    def add_task(
        self, counts: xr.DataArray | SparseCounts, tasks: SparseCounts, task: Hashable
    ) -> ContextTable:
        """The table of ``counts``: this table's plus the contexts of one task of ``tasks``.

        ``counts`` must be this table's counts with task ``task`` of the per-task counts
        ``tasks`` added (as the online selector adds each task).  Dense counts are then not
        scanned again for their observed contexts: the task's rows are merged into the
        table, each after the rows already there, as the dense tensor adds them.  Sparse
        counts are their own table.
        """
        if isinstance(counts, SparseCounts):
            return as_table(counts, checked=True)
        index = tasks.coords["task"].index(task)
        own = tasks.keys[:, -1] == np.uint64(index)
        keys, rows = merge(
            np.concatenate([self.table.keys, tasks.keys[own, :-1]]),
            np.concatenate([self.table.rows, tasks.rows[own]]),
        )
        table = tables.Table(keys, rows, self.table.n_contexts, self.table.cardinalities)
        return ContextTable(self.labels, self.actions, table, action_last(counts))

    def keep(self, features: Sequence[Hashable]) -> ContextTable:
        """The table of ``features`` only (others summed out), as :func:`keep` gives it.

        Rows of equal coarse contexts are added in the table's (row-major) order, as sparse
        counts sum; dense counts sum by numpy, which agrees bit for bit when every count is
        a whole number (each partial sum is then exact below 2**53), and is used otherwise.
        """
        features = set(features)
        drop = [f for f in self.labels if f not in features]
        if not drop:
            return self
        rows = self.table.rows
        if isinstance(self.counts, xr.DataArray) and not np.array_equal(rows, np.trunc(rows)):
            return as_table(sum_out(self.counts, drop), checked=True)
        index = [j for j, f in enumerate(self.labels) if f not in drop]
        cards = tuple(self.table.cardinalities[j] for j in index)
        codes = unpack(self.table.keys, self.table.cardinalities)[:, index]
        keys, rows = merge(pack_codes(codes, cards), rows)
        sub = tables.Table(keys, rows, math.prod(cards), cards)
        labels = {f: self.labels[f] for f in self.labels if f not in drop}
        return ContextTable(labels, self.actions, sub)


def as_table(counts: xr.DataArray | SparseCounts, *, checked: bool = False) -> ContextTable:
    """Validate counts (unless ``checked``), sum out ``task`` and reduce to their contexts.

    Parameters
    ----------
    counts : xr.DataArray or SparseCounts
        Count tensor α, dense or sparse.
    checked : bool
        The counts were validated already (by :func:`~bayes_featsel._validate.check_counts`
        or as sparse counts), so they are only reduced.
    """
    if isinstance(counts, SparseCounts):
        if "task" in counts.dims:
            counts = counts.sum("task")
        if not checked:
            check_total(counts.rows)
        coords = counts.coords
        actions = coords.pop("action")
        table = tables.Table(
            counts.keys, counts.rows, counts.n_contexts, tuple(counts.cardinalities)
        )
        return ContextTable(coords, actions, table, counts)
    counts = action_last(counts if checked else check_counts(counts))
    labels = {d: dim_labels(counts, d) for d in counts.dims}
    actions = labels.pop("action")
    return ContextTable(labels, actions, tables.observed(counts.values), counts)


def prepare(
    counts: xr.DataArray | SparseCounts,
) -> tuple[xr.DataArray | SparseCounts, list[Hashable], tables.Table]:
    """Validate counts, sum out ``task``, put ``action`` last and extract observed contexts.

    Dense and sparse counts give the same table (:func:`as_table`): packed context keys in
    the dense tensor's row-major order, and their rows.
    """
    reduced = as_table(counts)
    return reduced.counts, reduced.features, reduced.table


class PerFeature(Sequence):
    """A sequence with one item per feature f, built from the Φ−f grouping on access.

    Held one at a time by a method that walks the features: at 26 features and 10⁶ observed
    contexts the 26 leave-one-out tables together hold over a gigabyte.  Subclasses write
    ``_build(j)``.
    """

    def __init__(self, table: tables.Table, features: list[Hashable]) -> None:
        self._table, self._features = table, list(features)

    def __len__(self) -> int:
        return len(self._features)

    def groups(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(order, starts): the table's rows grouped by their Φ−f context."""
        return tables.leave_out_groups(self._table, j)

    def cardinality(self, j: int) -> int:
        """K_f of feature j."""
        return self._table.cardinalities[j]

    def __getitem__(self, j: int):  # type: ignore[override]
        if not -len(self) <= j < len(self):
            raise IndexError(j)
        return self._build(j % len(self))

    def _build(self, j: int):
        raise NotImplementedError


class CoarseTables(PerFeature):
    """The observed contexts of Φ−f for each feature f (:func:`tables.leave_out`), on access."""

    def _build(self, j: int) -> tables.Table:
        return tables.leave_out(self._table, j)


def coarse_tables(table: tables.Table, features: list[Hashable]) -> CoarseTables:
    """The observed contexts of Φ−f for each feature f (leave-one-out, Algorithm 2)."""
    return CoarseTables(table, features)


def refuse_sparse_joint(counts: xr.DataArray | SparseCounts, model: str) -> None:
    """The joint model puts α⁰ on every cell: infeasible (and refused) for sparse counts."""
    if model == "joint" and isinstance(counts, SparseCounts):
        raise ValueError(
            "model: the joint model puts α⁰ on every one of the ∏K_f·|A| = "
            f"{counts.n_contexts * counts.sizes['action']:,} cells, which sparse counts exist "
            "to avoid; use model='context' (the per-context posterior), or method='plugin' / "
            "'evidence'"
        )


def require_mass(table: tables.Table, what: str) -> None:
    """Raise when the counts have no mass (weights n_i/N are then undefined)."""
    if table.rows.size == 0 or table.rows.sum() <= 0:
        raise ValueError(f"counts: total mass is zero, so {what} is undefined")


def check_draws(draws: Any) -> int:
    """Check a number of posterior draws: 0 (none) or at least 2 (an sd needs two)."""
    draws = check_int(draws, "draws", 0)
    if draws == 1:
        raise ValueError("draws must be 0 or >= 2: an sd or an HDI needs at least two draws")
    return draws


def require_joint_mass(table: tables.Table, a0: np.ndarray) -> None:
    """The joint model needs data or a positive prior."""
    if table.rows.sum() <= 0 and a0.sum() <= 0:
        raise ValueError("counts: total mass is zero and prior is 0, so H(A|Φ) is undefined")


def units(base: float) -> str:
    """Name the units of an entropy in ``base``."""
    if base == 2:
        return "bits"
    if np.isclose(base, np.e):
        return "nats"
    return f"log base {base:g}"
