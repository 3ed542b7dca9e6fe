"""``summary.md``: each domain's claims beside what this run measured, and the figures' notes.

The claims are the registered domains' own (:attr:`~bayes_featsel.domains.DomainSpec.claims`:
the factory's are the paper's), judged on that domain's figures only; a figure of a domain
without claims gets its measurements (:attr:`~bayes_featsel.experiments.figures.Figure.measure`),
without a verdict, in a section of its own (:func:`domain_lines`).  This module only renders:
the claims, the figures' sentences and the presets come from the registries.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import xarray as xr

from bayes_featsel.domains import Claim, DomainSpec, get_domain, get_spec
from bayes_featsel.experiments.figures import figures

__all__ = [
    "Claim", "claims", "domain_lines", "domain_of", "figure_lines", "format_margin",
    "other_preset_lines", "preset_lines", "render_summary",
]  # fmt: skip


def format_margin(margin: float) -> str:
    """A claim's margin as text: three decimals, or two significant digits below 0.001.

    ``0.0123`` → ``"+0.012"``, ``0.00042`` → ``"+4.2e-04"``, ``-0.5`` → ``"-0.500"``; an
    exact 0 (a claim at its boundary) → ``"0, at the boundary"``, so no nonzero margin
    reads as zero.
    """
    margin = float(margin)
    if margin == 0:
        return "0, at the boundary"
    if not np.isfinite(margin):
        return str(margin)
    return f"{margin:+.3f}" if abs(margin) >= 0.001 else f"{margin:+.1e}"


def domain_of(ds: xr.Dataset) -> tuple[str, str]:
    """(domain, φ_full) a figure ran on: its attrs, else the default domain's first φ_full."""
    default = get_spec()
    return (str(ds.attrs.get("domain", default.name)),
            str(ds.attrs.get("feature_set", default.full_sets[0])))  # fmt: skip


def _spec_of(ds: xr.Dataset) -> DomainSpec | None:
    """The registered spec of the domain a figure ran on (None for a domain not registered)."""
    try:
        return get_spec(domain_of(ds)[0])
    except ValueError:
        return None


def _judged(results: Mapping[str, xr.Dataset]) -> dict[str, xr.Dataset]:
    """The figures of ``results`` whose domain judges claims, in the figures' order."""
    out = {}
    for key, ds in results.items():
        spec = _spec_of(ds)
        if spec is not None and spec.claims is not None:
            out[key] = ds
    return out


def _judging() -> list[DomainSpec]:
    """The registered domains whose claims are judged."""
    from bayes_featsel.domains.registry import specs

    return [spec for spec in specs().values() if spec.claims is not None]


def claims(results: Mapping[str, xr.Dataset]) -> list[Claim]:
    """A :class:`~bayes_featsel.domains.Claim` for each claim whose figure was run.

    Each is (claim, measured, margin, holds).  A figure is judged by its own domain's claims
    only, in the order of the figure registry.
    """
    out: list[Claim] = []
    for key in figures():
        if key in results:
            spec = _spec_of(results[key])
            if spec is not None and spec.claims is not None:
                out += spec.claims(key, results[key])
    return out


def domain_lines(results: Mapping[str, xr.Dataset]) -> list[str]:
    """summary.md's section for the figures of a domain whose claims are not judged.

    What each figure measured, in the domain's own terms, with no verdict (each figure's
    :attr:`~bayes_featsel.experiments.figures.Figure.measure`), under the domain's
    description and the features its dynamics read.
    """
    others = {k: ds for k, ds in results.items() if k not in _judged(results)}
    lines: list[str] = []
    for name in sorted({domain_of(ds)[0] for ds in others.values()}):
        mine = {k: ds for k, ds in others.items() if domain_of(ds)[0] == name}
        settings = get_domain(*domain_of(next(iter(mine.values()))))
        relevant = list(settings.relevant)
        lines += ["", f"## Measured on the {name} domain (no paper claims apply)", "",
                  f"Domain: {settings.description}."]  # fmt: skip
        if relevant:
            lines.append(f"The features its dynamics read: {', '.join(relevant)}.")
        for key, figure in figures().items():
            if key in mine:
                lines += figure.measure(mine[key], settings)
    return lines


def _origin(ds: xr.Dataset, settings: Mapping[str, object] | None) -> dict:
    """The command and settings that made a figure (its ``attrs["reproduce"]``)."""
    origin = ds.attrs.get("reproduce")
    if isinstance(origin, Mapping):
        return dict(origin)
    return dict(settings or {})


def _ran_presets(
    results: Mapping[str, xr.Dataset], settings: Mapping[str, object] | None
) -> dict[str, DomainSpec]:
    """The presets the figures in ``results`` ran under, with their domain's spec."""
    ran: dict[str, DomainSpec] = {}
    for ds in results.values():
        spec = _spec_of(ds)
        preset = _origin(ds, settings).get("preset")
        if spec is not None and spec.presets and preset is not None:
            ran[str(preset)] = spec
    return ran


