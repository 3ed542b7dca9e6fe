"""How much a domain's selection results depend on choices it leaves open.

Online selection (Algorithm 3, counting each task's optimal policy) is rerun under each
configuration of the domain's :class:`~bayes_featsel.domains.Sensitivity` settings (its
spec's ``sensitivity``; for the default domain :data:`CONFIGS`: the factory's wall form and
density, grid size, number of component types, the Items definition, tie counting, and
counting all states against only the visited ones), and the final selection and Δ_f are
compared with the selection it expects (the paper's N/S/E/W only, for the factory).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import check_int
from bayes_featsel.domains import Sensitivity, get_domain, get_spec
from bayes_featsel.experiments.common import _domain_attrs, _sampling
from bayes_featsel.experiments.figure_file import INT, STR, FileLayout, index, labels
from bayes_featsel.experiments.runner import Executor, spawn_seeds
from bayes_featsel.io.schema import Var
from bayes_featsel.selection.select import select_features

__all__ = ["CONFIGS", "LAYOUT", "render_sensitivity", "sensitivity"]


def _settings(domain: str | None) -> Sensitivity:
    """The sensitivity settings of domain ``domain`` (None: the default domain)."""
    spec = get_spec(domain)
    if spec.sensitivity is None:
        raise ValueError(f"domain {spec.name!r} declares no sensitivity study")
    return spec.sensitivity


#: The default domain's configurations: name → (task options of ``sample_task``, counting
#: options of ``run_online``); each row changes one choice of the default configuration (for
#: the factory, the ``cells`` preset: single-cell walls over 20 % of a 15×15 interior, 8
#: component types, Items = stage).  Empty where the default domain declares no study.
CONFIGS: Mapping[str, tuple[dict[str, Any], dict[str, Any]]] = (
    {} if get_spec().sensitivity is None else get_spec().sensitivity.configs
)


def _selection_run(
    *,
    seed: int,
    tasks: int,
    task_options: Mapping[str, Any],
    counting: Mapping[str, Any],
    domain: str | None = None,
) -> dict[str, np.ndarray]:
    from bayes_featsel.online.loop import run_online

    spec = get_domain(domain)
    features = list(spec.features)
    # selection only needs the counted optimal policies: one plain ε-greedy episode per task
    # is the cheapest learner run_online accepts
    run = run_online(
        tasks, seed=seed, learners="uniform", episodes=1, **_sampling(spec, task_options),
        **counting,
    )  # fmt: skip
    sel = run.selector
    last = sel.history_.isel(task=-1)
    # the threshold-free rule on the run's per-task counts: the task-level predictive
    bayes = select_features(sel.task_counts_, rule="bayes")
    return {
        "delta": last["delta"].sel(feature=features).values,
        "omega": float(last["omega"]),
        "selected": last["selected"].sel(feature=features).values,
        "selected_bayes": np.isin(features, bayes),
    }


_SEEDS = ("config", "seed", "feature")
#: What ``sensitivity.nc`` holds (:mod:`~bayes_featsel.experiments.figure_file`).
LAYOUT = FileLayout(
    coords={"config": labels("config"), "seed": index("seed"), "feature": labels("feature")},
    data_vars={"delta": Var(_SEEDS, "f"), "selected": Var(_SEEDS, "b"),
               "selected_bayes": Var(_SEEDS, "b"), "omega": Var(("config", "seed"), "f")},
    attrs={"tasks": INT, "root_seed": INT, "configs": STR, "domain": STR, "feature_set": STR},
    optional_attrs=("domain", "feature_set"),
)  # fmt: skip


def sensitivity(
    *,
    configs: Mapping[str, tuple[dict[str, Any], dict[str, Any]]] | None = None,
    seeds: int = 5,
    tasks: int = 30,
    seed: int | None = 0,
    executor: Executor | None = None,
    domain: str | None = None,
) -> xr.Dataset:
    """Final online selection and Δ_f under each configuration.

    Parameters
    ----------
    configs : Mapping, optional
        name → (``sample_task`` options, ``SolvedTask.optimal`` options); default the
        domain's (:data:`CONFIGS` for the default domain).
    seeds, tasks : int
        Independent runs per configuration and tasks per run.
    seed : int, optional
        Root seed; every configuration sees the same run seeds.
    executor : Executor, optional
        Where the runs go (default: serially here).
    domain : str, optional
        A registered domain whose spec declares the study (None: the default domain); the
        runs are over its first φ_full.

    Returns
    -------
    xr.Dataset
        ``delta`` and ``selected`` (``config``, ``seed``, ``feature``) after the last task,
        ``omega`` (``config``, ``seed``), and ``selected_bayes``: ``rule="bayes"`` on the
        run's per-task counts (the threshold-free backward search on the leave-one-task-out
        predictive, α⁰ = 0.5), the same tasks as the paper's rule saw.
    """
    settings = _settings(domain)
    spec = get_domain(domain)
    features = list(spec.features)
    configs = dict(settings.configs if configs is None else configs)
    if not configs:
        raise ValueError("configs is empty")
    seeds = check_int(seeds, "seeds", 1)
    tasks = check_int(tasks, "tasks", 1)
    run_seeds = spawn_seeds(seed, seeds)
    jobs = [
        {"seed": s, "tasks": tasks, "task_options": dom, "counting": cnt, "domain": spec.name}
        for dom, cnt in configs.values()
        for s in run_seeds
    ]
    res = (executor or Executor("serial")).map(_selection_run, jobs, desc="sensitivity")
    shape = (len(configs), seeds)
    delta = np.array([r["delta"] for r in res]).reshape(*shape, len(features))
    selected = np.array([r["selected"] for r in res]).reshape(*shape, len(features))
    bayes = np.array([r["selected_bayes"] for r in res]).reshape(*shape, len(features))
    omega = np.array([r["omega"] for r in res]).reshape(shape)
    ds = xr.Dataset(
        {
            "delta": (("config", "seed", "feature"), delta),
            "selected": (("config", "seed", "feature"), selected),
            "selected_bayes": (("config", "seed", "feature"), bayes),
            "omega": (("config", "seed"), omega),
        },
        coords={"config": list(configs), "seed": np.arange(seeds), "feature": features},
    )
    ds.attrs = {"tasks": tasks, "root_seed": -1 if seed is None else seed,
                "configs": repr(configs), **_domain_attrs(spec)}  # fmt: skip
    return ds


#: How the table counts the features of the selection it expects ("top four Δ_f").
_COUNT_WORDS = ("one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")


def render_sensitivity(ds: xr.Dataset) -> str:
    """The markdown table of ``sensitivity.md``.

    Its columns are those of the domain's :class:`~bayes_featsel.domains.Sensitivity`
    settings (the domain of ``ds.attrs["domain"]``, else the default domain).
    """
    settings = _settings(ds.attrs.get("domain"))
    label, k = settings.expected_label, len(settings.expected)
    expected = np.isin(ds["feature"].values.tolist(), settings.expected)
    top = _COUNT_WORDS[k - 1] if 0 < k <= len(_COUNT_WORDS) else str(k)
    n = ds.sizes["seed"]
    header = [
        "configuration", f"exactly {label} selected", f"top {top} Δ_f = {label}",
        "mean # selected", *(f"{f} Δ/ω" for f in settings.ratios),
        *(f"max {name} Δ/ω" for name in settings.max_ratios), f"exactly {label}, rule=bayes",
        "mean # selected, rule=bayes",
    ]  # fmt: skip
    lines = [
        "# Sensitivity of online feature selection",
        "",
        f"Algorithm 3 with the paper's ω = mean plug-in Δ_f, counting each task's optimal "
        f"policy, after {ds.attrs['tasks']} tasks; {n} seeds per row (the same seeds in every "
        "row). Δ/ω is the mean over seeds of a feature's Δ_f divided by the threshold ω. "
        "The rule=bayes columns are the threshold-free selection on the same runs' per-task "
        "counts (a backward search on the leave-one-task-out predictive, α⁰ = 0.5).",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for cfg in ds["config"].values:
        sub = ds.sel(config=cfg)
        sel = sub["selected"].values
        exact = int((sel == expected).all(axis=1).sum())
        bayes = sub["selected_bayes"].values
        exact_bayes = int((bayes == expected).all(axis=1).sum())
        top_k = sum(set(np.argsort(-d)[:k]) == set(np.flatnonzero(expected))
                    for d in sub["delta"].values)  # fmt: skip
        # ω = 0 only when every Δ_f is 0: report the ratio as 0 there rather than inf/NaN
        omega = sub["omega"].where(sub["omega"] > 0)
        ratio = (sub["delta"] / omega).fillna(0.0).mean("seed")
        cells = [
            cfg, f"{exact}/{n}", f"{top_k}/{n}", f"{sel.sum(axis=1).mean():.1f}",
            *(f"{float(ratio.sel(feature=f)):.2f}" for f in settings.ratios),
            *(f"{float(ratio.sel(feature=list(group)).max()):.2f}"
              for group in settings.max_ratios.values()),
            f"{exact_bayes}/{n}", f"{bayes.sum(axis=1).mean():.1f}",
        ]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
