r"""MiniGrid DoorKey end to end: which cells of its egocentric 7×7 view an agent needs.

:func:`minigrid_study` runs the paper's pipeline on a benchmark domain: the registered
:class:`~bayes_featsel.domains.ViewBenchmark` (:func:`~bayes_featsel.domains.get_benchmark`),
MiniGrid's DoorKey (:mod:`bayes_featsel.domains.minigrid`; needs the extra
``bayes_featsel[minigrid]``):

1. **Tasks.**  Each seed of ``MiniGrid-DoorKey-{size}x{size}-v0`` is one task (one layout),
   planned exactly by breadth-first search
   (:func:`~bayes_featsel.domains.minigrid.plan_doorkey`):
   every reachable state, its tie-aware optimal actions, and the Domain tables under the
   stated reward (−1 a step, +1 for the step that enters the goal).
2. **Counts** α over the 50 view features (49 cells' object types and ``Carrying``), sparse
   (6⁴⁹·2 contexts), one ``task`` slice per layout, in two ways (``counting``):

   - ``"all_states"``: every reachable non-terminal state once, as the factory counts all
     states (:func:`state_counts`, :func:`bayes_featsel.count_actions`);
   - ``"optimal_paths"``: the visits of episodes on the real gymnasium env that follow the
     optimal actions, ties broken uniformly at random (:func:`path_counts`,
     :func:`bayes_featsel.collect_counts`), about as many states an episode as the plan has
     steps.
3. **Selection** by the paper's rule (Algorithm 2: plug-in Δ_f, keep Δ_f ≥ ω = mean Δ_f,
   ``rule="mean"``) and by the threshold-free ``rule="bayes"`` (task-level predictive,
   backward search), in each of ``runs`` independent runs of ``n_tasks`` fresh layouts.  The
   share of runs that keep a cell and the mean Δ_f are drawn on the 7×7 view
   (:func:`plot_view`).
4. **Transfer.**  ε-QPAP (Algorithm 1, :func:`bayes_featsel.q_learning` with ``theta=``,
   the compiled kernel) learns ``heldout`` new layouts, with the action prior θ of the
   selected cells, against uniform exploration (plain ε-greedy), with common random numbers
   (the same learning seeds for every prior); :func:`early_returns` summarises the early
   return with standard errors.

Returns are under the tables' reward: a plan of ``L`` steps returns ``2 − L``, and an
episode cut at MiniGrid's own step limit (``10·size²``) returns ``−10·size²``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import SeedLike, check_int, check_real, check_seed
from bayes_featsel.collect import collect_counts
from bayes_featsel.counts._count import count_actions, keep
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.domains import ViewBenchmark, get_benchmark
from bayes_featsel.priors import prior_table
from bayes_featsel.rl import q_learning
from bayes_featsel.selection.importance import feature_importance
from bayes_featsel.selection.select import select_features

__all__ = [
    "COUNTING",
    "RULES",
    "early_returns",
    "minigrid_study",
    "path_counts",
    "plan_tasks",
    "plot_view",
    "state_counts",
    "view_grid",
]

#: The two ways of counting: every reachable state, or the visits of optimal episodes.
COUNTING = ("all_states", "optimal_paths")
#: The selection rules compared: the paper's Algorithm 2 and the threshold-free rule.
RULES = ("mean", "bayes")


def _benchmark() -> ViewBenchmark:
    """The registered view benchmark: DoorKey's (``bayes_featsel.domains.minigrid.BENCHMARK``)."""
    return get_benchmark(ViewBenchmark)


def plan_tasks(seeds: Sequence[int], *, size: int = 6, door_state: bool = False) -> list:
    """Plan the DoorKey layouts of ``seeds`` (:func:`.plan_doorkey`).

    Parameters
    ----------
    seeds : sequence of int
        Reset seeds, one layout (task) each; no repeats.
    size : int, default 6
        Side of the grid.
    door_state : bool, default False
        Observations that tell open, closed and locked doors apart.

    Returns
    -------
    list of DoorKeyTask
    """
    seeds = [check_int(s, "seeds[i]", 0, 2**63 - 1) for s in seeds]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must not repeat (they label the tasks), got {seeds}")
    plan = _benchmark().plan
    return [plan(s, size=size, door_state=door_state) for s in seeds]


