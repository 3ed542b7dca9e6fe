"""The paper's experiments: Dataset layout, executors, figures, the command and the summary."""

from __future__ import annotations

import re
import warnings

import matplotlib.axes
import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

import bayes_featsel as bfs
from bayes_featsel import experiments as paper
from bayes_featsel import plots
from bayes_featsel.cli import main
from bayes_featsel.domains import factory, get_domain
from bayes_featsel.domains.factory import DEFAULT_PRESET
from bayes_featsel.domains.factory import claims as factory_claims
from bayes_featsel.experiments import summary
from bayes_featsel.experiments.figures import figures as registered_figures
from bayes_featsel.experiments.reproduce import resolve_settings
from bayes_featsel.experiments.runner import Executor, make_executor, spawn_seeds
from bayes_featsel.experiments.sensitivity import render_sensitivity, sensitivity

SMALL = {"shape": (9, 9), "n_types": 4, "n_components": 2}
FIG2 = {"runs": 2, "training_policies": 3, "episodes": 8, "seed": 3, "task_options": SMALL}
ONLINE = {"runs": 2, "tasks": 3, "episodes": 4, "seed": 5, "task_options": SMALL}


@pytest.fixture(scope="module")
def fig2_serial() -> xr.Dataset:
    return paper.fig2(**FIG2)


@pytest.fixture(scope="module")
def online_serial() -> xr.Dataset:
    return paper.online(**ONLINE)


def test_fig2_layout(fig2_serial):
    ds = fig2_serial
    assert ds["returns"].dims == ("prior", "run", "episode")
    assert ds["prior"].values.tolist() == ["uniform", "phi1", "phi2", "phi3", "phi4",
                                           "phi4_pooled"]  # fmt: skip
    assert ds["episode"].values.tolist() == list(range(1, 9))
    assert ds.sizes["run"] == 2
    assert (ds["steps"] >= 1).all() and (ds["steps"] <= 5000).all()
    # a fact of the rewards: an episode's return is at most 10 per Procure/Assemble + 100
    assert (ds["returns"] <= 2 * 2 * 10 + 100).all()
    hits = ds["collisions"]
    assert hits.dims == ("prior", "run", "episode") and hits.dtype == np.int64
    assert (hits >= 0).all() and (hits <= ds["steps"]).all() and hits.sum() > 0
    # each collision costs −100 and every other step at least −10
    assert (ds["returns"] + 100 * hits >= -10 * (ds["steps"] - hits)).all()


def test_fig2_collisions_are_q_learnings(fig2_serial):
    # run 0's uniform learner, derived again in plain steps from the run's seed
    rng = np.random.default_rng(spawn_seeds(FIG2["seed"], 2)[0])
    factory.sample_tasks(FIG2["training_policies"], rng, **SMALL)  # the training tasks
    test = factory.sample_task(rng, **SMALL)
    learned = bfs.q_learning(test, FIG2["episodes"], seed=int(rng.integers(2**63)))
    np.testing.assert_array_equal(fig2_serial["collisions"].sel(prior="uniform", run=0),
                                  learned.collisions)  # fmt: skip


def test_fig2_uses_the_prior_it_names():
    # every learner runs with the same seed, so only the prior can make the curves differ
    ds = paper.fig2(**{**FIG2, "runs": 1})
    assert not np.array_equal(ds["returns"].sel(prior="phi2"), ds["returns"].sel(prior="uniform"))


def test_fig2_pooled_curve_is_the_pooled_prior():
    # the phi4_pooled curve, derived again in plain steps from the run's seed
    ds = paper.fig2(**{**FIG2, "runs": 1})
    rng = np.random.default_rng(spawn_seeds(FIG2["seed"], 1)[0])
    tasks = factory.sample_tasks(FIG2["training_policies"], rng, **SMALL)
    per_task = bfs.policy_counts(tasks, "phi4", sparse=True, task=[0, 1, 2])
    test = factory.sample_task(rng, **SMALL)
    q_seed = int(rng.integers(2**63))
    sets = factory.FEATURE_SETS
    with warnings.catch_warnings():  # the figure's fixed chain keeps a level at κ's edge
        warnings.simplefilter("ignore", bfs.KappaEdgeWarning)
        pooled = bfs.pooled_prior(per_task, chain=[[], sets["phi2"], sets["phi3"],
                                                   sets["phi4"]], fit="predictive")  # fmt: skip
    learned = bfs.q_learning(test, FIG2["episodes"], theta=pooled.table(test.observations),
                             seed=q_seed)  # fmt: skip
    np.testing.assert_array_equal(ds["returns"].sel(prior="phi4_pooled", run=0), learned.returns)
    per_context = bfs.q_learning(test, FIG2["episodes"], seed=q_seed, theta=bfs.prior_table(
        per_task.sum("task"), test.observations))  # fmt: skip
    np.testing.assert_array_equal(ds["returns"].sel(prior="phi4", run=0), per_context.returns)


