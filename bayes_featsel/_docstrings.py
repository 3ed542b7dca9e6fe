"""Docstring sections that several functions share, written once (floor 0, stdlib only).

A docstring line that holds only ``{name}`` is a placeholder: :func:`fill_doc` replaces it
with the shared text ``name`` when the function is defined, so that ``help()``, Sphinx and
numpydoc read the whole section.  Every floor may use it: it imports nothing from the package.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TypeVar

__all__ = ["fill_doc"]

T = TypeVar("T")

_PLACEHOLDER = re.compile(r"^([ \t]*)\{(\w+)\}[ \t]*$", re.MULTILINE)


def fill_doc(**sections: str) -> Callable[[T], T]:
    """A decorator that fills the ``{name}`` lines of a docstring with shared sections.

    Parameters
    ----------
    **sections : str
        Placeholder name → its text: numpydoc lines, not indented (the placeholder's own
        indentation is added to each line).

    Returns
    -------
    callable
        The decorator: it rewrites ``obj.__doc__`` in place and returns ``obj`` itself.  A
        docstring stripped by ``python -OO`` (None) is left as it is.

    Raises
    ------
    ValueError
        When decorating, if the docstring has a placeholder with no section, or a section is
        given that the docstring does not use.
    """

    def fill(obj: T) -> T:
        doc = obj.__doc__
        if doc is None:
            return obj
        used = set()

        def section(match: re.Match) -> str:
            indent, name = match.groups()
            if name not in sections:
                raise ValueError(f"{obj.__qualname__}: no docstring section {name!r}")
            used.add(name)
            return "\n".join(indent + line if line else "" for line in sections[name].split("\n"))

        obj.__doc__ = _PLACEHOLDER.sub(section, doc)
        if set(sections) - used:
            raise ValueError(f"{obj.__qualname__}: unused sections {sorted(set(sections) - used)}")
        return obj

    return fill
