"""Every prior-like argument refuses the other kind, and an argument that would do nothing.

``prior`` means the hyperprior α⁰ (a scalar or pseudo-counts over ``action``) in the count,
entropy and selection functions and the selector, and a θ table (float ``(n_states,
n_actions)``) in ``q_learning`` and ``solve_task``.  The table below walks every public
callable that takes one: :func:`test_the_table_covers_every_prior_argument` collects them
from the signatures (and from ``**kwargs`` forwarders whose docstring names a prior), so a
new callable with a prior and no row fails.
"""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import bayes_featsel as bfs
from bayes_featsel.datasets import synthetic_counts, synthetic_policy
from bayes_featsel.domains import factory

#: Callables of ``bfs.__all__`` the walk leaves out: the constructor of a fitted result,
#: whose θ per level ``pooled_prior`` computes (no user passes it).
EXCLUDED: set[str] = {"PooledPrior"}

#: Callables that take a prior through ``**kwargs`` or another argument, besides those whose
#: signature has one.
FORWARDERS = {
    ("policy_counts", "theta"),  # **q_options to solve_task
    ("run_online", "selector.prior"),
    ("run_online", "selector.theta_prior"),
    ("run_online", "learning_options['theta']"),
}


def _is_prior(name: str) -> bool:
    return name in ("prior", "theta") or name.endswith("_prior")


def _public_callables() -> list[tuple[str, Callable]]:
    """Top-level callables of bayes_featsel, classes with their public methods."""
    out = []
    for name in bfs.__all__:
        obj = getattr(bfs, name)
        if name in EXCLUDED or not callable(obj):
            continue
        out.append((name, obj))
        if inspect.isclass(obj):
            for method, member in inspect.getmembers(obj, inspect.isfunction):
                if not method.startswith("_"):
                    out.append((f"{name}.{method}", member))
    return out


def discovered() -> set[tuple[str, str]]:
    """(callable, argument) of every public prior-like argument the signatures show."""
    found = set()
    for qualname, obj in _public_callables():
        try:
            params = inspect.signature(obj).parameters
        except (TypeError, ValueError):  # no signature (a builtin)
            continue
        found |= {(qualname, p) for p in params if _is_prior(p)}
        forwards = any(p.kind is p.VAR_KEYWORD for p in params.values())
        doc = inspect.getdoc(obj) or ""
        if forwards and ("prior=" in doc or "``prior``" in doc):
            found.add((qualname, "prior"))
    return found


# ------------------------------------------------------------------------------ the data


@pytest.fixture(scope="module")
def data(small_task) -> SimpleNamespace:
    """Small counts, a task, a θ table of it, a fitted prior and a synthetic policy."""
    tasks = factory.sample_tasks(3, 0, **small_task)
    solved = [bfs.solve_task(d) for d in tasks[:2]]
    counts = bfs.policy_counts(solved, "phi2")
    task = tasks[2]
    theta = bfs.prior_table(counts, task.observations)
    obs, opt = synthetic_policy(300, relevant=["f0", "f1"], seed=0)
    return SimpleNamespace(
        counts=counts,
        by_task=bfs.policy_counts(solved, "phi2", task=["a", "b"]),
        task=task,
        theta=theta,
        pseudo=np.ones(len(factory.ACTIONS)),
        pooled=bfs.pooled_prior(counts),
        synthetic=synthetic_counts(2000, {"x": 3, "y": 2}, ["x"], n_actions=4, seed=0),
        syn_theta=np.full((7, 4), 0.25),
        obs=obs,
        opt=opt,
    )


def _no_task(rng: Any) -> Any:
    raise AssertionError("run_online drew a task before checking its selector")


def _online(d: SimpleNamespace, **selector: Any) -> Any:
    """run_online with a selector that must be refused before the first task."""
    return bfs.run_online(
        1, seed=0, selector=bfs.OnlineFeatureSelector(**selector), task_sampler=_no_task
    )