def _returns(values: dict[str, list[float]]) -> xr.Dataset:
    """A fig2-like Dataset: each prior's per-run returns, constant over 10 episodes."""
    priors = list(values)
    data = np.array([[[v] * 10 for v in values[p]] for p in priors], dtype=float)
    return xr.Dataset({"returns": (("prior", "run", "episode"), data)},
                      coords={"prior": priors, "episode": np.arange(1, 11)})  # fmt: skip


@pytest.mark.parametrize(
    ("pooled", "verdict"),
    [
        ([-101.0, -99.0, -100.0], "yes"),  # equal to the better of φ2/φ3 within noise
        ([-140.0, -139.0, -141.0], "narrows it"),  # clearly below φ3, above φ4
        ([-300.0, -310.0, -305.0], "**no**"),  # below the per-context φ4
    ],
)
def test_pooled_lines_verdict(pooled, verdict):
    ds = _returns({"phi2": [-120.0, -121.0, -119.0], "phi3": [-100.0, -100.0, -100.0],
                   "phi4": [-200.0, -200.0, -200.0], "phi4_pooled": pooled})  # fmt: skip
    row = factory_claims.pooled_lines(ds)[-1]
    assert row.endswith(f"| {verdict} |")
    assert "pooled − phi3" in row
    assert factory_claims.pooled_lines(ds.sel(prior=["phi2", "phi3", "phi4"])) == []


def test_executors_agree(fig2_serial, tmp_path):
    procs = paper.fig2(**FIG2, executor=Executor("processes", workers=2))
    xr.testing.assert_identical(procs, fig2_serial)
    distributed = pytest.importorskip("distributed")
    import dask

    # the workers' scratch space (dask-scratch-space) goes into the test's tmp dir, not /tmp:
    # local_directory alone still leaves lock files in /tmp/dask-scratch-space
    with (
        dask.config.set({"temporary-directory": str(tmp_path)}),
        distributed.LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            local_directory=tmp_path,
        ) as cluster,
    ):
        with distributed.Client(cluster) as client:
            on_dask = paper.fig2(**FIG2, executor=Executor("dask", scheduler=client))
    xr.testing.assert_identical(on_dask, fig2_serial)


def test_seeds_and_executor_arguments():
    assert spawn_seeds(1, 3) == spawn_seeds(1, 3)
    assert len(set(spawn_seeds(1, 5))) == 5
    assert make_executor(1).kind == "serial"
    assert make_executor(2).kind == "processes"
    assert make_executor(scheduler="tcp://127.0.0.1:1").kind == "dask"
    with pytest.raises(ValueError, match="kind must be"):
        Executor("threads")
    with pytest.raises(ValueError, match="workers must be >= 1"):
        Executor("processes", workers=0)
    with pytest.raises(ValueError, match="needs a scheduler"):
        Executor("dask")
    assert Executor("processes", workers=np.int64(2)).workers == 2
    with pytest.raises(ValueError, match="runs must be >= 1"):
        paper.fig2(**{**FIG2, "runs": 0})
    for tasks in (0, 1):  # Fig. 4 compares the priors from the second task on
        with pytest.raises(ValueError, match=r"tasks \(Fig. 4 compares .*\) must be >= 2"):
            paper.online(**{**ONLINE, "tasks": tasks})
    with pytest.raises(ValueError, match="seeds must be >= 1"):
        sensitivity(seeds=0)


def test_fig3_layout_and_values():
    ds = paper.fig3(training_policies=3, seed=2, task_options=SMALL)
    assert ds["plugin"].dims == ("feature_set", "feature")
    assert ds["feature_set"].values.tolist() == ["phi1", "phi2", "phi3", "phi4"]
    assert ds["feature"].values.tolist() == list(factory.FEATURES)
    for fs in ds["feature_set"].values:
        member = ds["member"].sel(feature_set=fs)
        assert set(ds["feature"].values[member.values]) == set(factory.FEATURE_SETS[fs])
        for var in ("plugin", "posterior", "posterior_sd"):
            vals = ds[var].sel(feature_set=fs).values
            assert np.isnan(vals[~member.values]).all()
            assert np.isfinite(vals[member.values]).all()
    # the φ4 row is Algorithm 2 on the counts of the same training tasks
    counts = paper.training_counts(3, 2, task_options=SMALL)
    direct = bfs.feature_importance(counts)
    np.testing.assert_allclose(
        ds["plugin"].sel(feature_set="phi4"), direct["delta"].sel(feature=list(factory.FEATURES))
    )
    assert (ds["plugin"].fillna(0) >= 0).all()


