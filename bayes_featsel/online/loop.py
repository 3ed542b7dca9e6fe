r"""The online loop of Algorithm 3 on successive tasks, checkpointed after every task.

:func:`run_online` is where the RL layer (through :mod:`bayes_featsel.multitask`) meets the
:class:`~bayes_featsel.OnlineFeatureSelector`, which itself knows nothing of RL.  It
lives in its own module so that importing the selector does not import the RL layer.

For task t = 1, 2, … (Algorithm 3, line 4) with one generator from the top:

1. draw the task: by default from the default domain's ``sample_task``
   (:func:`~bayes_featsel.domains.get_domain`; the factory's: a new layout and components),
   or any :class:`~bayes_featsel.Domain` from ``run_online(task_sampler=...)``;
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
5. every ``checkpoint_every`` tasks and after the last, write the checkpoint — selector,
   generator state and per-task results — encoded in memory, to a temporary name, renamed
   onto ``checkpoint``.

A run killed at any point resumes from its last checkpoint and ends with exactly the
results of an uninterrupted run with the same seed.  The run holds the checkpoint's lock
(:func:`bayes_featsel.io.lock`) from start to end, so a second run on the same file fails
at once; a write that fails (a full disk) raises :class:`CheckpointError`, which carries
the run's state.  A checkpoint is verified (checksum) and validated as user input before
the first task is computed (:mod:`bayes_featsel.online.run_file`).
"""

from __future__ import annotations

import contextlib
import json
import numbers
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel._checks import check_choice, check_int, check_seed
from bayes_featsel.domains import Domain, TaskSampler, get_domain, get_spec
from bayes_featsel.multitask import (
    POLICIES,
    STATES,
    TIES,
    _observed_features,
    feature_list,
    solve_task,
)
from bayes_featsel.online.run_file import (
    RunSettings,
    empty_results,
    load_checkpoint,
    save_checkpoint,
)
from bayes_featsel.online.selector import OnlineFeatureSelector

__all__ = ["LEARNERS", "CheckpointError", "OnlineRun", "run_online"]

