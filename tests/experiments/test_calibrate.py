"""The calibration study and the presets (reproduce calibrate, --preset)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
import warnings

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

from bayes_featsel import experiments as paper
from bayes_featsel import io
from bayes_featsel.cli import main
from bayes_featsel.domains import factory, get_spec
from bayes_featsel.experiments import calibrate as cal
from bayes_featsel.experiments import calibration_runs as runs_file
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
    # the claims a saved evaluation is checked against are the ones an evaluation judges
    assert again["claim"].values.tolist() == list(runs_file.CLAIMS)
    runs_file.check_values(again["claim"].values, again["margin"].values, again["holds"].values)


def test_the_study_resumes_from_its_saved_evaluations(quick):
    out, ds = quick
    runs = sorted((out / "calibration_runs").glob("*.nc"))
    assert len(runs) == int(ds.attrs["evaluations"])
    stamps = {p: p.stat().st_mtime_ns for p in runs}
    with warnings.catch_warnings():
        warnings.simplefilter("error", runs_file.RecomputedWarning)
        again = cal.calibrate(size="quick", out=out)
    assert {p: p.stat().st_mtime_ns for p in runs} == stamps  # nothing recomputed
    xr.testing.assert_identical(again.drop_attrs(), ds.drop_attrs())
    # each is a checked file recording its evaluation
    for path in runs:
        checked = io.load_checked(path, {runs_file.FORMAT: runs_file.FORMAT_VERSION})
        record = json.loads(checked.groups["/"].attrs["evaluation"])
        assert record["size"] == "quick" and record["claims"] == runs_file.CLAIMS_VERSION
        assert set(record) == {"study", "size", "config", "task_options", "q_options", "seed",
                               "sizes", "claims"}  # fmt: skip
        runs_file.read_evaluation(path, record)


# --------------------------------------------------------------------------- resuming
def _fake_evaluate(calls: list):
    """A cheap stand-in for ``evaluate``: valid values drawn from what is evaluated."""

    def evaluate(task_options, q_options, *, seed, sizes, executor=None):
        key = json.dumps([task_options, q_options, seed, sizes], sort_keys=True)
        calls.append(key)
        rng = np.random.default_rng(int(hashlib.sha256(key.encode()).hexdigest()[:12], 16))
        m = rng.uniform(-1, 1, len(runs_file.CLAIMS))
        m[1], m[4], m[9] = max(m[0], m[1]), max(m[3], m[4]), min(m[9], 0.05)
        m[10:] = rng.integers(0, 3, 2) / 2 - 0.8  # shares of two runs, less 0.8
        return xr.Dataset({"margin": ("claim", m), "holds": ("claim", m >= 0)},
                          coords={"claim": list(runs_file.CLAIMS)})  # fmt: skip

    return evaluate


@pytest.fixture
def fake_study(tmp_path, monkeypatch):
    """The quick study with a cheap ``evaluate`` (the resume and its checks are the real ones)."""
    calls: list = []
    monkeypatch.setattr(cal, "evaluate", _fake_evaluate(calls))
    out = tmp_path / "study"
    ds = cal.calibrate(size="quick", out=out)
    assert len(calls) == int(ds.attrs["evaluations"]) == 6
    return out, ds, calls


def _baseline_file(out):
    (path,) = (out / "calibration_runs").glob("quick-segments__baseline_-*-seed1000.nc")
    return path


def _resave(path, edit):
    """Rewrite a saved evaluation through the checked path (a valid header) after ``edit``."""
    root = io.load_checked(path, {runs_file.FORMAT: runs_file.FORMAT_VERSION}).groups["/"]
    root = edit(root.copy(deep=True))
    io.save_groups(path, {"/": root}, format_name=runs_file.FORMAT,
                   format_version=runs_file.FORMAT_VERSION)  # fmt: skip


def _set(name, i, value):
    def edit(ds):
        values = ds[name].values.copy()
        values[i] = value
        return ds.assign({name: ("claim", values)})

    return edit


def _flip_claim_bit(path, out):  # "most" -> "lost": one bit of one claim's text
    data = bytearray(path.read_bytes())
    at = data.index(b"the most beneficial")
    data[at + 4] ^= ord("m") ^ ord("l")
    path.write_bytes(bytes(data))


def _rename_claim(ds):  # the same flip, the checksum made anew
    claims = ds["claim"].values.astype(str).tolist()
    claims[0] = claims[0].replace("most", "lost")
    return ds.assign_coords(claim=claims)


def _record_seed(ds):
    record = json.loads(ds.attrs["evaluation"])
    record["seed"] += 1
    return ds.assign_attrs(evaluation=json.dumps(record, sort_keys=True))


def _other_configuration(path, out):
    (other,) = (out / "calibration_runs").glob("quick-walls_cells-*-seed1000.nc")
    shutil.copyfile(other, path)


CORRUPTIONS = {
    "a bit flip in a claim": (_flip_claim_bit, "checksum mismatch"),
    "a claim renamed": (lambda p, o: _resave(p, _rename_claim), "not claims of this study"),
    "margin 99": (lambda p, o: _resave(p, lambda ds: _set("holds", 2, True)(
        _set("margin", 2, 99.0)(ds))), "outside"),
    "margin NaN": (lambda p, o: _resave(p, _set("margin", 2, np.nan)), "not finite"),
    "margin -inf": (lambda p, o: _resave(p, _set("margin", 2, -np.inf)), "not finite"),
    "holds inverted": (lambda p, o: _resave(p, lambda ds: ds.assign(holds=~ds["holds"])),
                       "a claim holds when"),
    "a share beyond its range": (lambda p, o: _resave(p, lambda ds: _set("holds", 10, True)(
        _set("margin", 10, 0.5)(ds))), "outside [-0.8, 0.2]"),
    "the claims reordered": (lambda p, o: _resave(p, lambda ds: ds.isel(claim=slice(None, None,
                                                                              -1))), "in order"),
    "a claim dropped": (lambda p, o: _resave(p, lambda ds: ds.isel(claim=slice(1, None))),
                        "missing"),
    "another variable": (lambda p, o: _resave(p, lambda ds: ds.assign(x=ds["margin"])),
                         "not allowed"),
    "another seed recorded": (lambda p, o: _resave(p, _record_seed), "differs in ['seed']"),
    "another configuration's file": (_other_configuration, "another evaluation"),
    "truncated": (lambda p, o: p.write_bytes(p.read_bytes()[:700]), "truncated"),
    "empty": (lambda p, o: p.write_bytes(b""), "truncated: 0 bytes"),
    "not netCDF": (lambda p, o: p.write_bytes(b"margin,holds\n99,1\n"), "not a bayes_featsel"),
    "the previous format (plain netCDF)": (
        lambda p, o: io.save_dataset(runs_file.read_evaluation(p, json.loads(io.load_checked(
            p, {runs_file.FORMAT: runs_file.FORMAT_VERSION}).groups["/"].attrs["evaluation"])), p),
        "no bayes_featsel header"),
}  # fmt: skip


@pytest.mark.parametrize("corruption", list(CORRUPTIONS))
def test_a_bad_saved_evaluation_is_recomputed_not_reused(fake_study, corruption):
    out, ds, calls = fake_study
    path = _baseline_file(out)
    corrupt, reason = CORRUPTIONS[corruption]
    corrupt(path, out)
    others = {p: p.stat().st_mtime_ns for p in (out / "calibration_runs").glob("*.nc")
              if p != path}  # fmt: skip
    with pytest.warns(runs_file.RecomputedWarning) as caught:
        again = cal.calibrate(size="quick", out=out)
    messages = [str(w.message) for w in caught if w.category is runs_file.RecomputedWarning]
    assert len(messages) == 1, messages
    assert str(path) in messages[0] and reason in messages[0], messages[0]
    assert len(calls) == 7  # that evaluation only, computed again
    assert {p: p.stat().st_mtime_ns for p in others} == others
    xr.testing.assert_identical(again.drop_attrs(), ds.drop_attrs())
    assert cal.render_calibration(again).count("\n- C") == len(runs_file.CLAIMS)
    # overwritten with a valid file: the next resume reuses it
    with warnings.catch_warnings():
        warnings.simplefilter("error", runs_file.RecomputedWarning)
        cal.calibrate(size="quick", out=out)
    assert len(calls) == 7


def test_a_resume_reuses_every_valid_evaluation_and_cleans_orphans(fake_study):
    out, ds, calls = fake_study
    orphan = _baseline_file(out).with_name(f".{_baseline_file(out).name}.abcd1234.tmp")
    orphan.write_bytes(b"\0" * 10)
    with warnings.catch_warnings():
        warnings.simplefilter("error", runs_file.RecomputedWarning)
        again = cal.calibrate(size="quick", out=out)
    assert len(calls) == 6 and not orphan.exists()
    xr.testing.assert_identical(again.drop_attrs(), ds.drop_attrs())


def test_an_invalid_computed_evaluation_is_used_but_flagged(tmp_path, monkeypatch):
    calls: list = []
    fake = _fake_evaluate(calls)

    def nan_margin(*args, **kwargs):
        ds = fake(*args, **kwargs)
        return ds.assign(margin=ds["margin"].where(ds["claim"] != runs_file.CLAIMS[2]))

    monkeypatch.setattr(cal, "evaluate", nan_margin)
    with pytest.warns(runs_file.RecomputedWarning, match="a resume will compute it again"):
        cal.calibrate(size="quick", out=tmp_path)
    with pytest.warns(runs_file.RecomputedWarning, match="not finite"):
        cal.calibrate(size="quick", out=tmp_path)


def test_a_second_study_on_the_folder_fails_at_once(tmp_path, monkeypatch):
    calls: list = []
    fake = _fake_evaluate(calls)
    inner: list = []

    def evaluate(*args, **kwargs):
        if not inner:  # while the first study runs, a second one on the same folder
            start = time.monotonic()
            with pytest.raises(io.LockedError) as err:
                cal.calibrate(size="quick", out=tmp_path)
            inner.append((time.monotonic() - start, err.value, len(calls)))
        return fake(*args, **kwargs)

    monkeypatch.setattr(cal, "evaluate", evaluate)
    cal.calibrate(size="quick", out=tmp_path)
    elapsed, err, computed = inner[0]
    assert elapsed < 2 and computed == 0  # refused before any evaluation
    assert str(tmp_path) in str(err) and f"process {os.getpid()}" in str(err)
    assert err.pid == os.getpid() and "another calibration is running" in str(err)
    assert len(calls) == 6
    assert io.locking.lock_path(tmp_path / "calibration_runs" / "calibration").read_text() == ""


#: A calibration that holds its folder until a line arrives on stdin.
HOLDER = """
import sys
import numpy as np
import xarray as xr
from bayes_featsel.experiments import calibrate as cal
from bayes_featsel.experiments.calibration_runs import CLAIMS

