"""The fault probes of benchmarks/ stay runnable: their new surfaces, a few trials each, here.

``benchmarks/fault_probe.py`` runs them at full size; these tests run the figure-file edits of
``_probe_files.py`` and a few trials of each kind of ``_probe_collector.py`` in this process,
so a catalogue entry that no longer applies (a ``probe_error``) or an outcome that changed is
caught by the suite.  (The worker kills of ``_probe_workers.py`` are tested in
``tests/experiments/test_runner.py`` and ``tests/test_cli.py``.)
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str):
    if str(BENCHMARKS) not in sys.path:
        sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return module


files_probe = _load("_probe_files")
collector_probe = _load("_probe_collector")


@pytest.fixture(scope="module")
def figure_file(tmp_path_factory):
    from bayes_featsel.experiments import load_figure

    work = tmp_path_factory.mktemp("probe")
    files_probe._make(work)
    path = work / files_probe.FILES["figure file"]
    return path.read_bytes(), load_figure(path)


FIGURE_EDITS = sorted(name for surface, name in files_probe.EDITS if surface == "figure file")


@pytest.mark.parametrize("name", FIGURE_EDITS)
def test_each_figure_file_edit_is_refused_or_a_consistent_forgery(figure_file, name, tmp_path):
    base, saved = figure_file
    (tmp_path / "trial").mkdir()
    for variant in ("signed", "raw", "bare"):
        spec = {"surface": "figure file", "kind": "edit", "edit": name, "variant": variant}
        outcome = files_probe._trial(spec, tmp_path / "trial", {"figure file": base},
                                     {"figure file": saved})["outcome"]  # fmt: skip
        expected = files_probe.EDITS[("figure file", name)][1]
        valid = expected == "valid" and variant == "signed"
        assert outcome == ("forged_valid" if valid else "refused"), (variant, outcome)
        for path in (tmp_path / "trial").iterdir():
            path.unlink()


def test_a_few_collector_trials_of_each_kind(monkeypatch):
    import bayes_featsel.collect as collect

    for module in (collect, collect._collect):  # endless episodes of 500 steps, not 10⁵
        monkeypatch.setattr(module, "MAX_EPISODE_STEPS", 500)
    specs = collector_probe._trials(2, np.random.default_rng(1))
    for spec in specs:
        outcome = collector_probe.RUN[spec["kind"]](spec)
        assert outcome["outcome"] == "ok", (spec, outcome)
    assert {s["kind"] for s in specs} == set(collector_probe.KINDS)
