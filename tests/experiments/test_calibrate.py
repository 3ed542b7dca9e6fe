"""The calibration study and the presets (reproduce calibrate, --preset)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

from bayes_featsel import experiments as paper
from bayes_featsel.cli import main
from bayes_featsel.domains import factory, get_spec
from bayes_featsel.experiments import calibrate as cal
from bayes_featsel.experiments import presets
from bayes_featsel.experiments.reproduce import reproduce


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("calibration")
    return out, cal.calibrate(size="quick", out=out)


def test_quick_study_layout_and_pick(quick):
    _, ds = quick
    assert ds["margin"].dims == ("config", "seed", "claim")
    assert ds.sizes["claim"] == 12
    assert ds["stage"].values[0] == "screen" and ds["config"].values[0] == "segments (baseline)"
    # every one-at-a-time level of the quick choices was screened
    levels = {f"{n}={v}" for n in ("walls", "wall_density")
              for v in cal.CHOICES[n][2][1:]}  # fmt: skip
    texts = {cal._label(((n, i),)) for n in ("walls", "wall_density")
             for i in range(1, len(cal.CHOICES[n][2]))}  # fmt: skip
    assert len(levels) == 3 and texts <= set(ds["config"].values.tolist())
    # the pick holds the most claims on average (ties: the simplest)
    held = ds["holds"].sum("claim").mean("seed")
    assert float(held.sel(config=ds.attrs["picked"])) == float(held.max())
    assert ds.sizes["preset"] == 2
    assert int(ds.attrs["evaluations"]) == ds.sizes["config"] * ds.sizes["seed"] + 2


def test_an_evaluation_is_the_summary_judging_the_figures(quick):
    _, ds = quick
    sizes = cal.SIZES["quick"]["search"]
    seed = int(ds["seed"][0])
    task, q = cal.options((("walls", 1),))
    assert task["segment_length"] == (1, 1) and q == {}
    again = cal.evaluate(task, q, seed=seed, sizes=sizes)
    row = ds.sel(config="walls=cells", seed=seed)
    np.testing.assert_array_equal(again["margin"].values, row["margin"].values)
    np.testing.assert_array_equal(again["holds"].values, row["holds"].values)
    np.testing.assert_array_equal(again["holds"].values, again["margin"].values >= 0)


def test_the_study_resumes_from_its_saved_evaluations(quick):
    out, ds = quick
    runs = sorted((out / "calibration_runs").glob("*.nc"))
    assert len(runs) == int(ds.attrs["evaluations"])
    stamps = {p: p.stat().st_mtime_ns for p in runs}
    again = cal.calibrate(size="quick", out=out)
    assert {p: p.stat().st_mtime_ns for p in runs} == stamps  # nothing recomputed
    xr.testing.assert_identical(again.drop_attrs(), ds.drop_attrs())


def test_sensitivity_table_is_least_squares_on_one_hot_levels():
    # two choices, effects +0.3 (walls=cells) and -0.2 (wall_density=0.3) on the margin
    configs = ["base", "cells", "dense", "both"]
    walls = ["segments", "cells", "segments", "cells"]
    density = ["0.2", "0.2", "0.3", "0.3"]
    margin = np.array([0.1, 0.4, -0.1, 0.2])[:, None, None] + np.zeros((4, 2, 1))
    ds = xr.Dataset({"margin": (("config", "seed", "claim"), margin)},
                    coords={"config": configs, "claim": ["c"], "choice_walls": ("config", walls),
                            "choice_wall_density": ("config", density)})  # fmt: skip
    effect = cal.sensitivity_table(ds)
    assert effect["term"].values.tolist() == ["walls=cells", "wall_density=0.3"]
    np.testing.assert_allclose(effect.sel(claim="c").values, [0.3, -0.2], atol=1e-12)


def test_render_and_plot(quick):
    _, ds = quick
    text = cal.render_calibration(ds)
    for heading in ("## Search", "## Confirmation on a held-out seed",
                    "## Claims that hold in no searched configuration", "**Picked:**"):
        assert heading in text
    assert f"seed {cal.CONFIRM_SEED}, which the search never used" in text
    import matplotlib

    matplotlib.use("Agg")
    ax = cal.plot_calibration(ds)
    assert len(ax.get_yticklabels()) == 12
    plt.close("all")


def test_calibration_report_gives_every_claim_in_full(quick):
    _, ds = quick
    claims = [str(c) for c in ds["claim"].values]
    assert max(map(len, claims)) > 60  # long enough that a cut would show
    text = cal.render_calibration(ds)
    ids = {f"C{i + 1}": c for i, c in enumerate(claims)}
    # the legend keys every id to its claim's full text
    for ident, claim in ids.items():
        assert f"- {ident}: {claim}\n" in text
    # every table row naming a claim names it in full, after its id
    named = [line.split(" | ")[0].removeprefix("| ") for line in text.splitlines()
             if line.startswith("| C")]  # fmt: skip
    assert len(named) >= 2 * len(claims)  # the confirmation and the effects tables
    for cell in named:
        ident, claim = cell.split(": ", 1)
        assert ids[ident] == claim, cell
    # the heatmap's rows: id and full text, wrapped only where a space was (a line break
    # read back as a space gives the full text; a cut inside a word would not)
    ax = cal.plot_calibration(ds)
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert any("\n" in label for label in labels)
    assert [label.replace("\n", " ") for label in labels] == [
        f"{i}: {c}" for i, c in ids.items()
    ]
    plt.close("all")


def test_presets(tmp_path):
    assert presets.get_preset(None).name == get_spec().default_preset
    with pytest.raises(ValueError, match="preset must be one of"):
        presets.get_preset("walls")
    cells = get_spec().presets["cells"]
    out = reproduce("fig3", training_policies=3, out=tmp_path, preset="cells", progress=False)
    direct = paper.fig3(training_policies=3, seed=0, task_options=dict(cells.task_options))
    np.testing.assert_array_equal(out["fig3"]["plugin"].values, direct["plugin"].values)
    assert out["fig3"].attrs["reproduce"]["preset"] == "cells"
    assert "--preset cells" in out["fig3"].attrs["reproduce"]["command"]
    with pytest.raises(ValueError, match="presets configure the factory"):
        reproduce("fig3", out=tmp_path, domain="keydoor", preset="cells", progress=False)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["reproduce", "fig2", "--domain", "keydoor", "--preset", "cells"], "--preset"),
        (["reproduce", "fig2", "--quick"], "only for 'calibrate'"),
        (["reproduce", "calibrate", "--domain", "keydoor"], "calibration study"),
        (["reproduce", "calibrate", "--preset", "cells"], "varies the factory"),
        (["reproduce", "all", "--preset", "walls"], "invalid choice"),
    ],
)
def test_cli_refuses(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        main([*argv, "--out", str(tmp_path)])
    assert err.value.code == 2
    assert message in capsys.readouterr().err


def test_q_learned_training_policies(tmp_path):
    small = {"shape": (9, 9), "n_types": 4, "n_components": 2}
    exact = paper.fig3(training_policies=3, seed=2, task_options=small)
    learned = paper.fig3(training_policies=3, seed=2, task_options=small, policy="qlearning",
                         policy_episodes=40)  # fmt: skip
    assert "Q-learned greedy policy after 40 episodes" in learned.attrs["counted_policy"]
    assert not np.array_equal(learned["plugin"].values, exact["plugin"].values, equal_nan=True)
    # by hand: the same tasks, each Q-learned with a seed drawn from a spawned child stream
    import bayes_featsel as bfs

    tasks = factory.sample_tasks(3, 2, **small)
    rng = np.random.default_rng(np.random.SeedSequence(2).spawn(1)[0])
    counts = bfs.policy_counts(tasks, "phi4", policy="qlearning", episodes=40,
                               seed=int(rng.integers(2**63)))  # fmt: skip
    by_hand = bfs.feature_importance(counts)["delta"]
    np.testing.assert_array_equal(learned["plugin"].sel(feature_set="phi4").values,
                                  by_hand.sel(feature=list(factory.FEATURES)).values)  # fmt: skip
    with pytest.raises(ValueError, match="policy"):
        paper.fig3(training_policies=3, seed=2, task_options=small, policy="greedy")
    out = reproduce("fig3", training_policies=3, out=tmp_path, progress=False,
                    preset="segments", training_policy="qlearning", policy_episodes=40)
    assert out["fig3"].attrs["reproduce"]["training_policy"] == "qlearning, 40 episodes"


def test_summary_names_the_preset_and_the_other_presets_claims(tmp_path, monkeypatch):
    import json

    from bayes_featsel.experiments import summary

    record = {"seed": 2026, "sizes": "paper sizes", "presets": {
        "segments": {"Fig. 2: a claim": [True, 0.25], "Fig. 3: another": [False, -0.5]},
        "cells": {"Fig. 2: a claim": [True, 0.5], "Fig. 3: another": [True, 0.1]}}}
    path = tmp_path / "record.json"
    path.write_text(json.dumps(record))
    monkeypatch.setattr(presets, "RECORD", path)
    ds = xr.Dataset(attrs={"reproduce": {"preset": "cells", "scale": "paper"}})
    head = "\n".join(summary.preset_lines({"fig2": ds, "fig3": ds}))
    assert "Preset: `cells`" in head and f"`{get_spec().default_preset}`" in head
    assert "segments" not in head  # the other preset's claims come later
    text = "\n".join(summary.other_preset_lines({"fig2": ds, "fig3": ds}))
    assert "Under the other preset, `segments`" in text and "found 1 of these 2 claims" in text
    assert "- Fig. 3: another: no (margin -0.500)" in text
    # only the claims of the figures in the summary
    only3 = "\n".join(summary.other_preset_lines({"fig3": ds}))
    assert "found 0 of these 1 claims" in only3 and "Fig. 2: a claim" not in only3
    assert "`cells`" not in text  # the preset that ran is not "the other"
    monkeypatch.setattr(presets, "RECORD", tmp_path / "absent.json")
    assert summary.other_preset_lines({"fig3": ds}) == []
    assert summary.preset_lines({"fig3": xr.Dataset()}) == []  # an older file: none recorded
    assert summary.other_preset_lines({"fig3": xr.Dataset()}) == []


def test_summary_leads_with_this_runs_claims(tmp_path, monkeypatch):
    import json

    from bayes_featsel.experiments import summary

    name = "Fig. 3: the diagonal cells are relatively unimportant (each below every N/S/E/W)"
    record = {"seed": 2026, "sizes": "paper sizes",
              "presets": {"segments": {name: [False, -0.25]}}}  # fmt: skip
    path = tmp_path / "record.json"
    path.write_text(json.dumps(record))
    monkeypatch.setattr(presets, "RECORD", path)
    reproduce("fig3", training_policies=3, out=tmp_path, preset="cells", progress=False)
    text = (tmp_path / "summary.md").read_text()
    ours = text.index("| claim of the paper | measured | margin | holds |")
    other = text.index("Under the other preset, `segments`")
    assert ours < other
    # the first line naming this claim is this run's row, not the record's
    first = next(line for line in text.splitlines() if name in line)
    assert first.startswith(f"| {name} | φ4 plug-in Δ_f") and "-0.250" not in first
    assert summary.format_margin(-0.25) in text[other:]
