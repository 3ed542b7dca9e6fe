"""The presets of ``reproduce --preset``, from the domain registry, and the calibration record.

A domain's presets are in its :class:`~bayes_featsel.domains.DomainSpec` (``presets`` and
``default_preset``): named choices the paper leaves open (grid, walls, types, Items, the
learner's annealing).  The calibration study (``reproduce calibrate``,
:mod:`bayes_featsel.experiments.calibrate`) confirms each preset at the paper's sizes; its
record, shipped with the package, is what ``summary.md`` says of a preset that did not run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from bayes_featsel.domains import Preset, get_spec

__all__ = ["RECORD", "calibration_record", "configured", "get_preset"]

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


def get_preset(name: str | None, domain: str | None = None) -> Preset | None:
    """The preset ``name`` of ``domain`` (None: its default; None where it has no presets).

    Raises
    ------
    ValueError
        A name that is not one of the domain's presets (naming them), or any name for a
        domain without presets.
    """
    spec = get_spec(domain)
    if name is not None and not spec.presets:
        raise ValueError(f"preset: the presets configure the {configured()} domain, not "
                         f"{spec.name!r}")  # fmt: skip
    return spec.preset(name)


def configured() -> str:
    """The domains that have presets, in words (``"a"``, ``"a or b"``)."""
    from bayes_featsel.domains.registry import specs

    return " or ".join(name for name, spec in specs().items() if spec.presets) or "no"
