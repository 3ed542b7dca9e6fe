"""Plain-numpy kernels on the observed contexts of a count tensor (floor 0, no xarray).

A dense count tensor of shape ``(K_1, …, K_F, |A|)`` is reduced once to its observed contexts
(rows with mass); every entropy below is a sum over contexts, so the work scales with the
observed contexts (≈ 20 000 for the paper's φ4) rather than the dense cells (≈ 4.7 M).
Entropies here are in nats.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import gammaln, xlogy

from bayes_featsel._kernels.keys import pack_codes, plan_words
from bayes_featsel._kernels.special import dirichlet_entropy_moments

#: The plug-in entropy rescales counts whose largest is below this (√ of the smallest normal
#: float64, ≈ 1.5e-154: below it a product of two counts underflows).
RESCALE_BELOW = float(np.sqrt(np.finfo(np.float64).tiny))


@dataclass(frozen=True)
class Table:
    """Observed contexts of a count tensor, dense or sparse alike.

    Attributes
    ----------
    keys : np.ndarray
        uint64 ``(m, n_words)``: each observed context's feature codes packed by
        :func:`~bayes_featsel._kernels.keys.pack_codes` over ``cardinalities``, ascending
        (lexicographic, word 0 first: the dense tensor's row-major order).  After
        :func:`leave_out` a key is the coarse context's, with the left-out feature's code 0.
    rows : np.ndarray
        float64 ``(m, n_actions)``: the counts n_i· of each observed context.
    n_contexts : int
        Number of contexts K_Φ = ∏ K_f, observed or not.
    cardinalities : tuple of int
        K_f of each feature the keys pack, in dim order.
    """

    keys: np.ndarray
    rows: np.ndarray
    n_contexts: int
    cardinalities: tuple[int, ...] = ()


def observed(dense: np.ndarray) -> Table:
    """Reduce a dense ``(K_1, …, K_F, |A|)`` array to its observed contexts."""
    n_actions = dense.shape[-1]
    shape = dense.shape[:-1]
    flat = dense.reshape(-1, n_actions)
    # a matrix-vector product finds the rows with mass ~10x faster than a short-axis sum;
    # entries are >= 0, so a row's product is > 0 exactly when one of its entries is
    mass = flat @ np.ones(n_actions)
    index = np.flatnonzero(mass)
    codes = np.column_stack(np.unravel_index(index, shape)) if shape else np.zeros((len(index), 0))
    keys = pack_codes(codes.astype(np.int64, copy=False), shape)
    return Table(keys=keys, rows=flat[index], n_contexts=flat.shape[0], cardinalities=shape)


def leave_out_groups(table: Table, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Group the observed contexts by their context without feature ``axis`` (Φ−f).

    The feature's bits are cleared in the packed keys, which are then sorted: no unpacking
    and repacking of the other features' codes.  The groups come in the row-major order of
    the coarse contexts, each group's rows in their own order (a stable sort by coarse key).

    Returns
    -------
    (order, starts)
        ``table.rows[order]`` holds the groups one after another; group g is
        ``order[starts[g]:starts[g + 1]]`` (``starts`` has G + 1 entries).
    """
    keys = table.keys
    if keys.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64)
    word, shift, n_words = plan_words(table.cardinalities)
    bits = max(1, int(table.cardinalities[axis] - 1).bit_length())
    if n_words == 1:
        # one word: move the feature's bits to the bottom.  The keys are distinct, so a
        # plain (unstable, 3-4x faster) sort of the rotated keys orders them by coarse
        # context, then by the feature's value, which is their order within a group
        w = keys[:, 0]
        low_bits = np.uint64(int(shift[axis]))
        width = np.uint64(bits)
        value = (w >> low_bits) & np.uint64((1 << bits) - 1)
        high = (w >> (low_bits + width)) << (low_bits + width)
        low = w & np.uint64((1 << int(shift[axis])) - 1)
        rotated = high | (low << width) | value
        order = np.argsort(rotated, kind="quicksort")
        coarse = rotated[order] >> width
        starts = np.flatnonzero(np.r_[True, coarse[1:] != coarse[:-1]])
        return order, np.r_[starts, len(order)].astype(np.int64)
    cleared = _cleared(keys, word, shift, bits, axis)
    order = np.lexsort(cleared.T[::-1])
    sorted_keys = cleared[order]
    change = np.any(sorted_keys[1:] != sorted_keys[:-1], axis=1)
    starts = np.flatnonzero(np.r_[True, change])
    return order, np.r_[starts, len(order)].astype(np.int64)


