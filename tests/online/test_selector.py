"""Online feature selection (Algorithm 3): the selector against plain calls, persistence,
atomic writes, and a run killed mid-way that resumes to exactly the uninterrupted result."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel import io
from bayes_featsel.datasets import synthetic_policy
from bayes_featsel.domains import factory
from bayes_featsel.domains.factory import FEATURE_SETS, FEATURES, TERRAIN, sample_task
from bayes_featsel.multitask import SolvedTask, solve_task
from bayes_featsel.online import NotFittedError, OnlineFeatureSelector, n_configurations
from bayes_featsel.online.loop import run_online
from bayes_featsel.rl import optimal_actions, q_learning, value_iteration

#: A small, fast online setting: 7×7 floors, 2 of 3 component types, few episodes.
SMALL = {
    "features": "phi3",
    "episodes": 4,
    "task_options": {"shape": (7, 7), "n_types": 3, "n_components": 2},
}


@pytest.fixture
def tasks(card):
    """``tasks(n, n_states, relevant, seed)``: n synthetic tasks' (observations, optimal)."""

    def make(n=3, n_states=400, relevant=("x", "z"), seed=0):
        rng = np.random.default_rng(seed)
        return [
            synthetic_policy(n_states, card, list(relevant), ties=0.2, seed=rng) for _ in range(n)
        ]

    return make


# ------------------------------------------------------------------ against plain calls
@pytest.mark.parametrize(
    "params",
    [
        {},
        {"rule": 0.05},
        {"rule": "evidence"},
        {"method": "posterior", "prior": 0.25},
        {"method": "evidence", "rule": "mean", "prior": 1.0},
    ],
)
def test_partial_fit_equals_plain_calls(params, tasks, card):
    sel = OnlineFeatureSelector(**params, theta_prior=0.5)
    total = None
    options = {k: v for k, v in params.items() if k in ("method", "prior")}
    for t, (obs, opt) in enumerate(tasks(), start=1):
        assert sel.partial_fit(obs, opt) is sel
        one = bfs.count_actions(obs, opt)
        total = one if total is None else total + one
        np.testing.assert_array_equal(sel.counts_.values, total.values)
        for f in card:
            assert sel.counts_[f].values.tolist() == total[f].values.tolist()
        expect = bfs.select_features(total, rule=params.get("rule", "mean"), **options)
        assert sel.selected_ == expect
        assert sel.n_tasks_ == t
        method = "evidence" if params.get("rule") == "evidence" else params.get("method", "plugin")
        imp = bfs.feature_importance(total, method=method, prior=options.get("prior"))
        np.testing.assert_array_equal(sel.history_["delta"].sel(task=t).values, imp.delta.values)
        np.testing.assert_array_equal(sel.scores_, imp.delta.values)
        assert ("delta_sd" in sel.history_) == ("delta_sd" in imp)
        if "delta_sd" in imp:
            np.testing.assert_array_equal(
                sel.history_["delta_sd"].sel(task=t).values, imp.delta_sd.values
            )
        # θ^t for the next task: the kept features' marginal counts (Algorithm 3, line 8)
        expect_theta = bfs.prior_table(bfs.keep(total, expect), obs, prior=0.5)
        np.testing.assert_array_equal(sel.prior_table(obs), expect_theta)
        mask = np.array([f in expect for f in card])
        np.testing.assert_array_equal(sel.get_support(), mask)
        np.testing.assert_array_equal(sel.get_support(indices=True), np.flatnonzero(mask))
    assert sel.counts_.attrs["n_policies"] == 3


def test_selector_finds_the_relevant_features_and_full_prior(tasks, card):
    sel = OnlineFeatureSelector()
    for obs, opt in tasks(4, 600):
        sel.partial_fit(obs, opt)
    assert sel.selected_ == ["x", "z"]
    obs = tasks(1, 50, seed=9)[0][0]
    full = sel.prior_table(obs, features=list(card))
    np.testing.assert_array_equal(full, bfs.prior_table(sel.counts_, obs))
    np.testing.assert_allclose(full.sum(1), 1.0)


def test_prior_table_before_any_task(tasks):
    obs = tasks(1, 30)[0][0]
    sel = OnlineFeatureSelector()
    np.testing.assert_array_equal(sel.prior_table(obs, actions=4), np.full((30, 4), 0.25))
    weighted = OnlineFeatureSelector(theta_prior=[1.0, 3.0, 0.0, 0.0])
    row = np.array([0.25, 0.75, 0.0, 0.0])
    np.testing.assert_array_equal(weighted.prior_table(obs, actions=list("abcd")), [row] * 30)
    with pytest.raises(ValueError, match="actions"):
        sel.prior_table(obs)
    sel.partial_fit(*tasks(1)[0])
    with pytest.raises(ValueError, match="actions"):
        sel.prior_table(obs, actions=["a", "b"])


def test_a_fitted_selector_is_a_theta_source_for_prior_table(tasks):
    sel = OnlineFeatureSelector(theta_prior=0.5)
    obs = tasks(1, 30)[0][0]
    with pytest.raises(NotFittedError):
        bfs.prior_table(sel, obs)
    for task in tasks(3):
        sel.partial_fit(*task)
    expected = bfs.prior_table(bfs.keep(sel.counts_, sel.selected_), obs, prior=0.5)
    np.testing.assert_array_equal(bfs.prior_table(sel, obs), expected)
    np.testing.assert_array_equal(sel.table(obs), sel.prior_table(obs))
    with pytest.raises(ValueError, match="prior"):  # the selector carries its own α⁰
        bfs.prior_table(sel, obs, prior=0.5)