# ------------------------------------------------------------------------------ the table

#: What each kind of mistake must say (besides naming the argument).
SAYS = {
    "theta-for-alpha0": r"is the hyperprior α⁰ .*; got a 2-D .*q_learning\(theta=\.\.\.\)",
    "counts-for-alpha0": r"is the hyperprior α⁰ .*; got a [3-9]-D xarray\.DataArray .* "
    r"count tensor is the counts argument",
    "fitted-for-alpha0": r"is the hyperprior α⁰ .*; got a fitted prior \(PooledPrior\)",
    "alpha0-for-theta": r"is a θ table .*; got the scalar 0\.5 — α⁰ goes to prior_table",
    "pseudo-for-theta": r"is a θ table .*; got a 1-D array of shape \(6,\) — α⁰ goes to",
    "counts-for-theta": r"is a θ table .*; got a [3-9]-D xarray\.DataArray .* prior_table",
    "fitted-for-theta": r"is a θ table .*; got a fitted prior \(PooledPrior\) — pass its",
    "other-for-theta": r"is a θ table .*; got the str 'uniform'",
    "ignored": r"would have no effect; got ",
    "plugin": r"the plug-in method uses no prior .* would have no effect; got the scalar",
}
#: The error type of each kind of mistake.
ERRORS = {kind: TypeError for kind in SAYS} | {"ignored": ValueError, "plugin": ValueError}


@dataclass(frozen=True)
class Case:
    """One wrong call: the argument it misuses, the kind of mistake, the call itself."""

    target: tuple[str, str]
    kind: str
    call: Callable[[SimpleNamespace], Any]
    arg: str | None = None  # the name the message must give (default: the target's)
    says: str | None = None  # instead of SAYS[kind]
    error: type[Exception] | None = None  # instead of ERRORS[kind]


