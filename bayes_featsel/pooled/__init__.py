"""The pooled (hierarchical) action prior over a chain of nested feature sets."""

from bayes_featsel.pooled.model import KappaEdgeWarning, PooledPrior, pooled_prior

__all__ = ["KappaEdgeWarning", "PooledPrior", "pooled_prior"]
