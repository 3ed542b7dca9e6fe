r"""The online loop of Algorithm 3 on factory tasks, checkpointed after every task.

:func:`run_online` is where the RL layer (through :mod:`bayes_featsel.multitask`) meets the
:class:`~bayes_featsel.online.OnlineFeatureSelector`, which itself knows nothing of RL.  It
lives in its own module so that importing the selector does not import the RL layer.

For task t = 1, 2, … (Algorithm 3, line 4) with one generator from the top:

1. draw the task (a new layout and components, :func:`~bayes_featsel.domains.sample_task`);
2. learn it by ε-QPAP (Algorithm 1, line 5) with the prior θ^{t-1} of each learner asked
   for — ``"adaptive"``: θ_full marginalised onto the features selected after task t−1
   (Algorithm 3); ``"full"``: θ_full over every feature; ``"uniform"``: plain ε-greedy.
   Every learner learns a task with the same seed (common random numbers), and before the
   first task θ^0 is uniform, so all start from plain ε-greedy;
3. count its policy into θ_full (line 6): by default the task's optimal policy (value
   iteration stands in for a learner that converged), or the Q-learned greedy policy at
   the states whose Q-values were updated, over the actions tried there
   (``policy="qlearning"``);
4. re-select the features (line 7; line 8 happens when the next task asks for θ^t);
5. write the checkpoint — selector, generator state and per-task results — to a temporary
   name and rename it onto ``checkpoint``.

A run killed at any point resumes from its last finished task and ends with exactly the
results of an uninterrupted run with the same seed.
"""

from __future__ import annotations

import json
import numbers
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel._checks import check_choice, check_int, check_seed
from bayes_featsel.domains import sample_task
from bayes_featsel.multitask import POLICIES, STATES, TIES, feature_list, solve_task
from bayes_featsel.online import OnlineFeatureSelector

__all__ = ["LEARNERS", "OnlineRun", "run_online"]

#: The learners of a task, by their exploration prior (the curves of the paper's Figure 4).
LEARNERS: tuple[str, ...] = ("uniform", "full", "adaptive")
#: ``format`` attribute of a run checkpoint's root group.
FORMAT = "bayes_featsel.run_online"
FORMAT_VERSION = 1
#: q_learning options that run_online sets itself.
_RESERVED_LEARNING = ("prior", "seed", "episodes", "gamma", "domain")


@dataclass
class OnlineRun:
    """The state of an online run after its last finished task.

    Attributes
    ----------
    selector : OnlineFeatureSelector
        The selector: θ_full (``counts_``), the features kept (``selected_``), ``history_``.
    results : xr.Dataset
        Per task (dim ``task``, 1…t) and learner (dim ``learner``): ``returns``
        (``learner``, ``task``, ``phase``) — the undiscounted return of the first
        (``start``) and of a later (``end``) episode, whose numbers are the coord
        ``episode_number`` — and the learning curves ``episode_returns`` and
        ``episode_steps`` (``learner``, ``task``, ``episode``); ``n_states`` (``task``).
        Select a learner with ``results.sel(learner="adaptive")``.
    rng : np.random.Generator
        The run's generator, where the next task would continue it.
    """

    selector: OnlineFeatureSelector
    results: xr.Dataset
    rng: np.random.Generator

    @property
    def n_tasks(self) -> int:
        """Tasks finished."""
        return int(self.results.sizes.get("task", 0))

    @property
    def history(self) -> xr.Dataset:
        """The selector's history (``selected``, Δ_f, storage) over (``task``, ``feature``)."""
        return self.selector.history_

    def to_dataset(self) -> xr.Dataset:
        """Results and selector history in one Dataset (shared ``task`` coord)."""
        if not self.n_tasks:
            return self.results.copy()
        out = xr.merge([self.results, self.history], combine_attrs="drop_conflicts")
        out.attrs = dict(self.results.attrs)
        return out


# --------------------------------------------------------------------------- validation


def _learners(learners: Any) -> list[str]:
    if isinstance(learners, str):
        learners = [learners]
    if not isinstance(learners, Sequence) or not learners:
        raise ValueError(f"learners must be one or more of {list(LEARNERS)}, got {learners!r}")
    out = [check_choice(m, "learners", LEARNERS) for m in learners]
    if len(set(out)) != len(out):
        raise ValueError(f"learners lists a learner more than once: {out}")
    return out


