"""collect_counts (the episode loop, the policies and their masks) and tabular_q."""

from __future__ import annotations

import math
import operator
import warnings
from collections.abc import Callable, Hashable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._checks import SeedLike, check_int, check_real, check_seed
from bayes_featsel._validate import check_labels
from bayes_featsel.collect._features import _declared_values, _Encoder
from bayes_featsel.collect._visits import _Visits
from bayes_featsel.counts._count import count_actions
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.rl import value_iteration

__all__ = ["DENSE_MAX_CELLS", "MAX_EPISODE_STEPS", "collect_counts", "tabular_q"]

#: With ``sparse=None``, counts whose dense tensor (tasks × ∏K_f × ``|A|``) has more cells than
#: this are collected as :class:`~bayes_featsel.SparseCounts`.  A fixed number (80 MB of
#: float64), so that the form of a result does not depend on the machine; the paper's φ4
#: (4⁹·3·6 ≈ 4.7 M cells) stays dense.
DENSE_MAX_CELLS = 10_000_000
#: With ``max_steps=None``, an episode that neither terminates nor truncates is truncated
#: after this many steps (with a ``RuntimeWarning``), as gymnasium's ``TimeLimit`` would.
MAX_EPISODE_STEPS = 100_000

Policy = Callable[[Any, Any], Any] | np.ndarray


# ---------------------------------------------------------------------------- environment
def _check_env(env: Any, name: str) -> tuple[int, int]:
    """Return ``(n_actions, start)`` of a gymnasium env with a ``Discrete`` action space."""
    from gymnasium import spaces

    if not all(callable(getattr(env, m, None)) for m in ("reset", "step")) or not hasattr(
        env, "action_space"
    ):
        raise TypeError(
            f"{name} must be a gymnasium environment (with reset, step and action_space), "
            f"got {type(env).__name__}"
        )
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        raise TypeError(
            f"{name} must have a Discrete action space (counts need a finite set of actions), "
            f"got {space!r}"
        )
    return int(space.n), int(space.start)


# ---------------------------------------------------------------------------- policies
class _QPolicy:
    """A Q-table as a policy: the tie-aware arg-max set of the row of a discrete observation."""

    def __init__(self, q: Any, n_actions: int, atol: float, name: str):
        if isinstance(q, xr.DataArray):
            q = q.transpose(..., "action").values if "action" in q.dims else q.values
        arr = np.asarray(q)
        if arr.ndim != 2 or arr.shape[1] != n_actions or arr.shape[0] == 0:
            raise ValueError(
                f"{name}: a Q-table must be 2-d (n_observations, {n_actions} actions), got "
                f"shape {arr.shape}"
            )
        if arr.dtype.kind not in "iuf" or not np.isfinite(arr).all():
            raise ValueError(f"{name}: a Q-table must hold finite real numbers")
        arr = arr.astype(np.float64, copy=False)
        self.optimal = arr >= arr.max(axis=1, keepdims=True) - atol
        self.name = name

    def __call__(self, obs: Any, info: Any) -> np.ndarray:
        try:
            if isinstance(obs, bool | np.bool_):
                raise TypeError
            i = operator.index(obs)
        except TypeError:
            raise TypeError(
                f"{self.name} is a Q-table, which needs a discrete (integer) observation, got "
                f"{type(obs).__name__} {obs!r}; pass a callable (obs, info) -> mask instead"
            ) from None
        if not 0 <= i < len(self.optimal):
            raise ValueError(
                f"{self.name}: observation {i} is outside the Q-table's "
                f"{len(self.optimal)} rows"
            )
        return self.optimal[i]


def _policy(policy: Any, n_actions: int, atol: float, name: str) -> Callable:
    """A policy as a callable ``(obs, info) -> bool mask``."""
    if callable(policy) and not isinstance(policy, np.ndarray | xr.DataArray):
        return policy
    if isinstance(policy, np.ndarray | xr.DataArray | Sequence) and not isinstance(
        policy, str | bytes
    ):
        return _QPolicy(policy, n_actions, atol, name)
    raise TypeError(
        f"{name} must be a callable (obs, info) -> mask of optimal actions or a 2-d Q-table, "
        f"got {type(policy).__name__}"
    )