def test_online_layout_and_storage(online_serial):
    ds = online_serial
    assert ds["returns"].dims == ("learner", "run", "task", "phase")
    assert ds["learner"].values.tolist() == ["uniform", "full", "adaptive"]
    assert ds["phase"].values.tolist() == ["start", "end"]
    assert ds["selected"].dims == ds["selected_bayes"].dims == ("run", "task", "feature")
    assert ds["rule"].values.tolist() == ["mean", "bayes"] and ds.attrs["rule"] == "mean"
    # ∏ K_f over the kept features: 4 terrain values per cell, 3 for Items
    k = np.array([4] * 9 + [3])
    expected = np.where(ds["selected"].values, k, 1).prod(axis=-1)
    np.testing.assert_array_equal(ds["n_configurations"].values, expected)
    expected = np.where(ds["selected_bayes"].values, k, 1).prod(axis=-1)
    np.testing.assert_array_equal(ds["n_configurations_bayes"].values, expected)
    # before any task every learner explores uniformly with the same seed: same first task
    first = ds["returns"].sel(task=1)
    for m in ("full", "adaptive"):
        np.testing.assert_array_equal(first.sel(learner=m), first.sel(learner="uniform"))
    f4, f5 = paper.fig4(**ONLINE), paper.fig5(**ONLINE)
    xr.testing.assert_identical(f4["returns"], ds["returns"])
    xr.testing.assert_identical(f5["selected"], ds["selected"])
    xr.testing.assert_identical(f5["heldout_predictive"], ds["heldout_predictive"])


def test_fig5_bayes_row_is_the_bayes_selector_on_the_same_tasks(online_serial):
    """The ``bayes`` row is what OnlineFeatureSelector(rule="bayes") selects fed the same
    tasks' policies; the held-out scores are task_predictive(scheme="heldout") of each final
    selection on fresh tasks."""
    from bayes_featsel.multitask import counts_and_states
    from bayes_featsel.online.loop import run_online
    from bayes_featsel.online.selector import OnlineFeatureSelector

    ds = online_serial
    run_seed = spawn_seeds(ONLINE["seed"], ONLINE["runs"])[0]
    seen, included = [], []
    bayes = OnlineFeatureSelector(rule="bayes")
    original = OnlineFeatureSelector.partial_fit

    def spy(self, observations, optimal, **kwargs):
        if self is not bayes:
            bayes_fit(observations, optimal)
        return original(self, observations, optimal, **kwargs)

    def bayes_fit(observations, optimal):
        original(bayes, observations, optimal)
        seen.append(bayes.support_.copy())
        included.append(bayes.history_["inclusion"].isel(task=-1).values.copy())

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(OnlineFeatureSelector, "partial_fit", spy)
        run = run_online(
            ONLINE["tasks"], seed=run_seed, learners=paper.LEARNERS,
            episodes=ONLINE["episodes"], task_options=SMALL,
        )  # fmt: skip
    order = [list(factory.FEATURES).index(f) for f in run.selector.history_["feature"].values]
    got = ds["selected_bayes"].isel(run=0).values[:, order]
    np.testing.assert_array_equal(got, np.array(seen))
    # its inclusion probabilities are the selector's history's, task by task
    inclusion = ds["inclusion_bayes"].isel(run=0).values[:, order]
    np.testing.assert_array_equal(inclusion, np.array(included))
    assert ((inclusion >= 0) & (inclusion <= 1)).all()
    paper_rule = ds["selected"].isel(run=0).values[:, order]
    np.testing.assert_array_equal(paper_rule, run.selector.history_["selected"].values)
    # the held-out predictive of the final selections, on fresh tasks of a spawned stream
    rng = np.random.default_rng(np.random.SeedSequence(run_seed).spawn(1)[0])
    fresh = factory.sample_tasks(10, rng, **SMALL)
    _, held = counts_and_states(fresh, list(factory.FEATURES), task=list(range(10)))
    for rule, name in (("mean", "selected"), ("bayes", "selected_bayes")):
        final = ds[name].isel(run=0, task=-1).values
        kept = [f for f, k in zip(factory.FEATURES, final, strict=True) if k]
        expect = bfs.task_predictive(run.selector.task_counts_, kept, scheme="heldout",
                                     task_states=held)  # fmt: skip
        assert float(ds["heldout_predictive"].sel(rule=rule, run=0)) == float(expect["mean"])
        assert float(ds["heldout_se"].sel(rule=rule, run=0)) == float(expect["se"])
    assert set(ds["reference_predictive"].dims) == {"run", "feature_set"}
    k = dict(zip(factory.FEATURES, [4] * 9 + [3], strict=True))
    sets = get_domain().reference_sets
    expect = [int(np.prod([k[f] for f in factory.FEATURE_SETS[s]])) for s in sets]
    assert ds["reference_configurations"].sel(run=0).values.tolist() == expect
    assert np.isfinite(ds["heldout_predictive"]).all() and (ds["heldout_predictive"] < 0).all()