CASES = [
    # --- α⁰: the count functions
    Case(("action_prior", "prior"), "theta-for-alpha0",
         lambda d: bfs.action_prior(d.counts, prior=d.theta)),
    Case(("action_prior", "prior"), "counts-for-alpha0",
         lambda d: bfs.action_prior(d.counts, prior=d.counts)),
    Case(("action_prior", "prior"), "fitted-for-alpha0",
         lambda d: bfs.action_prior(d.counts, prior=d.pooled)),
    Case(("prior_table", "prior"), "theta-for-alpha0",
         lambda d: bfs.prior_table(d.counts, d.task.observations, prior=d.theta)),
    Case(("prior_table", "prior"), "ignored",
         lambda d: bfs.prior_table(d.pooled, d.task.observations, prior=0.5),
         says=r"a fitted prior \(PooledPrior\) carries its own pseudo-counts, so it would "
              r"have no effect; got the scalar 0\.5"),
    Case(("prior_table", "prior"), "ignored",
         lambda d: bfs.prior_table(d.pooled, d.task.observations, prior=d.pseudo),
         says=r"carries its own pseudo-counts, so it would have no effect; got a 1-D"),
    # --- α⁰: a new task's θ from counts
    Case(("task_prior", "prior"), "theta-for-alpha0",
         lambda d: bfs.task_prior(d.counts, d.task, prior=d.theta)),
    Case(("task_prior", "prior"), "theta-for-alpha0",
         lambda d: bfs.task_prior(None, d.task, prior=d.theta)),
    Case(("task_prior", "prior"), "ignored",
         lambda d: bfs.task_prior(None, d.task, prior=0.5),
         says=r"without counts \(counts=None\).*would have no effect; got the scalar 0\.5"),
    Case(("task_prior", "prior"), "ignored",
         lambda d: bfs.task_prior(None, d.task, prior=0.0),
         says=r"without counts \(counts=None\).*would have no effect; got the scalar 0\.0"),
    Case(("task_prior", "prior"), "ignored",
         lambda d: bfs.task_prior(d.pooled, d.task, prior=0.5),
         says=r"a fitted prior \(PooledPrior\) carries its own pseudo-counts"),
    # the call: a θ table as α⁰, and no counts for it to apply to
    Case(("learn_task", "prior"), "theta-for-alpha0",
         lambda d: bfs.learn_task(d.task, 10, prior=d.theta, seed=0)),
    Case(("learn_task", "prior"), "theta-for-alpha0",
         lambda d: bfs.learn_task(d.task, 10, counts=d.counts, prior=d.theta, seed=0)),
    Case(("learn_task", "prior"), "ignored",
         lambda d: bfs.learn_task(d.task, 10, prior=0.5, seed=0),
         says=r"without counts \(counts=None\).*plain ε-greedy, so it would have no effect"),
    Case(("learn_task", "prior"), "ignored",
         lambda d: bfs.learn_task(d.task, 10, prior=d.pseudo, seed=0),
         says=r"without counts \(counts=None\).*would have no effect; got a 1-D"),
    Case(("learn_task", "prior"), "ignored",
         lambda d: bfs.learn_task(d.task, 10, counts=d.pooled, prior=0.5, seed=0),
         says=r"a fitted prior \(PooledPrior\) carries its own pseudo-counts"),
    # --- α⁰: entropies
    Case(("conditional_entropy", "prior"), "theta-for-alpha0",
         lambda d: bfs.conditional_entropy(d.synthetic, method="posterior", prior=d.syn_theta)),
    Case(("conditional_entropy", "prior"), "theta-for-alpha0",
         lambda d: bfs.conditional_entropy(d.synthetic, prior=d.syn_theta)),
    Case(("conditional_entropy", "prior"), "plugin",
         lambda d: bfs.conditional_entropy(d.synthetic, prior=0.5)),
    Case(("conditional_entropy", "prior"), "plugin",
         lambda d: bfs.conditional_entropy(d.synthetic, method="plugin", prior=0.5)),
    Case(("posterior_entropy", "prior"), "theta-for-alpha0",
         lambda d: bfs.posterior_entropy(d.synthetic, prior=d.syn_theta)),
    Case(("posterior_entropy", "prior"), "fitted-for-alpha0",
         lambda d: bfs.posterior_entropy(d.counts, prior=d.pooled)),
    # --- α⁰: importance, selection, search
    Case(("feature_importance", "prior"), "theta-for-alpha0",
         lambda d: bfs.feature_importance(d.synthetic, method="posterior", prior=d.syn_theta)),
    Case(("feature_importance", "prior"), "theta-for-alpha0",
         lambda d: bfs.feature_importance(d.synthetic, method="evidence", prior=d.syn_theta)),
    Case(("feature_importance", "prior"), "plugin",
         lambda d: bfs.feature_importance(d.synthetic, prior=0.5)),
    Case(("select_features", "prior"), "theta-for-alpha0",
         lambda d: bfs.select_features(d.synthetic, rule="bayes", prior=d.syn_theta)),
    Case(("select_features", "prior"), "theta-for-alpha0",
         lambda d: bfs.select_features(d.synthetic, rule="evidence", prior=d.syn_theta)),
    Case(("select_features", "prior"), "plugin",
         lambda d: bfs.select_features(d.synthetic, rule="mean", prior=0.5)),
    Case(("select_features", "prior"), "plugin",
         lambda d: bfs.select_features(d.synthetic, rule=0.1, prior=0.5)),
    Case(("search_features", "prior"), "theta-for-alpha0",
         lambda d: bfs.search_features(d.synthetic, score="evidence", prior=d.syn_theta)),
    Case(("select_from_importance", "prior"), "theta-for-alpha0",
         lambda d: bfs.select_from_importance(
             bfs.feature_importance(d.synthetic, method="evidence"), "bayes",
             counts=d.synthetic, prior=d.syn_theta)),
    Case(("select_from_importance", "prior"), "ignored",
         lambda d: bfs.select_from_importance(bfs.feature_importance(d.synthetic), "mean",
                                              prior=0.5)),
    Case(("search_features", "prior"), "theta-for-alpha0",
         lambda d: bfs.search_features(d.synthetic, score="posterior", prior=d.syn_theta)),
    Case(("search_features", "prior"), "theta-for-alpha0",
         lambda d: bfs.search_features(d.by_task, score="predictive", prior=d.theta)),
    Case(("search_features", "prior"), "plugin",
         lambda d: bfs.search_features(d.synthetic, score="plugin", prior=0.5)),
    # --- α⁰ (or a fitted prior, on held-out tasks only): the task-level predictive
    Case(("task_predictive", "prior"), "theta-for-alpha0",
         lambda d: bfs.task_predictive(d.by_task, prior=d.theta),
         says=r"is the hyperprior α⁰ .* or a fitted prior .*; got a 2-D array .* pass the "
              r"fitted prior itself"),
    Case(("task_predictive", "prior"), "counts-for-alpha0",
         lambda d: bfs.task_predictive(d.by_task, prior=d.by_task),
         says=r"is the hyperprior α⁰ .* or a fitted prior .*; got a [3-9]-D xarray"),
    Case(("task_predictive", "prior"), "ignored",
         lambda d: bfs.task_predictive(d.by_task, prior=d.pooled),
         says=r"has seen every task .* scheme='loo' would score it on tasks it was fitted "
              r"on; use scheme='heldout'"),
    Case(("task_predictive", "prior"), "ignored",
         lambda d: bfs.task_predictive(d.by_task, prior=d.pooled, scheme="sequential"),
         says=r"scheme='sequential' would score it on tasks it was fitted on; use "
              r"scheme='heldout'"),
    # --- α⁰: the online selector (checked in partial_fit, before anything changes)
    Case(("OnlineFeatureSelector", "prior"), "theta-for-alpha0",
         lambda d: bfs.OnlineFeatureSelector(method="posterior", prior=d.syn_theta)
         .partial_fit(d.obs, d.opt)),
    Case(("OnlineFeatureSelector", "prior"), "theta-for-alpha0",
         lambda d: bfs.OnlineFeatureSelector(rule="bayes", prior=d.syn_theta)
         .partial_fit(d.obs, d.opt)),
    Case(("OnlineFeatureSelector", "prior"), "plugin",
         lambda d: bfs.OnlineFeatureSelector(prior=0.5).partial_fit(d.obs, d.opt)),
    Case(("OnlineFeatureSelector", "theta_prior"), "theta-for-alpha0",
         lambda d: bfs.OnlineFeatureSelector(theta_prior=d.syn_theta).partial_fit(d.obs, d.opt),
         arg="theta_prior"),
    Case(("OnlineFeatureSelector", "theta_prior"), "theta-for-alpha0",
         lambda d: bfs.OnlineFeatureSelector(theta_prior=d.syn_theta)
         .prior_table(d.obs, actions=4),
         arg="theta_prior"),
    Case(("OnlineFeatureSelector", "theta_prior"), "fitted-for-alpha0",
         lambda d: bfs.OnlineFeatureSelector(theta_prior=d.pooled).partial_fit(d.obs, d.opt),
         arg="theta_prior"),
    Case(("OnlineFeatureSelector", "theta_prior"), "wrong-length",
         lambda d: bfs.OnlineFeatureSelector(theta_prior=[1.0, 2.0]).partial_fit(d.obs, d.opt),
         arg="theta_prior", says=r"theta_prior must be a scalar or have one entry per action",
         error=ValueError),
    # --- run_online: the selector's priors are refused before any task is drawn
    Case(("run_online", "selector.prior"), "theta-for-alpha0",
         lambda d: _online(d, method="posterior", prior=d.syn_theta)),
    Case(("run_online", "selector.prior"), "plugin", lambda d: _online(d, prior=0.5)),
    Case(("run_online", "selector.theta_prior"), "theta-for-alpha0",
         lambda d: _online(d, theta_prior=d.syn_theta), arg="theta_prior"),
    Case(("run_online", "learning_options['theta']"), "ignored",
         lambda d: bfs.run_online(1, seed=0, learning_options={"theta": d.theta},
                                  task_sampler=_no_task),
         arg="learning_options", says=r"\['theta'\] are set by run_online itself"),
    # --- θ: the learners
    Case(("q_learning", "theta"), "alpha0-for-theta",
         lambda d: bfs.q_learning(d.task, 5, theta=0.5, seed=0)),
    Case(("q_learning", "theta"), "pseudo-for-theta",
         lambda d: bfs.q_learning(d.task, 5, theta=d.pseudo, seed=0)),
    Case(("q_learning", "theta"), "counts-for-theta",
         lambda d: bfs.q_learning(d.task, 5, theta=d.counts, seed=0)),
    Case(("q_learning", "theta"), "fitted-for-theta",
         lambda d: bfs.q_learning(d.task, 5, theta=d.pooled, seed=0)),
    Case(("q_learning", "theta"), "other-for-theta",
         lambda d: bfs.q_learning(d.task, 5, theta="uniform", seed=0)),
    Case(("solve_task", "theta"), "alpha0-for-theta",
         lambda d: bfs.solve_task(d.task, policy="qlearning", episodes=5, theta=0.5)),
    Case(("solve_task", "theta"), "pseudo-for-theta",
         lambda d: bfs.solve_task(d.task, policy="qlearning", episodes=5, theta=d.pseudo)),
    Case(("solve_task", "theta"), "ignored",
         lambda d: bfs.solve_task(d.task, theta=d.theta),
         says=r"\['theta'\] apply to policy='qlearning' only"),
    Case(("policy_counts", "theta"), "alpha0-for-theta",
         lambda d: bfs.policy_counts(d.task, "phi2", policy="qlearning", episodes=5, theta=0.5)),
    Case(("policy_counts", "theta"), "pseudo-for-theta",
         lambda d: bfs.policy_counts(d.task, "phi2", policy="qlearning", episodes=5,
                                     theta=d.pseudo)),
    Case(("policy_counts", "theta"), "ignored",
         lambda d: bfs.policy_counts(d.task, "phi2", theta=d.theta),
         says=r"\['theta'\] apply to policy='qlearning' only"),
]  # fmt: skip

