"""Inputs that cannot mislead: a fuzz of count tensors (with their priors and labels) and one
example per refusal.

The fuzz draws count tensors (1–4 feature dims, int/uint/float16/32/64 dtypes, zeros, huge
values up to 1e308 and inf, NaN, negative values, subnormals, duplicate/None/mixed labels)
and calls every public function that reads counts.  Each call must return finite numbers
within the bounds every entropy obeys, or raise a ``ValueError``/``TypeError`` that names an
argument.  The generator and the oracle live in ``benchmarks/_probe_inputs.py``, whose
``probe`` runs the same fuzz at full size on a numpy generator; here hypothesis drives it.
"""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import bayes_featsel as bfs
from bayes_featsel import memory
from bayes_featsel.datasets import synthetic_policy


def _load_probe():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "_probe_inputs.py"
    spec = importlib.util.spec_from_file_location("_probe_inputs", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("_probe_inputs", module)
    spec.loader.exec_module(module)
    return module


probe = _load_probe()


# ------------------------------------------------------------------------------ the fuzz


class HypothesisChooser(probe.Chooser):
    """The probe's choices drawn by hypothesis, so that a failure shrinks."""

    def __init__(self, data: st.DataObject):
        self.data = data

    def pick(self, options):
        return self.data.draw(st.sampled_from(list(options)))

    def integer(self, low, high):
        return self.data.draw(st.integers(low, high))

    def chance(self, p):
        # shrinks towards 0, i.e. False: the clean input
        return self.data.draw(st.integers(0, 999)) >= round(1000 * (1 - p))

    def cells(self, options, shape):
        return self.data.draw(arrays(np.float64, shape, elements=st.sampled_from(options)))

    def hostile(self):
        return self.data.draw(
            st.one_of(
                st.sampled_from(probe.HOSTILE_CELLS),
                st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
            )
        )


@settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(st.data())
def test_every_function_answers_finite_numbers_or_names_the_argument(data):
    case = probe.random_case(HypothesisChooser(data))
    faults = [o for o in probe.run_case(case) if o.status not in ("ok", "named")]
    assert not faults, "\n".join(f"{o.call}: {o.status}: {o.detail}" for o in faults)


def test_probe_runs_and_counts():
    (row,) = probe.probe(tensors=25, seed=3)
    assert row["kind"] == "count tensors" and row["tried"] == 25
    assert row["calls"] == 25 * len(probe.CALLS)
    assert row["crashes"] == row["silent_wrong"] == row["refused_valid"] == 0, row["examples"]
    assert row["errors_naming_argument"] > 0


def test_oracle_flags_what_the_old_code_got_wrong():
    # the oracle itself: a NaN result and an accepted bad input are both faults
    counts = xr.DataArray([[1.0, 2.0], [3.0, 4.0]], dims=("f", "action"))
    case = probe.Case(counts=counts)
    assert probe.judge("conditional_entropy/plugin", xr.DataArray(np.nan), case)
    assert probe.judge("conditional_entropy/plugin", xr.DataArray(1.5), case)  # > log2 2
    assert probe.judge("conditional_entropy/plugin", xr.DataArray(0.5), case) is None
    assert probe.counts_fault(counts.assign_coords(f=[0, 0.0]))
    assert probe.counts_fault(counts * 1e305)
    assert probe.counts_fault(counts) is None


# ------------------------------------------------------------------------------ labels


def _objects(labels: list) -> np.ndarray:
    """The labels as a 1-d object array, exactly as given (tuples stay whole)."""
    out = np.empty(len(labels), dtype=object)
    for i, x in enumerate(labels):
        out[i] = x
    return out


#: (labels, error, match): value labels that would merge two values, or change when saved.
BAD_LABELS = [
    pytest.param([0, 0.0], ValueError, r"repeated labels \(0 and 0\.0\)", id="0-and-0.0"),
    pytest.param(["x", "x"], ValueError, r"repeated labels \('x'\)", id="x-x"),
    pytest.param([1, True], TypeError, r"label True is a bool", id="1-and-True"),
    pytest.param([1, "1"], ValueError, r"mix strings and numbers", id="1-and-'1'"),
    pytest.param([None, "x"], TypeError, r"None is not a label", id="None"),
    pytest.param([0.5, float("nan")], ValueError, r"NaN is not a label", id="nan"),
    pytest.param(["a", "a\x00"], ValueError, r"repeated labels", id="nul-equal-once-stored"),
    pytest.param([2**53, 2**53 + 1, 0.5], ValueError, r"repeated labels", id="equal-as-float"),
    pytest.param([2**64], ValueError, r"does not fit in int64", id="past-int64"),
    pytest.param([(1, 2)], TypeError, r"is a tuple", id="tuple"),
]  # fmt: skip


@pytest.mark.parametrize(("labels", "error", "match"), BAD_LABELS)
def test_empty_counts_refuses_labels_naming_the_feature(labels, error, match):
    with pytest.raises(error, match=r"values\['terrain'\].*" + match):
        bfs.empty_counts({"terrain": labels}, ["N", "S"])
    with pytest.raises(error, match=r"actions.*" + match):
        bfs.empty_counts({"terrain": ["free", "wall"]}, labels)


@pytest.mark.parametrize(("labels", "error", "match"), BAD_LABELS)
def test_count_actions_refuses_labels_wherever_they_enter(labels, error, match):
    n = len(labels)
    obs = xr.DataArray(
        np.arange(n)[:, None], dims=("state", "feature"), coords={"feature": ["terrain"]}
    )
    opt = np.ones((n, 2), dtype=bool)
    with pytest.raises(error, match=r"values\['terrain'\].*" + match):
        bfs.count_actions(obs, opt, values={"terrain": labels})
    with pytest.raises(error, match=r"observations\.attrs\['values'\]\['terrain'\].*" + match):
        bfs.count_actions(obs.assign_attrs(values={"terrain": labels}), opt)
    # counts' coords (a DataArray the user made: xarray lets duplicates through, and an index
    # turns None into NaN)
    if None in labels:
        error, match = (TypeError, ValueError), r"(None|NaN) is not a label"
    counts = xr.DataArray(np.zeros((n, 2)), dims=("terrain", "action"))
    counts = counts.assign_coords(terrain=_objects(labels))
    with pytest.raises(error, match=r"counts coord 'terrain'.*" + match):
        bfs.count_actions(obs, opt, counts=counts)
    with pytest.raises(error, match=r"counts coord 'terrain'.*" + match):
        bfs.feature_importance(counts)
    # optimal's action coords, and counts' action coords
    if n >= 2:
        mask = xr.DataArray(
            np.ones((n, n), dtype=bool),
            dims=("state", "action"),
            coords={"action": _objects(labels)},
        )
        with pytest.raises(error, match=r"optimal coord 'action'.*" + match):
            bfs.count_actions(obs, mask, values={"terrain": list(range(n))})
        acts = xr.DataArray(np.ones((2, n)), dims=("terrain", "action"))
        acts = acts.assign_coords(action=_objects(labels))
        with pytest.raises(error, match=r"counts coord 'action'.*" + match):
            bfs.action_prior(acts)


@pytest.mark.parametrize(("labels", "error", "match"), BAD_LABELS)
def test_prior_over_actions_refuses_bad_labels(labels, error, match):
    if None in labels:  # an index stores None as NaN
        error, match = (TypeError, ValueError), r"(None|NaN) is not a label"
    counts = bfs.empty_counts({"x": [0, 1]}, ["N", "S"]) + 1.0
    prior = xr.DataArray(np.ones(len(labels)), dims="action")
    prior = prior.assign_coords(action=_objects(labels))
    with pytest.raises(error, match=r"prior coord 'action'.*" + match):
        bfs.action_prior(counts, prior=prior)


def test_duplicate_labels_used_to_merge_rows():
    # before: [0, 0.0] became one row holding both values' counts; now a clear refusal
    obs = xr.DataArray(
        [[0], [1]], dims=("state", "feature"), coords={"feature": ["x"]},
        attrs={"values": {"x": [0, 0.0]}},
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"observations\.attrs\['values'\]\['x'\] has repeated"):
        bfs.count_actions(obs, np.eye(2, dtype=bool))


def test_prior_lacking_actions_names_both_label_sets():
    counts = bfs.empty_counts({"x": [0, 1]}, ["1", "2"]) + 1.0
    prior = xr.DataArray([1.0, 1.0], dims="action", coords={"action": [1, 2]})
    with pytest.raises(ValueError, match=r"prior lacks actions \['1', '2'\].*\[1, 2\]"):
        bfs.feature_importance(counts, method="posterior", prior=prior)


def test_action_labels_of_another_kind_are_a_clear_error():
    obs = xr.DataArray([[0], [1]], dims=("state", "feature"), coords={"feature": ["x"]})
    counts = bfs.empty_counts({"x": [0, 1]}, ["1", "2"])
    opt = xr.DataArray(np.eye(2, dtype=bool), dims=("state", "action"), coords={"action": [1, 2]})
    with pytest.raises(ValueError, match=r"optimal's action labels \[1, 2\] .* \['1', '2'\]"):
        bfs.count_actions(obs, opt, counts=counts)
    # the same labels in another order are reordered, not refused: each lands at its label
    swapped = opt.isel(action=[1, 0]).assign_coords(action=["2", "1"])
    out = bfs.count_actions(obs, swapped, counts=counts)
    np.testing.assert_array_equal(out.values, np.eye(2))


# ------------------------------------------------------------------------------ codes


@pytest.mark.parametrize(
    ("dtype", "code"),
    [
        pytest.param("uint64", 2**63, id="uint64-2^63"),
        pytest.param("uint64", 2**64 - 1, id="uint64-max"),  # used to wrap to -1: the last row
        pytest.param("uint32", 2**32 - 1, id="uint32-max"),
        pytest.param("int8", 2, id="int8-one-past"),
    ],
)
def test_codes_are_range_checked_in_every_dtype(dtype, code):
    counts = xr.DataArray([[1.0, 0.0], [0.0, 1.0]], dims=("x", "action"), coords={"x": ["a", "b"]})
    obs = xr.DataArray(
        np.array([[0], [code]], dtype=dtype), dims=("state", "feature"),
        coords={"feature": ["x"]},
    )  # fmt: skip
    with pytest.raises(ValueError, match=rf"observations.*code {code} .*out of range"):
        bfs.prior_table(counts, obs)
    with pytest.raises(ValueError, match=rf"observations.*code {code} .*out of range"):
        bfs.count_actions(obs, np.eye(2, dtype=bool), values={"x": ["a", "b"]})


# ------------------------------------------------------------------------------ large counts

METHODS = [
    pytest.param({"method": "plugin"}, id="plugin"),
    pytest.param({"method": "posterior"}, id="posterior"),
    pytest.param({"method": "posterior", "model": "joint"}, id="joint"),
    pytest.param({"method": "evidence"}, id="evidence"),
]
#: Cells whose total passes 2**53 (before: NaN, [] selected, or 'infinite').
HUGE = [
    pytest.param([[1e305, 1e305], [1e305, 1e305]], "total count 4e\\+305", id="1e305"),
    pytest.param([[1e200, 1.0], [1.0, 1e200]], "total count 2e\\+200", id="1e200"),
    pytest.param(
        [[1e308, 1e308], [0.0, 1.0]], "total count overflows float64", id="two-finite-1e308"
    ),
    pytest.param(
        [[2.0**52, 2.0**51], [2.0**51, 0.0]], "total count 9007199254740992 is not", id="2^53"
    ),
    pytest.param(
        [[2.0**52, 2.0**52], [1.0, 1.0]], "total count 9007199254740994 is not below", id="2^53+2"
    ),
]


@pytest.mark.parametrize("kw", METHODS)
@pytest.mark.parametrize(("cells", "match"), HUGE)
def test_counts_past_2_53_are_refused_for_every_method(kw, cells, match):
    counts = xr.DataArray(cells, dims=("x", "action"))
    with pytest.raises(ValueError, match=r"counts: " + match + r".*MAX_TOTAL_COUNT = 2\*\*53"):
        bfs.feature_importance(counts, **kw)
    rule = "evidence" if kw["method"] == "evidence" else "mean"
    with pytest.raises(ValueError, match="MAX_TOTAL_COUNT"):
        bfs.select_features(counts, rule=rule, **({} if rule == "evidence" else kw))


@pytest.mark.parametrize("kw", METHODS)
def test_counts_at_2_53_give_finite_numbers(kw):
    # just below the documented bound MAX_TOTAL_COUNT = 2**53, where float64 still counts
    counts = xr.DataArray([[2.0**51, 2.0**50], [2.0**50, 2.0**51]], dims=("x", "action"))
    assert float(counts.sum()) < 2**53
    imp = bfs.feature_importance(counts, **kw)
    for name in imp.data_vars:
        assert np.isfinite(imp[name].values).all(), name
    assert np.isfinite(imp.attrs["H_full"])
    assert bfs.select_features(counts, **kw) in ([], ["x"])


def test_priors_past_the_bound_are_refused():
    counts = xr.DataArray([[1.0, 2.0], [3.0, 4.0]], dims=("x", "action"))
    with pytest.raises(ValueError, match=r"prior: its mass per context .* MAX_TOTAL_COUNT"):
        bfs.feature_importance(counts, method="posterior", prior=1e300)
    with pytest.raises(ValueError, match=r"prior: its mass per context"):
        bfs.action_prior(counts, prior=[1e308, 1e308])
    with pytest.raises(ValueError, match=r"prior: counts plus the prior over all 2 contexts"):
        bfs.feature_importance(counts, method="evidence", prior=2.0**51)
    with pytest.raises(ValueError, match=r"prior: pseudo-counts must be 0 or at least"):
        bfs.feature_importance(counts, method="evidence", prior=5e-324)


def test_adding_past_the_bound_is_refused():
    obs = xr.DataArray([[0], [1]], dims=("state", "feature"), coords={"feature": ["x"]})
    full = bfs.empty_counts({"x": [0, 1]}, ["a", "b"])
    full[0] = [2.0**52, 2.0**52 - 1]  # one below the bound: accepted, but not two more
    with pytest.raises(ValueError, match=r"counts: adding 2 counts would reach MAX_TOTAL_COUNT"):
        bfs.count_actions(obs, np.eye(2, dtype=bool), counts=full)


def test_subnormal_counts_keep_the_plugin_entropy():
    counts = xr.DataArray([[1.0, 2.0], [3.0, 0.0]], dims=("x", "action"))
    expected = float(bfs.conditional_entropy(counts))
    for scale in (1e-300, 1e-310, 1e-320):
        assert float(bfs.conditional_entropy(counts * scale)) == pytest.approx(expected, rel=1e-12)


# ------------------------------------------------------------------------------ zero actions

ZERO_ACTIONS = [
    pytest.param(lambda: bfs.empty_counts({"x": [0, 1]}, []), r"actions is empty", id="empty"),
    pytest.param(
        lambda: bfs.count_actions(
            xr.DataArray([[0]], dims=("state", "feature")), np.zeros((1, 0), bool),
            values={0: ["a"]},
        ),
        r"optimal has no actions", id="count_actions",
    ),
    pytest.param(
        lambda: bfs.feature_importance(xr.DataArray(np.zeros((2, 0)), dims=("x", "action"))),
        r"counts has no actions", id="counts",
    ),
    pytest.param(
        lambda: bfs.action_prior(xr.DataArray(np.zeros((2, 0)), dims=("x", "action"))),
        r"counts has no actions", id="action_prior",
    ),
    pytest.param(
        lambda: synthetic_policy(10, n_actions=0), r"n_actions must be >= 1", id="synthetic"
    ),
    pytest.param(
        lambda: bfs.feature_importance(xr.DataArray(np.zeros((0, 2)), dims=("x", "action"))),
        r"counts: feature\(s\) \['x'\] have no values", id="feature-without-values",
    ),
]  # fmt: skip


@pytest.mark.parametrize(("call", "match"), ZERO_ACTIONS)
def test_zero_actions_are_refused_clearly(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ------------------------------------------------------------------------------ feature names


@pytest.mark.parametrize(
    "names",
    [pytest.param(None, id="no-feature-coord"), pytest.param([3, 7], id="int-feature-names")],
)
def test_integer_feature_names_work_end_to_end(names):
    obs, opt = synthetic_policy(300, {"a": 3, "b": 4}, ["a"], n_actions=3, seed=2)
    codes = xr.DataArray(obs.values, dims=("state", "feature"))
    keys = [0, 1] if names is None else names
    if names is not None:
        codes = codes.assign_coords(feature=names)
    codes.attrs["values"] = {keys[0]: ["lo", "mid", "hi"], keys[1]: [0, 1, 2, 3]}
    counts = bfs.count_actions(codes, opt)
    assert list(counts.dims) == [*keys, "action"]
    assert counts.coords[keys[0]].values.tolist() == ["lo", "mid", "hi"]  # labels travel
    named = bfs.count_actions(obs, opt)
    np.testing.assert_array_equal(counts.values, named.values)

    for kw in ({}, {"method": "posterior"}, {"method": "evidence"}):
        imp = bfs.feature_importance(counts, **kw)
        assert imp.feature.values.tolist() == keys
        ref = bfs.feature_importance(named, **kw)
        np.testing.assert_allclose(imp.delta.values, ref.delta.values)
    selected = bfs.select_features(counts, rule="evidence")
    assert selected == [keys[0]]
    kept = bfs.keep(counts, selected)
    assert list(kept.dims) == [keys[0], "action"]
    np.testing.assert_array_equal(kept.values, bfs.keep(named, "a").values)
    np.testing.assert_allclose(
        bfs.prior_table(kept, codes), bfs.prior_table(bfs.keep(named, "a"), obs)
    )
    theta = bfs.action_prior(kept, prior=0.5)
    assert theta.coords[keys[0]].values.tolist() == ["lo", "mid", "hi"]
    moments = bfs.entropy_moments(counts)
    assert list(moments["mean"].dims) == keys
    # counts add into counts, and into a new task slice
    twice = bfs.count_actions(codes, opt, counts=counts)
    np.testing.assert_array_equal(twice.values, 2 * counts.values)
    tasks = bfs.count_actions(codes, opt, task="t1")
    tasks = bfs.count_actions(codes, opt, counts=tasks, task="t2")
    tasks = bfs.count_actions(codes, opt, counts=tasks, task="t2")
    assert tasks.sizes["task"] == 2
    np.testing.assert_array_equal(tasks.sum("task").values, 3 * counts.values)


def test_feature_names_follow_the_label_rules():
    obs = xr.DataArray(
        [[0, 1]], dims=("state", "feature"), coords={"feature": np.array([1, "1"], dtype=object)}
    )
    with pytest.raises(ValueError, match=r"observations feature names.*mix strings and numbers"):
        bfs.count_actions(obs, np.ones((1, 2), bool), values={1: [0], "1": [0, 1]})
    counts = xr.DataArray(np.ones((2, 2, 2)), dims=("x", 0, "action"))
    with pytest.raises(ValueError, match=r"counts feature names.*mix strings and numbers"):
        bfs.feature_importance(counts)


# ------------------------------------------------------------------------------ memory guard


#: The paper's φ4 grown by one position feature at a time: 4 values each, Items 3, 6 actions.
def _cards(n_features: int) -> dict[str, int]:
    return {f"Pos{k}": 4 for k in range(n_features - 1)} | {"Items": 3}


def test_dense_counts_past_the_budget_fail_fast_with_size_and_remedy():
    obs, opt = synthetic_policy(50, _cards(14), n_actions=6, seed=0)
    with memory.temporary_memory_budget(1024**3):
        t0 = time.perf_counter()
        with pytest.raises(bfs.MemoryBudgetError) as info:
            bfs.count_actions(obs, opt)
        assert time.perf_counter() - t0 < 5
        message = str(info.value)
        assert "dense counts of shape (4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 3, 6)" in message
        assert "9.0 GiB" in message and "memory budget of 1.0 GiB" in message
        assert "bayes_featsel.keep" in message and "sparse=True" in message
        assert isinstance(info.value, ValueError)
        values = {f: list(range(k)) for f, k in _cards(14).items()}
        with pytest.raises(bfs.MemoryBudgetError, match=r"dense counts of shape .* 9\.0 GiB"):
            bfs.empty_counts(values, list("NSEWPA"))
        # twelve features fit: counted, and the size is what the guard computed
        small = bfs.count_actions(obs.isel(feature=slice(11, None)), opt)
        assert small.nbytes == math.prod(small.shape) * 8 < 1024**3


def test_converting_counts_to_float64_is_guarded():
    counts = xr.DataArray(np.ones((64, 64, 8), dtype=np.uint8), dims=("x", "y", "action"))
    with memory.temporary_memory_budget(200_000):
        with pytest.raises(bfs.MemoryBudgetError, match=r"counts converted from uint8 to float64"):
            bfs.feature_importance(counts)


def test_joint_draws_are_guarded():
    counts = xr.DataArray(np.ones((32, 32, 4)), dims=("x", "y", "action"))
    with memory.temporary_memory_budget(100_000):
        with pytest.raises(bfs.MemoryBudgetError, match=r"joint model.*model='context'"):
            bfs.feature_importance(counts, method="posterior", model="joint", draws=4, seed=0)


def test_fourteen_features_fail_fast_in_a_process_with_8_gib():
    # the setting of the issue: an 8 GiB process, where 14 features were killed; here the
    # limit is RLIMIT_AS (the budget reads the smallest of RAM, RLIMIT_AS and the cgroup's)
    resource = pytest.importorskip("resource")
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard not in (resource.RLIM_INFINITY, -1) and hard < 8 * 1024**3:
        pytest.skip("this process may not raise its address-space limit to 8 GiB")
    script = (
        "import resource, time, bayes_featsel as bfs\n"
        "resource.setrlimit(resource.RLIMIT_AS, (8 * 1024**3, 8 * 1024**3))\n"
        "cards = {f'Pos{k}': 4 for k in range(13)} | {'Items': 3}\n"
        "t0 = time.perf_counter()\n"
        "try:\n"
        "    bfs.empty_counts({f: list(range(k)) for f, k in cards.items()}, list('NSEWPA'))\n"
        "except bfs.MemoryBudgetError as err:\n"
        "    print(f'{time.perf_counter() - t0:.3f}', bfs.memory_budget(), err)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != memory.ENV_VAR}
    run = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=env
    )
    assert run.returncode == 0, run.stderr
    seconds, budget, message = run.stdout.split(" ", 2)
    assert float(seconds) < 1.0
    assert int(budget) <= 4 * 1024**3
    assert (
        "dense counts of shape" in message
        and "would take 9.0 GiB, over the memory budget" in message
    )
