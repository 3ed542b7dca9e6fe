"""Domains: the :class:`Domain` protocol, one folder per domain, and their registry.

- :mod:`bayes_featsel.domains.base`: the :class:`Domain` protocol (the tables planning,
  counting and the online loop read) and the :data:`TaskSampler` type;
- :mod:`bayes_featsel.domains.spec`: the :class:`DomainSpec` each domain folder registers
  (its figure settings, presets, claims and what the CLI offers), or the
  :class:`ViewBenchmark` of a folder that is a study's benchmark;
- :mod:`bayes_featsel.domains.registry`: the registered domains (:func:`get_spec`,
  :func:`get_domain`, :func:`domain_names`) and benchmarks (:func:`get_benchmark`), found
  with :mod:`pkgutil`;
- one subpackage per domain (``factory``, the paper's; ``keydoor``; ``minigrid``), each with
  its own public names: ``from bayes_featsel.domains.factory import sample_task``.

A new domain is one new folder here whose tasks satisfy :class:`Domain` and whose
``__init__`` defines ``SPEC`` (or ``BENCHMARK``).

Importing this package imports every domain folder in it, and each registers its gymnasium
envs as it is imported (the convention of minigrid and ale-py: importing the package
registers its ids), so after ``import bayes_featsel`` the ids of every domain folder work
with ``gymnasium.make``.  Nothing here knows of counts, entropies or selection (DESIGN.md §1).
"""

from __future__ import annotations

import importlib
import pkgutil

from bayes_featsel.domains.base import Domain, TaskSampler
from bayes_featsel.domains.registry import (
    default_name,
    domain_names,
    get_benchmark,
    get_domain,
    get_spec,
)
from bayes_featsel.domains.spec import (
    Claim,
    ClaimChecks,
    DomainSpec,
    FigureSettings,
    Preset,
    Sensitivity,
    ViewBenchmark,
)

__all__ = [
    "Claim",
    "ClaimChecks",
    "Domain",
    "DomainSpec",
    "FigureSettings",
    "Preset",
    "Sensitivity",
    "TaskSampler",
    "ViewBenchmark",
    "default_name",
    "domain_names",
    "get_benchmark",
    "get_domain",
    "get_spec",
]

# every domain folder, imported so that each registers its gymnasium envs
for _module in pkgutil.iter_modules(__path__):
    if _module.ispkg:
        importlib.import_module(f"{__name__}.{_module.name}")
del _module
