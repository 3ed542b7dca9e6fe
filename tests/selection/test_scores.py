"""The search's scores of every set: BDs against pgmpy, qNML and fNML against plain loops."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel.datasets import STRUCTURAL, redundant_sensors, synthetic_policy


def regret(n: int, m: int) -> float:
    """ln C(n, M) from the definition, its sum grouped by the counts of the cells in turn.

    C(n, M) = n!/nⁿ Σ_{h_1+…+h_M=n} Π_k h_k^{h_k}/h_k!: the M-fold convolution of
    g(h) = hʰ/h! at n (every count vector once), in plain loops.
    """
    if n == 0:
        return 0.0
    g = [h**h / math.factorial(h) if h else 1.0 for h in range(n + 1)]
    conv = [1.0] + [0.0] * n  # zero cells: only the empty vector
    for _ in range(m):
        conv = [sum(conv[i] * g[t - i] for i in range(t + 1)) for t in range(n + 1)]
    return math.log(math.factorial(n) / n**n * conv[n])


def test_the_grouped_regret_is_the_sum_over_every_count_vector():
    for n in range(1, 6):
        for m in range(1, 5):
            total = 0.0
            for h in itertools.product(range(n + 1), repeat=m):
                if sum(h) == n:
                    ways = math.factorial(n) / math.prod(math.factorial(x) for x in h)
                    total += ways * math.prod((x / n) ** x for x in h if x)
            assert regret(n, m) == pytest.approx(math.log(total), rel=1e-13)


def contexts(counts: xr.DataArray, subset: list) -> np.ndarray:
    """The rows n_j· of every context of ``subset`` (observed or not), by plain sums."""
    table = bfs.keep(counts, subset).transpose(*subset, "action").values
    return table.reshape(-1, table.shape[-1])


def likelihood(row) -> float:
    n = sum(row)
    return sum(x * math.log(x / n) for x in row if x)


def qnml_loop(counts, subset) -> float:
    rows = contexts(counts, subset)
    n_total = int(counts.sum())
    q, n_actions = rows.shape
    fit = sum(likelihood(row) for row in rows)
    return fit - regret(n_total, n_actions * q) + regret(n_total, q)


def fnml_loop(counts, subset) -> float:
    rows = contexts(counts, subset)
    return sum(likelihood(row) - regret(int(sum(row)), len(row)) for row in rows)


def bds_loop(counts, subset, ess) -> float:
    """Scutari's BDs: α/q̃ over the observed contexts only, α/(|A| q̃) per cell."""
    rows = [row for row in contexts(counts, subset) if row.sum() > 0]
    a = ess / len(rows)
    b = a / len(rows[0])
    total = 0.0
    for row in rows:
        total += math.lgamma(a) - math.lgamma(a + row.sum())
        total += sum(math.lgamma(b + x) - math.lgamma(b) for x in row)
    return total


def set_score(counts, subset, score, **kw) -> float:
    """The search's score of ``subset``: the first step of a search on its counts alone."""
    path = bfs.search_features(bfs.keep(counts, subset), score=score, **kw)
    return float(path["score"].values[0])


@pytest.fixture(scope="module")
def small():
    """Counts small enough for the plain-loop regrets: 30 states, 3 features, 3 actions."""
    obs, opt = synthetic_policy(30, {"x": 2, "y": 3, "z": 2}, ["x", "y"], n_actions=3, seed=5)
    return bfs.count_actions(obs, opt)


SUBSETS = [[], ["x"], ["y"], ["x", "y"], ["x", "z"], ["x", "y", "z"]]


@pytest.mark.parametrize("subset", SUBSETS)
def test_qnml_and_fnml_are_their_definitions_in_plain_loops(small, subset):
    assert set_score(small, subset, "qnml") == pytest.approx(qnml_loop(small, subset), rel=1e-11)
    assert set_score(small, subset, "fnml") == pytest.approx(fnml_loop(small, subset), rel=1e-11)


@pytest.mark.parametrize("subset", SUBSETS)
@pytest.mark.parametrize("prior", [0.5, 2.0])
def test_bds_is_its_definition_in_plain_loops(small, subset, prior):
    ess = prior * small.sizes["action"]
    got = set_score(small, subset, "bds", prior=prior)
    assert got == pytest.approx(bds_loop(small, subset, ess), abs=1e-10)