def preset_lines(
    results: Mapping[str, xr.Dataset], settings: Mapping[str, object] | None = None
) -> list[str]:
    """Which preset ran and how the default was chosen (summary.md's head).

    Empty when no figure records its preset.  The other presets' claims come later in the
    summary, after this run's (:func:`other_preset_lines`).
    """
    ran = _ran_presets(results, settings)
    if not ran:
        return []
    lines = []
    for name in sorted(ran):
        preset = ran[name].presets.get(name)
        what = preset.description if preset is not None else "not a preset of this version"
        lines.append(f"Preset: `{name}` ({what}).")
    default = next(iter(ran.values())).default_preset
    lines += [
        "",
        f"The default preset, `{default}`, is the configuration the calibration study "
        "picked (`python -m bayes_featsel reproduce calibrate`: the report is "
        "[calibration.md](calibration.md) when the study ran into this folder, and "
        "`docs/results/calibration.md` in the repository).",
    ]
    return lines + [""]


def other_preset_lines(
    results: Mapping[str, xr.Dataset], settings: Mapping[str, object] | None = None
) -> list[str]:
    """summary.md's section on the claims under the presets that did not run.

    They come from the calibration study's confirmation run, shipped with the package
    (:func:`~bayes_featsel.experiments.presets.calibration_record`), for the claims of the
    judged figures in ``results`` only.  Empty when no figure records its preset or no
    record is shipped.
    """
    from bayes_featsel.experiments.presets import calibration_record

    ran = _ran_presets(results, settings)
    if not ran:
        return []
    record = calibration_record()
    others = [p for p in (record or {}).get("presets", {}) if p not in ran]
    figures_in = set(_judged(results))
    lines: list[str] = []
    for other in others:
        # the claims of the figures in this summary only, as for the preset that ran
        rows = {c: v for c, v in record["presets"][other].items()
                if _claim_figure(c) in figures_in}  # fmt: skip
        if not rows:
            continue
        held = [c for c, (h, _) in rows.items() if h]
        lines += [
            "",
            f"## Under the other preset, `{other}` (not this run)",
            "",
            f"The calibration study's confirmation run of `{other}` "
            f"({record.get('sizes', 'paper sizes')}, seed {record.get('seed', '?')}) found "
            f"{len(held)} of these {len(rows)} claims holding (margins scaled as in this "
            "run's table):",
            "",
        ]
        lines += [f"- {c}: {'yes' if h else 'no'} (margin {format_margin(m)})"
                  for c, (h, m) in rows.items()]  # fmt: skip
    return lines


def _claim_figure(claim: str) -> str:
    """The figure a claim is judged on: ``"Fig. 3: ..."`` → ``fig3``; the storage is Fig. 5's."""
    if claim.startswith("Storage"):
        return "fig5"
    head = claim.split(":", 1)[0]
    return "fig" + head.removeprefix("Fig.").strip() if head.startswith("Fig.") else ""


def figure_lines(results: Mapping[str, xr.Dataset]) -> list[str]:
    """One sentence per figure in ``results``: what ``figN.png`` plots and how to read it."""
    registry = figures()
    return [f"- [{key}.png]({key}.png): {registry[key].describe(ds)}."
            for key, ds in results.items() if key in registry]  # fmt: skip


def _band_lines(results: Mapping[str, xr.Dataset]) -> list[str]:
    from bayes_featsel.plots import band_description

    bands = {key: _origin(ds, None).get("band") for key, ds in results.items()}
    bands = {key: band for key, band in bands.items() if band is not None}
    if not bands:
        return []
    lines = ["", "### Bands in the figures", ""]
    for key, band in bands.items():
        lines.append(f"- {key}.png: {band_description(band)}.")
    lines += [
        "",
        "The paper's Figures 2 and 4 show ±1 standard deviation over runs. Returns here are "
        "heavy-tailed (rare runs of many collisions), so a ±1 sd band reaches returns no run "
        "had (above the best one); the default band is a 95 % bootstrap interval of the mean "
        "over runs, and `--band sd` draws the paper's band, clipped to the runs' range. The "
        "return axis is linear within ±100 and logarithmic beyond (its label says which part "
        "is in view): equal steps there are equal ratios of return.",
    ]
    return lines


