"""The factory's registry entry: its figure settings, presets, the paper's claims and studies."""

from __future__ import annotations

import functools

from bayes_featsel.domains.factory import claims
from bayes_featsel.domains.factory.layout import DEFAULT_PRESET, PRESETS
from bayes_featsel.domains.factory.tasks import (
    DIAGONALS,
    FEATURE_SETS,
    FEATURES,
    FEATURES_5X5,
    sample_task,
    sample_tasks,
)
from bayes_featsel.domains.spec import DomainSpec, FigureSettings, Preset, Sensitivity

__all__ = ["SENSITIVITY", "SPEC"]

#: What both of the factory's φ_full share: the domain, its task samplers and its claims.
_settings = functools.partial(
    FigureSettings,
    name="factory",
    sample_task=sample_task,
    sample_tasks=sample_tasks,
    paper_claims=True,
)


def _phi4() -> FigureSettings:
    return _settings(
        description="the factory domain of the paper (Section V-A), φ_full = φ4 (ten "
        "features: the 3×3 cells around the robot and Items)",
        features=tuple(FEATURES),
        feature_sets=FEATURE_SETS,
        priors=("uniform", "phi1", "phi2", "phi3", "phi4", "phi4_pooled"),
        importance_sets=("phi1", "phi2", "phi3", "phi4"),
        reference_sets=("phi2", "phi3", "phi4"),
        counted="phi4",
        full_set="phi4",
        default_sampler=True,
        pooled={"phi4_pooled": ("phi2", "phi3", "phi4")},
    )


def _phi5x5() -> FigureSettings:
    return _settings(
        description="the factory domain of the paper (Section V-A), φ_full = phi5x5 (26 "
        "features: the 5×5 cells around the robot and Items; the 3×3 names as in φ4)",
        features=tuple(FEATURES_5X5),
        feature_sets={**FEATURE_SETS, "phi5x5": list(FEATURES_5X5)},
        # phi1-phi4 marginalised from the 26 features' counts; the 26 features themselves
        # only pooled (one Dirichlet per 5x5 context sees almost no counts: almost every
        # context of a task is one state)
        priors=("uniform", "phi1", "phi2", "phi3", "phi4", "phi5x5_pooled"),
        importance_sets=("phi1", "phi2", "phi3", "phi4", "phi5x5"),
        reference_sets=("phi2", "phi3", "phi4", "phi5x5"),
        counted=tuple(FEATURES_5X5),
        full_set="phi5x5",
        task_options={"neighbourhood": 5},
        sparse=True,
        pooled={"phi5x5_pooled": ("phi2", "phi3", "phi4", "phi5x5")},
    )


#: The presets (``--preset``).  The paper leaves much of its domain and learner unspecified
#: (grid size, wall form and density, component types, the Items flag, the learner's
#: annealing); a preset fixes those choices.  Their task options are the wall forms of
#: :data:`~bayes_featsel.domains.factory.PRESETS`.  The default, ``cells``, is the one the
#: calibration study (``reproduce calibrate``) found to satisfy the most of the paper's claims
#: on seeds it was not chosen on; ``docs/results/calibration.md`` has the study.
PRESET_RECORDS: dict[str, Preset] = {
    "segments": Preset(
        "segments",
        "15×15 grid, straight wall segments of 2–6 cells over 20 % of the interior, 8 "
        "component types, Items = stage",
        task_options=PRESETS["segments"],
    ),
    "cells": Preset(
        "cells",
        "15×15 grid, single-cell walls over 20 % of the interior, 8 component types, "
        "Items = stage (the default, chosen by the calibration study)",
        task_options=PRESETS["cells"],
    ),
}

#: The sensitivity study: how much the paper's selection (N/S/E/W only, φ2) depends on the
#: choices the paper leaves open, with the Δ_f / ω of PosMM, Items and the diagonals.  Its
#: configurations: name → (task options of ``sample_task``, counting options of
#: ``run_online``); each changes one choice of the default configuration (the ``cells``
#: preset: single-cell walls over 20 % of a 15×15 interior, 8 component types, Items = stage).
SENSITIVITY = Sensitivity(
    configs={
        "default": ({}, {}),
        "wall segments of 2–6 cells": ({"preset": "segments"}, {}),
        "walls 10 %": ({"wall_density": 0.1}, {}),
        "walls 30 %": ({"wall_density": 0.3}, {}),
        "single-cell walls 12 %": ({"wall_density": 0.12, "segment_length": (1, 1)}, {}),
        "grid 20×20": ({"shape": (20, 20)}, {}),
        "grid 20×20, single-cell walls 12 %": (
            {"shape": (20, 20), "wall_density": 0.12, "segment_length": (1, 1)},
            {},
        ),
        "14 component types": ({"n_types": 14}, {}),
        "Items = next": ({"items": "next"}, {}),
        "Items = holding": ({"items": "holding"}, {}),
        "ties: first arg-max only": ({}, {"ties": "first"}),
        "visited states only": ({}, {"states": "visited"}),
    },
    expected=tuple(FEATURE_SETS["phi2"]),
    expected_label="N/S/E/W",
    ratios=("PosMM", "Items"),
    max_ratios={"diagonal": tuple(DIAGONALS)},
)

SPEC = DomainSpec(
    name="factory",
    help="the paper's",
    settings={"phi4": _phi4, "phi5x5": _phi5x5},
    default=True,
    presets=PRESET_RECORDS,
    default_preset=DEFAULT_PRESET,
    studies=("sensitivity", "calibrate"),
    claims=claims.claims,
    claims_note=claims.CLAIMS_NOTE,
    summary_lines=claims.summary_lines,
    counted_note="The Items flag follows the `stage` definition of "
    "`bayes_featsel.domains.factory.ITEMS` unless the domain options above say otherwise.",
    # a given layout, or segment_length, fixes the wall form that a preset names
    preset_option="preset",
    preset_fixes=("segment_length", "layout"),
    sensitivity=SENSITIVITY,
    claim_checks=claims.CLAIM_CHECKS,
)
