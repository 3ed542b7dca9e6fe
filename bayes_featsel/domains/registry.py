"""The domain registry: every domain folder's ``SPEC``, found with :mod:`pkgutil`.

A domain is a subpackage of :mod:`bayes_featsel.domains` that defines ``SPEC`` (a
:class:`~bayes_featsel.domains.spec.DomainSpec`); a subpackage without one (a domain the
figures do not run on) is imported, for its gymnasium envs, and not listed.  The experiments,
the CLI and the summary read the domains only through :func:`get_spec`, :func:`get_domain`
and :func:`domain_names`, so a new domain is one new folder.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil

from bayes_featsel.domains.spec import DomainSpec, FigureSettings

__all__ = ["default_name", "domain_names", "get_domain", "get_spec", "specs"]


@functools.cache
def specs() -> dict[str, DomainSpec]:
    """Every registered domain's spec, by name (in the order of the folders' names).

    Raises
    ------
    RuntimeError
        Two specs with one name, or not exactly one default domain.
    """
    import bayes_featsel.domains as package

    found: dict[str, DomainSpec] = {}
    for module in pkgutil.iter_modules(package.__path__):
        if not module.ispkg:
            continue
        spec = getattr(importlib.import_module(f"{package.__name__}.{module.name}"), "SPEC", None)
        if spec is None:
            continue
        if spec.name in found:
            raise RuntimeError(f"two domains register the name {spec.name!r}")
        found[spec.name] = spec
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
