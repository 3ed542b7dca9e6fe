"""search_features: paths against brute-force loops, the structural cases, bad input."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel.datasets import (
    PLUGIN_BIAS,
    REDUNDANT,
    STRUCTURAL,
    fresh_noise_distractors,
    plugin_bias,
    structural_counts,
    synthetic_counts,
    synthetic_policy,
    xor_features,
)
from bayes_featsel.selection.search import inclusion_orders, search_features


@pytest.fixture(scope="module")
def counts():
    return synthetic_counts(3000, {"x": 3, "y": 2, "z": 4, "w": 2}, ["x", "z"], seed=1)


def log_evidence(counts, subset, per_cell):
    """Dirichlet–multinomial log evidence, written plainly over the dense contexts."""
    table = bfs.keep(counts, subset).transpose(*subset, "action").values
    table = table.reshape(-1, table.shape[-1])
    total = 0.0
    for row in table:
        total += math.lgamma(per_cell * len(row)) - math.lgamma(row.sum() + per_cell * len(row))
        total += sum(math.lgamma(n + per_cell) - math.lgamma(per_cell) for n in row)
    return total


def brute_force(counts, direction, value, improves=None):
    """Greedy search written plainly: `value(larger, f)` is the importance of f in `larger`."""
    features = [d for d in counts.dims if d not in ("task", "action")]
    current = list(features) if direction == "backward" else []
    moved, deltas, gaps = [], [], []
    while current if direction == "backward" else len(current) < len(features):
        if direction == "backward":
            scored = [(value(current, f), f) for f in current]
            scored.sort(key=lambda p: p[0])  # stable: ties keep the counts' order
        else:
            scored = []
            for f in features:
                if f not in current:
                    larger = [g for g in features if g in current or g == f]
                    scored.append((value(larger, f), f))
            scored.sort(key=lambda p: -p[0])
        delta, f = scored[0]
        moved.append(f)
        deltas.append(delta)
        gaps.append(abs(delta - scored[1][0]) if len(scored) > 1 else math.nan)
        current = [g for g in current if g != f] if direction == "backward" else current + [f]
    return moved, np.array(deltas), np.array(gaps)


@pytest.mark.parametrize("direction", ["backward", "forward"])
@pytest.mark.parametrize("prior", [0.5, 2.0])
def test_evidence_path_equals_a_brute_force_loop(counts, direction, prior):
    k = dict(counts.sizes)
    features = [d for d in counts.dims if d != "action"]

    def move(larger, f):  # α⁰ on the larger set, K_f·α⁰ on the smaller
        smaller = [g for g in larger if g != f]
        return log_evidence(counts, larger, prior) - log_evidence(counts, smaller, prior * k[f])

    def anchored(larger, f):  # α⁰ on the counts' full set, ∏_{g∉S} K_g·α⁰ on a set S
        smaller = [g for g in larger if g != f]

        def scale(s):
            return math.prod(k[g] for g in features if g not in s)

        return log_evidence(counts, larger, prior * scale(larger)) - log_evidence(
            counts, smaller, prior * scale(smaller)
        )

    for anchor, value in (("move", move), ("counts", anchored)):
        moved, deltas, gaps = brute_force(counts, direction, value)
        for form in (counts, bfs.SparseCounts.from_dataarray(counts)):
            path = search_features(form, direction=direction, prior=prior, anchor=anchor)
            assert path["moved"].values[1:].tolist() == moved
            np.testing.assert_allclose(path["delta"].values[1:], deltas, rtol=1e-10)
            np.testing.assert_allclose(path["gap"].values[1:], gaps, rtol=1e-9, atol=1e-9)
            sign = -1 if direction == "backward" else 1
            np.testing.assert_allclose(
                path["score"].values, np.r_[0, np.cumsum(sign * deltas)], rtol=1e-10, atol=1e-9
            )
            assert path.attrs["anchor"] == anchor
            assert path.attrs["units"].startswith("nats")


def test_evidence_moves_are_feature_importance_log_bayes_factors(counts):
    """Move anchor: the log BF of `feature_importance(keep(counts, S), method="evidence")`;
    counts anchor: the same with α⁰·∏_{g∉S} K_g, and from the full set exactly the rule's."""
    full = bfs.feature_importance(counts, method="evidence", prior=0.5)
    for anchor in ("move", "counts"):
        path = search_features(counts, anchor=anchor)
        first = path["moved"].values[1]
        assert path["delta"].values[1] == pytest.approx(
            float(full["delta"].sel(feature=first)), rel=1e-12
        )
        assert path["delta"].values[1] == pytest.approx(float(full["delta"].min()), rel=1e-12)
    subset = ["x", "z", "w"]  # within a subset S, after y left
    for anchor, a0 in (("move", 0.5), ("counts", 0.5 * counts.sizes["y"])):
        imp = bfs.feature_importance(bfs.keep(counts, subset), method="evidence", prior=a0)
        path = search_features(counts, anchor=anchor)
        assert path["moved"].values[1] == "y"
        second = path["moved"].values[2]
        assert path["delta"].values[2] == pytest.approx(
            float(imp["delta"].sel(feature=second)), rel=1e-12
        )