def _cleared(keys: np.ndarray, word: np.ndarray, shift: np.ndarray, bits: int, axis: int):
    """The keys with feature ``axis``'s code set to 0."""
    out = keys.copy()
    out[:, word[axis]] &= ~np.uint64(((1 << bits) - 1) << int(shift[axis]))
    return out


def leave_out(table: Table, axis: int) -> Table:
    """Sum out feature ``axis``: the observed contexts of Φ−f, grouped by :func:`leave_out_groups`.

    A coarse context's key is its fine contexts' key with the feature's code 0, and its row
    the sum of theirs, added in their order.
    """
    order, starts = leave_out_groups(table, axis)
    if len(order):
        rows = np.add.reduceat(table.rows[order], starts[:-1], axis=0)
        word, shift, _ = plan_words(table.cardinalities)
        bits = max(1, int(table.cardinalities[axis] - 1).bit_length())
        keys = _cleared(table.keys[order[starts[:-1]]], word, shift, bits, axis)
    else:
        rows, keys = table.rows[:0], table.keys[:0]
    return Table(
        keys=keys,
        rows=rows,
        n_contexts=table.n_contexts // table.cardinalities[axis],
        cardinalities=table.cardinalities,
    )


def plugin_conditional_entropy(rows: np.ndarray) -> float:
    r"""Plug-in H(A|Φ) of Eq. 5 in nats.

    :math:`(\sum_i n_i\ln n_i - \sum_{ia} n_{ia}\ln n_{ia})/N`.  The value does not depend
    on the scale of the counts, so counts below :data:`RESCALE_BELOW` (whose products
    n ln n would underflow, subnormals included) are first scaled by a power of two, which is
    exact.
    """
    top = rows.max() if rows.size else 0.0
    if 0.0 < top < RESCALE_BELOW:
        rows = np.ldexp(rows, -int(np.frexp(top)[1]))
    mass = rows.sum(axis=1)
    total = mass.sum()
    return float((xlogy(mass, mass).sum() - xlogy(rows, rows).sum()) / total)


def plugin_delta_grouped(rows: np.ndarray, order: np.ndarray, starts: np.ndarray) -> float:
    r"""Plug-in Δ_f = H(A|Φ−f) − H(A|Φ) in nats from the fine rows grouped by coarse context.

    With t(r) = n_r ln n_r − Σ_a n_ra ln n_ra, N·Δ_f = Σ_c [t(c) − Σ_{i∈c} t(i)]: a coarse
    context holding one fine context adds exactly 0, so only the groups of two or more rows
    are summed (at 26 features almost every group is a single row).  ``rows[order]`` holds
    the groups one after another, group g at ``starts[g]:starts[g+1]``.  Tiny counts are
    rescaled by a power of two first, as in :func:`plugin_conditional_entropy`.
    """
    top = rows.max() if rows.size else 0.0
    if 0.0 < top < RESCALE_BELOW:
        rows = np.ldexp(rows, -int(np.frexp(top)[1]))
    total = rows.sum()
    sizes = np.diff(starts)
    multi = np.flatnonzero(sizes >= 2)
    if not multi.size:
        return 0.0
    size = sizes[multi]
    first = np.r_[0, np.cumsum(size)[:-1]]
    index = np.repeat(starts[multi] - first, size) + np.arange(int(size.sum()))
    fine = rows[order[index]]
    coarse = np.add.reduceat(fine, first, axis=0)

    def term(r: np.ndarray) -> float:
        mass = r.sum(axis=1)
        return float(xlogy(mass, mass).sum() - xlogy(r, r).sum())

    return (term(coarse) - term(fine)) / total