def render_summary(
    results: Mapping[str, xr.Dataset],
    *,
    settings: Mapping[str, object] | None = None,
    timings: Mapping[str, float] | None = None,
    sensitivity: bool = False,
    fresh: set[str] | None = None,
    unreadable: Mapping[str, str] | None = None,
) -> str:
    """The text of ``summary.md``.

    Parameters
    ----------
    results : Mapping[str, xr.Dataset]
        The figures' Datasets by name (``fig2`` … ``fig5``), from this run or read back from
        earlier runs' ``figN.nc``.
    settings : Mapping, optional
        Settings shown for a figure that does not record its own (``attrs["reproduce"]``).
    timings : Mapping[str, float], optional
        Wall time of each part computed in this run.
    sensitivity : bool
        A ``sensitivity.md`` lies beside the summary.
    fresh : set of str, optional
        The figures computed in this run (default: all of ``results``); the others are
        labelled as coming from an earlier run.
    unreadable : Mapping[str, str], optional
        Figure files found but not read, with the reason.

    Returns
    -------
    str
        Markdown.
    """
    fresh = set(results) if fresh is None else set(fresh)
    lines = ["# Reproduction of Rosman, Figures 2–5", ""]
    ran = sorted({domain_of(ds) for ds in results.values()})
    judging = _judging()
    names = " and ".join(f"the {spec.name}'s" for spec in judging) or "no domain's"
    if ran:
        default = get_spec()
        lines += [
            "Domain: " + "; ".join(
                f"{name}" + ("" if (name, fs) == (default.name, default.full_sets[0])
                             else f" (φ_full = {fs})")
                for name, fs in ran
            ) + f". The paper's claims are judged on {names} figures only.",
            "",
        ]  # fmt: skip
    lines += preset_lines(results, settings)
    lines += ["What each figure shows and the settings it ran with: [Figures](#figures).", ""]
    rows = claims(results)
    judged = _judged(results)
    specs = list({domain_of(ds)[0]: _spec_of(ds) for ds in judged.values()}.values())
    if judged:
        lines += [
            "## The paper's claims, judged on this run",
            "",
            *[spec.claims_note for spec in specs if spec.claims_note],
            "",
            "| claim of the paper | measured | margin | holds |",
            "|---|---|---|---|",
        ]
        for claim, measured, margin, holds in rows:
            verdict = "yes" if holds else "**no**"
            lines.append(f"| {claim} | {measured} | {format_margin(margin)} | {verdict} |")
    differ = [c.claim for c in rows if not c.holds]
    lines += ["", "## Where these results differ from the paper", ""]
    if not judged:
        where = " or ".join(f"the {spec.name} domain, {spec.help}" for spec in judging)
        lines.append(
            f"Not judged: no figure here ran on {where or 'a domain with claims'} (its claims "
            "are about that domain's features)."
        )
    elif differ:
        lines += [f"- {c}" for c in differ]
        small = [k for k, ds in judged.items() if _origin(ds, settings).get("scale") != "paper"]
        if small:
            lines += [
                "",
                f"{', '.join(small)} ran smaller than the paper (10 runs, 80 training policies, "
                "30 tasks); rerun with `--scale paper` before reading a difference as real.",
            ]
    else:
        lines.append("None: every claim checked holds.")
    for spec in specs:
        if spec.summary_lines is not None:
            lines += spec.summary_lines(
                {k: ds for k, ds in judged.items() if domain_of(ds)[0] == spec.name})
    lines += domain_lines(results)
    lines += other_preset_lines(results, settings)
    lines += ["", "## Figures", ""]
    lines += figure_lines(results)
    lines += ["", "| figure | from | settings |", "|---|---|---|"]
    for key, ds in results.items():
        origin = _origin(ds, settings)
        command = origin.pop("command", None)
        when = "this run" if key in fresh else "an earlier run"
        source = f"{when} (`{command}`)" if command else when
        shown = ", ".join(f"{k}={v}" for k, v in origin.items()) or "not recorded"
        lines.append(f"| {key} | {source} | {shown} |")
    for key, reason in (unreadable or {}).items():
        lines.append(f"| {key} | {key}.nc could not be read: {reason} | |")
    lines += _band_lines(results)
    lines += ["", "## What was counted", ""]
    for key, ds in results.items():
        lines.append(
            f"- {key}: policy counted = {ds.attrs.get('counted_policy', 'n/a')}; "
            f"states counted = {ds.attrs.get('counted_states', 'n/a')}"
        )
    for spec in specs:
        if spec.counted_note:
            lines += ["", spec.counted_note]
    lines += ["", "## Sensitivity", ""]
    if sensitivity:
        lines.append(
            "How these results depend on the domain and on how policies are counted: "
            "[sensitivity.md](sensitivity.md)."
        )
    else:
        lines.append(
            "The sensitivity study (wall density, grid size, component types, Items definition, "
            "tie counting, all vs visited states) is not in this folder: run "
            "`bayes-featsel reproduce sensitivity --out <this folder>` (a few minutes), then "
            "rerun this command to link it."
        )
    lines += ["", "## Wall time of this run", ""]
    lines += [f"- {k}: {v:.1f} s" for k, v in (timings or {}).items()]
    return "\n".join(lines) + "\n"