def _options(options: Any, name: str, reserved: Sequence[str] = ()) -> dict[str, Any]:
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"{name} must be a mapping of keyword arguments, got {options!r}")
    bad = sorted(k for k in options if k in reserved)
    if bad:
        raise ValueError(f"{name}: {bad} are set by run_online itself")
    return dict(options)


def _run_params(**params: Any) -> dict[str, Any]:
    """The settings that define a run, as plain JSON (compared when resuming)."""
    try:
        return io.params_to_json(params, generators="name")
    except TypeError as err:
        raise TypeError(
            f"checkpoint: the run's settings must be JSON-serialisable to be checkpointed ({err})"
        ) from err


# --------------------------------------------------------------------------- results
def _result_row(
    t: int,
    learners: list[str],
    learned: Mapping[str, Any],
    episodes: int,
    later: int,
    n_states: int,
) -> xr.Dataset:
    returns = np.stack([learned[m].learning.returns for m in learners])  # (learner, episode)
    steps = np.stack([learned[m].learning.steps for m in learners]).astype(np.int64)
    ds = xr.Dataset(
        {
            "returns": (("learner", "phase"), returns[:, [0, later - 1]]),
            "episode_returns": (("learner", "episode"), returns),
            "episode_steps": (("learner", "episode"), steps),
            "n_states": ((), np.int64(n_states)),
        },
        coords={
            "learner": learners,
            "phase": ["start", "end"],
            "episode_number": ("phase", np.array([1, later], dtype=np.int64)),
            "episode": np.arange(1, episodes + 1, dtype=np.int64),
        },
    ).expand_dims(task=[t])
    ds["returns"].attrs = {
        "long_name": "undiscounted return",
        "description": "return of the first (start) and a later (end) episode of each task",
    }
    ds["episode_returns"].attrs = {"long_name": "undiscounted return of each episode"}
    ds["episode_steps"].attrs = {"long_name": "steps of each episode"}
    return ds


def _append(results: xr.Dataset | None, row: xr.Dataset) -> xr.Dataset:
    if results is None or not results.sizes.get("task", 0):
        return row
    return xr.concat(
        [results, row], dim="task", data_vars="all", coords="minimal", compat="equals",
        join="exact", combine_attrs="override",
    )  # fmt: skip


def _empty_results(learners: list[str]) -> xr.Dataset:
    return xr.Dataset(coords={"learner": learners})


# --------------------------------------------------------------------------- checkpoints
def _save_checkpoint(path: Path, run: OnlineRun, params: Mapping[str, Any]) -> None:
    root = xr.Dataset(
        attrs={
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "run_params": json.dumps(params),
            "rng_state": io.generator_state(run.rng),
            "n_tasks_done": np.int64(run.n_tasks),
            "description": "checkpoint of bayes_featsel.online_loop.run_online (Algorithm 3)",
        }
    )
    groups = {"/": root, **run.selector.to_groups(), "results": run.results}
    io.save_groups(path, groups)


def _load_checkpoint(path: Path, params: Mapping[str, Any]) -> OnlineRun:
    groups = io.load_groups(path)
    attrs = groups["/"].attrs
    io.check_format(attrs, FORMAT, FORMAT_VERSION, f"checkpoint {str(path)!r}")
    saved = json.loads(attrs["run_params"])
    saved.setdefault("ties", "all")  # checkpoints from before the option counted every tie
    if "methods" in saved:  # checkpoints from before the learner dim was renamed
        saved["learners"] = saved.pop("methods")
    if saved != params:
        keys = sorted(k for k in set(saved) | set(params) if saved.get(k) != params.get(k))
        raise ValueError(
            f"checkpoint {str(path)!r} was made with other settings ({keys} differ: "
            f"{ {k: saved.get(k) for k in keys} } there, { {k: params.get(k) for k in keys} } "
            "now); use another checkpoint path or the same settings"
        )
    selector = OnlineFeatureSelector.from_groups(groups)
    results = groups.get("/results", _empty_results(params["learners"]))
    if "method" in results.dims:
        results = results.rename(method="learner")
    run = OnlineRun(selector, results, io.generator_from_state(attrs["rng_state"]))
    if run.n_tasks != int(attrs["n_tasks_done"]) or selector.n_tasks_ != run.n_tasks:
        raise ValueError(f"checkpoint {str(path)!r} is inconsistent (task counts disagree)")
    return run