def evaluate(*args, **kwargs):
    print("holding", flush=True)
    sys.stdin.readline()
    m = np.full(len(CLAIMS), -0.5)
    m[10:] = -0.8
    return xr.Dataset({"margin": ("claim", m), "holds": ("claim", m >= 0)},
                      coords={"claim": list(CLAIMS)})

cal.evaluate = evaluate
cal.calibrate(size="quick", out=sys.argv[1])
"""


def test_the_cli_refuses_a_second_calibration_naming_the_folder_and_holder(tmp_path, capsys):
    out = tmp_path / "study"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(HOLDER), str(out)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)  # fmt: skip
    try:
        assert proc.stdout.readline().strip() == b"holding", proc.stderr.read().decode()
        before = sorted((out / "calibration_runs").iterdir())
        start = time.monotonic()
        with pytest.raises(SystemExit) as exit_:
            main(["reproduce", "calibrate", "--quick", "--out", str(out), "--no-progress"])
        assert time.monotonic() - start < 10 and exit_.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "argument --out: another calibration is running" in err
        assert repr(str(out)) in err and f"process {proc.pid}" in err
        assert sorted((out / "calibration_runs").iterdir()) == before  # nothing written
        proc.stdin.write(b"\n" * 6)
        proc.stdin.flush()
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr.decode()[-2000:]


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