def test_fig5_without_heldout_and_with_the_bayes_rule():
    ds = paper.online(**{**ONLINE, "runs": 1, "tasks": 2, "heldout": 0,
                         "selector": {"rule": "bayes"}})  # fmt: skip
    assert ds.attrs["rule"] == "bayes" and "selected_bayes" not in ds
    assert "heldout_predictive" not in ds
    text = summary.render_summary({"fig5": paper.fig5_dataset(ds)})
    assert "## Threshold-free" not in text  # one rule, no held-out scores: no table
    ds = paper.online(**{**ONLINE, "runs": 1, "tasks": 2, "heldout": 0})
    text = summary.render_summary({"fig5": paper.fig5_dataset(ds)})
    assert "| rule=bayes |" in text and "| rule=mean |" in text
    assert "not computed" in text and "minus the paper's rule" not in text
    assert "rule='bayes'" in plots.plot_fig5(ds, rule="bayes").get_title()
    plt.close("all")
    # a selector of rule="bayes" records its inclusion in the history: Fig. 5 keeps it
    ds = paper.online(**{**ONLINE, "runs": 1, "tasks": 2, "heldout": 0,
                         "selector": {"rule": "bayes"}})  # fmt: skip
    p = ds["inclusion_bayes"].values
    assert ds["inclusion_bayes"].dims == ("run", "task", "feature")
    assert np.isfinite(p).all() and ((p >= 0) & (p <= 1)).all()


def test_fig5_inclusion_line_says_whether_it_orders_the_selection():
    """The summary's inclusion line: the mean after the last task, and the runs in which
    every kept feature's inclusion is above every dropped one's (counted here by hand)."""
    nsew = np.isin(factory.FEATURES, factory.FEATURE_SETS["phi2"])
    ds = _fig5(np.broadcast_to(nsew, (2, 3, 10)).copy())
    ds["selected_bayes"] = ds["selected"].copy()
    p = np.where(nsew, 0.9, 0.2)
    p = np.broadcast_to(p, (2, 3, 10)).copy()
    p[1, -1, factory.FEATURES.index("Items")] = 0.95  # run 1: a dropped feature above a kept
    ds["inclusion_bayes"] = ds["selected"].copy(data=p)
    lines = registered_figures()["fig5"].measure(ds, get_domain())
    text = "\n".join(lines)
    assert "in 1 of 2 runs" in text
    assert "PosUM 0.90" in text and "Items 0.57" in text  # (0.2 + 0.95) / 2, rounded


def test_plots_render(fig2_serial, online_serial):
    fig3 = paper.fig3(training_policies=2, seed=1, task_options=SMALL)
    axes = [
        plots.plot_fig2(fig2_serial),
        plots.plot_fig3(fig3),
        plots.plot_fig3(fig3, variable="posterior"),
        plots.plot_fig4(online_serial),
        plots.plot_fig5(online_serial),
        plots.plot_fig5(online_serial, rule="bayes"),
        plots.plot_fig5(online_serial, inclusion=True),
    ]
    assert "bayes" in axes[-2].get_title() and "inclusion" in axes[-1].get_title()
    with pytest.raises(ValueError, match="inclusion probabilities are rule='bayes''s"):
        plots.plot_fig5(online_serial, rule="mean", inclusion=True)
    with pytest.raises(ValueError, match="no 'inclusion_bayes'"):
        plots.plot_fig5(online_serial.drop_vars("inclusion_bayes"), inclusion=True)
    with pytest.raises(TypeError, match="inclusion must be True or False"):
        plots.plot_fig5(online_serial, inclusion="yes")
    with pytest.raises(ValueError, match="not one of the rules drawn here"):
        plots.plot_fig5(online_serial, rule="evidence")
    for ax in axes:
        assert isinstance(ax, matplotlib.axes.Axes)
        assert ax.has_data()
    _, mine = plt.subplots()
    assert plots.plot_fig2(fig2_serial, ax=mine) is mine
    plt.close("all")


def test_reproduce_command_writes_results(tmp_path, capsys):
    code = main(["reproduce", "fig3", "--training-policies", "2", "--out", str(tmp_path),
                 "--workers", "1", "--no-progress"])  # fmt: skip
    assert code == 0
    for name in ("fig3.nc", "fig3.png", "summary.md"):
        assert (tmp_path / name).stat().st_size > 0
    saved = paper.load_figure(tmp_path / "fig3.nc", "fig3")
    assert saved["plugin"].dims == ("feature_set", "feature")
    assert saved.attrs["reproduce"] == {
        "command": "reproduce fig3", "scale": "quick", "seed": 0, "preset": DEFAULT_PRESET,
        "training_policies": 2,
    }  # fmt: skip
    text = (tmp_path / "summary.md").read_text()
    assert "| claim of the paper | measured | margin | holds |" in text
    assert f"Preset: `{DEFAULT_PRESET}`" in text
    assert "Fig. 3: N, S, E, W" in text
    assert not list(tmp_path.glob(".*tmp"))  # atomic writes leave no temporary files
    assert "wrote" in capsys.readouterr().out