def _mask(raw: Any, n_actions: int, name: str, where: str) -> np.ndarray:
    """Check one mask of optimal actions: ``n_actions`` bools (or 0/1), at least one True.

    The result may be the policy's own array, which it may refill at its next call: the
    caller copies it (``_Visits.add``) before calling the policy again.
    """
    mask = np.asarray(raw)
    if mask.shape != (n_actions,):
        raise ValueError(
            f"{name} returned a mask of shape {mask.shape} {where}; it must be "
            f"({n_actions},), one entry per action"
        )
    if mask.dtype != np.bool_:
        if mask.dtype.kind not in "iu" or not np.isin(mask, (0, 1)).all():
            raise TypeError(
                f"{name} must return a boolean (or 0/1) mask of optimal actions, got "
                f"{mask.dtype} {mask.tolist()} {where}"
            )
        mask = mask.astype(bool)
    if not mask.any():
        raise ValueError(
            f"{name} returned a mask with no optimal action {where}; every visited state "
            "needs at least one"
        )
    return mask


# ---------------------------------------------------------------------------- collector
def _run_policy(
    env: Any,
    feature_fn: Callable,
    policy: Callable,
    name: str,
    n_actions: int,
    start: int,
    encoder: _Encoder,
    visits: _Visits,
    rng: np.random.Generator,
    episodes: int,
    max_steps: int | None,
) -> int:
    """Run ``episodes`` episodes into ``visits``; return how many were cut at the cap."""
    limit = MAX_EPISODE_STEPS if max_steps is None else max_steps
    capped = 0
    for episode in range(episodes):
        obs, info = env.reset(seed=int(rng.integers(2**63)))
        step = 0
        while step < limit:
            codes = encoder.encode(feature_fn(obs, info))
            mask = _mask(
                policy(obs, info), n_actions, name, f"(episode {episode}, step {step})"
            )
            # stored (copied) before the policy is asked again: it may refill one buffer
            best = np.flatnonzero(visits.add(codes, mask))
            action = int(best[rng.integers(best.size)])
            obs, _, terminated, truncated, info = env.step(start + action)
            step += 1
            if terminated or truncated:
                break
        else:
            capped += max_steps is None
    return capped


