"""Names a package exports lazily (PEP 562): imported from their module on first access.

The gymnasium envs are exported this way, so that ``import bayes_featsel`` does not import
gymnasium (or register an env) as a side effect.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, lazy: Mapping[str, str], exported: Sequence[str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A module ``__getattr__`` and ``__dir__`` for names imported on first access.

    Parameters
    ----------
    package : str
        ``__name__`` of the module that exports them.
    lazy : Mapping[str, str]
        Name → the module that defines it.
    exported : sequence of str
        The module's ``__all__`` (listed by ``dir`` before any lazy name is imported).

    Returns
    -------
    (__getattr__, __dir__)
        Assign both at module level: ``__getattr__, __dir__ = lazy_exports(__name__, ...)``.
        The first access stores the value in the module, so later accesses skip
        ``__getattr__``.
    """

    def __getattr__(name: str) -> Any:
        if name in lazy:
            value = getattr(importlib.import_module(lazy[name]), name)
            setattr(sys.modules[package], name, value)
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exported))

    return __getattr__, __dir__
