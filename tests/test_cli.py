"""The command line's demo (a fact of its synthetic data: only 'north' and 'east' matter)."""

from __future__ import annotations

import json
import subprocess
import sys

import bayes_featsel as bfs
from bayes_featsel.cli import build_parser, main


def test_demo_ranks_the_relevant_features(capsys):
    # thin data (800 states over 2304 contexts): the Bayesian rules keep exactly the two
    # features the action depends on
    assert main(["demo", "--states", "800", "--draws", "50", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "rule='bayes' (evidence search):     ['north', 'east']" in out
    assert "Bayes factor rule (log BF > 0):     ['north', 'east']" in out


def test_module_entry_point_runs():
    res = subprocess.run(
        [sys.executable, "-m", "bayes_featsel", "demo", "--states", "300", "--draws", "20"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert "posterior" in res.stdout


#: Bad flag values: each must give one line on stderr naming the flag, and exit status 2.
BAD_VALUES = {
    "demo --states -5": (["demo", "--states", "-5"], "--states: must be in [1, 2147483647]"),
    "demo --states x": (["demo", "--states", "x"], "--states: must be an int in [1, 2147483647]"),
    "demo --draws 1": (["demo", "--draws", "1"], "--draws: must be 0"),
    "demo --draws -2": (["demo", "--draws", "-2"], "--draws: must be"),
    "demo --seed -1": (["demo", "--seed", "-1"], "--seed: must be in [0, "),
    "runs -3": (["reproduce", "fig2", "--runs", "-3"], "--runs: must be in [1, 2147483647]"),
    "runs 1.5": (["reproduce", "fig2", "--runs", "1.5"], "--runs: must be an int"),
    "tasks 0": (["reproduce", "fig4", "--tasks", "0"], "--tasks: must be in [1, "),
    "tasks 1, fewer than Fig. 4 compares": (
        ["reproduce", "all", "--tasks", "1"],
        "--tasks: must be at least 2, got 1: the first task has no prior",
    ),
    "episodes 0": (["reproduce", "fig2", "--episodes", "0"], "--episodes: must be in [1, "),
    "episodes 2**40": (["reproduce", "fig2", "--episodes", str(2**40)], "--episodes: must be"),
    "policies 0": (["reproduce", "fig3", "--training-policies", "0"], "--training-policies"),
    "workers 0": (["reproduce", "fig2", "--workers", "0"], "--workers: must be in [1, "),
    "seed -1": (["reproduce", "fig2", "--seed", "-1"], "--seed: must be in [0, "),
    "scale huge": (["reproduce", "fig2", "--scale", "huge"], "--scale: invalid choice"),
    "band wide": (["reproduce", "fig2", "--band", "wide"], "--band: invalid choice"),
    "what fig9": (["reproduce", "fig9"], "argument what: invalid choice"),
    "timeout 0": (["reproduce", "fig2", "--scheduler-timeout", "0"], "--scheduler-timeout"),
    "timeout nan": (["reproduce", "fig2", "--scheduler-timeout", "nan"], "--scheduler-timeout"),
    "no command": ([], "required: command"),
    "domain maze": (["reproduce", "fig2", "--domain", "maze"], "--domain: invalid choice"),
    "feature set of another domain": (
        ["reproduce", "fig3", "--domain", "keydoor", "--feature-set", "phi5x5"],
        "--feature-set: 'phi5x5' is not a feature set of domain 'keydoor' (choose from all)",
    ),
    "feature set unknown": (["reproduce", "fig3", "--feature-set", "phi9"], "--feature-set"),
    "sensitivity elsewhere": (
        ["reproduce", "sensitivity", "--domain", "keydoor"],
        "the sensitivity study is the factory's (phi4) only",
    ),
}

#: Runs every case through main() in one fresh interpreter: a traceback there fails the test.
DRIVER = """
import contextlib, io, json, sys
from bayes_featsel.cli import main
out = {}
for name, argv in json.loads(sys.argv[1]).items():
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exit_:
            code = exit_.code
    out[name] = [code, err.getvalue()]
print(json.dumps(out))
"""


def _run(args: list[str], tmp_path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, timeout=timeout, cwd=tmp_path
    )


def test_every_bad_flag_value_is_one_line_and_status_2(tmp_path):
    cases = {name: argv for name, (argv, _) in BAD_VALUES.items()}
    res = _run(["-c", DRIVER, json.dumps(cases)], tmp_path)
    assert res.returncode == 0, res.stderr
    results = json.loads(res.stdout)
    for name, (_, match) in BAD_VALUES.items():
        code, err = results[name]
        assert code == 2, (name, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "error: " in lines[0] and match in lines[0], (name, err)
    assert list(tmp_path.iterdir()) == []  # checked before any work: no results folder


def test_bad_out_and_unreachable_scheduler_through_the_module(tmp_path):
    (tmp_path / "taken").write_text("a file")
    for argv, match in [
        (["--out", "taken"], "--out: 'taken' exists and is not a folder"),
        (["--out", "/proc/x/y"], "--out: cannot write to '/proc/x/y'"),
        (["--scheduler", "tcp://127.0.0.1:1", "--scheduler-timeout", "0.5", "--out", "new"],
         "--scheduler: cannot reach the scheduler at 'tcp://127.0.0.1:1' within 0.5 s"),
    ]:  # fmt: skip
        res = _run(["-m", "bayes_featsel", "reproduce", "fig2", *argv], tmp_path)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and match in lines[0], res.stderr
        assert "Traceback" not in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]  # no folder left behind


def test_version_and_help():
    res = subprocess.run(
        [sys.executable, "-m", "bayes_featsel", "--version"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0 and res.stdout.strip() == f"bayes-featsel {bfs.__version__}"
    parser = build_parser()
    for command in ("demo", "reproduce"):
        sub = parser._subparsers._group_actions[0].choices[command]
        undocumented = [a.dest for a in sub._actions if not a.help]
        assert undocumented == [], (command, undocumented)


def test_demo_without_draws_prints_no_interval(capsys):
    assert main(["demo", "--states", "200", "--draws", "0"]) == 0
    out = capsys.readouterr().out
    assert "(no draws)" in out and "Bayes factor rule" in out


def test_reproduce_on_another_domain_names_it_and_judges_no_paper_claim(tmp_path, capsys):
    from bayes_featsel.domains import keydoor
    from bayes_featsel.experiments import load_figure

    small = ["--runs", "2", "--tasks", "4", "--training-policies", "10", "--episodes", "10",
             "--workers", "1", "--no-progress", "--out", str(tmp_path)]  # fmt: skip
    assert main(["reproduce", "all", "--domain", "keydoor", *small]) == 0
    summary = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert "Domain: keydoor" in summary and "Measured on the keydoor domain" in summary
    assert "| claim of the paper |" not in summary and "Not judged" in summary
    assert "reproduce all --domain keydoor" in summary
    for key in ("fig2", "fig3", "fig4", "fig5"):
        ds = load_figure(tmp_path / f"{key}.nc", key)
        assert (ds.attrs["domain"], ds.attrs["feature_set"]) == ("keydoor", "all")
    fig3 = load_figure(tmp_path / "fig3.nc", "fig3")
    assert fig3["feature"].values.tolist() == list(keydoor.FEATURES)
    assert fig3["feature_set"].values.tolist() == ["here", "cross", "local", "all"]
    fig2 = load_figure(tmp_path / "fig2.nc", "fig2")
    assert fig2["prior"].values.tolist() == ["uniform", "here", "cross", "local", "all"]
    fig5 = load_figure(tmp_path / "fig5.nc", "fig5")
    assert fig5["feature_set"].values.tolist() == ["cross", "local", "all"]
    # a factory figure in the same folder is judged; the keydoor figures beside it are not
    factory = ["--training-policies", "10", "--workers", "1", "--no-progress",
               "--out", str(tmp_path)]  # fmt: skip
    assert main(["reproduce", "fig3", *factory]) == 0
    summary = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert "Domain: factory; keydoor (φ_full = all)" in summary
    assert "| Fig. 3: the diagonal cells are relatively unimportant" in summary
    assert "Fig. 2: φ2 and φ3" not in summary and "Fig. 5: online selection" not in summary
    assert "Measured on the keydoor domain" in summary
    assert "domain" not in load_figure(tmp_path / "fig3.nc", "fig3").attrs  # the factory's
    capsys.readouterr()


def test_reproduce_phi5x5_runs_figs_2_and_3_over_the_26_features(tmp_path, capsys):
    from bayes_featsel.domains.factory import FEATURES_5X5, OUTER_RING
    from bayes_featsel.experiments import load_figure

    args = ["--training-policies", "10", "--runs", "1", "--episodes", "5", "--workers", "1",
            "--no-progress", "--feature-set", "phi5x5", "--out", str(tmp_path)]  # fmt: skip
    assert main(["reproduce", "fig2", *args]) == 0
    assert main(["reproduce", "fig3", *args]) == 0
    fig3 = load_figure(tmp_path / "fig3.nc", "fig3")
    assert fig3["feature"].values.tolist() == list(FEATURES_5X5)
    assert fig3["feature_set"].values.tolist()[-1] == "phi5x5"
    assert (fig3.attrs["domain"], fig3.attrs["feature_set"]) == ("factory", "phi5x5")
    assert bool(fig3["member"].sel(feature_set="phi5x5").all())
    assert not bool(fig3["member"].sel(feature_set="phi4", feature=list(OUTER_RING)).any())
    summary = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert "Domain: factory (φ_full = phi5x5)" in summary
    assert "| phi5x5 (ours, not the paper's): the outer ring's cells come out below" in summary
    assert "reproduce fig3 --feature-set phi5x5" in summary
    capsys.readouterr()


def test_a_reader_that_closes_the_pipe_gets_no_traceback():
    # `bayes-featsel demo | head` : the reader is gone before the output is written
    proc = subprocess.Popen(
        [sys.executable, "-m", "bayes_featsel", "demo", "--states", "50", "--draws", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=300) == 1
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_lost_runs_are_one_line_and_status_1(tmp_path, monkeypatch, capsys):
    from bayes_featsel.experiments.runner import RunsLost

    # the module itself (bayes_featsel.experiments.reproduce is the function)
    module = sys.modules["bayes_featsel.experiments.reproduce"]

    def lose(*args, **kwargs):
        raise RunsLost("online runs: a worker process died; 3 of 10 runs finished, kept in X")

    monkeypatch.setattr(module, "reproduce", lose)
    assert main(["reproduce", "fig4", "--out", str(tmp_path), "--run-timeout", "30"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "3 of 10 runs finished, kept in X" in err
    assert "Traceback" not in err


def test_reproduce_keeps_no_run_files_once_the_figures_are_written(tmp_path):
    from bayes_featsel.experiments.reproduce import RUNS_FOLDER, reproduce

    reproduce("fig3", runs=1, training_policies=2, out=tmp_path, workers=1, progress=False)
    assert (tmp_path / "fig3.nc").is_file() and not (tmp_path / RUNS_FOLDER).exists()