def _check_tasks(tasks: Any) -> list:
    tasks = list(tasks)
    kind = _benchmark().task_type
    if not tasks:
        raise ValueError(f"tasks is empty: give at least one {kind.__name__}")
    bad = [type(t).__name__ for t in tasks if not isinstance(t, kind)]
    if bad:
        raise TypeError(f"tasks must be {kind.__name__} objects (plan_tasks), got {bad[0]}")
    values = [t.observations.attrs["values"] for t in tasks]
    if any(v != values[0] for v in values):
        raise ValueError("tasks mix door_state=True and False observations; plan them alike")
    seeds = [t.seed for t in tasks]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"tasks repeat a seed (seeds label the task dim): {seeds}")
    return tasks


def state_counts(tasks: Sequence[Any]) -> SparseCounts:
    """α over every reachable non-terminal state of each task (Eq. 1, one visit per state).

    Parameters
    ----------
    tasks : sequence of DoorKeyTask
        Planned layouts; the ``task`` labels are their seeds.

    Returns
    -------
    SparseCounts
        Dims ``("task", *features, "action")`` (a ``task`` dim even for one task);
        ``attrs["visits"]``: the states counted.
    """
    tasks = _check_tasks(tasks)
    actions = list(_benchmark().actions)
    counts = None
    for task in tasks:
        optimal = xr.DataArray(task.optimal, dims=("state", "action"), coords={"action": actions})
        counts = count_actions(
            task.observations, optimal, values=task.observations.attrs["values"],
            counts=counts, task=task.seed, sparse=True,
        )  # fmt: skip
    visits = sum(int((~t.terminal).sum()) for t in tasks)
    counts.attrs = {**counts.attrs, "counting": "all_states", "visits": visits}
    return counts


def path_counts(tasks: Sequence[Any], *, episodes: int, seed: SeedLike) -> SparseCounts:
    """α on the optimal paths: ``episodes`` episodes a task on the real env (Eq. 1, per visit).

    Each task's real gymnasium env (:func:`~bayes_featsel.domains.minigrid.make_env`, reset
    to its own layout) is played by :func:`bayes_featsel.collect_counts`, following the
    planner's optimal actions (``task.optimal[info["state"]]``), ties broken uniformly at
    random; the features are :func:`~bayes_featsel.domains.minigrid.view_features` of the
    env's own observation.

    Parameters
    ----------
    tasks : sequence of DoorKeyTask
        Planned layouts; the ``task`` labels are their seeds.
    episodes : int
        Episodes per task (≥ 1).
    seed : int or np.random.Generator
        The collector's randomness (the tie-breaking).

    Returns
    -------
    SparseCounts
        Dims ``("task", *features, "action")`` when there are two or more tasks;
        ``attrs["visits"]``: the visits counted.
    """
    tasks = _check_tasks(tasks)
    bench = _benchmark()
    policies = {t.seed: (lambda obs, info, t=t: t.optimal[info["state"]]) for t in tasks}
    counts = collect_counts(
        [bench.make_env(t) for t in tasks], bench.observer(tasks[0]), policies,
        episodes=episodes, seed=seed, values=tasks[0].observations.attrs["values"],
        sparse=True, actions=list(bench.actions),
    )  # fmt: skip
    counts.attrs = {**counts.attrs, "counting": "optimal_paths"}
    return counts


def _prior(counts: SparseCounts, selected: list, task: Any, alpha0: float) -> np.ndarray:
    """θ_φ̃(s) of every state of ``task`` from the counts of the selected features only."""
    if not selected:  # no feature: one row, the action marginal over every context
        total = counts.rows.sum(axis=0) + alpha0
        row = total / total.sum() if total.sum() > 0 else np.full(total.size, 1 / total.size)
        return np.tile(row, (task.n_states, 1))
    return prior_table(keep(counts, selected), task.observations, prior=alpha0)


def _tasks_table(tasks: list, role: list[int]) -> xr.Dataset:
    live = [~t.terminal for t in tasks]
    return xr.Dataset(
        {
            "n_states": ("seed", [t.n_states for t in tasks]),
            "n_live": ("seed", [int(m.sum()) for m in live]),
            "plan_steps": ("seed", [len(t.plan) for t in tasks]),
            "tie_share": ("seed", [t.tie_share for t in tasks]),
            "n_views": ("seed", [t.n_views for t in tasks]),
            "plan_seconds": ("seed", [t.seconds for t in tasks]),
            "run_of_seed": ("seed", role),
        },
        coords={"seed": [t.seed for t in tasks]},
    )