def test_history_dims_and_coords(tasks, card):
    sel = OnlineFeatureSelector(method="posterior")
    for obs, opt in tasks(3):
        sel.partial_fit(obs, opt)
    h = sel.history_
    assert isinstance(h, xr.Dataset)
    assert h["selected"].dims == ("task", "feature")
    assert h["selected"].dtype == bool
    assert h["delta"].dims == h["delta_sd"].dims == ("task", "feature")
    assert h["task"].values.tolist() == [1, 2, 3]
    assert h["feature"].values.tolist() == list(card)
    for name in ("n_configurations", "storage_fraction", "omega", "H_full"):
        assert h[name].dims == ("task",)
    for t in (1, 2, 3):
        kept = [f for f in card if bool(h["selected"].sel(task=t, feature=f))]
        assert int(h["n_configurations"].sel(task=t)) == int(np.prod([card[f] for f in kept]))
        omega = float(h["delta"].sel(task=t).mean())
        assert float(h["omega"].sel(task=t)) == pytest.approx(omega)
    assert h.attrs["n_configurations_full"] == 3 * 2 * 4 * 2
    assert h.attrs["method"] == "posterior"
    plug = OnlineFeatureSelector().partial_fit(*tasks(1)[0])
    assert "delta_sd" not in plug.history_  # absent, not NaN, where the method has none


def neighbour_policy(n_states=4000, seed=0):
    """Ten factory features; the optimal moves depend on the N/S/E/W neighbours only."""
    rng = np.random.default_rng(seed)
    codes = np.zeros((n_states, len(FEATURES)), dtype=np.int64)
    for j, f in enumerate(FEATURES):
        k = 3 if f == "Items" else 4
        if f in FEATURE_SETS["phi2"]:
            codes[:, j] = rng.integers(0, k, n_states)
        else:  # mostly "free", so that contexts repeat
            codes[:, j] = np.where(rng.random(n_states) < 0.9, 0, rng.integers(0, k, n_states))
    # N, S, E, W move onto the neighbours PosUM, PosDM, PosMR, PosML
    moves = codes[:, [FEATURES.index(f) for f in ("PosUM", "PosDM", "PosMR", "PosML")]]
    goal = moves == TERRAIN.index("procure")
    free = moves != TERRAIN.index("wall")
    optimal = np.zeros((n_states, 6), dtype=bool)
    optimal[:, :4] = np.where(goal.any(1, keepdims=True), goal, free)
    values = {f: list(TERRAIN) for f in FEATURES[:-1]} | {"Items": ["a", "b", "c"]}
    obs = xr.DataArray(
        codes, dims=("state", "feature"), coords={"feature": list(FEATURES)},
        attrs={"values": values},
    )  # fmt: skip
    return obs, optimal


def test_storage_figure_four_of_ten_features():
    counts = bfs.empty_counts({f: range(3 if f == "Items" else 4) for f in FEATURES}, range(6))
    assert n_configurations(counts) == 4**9 * 3 == 786432
    assert n_configurations(counts, FEATURE_SETS["phi2"]) == 256
    assert n_configurations(counts, []) == 1
    sel = OnlineFeatureSelector()
    obs, opt = neighbour_policy()
    sel.partial_fit(obs, opt)
    assert sorted(sel.selected_) == sorted(FEATURE_SETS["phi2"])
    h = sel.history_
    assert int(h["n_configurations"].sel(task=1)) == 256
    assert h.attrs["n_configurations_full"] == 786432
    fraction = float(h["storage_fraction"].sel(task=1))
    assert fraction == 256 / 786432
    assert round(100 * fraction, 3) == 0.033  # the paper's "about 0.033 % of the storage"


# ------------------------------------------------------------------ scikit-learn shape
def test_sklearn_fitted_support_and_feature_names(tasks, card):
    sel = OnlineFeatureSelector()
    assert sel.__sklearn_is_fitted__() is False and not sel.is_fitted
    for method in (sel.get_feature_names_out, sel.get_support):
        with pytest.raises(NotFittedError, match="partial_fit"):
            method()
    obs, opt = tasks(1)[0]
    with pytest.raises(NotFittedError, match="transform: .* has seen no task"):
        sel.transform(obs)
    for obs, opt in tasks(2, 600):
        sel.partial_fit(obs, opt)
    assert sel.__sklearn_is_fitted__() is True and sel.is_fitted
    assert sel.selected_ == ["x", "z"]  # a strict subset, so the mask matters
    np.testing.assert_array_equal(sel.get_support(), sel._get_support_mask())
    np.testing.assert_array_equal(sel.get_support(), sel.support_)
    assert sel.get_support() is not sel.support_  # a copy
    np.testing.assert_array_equal(sel.get_support(indices=True), np.flatnonzero(sel.support_))
    names = sel.get_feature_names_out()
    assert isinstance(names, np.ndarray) and names.tolist() == sel.selected_
    assert sel.get_feature_names_out(list(card)).tolist() == sel.selected_
    with pytest.raises(ValueError, match="input_features"):
        sel.get_feature_names_out(["z", "y", "x", "w"])


def test_transform_keeps_the_selected_columns_in_order(tasks, card):
    sel = OnlineFeatureSelector()
    for obs, opt in tasks(2, 600):
        sel.partial_fit(obs, opt)
    obs = tasks(1, 50, seed=4)[0][0]
    obs.attrs["note"] = "kept"
    out = sel.transform(obs)
    kept = sel.selected_
    assert kept == ["x", "z"]
    assert out.dims == ("state", "feature")
    assert out["feature"].values.tolist() == kept
    np.testing.assert_array_equal(out.values, obs.values[:, sel.get_support(indices=True)])
    assert list(out.attrs["values"]) == kept
    assert all(out.attrs["values"][f] == obs.attrs["values"][f] for f in kept)
    assert out.attrs["note"] == "kept" and list(obs.attrs["values"]) == list(card)  # no edit
    xr.testing.assert_identical(sel.transform(obs.transpose("feature", "state")), out)
    # the transformed observations give the marginalised prior θ^t directly
    np.testing.assert_array_equal(
        bfs.prior_table(sel.marginal_counts(), out), sel.prior_table(obs)
    )
    with pytest.raises(ValueError, match="features seen in partial_fit"):
        sel.transform(obs.sel(feature=["w", "z", "y", "x"]))
    with pytest.raises(ValueError, match="features seen in partial_fit"):
        sel.transform(out)
    with pytest.raises(TypeError, match="observations"):
        sel.transform(obs.values)


