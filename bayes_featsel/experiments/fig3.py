"""Figure 3: the importance Δ_f of each feature within each feature set (Algorithm 2)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import xarray as xr

from bayes_featsel._checks import check_int
from bayes_featsel.counts._count import keep
from bayes_featsel.domains import FigureSettings, get_domain
from bayes_featsel.experiments.common import _counted, _domain_attrs, training_counts
from bayes_featsel.experiments.figure_file import (
    FLOAT,
    INT,
    PROVENANCE,
    STR,
    FileLayout,
    labels,
)
from bayes_featsel.experiments.figures import Figure, RunContext, new_figure
from bayes_featsel.io.schema import Var, attr_str
from bayes_featsel.selection.importance import feature_importance
from bayes_featsel.selection.select import apply_rule

__all__ = ["FIGURE", "fig3"]


def fig3(
    *,
    training_policies: int = 80,
    seed: int | None = 0,
    task_options: Mapping[str, Any] | None = None,
    states: str = "all",
    prior: float = 0.5,
    domain: str | None = None,
    feature_set: str | None = None,
    policy: str = "optimal",
    policy_episodes: int = 100,
) -> xr.Dataset:
    """Figure 3: importance Δ_f of each feature within each of φ1–φ4 (Algorithm 2).

    Parameters
    ----------
    training_policies : int
        Optimal policies of random tasks counted into α (paper 80).
    seed : int, optional
        Seed of the tasks.
    task_options : Mapping, optional
        Options of :func:`~bayes_featsel.domains.factory.sample_task`.
    states : {"all", "visited"}
        Which states are counted.
    prior : float
        α⁰ of the posterior of Δ_f (model (b), on every cell).
    domain, feature_set : str, optional
        A registered domain and its φ_full (None: the defaults,
        :mod:`~bayes_featsel.experiments.common`): the sets are its settings' importance
        sets (the factory's ``phi5x5`` adds a ``phi5x5`` row over all 26 features).
    policy, policy_episodes
        How the training tasks are solved, as in :func:`fig2`.

    Returns
    -------
    xr.Dataset
        Dims (``feature_set``, ``feature``) over all of φ_full (the factory's ten):
        ``plugin`` (the paper's Δ_f), ``posterior`` and ``posterior_sd`` (mean and sd of the
        coherent posterior of Δ_f, model (b): ≥ 0 in every draw, a band rather than a test),
        ``member`` (bool: the feature is in the set; other cells are NaN), ``selected``
        (Algorithm 2, ω = mean).
    """
    spec = get_domain(domain, feature_set)
    training_policies = check_int(training_policies, "training_policies", 1)
    task_options = spec.options(task_options)
    counts = training_counts(training_policies, seed, task_options=task_options, states=states,
                             domain=domain, feature_set=feature_set, policy=policy,
                             policy_episodes=policy_episodes)  # fmt: skip
    sets = list(spec.importance_sets)
    per_set = []
    for name in sets:
        sub = keep(counts, spec.feature_sets[name])
        plug = feature_importance(sub)
        post = feature_importance(sub, method="posterior", prior=prior)
        per_set.append(
            xr.Dataset(
                {
                    "plugin": plug["delta"],
                    "posterior": post["delta"],
                    "posterior_sd": post["delta_sd"],
                    "selected": ("feature", apply_rule(plug, "mean").support),  # Algorithm 2
                }
            )
        )
    # outer join over the features: a feature outside a set is NaN there
    ds = xr.concat(per_set, dim="feature_set", join="outer").assign_coords(feature_set=sets)
    ds = ds.reindex(feature=list(spec.features)).drop_attrs()
    ds["member"] = ds["plugin"].notnull()
    ds["selected"] = ds["selected"].fillna(False).astype(bool)
    ds = ds[["plugin", "posterior", "posterior_sd", "member", "selected"]]
    ds["plugin"].attrs = {"long_name": "plug-in Δ_f (Eq. 5)", "units": "bits"}
    ds["posterior"].attrs = {
        "long_name": "posterior mean Δ_f (model (b): one Dirichlet per coarse context)",
        "units": "bits",
    }
    ds["posterior_sd"].attrs = {"long_name": "posterior sd of Δ_f", "units": "bits"}
    ds.attrs = {
        "figure": "fig3",
        "training_policies": training_policies,
        "seed": -1 if seed is None else seed,
        "prior": float(prior),
        "counted_policy": _counted(policy, policy_episodes),
        "counted_states": states,
        "task_options": repr(task_options),
        "n_observed_contexts": _observed_contexts(counts),
        **_domain_attrs(spec),
    }
    return ds


def _observed_contexts(counts: Any) -> int:
    """Contexts φ with some count (the stored rows of sparse counts hold mass)."""
    if isinstance(counts, xr.DataArray):
        return int((counts.sum("action") > 0).sum())
    return int((counts.rows.sum(1) > 0).sum())


def _run(ctx: RunContext) -> xr.Dataset:
    return ctx.compute("fig3", fig3, training_policies=ctx.settings["training_policies"],
                       seed=ctx.seed, **ctx.on, **ctx.learned)  # fmt: skip


def _draw(ds: xr.Dataset, band: str) -> Any:
    from bayes_featsel.plots import plot_fig3

    fig, axes = new_figure(2)
    plot_fig3(ds, axes[0])
    plot_fig3(ds, axes[1], variable="posterior")
    return fig


def _describe(ds: xr.Dataset) -> str:
    return ("feature importance Δ_f, in bits (how much the entropy of the action prior "
            "rises when feature f is marginalised out, Eq. 5), of each feature within "
            "each feature set, one colour per set, the plug-in value left and the "
            "posterior mean ± 1 sd right: a taller bar is a more important feature, "
            "and Algorithm 2 keeps the features whose Δ_f reaches ω, the mean Δ_f of "
            "the set")  # fmt: skip


def _measure(ds: xr.Dataset, settings: FigureSettings) -> list[str]:
    full = ds["feature_set"].values.tolist()[-1]
    plug = ds["plugin"].sel(feature_set=full).to_series().sort_values(ascending=False)
    kept = [f for f in ds["feature"].values.tolist()
            if bool(ds["selected"].sel(feature_set=full, feature=f))]  # fmt: skip
    return [
        f"- Fig. 3, plug-in Δ_f (bits) within {full}, high to low: "
        + ", ".join(f"{f} {v:.4f}" for f, v in plug.items()),
        f"- Fig. 3, Algorithm 2 (ω = mean Δ_f) on {full} keeps {kept}",
    ]


_DIMS = ("feature_set", "feature")
_DELTA = {"long_name": STR, "units": STR}
#: What ``fig3.nc`` holds (:mod:`~bayes_featsel.experiments.figure_file`).
LAYOUT = FileLayout(
    coords={"feature_set": labels("feature_set"), "feature": labels("feature")},
    data_vars={
        "plugin": Var(_DIMS, "f", _DELTA),
        "posterior": Var(_DIMS, "f", _DELTA),
        "posterior_sd": Var(_DIMS, "f", _DELTA),
        "member": Var(_DIMS, "b"),
        "selected": Var(_DIMS, "b"),
    },
    attrs={"figure": attr_str(choices=("fig3",)), "training_policies": INT, "seed": INT,
           "prior": FLOAT, "counted_policy": STR, "counted_states": STR, "task_options": STR,
           "n_observed_contexts": INT, **PROVENANCE},
    optional_attrs=tuple(PROVENANCE),
)  # fmt: skip

FIGURE = Figure("fig3", _run, _draw, _describe, _measure, uses=("training_policies",),
                layout=LAYOUT)  # fmt: skip
