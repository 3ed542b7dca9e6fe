"""Kernels of the one context table: key packing, grouped sums, the table both forms reduce to."""

from __future__ import annotations

import math

import numpy as np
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


def test_group_sums_agree_with_reduceat_bit_for_bit():
    from bayes_featsel._kernels.keys import group_sums

    rng = np.random.default_rng(3)
    sizes = rng.integers(1, 6, 400)
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    whole = rng.integers(0, 50, (int(sizes.sum()), 4)).astype(np.float64)
    fraction = whole * rng.random(whole.shape)  # not whole numbers: reduceat's own order
    for rows in (whole, fraction):
        assert np.array_equal(group_sums(rows, starts), np.add.reduceat(rows, starts, axis=0))