@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_evidence_finds_the_relevant_features_and_marks_the_stop(counts, direction):
    path = search_features(counts, direction=direction)
    stop = path.attrs["stop"]
    assert path.attrs["selected"] == ["x", "z"]
    selected = path["selected"].isel(step=stop)
    assert path["feature"].values[selected.values].tolist() == ["x", "z"]
    assert path["stopped"].values.tolist() == [s > stop for s in range(path.sizes["step"])]
    # every move up to the stop improves the evidence, the next one does not
    deltas = path["delta"].values
    if direction == "backward":
        assert (deltas[1 : stop + 1] < 0).all() and deltas[stop + 1] > 0
    else:
        assert (deltas[1 : stop + 1] > 0).all() and deltas[stop + 1] <= 0
    assert path.sizes["step"] == 5  # the path goes on past the stop, to the end
    assert path["selected"].isel(step=-1).values.all() == (direction == "forward")


@pytest.mark.parametrize("score", ["plugin", "posterior"])
@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_importance_paths_equal_a_brute_force_loop(counts, score, direction):
    prior = None if score == "plugin" else 0.5

    def value(larger, f):
        imp = bfs.feature_importance(bfs.keep(counts, larger), method=score, prior=prior)
        return float(imp["delta"].sel(feature=f))

    moved, deltas, gaps = brute_force(counts, direction, value)
    dense = search_features(counts, direction=direction, score=score, prior=prior)
    sparse = search_features(
        bfs.SparseCounts.from_dataarray(counts), direction=direction, score=score, prior=prior
    )
    for path in (dense, sparse):
        assert path["moved"].values[1:].tolist() == moved
        np.testing.assert_allclose(path["delta"].values[1:], deltas, atol=1e-12)
        np.testing.assert_allclose(path["gap"].values[1:], gaps, atol=1e-12)
        assert "stop" not in path.attrs and "stopped" not in path  # no stopping point
        for step in range(path.sizes["step"]):
            kept = path["feature"].values[path["selected"].isel(step=step).values].tolist()
            h = bfs.conditional_entropy(bfs.keep(counts, kept), method=score, prior=prior)
            assert path["score"].values[step] == pytest.approx(float(h), abs=1e-12)
    assert ("delta_sd" in dense) == (score == "posterior")
    assert dense.attrs["units"] == "bits"


def test_a_feature_that_changes_nothing_leaves_backward_and_never_joins_forward():
    obs, opt = synthetic_policy(2000, {"x": 3, "c": 1, "z": 4}, ["x", "z"], seed=2)
    counts = bfs.count_actions(obs, opt)
    backward = search_features(counts)
    assert backward["moved"].values[1] == "c" and backward["delta"].values[1] == 0
    assert backward.attrs["selected"] == ["x", "z"]
    forward = search_features(counts, direction="forward")
    assert forward.attrs["selected"] == ["x", "z"] and forward["moved"].values[3] == "c"
    assert forward["delta"].values[3] == 0 and forward["stopped"].values[3]


def test_xor_forward_cannot_see_it_backward_finds_it():
    counts = structural_counts("xor", seed=0)
    forward = search_features(counts, direction="forward")
    # alone, x and y say nothing: every first addition lowers the evidence, so it stops at {}
    assert forward.attrs["stop"] == 0 and forward.attrs["selected"] == []
    assert forward["delta"].values[1] < 0
    # the path goes on: the partner of the first one joins with a large gain
    assert {forward["moved"].values[1], forward["moved"].values[2]} == {"x", "y"}
    assert forward["delta"].values[2] > 100
    backward = search_features(counts, direction="backward")
    assert backward.attrs["selected"] == ["x", "y"]


