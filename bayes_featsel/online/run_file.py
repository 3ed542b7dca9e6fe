r"""The run checkpoint of :func:`~bayes_featsel.online.loop.run_online`: its settings and file.

:class:`RunSettings` holds the checked settings of one run, packed once by ``run_online``;
its :meth:`~RunSettings.to_record` is the plain-JSON record of the settings that define the
run, which a checkpoint stores (``run_params``) and a resumed run must match.

A checkpoint (format ``bayes_featsel.run_online``, :data:`FORMAT_VERSION`; the whole
specification is ``docs/file_format.md``) is a checked file: the 512-byte header with the
payload's SHA-256, then the groups ``/`` (attributes ``format``, ``format_version``,
``run_params``, ``rng_state``, ``n_tasks_done``, ``description``), the selector's groups
(:mod:`bayes_featsel.online.checkpoint`) and ``/results`` (the per-task results table).
:func:`save_checkpoint` writes it atomically; :func:`load_checkpoint` verifies and validates
it whole before any task is computed.  Only this version is read: a file of another version
is refused, naming both.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel.domains import TaskSampler
from bayes_featsel.io import schema
from bayes_featsel.online.checkpoint import GROUP
from bayes_featsel.online.selector import OnlineFeatureSelector

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "RunSettings",
    "empty_results",
    "load_checkpoint",
    "save_checkpoint",
]

#: ``format`` attribute of a run checkpoint's root group (and the format of its header).
FORMAT = "bayes_featsel.run_online"
#: The version written and read: a checked file (header with the SHA-256,
#: :mod:`bayes_featsel.io`) holding a selector of the same version
#: (:data:`bayes_featsel.online.checkpoint.FORMAT_VERSION`).
FORMAT_VERSION = 3


@dataclass(frozen=True)
class RunSettings:
    """The checked settings of one :func:`~bayes_featsel.online.loop.run_online` call.

    Attributes
    ----------
    n_tasks : int
        Tasks to have finished at the end.
    seed : int, np.random.Generator or None
        The run's one source of randomness.
    selector : dict
        The template selector's parameters (``get_params()``).
    features : list
        φ_full, the feature names.
    learners : list of str
        The learners of each task.
    policy, states, ties : str
        What is counted into θ_full.
    episodes, later_episode : int
        Episodes per task, and the later one whose return is the ``end`` phase.
    gamma, atol : float
        Discount factor and tie tolerance.
    task_options, learning_options : dict
        Options of the default task sampler and of ``q_learning``.
    task_sampler : callable or None
        A custom task sampler.
    checkpoint : Path or None
        The checkpoint file.
    checkpoint_every : int
        Write the checkpoint after every this many tasks (and after the last).
    callback : callable or None
        Called as ``callback(run)`` after each task.
    record : dict or None
        :meth:`to_record`, computed once; None when the settings are not
        JSON-serialisable (then the run has no checkpoint).
    """

    n_tasks: int
    seed: int | np.random.Generator | None
    selector: Mapping[str, Any]
    features: list
    learners: list[str]
    policy: str
    states: str
    ties: str
    episodes: int
    later_episode: int
    gamma: float
    atol: float
    task_options: dict[str, Any]
    learning_options: dict[str, Any]
    task_sampler: TaskSampler | None = None
    checkpoint: Path | None = None
    checkpoint_every: int = 1
    callback: Callable[[Any], Any] | None = field(default=None, compare=False)
    record: dict[str, Any] | None = field(default=None, compare=False, repr=False)

    def to_record(self) -> dict[str, Any]:
        """The settings that define the run, as plain JSON (compared when resuming).

        ``n_tasks``, ``checkpoint``, ``checkpoint_every`` and ``callback`` are not in it (a
        finished run can be extended); a Generator ``seed`` is recorded as
        ``"generator"``, a custom sampler by :func:`sampler_name`.

        Raises
        ------
        TypeError
            A setting is not JSON-serialisable.
        """
        seed = self.seed
        if isinstance(seed, np.random.Generator):
            seed = "generator"
        elif seed is not None:
            seed = int(seed)
        sampler = self.task_sampler
        try:
            return io.params_to_json(
                {
                    "seed": seed, "features": self.features, "learners": self.learners,
                    "policy": self.policy, "states": self.states, "ties": self.ties,
                    "episodes": self.episodes, "later_episode": self.later_episode,
                    "gamma": self.gamma, "atol": self.atol, "task_options": self.task_options,
                    "learning_options": self.learning_options,
                    "selector": io.params_to_json(self.selector, generators="name"),
                    **({} if sampler is None else {"task_sampler": sampler_name(sampler)}),
                },
                generators="name",
            )  # fmt: skip
        except TypeError as err:
            raise TypeError(
                "checkpoint: the run's settings must be JSON-serialisable to be checkpointed "
                f"({err})"
            ) from err


def sampler_name(sampler: Any) -> str:
    """How a checkpoint records a custom task sampler: ``"module:qualname"``."""
    target = sampler if hasattr(sampler, "__qualname__") else type(sampler)
    module = getattr(target, "__module__", None) or "?"
    return f"{module}:{getattr(target, '__qualname__', type(sampler).__name__)}"


def empty_results(learners: list[str]) -> xr.Dataset:
    """The results table of a run that has finished no task."""
    return xr.Dataset(coords={"learner": learners})


def save_checkpoint(path: Path, run: Any, record: Mapping[str, Any]) -> None:
    """Write a run's whole state as a checked file, atomically.

    Parameters
    ----------
    path : Path
        The checkpoint (replaced as a whole).
    run : OnlineRun
        Its ``selector``, ``results``, ``rng`` and ``n_tasks``.
    record : Mapping
        The run's settings, :meth:`RunSettings.to_record`.
    """
    root = xr.Dataset(
        attrs={
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "run_params": json.dumps(record),
            "rng_state": io.generator_state(run.rng),
            "n_tasks_done": np.int64(run.n_tasks),
            "description": "checkpoint of bayes_featsel.online.loop.run_online (Algorithm 3)",
        }
    )
    groups = {"/": root, **run.selector.to_groups(), "results": run.results}
    io.save_groups(path, groups, format_name=FORMAT, format_version=FORMAT_VERSION)


def _settings_record(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise TypeError(f"{where} must be a JSON object, got {type(value).__name__}")
    return value


def _check_settings(path: Path, saved: Mapping[str, Any], params: Mapping[str, Any]) -> None:
    if saved != params:
        keys = sorted(k for k in set(saved) | set(params) if saved.get(k) != params.get(k))
        raise ValueError(
            f"checkpoint {str(path)!r} was made with other settings ({keys} differ: "
            f"{ {k: saved.get(k) for k in keys} } there, { {k: params.get(k) for k in keys} } "
            "now); use another checkpoint path or the same settings"
        )


def _check_selector_params(selector: OnlineFeatureSelector, template: Mapping[str, Any]) -> None:
    """The selector's stored parameters are the run's template, its ``seed`` excepted.

    The run fills in the selector's seed itself: the template's when it is an int, else
    an int drawn from the run's generator (Algorithm 3, line 2).
    """
    stored = io.params_to_json(selector.get_params(), generators="name")
    expected = dict(template)
    seed, wanted = stored.pop("seed"), expected.pop("seed", None)
    if stored != expected:
        keys = sorted(k for k in set(stored) | set(expected) if stored.get(k) != expected.get(k))
        raise ValueError(
            f"the selector's stored parameters differ from the run's settings ({keys}: "
            f"{ {k: stored.get(k) for k in keys} } in the selector group, "
            f"{ {k: expected.get(k) for k in keys} } in run_params)"
        )
    if isinstance(wanted, int) and seed != wanted:
        raise ValueError(f"the selector's seed {seed!r} is not the run's {wanted!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ValueError(f"the selector's seed must be an int drawn by the run, got {seed!r}")


def _labels(var: xr.Variable, expect: Sequence, where: str) -> None:
    got = var.values.tolist()
    if got != list(expect):
        raise ValueError(f"{where}: expected {list(expect)}, got {got}")


def _read_results(ds: xr.Dataset | None, params: Mapping[str, Any], n: int) -> xr.Dataset:
    """The results group, validated against the run's settings and its task count."""
    where = "group '/results'"
    learners = list(params["learners"])
    episodes, later = int(params["episodes"]), int(params["later_episode"])
    if ds is None:
        if n:
            raise ValueError(f"{where} is missing ({n} tasks done)")
        return empty_results(learners)
    attrs = schema.check_attrs(
        ds.attrs,
        {
            "episodes": schema.attr_int(episodes, episodes),
            "later_episode": schema.attr_int(later, later),
            "counted_policy": schema.attr_str(),
            "counted_states": schema.attr_str(choices=(params["states"],)),
            "counted_ties": schema.attr_str(choices=(params["ties"],)),
            "features": schema.attr_json(_features_attr(params["features"])),
        },
        where,
    )
    if not n:
        spec = {"learner": schema.Var(("learner",), "U", itemsize=None)}
        v = schema.check_variables(ds, spec, where)
        _labels(v["learner"], learners, f"{where}, coord 'learner'")
        return empty_results(learners)
    text = {"long_name": schema.attr_str(), "description": schema.attr_str()}
    spec = {
        "task": schema.Var(("task",), "i"),
        "learner": schema.Var(("learner",), "U", itemsize=None),
        "phase": schema.Var(("phase",), "U", itemsize=None),
        "episode_number": schema.Var(("phase",), "i"),
        "episode": schema.Var(("episode",), "i"),
        "returns": schema.Var(("task", "learner", "phase"), "f", text),
        "episode_returns": schema.Var(("task", "learner", "episode"), "f", text),
        "episode_steps": schema.Var(("task", "learner", "episode"), "i", text),
        "n_states": schema.Var(("task",), "i"),
    }
    v = schema.check_variables(ds, spec, where)
    _labels(v["task"], range(1, n + 1), f"{where}, coord 'task' (n_tasks_done={n})")
    _labels(v["learner"], learners, f"{where}, coord 'learner'")
    _labels(v["phase"], ["start", "end"], f"{where}, coord 'phase'")
    _labels(v["episode_number"], [1, later], f"{where}, coord 'episode_number'")
    _labels(v["episode"], range(1, episodes + 1), f"{where}, coord 'episode'")
    for name in ("returns", "episode_returns"):
        if not np.isfinite(v[name].values).all():
            raise ValueError(f"{where}, variable {name!r}: values must be finite")
    if not np.array_equal(v["returns"].values, v["episode_returns"].values[:, :, [0, later - 1]]):
        raise ValueError(f"{where}: returns are not the episode_returns of episodes 1 and {later}")
    if (v["episode_steps"].values < 0).any() or (v["n_states"].values < 1).any():
        raise ValueError(f"{where}: episode_steps must be >= 0 and n_states >= 1")
    coords = {k: v.pop(k) for k in ("task", "learner", "phase", "episode_number", "episode")}
    return xr.Dataset(v, coords=coords, attrs=attrs)