# --------------------------------------------------------------------------- the loop
def run_online(
    n_tasks: int,
    *,
    seed: int | np.random.Generator | None = None,
    selector: OnlineFeatureSelector | None = None,
    features: str | Sequence[str] | None = None,
    learners: str | Sequence[str] = "adaptive",
    policy: str = "optimal",
    states: str = "all",
    ties: str = "all",
    episodes: int = 30,
    later_episode: int | None = None,
    gamma: float = 0.99,
    atol: float = 1e-6,
    task_options: Mapping[str, Any] | None = None,
    learning_options: Mapping[str, Any] | None = None,
    checkpoint: str | os.PathLike | None = None,
    callback: Callable[[OnlineRun], Any] | None = None,
) -> OnlineRun:
    r"""Run Algorithm 3 for ``n_tasks`` successive factory tasks, checkpointing each.

    Parameters
    ----------
    n_tasks : int
        Tasks to have finished at the end (a resumed run does only the remaining ones).
    seed : int, np.random.Generator or None
        The one source of randomness: tasks, learning runs, and (when its own ``seed`` is
        not an int) the selector's posterior draws.  With ``checkpoint``, give an int: a
        resumed run continues the generator saved in the file.
    selector : OnlineFeatureSelector, optional
        Template whose parameters the run's selector takes (default: the paper's ω = mean
        plug-in Δ_f); it is not modified.
    features : str or list of str, optional
        φ_full: a key of ``FEATURE_SETS`` or feature names (default: all ten).
    learners : str or list of {"adaptive", "full", "uniform"}, default "adaptive"
        The learners of each task, by exploration prior: θ^{t-1} of the selected features
        (``"adaptive"``, Algorithm 3), θ_full^{t-1} over all of φ_full (``"full"``), none
        (``"uniform"``: plain ε-greedy).  Several learners learn each task with the same
        seed.
    policy : {"optimal", "qlearning"}, default "optimal"
        The policy counted into θ_full (Algorithm 3, line 6): the task's optimal policy by
        value iteration, or the greedy policy of the Q-values learned (by the
        ``"adaptive"`` learner, else the first of ``learners``) at the states they updated,
        its arg-max sets taken over the actions tried there.
    states : {"all", "visited"}, default "all"
        Count at every non-terminal state, or only where greedy rollouts pass
        (:meth:`~bayes_featsel.multitask.SolvedTask.optimal`).
    ties : {"all", "first"}, default "all"
        Count every action of a tied arg-max set (Eq. 1), or only the first
        (:meth:`~bayes_featsel.multitask.SolvedTask.optimal`).
    episodes : int, default 30
        Episodes of ε-QPAP per task (Algorithm 1's K).
    later_episode : int, optional
        The later episode (1-based) whose return is the ``end`` phase (default: the last,
        as the paper's 30th).
    gamma : float, default 0.99
        Discount factor γ of learning and value iteration.
    atol : float, default 1e-6
        Tie tolerance of the counted arg-max sets (Eq. 1).
    task_options : Mapping, optional
        Options of :func:`~bayes_featsel.domains.sample_task` (``shape``, ``wall_density``,
        ``n_types``, ``n_components``, ``items``, ...).
    learning_options : Mapping, optional
        Options of :func:`~bayes_featsel.rl.q_learning` (``epsilon``, ``learning_rate``,
        ``max_steps``, ...).
    checkpoint : str or os.PathLike, optional
        netCDF file of the run's whole state, rewritten atomically after every task.  When
        it exists, the run resumes from its last finished task (the settings must be the
        same, ``n_tasks`` excepted: a finished run can be extended).
    callback : callable, optional
        Called as ``callback(run)`` after each task is finished and checkpointed.

    Returns
    -------
    OnlineRun
        ``selector`` (fitted), ``results`` (returns per task), ``rng``.
    """
    n_tasks = check_int(n_tasks, "n_tasks", 0)
    episodes = check_int(episodes, "episodes", 1)
    later = (
        episodes
        if later_episode is None
        else check_int(later_episode, f"later_episode (episodes={episodes})", 1, episodes)
    )
    feats = feature_list(features, "features")
    learners = _learners(learners)
    check_choice(policy, "policy", POLICIES)
    check_choice(states, "states", STATES)
    check_choice(ties, "ties", TIES)
    task_options = _options(task_options, "task_options")
    learning_options = _options(learning_options, "learning_options", _RESERVED_LEARNING)
    if selector is None:
        selector = OnlineFeatureSelector()
    elif not isinstance(selector, OnlineFeatureSelector):
        raise TypeError(
            f"selector must be an OnlineFeatureSelector, got {type(selector).__name__}"
        )
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable, got {type(callback).__name__}")
    template = selector.get_params()
    if isinstance(seed, np.random.Generator):
        seed_param: Any = "generator"
    else:
        check_seed(seed, "seed")  # validate
        seed_param = None if seed is None else int(seed)
    counted = "adaptive" if "adaptive" in learners else learners[0]
    path = None if checkpoint is None else io.check_path(checkpoint, "checkpoint")
    params = None
    if path is not None:
        params = _run_params(
            seed=seed_param, features=feats, learners=learners, policy=policy, states=states,
            ties=ties, episodes=episodes, later_episode=later, gamma=gamma, atol=atol,
            task_options=task_options, learning_options=learning_options,
            selector=io.params_to_json(template, generators="name"),
        )  # fmt: skip

    if path is not None and path.exists():
        run = _load_checkpoint(path, params)
        if run.n_tasks > n_tasks:
            raise ValueError(
                f"n_tasks={n_tasks} but checkpoint {str(path)!r} already holds "
                f"{run.n_tasks} finished tasks"
            )
    else:
        rng = check_seed(seed, "seed")
        # Line 2: θ_full^0 holds no counts; the selector's own draws get a seed from the top.
        selector_seed = int(rng.integers(2**63))
        if isinstance(template["seed"], numbers.Integral) and not isinstance(
            template["seed"], bool
        ):
            selector_seed = int(template["seed"])
        sel = OnlineFeatureSelector(**{**template, "seed": selector_seed})
        run = OnlineRun(sel, _empty_results(learners), rng)

    rng, sel = run.rng, run.selector
    results = run.results
    attrs = {
        "episodes": np.int64(episodes),
        "later_episode": np.int64(later),
        "counted_policy": "optimal (value iteration)"
        if policy == "optimal"
        else f"Q-learned greedy policy of the {counted!r} learner at updated states "
        "(arg-max over the actions tried)",
        "counted_states": states,
        "counted_ties": ties,
        "features": json.dumps(feats),
    }  # fmt: skip
    results.attrs = dict(attrs)
    while run.n_tasks < n_tasks:
        t = run.n_tasks + 1
        domain = sample_task(rng, **task_options)  # line 4: a new task
        obs = domain.observations.sel(feature=feats)
        q_seed = int(rng.integers(2**63))  # one seed: the learners differ only by their prior
        learned = {}
        for m in learners:  # line 5: learn π^t with θ^{t-1} by ε-QPAP (Algorithm 1)
            theta = _exploration_prior(sel, m, obs, feats, domain.actions)
            learned[m] = solve_task(
                domain, policy="qlearning", gamma=gamma, episodes=episodes, prior=theta,
                seed=q_seed, **learning_options,
            )  # fmt: skip
        if policy == "optimal":
            solved = solve_task(domain, gamma=gamma)
        else:
            solved = learned[counted]
        # lines 6–7: θ_full^t and φ^t (line 8, θ^t, is taken by the next task's prior)
        sel.partial_fit(obs, solved.optimal(states=states, ties=ties, atol=atol))
        row = _result_row(t, learners, learned, episodes, later, domain.n_states)
        results = _append(results, row)
        results.attrs = dict(attrs)
        run = OnlineRun(sel, results, rng)
        if path is not None:
            _save_checkpoint(path, run, params)
        if callback is not None:
            callback(run)
    return OnlineRun(sel, results, rng)



def _exploration_prior(
    sel: OnlineFeatureSelector, learner: str, obs: xr.DataArray, features: list, actions: Any
) -> np.ndarray | None:
    """θ^{t-1} for one learner: None means uniform exploration (plain ε-greedy)."""
    if learner == "uniform":
        return None
    if not sel.is_fitted:  # θ^0: no counts yet (Algorithm 3, lines 2–3)
        if np.ndim(sel.table_prior) == 0:
            return None  # uniform θ^0: plain ε-greedy, the same run as "uniform"
        return sel.prior_table(obs, actions=list(actions))  # the normalised α⁰
    labels = sel.counts_["action"].values.tolist()
    if labels != list(actions):
        raise ValueError(f"the selector's actions {labels} differ from the task's {actions}")
    if learner == "full":
        return sel.prior_table(obs, features=features)
    return sel.prior_table(obs)
