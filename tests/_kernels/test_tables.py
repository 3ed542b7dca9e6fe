"""Kernels of the one context table: key packing, grouped sums, the table both forms reduce to."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import dense_counts
from hypothesis import given, settings
from hypothesis import strategies as st

from bayes_featsel._kernels.keys import pack_codes, plan_words
from bayes_featsel.counts import SparseCounts


def test_keys_pack_past_two_to_the_63():
    cards = [4] * 25 + [3, 5, 7, 1000]  # 50 + 2 + 3 + 3 + 10 bits: two words
    word, shift, n_words = plan_words(cards)
    assert n_words == 2 and np.prod(cards, dtype=object) > 2**63
    assert all(shift[f] + max(1, (k - 1).bit_length()) <= 64 for f, k in enumerate(cards))
    rng = np.random.default_rng(0)
    codes = np.column_stack([rng.integers(0, k, 500) for k in cards])
    codes[:3] = [k - 1 for k in cards]  # the largest codes, in both words
    keys = pack_codes(codes, cards)
    assert keys.dtype == np.uint64 and keys.shape == (500, 2)
    rows = np.ones((500, 2))
    values = {f"f{j}": list(range(k)) for j, k in enumerate(cards)}
    sparse = SparseCounts(codes, rows, values, ["a", "b"])
    # three identical rows merged; every stored code unpacks to one given
    assert sparse.n_observed == len({tuple(c) for c in codes.tolist()})
    assert sparse.rows.sum() == rows.sum()
    assert {tuple(c) for c in sparse.codes().tolist()} == {tuple(c) for c in codes.tolist()}
    assert sparse.n_contexts == int(np.prod(cards, dtype=object))
    # lexicographic order over the two words, word 0 first
    k = sparse.keys
    assert all(tuple(k[i]) < tuple(k[i + 1]) for i in range(len(k) - 1))


@settings(max_examples=60, deadline=None)
@given(dense_counts(with_task=False))
def test_dense_and_sparse_reduce_to_one_table(dense):
    from bayes_featsel._kernels import tables
    from bayes_featsel.counts._table import as_table

    a, b = as_table(dense), as_table(SparseCounts.from_dataarray(dense))
    assert a.labels == b.labels and a.actions == b.actions
    assert np.array_equal(a.table.keys, b.table.keys)
    assert np.array_equal(a.rows, b.rows)
    assert a.table.cardinalities == b.table.cardinalities
    for j in range(len(a.features)):  # one leave-one-out grouping for both forms
        ga, gb = tables.leave_out_groups(a.table, j), tables.leave_out_groups(b.table, j)
        assert all(np.array_equal(x, y) for x, y in zip(ga, gb, strict=True))
        coarse = tables.leave_out(a.table, j)
        others = [f for f in a.features if f != a.features[j]]
        summed = dense.sum(a.features[j]).transpose(*others, "action")
        assert np.array_equal(coarse.rows, tables.observed(summed.values).rows)


@settings(max_examples=60, deadline=None)
@given(dense_counts(with_task=False), st.data())
def test_table_keep_and_lookup_match_dense_keep(dense, data):
    from bayes_featsel import keep
    from bayes_featsel.counts._table import as_table

    features = [d for d in dense.dims if d != "action"]
    kept = data.draw(st.lists(st.sampled_from(features), unique=True))
    table = as_table(dense).keep(kept)
    reference = keep(dense, kept).transpose(*[f for f in features if f in kept], "action")
    shape = [reference.sizes[f] for f in table.features]
    grid = np.array(list(np.ndindex(*shape)), dtype=np.int64).reshape(math.prod(shape), len(shape))
    expected = reference.values.reshape(-1, reference.sizes["action"])
    assert np.array_equal(table.lookup(grid), expected)


@pytest.mark.parametrize("n_words", [1, 2])
def test_merge_adds_equal_keys_one_after_another_bit_for_bit(n_words):
    from bayes_featsel._kernels.keys import key_order, merge

    rng = np.random.default_rng(3)
    keys = rng.integers(0, 60, (3000, n_words)).astype(np.uint64)  # groups of 1 to ~30 rows
    keys[:5] = np.uint64(2**64 - 1)  # the top bit compares as unsigned
    whole = rng.integers(0, 50, (len(keys), 4)).astype(np.float64)
    fraction = whole * rng.random(whole.shape)  # not whole numbers: the order of addition shows
    order = key_order(keys)
    ordered = keys[order]
    starts = np.flatnonzero(np.r_[True, np.any(ordered[1:] != ordered[:-1], axis=1)])
    ends = np.r_[starts[1:], len(keys)]
    for rows in (whole, fraction):
        merged, sums = merge(keys, rows)
        assert np.array_equal(merged, ordered[starts])
        expected = np.empty((len(starts), rows.shape[1]))
        for g, (start, end) in enumerate(zip(starts, ends, strict=True)):
            total = rows[order[start]].copy()  # one row after another, in the stable order
            for i in range(start + 1, end):
                total = total + rows[order[i]]
            expected[g] = total
        assert np.array_equal(sums, expected)
    distinct = np.arange(10, dtype=np.uint64)[::-1, None]  # every key once: sorted only
    merged, sums = merge(distinct, whole[:10])
    assert np.array_equal(merged[:, 0], np.arange(10)) and np.array_equal(sums, whole[:10][::-1])
    empty_keys, empty_rows = merge(np.zeros((0, 1), np.uint64), np.zeros((0, 4)))
    assert empty_keys.shape == (0, 1) and empty_rows.shape == (0, 4)