def test_parameters_come_from_the_init_signature(tmp_path, tasks):
    assert list(OnlineFeatureSelector().get_params()) == [
        "rule", "method", "model", "prior", "draws", "hdi_prob", "base", "theta_prior", "seed"
    ]  # fmt: skip

    class Wider(OnlineFeatureSelector):
        def __init__(self, rule="mean", *, patience=3, **_none):
            super().__init__(rule)
            self.patience = patience

    with pytest.raises(RuntimeError, match="explicit"):
        Wider().get_params()

    class Wide(OnlineFeatureSelector):  # one more parameter, and no list to edit
        def __init__(self, rule="mean", *, method=None, patience=3, seed=None):
            super().__init__(rule, method=method, seed=seed)
            self.patience = patience

    sel = Wide(patience=5)
    assert sel.get_params() == {"rule": "mean", "method": None, "patience": 5, "seed": None}
    assert repr(sel) == "Wide(patience=5)" and repr(Wide()) == "Wide()"
    assert sel.set_params(patience=7, rule=0.1) is sel and sel.patience == 7
    with pytest.raises(ValueError, match=r"parameters are \['rule', 'method', 'patience'"):
        sel.set_params(draws=10)
    sel.set_params(seed=2)
    sel.partial_fit(*tasks(1)[0])
    back = Wide.load(sel.save(tmp_path / "wide.nc"))
    assert back.get_params() == sel.get_params()
    xr.testing.assert_identical(back.history_, sel.history_)
    with pytest.raises(io.InvalidFileError, match="must name exactly the parameters"):
        OnlineFeatureSelector.load(tmp_path / "wide.nc")


def test_history_records_the_omega_of_the_rule(tasks):
    data = tasks(2)
    for params in ({}, {"rule": 0.03}, {"rule": "evidence"}, {"method": "evidence"}):
        sel = OnlineFeatureSelector(**params)
        total = None
        for t, (obs, opt) in enumerate(data, start=1):
            sel.partial_fit(obs, opt)
            one = bfs.count_actions(obs, opt)
            total = one if total is None else total + one
            rule, method = bfs.selection.select.resolve_rule(sel.rule, sel.method)
            imp = bfs.feature_importance(total, method=method)
            expect = bfs.selection.select.apply_rule(imp, rule)
            assert float(sel.history_["omega"].sel(task=t)) == expect.omega
            np.testing.assert_array_equal(sel.history_["selected"].sel(task=t), expect.support)


# ------------------------------------------------------------------ persistence
def test_save_load_round_trip_exact(tmp_path, tasks):
    params = {"method": "posterior", "model": "joint", "draws": 30, "seed": 5, "theta_prior": 0.5}
    sel = OnlineFeatureSelector(**params)
    data = tasks(4)
    for obs, opt in data[:2]:
        sel.partial_fit(obs, opt)
    path = sel.save(tmp_path / "sel.nc")
    assert path == tmp_path / "sel.nc"
    back = OnlineFeatureSelector.load(path)
    xr.testing.assert_identical(back.counts_, sel.counts_)
    xr.testing.assert_identical(back.history_, sel.history_)
    assert back.get_params() == sel.get_params()
    assert back.selected_ == sel.selected_ and back.n_tasks_ == sel.n_tasks_
    np.testing.assert_array_equal(back.support_, sel.support_)
    assert back.rng_.bit_generator.state == sel.rng_.bit_generator.state
    # the joint model's sd comes from posterior draws: the same rng gives the same numbers
    for obs, opt in data[2:]:
        sel.partial_fit(obs, opt)
        back.partial_fit(obs, opt)
    xr.testing.assert_identical(back.history_, sel.history_)
    assert np.isfinite(back.history_["delta_sd"].values).all()
    np.testing.assert_array_equal(back.rng_.random(5), sel.rng_.random(5))


def test_save_load_unfitted_and_unusual_params(tmp_path):
    prior = xr.DataArray([0.5, 1.0, 2.0, 0.5], dims="action", coords={"action": list("abcd")})
    sel = OnlineFeatureSelector(
        rule=0.1, method="posterior", prior=prior, theta_prior=[1, 2, 3, 4]
    )
    sel.save(tmp_path / "u.nc")
    back = OnlineFeatureSelector.load(tmp_path / "u.nc")
    assert not back.is_fitted
    xr.testing.assert_identical(back.prior, prior)
    assert back.theta_prior == [1, 2, 3, 4] and back.rule == 0.1
    gen = OnlineFeatureSelector(seed=np.random.default_rng(3))
    gen.save(tmp_path / "g.nc")
    again = OnlineFeatureSelector.load(tmp_path / "g.nc").seed
    assert again.random() == np.random.default_rng(3).random()


def test_generator_state_json_round_trip():
    rng = np.random.default_rng(2**100 + 7)
    rng.random(11)
    state = io.generator_state(rng)
    assert rng.bit_generator.state["state"]["state"] > 2**64  # does not fit netCDF ints
    copy = io.generator_from_state(state)
    np.testing.assert_array_equal(copy.integers(0, 2**62, 20), rng.integers(0, 2**62, 20))
    with pytest.raises(ValueError, match="state"):
        io.generator_from_state('{"no": 1}')
    with pytest.raises(TypeError, match="rng"):
        io.generator_state(np.random.RandomState(0))


