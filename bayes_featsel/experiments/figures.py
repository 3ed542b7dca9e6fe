"""The figure registry: one module per figure, each defining ``FIGURE`` (a :class:`Figure`).

A figure module is a module of :mod:`bayes_featsel.experiments` whose name starts with
``fig`` and that defines ``FIGURE``; :func:`figures` finds them with :mod:`pkgutil`, in the
order of their names.  ``reproduce`` loops over the registry (run, save, draw), and the summary
asks each figure for its sentence (:attr:`Figure.describe`) and, on a domain whose claims are
not judged, its measurements (:attr:`Figure.measure`).  A new figure is one new module.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import xarray as xr

from bayes_featsel.domains import FigureSettings
from bayes_featsel.experiments.figure_file import FileLayout

__all__ = ["Figure", "RunContext", "figures", "new_figure"]


@dataclass
class RunContext:
    """What a figure's run reads: the sizes, the seed, the executor and the domain options.

    Attributes
    ----------
    settings : Mapping[str, int]
        The scale's sizes (``runs``, ``training_policies``, ``tasks``, ``episodes``).
    seed : int
        Root seed.
    executor : Executor
        Where the runs go.
    on : Mapping
        ``domain``, ``feature_set`` and (under a preset) ``task_options``.
    q_on : Mapping
        ``q_options`` of the preset (empty without).
    learned : Mapping
        ``policy`` and ``policy_episodes`` when the training policies are Q-learned.
    timings : dict
        Wall time of each computation, by name (filled by :meth:`compute`).
    """

    settings: Mapping[str, int]
    seed: int
    executor: Any
    on: Mapping[str, Any]
    q_on: Mapping[str, Any] = field(default_factory=dict)
    learned: Mapping[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    _done: dict[str, xr.Dataset] = field(default_factory=dict, repr=False)

    def compute(self, name: str, fn: Callable[..., xr.Dataset], **kwargs: Any) -> xr.Dataset:
        """``fn(**kwargs)``, timed as ``name``; computed once per name (figures may share one)."""
        if name not in self._done:
            t0 = time.perf_counter()
            self._done[name] = fn(**kwargs)
            self.timings[name] = time.perf_counter() - t0
        return self._done[name]


@dataclass(frozen=True)
class Figure:
    """One figure of ``reproduce``: how it runs, how it is drawn, how the summary reads it.

    Attributes
    ----------
    key : str
        ``figN``: the files ``figN.nc`` / ``figN.png`` and the CLI's target.
    run : callable
        ``run(ctx) -> xr.Dataset`` from a :class:`RunContext`.
    draw : callable
        ``draw(ds, band) -> matplotlib.figure.Figure``.
    describe : callable
        ``describe(ds) -> str``: what ``figN.png`` plots and how to read it (one sentence).
    measure : callable
        ``measure(ds, settings) -> list[str]``: what the figure measured, for a domain whose
        claims are not judged (``settings``: its :class:`~bayes_featsel.domains.FigureSettings`).
    uses : tuple of str
        The sizes of the scale the figure reads (recorded with it).
    layout : FileLayout
        What ``figN.nc`` may hold (:mod:`~bayes_featsel.experiments.figure_file`): the
        coords, data variables and attributes of the Dataset that ``run`` returns.
    banded : bool
        The figure draws a band over runs (``--band``).
    """

    key: str
    run: Callable[[RunContext], xr.Dataset]
    draw: Callable[[xr.Dataset, str], Any]
    describe: Callable[[xr.Dataset], str]
    measure: Callable[[xr.Dataset, FigureSettings], list[str]]
    uses: tuple[str, ...]
    layout: FileLayout
    banded: bool = False


@functools.cache
def figures() -> dict[str, Figure]:
    """Every registered figure, by key, in the order of the modules' names."""
    import bayes_featsel.experiments as package

    found: dict[str, Figure] = {}
    for module in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        if module.ispkg or not module.name.startswith("fig"):
            continue
        figure = getattr(importlib.import_module(f"{package.__name__}.{module.name}"),
                         "FIGURE", None)  # fmt: skip
        if isinstance(figure, Figure):
            found[figure.key] = figure
    return found


def new_figure(panels: int = 1) -> tuple[Any, list[Any]]:
    """A new matplotlib figure (Agg) of ``panels`` side by side, and its axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    size = (7.5, 4.5) if panels == 1 else (15, 4.5) if panels == 2 else (7.5 * panels, 4.5)
    fig, axes = plt.subplots(1, panels, figsize=size, layout="constrained", squeeze=False)
    return fig, list(axes[0])