def test_moves_are_the_differences_of_the_set_scores(small):
    for score, loop in (("qnml", qnml_loop), ("fnml", fnml_loop)):
        for direction in ("backward", "forward"):
            path = bfs.search_features(small, direction=direction, score=score)
            sets = [path["feature"].values[row].tolist() for row in path["selected"].values]
            for step, kept in enumerate(sets):
                assert path["score"].values[step] == pytest.approx(loop(small, kept), rel=1e-11)
            diffs = np.diff([loop(small, kept) for kept in sets])
            want = -diffs if direction == "backward" else diffs
            np.testing.assert_allclose(path["delta"].values[1:], want, rtol=1e-9, atol=1e-9)


def pgmpy_bds():
    pytest.importorskip("pgmpy")
    with warnings.catch_warnings():  # pgmpy warns on import (deprecations of its own)
        warnings.simplefilter("ignore")
        from pgmpy.structure_score import BDs
    return BDs


def states_frame(obs, opt):
    import pandas as pd

    frame = pd.DataFrame(obs.values, columns=obs["feature"].values.tolist())
    frame["action"] = opt.values.argmax(axis=1)
    return frame


@pytest.mark.parametrize("ess", [1.0, 2.5, 10.0])
def test_bds_equals_pgmpy_where_every_context_is_observed(ess):
    BDs = pgmpy_bds()
    card = {"x": 2, "y": 3, "z": 2}
    obs, opt = synthetic_policy(400, card, ["x", "y"], n_actions=5, ties=0.0, seed=2)
    counts = bfs.count_actions(obs, opt)
    names = {f: list(range(k)) for f, k in card.items()} | {"action": list(range(5))}
    scorer = BDs(states_frame(obs, opt), equivalent_sample_size=ess, state_names=names)
    for subset in SUBSETS:
        assert (contexts(counts, subset).sum(axis=1) > 0).all()  # all observed here
        want = scorer.local_score("action", tuple(subset))
        assert set_score(counts, subset, "bds", prior=ess / 5) == pytest.approx(want, abs=1e-10)


def test_pgmpy_bds_differs_where_contexts_are_unobserved():
    """pgmpy 1.1's BDs gives an observed cell ESS/(|A|·q), not ESS/(|A|·q̃), and subtracts
    (q − q̃)·lnΓ(ESS/q̃): it is Scutari's score only where every context is observed."""
    BDs = pgmpy_bds()
    card = {"x": 3, "c": 3, "y": 2}
    obs, opt = redundant_sensors(60, noise=0.2, ties=0.0, seed=1)
    obs = obs.sel(feature=["r0", "r0_copy", "r1"])  # the copy: 3 of 9 (r0, copy) observed
    card = {"r0": 3, "r0_copy": 3, "r1": 4}
    counts = bfs.count_actions(obs, opt)
    names = {f: list(range(k)) for f, k in card.items()} | {"action": list(range(4))}
    scorer = BDs(states_frame(obs, opt), equivalent_sample_size=2.0, state_names=names)
    subset = ["r0", "r0_copy", "r1"]
    rows = contexts(counts, subset)
    observed = rows[rows.sum(axis=1) > 0]
    q, q_obs, r = len(rows), len(observed), rows.shape[1]
    a, b = 2.0 / q_obs, 2.0 / (r * q)
    theirs = sum(
        math.lgamma(a) - math.lgamma(a + row.sum())
        + sum(math.lgamma(b + x) - math.lgamma(b) for x in row)
        for row in observed
    ) - (q - q_obs) * math.lgamma(a)  # fmt: skip
    assert scorer.local_score("action", tuple(subset)) == pytest.approx(theirs, abs=1e-10)
    ours = set_score(counts, subset, "bds", prior=0.5)
    assert ours == pytest.approx(bds_loop(counts, subset, 2.0), abs=1e-10)
    assert abs(ours - theirs) > 1.0
    # a copy changes nothing for Scutari's BDs: the same observed contexts, the same rows
    assert ours == pytest.approx(set_score(counts, ["r0", "r1"], "bds", prior=0.5), abs=1e-10)