def test_attrs_are_netcdf_friendly(tmp_path):
    ds = xr.Dataset(
        {"v": ("x", [1.0, 2.0], {"flag": True, "none": None, "nested": {"a": [1, 2]}})},
        attrs={"list": [1, "a"], "n": 3, "name": "counts", "arr": np.arange(3)},
    )
    io.save_dataset(ds, tmp_path / "a.nc")
    back = io.load_dataset(tmp_path / "a.nc")
    assert back.attrs == {"list": [1, "a"], "n": 3, "name": "counts", "arr": [0, 1, 2]}
    assert back["v"].attrs == {"flag": True, "none": None, "nested": {"a": [1, 2]}}
    with pytest.raises(TypeError, match="attrs"):
        io.save_dataset(xr.Dataset(attrs={"bad": object()}), tmp_path / "b.nc")
    assert not (tmp_path / "b.nc").exists()


def test_failing_write_leaves_previous_file_intact(tmp_path, monkeypatch, tasks):
    path = tmp_path / "sel.nc"
    first = OnlineFeatureSelector().partial_fit(*tasks(1)[0])
    first.save(path)
    before = path.read_bytes()
    second = OnlineFeatureSelector().partial_fit(*tasks(1, seed=4)[0])
    real, calls = os.write, []

    def full_disk(fd, data):
        calls.append(len(data))
        if len(calls) == 1:
            return real(fd, bytes(data[: len(data) // 2]))  # part of the file is on disk...
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # ...then the disk is full

    monkeypatch.setattr(os, "write", full_disk)
    with pytest.raises(OSError, match="No space left") as err:
        second.save(path)
    monkeypatch.undo()
    assert len(calls) == 2  # the file was encoded in memory, then written by plain os.write
    assert err.value.errno == errno.ENOSPC and err.value.filename == str(path)
    assert path.read_bytes() == before
    xr.testing.assert_identical(OnlineFeatureSelector.load(path).counts_, first.counts_)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sel.nc"]  # no temporary left
    second.save(path)
    xr.testing.assert_identical(OnlineFeatureSelector.load(path).counts_, second.counts_)


def test_saved_file_is_checked_and_readable_by_xarray(tmp_path, tasks):
    path = OnlineFeatureSelector().partial_fit(*tasks(1)[0]).save(tmp_path / "sel.nc")
    data = path.read_bytes()
    header, payload = io.header.split_header(data, path)
    assert header.format == "bayes_featsel.OnlineFeatureSelector"
    assert header.format_version == 3 and header.payload_bytes == len(data) - 512
    assert data[512:520] == io.header.HDF5_SIGNATURE  # an HDF5 userblock: plain readers skip it
    counts = xr.open_dataset(path, group="selector/counts", engine="h5netcdf")["counts"]
    assert counts.sum() == OnlineFeatureSelector.load(path).counts_.sum()
    counts.close()


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("params", "error", "match"),
    [
        ({"rule": "median"}, ValueError, "rule"),
        ({"rule": True}, TypeError, "rule"),
        ({"rule": float("nan")}, ValueError, "rule"),
        ({"method": "bogus"}, ValueError, "method"),
        ({"rule": "evidence", "method": "plugin"}, ValueError, "method"),
        ({"prior": 0.5}, ValueError, "prior"),
        ({"model": "mixture"}, ValueError, "model"),
        ({"seed": "x"}, TypeError, "seed"),
        ({"draws": -1, "method": "posterior"}, ValueError, "draws"),
    ],
)
def test_bad_parameters_fail_in_partial_fit(params, error, match, tasks):
    sel = OnlineFeatureSelector(**params)  # stored unchanged, validated when fitting
    assert all(getattr(sel, k) is v for k, v in params.items())
    with pytest.raises(error, match=match):
        sel.partial_fit(*tasks(1)[0])
    assert not sel.is_fitted


def test_bad_input_leaves_state_unchanged(tasks):
    sel = OnlineFeatureSelector()
    with pytest.raises(NotFittedError, match="partial_fit"):
        sel.get_support()
    obs, opt = tasks(1)[0]
    with pytest.raises(TypeError, match="observations"):
        sel.partial_fit(obs.values, opt)
    with pytest.raises(ValueError, match="optimal"):
        sel.partial_fit(obs, opt.values[:10])
    with pytest.raises(ValueError, match="optimal"):
        sel.partial_fit(obs, np.zeros(opt.shape, dtype=bool))
    sel.partial_fit(obs, opt)
    counts = sel.counts_.copy()
    sel.set_params(rule="median")
    with pytest.raises(ValueError, match="rule"):
        sel.partial_fit(obs, opt)
    sel.set_params(rule="mean")
    other = obs.sel(feature=["x", "y"])
    with pytest.raises(ValueError, match="features"):
        sel.partial_fit(other, opt)
    assert sel.n_tasks_ == 1
    xr.testing.assert_identical(sel.counts_, counts)
    with pytest.raises(ValueError, match="unknown parameter"):
        sel.set_params(omega=1)
    with pytest.raises(TypeError, match="indices"):
        sel.get_support(indices="yes")


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n_tasks": -1}, ValueError, "n_tasks"),
        ({"n_tasks": 1.5}, TypeError, "n_tasks"),
        ({"learners": "bogus"}, ValueError, "learners"),
        ({"learners": ["full", "full"]}, ValueError, "learners"),
        ({"policy": "random"}, ValueError, "policy"),
        ({"states": "some"}, ValueError, "states"),
        ({"ties": "some"}, ValueError, "ties"),
        ({"learners": [["full"]]}, ValueError, "learners"),
        ({"features": 3}, TypeError, "features"),
        ({"checkpoint": 3}, TypeError, "checkpoint"),
        ({"episodes": 0}, ValueError, "episodes"),
        ({"later_episode": 9}, ValueError, "later_episode"),
        ({"features": ["PosUM", "Nope"]}, ValueError, "features"),
        ({"features": "phi9"}, ValueError, "features"),
        ({"learning_options": {"seed": 1}}, ValueError, "learning_options"),
        ({"task_options": [1]}, TypeError, "task_options"),
        ({"selector": {"rule": "mean"}}, TypeError, "selector"),
        ({"seed": "x"}, TypeError, "seed"),
        ({"callback": 3}, TypeError, "callback"),
        ({"checkpoint_every": 0}, ValueError, "checkpoint_every"),
        ({"checkpoint_every": 1.0}, TypeError, "checkpoint_every"),
    ],
)
def test_run_online_bad_input(kwargs, error, match):
    args = {"n_tasks": 1, **SMALL, **kwargs}
    with pytest.raises(error, match=match):
        run_online(**args)


