"""Named configurations of the factory domain and its learner (``reproduce --preset``).

The paper leaves much of its domain and learner unspecified (grid size, wall form and
density, component types, the Items flag, the learner's annealing, how the training
policies were obtained).  A preset fixes those choices.  Its Fig. 1 is not in the text we
have; its caption says grey obstacle cells and gives no wall shape, so both wall forms below
are ones the text allows, as is any grid size.

- ``cells``: single-cell walls over 20 % of a 15×15 interior, 8 component types, Items =
  ``stage`` (the default of the library and of the CLI);
- ``segments``: walls as straight segments of 2–6 cells, otherwise as ``cells``.

Their task options are the wall forms of :data:`bayes_featsel.domains.factory.PRESETS`, which
``sample_task(rng, preset=...)`` takes by name.

:data:`DEFAULT_PRESET` is the one the calibration study (``reproduce calibrate``,
:mod:`bayes_featsel.experiments.calibrate`) found to satisfy the most of the paper's claims
on seeds it was not chosen on; ``docs/results/calibration.md`` has the study.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bayes_featsel.domains.factory import DEFAULT_PRESET as FACTORY_DEFAULT_PRESET
from bayes_featsel.domains.factory import PRESETS as FACTORY_PRESETS

__all__ = ["DEFAULT_PRESET", "PRESETS", "Preset", "calibration_record", "get_preset"]


@dataclass(frozen=True)
class Preset:
    """A configuration of the factory domain and its learner.

    Attributes
    ----------
    name : str
        The key of :data:`PRESETS` (``--preset``).
    description : str
        One line for ``summary.md``.
    task_options : Mapping
        Options of :func:`~bayes_featsel.sample_task` (grid, walls, types, Items).
    q_options : Mapping
        Options of :func:`~bayes_featsel.q_learning` (ε and α^Q annealing, step cap).
    """

    name: str
    description: str
    task_options: Mapping[str, Any] = field(default_factory=dict)
    q_options: Mapping[str, Any] = field(default_factory=dict)


#: The presets, by name.
PRESETS: dict[str, Preset] = {
    "segments": Preset(
        "segments",
        "15×15 grid, straight wall segments of 2–6 cells over 20 % of the interior, 8 "
        "component types, Items = stage",
        task_options=FACTORY_PRESETS["segments"],
    ),
    "cells": Preset(
        "cells",
        "15×15 grid, single-cell walls over 20 % of the interior, 8 component types, "
        "Items = stage (the default, chosen by the calibration study)",
        task_options=FACTORY_PRESETS["cells"],
    ),
}

#: The preset of the main job (``reproduce`` without ``--preset``): the library's own default.
DEFAULT_PRESET = FACTORY_DEFAULT_PRESET


#: The calibration study's confirmation of each preset (claim → holds, margin), shipped with
#: the package: what ``summary.md`` says of the preset that did not run.
RECORD = Path(__file__).with_name("calibration_record.json")


def calibration_record() -> dict[str, Any] | None:
    """The shipped confirmation record (None when absent or unreadable)."""
    try:
        record = json.loads(RECORD.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and "presets" in record else None


def get_preset(name: str | None) -> Preset:
    """The preset ``name`` (None: :data:`DEFAULT_PRESET`); a clear error names the known ones."""
    if name is None:
        name = DEFAULT_PRESET
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
    return PRESETS[name]