def test_one_figure_keeps_the_others_in_the_summary(tmp_path):
    """A fig2 run into a folder holding fig3 rebuilds summary.md from both files."""
    common = ["--out", str(tmp_path), "--workers", "1", "--no-progress"]
    assert main(["reproduce", "fig3", "--training-policies", "2", "--seed", "4", *common]) == 0
    fig3_bytes = (tmp_path / "fig3.nc").read_bytes()
    assert main(["reproduce", "fig2", "--runs", "2", "--training-policies", "2",
                 "--episodes", "3", "--band", "sd", *common]) == 0  # fmt: skip
    assert (tmp_path / "fig3.nc").read_bytes() == fig3_bytes  # untouched
    text = (tmp_path / "summary.md").read_text()
    assert "Fig. 3: N, S, E, W" in text and "Fig. 2: φ2 and φ3" in text
    rows = {line.split(" | ")[0]: line for line in text.splitlines() if line.startswith("| fig")}
    assert "an earlier run (`reproduce fig3`)" in rows["| fig3"] and "seed=4" in rows["| fig3"]
    assert "this run (`reproduce fig2`)" in rows["| fig2"] and "band=sd" in rows["| fig2"]
    assert "fig2.png: mean over runs ± 1 standard deviation" in text
    (tmp_path / "fig3.nc").write_bytes(b"not a netCDF file")
    assert main(["reproduce", "fig2", "--runs", "2", "--training-policies", "2",
                 "--episodes", "3", *common]) == 0  # fmt: skip
    assert "fig3.nc could not be read" in (tmp_path / "summary.md").read_text()


def test_scales_and_overrides():
    assert resolve_settings("paper") == {
        "runs": 10, "training_policies": 80, "tasks": 30, "episodes": 100
    }  # fmt: skip
    assert resolve_settings("paper", runs=2)["runs"] == 2
    assert resolve_settings("quick", tasks=None) == paper.SCALES["quick"]
    with pytest.raises(ValueError, match="scale must be one of"):
        resolve_settings("huge")
    with pytest.raises(ValueError, match="runs must be >= 1"):
        resolve_settings("quick", runs=0)


def _fig5(selected: np.ndarray) -> xr.Dataset:
    k = np.array([4] * 9 + [3])
    return xr.Dataset(
        {
            "selected": (("run", "task", "feature"), selected),
            "n_configurations": (("run", "task"), np.where(selected, k, 1).prod(axis=-1)),
        },
        coords={"run": np.arange(selected.shape[0]), "task": np.arange(1, selected.shape[1] + 1),
                "feature": list(factory.FEATURES)},
    )  # fmt: skip


def test_summary_judges_claims():
    nsew = np.isin(factory.FEATURES, factory.FEATURE_SETS["phi2"])
    exact = _fig5(np.broadcast_to(nsew, (3, 4, 10)).copy())
    rows = summary.claims({"fig5": exact})
    assert [holds for *_, holds in rows] == [True, True]
    assert "256 (0.033%)" in rows[1][1]
    extra = exact["selected"].values.copy()
    extra[1, -1, factory.FEATURES.index("PosMM")] = True
    rows = summary.claims({"fig5": _fig5(extra)})
    assert [holds for *_, holds in rows] == [False, False]
    assert "in 2 of 3 runs" in rows[0][1]
    text = summary.render_summary({"fig5": _fig5(extra)}, settings={"runs": 3}, timings={})
    assert "## Where these results differ from the paper" in text and "**no**" in text
    assert "## Threshold-free" not in text  # a fig5.nc of an earlier run: one rule


def test_claims_about_every_run_hold_at_the_share():
    # 8 of 10 runs exactly N/S/E/W: the claim holds at CLAIM_SHARE = 80 %, margin 0
    nsew = np.isin(factory.FEATURES, factory.FEATURE_SETS["phi2"])
    sel = np.broadcast_to(nsew, (10, 3, 10)).copy()
    sel[:2, -1, factory.FEATURES.index("Items")] = True
    rows = summary.claims({"fig5": _fig5(sel)})
    assert factory_claims.CLAIM_SHARE == 0.8
    assert [r.holds for r in rows] == [True, True]
    assert [r.margin for r in rows] == pytest.approx([0.0, 0.0])
    sel[2, -1, factory.FEATURES.index("Items")] = True  # 7 of 10
    rows = summary.claims({"fig5": _fig5(sel)})
    assert [r.holds for r in rows] == [False, False]
    assert [r.margin for r in rows] == pytest.approx([-0.1, -0.1])
    assert "in 7 of 10 runs (70%" in rows[0].measured