def _features_attr(features: Sequence[str]) -> Callable[[Any, str], Any]:
    def check(value: Any, where: str) -> str:
        if value != list(features):
            raise ValueError(f"{where}: features {value!r} are not the run's {list(features)}")
        return json.dumps(value)

    return check


def load_checkpoint(
    path: Path, settings: RunSettings
) -> tuple[OnlineFeatureSelector, xr.Dataset, np.random.Generator]:
    """Read a checkpoint: verified, then validated whole, before any task is computed.

    Checked, besides what :func:`bayes_featsel.io.load_checked` and
    :meth:`OnlineFeatureSelector.from_groups` check: only the groups ``/``, ``/results``
    and the selector's; the root's attributes (an allow-list; ``format_version`` the
    integer :data:`FORMAT_VERSION`, as the header's); the settings equal the run's
    (``run_params`` and ``settings.record``), and so do the selector's stored parameters
    (its drawn ``seed`` excepted); the results' dims, dtypes and coords (tasks 1..n, the
    run's learners and episodes), finite returns; and the same number of tasks everywhere.

    Returns
    -------
    (OnlineFeatureSelector, xr.Dataset, np.random.Generator)
        The selector, the results table and the run's generator after the last task done.
    """
    params = settings.record
    if params is None:
        raise ValueError("a run with a checkpoint records its settings (settings.record)")
    checked = io.load_checked(path, {FORMAT: FORMAT_VERSION})
    groups = checked.groups
    selector_key = "/" + GROUP
    with io.netcdf.invalid_file(path):
        other = sorted(
            k for k in groups
            if k not in ("/", "/results", selector_key) and not k.startswith(selector_key + "/")
        )  # fmt: skip
        if other:
            raise ValueError(f"group(s) {other} are not allowed in a run checkpoint")
        root = groups["/"]
        if root.variables:
            raise ValueError(f"the root group holds variables {sorted(map(str, root.variables))}")
        attrs = schema.check_attrs(
            root.attrs,
            {
                "format": schema.attr_str(choices=(FORMAT,)),
                "format_version": (
                    lambda value, at: schema.check_version(value, FORMAT_VERSION, at)
                ),
                "run_params": schema.attr_json(_settings_record),
                "rng_state": lambda value, at: io.generator_from_state(schema.scalar(value)),
                "n_tasks_done": schema.attr_int(0),
                "description": schema.attr_str(),
            },
            "the root group",
        )
    _check_settings(path, attrs["run_params"], params)
    with io.netcdf.invalid_file(path):
        selector = OnlineFeatureSelector.from_groups(groups, version=FORMAT_VERSION)
        _check_selector_params(selector, params["selector"])
        n = int(attrs["n_tasks_done"])
        seen = selector.n_tasks_ if selector.is_fitted else 0
        if seen != n:
            raise ValueError(f"the selector has seen {seen} tasks, n_tasks_done is {n}")
        results = _read_results(groups.get("/results"), params, n)
    return selector, results, attrs["rng_state"]
