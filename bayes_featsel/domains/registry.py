"""The domain registry: each domain folder's ``SPEC`` or ``BENCHMARK``, found with :mod:`pkgutil`.

A domain is a subpackage of :mod:`bayes_featsel.domains` that defines ``SPEC`` (a
:class:`~bayes_featsel.domains.spec.DomainSpec`); a subpackage without one (a domain the
figures do not run on) is imported, for its gymnasium envs, and not listed.  The library,
the experiments, the CLI and the summary read the domains only through :func:`get_spec`,
:func:`get_domain` and :func:`domain_names`, so a new domain is one new folder.  A subpackage
may instead define ``BENCHMARK``, the record a study reads of it (such as a
:class:`~bayes_featsel.domains.spec.ViewBenchmark`); the study finds it by the record's type
(:func:`get_benchmark`), never by the folder's name.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from typing import Any, TypeVar

from bayes_featsel.domains.spec import DomainSpec, FigureSettings

__all__ = [
    "benchmarks",
    "default_name",
    "domain_names",
    "get_benchmark",
    "get_domain",
    "get_spec",
    "specs",
]

Record = TypeVar("Record")


def _records(attr: str) -> dict[str, Any]:
    """The ``attr`` of every domain folder that defines one, by its ``name``.

    Raises
    ------
    RuntimeError
        Two records with one name.
    """
    import bayes_featsel.domains as package

    found: dict[str, Any] = {}
    for module in pkgutil.iter_modules(package.__path__):
        if not module.ispkg:
            continue
        record = getattr(importlib.import_module(f"{package.__name__}.{module.name}"), attr, None)
        if record is None:
            continue
        if record.name in found:
            raise RuntimeError(f"two domains register the name {record.name!r}")
        found[record.name] = record
    return found


@functools.cache
def specs() -> dict[str, DomainSpec]:
    """Every registered domain's spec, by name (in the order of the folders' names).

    Raises
    ------
    RuntimeError
        Two specs with one name, or not exactly one default domain.
    """
    found: dict[str, DomainSpec] = _records("SPEC")
    defaults = [name for name, spec in found.items() if spec.default]
    if len(defaults) != 1:
        raise RuntimeError(f"exactly one domain must be the default, found {defaults}")
    return found


def domain_names() -> tuple[str, ...]:
    """The registered domains' names."""
    return tuple(specs())


def default_name() -> str:
    """The default domain's name (the spec with ``default=True``)."""
    return next(name for name, spec in specs().items() if spec.default)


def get_spec(name: str | None = None) -> DomainSpec:
    """The spec of domain ``name`` (None: the default domain).

    Raises
    ------
    ValueError
        Naming the known domains.
    """
    known = specs()
    if name is None:
        name = default_name()
    if name not in known:
        raise ValueError(f"domain must be one of {sorted(known)}, got {name!r}")
    return known[name]


@functools.cache
def get_domain(name: str | None = None, feature_set: str | None = None) -> FigureSettings:
    """The figure settings of domain ``name`` with φ_full ``feature_set`` (default: its first).

    Raises
    ------
    ValueError
        Naming the known domains, or the domain's feature sets.
    """
    spec = get_spec(name)
    sets = spec.full_sets
    if feature_set is None:
        feature_set = sets[0]
    if feature_set not in sets:
        raise ValueError(
            f"feature_set must be one of {list(sets)} for domain {spec.name!r}, "
            f"got {feature_set!r}"
        )
    return spec.settings[feature_set]()


@functools.cache
def benchmarks() -> dict[str, Any]:
    """Every domain folder's ``BENCHMARK``, by name (in the order of the folders' names)."""
    return _records("BENCHMARK")


def get_benchmark(kind: type[Record], name: str | None = None) -> Record:
    """The registered benchmark of type ``kind``: the one there is, or the one named ``name``.

    Parameters
    ----------
    kind : type
        The record's type, what the study reads (e.g.
        :class:`~bayes_featsel.domains.ViewBenchmark`).
    name : str, optional
        The benchmark's name, where several of ``kind`` are registered.

    Raises
    ------
    LookupError
        No benchmark of ``kind`` (named ``name``) is registered, or several are and ``name``
        is None.
    """
    found = {key: b for key, b in benchmarks().items() if isinstance(b, kind)}
    if name is not None:
        found = {key: b for key, b in found.items() if key == name}
    if len(found) != 1:
        what = f"{kind.__name__} benchmark" + ("" if name is None else f" named {name!r}")
        have = f"registered: {sorted(found)}, pass name=" if found else "none is registered"
        raise LookupError(f"no single {what} in bayes_featsel.domains ({have})")
    return next(iter(found.values()))