def test_claim_margins_are_the_stated_differences():
    paper_like = {f: 0.01 for f in factory.FEATURES}
    paper_like |= {f: 0.1 for f in factory.FEATURE_SETS["phi2"]}
    paper_like |= {"PosMM": 0.02, "Items": 0.005}
    rows = summary.claims({"fig3": _fig3(paper_like)})
    omega = np.mean(list(paper_like.values()))
    # N/S/E/W top four: (min N/S/E/W − max other) / ω; diagonals: (min N/S/E/W − max diag) / ω
    assert rows[0].margin == pytest.approx((0.1 - 0.02) / omega)
    assert rows[1].margin == pytest.approx((0.1 - 0.01) / omega)
    # PosMM and Items left out: (ω − max of the two) / ω
    assert rows[2].margin == pytest.approx((omega - 0.02) / omega)
    # consistency: the closest clearly ordered pair within φ3 (PosMM 0.02 over Items 0.005;
    # φ2's N/S/E/W tie in φ4, so none of its pairs is judged), over ω
    assert rows[3].holds and rows[3].margin == pytest.approx((0.02 - 0.005) / omega)
    returns = {"uniform": -100.0, "phi1": -110.0, "phi2": -20.0, "phi3": -30.0, "phi4": -50.0,
               "phi4_pooled": -10.0}  # the pooled prior is ours: not among the paper's priors
    ds = xr.Dataset({"returns": (("prior", "run", "episode"),
                                 np.array([[[v] * 12] * 2 for v in returns.values()]))},
                    coords={"prior": list(returns)})  # fmt: skip
    fig2 = summary.claims({"fig2": ds})
    assert fig2[0].holds and fig2[0].margin == pytest.approx((-30 + 50) / 100)
    assert fig2[1].margin == pytest.approx((-30 + 50) / 100)
    assert not fig2[2].holds and fig2[2].margin == pytest.approx(-0.1)


@pytest.mark.parametrize(
    ("phi1_hits", "reason"),
    [
        # phi1 -110 = -100 - 10: one collision more than uniform's none costs the gap
        (1.0, "phi1 collides more than uniform (1.0 vs 0.0), and without the collisions' "
              "cost its return would be -10.0 vs uniform -100.0: the collisions explain"),
        (0.0, "phi1 collides no more than uniform (0.0 vs 0.0), and without the collisions' "
              "cost its return would be -110.0 vs uniform -100.0: the collisions do not"),
    ],
)  # fmt: skip
def test_fig2_claim_gives_the_collisions_where_a_prior_loses_to_uniform(phi1_hits, reason):
    returns = {"uniform": -100.0, "phi1": -110.0, "phi2": -20.0, "phi3": -30.0, "phi4": -50.0}
    hits = {"uniform": 0.0, "phi1": phi1_hits, "phi2": 0.0, "phi3": 0.0, "phi4": 0.0}
    dims = ("prior", "run", "episode")
    ds = xr.Dataset({"returns": (dims, np.array([[[v] * 12] * 2 for v in returns.values()])),
                     "collisions": (dims, np.array([[[v] * 12] * 2 for v in hits.values()]))},
                    coords={"prior": list(returns)})  # fmt: skip
    row = summary.claims({"fig2": ds})[2]
    assert reason in row.measured
    assert "mean collisions per episode (first 10 episodes, −100 each): uniform 0.0, phi1" in (
        row.measured
    )
    # the verdict and margin are those of the returns alone; a file without collisions
    # (written before they were recorded) gives the returns only
    old = summary.claims({"fig2": ds.drop_vars("collisions")})[2]
    assert (row.holds, row.margin) == (old.holds, old.margin) == (False, pytest.approx(-0.1))
    assert old.measured.startswith("mean return over the first 10 episodes: ")
    assert "collisions" not in old.measured
    assert row.measured.startswith(old.measured)
    text = summary.render_summary({"fig2": ds})
    assert reason in text
    # where the claim holds, no reason is given
    held = ds.assign(returns=ds["returns"].where(ds["prior"] != "phi1", -90.0))
    assert "collisions" not in summary.claims({"fig2": held})[2].measured


