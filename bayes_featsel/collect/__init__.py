r"""Counts α from any gymnasium environment with discrete actions (paper Eq. 1, per visit).

:func:`collect_counts` runs episodes of one or more policies in a gymnasium environment, asks
a feature function for the features φ of every visited observation, and counts the optimal
actions of the policy there: at every visit each optimal action adds +1 to
:math:`\alpha_{\phi}(a)`.  With several policies (tasks) the counts carry a ``task`` dim, one
slice per policy, which the task-level criteria (``select_features(rule="bayes")``) use.

The visits (feature codes and a copy of each optimal mask) are accumulated in arrays that grow
in steps the memory budget checks (:mod:`bayes_featsel.memory`), and counted with
:func:`bayes_featsel.count_actions` once per policy, so the counts are exactly those of
``count_actions`` on the visited (observation, optimal-set) pairs.

:func:`tabular_q` gives the optimal action values of a deterministic toy-text environment
(Taxi, FrozenLake with ``is_slippery=False``, CliffWalking) from its own transition table
``env.unwrapped.P``, by :func:`bayes_featsel.value_iteration`: a Q-table policy for the
collector.

gymnasium is imported inside the functions that need it.
"""

from bayes_featsel.collect._collect import (
    DENSE_MAX_CELLS,
    MAX_EPISODE_STEPS,
    collect_counts,
    tabular_q,
)

__all__ = ["DENSE_MAX_CELLS", "MAX_EPISODE_STEPS", "collect_counts", "tabular_q"]
