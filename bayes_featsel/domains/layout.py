"""Factory layouts under their former name: re-exports :mod:`.factory.layout`.

The layouts moved to :mod:`bayes_featsel.domains.factory.layout` when the factory became a
folder of its own.  This module stays so that imports (and pickles of a :class:`Layout`,
which name the module of their class) written against the old name keep working: every name
here is the new module's object.  The maps stay in ``data/layouts/``.
"""

from __future__ import annotations

# The terrain codes ASSEMBLE, FREE, PROCURE, WALL: importable here as before, not public API
# (``x as x`` marks an explicit re-export)
from bayes_featsel.domains.factory.layout import ASSEMBLE as ASSEMBLE
from bayes_featsel.domains.factory.layout import FREE as FREE
from bayes_featsel.domains.factory.layout import (
    LAYOUT_DIR,
    LEGEND,
    TERRAIN,
    Layout,
    LayoutError,
    layout_dirs,
    list_layouts,
    load_layout,
    parse_layout,
    random_layout,
)
from bayes_featsel.domains.factory.layout import PROCURE as PROCURE
from bayes_featsel.domains.factory.layout import WALL as WALL

__all__ = [
    "LAYOUT_DIR",
    "LEGEND",
    "TERRAIN",
    "Layout",
    "LayoutError",
    "layout_dirs",
    "list_layouts",
    "load_layout",
    "parse_layout",
    "random_layout",
]
