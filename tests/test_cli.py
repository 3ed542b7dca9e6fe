"""The command line's demo (a fact of its synthetic data: only 'north' and 'east' matter)."""

from __future__ import annotations

import subprocess
import sys

from bayes_featsel.cli import main


def test_demo_ranks_the_relevant_features(capsys):
    # thin data (800 states over 2304 contexts): the Bayesian rules keep exactly the two
    # features the action depends on
    assert main(["demo", "--states", "800", "--draws", "50", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "ω = mean posterior Δ_f:             ['north', 'east']" in out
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