# ------------------------------------------------------------------ the online loop
def test_run_online_is_algorithm_3():
    """run_online against the loop written out with plain calls of the RL and core layers."""
    run = run_online(4, seed=11, learners=["uniform", "adaptive"], **SMALL)
    feats = FEATURE_SETS["phi3"]
    rng = np.random.default_rng(11)
    rng.integers(2**63)  # the selector's seed
    counts, selected = None, None
    for t in range(1, 5):
        task = sample_task(rng, **SMALL["task_options"])
        obs = task.observations.sel(feature=feats)
        q_seed = int(rng.integers(2**63))
        theta = None if counts is None else bfs.prior_table(bfs.keep(counts, selected), obs)
        adaptive = q_learning(task, 4, theta=theta, seed=q_seed)
        uniform = q_learning(task, 4, seed=q_seed)
        opt = optimal_actions(value_iteration(task), terminal=task.terminal)
        counts = bfs.count_actions(obs, opt, counts=counts)
        selected = bfs.select_features(counts)
        res = run.results.sel(task=t)
        np.testing.assert_array_equal(
            res["episode_returns"].sel(learner="adaptive"), adaptive.returns
        )
        np.testing.assert_array_equal(
            res["episode_returns"].sel(learner="uniform"), uniform.returns
        )
        np.testing.assert_array_equal(
            res["returns"].sel(learner="adaptive"), adaptive.returns[[0, -1]]
        )
        assert run.history["selected"].sel(task=t).values.tolist() == [
            f in selected for f in feats
        ]
    np.testing.assert_array_equal(run.selector.counts_.values, counts.values)
    assert run.results["returns"].dims == ("task", "learner", "phase")
    assert run.results["phase"].values.tolist() == ["start", "end"]
    assert run.results["episode_number"].values.tolist() == [1, 4]
    merged = run.to_dataset()
    assert {"returns", "selected", "delta", "n_configurations"} <= set(merged.data_vars)


def test_run_online_counts_the_learned_policy_at_updated_states():
    run = run_online(3, seed=3, policy="qlearning", learners=["full", "uniform"], **SMALL)
    feats = FEATURE_SETS["phi3"]
    rng = np.random.default_rng(3)
    rng.integers(2**63)
    counts = None
    for _ in range(3):
        task = sample_task(rng, **SMALL["task_options"])
        obs = task.observations.sel(feature=feats)
        q_seed = int(rng.integers(2**63))
        theta = None if counts is None else bfs.prior_table(counts, obs)  # θ_full
        learned = q_learning(task, 4, theta=theta, seed=q_seed)  # the "full" learner
        every = optimal_actions(learned.Q, terminal=task.terminal).values
        # counted only where its Q-values were updated, over the actions tried there
        q, tried = learned.q_values, learned.tried
        best = np.where(tried, q, -np.inf).max(axis=1, keepdims=True)
        opt = tried & (q >= best - 1e-6) & ~task.terminal[:, None]
        assert not opt[~learned.updated].any()
        assert 0 < opt.sum() < (every & learned.updated[:, None]).sum()
        counts = bfs.count_actions(obs, opt, counts=counts)
    np.testing.assert_array_equal(run.selector.counts_.values, counts.values)
    assert "'full' learner" in run.results.attrs["counted_policy"]


def test_checkpoint_resume_extend_and_mismatch(tmp_path):
    path = tmp_path / "run.nc"
    calls = []
    done = run_online(
        3, seed=5, checkpoint=path, callback=lambda r: calls.append(r.n_tasks), **SMALL
    )
    assert calls == [1, 2, 3]
    again = run_online(3, seed=5, checkpoint=path, callback=calls.append, **SMALL)
    assert calls == [1, 2, 3]  # nothing left to do
    xr.testing.assert_identical(again.results, done.results)
    longer = run_online(5, seed=5, checkpoint=path, **SMALL)
    straight = run_online(5, seed=5, **SMALL)
    xr.testing.assert_identical(longer.results, straight.results)
    xr.testing.assert_identical(longer.history, straight.history)
    with pytest.raises(ValueError, match="already holds"):
        run_online(2, seed=5, checkpoint=path, **SMALL)
    with pytest.raises(ValueError, match="other settings.*seed"):
        run_online(5, seed=6, checkpoint=path, **SMALL)
    with pytest.raises(ValueError, match="other settings.*episodes"):
        run_online(5, seed=5, checkpoint=path, **{**SMALL, "episodes": 3})
    # the selector of a checkpoint loads on its own
    sel = OnlineFeatureSelector.load(path)
    xr.testing.assert_identical(sel.counts_, straight.selector.counts_)


