"""What the figures' experiments share: the scales, the training counts, the runs' helpers.

Every experiment is a set of independent runs; run ``r`` gets its own integer seed from
``np.random.SeedSequence(seed).spawn(runs)``, and the runs go through an
:class:`~bayes_featsel.experiments.runner.Executor` (serial, local processes or dask), so the
results depend on the seed only.  Each run returns a small Dataset, and the runs are joined
with ``xr.concat(..., dim="run")``.  The policy counted from a solved task is its exact optimal
policy (value iteration: a learner that converged) at every non-terminal state unless an
experiment says otherwise (``policy=`` / ``states=``).  ``task_options`` are the options of
the domain's ``sample_task``.

``domain=`` names a registered domain (:func:`~bayes_featsel.domains.get_domain`; None: the
default domain) and ``feature_set=`` its φ_full (None: the domain's first); the figures' priors,
feature sets and feature order come from its :class:`~bayes_featsel.domains.FigureSettings`.
The default domain's first φ_full leaves no ``domain`` attr on the Datasets (the others record
``attrs["domain"]`` and ``attrs["feature_set"]``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_choice, check_int
from bayes_featsel.domains import FigureSettings, get_domain, get_spec
from bayes_featsel.experiments.runner import Executor
from bayes_featsel.multitask import POLICIES, policy_counts

__all__ = ["MIN_TASKS", "SCALES", "training_counts"]

#: The fewest successive tasks of Figs. 4–5: the first task has no prior for any learner,
#: so Fig. 4 compares the priors from the second task on.
MIN_TASKS = 2

#: Sizes of each scale; the paper's are 10 runs, 80 training policies, 30 tasks.
SCALES: dict[str, dict[str, int]] = {
    "quick": {"runs": 5, "training_policies": 40, "tasks": 20, "episodes": 100},
    "paper": {"runs": 10, "training_policies": 80, "tasks": 30, "episodes": 100},
}


def _serial() -> Executor:
    return Executor("serial")


def _domain_attrs(spec: FigureSettings) -> dict[str, str]:
    """``domain`` and ``feature_set`` attrs: none for the default domain's first φ_full."""
    default = get_spec()
    if spec.name == default.name and spec.full_set == default.full_sets[0]:
        return {}
    return {"domain": spec.name, "feature_set": spec.full_set}


def _sampling(spec: FigureSettings, task_options: Mapping[str, Any] | None) -> dict[str, Any]:
    """The arguments of :func:`~bayes_featsel.run_online` that draw the tasks of ``spec``.

    Its own sampler, with the options (``spec.default_sampler``: the default domain's first
    φ_full), else ``task_sampler=`` with the options bound and φ_full's ``features=``.
    """
    options = spec.options(task_options)
    if spec.default_sampler:
        return {"task_options": options}
    return {"task_sampler": spec.sampler(options), "features": list(spec.features)}


def training_counts(
    n_policies: int,
    seed: int | np.random.Generator | None,
    *,
    task_options: Mapping[str, Any] | None = None,
    states: str = "all",
    domain: str | None = None,
    feature_set: str | None = None,
    policy: str = "optimal",
    policy_episodes: int = 100,
) -> xr.DataArray:
    """α over φ_full (the domain's φ_full features) from the policies of random tasks.

    Every smaller feature set's counts are a named sum of these (``keep``), which equals
    counting that set directly.  ``domain`` and ``feature_set`` pick the domain and its
    φ_full (:func:`~bayes_featsel.domains.get_domain`); a φ_full whose dense
    tensor is too large (the factory's ``phi5x5``) is counted sparse.  ``policy`` and
    ``policy_episodes`` as in :func:`_training_options`.
    """
    spec = get_domain(domain, feature_set)
    tasks = spec.sample_tasks(n_policies, seed, **spec.options(task_options))
    # the learner's seed: from the same generator after the tasks, or a spawned child of an
    # integer seed (never the tasks' own stream restarted)
    rng = (seed if isinstance(seed, np.random.Generator) else np.random.default_rng(
        None if seed is None else np.random.SeedSequence(seed).spawn(1)[0]))  # fmt: skip
    return policy_counts(tasks, spec.counted_features, states=states, sparse=spec.sparse,
                         **_training_options(policy, policy_episodes, rng))  # fmt: skip


def _training_options(policy: str, episodes: int, rng: np.random.Generator) -> dict[str, Any]:
    """How the training tasks are solved: exactly, or by the paper's learner.

    ``policy="optimal"`` (default): value iteration, every non-terminal state counted.
    ``"qlearning"``: ε-greedy Q-learning for ``episodes`` episodes per task (the paper's
    learner and settings), its greedy policy counted over the tried actions at the states it
    updated; the learner's seed is drawn from the run's generator.
    """
    check_choice(policy, "policy", POLICIES)
    if policy == "optimal":
        return {}
    return {"policy": "qlearning", "episodes": check_int(episodes, "policy_episodes", 1),
            "seed": int(rng.integers(2**63))}  # fmt: skip


def _counted(policy: str, episodes: int) -> str:
    """The ``counted_policy`` attr of Figs. 2–3."""
    if policy == "optimal":
        return "optimal (value iteration)"
    return f"Q-learned greedy policy after {episodes} episodes (tried actions, updated states)"


def _dense(counts: Any) -> xr.DataArray:
    """Counts as a DataArray: sparse counts (phi5x5's) marginalised to a set that fits."""
    return counts if isinstance(counts, xr.DataArray) else counts.to_dataarray()


def _concat_runs(results: list[xr.Dataset]) -> xr.Dataset:
    """Join the runs' Datasets along a new ``run`` dim (coord 0, 1, ...)."""
    return xr.concat(results, dim="run").assign_coords(run=np.arange(len(results)))