@pytest.mark.parametrize(
    "name", [n for n in STRUCTURAL if n != "plugin_bias" and n not in REDUNDANT]
)
@pytest.mark.parametrize("seed", [0, 1])
def test_backward_evidence_recovers_every_structural_case(name, seed):
    counts = structural_counts(name, seed=seed)
    path = search_features(counts)
    assert path.attrs["selected"] == counts.attrs["relevant"], name


@pytest.mark.parametrize("name", list(STRUCTURAL))
@pytest.mark.parametrize("seed", [0, 1])
def test_stepwise_fnml_recovers_every_structural_case(name, seed):
    counts = structural_counts(name, seed=seed)
    path = search_features(counts, direction="stepwise", score="fnml")
    minimal = counts.attrs.get("minimal", [counts.attrs["relevant"]])
    assert path.attrs["selected"] in minimal, name


def test_where_the_paper_rule_fails_the_search_does_not():
    many = structural_counts("many_valued", seed=0)
    assert bfs.select_features(many) != many.attrs["relevant"]  # keeps many-valued distractors
    small = structural_counts("small_effect", seed=0)
    assert bfs.select_features(small) != small.attrs["relevant"]
    for counts in (many, small):
        assert search_features(counts).attrs["selected"] == counts.attrs["relevant"]


@pytest.mark.parametrize("seed", [0, 1])
def test_plugin_bias_case(seed):
    """The pinned case, at one size: the paper's rule and the one-shot evidence keep the
    wrong set, the backward evidence search the relevant one (rates in the benchmark)."""
    counts = bfs.count_actions(*plugin_bias(seed=seed), sparse=True)
    relevant = ["r0", "r1", "r2"]
    assert counts.features == list(PLUGIN_BIAS)
    assert bfs.select_features(counts) != relevant
    assert search_features(counts).attrs["selected"] == relevant


def test_generators_say_what_is_relevant():
    for name, make in STRUCTURAL.items():
        obs, opt = make(n_states=200, seed=3)
        assert set(obs.attrs["relevant"]) <= set(obs["feature"].values.tolist()), name
        assert opt.shape[0] == obs.shape[0] and opt.values.any(axis=1).all(), name
        assert obs.attrs["case"] in (name, "fresh_noise")
        if name in REDUNDANT:
            assert all(set(m) <= set(obs["feature"].values.tolist()) for m in obs.attrs["minimal"])
    obs, _ = xor_features(50_000, noise=0.0, seed=0)
    counts = bfs.count_actions(*xor_features(50_000, noise=0.0, seed=0))
    for f in ("x", "y"):  # alone: the same action distribution under either value
        alone = bfs.keep(counts, [f]).transpose(f, "action").values
        alone = alone / alone.sum(axis=1, keepdims=True)
        np.testing.assert_allclose(alone[0], alone[1], atol=0.02)
    fresh, fopt = fresh_noise_distractors(20, visits=5, seed=0)
    static, _ = fresh_noise_distractors(20, visits=5, distractor="static", seed=0)
    per_state = static.values[:, 2:].reshape(20, 5, 2)
    assert (per_state == per_state[:, :1]).all()  # static: one value per state
    assert not (fresh.values[:, 2:].reshape(20, 5, 2) == fresh.values[::5, None, 2:]).all()
    assert (fopt.values.reshape(20, 5, -1) == fopt.values[::5, None]).all()  # same actions
    with pytest.raises(ValueError, match="name must be one of"):
        structural_counts("spiral")
    with pytest.raises(ValueError, match="distractor must be one of"):
        fresh_noise_distractors(distractor="moving")


def make_task_counts(n_tasks=5, seed=0):
    rng = np.random.default_rng(seed)
    states, dense = {}, None
    for t in range(n_tasks):
        obs, opt = synthetic_policy(
            150, {"x": 3, "y": 2, "z": 3}, ["x", "z"], n_actions=4, noise=0.2, ties=0.3, seed=rng
        )
        states[t] = (obs, opt)
        dense = bfs.count_actions(obs, opt, counts=dense, task=t)
    return dense, states


