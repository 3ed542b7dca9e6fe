"""The leave-one-task-out folds of the task-level predictive, compiled (floor 0).

:meth:`bayes_featsel.selection.predictive.PredictiveProblem.log_predictive` scores a feature
subset from its (context, task) entries, sorted by context and then task.  Each entry is
scored by the posterior mean of its context from the other tasks' counts (``"loo"``) or from
the earlier tasks' (``"sequential"``).  The kernel walks the entries once and gives the
posterior pseudo-counts n_fold + α⁰ of every entry, with the arithmetic of the numpy
expressions it replaces, operation for operation, so the scores are the same to the bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["fold_posterior"]


@njit(cache=True)
def fold_posterior(
    first: np.ndarray, rows: np.ndarray, a0: np.ndarray, loo: bool
) -> np.ndarray:  # pragma: no cover - compiled
    r"""Posterior pseudo-counts max(n_fold, 0) + α⁰ of each (context, task) entry.

    With ``cum`` the running sum of ``rows`` down the entries (``np.cumsum(rows, axis=0)``)
    and, for the context starting at entry s and ending at entry l,
    ``base = cum[s] - rows[s]`` and ``running = cum - base``:

    - ``loo``: n_fold = running[l] − rows, the context's other tasks;
    - otherwise: n_fold = running − rows, its earlier tasks.

    Parameters
    ----------
    first : np.ndarray
        bool ``(n,)``: the entry starts a new context (entries sorted by context, then task).
    rows : np.ndarray
        float64 ``(n, |A|)``: each entry's counts.
    a0 : np.ndarray
        float64 ``(|A|,)``: α⁰.
    loo : bool
        Leave the entry's own task out of all tasks (True), or keep the earlier tasks only.

    Returns
    -------
    np.ndarray
        float64 ``(n, |A|)``.
    """
    n, n_actions = rows.shape
    post = np.empty((n, n_actions))
    total = np.zeros(n_actions)  # cum of the previous entry
    start = 0
    while start < n:
        end = start + 1
        while end < n and not first[end]:
            end += 1
        for i in range(start, end):  # post holds cum for now
            for a in range(n_actions):
                total[a] = rows[i, a] if i == 0 else total[a] + rows[i, a]
                post[i, a] = total[a]
        for a in range(n_actions):
            base = post[start, a] - rows[start, a]
            whole = post[end - 1, a] - base
            for i in range(start, end):
                fold = (whole if loo else post[i, a] - base) - rows[i, a]
                post[i, a] = (fold if fold >= 0.0 else 0.0) + a0[a]
        start = end
    return post