@pytest.mark.parametrize("copy", ["exact", "relabelled"])
def test_a_copy_is_free_under_regular_scores_and_kept_by_bdeu(copy):
    """The copy's contexts are the original's: BDs and fNML score the pair as one sensor
    (exactly), qNML charges for the copy's unobserved contexts, BDeu rewards the finer
    prior (Suzuki 2017) and keeps both in some seeds."""
    kept_by_bdeu = 0
    for seed in range(6):
        obs, opt = redundant_sensors(2000, copy=copy, noise=0.1, seed=seed)
        counts = bfs.count_actions(obs, opt)
        both = ["r0", "r0_copy", "r1"]
        for score in ("bds", "fnml"):
            pair, one = set_score(counts, both, score), set_score(counts, ["r0", "r1"], score)
            assert pair == one, score
            stepwise = bfs.search_features(counts, direction="stepwise", score=score)
            assert stepwise.attrs["selected"] in obs.attrs["minimal"]
            # the data cannot tell the sensors apart: one is needed, either will do
            inclusion = dict(zip(counts.dims[:-1], stepwise["inclusion"].values, strict=True))
            assert inclusion["r1"] == 1.0 and inclusion["d0"] == inclusion["d1"] == 0.0
            assert inclusion["r0"] == pytest.approx(inclusion["r0_copy"])
            assert inclusion["r0"] + inclusion["r0_copy"] >= 1.0
        assert set_score(counts, both, "qnml") < set_score(counts, ["r0", "r1"], "qnml")
        bdeu = bfs.search_features(counts, score="evidence")
        kept_by_bdeu += set(bdeu.attrs["selected"]) == set(both)
    assert kept_by_bdeu >= 3


def test_the_agreeing_copy_is_dropped():
    for seed in range(3):
        counts = bfs.count_actions(*redundant_sensors(2000, copy="agreeing", seed=seed))
        for score in ("bds", "qnml", "fnml"):
            path = bfs.search_features(counts, direction="stepwise", score=score)
            assert path.attrs["selected"] == ["r0", "r1"], (score, seed)


def test_stepwise_is_a_local_optimum_and_the_better_climb(small):
    for name in ("xor", "many_valued", "small_effect"):
        obs, opt = STRUCTURAL[name](seed=0)
        counts, relevant = bfs.count_actions(obs, opt), obs.attrs["relevant"]
        for score in ("bds", "qnml", "fnml"):
            path = bfs.search_features(counts, direction="stepwise", score=score)
            chosen = path.attrs["selected"]
            assert chosen == list(relevant), (name, score)
            best = set_score(counts, chosen, score) if chosen else None
            attrs = path.attrs
            assert path["score"].values[-1] == max(attrs["score_from_empty"],
                                                   attrs["score_from_full"])  # fmt: skip
            # no single addition or removal raises the score of the selected set
            features = list(counts.dims[:-1])
            for f in features:
                other = [g for g in features if (g in chosen) != (g == f)]
                if other or chosen:
                    neighbour = set_score(counts, other, score) if other else None
                    if neighbour is not None and best is not None:
                        assert neighbour <= best + 1e-9, (name, score, f)
            assert not path["stopped"].values.any()
            assert set(path["move"].values[1:]) <= {"add", "remove"}
    # XOR: alone, neither feature helps, so the climb from the empty set stays there
    xor = bfs.count_actions(*STRUCTURAL["xor"](seed=0))
    path = bfs.search_features(xor, direction="stepwise", score="fnml")
    assert path.attrs["selected_from_empty"] == [] and path.attrs["start"] == "full"


def test_bad_input(small):
    with pytest.raises(ValueError, match="score must be one of"):
        bfs.search_features(small, score="mdl")
    for score in ("qnml", "fnml"):
        with pytest.raises(ValueError, match="no equivalent sample size"):
            bfs.search_features(small, score=score, prior=0.5)
        with pytest.raises(ValueError, match="not integers"):
            bfs.search_features(small * 0.5, score=score)
    with pytest.raises(ValueError, match="must be > 0"):
        bfs.search_features(small, score="bds", prior=0.0)
    with pytest.raises(TypeError, match="prior"):
        bfs.search_features(small, score="bds", prior=small)
    for score in ("evidence", "plugin", "posterior"):
        with pytest.raises(ValueError, match="direction='stepwise' compares the stops"):
            bfs.search_features(small, direction="stepwise", score=score)
    with pytest.raises(ValueError, match="total mass is zero"):
        bfs.search_features(xr.zeros_like(small), score="fnml")
