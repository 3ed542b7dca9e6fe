"""Action-prior counts α (paper Eq. 1–2): dense ``xarray.DataArray`` or :class:`SparseCounts`.

A count tensor has dims ``(*features, "action")`` and an optional ``task`` dim; marginalising
a feature is a named sum.
"""

from bayes_featsel.counts._count import count_actions, empty_counts, keep, marginalise
from bayes_featsel.counts._sparse import SparseCounts

__all__ = ["SparseCounts", "count_actions", "empty_counts", "keep", "marginalise"]