def minigrid_study(
    n_tasks: int = 30,
    heldout: int = 10,
    *,
    size: int = 6,
    runs: int = 3,
    path_episodes: int = 10,
    episodes: int = 30,
    learning_seeds: int = 3,
    early: int = 10,
    alpha0: float = 0.0,
    door_state: bool = False,
    seed: SeedLike = 0,
    q_options: Mapping[str, Any] | None = None,
) -> xr.Dataset:
    r"""Which view cells does DoorKey need?  Selection and ε-QPAP transfer, both countings.

    See the module notes for the pipeline.  Run ``r`` counts ``n_tasks`` layouts of its own;
    the ``heldout`` layouts are shared by the runs and are in none of them.

    Parameters
    ----------
    n_tasks : int, default 30
        Training layouts per run (≥ 2: ``rule="bayes"`` leaves one task out).
    heldout : int, default 10
        New layouts learned with each prior (≥ 1).
    size : int, default 6
        Side of the grid (``MiniGrid-DoorKey-6x6-v0``; 8 is the larger setting).
    runs : int, default 3
        Independent runs, each with fresh training layouts (the selection shares).
    path_episodes : int, default 10
        Episodes per task of the optimal-path counting.
    episodes : int, default 30
        Episodes of ε-QPAP per held-out layout and learning seed.
    learning_seeds : int, default 3
        Learning runs per held-out layout (the same seeds for every prior).
    early : int, default 10
        The early return is the mean return of the first ``early`` episodes.
    alpha0 : float, default 0.0
        Hyperprior α⁰ of the action prior θ (:func:`bayes_featsel.prior_table`); contexts
        the training tasks never showed get the uniform θ.
    door_state : bool, default False
        Observations that tell open, closed and locked doors apart.
    seed : int or np.random.Generator, default 0
        The one source of randomness: the layouts, the tie-breaking of the path counts and
        the learning seeds.
    q_options : Mapping, optional
        Options of :func:`~bayes_featsel.q_learning` (defaults: the paper's ε = 0.9,
        α^Q = 0.5, γ = 0.99, decays 0.99; ``max_steps`` MiniGrid's own limit ``10·size²``).

    Returns
    -------
    xr.Dataset
        Per layout (dim ``seed``): ``n_states``, ``n_live`` (non-terminal), ``plan_steps``,
        ``tie_share``, ``n_views``, ``plan_seconds``, ``run_of_seed`` (−1: held out).
        Per run and counting: ``visits``, ``contexts`` (observed contexts), ``delta``
        (plug-in Δ_f in bits, dim ``feature``) and ``selected`` (bool, dim ``rule`` too).
        ``returns`` (``run``, ``prior``, ``heldout``, ``learning_seed``, ``episode``): ε-QPAP
        returns under the tables' reward; ``prior`` is ``"uniform"`` or
        ``"{counting}/{rule}"``.  The ``feature`` dim has ``row`` and ``col`` coords (−1 for
        ``Carrying``).  ``attrs``: the settings and the reward.

    Examples
    --------
    >>> from bayes_featsel.experiments.minigrid import minigrid_study
    >>> ds = minigrid_study(n_tasks=2, heldout=1, runs=1, size=5, episodes=2,
    ...                     learning_seeds=1, early=1, path_episodes=1)
    >>> bool(ds["selected"].sel(feature="View_r5_c3").all())
    True
    """
    n_tasks = check_int(n_tasks, "n_tasks", 2)
    heldout = check_int(heldout, "heldout", 1)
    size = check_int(size, "size", 5)
    runs = check_int(runs, "runs", 1)
    path_episodes = check_int(path_episodes, "path_episodes", 1)
    episodes = check_int(episodes, "episodes", 1)
    learning_seeds = check_int(learning_seeds, "learning_seeds", 1)
    early = check_int(early, "early", 1, episodes)
    alpha0 = check_real(alpha0, "alpha0", 0.0)
    if seed is None:
        raise TypeError("seed must be an int or a numpy.random.Generator (runs must repeat)")
    rng = check_seed(seed)
    q_options = dict(q_options or {})
    if "prior" in q_options or "seed" in q_options:
        raise ValueError("q_options must not set prior or seed (the study sets them)")

    layout_seeds = rng.choice(2**31, size=runs * n_tasks + heldout, replace=False).tolist()
    train_seeds = [layout_seeds[r * n_tasks : (r + 1) * n_tasks] for r in range(runs)]
    test_seeds = layout_seeds[runs * n_tasks :]
    path_streams = rng.spawn(runs)
    q_seeds = rng.integers(2**63, size=(heldout, learning_seeds))

    test_tasks = plan_tasks(test_seeds, size=size, door_state=door_state)
    q_settings = {"max_steps": test_tasks[0].max_steps, **q_options}

    def learn(task: Any, theta: np.ndarray | None, s: int) -> np.ndarray:
        return q_learning(task, episodes, theta=theta, seed=int(s), **q_settings).returns

    uniform = np.array([[learn(t, None, s) for s in q_seeds[i]] for i, t in enumerate(test_tasks)])
    bench = _benchmark()
    features = list(bench.features)
    priors = ["uniform"] + [f"{c}/{r}" for c in COUNTING for r in RULES]
    all_tasks, roles = list(test_tasks), [-1] * heldout
    per_run = []
    for r in range(runs):
        tasks = plan_tasks(train_seeds[r], size=size, door_state=door_state)
        all_tasks += tasks
        roles += [r] * n_tasks
        counted = {
            "all_states": state_counts(tasks),
            "optimal_paths": path_counts(tasks, episodes=path_episodes, seed=path_streams[r]),
        }
        delta = np.zeros((len(COUNTING), len(features)))
        selected = np.zeros((len(COUNTING), len(RULES), len(features)), dtype=bool)
        visits, contexts = np.zeros(len(COUNTING), np.int64), np.zeros(len(COUNTING), np.int64)
        returns = np.zeros((len(priors), heldout, learning_seeds, episodes))
        returns[0] = uniform
        for c, name in enumerate(COUNTING):
            counts = counted[name]
            total = counts.sum("task")
            visits[c] = counts.attrs["visits"]
            contexts[c] = total.n_observed
            delta[c] = feature_importance(counts)["delta"].sel(feature=features).values
            for k, rule in enumerate(RULES):
                keep_f = select_features(counts, rule=rule)
                selected[c, k] = np.isin(features, keep_f)
                p = priors.index(f"{name}/{rule}")
                for i, t in enumerate(test_tasks):
                    theta = _prior(counts, list(keep_f), t, alpha0)
                    returns[p, i] = [learn(t, theta, s) for s in q_seeds[i]]
        per_run.append(
            xr.Dataset(
                {
                    "visits": ("counting", visits),
                    "contexts": ("counting", contexts),
                    "delta": (("counting", "feature"), delta),
                    "selected": (("counting", "rule", "feature"), selected),
                    "returns": (("prior", "heldout", "learning_seed", "episode"), returns),
                }
            )
        )
    ds = xr.concat(per_run, dim="run")
    positions = [bench.cell_position(f) or (-1, -1) for f in features]
    ds = ds.assign_coords(
        run=np.arange(runs),
        counting=list(COUNTING),
        rule=list(RULES),
        feature=features,
        row=("feature", [p[0] for p in positions]),
        col=("feature", [p[1] for p in positions]),
        prior=priors,
        heldout=test_seeds,
        learning_seed=np.arange(learning_seeds),
        episode=np.arange(1, episodes + 1),
    )
    ds = xr.merge([ds, _tasks_table(all_tasks, roles)])
    ds["delta"].attrs = {"long_name": "plug-in Delta_f (Eq. 5)", "units": "bits"}
    ds["returns"].attrs = {"long_name": "undiscounted return", "reward": bench.reward_note}
    ds.attrs = {
        "env_id": bench.env_id(size),
        "size": size,
        "n_tasks": n_tasks,
        "runs": runs,
        "path_episodes": path_episodes,
        "episodes": episodes,
        "early": early,
        "alpha0": alpha0,
        "door_state": int(door_state),
        "reward": bench.reward_note,
        "q_options": repr(q_settings),
    }
    return ds