#: The mistakes every α⁰ and every θ argument is walked with.
ALPHA0_NEEDS = {"theta-for-alpha0"}
THETA_NEEDS = {"alpha0-for-theta", "pseudo-for-theta"}
#: Arguments of a function whose default method is the plug-in, or that can take one.
PLUGIN = {
    ("conditional_entropy", "prior"), ("feature_importance", "prior"),
    ("select_features", "prior"), ("search_features", "prior"),
    ("OnlineFeatureSelector", "prior"), ("run_online", "selector.prior"),
}  # fmt: skip
#: Arguments that can be given where they would have no effect.
IGNORABLE = {
    ("prior_table", "prior"), ("task_prior", "prior"), ("learn_task", "prior"),
    ("solve_task", "theta"), ("policy_counts", "theta"),
    ("run_online", "learning_options['theta']"),
}  # fmt: skip
#: The θ-table arguments (the others are α⁰).
THETA = {("q_learning", "theta"), ("solve_task", "theta"), ("policy_counts", "theta")}


def _id(case: Case) -> str:
    return f"{case.target[0]}-{case.target[1]}-{case.kind}"


# ------------------------------------------------------------------------------ the tests


def test_the_table_covers_every_prior_argument():
    found = discovered()
    rows = {case.target for case in CASES}
    missing = found - rows
    assert not missing, f"prior-like arguments without a row in CASES: {sorted(missing)}"
    stale = rows - found - FORWARDERS
    assert not stale, f"rows of CASES that no public signature has: {sorted(stale)}"
    # a walk that found nothing would pass the two checks above: it must see these
    known = {
        ("learn_task", "prior"), ("q_learning", "theta"), ("solve_task", "theta"),
        ("select_features", "prior"), ("OnlineFeatureSelector", "theta_prior"),
    }  # fmt: skip
    assert known <= found