def test_run_online_counts_first_ties_only_when_asked():
    first = run_online(2, seed=4, ties="first", **SMALL)
    every = run_online(2, seed=4, **SMALL)
    feats = FEATURE_SETS["phi3"]
    rng = np.random.default_rng(4)
    rng.integers(2**63)
    counts, n_counted = None, 0
    for _ in range(2):
        task = sample_task(rng, **SMALL["task_options"])
        rng.integers(2**63)  # the learners' seed
        opt = SolvedTask(task, value_iteration(task)).optimal(ties="first")
        counts = bfs.count_actions(task.observations.sel(feature=feats), opt, counts=counts)
        n_counted += int((~task.terminal).sum())
    np.testing.assert_array_equal(first.selector.counts_.values, counts.values)
    assert first.selector.counts_.sum() == n_counted  # one action per non-terminal state
    assert every.selector.counts_.sum() > n_counted  # the tasks have ties
    assert first.results.attrs["counted_ties"] == "first"
    assert every.results.attrs["counted_ties"] == "all"
    # the learning runs do not depend on how the counts break ties before θ^1 exists
    np.testing.assert_array_equal(
        first.results["episode_returns"].sel(task=1), every.results["episode_returns"].sel(task=1)
    )


def test_run_online_features_in_the_domain_order():
    run = run_online(1, seed=2, **{**SMALL, "features": ["Items", "PosMM", "PosUM"]})
    assert run.history["feature"].values.tolist() == ["PosUM", "PosMM", "Items"]
    assert json.loads(run.results.attrs["features"]) == ["PosUM", "PosMM", "Items"]


# ------------------------------------------------------------------ task_sampler
class PlainTask:
    """A task that is no FactoryDomain: only the attributes of the Domain protocol."""

    def __init__(self, domain):
        for name in ("next_state", "reward", "terminal", "start_states", "actions"):
            setattr(self, name, getattr(domain, name))
        self.observations = domain.observations.copy()


def _same_run(a, b):
    xr.testing.assert_identical(a.results, b.results)
    xr.testing.assert_identical(a.history, b.history)
    xr.testing.assert_identical(a.selector.counts_, b.selector.counts_)


def test_run_online_with_a_task_sampler_is_the_default_path(small_layout):
    layout = factory.parse_layout(small_layout)
    options = {"layout": layout, "n_components": 2}
    common = {"seed": 4, "features": "phi3", "episodes": 4, "learners": ["uniform", "adaptive"]}
    default = run_online(3, task_options=options, **common)
    custom = run_online(3, task_sampler=lambda rng: sample_task(rng, **options), **common)
    _same_run(default, custom)
    assert custom.settings["task_sampler"].endswith("<lambda>")
    assert default.settings is None  # a Layout in task_options is no JSON
    # any Domain, duck-typed: a plain object of the protocol gives the same run
    plain = run_online(
        3, task_sampler=lambda rng: PlainTask(sample_task(rng, **options)), **common
    )
    _same_run(default, plain)


def random_small_task(rng):
    return sample_task(rng, **SMALL["task_options"])


def other_small_task(rng):
    return sample_task(rng, **SMALL["task_options"])


def test_checkpoint_records_a_task_sampler_by_name(tmp_path):
    path = tmp_path / "sampler.nc"
    options = {k: v for k, v in SMALL.items() if k != "task_options"}
    first = run_online(1, seed=6, task_sampler=random_small_task, checkpoint=path, **options)
    assert first.settings["task_sampler"] == f"{__name__}:random_small_task"
    with pytest.raises(ValueError, match=r"other settings.*task_sampler"):
        run_online(2, seed=6, checkpoint=path, **SMALL)  # the default sampler
    with pytest.raises(ValueError, match=r"other settings.*task_sampler"):
        run_online(2, seed=6, task_sampler=other_small_task, checkpoint=path, **options)
    resumed = run_online(2, seed=6, task_sampler=random_small_task, checkpoint=path, **options)
    default = run_online(2, seed=6, **SMALL)
    assert "task_sampler" not in default.settings  # runs without one record none
    _same_run(resumed, default)


def test_run_online_task_sampler_bad_input():
    options = {k: v for k, v in SMALL.items() if k != "task_options"}
    with pytest.raises(ValueError, match="not both"):
        run_online(1, seed=0, task_sampler=random_small_task, **SMALL)
    with pytest.raises(TypeError, match="task_sampler must be a callable"):
        run_online(1, seed=0, task_sampler="factory", **options)
    with pytest.raises(TypeError, match="task_sampler returned dict, not a Domain"):
        run_online(1, seed=0, task_sampler=lambda rng: {}, **options)
    with pytest.raises(ValueError, match=r"has no features \['Colour'\]"):
        run_online(
            1, seed=0, task_sampler=random_small_task, **{**options, "features": ["Colour"]}
        )


def test_checkpoint_records_ties(tmp_path):
    path = tmp_path / "ties.nc"
    run_online(1, seed=8, ties="first", checkpoint=path, **SMALL)
    with pytest.raises(ValueError, match="other settings.*ties"):
        run_online(2, seed=8, checkpoint=path, **SMALL)
    with pytest.raises(ValueError, match="directory"):
        run_online(1, seed=8, checkpoint=tmp_path, **SMALL)