def early_returns(ds: xr.Dataset, *, early: int | None = None) -> xr.Dataset:
    r"""The early return of each prior, and its gain over uniform, with standard errors.

    The early return of one learning run is its mean return over the first ``early``
    episodes.  Replicates are the (held-out layout, learning seed) pairs, and for the
    selected-cell priors also the runs; the gain over uniform is paired (common random
    numbers: the same layout and learning seed).  Standard errors are sd / √n over the
    replicates, which treats the runs as independent although they share the held-out
    layouts (so they are somewhat too small for the pooled rows).

    Parameters
    ----------
    ds : xr.Dataset
        The result of :func:`minigrid_study`.
    early : int, optional
        Episodes averaged (default ``ds.attrs["early"]``).

    Returns
    -------
    xr.Dataset
        Dim ``prior``: ``mean``, ``se``, ``gain`` (mean minus uniform's, paired), ``gain_se``,
        ``n`` (replicates).
    """
    early = check_int(ds.attrs["early"] if early is None else early, "early", 1,
                      ds.sizes["episode"])  # fmt: skip
    first = ds["returns"].isel(episode=slice(0, early)).mean("episode")
    rows = {k: [] for k in ("mean", "se", "gain", "gain_se", "n")}
    uniform = first.sel(prior="uniform")
    for prior in ds["prior"].values.tolist():
        x = first.sel(prior=prior)
        if prior == "uniform":  # the same in every run: count it once
            x = x.isel(run=0)
        gain = (x - uniform.isel(run=0) if prior == "uniform" else x - uniform).values.ravel()
        x = x.values.ravel()
        n = x.size
        rows["mean"].append(x.mean())
        rows["se"].append(x.std(ddof=1) / math.sqrt(n) if n > 1 else np.nan)
        rows["gain"].append(gain.mean())
        rows["gain_se"].append(gain.std(ddof=1) / math.sqrt(n) if n > 1 else np.nan)
        rows["n"].append(n)
    out = xr.Dataset(
        {k: ("prior", np.asarray(v)) for k, v in rows.items()},
        coords={"prior": ds["prior"].values},
    )
    reward = ds.attrs["reward"] if "reward" in ds.attrs else _benchmark().reward_note
    out.attrs = {"early": early, "reward": reward}
    return out


