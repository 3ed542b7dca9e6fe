"""The factory domain of the paper (Section V-A): layouts, tasks as MDP tables, a gymnasium env.

One folder, one domain:

- :mod:`bayes_featsel.domains.factory.layout`: factory floors (:class:`Layout`), random
  (:func:`random_layout`) or from the text maps of ``data/layouts/``;
- :mod:`bayes_featsel.domains.factory.tasks`: a task (:class:`FactoryDomain`: a layout and the
  components to build) as the tables of the :class:`~bayes_featsel.Domain` protocol,
  the observations φ(s) (:data:`FEATURES`, the paper's feature sets :data:`FEATURE_SETS`) and
  the task sampler :func:`sample_task`;
- :mod:`bayes_featsel.domains.factory.env`: :class:`FactoryEnv`, the gymnasium env,
  registered as :data:`ENV_ID` (``"bayes_featsel/Factory-v0"``) when this package is imported
  (so ``import bayes_featsel`` registers it, as importing minigrid registers its ids).

- :mod:`bayes_featsel.domains.factory.spec`: :data:`SPEC`, the factory's entry in the domain
  registry (its figure settings, presets and the paper's claims,
  :mod:`bayes_featsel.domains.factory.claims`).

Nothing here knows of counts, entropies or selection (DESIGN.md §1).
"""

from __future__ import annotations

from bayes_featsel.domains.factory import env, layout, spec, tasks
from bayes_featsel.domains.factory.env import *  # noqa: F403
from bayes_featsel.domains.factory.layout import *  # noqa: F403
from bayes_featsel.domains.factory.spec import *  # noqa: F403
from bayes_featsel.domains.factory.tasks import *  # noqa: F403
from bayes_featsel.domains.factory.tasks import table_nbytes as table_nbytes

# what each module exports, the package exports
__all__ = [*env.__all__, *layout.__all__, *spec.__all__, *tasks.__all__]
