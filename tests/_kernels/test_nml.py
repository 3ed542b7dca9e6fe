"""The NML kernels: the multinomial regret against its definition, the hash groupings."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bayes_featsel._kernels import nml
from bayes_featsel._kernels.keys import pack_codes, plan_words


def regret_by_enumeration(n: int, m: int) -> float:
    """ln C(n, M), the definition: every count vector of n draws over M values."""
    total = 0.0
    for h in itertools.product(range(n + 1), repeat=m):
        if sum(h) == n:
            ways = math.factorial(n) / math.prod(math.factorial(x) for x in h)
            total += ways * math.prod((x / n) ** x for x in h if x)
    return math.log(total)


def regret_by_recurrence(n: int, m: int) -> float:
    """ln C(n, M) by Kontkanen & Myllymäki (2007): C(n, k+2) = C(n, k+1) + n/k · C(n, k)."""
    if n == 0 or m == 1:
        return 0.0
    two = math.fsum(
        math.exp(
            math.lgamma(n + 1) - math.lgamma(h + 1) - math.lgamma(n - h + 1)
            + (h * math.log(h / n) if h else 0.0)
            + ((n - h) * math.log((n - h) / n) if n - h else 0.0)
        )
        for h in range(n + 1)
    )  # fmt: skip
    low, high = 1.0, two
    for k in range(1, m - 1):
        low, high = high, high + n / k * low
    return math.log(high)


@pytest.mark.parametrize("n", range(0, 7))
@pytest.mark.parametrize("m", range(1, 5))
def test_regret_is_the_definitions_sum(n, m):
    want = regret_by_enumeration(n, m) if n else 0.0
    assert nml.log_regret(n, math.log(m)) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("n", [1, 2, 17, 300, 2000])
@pytest.mark.parametrize("m", [2, 3, 5, 12, 60])
def test_regret_equals_the_recurrence(n, m):
    assert nml.log_regret(n, math.log(m)) == pytest.approx(regret_by_recurrence(n, m), rel=1e-11)


def test_regret_for_many_values_tends_to_all_distinct_draws():
    # M ≫ n: nearly every sequence has n distinct values, each of ML probability n^-n
    n, log_m = 500, math.log(1e30)
    exact = nml.log_regret(n, log_m)
    assert exact == pytest.approx(n * (log_m - math.log(n)), rel=1e-12)
    # at fewer values the repeated ones count: C exceeds the distinct sequences' M!/(M-n)!/n^n
    distinct = math.lgamma(1e4 + 1) - math.lgamma(1e4 - n + 1) - n * math.log(n)
    assert nml.log_regret(n, math.log(1e4)) > distinct
    assert nml.log_regret(n, 1e4) == pytest.approx(n * (1e4 - math.log(n)), rel=1e-12)


def test_regret_grows_with_the_draws_and_the_values():
    # C(n, M) grows with n and with M
    values = [[nml.log_regret(n, math.log(m)) for m in (2, 3, 7)] for n in (1, 5, 50, 500)]
    assert np.all(np.diff(values, axis=0) > 0) and np.all(np.diff(values, axis=1) > 0)
    assert nml.log_regret(1, math.log(7)) == pytest.approx(math.log(7), abs=1e-14)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.integers(1, 6), min_size=1, max_size=5),
    st.integers(0, 60),
    st.integers(0, 2**32 - 1),
)
def test_hash_groups_are_the_groups_of_equal_masked_keys(cards, n, seed):
    rng = np.random.default_rng(seed)
    codes = np.column_stack([rng.integers(0, k, n) for k in cards]).reshape(n, len(cards))
    keys = pack_codes(codes, cards)
    word, shift, _ = plan_words(cards)
    j = int(rng.integers(len(cards)))
    bits = max(1, (cards[j] - 1).bit_length())
    mask = np.uint64(~(((1 << bits) - 1) << int(shift[j])) & (2**64 - 1))
    gid, n_groups = nml.group_ids(keys, int(word[j]), mask)
    coarse = np.delete(codes, j, axis=1)
    same = (coarse[:, None, :] == coarse[None, :, :]).all(axis=2)
    assert np.array_equal(gid[:, None] == gid[None, :], same)
    assert n_groups == len({tuple(r) for r in coarse.tolist()})
    if n:
        assert sorted(set(gid.tolist())) == list(range(n_groups))
        assert gid[0] == 0 and np.all(np.maximum.accumulate(gid) <= np.arange(n))
    rows = rng.integers(0, 4, (n, 3)).astype(float)
    terms = rng.random(n)
    sums, member, total = nml.merged_groups(keys, rows, terms, int(word[j]), mask)
    sizes = np.bincount(gid, minlength=n_groups)
    multi = np.flatnonzero(sizes >= 2)
    assert total == n_groups and sums.shape == (len(multi), 3)
    for i, g in enumerate(multi):
        np.testing.assert_allclose(sums[i], rows[gid == g].sum(axis=0))
        assert member[i] == pytest.approx(terms[gid == g].sum())
    parent = rng.integers(0, 3, n)
    value = codes[:, j]
    child, owner, child_value, entry = nml.split_groups(parent, value, cards[j], rows)
    pairs = sorted(set(zip(parent.tolist(), value.tolist(), strict=True)))
    assert len(child) == len(pairs)
    for g in range(len(child)):
        members = entry == g
        assert set(parent[members]) == {owner[g]} and set(value[members]) == {child_value[g]}
        np.testing.assert_allclose(child[g], rows[members].sum(axis=0))
