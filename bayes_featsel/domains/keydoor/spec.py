"""The key-and-door domain's registry entry: its figure settings (no claims are judged)."""

from __future__ import annotations

from bayes_featsel.domains.keydoor.tasks import (
    FEATURE_SETS,
    FEATURES,
    RELEVANT,
    sample_task,
    sample_tasks,
)
from bayes_featsel.domains.spec import DomainSpec, FigureSettings

__all__ = ["SPEC"]


def _all() -> FigureSettings:
    return FigureSettings(
        name="keydoor",
        description="the key-and-door gridworld (bayes_featsel.domains.keydoor): eight "
        "features, the dynamics read North/South/East/West, Here and HasKey",
        sample_task=sample_task,
        sample_tasks=sample_tasks,
        features=tuple(FEATURES),
        feature_sets=FEATURE_SETS,
        priors=("uniform", "here", "cross", "local", "all"),
        importance_sets=("here", "cross", "local", "all"),
        reference_sets=("cross", "local", "all"),
        counted=tuple(FEATURES),
        full_set="all",
        relevant=tuple(RELEVANT),
    )


SPEC = DomainSpec(
    name="keydoor",
    help="a two-room key-and-door gridworld",
    settings={"all": _all},
)