@pytest.mark.parametrize("direction", ["backward", "forward"])
@pytest.mark.parametrize("exact", [True, False])
def test_predictive_path_equals_a_brute_force_loop(direction, exact):
    dense, states = make_task_counts()
    given = states if exact else None

    def per_task(subset):
        return bfs.task_predictive(dense, subset, task_states=given)["score"].values

    def value(larger, f):
        return float((per_task(larger) - per_task([g for g in larger if g != f])).mean())

    moved, deltas, gaps = brute_force(dense, direction, value)
    for form in (dense, bfs.SparseCounts.from_dataarray(dense)):
        path = search_features(form, direction=direction, score="predictive", task_states=given)
        assert path["moved"].values[1:].tolist() == moved
        np.testing.assert_allclose(path["delta"].values[1:], deltas, atol=1e-12)
        np.testing.assert_allclose(path["gap"].values[1:], gaps, atol=1e-12)
        for step in range(path.sizes["step"]):
            kept = path["feature"].values[path["selected"].isel(step=step).values].tolist()
            want = bfs.task_predictive(dense, kept, task_states=given)
            assert path["score"].values[step] == pytest.approx(want["mean"].item(), abs=1e-12)
            assert path["score_se"].values[step] == pytest.approx(want["se"].item(), abs=1e-12)
        # the paired se of the gain, over tasks
        first = path["moved"].values[1]
        start = [d for d in dense.dims if d not in ("task", "action")]
        larger = start if direction == "backward" else [first]
        diff = per_task(larger) - per_task([g for g in larger if g != first])
        se = diff.std(ddof=1) / np.sqrt(diff.size)
        assert path["delta_se"].values[1] == pytest.approx(se, abs=1e-12)
        assert path.attrs["selected"] == ["x", "z"]
        assert path.attrs["scheme"] == "loo"
    seq = search_features(dense, score="predictive", scheme="sequential", task_states=states)
    assert seq.attrs["scheme"] == "sequential"


def test_bad_input(counts):
    with pytest.raises(ValueError, match="direction must be one of"):
        search_features(counts, direction="sideways")
    with pytest.raises(ValueError, match="score must be one of"):
        search_features(counts, score="aic")
    with pytest.raises(ValueError, match="anchor must be one of"):
        search_features(counts, anchor="empty")
    with pytest.raises(ValueError, match="only score='evidence' has an anchor"):
        search_features(counts, score="plugin", anchor="move")
    with pytest.raises(ValueError, match="only score='predictive' takes them"):
        search_features(counts, scheme="loo")
    with pytest.raises(ValueError, match="no 'task' dim"):
        search_features(counts, score="predictive")
    dense, _ = make_task_counts(n_tasks=2)
    with pytest.raises(ValueError, match="at least 2"):
        search_features(dense.isel(task=[0]), score="predictive")
    with pytest.raises(ValueError, match="scheme must be one of"):
        search_features(dense, score="predictive", scheme="heldout")
    with pytest.raises(ValueError, match="uses no prior"):
        search_features(counts, score="plugin", prior=0.5)
    with pytest.raises(ValueError, match="must be > 0"):
        search_features(counts, prior=0.0)
    with pytest.raises(TypeError, match="counts must be"):
        search_features(counts.values)
    empty = xr.zeros_like(counts)
    with pytest.raises(ValueError, match="total mass is zero"):
        search_features(empty)


def occam_loop(visited, features, odds=20.0, *, with_window=False):
    """Occam's window (Madigan & Raftery 1994) and the inclusion weights, in plain loops
    (``with_window``: also the number of sets in the window)."""
    best = max(visited.values())
    window = {}
    for s, v in visited.items():
        if v < best - math.log(odds):
            continue  # too far below the best
        simpler = [t for t, w in visited.items() if t < s and w > v and w >= best - math.log(odds)]
        if simpler:
            continue  # a kept subset is better: the data favour the simpler set
        window[s] = v
    total = sum(math.exp(v - best) for v in window.values())
    p = [sum(math.exp(v - best) for s, v in window.items() if f in s) / total for f in features]
    return (p, len(window)) if with_window else p