def test_summary_has_a_row_per_rule(online_serial):
    f5 = paper.fig5_dataset(online_serial)
    rows = summary.claims({"fig5": f5})  # the paper's claims judge the paper's rule
    assert rows == summary.claims({"fig5": f5[["selected", "n_configurations"]]})
    text = summary.render_summary({"fig5": f5})
    table = text.split("## Threshold-free selection beside the paper's (Fig. 5)")[1]
    for row in ("| rule=mean |", "| rule=bayes |", "| phi2 (fixed) |", "| phi4 (fixed) |"):
        assert row in table
    mean = float(f5["heldout_predictive"].sel(rule="bayes").mean())
    assert f"{mean:.3f} ±" in table
    assert "`bayes` minus the paper's rule" in table
    # the inclusion line: the mean over runs, and the runs it orders (counted here by hand)
    p = f5["inclusion_bayes"].isel(task=-1).sel(feature=list(factory.FEATURES)).values
    kept = f5["selected_bayes"].isel(task=-1).sel(feature=list(factory.FEATURES)).values
    ordered = sum(
        all(p[r, i] > p[r, j] for i in np.flatnonzero(k) for j in np.flatnonzero(~k))
        for r, k in enumerate(kept)
    )  # fmt: skip
    runs = f5.sizes["run"]
    assert f"than every feature it drops in {ordered} of {runs} runs." in table
    assert f"PosUL {p[:, 0].mean():.2f}" in table


def test_sensitivity_table():
    configs = {"small": (SMALL, {}), "small, first tie": (SMALL, {"ties": "first"})}
    ds = sensitivity(configs=configs, seeds=2, tasks=2, seed=0)
    assert ds["delta"].dims == ("config", "seed", "feature")
    assert ds["config"].values.tolist() == list(configs)
    # the final selection is Algorithm 2's ω = mean rule on the final Δ_f
    np.testing.assert_array_equal(
        ds["selected"].values, ds["delta"].values >= ds["omega"].values[..., None]
    )
    text = render_sensitivity(ds)
    assert text.count("\n| small") == 2
    assert "exactly N/S/E/W, rule=bayes" in text and "posterior" not in text
    # selected_bayes is rule="bayes" on each run's per-task counts
    from bayes_featsel.online.loop import run_online

    run = run_online(2, seed=spawn_seeds(0, 2)[1], learners="uniform", episodes=1,
                     task_options=SMALL)  # fmt: skip
    kept = bfs.select_features(run.selector.task_counts_, rule="bayes")
    np.testing.assert_array_equal(
        ds["selected_bayes"].sel(config="small", seed=1).values, np.isin(factory.FEATURES, kept)
    )


def _fig3(delta: dict[str, float]) -> xr.Dataset:
    sets = ["phi1", "phi2", "phi3", "phi4"]
    plug = np.full((4, 10), np.nan)
    member = np.zeros((4, 10), dtype=bool)
    for i, fs in enumerate(sets):
        for f in factory.FEATURE_SETS[fs]:
            j = factory.FEATURES.index(f)
            plug[i, j], member[i, j] = delta[f], True
    omega = np.nanmean(plug, axis=1, keepdims=True)
    return xr.Dataset(
        {"plugin": (("feature_set", "feature"), plug),
         "member": (("feature_set", "feature"), member),
         "selected": (("feature_set", "feature"), member & (plug >= omega))},
        coords={"feature_set": sets, "feature": list(factory.FEATURES)},
    )  # fmt: skip


def test_fig3_claims():
    paper_like = {f: 0.01 for f in factory.FEATURES}
    paper_like |= {f: 0.1 for f in factory.FEATURE_SETS["phi2"]}
    paper_like |= {"PosMM": 0.02, "Items": 0.005}
    assert [h for *_, h in summary.claims({"fig3": _fig3(paper_like)})] == [True] * 4
    own_cell = paper_like | {"PosMM": 0.2}
    holds = [h for *_, h in summary.claims({"fig3": _fig3(own_cell)})]
    assert holds == [False, True, False, True]


def _fig4(start: dict[str, float], end: dict[str, float], q_options: str) -> xr.Dataset:
    learners = list(start)
    data = np.array([[[[start[m], end[m]] for m in learners]] * 3] * 2)  # run, task, ...
    ds = xr.Dataset({"returns": (("run", "task", "learner", "phase"), data)},
                    coords={"learner": learners, "phase": ["start", "end"]},
                    attrs={"q_options": q_options})  # fmt: skip
    ds["returns"].attrs["episodes_per_task"] = 30
    return ds


def test_fig4_claims_margins_and_the_reason_they_fail():
    start = {"uniform": -1000.0, "full": -400.0, "adaptive": -300.0}
    met = summary.claims({"fig4": _fig4(start, {"uniform": -50.0, "full": -45.0,
                                                "adaptive": -40.0}, "{}")})  # fmt: skip
    assert [c.holds for c in met] == [True, True, True]
    assert met[0].margin == pytest.approx(100 / 1000)  # (adaptive − full) / |uniform|
    assert met[1].margin == pytest.approx(600 / 1000)  # (min of the two − uniform) / |uniform|
    assert met[2].margin == pytest.approx((0.1 * 600 - 10) / 600)  # spread vs start gap
    apart = summary.claims({"fig4": _fig4(start, {"uniform": -300.0, "full": -45.0,
                                                  "adaptive": -40.0},
                                          "{'epsilon_decay': 0.95}")})  # fmt: skip
    assert not apart[2].holds
    assert f"ε = {0.9 * 0.95**29:.2f}" in apart[2].measured and "episode 30" in apart[2].measured