def test_every_argument_is_walked_with_every_mistake_that_applies():
    kinds: dict[tuple[str, str], set[str]] = {}
    for case in CASES:
        kinds.setdefault(case.target, set()).add(case.kind)
    for target, seen in kinds.items():
        needs = set(THETA_NEEDS if target in THETA else ALPHA0_NEEDS)
        if target == ("run_online", "learning_options['theta']"):
            needs = {"ignored"}  # run_online sets the learners' θ itself
        needs |= {"plugin"} if target in PLUGIN else set()
        needs |= {"ignored"} if target in IGNORABLE else set()
        assert needs <= seen, f"{target}: no case of {sorted(needs - seen)}"


@pytest.mark.parametrize("case", CASES, ids=_id)
def test_a_wrong_prior_is_refused_naming_the_argument(data, case):
    error = case.error or ERRORS[case.kind]
    with pytest.raises(error) as info:
        case.call(data)
    message = str(info.value)
    assert type(info.value) is error, message
    # the message opens with the argument's name, or lists it among those it refuses
    arg = case.arg or case.target[1].rsplit(".", 1)[-1]
    named = re.match(rf"{re.escape(arg)}\b", message) or f"['{arg}']" in message
    assert named, message
    assert re.search(case.says or SAYS[case.kind], message, flags=re.S), message