def test_checkpoint_with_a_dataarray_theta_prior(tmp_path):
    actions = ["N", "S", "E", "W", "Procure", "Assemble"]
    prior = xr.DataArray([1.0, 1.0, 1.0, 1.0, 0.5, 0.5], dims="action", coords={"action": actions})
    selector = OnlineFeatureSelector(theta_prior=prior)
    path = tmp_path / "prior.nc"
    run_online(1, seed=9, selector=selector, checkpoint=path, **SMALL)
    resumed = run_online(2, seed=9, selector=selector, checkpoint=path, **SMALL)
    straight = run_online(2, seed=9, selector=selector, **SMALL)
    xr.testing.assert_identical(resumed.results, straight.results)
    other = OnlineFeatureSelector(theta_prior=prior * 2)
    with pytest.raises(ValueError, match="other settings.*selector"):
        run_online(2, seed=9, selector=other, checkpoint=path, **SMALL)


KILLED_RUN = """
import sys, time
from bayes_featsel.online.loop import run_online
run_online({n}, seed={seed}, checkpoint=sys.argv[1], callback=lambda run: time.sleep(0.2),
           **{small!r})
"""


def test_resume_after_kill_equals_uninterrupted_run(tmp_path):
    n, seed = 8, 21
    path = tmp_path / "killed.nc"
    script = textwrap.dedent(KILLED_RUN.format(n=n, seed=seed, small=SMALL))
    proc = subprocess.Popen(
        [sys.executable, "-c", script, str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    done = 0
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if path.exists():
                done = int(io.load_groups(path)["/"].attrs["n_tasks_done"])
                if done >= 1:
                    break
            time.sleep(0.02)
        proc.kill()
    finally:
        _, err = proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL, f"the run ended by itself: {err.decode()[-2000:]}"
    done = int(io.load_groups(path)["/"].attrs["n_tasks_done"])
    assert 1 <= done < n
    resumed_tasks = []
    resumed = run_online(
        n, seed=seed, checkpoint=path, callback=lambda r: resumed_tasks.append(r.n_tasks), **SMALL
    )
    assert resumed_tasks == list(range(done + 1, n + 1))  # it resumed, it did not restart
    straight = run_online(n, seed=seed, **SMALL)
    xr.testing.assert_identical(resumed.results, straight.results)
    xr.testing.assert_identical(resumed.history, straight.history)
    xr.testing.assert_identical(resumed.selector.counts_, straight.selector.counts_)
    assert resumed.rng.bit_generator.state == straight.rng.bit_generator.state
    saved = io.load_groups(path)
    assert int(saved["/"].attrs["n_tasks_done"]) == n
    assert json.loads(saved["/"].attrs["run_params"])["episodes"] == SMALL["episodes"]


def test_loading_refuses_other_formats_and_versions():
    from bayes_featsel.io import schema as bio

    bio.check_format({"format": "x", "format_version": 1}, "x", 1, "file")  # accepted
    assert bio.check_format({"format": "x", "format_version": np.int64(2)}, "x", 2, "f") == 2
    with pytest.raises(ValueError, match="file is not a x file"):
        bio.check_format({"format": "y", "format_version": 1}, "x", 1, "file")
    with pytest.raises(
        ValueError, match="has format_version 2; this version of bayes_featsel reads "
        "format_version 1 only"
    ):  # fmt: skip
        bio.check_format({"format": "x", "format_version": 2}, "x", 1, "file")
    for bad in (1.9, 1.0, "1", True, None):  # integers only: 1.9 is not version 1
        with pytest.raises(TypeError, match="format_version must be an integer"):
            bio.check_format({"format": "x", "format_version": bad}, "x", 1, "file")


# ------------------------------------------------------------------ rule="bayes"
def test_bayes_rule_fnml_after_task_1_then_the_task_level_predictive(tasks, card):
    """The selector keeps each task's counts and selects as select_features(rule="bayes")
    on them: by the state-level fNML with one task, by the predictive from task 2 on; the
    history's criterion is the search's score at its stop, its inclusion the search's."""
    data = tasks(4, n_states=300)
    sel = OnlineFeatureSelector(rule="bayes", prior=0.7)
    plain = None
    for t, (obs, opt) in enumerate(data, start=1):
        sel.partial_fit(obs, opt)
        plain = bfs.count_actions(obs, opt, counts=plain, task=t)  # dense, task dim
        assert sel.task_counts_.coords["task"] == list(range(1, t + 1))
        np.testing.assert_array_equal(sel.task_counts_.to_dataarray().values, plain.values)
        expect = bfs.select_features(plain, rule="bayes", prior=0.7)
        assert sel.selected_ == expect == bfs.select_features(sel.task_counts_, rule="bayes",
                                                              prior=0.7)  # fmt: skip
        row = sel.history_.sel(task=t)
        name = "fnml" if t == 1 else "predictive"
        assert str(row["criterion_name"].values) == name
        if t == 1:
            path = bfs.search_features(plain, direction="stepwise", score=name)
        else:
            path = bfs.search_features(plain, score=name, prior=0.7)
        assert path.attrs["selected"] == sel.selected_
        np.testing.assert_array_equal(row["inclusion"].values, path["inclusion"].values)
        assert float(row["criterion"]) == pytest.approx(
            float(path["score"].isel(step=path.attrs["stop"])), rel=1e-12, abs=1e-12
        )
        if t > 1:
            pred = bfs.task_predictive(plain, sel.selected_, prior=0.7)
            assert float(row["criterion_se"]) == pytest.approx(float(pred["se"]), rel=1e-12)
        else:
            assert np.isnan(float(row["criterion_se"]))
    assert sel.history_["criterion"].attrs["units"] == "nats"


def test_bayes_rule_uses_the_tasks_where_the_summed_evidence_keeps_everything():
    """The factory's point: with tasks, the per-task criterion is not the summed
    counts' state-level evidence."""
    sel = OnlineFeatureSelector(rule="bayes")
    for t in range(3):
        domain = sample_task(np.random.default_rng(t), **SMALL["task_options"])
        obs = domain.observations.sel(feature=FEATURE_SETS["phi3"])
        sel.partial_fit(obs, solve_task(domain).optimal())
    assert sel.selected_ == bfs.select_features(sel.task_counts_, rule="bayes")
    assert str(sel.history_["criterion_name"].values[-1]) == "predictive"
    assert sel.history_["criterion"].values[-1] < 0  # a log probability
    # before per-task counts it searched the summed counts' state-level evidence
    summed = bfs.search_features(sel.counts_, score="evidence").attrs["selected"]
    assert len(summed) > len(sel.selected_)


def test_other_rules_keep_task_counts_without_a_criterion(tasks):
    data = tasks(3)
    for params in ({}, {"rule": "evidence"}, {"rule": 0.05}):
        sel = OnlineFeatureSelector(**params)
        for obs, opt in data:
            sel.partial_fit(obs, opt)
        summed = sel.task_counts_.sum("task").to_dataarray()
        np.testing.assert_array_equal(summed.values, sel.counts_.values)
        assert np.isnan(sel.history_["criterion"].values).all()
        assert np.isnan(sel.history_["criterion_se"].values).all()
        assert (sel.history_["criterion_name"].values == "none").all()
        assert np.isnan(sel.history_["inclusion"].values).all()


def test_bayes_selector_round_trip_and_checkpoint(tmp_path, tasks):
    data = tasks(4, n_states=300)
    sel = OnlineFeatureSelector(rule="bayes", seed=1)
    for obs, opt in data[:2]:
        sel.partial_fit(obs, opt)
    back = OnlineFeatureSelector.load(sel.save(tmp_path / "b.nc"))
    assert back.task_counts_ == sel.task_counts_
    xr.testing.assert_identical(back.history_, sel.history_)
    for obs, opt in data[2:]:
        sel.partial_fit(obs, opt)
        back.partial_fit(obs, opt)
        assert back.selected_ == sel.selected_
    assert back.task_counts_ == sel.task_counts_
    xr.testing.assert_identical(back.history_, sel.history_)
    # a run with rule="bayes" resumes from its checkpoint to the uninterrupted run
    path = tmp_path / "run.nc"
    options = {"seed": 3, "selector": OnlineFeatureSelector(rule="bayes"), **SMALL}
    run_online(2, checkpoint=path, **options)
    resumed = run_online(3, checkpoint=path, **options)
    straight = run_online(3, **options)
    assert resumed.selector.task_counts_ == straight.selector.task_counts_
    xr.testing.assert_identical(resumed.selector.history_, straight.selector.history_)
    assert list(resumed.selector.history_["criterion_name"].values) == [
        "fnml", "predictive", "predictive"
    ]  # fmt: skip
    assert np.isfinite(resumed.selector.history_["inclusion"].values).all()


def test_bayes_with_task_counts_fails_cleanly(tasks):
    data = tasks(2)
    sel = OnlineFeatureSelector(rule="bayes")
    sel.partial_fit(*data[0])
    before = sel.task_counts_
    obs, opt = data[1]
    with pytest.raises(ValueError):
        sel.partial_fit(obs.isel(feature=[0, 1]), opt)  # other features: refused
    assert sel.task_counts_ is before and sel.n_tasks_ == 1


def test_a_run_records_the_wall_form_it_draws_its_tasks_with(tmp_path):
    # task_options that name no wall form get the default preset's name in the settings,
    # so the checkpoint keeps meaning the same tasks whatever the default later becomes
    from bayes_featsel.domains.factory import DEFAULT_PRESET

    run = run_online(1, seed=2, **SMALL)
    assert run.settings["task_options"]["preset"] == DEFAULT_PRESET
    named = run_online(1, seed=2, **{**SMALL, "task_options": {**SMALL["task_options"],
                                                                "preset": DEFAULT_PRESET}})
    xr.testing.assert_identical(run.results, named.results)
    walls = {**SMALL, "task_options": {**SMALL["task_options"], "segment_length": (1, 1)}}
    assert "preset" not in run_online(1, seed=2, **walls).settings["task_options"]


def test_the_history_inclusion_is_checked_and_optional(tasks):
    data = tasks(2, n_states=300)
    sel = OnlineFeatureSelector(rule="bayes")
    for obs, opt in data:
        sel.partial_fit(obs, opt)
    groups = sel.to_groups()
    key = next(k for k in groups if k.endswith("/history"))
    # a history written before inclusion was recorded loads without it
    old = {**groups, key: groups[key].drop_vars("inclusion")}
    back = OnlineFeatureSelector.from_groups(old)
    assert "inclusion" not in back.history_ and back.selected_ == sel.selected_
    obs, opt = tasks(3, n_states=300)[2]
    back.partial_fit(obs, opt)  # a new row brings it, NaN on the rows before
    assert np.isnan(back.history_["inclusion"].values[:2]).all()
    assert np.isfinite(back.history_["inclusion"].values[2]).all()
    again = OnlineFeatureSelector.from_groups(back.to_groups())  # and it reads back
    xr.testing.assert_identical(again.history_, back.history_)
    for bad, match in ((1.5, r"in \[0, 1\]"), (np.nan, "each task's row finite")):
        edited = groups[key].copy(deep=True)
        edited["inclusion"].values[0, 0] = bad
        with pytest.raises(ValueError, match=match):
            OnlineFeatureSelector.from_groups({**groups, key: edited})
    plain = OnlineFeatureSelector()  # no search: its inclusion must be NaN
    plain.partial_fit(*data[0])
    groups = plain.to_groups()
    edited = groups[key].copy(deep=True)
    edited["inclusion"].values[:] = 0.5
    with pytest.raises(ValueError, match="NaN where criterion_name is 'none'"):
        OnlineFeatureSelector.from_groups({**groups, key: edited})