def view_grid(values: xr.DataArray) -> xr.DataArray:
    """A per-feature value on the 7×7 view: dims ``(row, col)``, ``Carrying`` in attrs.

    Parameters
    ----------
    values : xr.DataArray
        Dim ``feature`` over the view features (e.g. ``ds["delta"].mean("run")``, or the
        selection share ``ds["selected"].mean("run")``), other dims selected away.

    Returns
    -------
    xr.DataArray
        ``(row, col)`` float, row 0 the farthest row ahead, the agent at row 6, column 3;
        NaN for a cell ``values`` lacks; ``attrs["Carrying"]``: the value of ``Carrying``
        (NaN without it).
    """
    if not isinstance(values, xr.DataArray) or values.dims != ("feature",):
        dims = getattr(values, "dims", None)
        raise ValueError(f"values must be an xr.DataArray with the one dim 'feature', got {dims}")
    bench = _benchmark()
    size = bench.view_size
    grid = np.full((size, size), np.nan)
    carrying = np.nan
    for f, v in zip(values["feature"].values.tolist(), values.values.tolist(), strict=True):
        pos = bench.cell_position(f)
        if pos is not None:
            grid[pos] = v
        elif f == bench.carry_feature:
            carrying = float(v)
    return xr.DataArray(
        grid,
        dims=("row", "col"),
        coords={"row": np.arange(size), "col": np.arange(size)},
        attrs={bench.carry_feature: carrying, "long_name": values.attrs.get("long_name", "")},
    )


def plot_view(
    values: xr.DataArray,
    ax: Any = None,
    *,
    title: str | None = None,
    fmt: str = ".2f",
    cmap: str = "viridis",
    vmin: float | None = None,
    vmax: float | None = None,
):
    """Draw a per-feature value on the 7×7 view as a seaborn heatmap (agent marked ▲).

    Parameters
    ----------
    values : xr.DataArray
        Dim ``feature`` (see :func:`view_grid`).
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new figure).
    title : str, optional
        The title; ``Carrying``'s value is appended to it.
    fmt : str, default ".2f"
        Format of the annotations (and of ``Carrying``'s value).
    cmap : str, default "viridis"
        Colour map, passed to :func:`seaborn.heatmap` with ``vmin`` and ``vmax``.
    vmin, vmax : float, optional
        Limits of the colour scale.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt
    import seaborn as sns

    grid = view_grid(values)
    if ax is None:
        _, ax = plt.subplots(figsize=(4.2, 3.8), layout="constrained")
    sns.heatmap(
        grid.to_pandas(), ax=ax, annot=True, fmt=fmt, cmap=cmap, vmin=vmin, vmax=vmax,
        square=True, cbar=True, annot_kws={"fontsize": 7},
    )  # fmt: skip
    bench = _benchmark()
    row, col = bench.agent
    ax.add_patch(plt.Rectangle((col, row), 1, 1, fill=False, edgecolor="red", lw=2))
    ax.set_xlabel(f"view column (agent at {col})")
    ax.set_ylabel(f"view row (agent at {row}, ahead ↑)")
    carry = grid.attrs[bench.carry_feature]
    suffix = "" if math.isnan(carry) else f"  ({bench.carry_feature}: {carry:{fmt}})"
    ax.set_title((title or "") + suffix, fontsize=9)
    return ax