#: The learners of a task, by their exploration prior (the curves of the paper's Figure 4).
LEARNERS: tuple[str, ...] = ("uniform", "full", "adaptive")
#: q_learning options that run_online sets itself.
_RESERVED_LEARNING = ("theta", "seed", "episodes", "gamma", "domain")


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
    settings : dict or None
        The settings of :func:`run_online` that made it (plain JSON, as its checkpoint
        records them), which :meth:`save` writes; None when they are not JSON-serialisable.
    """

    selector: OnlineFeatureSelector
    results: xr.Dataset
    rng: np.random.Generator
    settings: dict[str, Any] | None = field(default=None, repr=False, compare=False)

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

    def save(self, path: str | os.PathLike) -> Path:
        """Write this run as a checkpoint that ``run_online(checkpoint=path)`` resumes.

        For the run carried by a :class:`CheckpointError`: save it elsewhere, or to the
        same file once there is room.  The file's lock is held while writing.

        Parameters
        ----------
        path : str or os.PathLike
            Destination (replaced as a whole, atomically).

        Returns
        -------
        pathlib.Path
            The checkpoint written, which ``run_online(checkpoint=...)`` resumes.

        Raises
        ------
        OSError
            The write failed (naming the file, which is left as it was);
            :class:`~bayes_featsel.io.LockedError` when a run holds the file.
        ValueError
            The run has no recorded settings (it was not made by :func:`run_online`).
        """
        if self.settings is None:
            raise ValueError(
                "this run has no recorded settings (only a run made by run_online with "
                "JSON-serialisable settings can be saved as a checkpoint)"
            )
        path = io.check_path(path, "path")
        with io.lock(path):
            save_checkpoint(path, self, self.settings)
        return path


class CheckpointError(OSError):
    """A checkpoint could not be written; nothing learned is lost.

    An ``OSError`` with the errno of the failure (``ENOSPC``, ``EFBIG``, ...) and
    ``filename`` the checkpoint, which still holds the previous checkpoint.

    Attributes
    ----------
    run : OnlineRun
        The run after its last finished task, in memory: ``err.run.save(other_path)``
        keeps it, and a run resumed from that file goes on from there.
    """

    def __init__(self, *args: Any, run: OnlineRun | None = None):
        super().__init__(*args)
        self.run = run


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
    checkpoint_every: int = 1,
    callback: Callable[[OnlineRun], Any] | None = None,
    task_sampler: TaskSampler | None = None,
) -> OnlineRun:
    r"""Run Algorithm 3 for ``n_tasks`` successive tasks, checkpointing as it goes.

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
        plug-in Δ_f); it is not modified.  Its ``prior`` and ``theta_prior`` are checked
        before any task (a θ table is a ``TypeError``, a prior with the plug-in method a
        ``ValueError``).
    features : str or list of str, optional
        φ_full: the name of one of the default domain's feature sets
        (:func:`~bayes_featsel.multitask.feature_list`: the factory's ``"phi1"`` …
        ``"phi4"``) or feature names (default: every feature of the default domain's first
        φ_full, the factory's ten).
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
        Options of the default sampler, the default domain's ``sample_task`` (the
        factory's :func:`~bayes_featsel.sample_task`: ``shape``, ``wall_density``,
        ``n_types``, ``n_components``, ``items``, ...), over its first φ_full's own; an
        error together with ``task_sampler``.  Where the domain has presets and the options
        name none (:meth:`~bayes_featsel.domains.DomainSpec.named_preset`), the run adds
        its default preset, and records it.
    learning_options : Mapping, optional
        Options of :func:`~bayes_featsel.q_learning` (``epsilon``, ``learning_rate``,
        ``max_steps``, ...).
    checkpoint : str or os.PathLike, optional
        netCDF file of the run's whole state (a checksum header, then HDF5:
        ``docs/file_format.md``), rewritten atomically.  When it exists, the run resumes
        from its last checkpointed task.  The settings must be the same, ``n_tasks`` and
        ``checkpoint_every`` excepted (a finished run can be extended); so must the
        selector's stored parameters, except its ``seed``, which the run fills in itself
        (the template's when it is an int, else an int drawn from the run's generator).
        The file is verified (checksum) and validated whole before any task is computed;
        only the current format version is read (another version is an
        :class:`~bayes_featsel.io.InvalidFileError` naming it).  The run holds the advisory lock
        ``<checkpoint>.lock`` from start to end (a second run on the file fails at once,
        naming the holder's pid), and removes the temporary files that killed writes of
        this checkpoint left beside it.
    checkpoint_every : int, default 1
        Write the checkpoint after every ``checkpoint_every``-th task and after the last
        (for runs where a save costs more than a task; a resumed run redoes at most
        ``checkpoint_every - 1`` tasks, with the same results).
    callback : callable, optional
        Called as ``callback(run)`` after each task is finished (and checkpointed, when a
        checkpoint is due).
    task_sampler : callable, optional
        ``task_sampler(rng) -> Domain`` (a :data:`~bayes_featsel.domains.TaskSampler`):
        draws each new task from the run's generator, which must be its only source of
        randomness.  It may return any :class:`~bayes_featsel.Domain` (checked by
        its attributes); the features (``features``) must be features of its observations,
        and a str or None ``features`` names features of the default domain: name them for
        another domain.  Default: the default domain's ``sample_task(rng, **task_options)``
        (the factory's).  A checkpoint records a custom
        sampler by its qualified name (``"module:qualname"``) and a resumed run must pass a
        sampler of the same name; the name cannot tell two lambdas (``"<lambda>"``) or two
        ``functools.partial`` objects apart, so keeping the same sampler for one checkpoint
        is up to the caller.  A run without a custom sampler records none, so a
        checkpoint made with one does not resume without it, nor the other way round.

    Returns
    -------
    OnlineRun
        ``selector`` (fitted), ``results`` (returns per task), ``rng``.

    Raises
    ------
    CheckpointError
        A checkpoint write failed (e.g. a full disk): an ``OSError`` naming the file, which
        still holds the previous checkpoint; ``err.run`` is the run after its last task.
    bayes_featsel.io.LockedError
        Another run holds the checkpoint.
    bayes_featsel.io.InvalidFileError
        The checkpoint is corrupt, edited or not a checkpoint (a ``ValueError`` naming it).
    """
    n_tasks = check_int(n_tasks, "n_tasks", 0)
    episodes = check_int(episodes, "episodes", 1)
    later = (
        episodes
        if later_episode is None
        else check_int(later_episode, f"later_episode (episodes={episodes})", 1, episodes)
    )
    if task_sampler is None:
        feats = feature_list(features, "features")
    elif not callable(task_sampler):
        raise TypeError(
            f"task_sampler must be a callable (rng) -> Domain, got {type(task_sampler).__name__}"
        )
    elif task_options is not None:
        raise ValueError(
            "task_options are options of the default sampler (sample_task): give them, or "
            "a task_sampler (that sets its own options), not both"
        )
    else:
        feats = _sampler_features(features)
    learners = _learners(learners)
    check_choice(policy, "policy", POLICIES)
    check_choice(states, "states", STATES)
    check_choice(ties, "ties", TIES)
    task_options = _options(task_options, "task_options")
    if task_sampler is None:
        task_options = get_spec().named_preset(get_domain().options(task_options))
    learning_options = _options(learning_options, "learning_options", _RESERVED_LEARNING)
    if selector is None:
        selector = OnlineFeatureSelector()
    elif not isinstance(selector, OnlineFeatureSelector):
        raise TypeError(
            f"selector must be an OnlineFeatureSelector, got {type(selector).__name__}"
        )
    selector._check_params()  # its prior and theta_prior fail here, before any task
    every = check_int(checkpoint_every, "checkpoint_every", 1)
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable, got {type(callback).__name__}")
    if not isinstance(seed, np.random.Generator):
        check_seed(seed, "seed")  # validate
    path = None if checkpoint is None else io.check_path(checkpoint, "checkpoint")
    settings = RunSettings(
        n_tasks=n_tasks, seed=seed, selector=selector.get_params(), features=feats,
        learners=learners, policy=policy, states=states, ties=ties, episodes=episodes,
        later_episode=later, gamma=gamma, atol=atol, task_options=task_options,
        learning_options=learning_options, task_sampler=task_sampler, checkpoint=path,
        checkpoint_every=every, callback=callback,
    )  # fmt: skip
    try:
        settings = replace(settings, record=settings.to_record())
    except TypeError:
        if path is not None:
            raise
        # no checkpoint: settings that JSON cannot hold are fine
    with contextlib.ExitStack() as stack:
        if path is not None:
            stack.enter_context(io.lock(path))  # for the whole run: one writer at a time
            io.atomic.remove_orphans(path)
        return _run(settings)


def _start(settings: RunSettings) -> OnlineRun:
    """The run before its first task (Algorithm 3, line 2), or resumed from its checkpoint."""
    path, n_tasks = settings.checkpoint, settings.n_tasks
    if path is not None and path.exists():
        selector, results, rng = load_checkpoint(path, settings)
        run = OnlineRun(selector, results, rng, settings=settings.record)
        if run.n_tasks > n_tasks:
            raise ValueError(
                f"n_tasks={n_tasks} but checkpoint {str(path)!r} already holds "
                f"{run.n_tasks} finished tasks"
            )
        return run
    rng = check_seed(settings.seed, "seed")
    # Line 2: θ_full^0 holds no counts; the selector's own draws get a seed from the top.
    selector_seed = int(rng.integers(2**63))
    template = settings.selector
    if isinstance(template["seed"], numbers.Integral) and not isinstance(template["seed"], bool):
        selector_seed = int(template["seed"])
    sel = OnlineFeatureSelector(**{**template, "seed": selector_seed})
    return OnlineRun(sel, empty_results(settings.learners), rng, settings=settings.record)


def _run(settings: RunSettings) -> OnlineRun:
    """The loop of :func:`run_online`, its settings checked (and the lock held)."""
    s = settings
    path, params, learners = s.checkpoint, s.record, s.learners
    counted = "adaptive" if "adaptive" in learners else learners[0]
    run = _start(settings)
    rng, sel = run.rng, run.selector
    results = run.results
    attrs = {
        "episodes": np.int64(s.episodes),
        "later_episode": np.int64(s.later_episode),
        "counted_policy": "optimal (value iteration)"
        if s.policy == "optimal"
        else f"Q-learned greedy policy of the {counted!r} learner at updated states "
        "(arg-max over the actions tried)",
        "counted_states": s.states,
        "counted_ties": s.ties,
        "features": json.dumps(s.features),
    }  # fmt: skip
    results.attrs = dict(attrs)
    while run.n_tasks < s.n_tasks:
        t = run.n_tasks + 1
        domain = _draw_task(rng, s.task_sampler, s.task_options, s.features)  # line 4: a task
        obs = domain.observations.sel(feature=s.features)
        q_seed = int(rng.integers(2**63))  # one seed: the learners differ only by their prior
        learned = {}
        for m in learners:  # line 5: learn π^t with θ^{t-1} by ε-QPAP (Algorithm 1)
            theta = _exploration_prior(sel, m, obs, s.features, domain.actions)
            learned[m] = solve_task(
                domain, policy="qlearning", gamma=s.gamma, episodes=s.episodes, theta=theta,
                seed=q_seed, **s.learning_options,
            )  # fmt: skip
        if s.policy == "optimal":
            solved = solve_task(domain, gamma=s.gamma)
        else:
            solved = learned[counted]
        # lines 6–7: θ_full^t and φ^t (line 8, θ^t, is taken by the next task's prior)
        sel.partial_fit(obs, solved.optimal(states=s.states, ties=s.ties, atol=s.atol))
        row = _result_row(
            t, learners, learned, s.episodes, s.later_episode, len(domain.terminal)
        )
        results = _append(results, row)
        results.attrs = dict(attrs)
        run = OnlineRun(sel, results, rng, settings=params)
        if path is not None and (t % s.checkpoint_every == 0 or t == s.n_tasks):
            try:
                save_checkpoint(path, run, params)
            except OSError as err:
                raise CheckpointError(
                    err.errno,
                    f"{err.strerror}; the run after task {t} is kept in this error's .run "
                    "(err.run.save(path) writes it elsewhere, or here once there is room)",
                    str(path),
                    run=run,
                ) from err
        if s.callback is not None:
            s.callback(run)
    return OnlineRun(sel, results, rng, settings=params)


def _sampler_features(features: Any) -> list:
    """φ_full with a custom sampler: the default domain's for a str or None, else as given.

    Names given as a list are checked against each drawn task's observations
    (:func:`_draw_task`), in the order given.
    """
    if features is None or isinstance(features, str):
        return feature_list(features, "features")
    if not isinstance(features, Sequence):
        raise TypeError(f"features must be a str or a sequence of str, got {features!r}")
    names = list(features)
    if not names or len(set(names)) != len(names):
        raise ValueError(f"features must list distinct features, got {names}")
    return names


def _draw_task(
    rng: np.random.Generator,
    sampler: TaskSampler | None,
    task_options: Mapping[str, Any],
    features: list,
) -> Domain:
    """A new task: the default domain's ``sample_task`` or the custom sampler's, checked."""
    if sampler is None:
        return get_domain().sample_task(rng, **task_options)
    domain = sampler(rng)
    if not isinstance(domain, Domain):
        raise TypeError(
            f"task_sampler returned {type(domain).__name__}, not a Domain (an object with "
            "next_state, reward, terminal, start_states, actions and observations)"
        )
    have = domain.observations["feature"].values.tolist()
    _observed_features(features, have, "the task of task_sampler",
                      "; pass features= naming its features")  # fmt: skip
    return domain


def _exploration_prior(
    sel: OnlineFeatureSelector, learner: str, obs: xr.DataArray, features: list, actions: Any
) -> np.ndarray | None:
    """θ^{t-1} for one learner: None means uniform exploration (plain ε-greedy)."""
    if learner == "uniform":
        return None
    if not sel.is_fitted:  # θ^0: no counts yet (Algorithm 3, lines 2–3)
        if np.ndim(sel.theta_prior) == 0:
            return None  # uniform θ^0: plain ε-greedy, the same run as "uniform"
        return sel.prior_table(obs, actions=list(actions))  # the normalised α⁰
    counts = sel.counts_
    labels = np.asarray(counts.coords["action"]).tolist()  # dense or sparse alike
    if labels != list(actions):
        raise ValueError(f"the selector's actions {labels} differ from the task's {actions}")
    if learner == "full":
        return sel.prior_table(obs, features=features)
    return sel.prior_table(obs)