# ------------------------------------------------------------------------------ valid calls


def test_learn_task_without_counts_is_plain_epsilon_greedy(data):
    plain = bfs.q_learning(data.task, 10, seed=0)
    for prior in ({}, {"prior": None}):
        result = bfs.learn_task(data.task, 10, seed=0, **prior)
        np.testing.assert_array_equal(result.returns, plain.returns)
        np.testing.assert_array_equal(result.q_values, plain.q_values)


def test_learn_task_default_prior_is_zero_per_cell(data):
    theta = bfs.prior_table(data.counts, data.task.observations, prior=0.0)
    np.testing.assert_array_equal(bfs.task_prior(data.counts, data.task), theta)
    np.testing.assert_array_equal(bfs.task_prior(data.counts, data.task, prior=0.0), theta)
    expected = bfs.q_learning(data.task, 10, theta=theta, seed=0)
    for prior in ({}, {"prior": None}, {"prior": 0.0}):
        result = bfs.learn_task(data.task, 10, counts=data.counts, seed=0, **prior)
        np.testing.assert_array_equal(result.returns, expected.returns)
        np.testing.assert_array_equal(result.q_values, expected.q_values)
    smoothed = bfs.prior_table(data.counts, data.task.observations, prior=0.5)
    np.testing.assert_array_equal(bfs.task_prior(data.counts, data.task, prior=0.5), smoothed)


@pytest.mark.parametrize("zero", [None, 0, 0.0, np.float64(0.0), np.array(0.0)], ids=repr)
def test_a_fitted_prior_takes_no_prior_or_zero(data, zero):
    table = data.pooled.table(data.task.observations)
    np.testing.assert_array_equal(bfs.task_prior(data.pooled, data.task, prior=zero), table)
    if zero is not None:  # prior_table's own default is 0.0
        np.testing.assert_array_equal(
            bfs.prior_table(data.pooled, data.task.observations, prior=zero), table
        )


def test_the_selector_still_takes_pseudo_counts_as_its_theta_prior(data):
    sel = bfs.OnlineFeatureSelector(theta_prior=[1.0, 3.0, 0.0, 0.0]).partial_fit(
        data.obs, data.opt
    )
    expected = bfs.prior_table(
        bfs.keep(sel.counts_, sel.selected_), data.obs, prior=[1.0, 3.0, 0.0, 0.0]
    )
    np.testing.assert_array_equal(sel.prior_table(data.obs), expected)