def test_consistency_margin_is_signed_by_the_closest_pair():
    paper_like = {f: 0.01 for f in factory.FEATURES}
    paper_like |= {f: 0.1 for f in factory.FEATURE_SETS["phi2"]}
    paper_like |= {"PosMM": 0.02, "Items": 0.005}
    ds = _fig3(paper_like)
    omega = float(ds["plugin"].sel(feature_set="phi4").mean())
    # within φ3, Items rises above PosMM (0.03 vs 0.02): one of the 9 judged pairs reverses
    flipped = ds.copy(deep=True)
    flipped["plugin"].loc[{"feature_set": "phi3", "feature": "Items"}] = 0.03
    row = summary.claims({"fig3": flipped})[3]
    assert not row.holds and "8 of 9 clearly ordered pairs" in row.measured
    assert row.margin == pytest.approx((0.02 - 0.03) / omega)
    # the verdict is the count's: every pair in order, however close, holds
    close = ds.copy(deep=True)
    close["plugin"].loc[{"feature_set": "phi3", "feature": "Items"}] = 0.0199
    row = summary.claims({"fig3": close})[3]
    assert row.holds and "9 of 9" in row.measured
    assert row.margin == pytest.approx(0.0001 / omega) and row.margin > 0


def _margin_cell(text: str, claim: str) -> str:
    row = next(line for line in text.splitlines() if line.startswith(f"| {claim}"))
    return row.split(" | ")[-2]


def test_margins_print_with_meaningful_digits():
    paper_like = {f: 0.01 for f in factory.FEATURES}
    paper_like |= {f: 0.1 for f in factory.FEATURE_SETS["phi2"]}
    paper_like |= {"PosMM": 0.02, "Items": 0.005}
    text = summary.render_summary({"fig3": _fig3(paper_like)})
    claim = "Fig. 3: relative importance is consistent across φ2, φ3, φ4"
    cell = _margin_cell(text, claim)
    assert "9 of 9" in text and cell != "+0.000"
    margin = summary.claims({"fig3": _fig3(paper_like)})[3].margin
    assert margin > 0 and float(cell) == pytest.approx(margin, abs=5e-4)
    # tiny margins keep two significant digits; distinct margins print distinctly
    for m in (4.2e-4, -3e-5, 0.0123, -0.5):
        assert float(summary.format_margin(m)) == pytest.approx(m, rel=0.05)
        assert summary.format_margin(m)[0] == ("+" if m > 0 else "-")
    assert "boundary" in summary.format_margin(0.0)


def test_fig4_claims_explain_the_spread_and_the_start_gap():
    start = {"uniform": -1000.0, "full": -400.0, "adaptive": -300.0}
    end = {"uniform": -50.0, "full": -45.0, "adaptive": -40.0}
    same = summary.claims({"fig4": _fig4(start, end, "{}")})[2].measured
    # the spread is the highest minus the lowest last-episode return (10 here); the start
    # gap is |full − uniform| at the first episode (600 here)
    assert "spread (highest minus lowest) is 10.0" in same
    assert "start gap of 600.0 (|full − uniform| in mean first-episode return" in same
    assert "spread below 10 % of the start gap" in same
    both = summary.claims({"fig4": _fig4(start, end, "{}")})[1].measured
    assert all(f"{m} {v:,.1f}" in both for m, v in start.items())


def test_summary_explains_every_figure_in_one_sentence(online_serial):
    fig3 = paper.fig3(training_policies=2, seed=1, task_options=SMALL)
    results = {"fig3": fig3, "fig4": paper.fig4_dataset(online_serial),
               "fig5": paper.fig5_dataset(online_serial)}  # fmt: skip
    text = summary.render_summary(results)
    figures = text.split("\n## Figures\n")[1].split("\n## ")[0]
    for key in results:
        line = next(ln for ln in figures.splitlines() if ln.startswith(f"- [{key}.png]"))
        sentence = line.split(": ", 1)[1]
        assert sentence.endswith(".") and not re.search(r"\. [A-Z]", sentence), sentence
    assert "[fig2.png]" not in figures  # only the figures in the summary
    fig5_line = next(ln for ln in figures.splitlines() if ln.startswith("- [fig5.png]"))
    assert "rule='bayes' in the middle" in fig5_line and "inclusion" in fig5_line