def collect_counts(
    env: Any,
    feature_fn: Callable[[Any, Any], Mapping[Hashable, Hashable]],
    policies: Sequence[Policy] | Mapping[Hashable, Policy],
    *,
    episodes: int,
    seed: SeedLike,
    values: Mapping[Hashable, Sequence] | None = None,
    max_steps: int | None = None,
    sparse: bool | None = None,
    actions: Sequence | None = None,
    atol: float = 1e-6,
) -> xr.DataArray | SparseCounts:
    r"""Count the optimal actions of policies at every visit of their episodes (Eq. 1).

    Each policy runs ``episodes`` episodes of ``env``.  At every visit (every observation the
    agent acts from) ``feature_fn`` gives the features φ, the policy gives its set of optimal
    actions, each optimal action adds +1 to :math:`\alpha_{\phi}(a)`, and the agent takes one
    of them, chosen uniformly at random.  A state visited twice counts twice; the observation
    an episode ends on (terminated or truncated) takes no action and is not counted.

    Parameters
    ----------
    env : gymnasium.Env or sequence of gymnasium.Env
        An environment with a ``Discrete`` action space; or one environment per policy (tasks
        on different maps), all with the same number of actions.
    feature_fn : callable
        ``feature_fn(obs, info)`` returns a mapping feature name → value: the same names at
        every step, each value a discrete label (a string or a number; not a ``bool``,
        ``None`` or NaN).  Python has ``True == 1 == 1.0``: a ``bool`` is refused wherever it
        comes, and so is a value equal to one of another kind that came before (``1.0``
        after ``1``, or the other way); ``1`` and ``np.int64(1)`` are one label.  Feature
        noise belongs here: draw it from a generator of your own.
    policies : sequence or mapping of policies
        Each policy is either a callable ``(obs, info) -> mask``, the boolean mask (length
        ``n`` = ``env.action_space.n``, at least one True) of its optimal actions (copied
        when received, so a policy may refill and return one array), or a
        Q-table: a 2-d array ``(n_observations, n)`` indexed by a discrete observation, whose
        optimal set is the tie-aware arg-max (``Q >= max Q - atol``).  A mapping's keys label
        the tasks (default: positions 0, 1, …).  Where the observation does not determine the
        state (an egocentric view, a partially observed env), put the state in ``info`` with
        a wrapper (``gymnasium.Wrapper`` whose ``reset`` and ``step`` add
        ``info["state"]``), and let the policy read it from there.
    episodes : int
        Episodes per policy (≥ 1).
    seed : int or np.random.Generator
        The one source of randomness (see Notes): runs with the same seed are identical.
    values : Mapping, optional
        Feature → its value labels, for any of the features.  A declared feature keeps its
        labels in that order, and a value outside them is an error naming the feature and the
        value.  Other features' value sets are discovered from what ``feature_fn`` returns:
        sorted when their labels are sortable, else in order of first appearance.  A value
        never visited is absent unless declared, and K_f (so Δ_f) depends on the value set:
        declare ``values`` when the full set is known.
    max_steps : int, optional
        Most steps an episode takes.  By default an episode runs until the env terminates or
        truncates it (``gymnasium.make`` adds the registered time limit), and at most
        :data:`MAX_EPISODE_STEPS` steps: one still running then is truncated there, as
        gymnasium's ``TimeLimit`` truncates, with a ``RuntimeWarning``.
    sparse : bool, optional
        ``True``: :class:`~bayes_featsel.SparseCounts`; ``False``: a dense ``xr.DataArray``
        (refused when it would pass the memory budget); ``None`` (default): sparse when the
        dense tensor would have more than :data:`DENSE_MAX_CELLS` cells.
    actions : sequence, optional
        Labels of the ``action`` dim (default: the env's actions ``start … start + n − 1``).
    atol : float, default 1e-6
        Tolerance of ties in a Q-table's arg-max.

    Returns
    -------
    xr.DataArray or SparseCounts
        Counts α with dims ``(*features, "action")`` (features in the order of the first
        mapping ``feature_fn`` returned), and ``("task", *features, "action")`` when there is
        more than one policy.  ``attrs``: ``n_policies``, ``episodes`` (per policy) and
        ``visits`` (the visits counted, over all policies).

    Raises
    ------
    TypeError, ValueError
        Naming the argument: an ``env`` without a ``Discrete`` action space; a feature
        function that returns something other than a mapping, another set of features than
        at its first step, an unhashable value, a value that is not a label, or a value
        ``values=`` does not declare (naming the feature and the value); a policy that is
        neither callable nor a 2-d Q-table with ``n`` columns, a mask of the wrong length or
        without a True entry, a Q-table asked about an observation that is not an index of
        its rows.
    MemoryBudgetError
        When dense counts (``sparse=False``) would pass the memory budget; or the visits:
        their buffers (8 bytes a feature and 1 an action, per visit) and the features' value
        tables count against the budget as they grow, and a run whose ``episodes`` × policies
        visits (every episode has one) cannot fit is refused at its first visit.

    Warns
    -----
    RuntimeWarning
        When episodes were truncated at :data:`MAX_EPISODE_STEPS` (``max_steps=None`` and an
        env that neither terminated nor truncated them), saying how many.

    Notes
    -----
    Randomness, exactly (so that a plain loop can replay a run): the generator ``g`` of
    ``seed`` spawns one child generator per policy (``g.spawn(n_policies)``).  Policy ``p``'s
    child draws, for each episode, the reset seed ``int(child.integers(2**63))`` and then, at
    every step, ``child.integers(k)``: the index of the action taken among the ``k`` optimal
    actions in increasing order.  One policy's run does not depend on the others'.

    Examples
    --------
    >>> import gymnasium as gym
    >>> import bayes_featsel as bfs
    >>> from bayes_featsel.collect import tabular_q
    >>> env = gym.make("FrozenLake-v1", is_slippery=False)
    >>> def features(obs, info):
    ...     return {"row": obs // 4, "col": obs % 4}
    >>> counts = bfs.collect_counts(env, features, [tabular_q(env)], episodes=5, seed=0)
    >>> counts.dims
    ('row', 'col', 'action')
    """
    episodes = check_int(episodes, "episodes", 1)
    if max_steps is not None:
        max_steps = check_int(max_steps, "max_steps", 1)
    atol = check_real(atol, "atol", 0.0)
    if sparse is not None and not isinstance(sparse, bool | np.bool_):
        raise TypeError(f"sparse must be True, False or None, got {type(sparse).__name__}")
    if not callable(feature_fn):
        raise TypeError(
            f"feature_fn must be callable (obs, info), got {type(feature_fn).__name__}"
        )
    if seed is None:
        raise TypeError("seed must be an int or a numpy.random.Generator (runs must repeat)")
    rng = check_seed(seed)

    if isinstance(policies, Mapping):
        labels, items = list(policies), list(policies.values())
        check_labels(labels, "policies: task labels")
    elif isinstance(policies, Sequence) and not isinstance(policies, str | bytes):
        items = list(policies)
        labels = list(range(len(items)))
    else:
        raise TypeError(
            f"policies must be a sequence (or mapping) of policies, got "
            f"{type(policies).__name__}; wrap a single policy in a list"
        )
    if not items:
        raise ValueError("policies is empty: give at least one policy")

    if isinstance(env, Sequence) and not isinstance(env, str | bytes):
        envs = list(env)
        if len(envs) != len(items):
            raise ValueError(
                f"env: {len(envs)} environments for {len(items)} policies; give one env, or "
                "one per policy"
            )
        names = [f"env[{i}]" for i in range(len(envs))]
    else:
        envs, names = [env] * len(items), ["env"] * len(items)
    spaces = [_check_env(e, n) for e, n in zip(envs, names, strict=True)]
    n_actions, _ = spaces[0]
    if any(n != n_actions for n, _ in spaces):
        raise ValueError(
            f"env: the environments have different numbers of actions "
            f"{[n for n, _ in spaces]}; counts need one action set"
        )
    if actions is None:
        action_labels = list(range(spaces[0][1], spaces[0][1] + n_actions))
    else:
        action_labels = check_labels(actions, "actions")
        if len(action_labels) != n_actions:
            raise ValueError(
                f"actions has {len(action_labels)} labels but env has {n_actions} actions"
            )
    policy_names = [f"policies[{label!r}]" for label in labels]
    callables = [
        _policy(p, n_actions, atol, n) for p, n in zip(items, policy_names, strict=True)
    ]

    visits = _Visits(n_actions, minimum=episodes * len(items))
    encoder = _Encoder(_declared_values(values), visits.charge_tables)
    streams = rng.spawn(len(items))
    ends, capped = [], 0
    for e, (_, start), pol, name, g in zip(
        envs, spaces, callables, policy_names, streams, strict=True
    ):
        capped += _run_policy(
            e, feature_fn, pol, name, n_actions, start, encoder, visits, g, episodes, max_steps
        )
        ends.append(visits.n)
    if capped:
        warnings.warn(
            f"collect_counts: {capped} episode(s) neither terminated nor truncated within "
            f"MAX_EPISODE_STEPS = {MAX_EPISODE_STEPS:,} steps and were truncated there; pass "
            "max_steps, or make the env with its time limit (gymnasium.make, "
            "gymnasium.wrappers.TimeLimit)",
            RuntimeWarning,
            stacklevel=2,
        )
    value_labels, remaps = encoder.labels()
    features = encoder.names
    n_tasks = len(items)
    if sparse is None:
        cells = math.prod(len(v) for v in value_labels.values()) * n_actions * n_tasks
        sparse = cells > DENSE_MAX_CELLS

    counts = None
    for label, begin, end in zip(labels, [0, *ends[:-1]], ends, strict=True):
        codes, masks = visits.rows(begin, end)  # the buffer's own rows: remapped in place
        for j, remap in enumerate(remaps):
            if remap is not None and len(codes):
                codes[:, j] = remap[codes[:, j]]
        observations = xr.DataArray(
            codes, dims=("state", "feature"), coords={"feature": features},
            attrs={"values": value_labels},
        )  # fmt: skip
        optimal = xr.DataArray(
            masks, dims=("state", "action"), coords={"action": action_labels}
        )
        counts = count_actions(
            observations, optimal, values=value_labels, counts=counts,
            task=label if n_tasks > 1 else None, sparse=bool(sparse),
        )  # fmt: skip
    counts.attrs = {**counts.attrs, "episodes": episodes, "visits": visits.n}
    return counts