def entropy_moments(
    alpha: np.ndarray, a0: np.ndarray | None = None, *, variance: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    r"""E[H(p)] and Var[H(p)] in nats for p ~ Dir(α + α⁰) along the last axis.

    With A = Σα_k, :math:`E[H] = \psi(A+1) - \sum_k (\alpha_k/A)\,\psi(\alpha_k+1)` and, with
    :math:`u_k = \psi(\alpha_k+1) - \psi(A+2)` and :math:`J = \psi'(A+2)`,

    .. math::
        E[H^2] = \frac{(\sum_k \alpha_k u_k)^2 - \sum_k \alpha_k^2 u_k^2 - J(A^2 - \sum_k
        \alpha_k^2) + \sum_k \alpha_k(\alpha_k+1)\,[(u_k + \tfrac{1}{\alpha_k+1})^2 +
        \psi'(\alpha_k+2) - J]}{A(A+1)}

    (Wolpert & Wolf 1995; Hutter 2002), Var = E[H²] − E[H]².  Zero entries drop out; a row
    with at most one non-zero entry gives exactly 0 and 0.  One fused numba pass
    (:func:`bayes_featsel._kernels.special.dirichlet_entropy_moments`).

    Parameters
    ----------
    alpha : np.ndarray
        ``(..., K)`` counts or Dirichlet parameters, ≥ 0.
    a0 : np.ndarray, optional
        ``(K,)`` pseudo-counts added to every row (default 0).
    variance : bool
        Compute Var[H] too (else zeros).
    """
    alpha = np.asarray(alpha, dtype=np.float64)
    lead, n_act = alpha.shape[:-1], alpha.shape[-1]
    a0 = np.zeros(n_act) if a0 is None else np.asarray(a0, dtype=np.float64)
    rows = np.ascontiguousarray(alpha.reshape(-1, n_act))
    mean, var = dirichlet_entropy_moments(rows, a0, variance)
    return mean.reshape(lead), var.reshape(lead)


def context_posterior(rows: np.ndarray, a0: np.ndarray) -> tuple[float, float]:
    r"""Mean and variance (nats) of H(A|Φ) under the per-context model.

    θ_i ~ Dir(n_i· + α⁰) independently, weights w_i = n_i/N from the data:
    E = Σ w_i E[H(θ_i)], Var = Σ w_i² Var[H(θ_i)].
    """
    mass = rows.sum(axis=1)
    w = mass / mass.sum()
    mean, var = entropy_moments(rows, a0)
    return float(w @ mean), float((w * w) @ var)


def joint_posterior(table: Table, a0: np.ndarray, *, variance: bool = True) -> tuple[float, float]:
    r"""Mean and variance (nats) of H(A|Φ) under the joint model p(φ, a) ~ Dir(n + α⁰).

    By neutrality p(φ) ~ Dir(β_φ) is independent of the conditionals p(·|φ) ~ Dir(β_φ·), so
    with m_φ, v_φ the per-context moments and B = Σβ:
    E = Σ β_φ m_φ / B and
    E[H²] = [(Σ β_φ m_φ)² + Σ β_φ m_φ² + Σ β_φ(β_φ+1) v_φ] / (B(B+1)).
    Unobserved contexts all have β_φ· = α⁰ and enter through their number.
    """
    bphi = table.rows.sum(axis=1) + a0.sum()
    m, v = entropy_moments(table.rows, a0, variance=variance)
    n_empty = table.n_contexts - len(bphi)
    b0 = float(a0.sum())
    if n_empty and b0 > 0:
        m0, v0 = entropy_moments(a0[None, :], variance=variance)
        m0, v0 = float(m0[0]), float(v0[0])
    else:
        m0 = v0 = 0.0
    total = bphi.sum() + n_empty * b0
    s1 = bphi @ m + n_empty * b0 * m0
    mean = s1 / total
    if not variance:
        return float(mean), 0.0
    s2 = bphi @ (m * m) + n_empty * b0 * m0 * m0
    s3 = (bphi * (bphi + 1.0)) @ v + n_empty * b0 * (b0 + 1.0) * v0
    second = (s1 * s1 + s2 + s3) / (total * (total + 1.0))
    return float(mean), float(max(second - mean * mean, 0.0))


def log_evidence(rows: np.ndarray, a0: np.ndarray) -> float:
    r"""Dirichlet–multinomial log marginal likelihood (nats) of the actions given contexts.

    :math:`\sum_i [\ln\Gamma(A^0) - \ln\Gamma(n_i + A^0) + \sum_a (\ln\Gamma(n_{ia} +
    \alpha^0_a) - \ln\Gamma(\alpha^0_a))]`, A⁰ = Σ_a α⁰_a; unobserved contexts add 0.
    """
    big = a0.sum()
    mass = rows.sum(axis=1)
    per_context = (
        (gammaln(rows + a0) - gammaln(a0)).sum(axis=1) + gammaln(big) - gammaln(mass + big)
    )
    return float(per_context.sum())