def test_inclusion_is_occams_window_in_plain_loops():
    from bayes_featsel.selection.search import inclusion

    features = ["a", "b", "c", "d"]
    rng = np.random.default_rng(0)
    for _ in range(200):
        sets = {frozenset(f for f in features if rng.random() < 0.5) for _ in range(12)}
        visited = {s: float(rng.normal(0, 3)) for s in sets}
        got, n_window = inclusion(visited, features)
        want, window = occam_loop(visited, features, with_window=True)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
        assert n_window == window
    # known answers: two equal sets share; a set whose subset is better is out of the window
    tie = {frozenset("ab"): 0.0, frozenset("ac"): 0.0, frozenset("abc"): -1.0, frozenset(): -50}
    got, n_window = inclusion(tie, ["a", "b", "c"])
    np.testing.assert_allclose(got, [1.0, 0.5, 0.5]) and n_window == 2
    near = {frozenset("a"): 0.0, frozenset(): -math.log(3)}  # odds 3: inside the window
    np.testing.assert_allclose(inclusion(near, ["a"])[0], [0.75])
    far = {frozenset("a"): 0.0, frozenset(): -math.log(30)}  # odds 30: outside
    np.testing.assert_allclose(inclusion(far, ["a"])[0], [1.0])


def test_a_walks_inclusion_weighs_the_sets_it_scored(counts):
    from bayes_featsel.selection.search import inclusion

    features = list(counts.dims[:-1])
    path = search_features(counts, direction="backward", score="fnml")

    def fnml(subset):  # the set's own score, from a search on its counts alone
        return float(search_features(bfs.keep(counts, subset), score="fnml")["score"][0])

    visited = {}
    for row in path["selected"].values:  # every step's set and the sets one removal away
        kept = [f for f, k in zip(features, row, strict=True) if k]
        visited[frozenset(kept)] = fnml(kept)
        for f in kept:
            rest = [g for g in kept if g != f]
            visited[frozenset(rest)] = fnml(rest)
    assert path.attrs["visited"] == len(visited)
    got = path["inclusion"].values
    np.testing.assert_allclose(got, inclusion(visited, features)[0], atol=1e-9)
    np.testing.assert_allclose(got, occam_loop(visited, features), atol=1e-9)
    assert path["inclusion"].sel(feature=["x", "z"]).values.tolist() == [1.0, 1.0]
    # the stepwise climbs score 14 of the 16 sets here; the two left are far outside the window
    step = search_features(counts, direction="stepwise", score="fnml")
    every = {
        frozenset(s): fnml(list(s)) for r in range(5) for s in itertools.combinations(features, r)
    }
    assert step.attrs["visited"] == 14
    np.testing.assert_allclose(step["inclusion"].values, occam_loop(every, features), atol=1e-9)
    # the predictive weighs a set by its mean task score times the scored states
    dense, states = make_task_counts()
    pred = search_features(dense, score="predictive", task_states=states)
    assert pred["inclusion"].sel(feature=["x", "z"]).values.tolist() == [1.0, 1.0]
    assert "inclusion" not in search_features(counts, score="plugin")


def test_inclusion_orders_against_pairwise_comparisons():
    """Whether every kept feature's inclusion is above every dropped one's, checked against
    all the (kept, dropped) pairs on random data, ties and the all/none edge cases."""
    rng = np.random.default_rng(3)
    p = rng.choice([0.0, 0.25, 0.5, 0.75, 1.0], size=(200, 5))
    kept = rng.random((200, 5)) < 0.5
    expected = [
        all(p[r, i] > p[r, j] for i in np.flatnonzero(k) for j in np.flatnonzero(~k))
        for r, k in enumerate(kept)
    ]  # fmt: skip
    np.testing.assert_array_equal(inclusion_orders(p, kept), expected)
    assert 0 < sum(expected) < 200  # both outcomes occur
    assert inclusion_orders([0.2, 0.9], [False, False])
    assert inclusion_orders([0.2, 0.9], [True, True])
    assert not inclusion_orders([0.5, 0.5], [True, False])  # a tie does not order
    with pytest.raises(ValueError, match="one shape"):
        inclusion_orders([0.1, 0.2], [True])
    with pytest.raises(TypeError, match="kept must be boolean"):
        inclusion_orders([0.1, 0.2], [1, 0])
    with pytest.raises(ValueError, match="NaN"):
        inclusion_orders([np.nan, 0.2], [True, False])