# ---------------------------------------------------------------------------- planning
class _Tables:
    """The domain protocol's tables of a deterministic toy-text environment."""

    def __init__(self, next_state: np.ndarray, reward: np.ndarray, terminal: np.ndarray):
        self.next_state, self.reward, self.terminal = next_state, reward, terminal
        self.actions = list(range(next_state.shape[1]))


def tabular_q(env: Any, *, gamma: float = 0.99) -> np.ndarray:
    r"""Q*(s, a) of a deterministic toy-text environment from its own transition table ``P``.

    Reads ``env.unwrapped.P`` (``P[s][a] = [(prob, next_state, reward, terminated)]``, as
    gymnasium's Taxi, FrozenLake and CliffWalking have it), marks as terminal every state a
    ``terminated`` transition enters, and solves the tables by
    :func:`bayes_featsel.value_iteration`.

    Parameters
    ----------
    env : gymnasium.Env
        A toy-text environment with deterministic transitions (FrozenLake needs
        ``is_slippery=False``).
    gamma : float, default 0.99
        Discount factor γ, in [0, 1).

    Returns
    -------
    np.ndarray
        Q*, float64 ``(n_states, n_actions)``, indexed by the env's discrete observation: a
        Q-table policy for :func:`collect_counts`.

    Raises
    ------
    TypeError
        When ``env`` has no transition table ``P``.
    ValueError
        When a transition is stochastic (more than one outcome).
    """
    table = getattr(getattr(env, "unwrapped", env), "P", None)
    if not isinstance(table, Mapping):
        raise TypeError(
            f"env must have a transition table env.unwrapped.P (a gymnasium toy-text env), "
            f"got {type(env).__name__}"
        )
    n_states = len(table)
    n_actions = len(table[0])
    # a terminated transition goes to one extra absorbing state: in P, "terminated" belongs to
    # the transition, and a state may be entered both ways (Taxi's passenger at its
    # destination), so marking the entered states terminal would change their values
    nxt = np.full((n_states + 1, n_actions), n_states, np.int64)
    rew = np.zeros((n_states + 1, n_actions))
    term = np.zeros(n_states + 1, bool)
    term[n_states] = True
    for s in range(n_states):
        for a in range(n_actions):
            outcomes = [o for o in table[s][a] if o[0] > 0]
            if len(outcomes) != 1:
                raise ValueError(
                    f"env: transition P[{s}][{a}] has {len(outcomes)} outcomes; tabular_q "
                    "needs deterministic transitions (FrozenLake: is_slippery=False)"
                )
            _, to, rew[s, a], done = outcomes[0]
            nxt[s, a] = n_states if done else to
    q = value_iteration(_Tables(nxt, rew, term), gamma)
    return np.asarray(q.values[:n_states], dtype=np.float64)
