"""The compiled folds of the task-level predictive against the numpy expressions they replace."""

from __future__ import annotations

import numpy as np
import pytest

from bayes_featsel._kernels.predictive import fold_posterior


def numpy_folds(first: np.ndarray, rows: np.ndarray, a0: np.ndarray, loo: bool) -> np.ndarray:
    """The running sums of each context over its entries, as plain numpy writes them."""
    group = np.cumsum(first) - 1
    start = np.flatnonzero(first)
    cum = np.cumsum(rows, axis=0)
    running = cum - (cum[start] - rows[start])[group]
    last = np.r_[start[1:] - 1, len(rows) - 1]
    fold = running[last][group] - rows if loo else running - rows
    return np.maximum(fold, 0.0) + a0


@pytest.mark.parametrize("loo", [True, False])
@pytest.mark.parametrize("whole", [True, False])
def test_fold_posterior_is_the_numpy_expression_bit_for_bit(loo, whole):
    rng = np.random.default_rng(7)
    n, n_actions = 5000, 5
    rows = rng.integers(0, 9, (n, n_actions)).astype(np.float64)
    if not whole:  # fractional counts: the order of every addition shows in the last bits
        rows *= rng.random(rows.shape) * 10.0 ** rng.integers(-3, 4, rows.shape)
    first = rng.random(n) < 0.3
    first[0] = True
    a0 = rng.random(n_actions) + 0.01
    got = fold_posterior(first, rows, a0, loo)
    assert np.array_equal(got, numpy_folds(first, rows, a0, loo))


def test_one_entry_per_context_leaves_only_the_prior():
    rows = np.array([[3.0, 1.0], [0.0, 2.0]])
    a0 = np.array([0.5, 0.25])
    for loo in (True, False):
        assert np.array_equal(fold_posterior(np.array([True, True]), rows, a0, loo), [a0, a0])
    # one context over two tasks: each entry sees the other (loo) or the one before
    both = fold_posterior(np.array([True, False]), rows, a0, True)
    assert np.array_equal(both, [[0.5, 2.25], [3.5, 1.25]])
    earlier = fold_posterior(np.array([True, False]), rows, a0, False)
    assert np.array_equal(earlier, [[0.5, 0.25], [3.5, 1.25]])
