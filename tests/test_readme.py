"""The README's Python examples run as written, each alone in a fresh interpreter.

Each ```python block runs as its own process (so a missing import fails), followed by
checks of what the README's text says about that example.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)

#: A line that names each example → checks of what the text around it claims.
CLAIMS = {
    "synthetic_policy(": """
assert bfs.select_features(counts) == ["north", "east", "noise"]   # the paper's rule
assert bfs.select_features(counts, rule="evidence") == ["north", "east"]
plug = bfs.feature_importance(counts)["delta"]
assert abs(float(plug.sel(feature="noise")) - 0.44) < 0.005
assert float(plug.sel(feature="noise")) >= float(plug.mean())      # ω = mean Δ_f keeps it
assert (imp["delta_draws"] >= 0).all()                   # a conditional MI in every draw
d, sd = imp["delta"], imp["delta_sd"]
assert abs(float(d.sel(feature="north")) - 0.27) < 0.01 and abs(float(sd[0]) - 0.01) < 0.006
assert abs(float(d.sel(feature="east")) - 0.26) < 0.01
for f in ("here", "items", "noise"):                    # shrunk: 0.003 ± 0.003, HDI from 0
    assert abs(float(d.sel(feature=f)) - 0.003) < 0.0015
    assert float(imp["delta_hdi"].sel(feature=f, hdi="lower")) < 0.001
assert float(imp["log_kappa"].sel(feature="north")) < -1.5
assert float(imp["log_kappa"].sel(feature=["here", "items", "noise"]).min()) > 6.0
old = bfs.feature_importance(counts, method="posterior")["delta"]   # model (b)
assert str(old.idxmax().values) == "noise"
assert abs(float(old.sel(feature="noise")) - 0.70) < 0.005
""",
    "bfs.collect_counts(": """
assert counts.sizes["task"] == 4
assert bfs.select_features(counts, rule="bayes") == ["row", "col", "passenger", "destination"]
""",
    'structural_counts("plugin_bias"': """
assert bfs.select_features(counts) == ["d1", "d3", "d5", "d6"]
assert bfs.select_features(counts, rule="bayes") == ["r0", "r1", "r2"] == kept
assert inclusion.sel(feature=kept).min() == 1 and inclusion.drop_sel(feature=kept).max() == 0
assert path.attrs["selected"] == ["r0", "r1", "r2"] and path.attrs["stop"] == 7
""",
    "bfs.pooled_prior(": """
assert pooled.kappa.sizes["level"] == 10 and pooled.attrs["dropped"] == []
assert pooled.attrs["selected"] == ["PosUM", "PosML", "PosMM", "PosMR", "PosDM"]
assert chain.kappa.sizes["level"] == 3
assert all(abs(k / ref - 1) < 0.01 for k, ref in zip(chain.kappa.values, [262, 51.0, 398]))
scores = [score(prior=pooled), score(prior=chain), score(features=phi4, prior=0.5),
          score(features=phi2, prior=0.5)]
assert all(abs(got - want) < 0.0005 for got, want in zip(scores, [-0.796, -0.803, -1.073,
                                                                  -0.856]))
assert scores[0] > scores[1] > scores[3] > scores[2]  # the default above the README's chain
""",
    "bfs.learn_task(": """
assert bfs.evaluate_greedy(task, Q).completed.all()
assert with_prior.returns[:10].mean() > without.returns[:10].mean()
assert round(float(with_prior.returns[:10].mean()), 1) == -20543.3
assert round(float(without.returns[:10].mean()), 1) == -69693.1
""",
    "OnlineFeatureSelector()": """
import os
assert sel.n_tasks_ == 10 and os.path.exists("agent.nc")
assert sel.selected_ == ["PosUM", "PosML", "PosMR", "PosDM"]  # N/S/E/W on the default preset
assert run.results["returns"].dims == ("task", "learner", "phase")
""",
}


def _claims(block: str) -> str:
    checks = [code for marker, code in CLAIMS.items() if marker in block]
    assert len(checks) <= 1, "a README block matches more than one set of claims"
    return checks[0] if checks else ""


def test_readme_has_the_examples():
    assert len(BLOCKS) >= 3
    for marker in CLAIMS:  # every claim is checked against some block
        assert any(marker in block for block in BLOCKS), marker


@pytest.mark.parametrize("block", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_readme_block_runs_alone(block, tmp_path):
    script = tmp_path / "example.py"
    script.write_text(block + "\n# --- what the README says of it\n" + _claims(block))
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONWARNINGS="error::UserWarning")
    res = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,  # the examples write files (a checkpoint)
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-3000:]


# ----------------------------------------------------------------- the two commands and CI
CI_RUN = README.parent / ".ci" / "run"


def _ci_command(name: str) -> str:
    """The command ``.ci/run`` executes as ``NAME='...'`` (single-quoted, one line)."""
    found = re.findall(rf"^{name}='([^'\n]*)'$", CI_RUN.read_text(encoding="utf-8"), re.M)
    assert len(found) == 1, f".ci/run must define {name} once, found {found}"
    return found[0]


def _readme_commands() -> list[str]:
    """The lines of the README's "Two commands" block that are commands (not comments)."""
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Two commands"):]
    block = re.search(r"```bash\n(.*?)```", section, re.S)
    assert block, "the README's 'Two commands' section has no bash block"
    return [ln for ln in block.group(1).splitlines() if ln.strip() and not ln.startswith("#")]


def test_the_readme_commands_are_the_ones_ci_runs():
    # the same strings, so the README and CI cannot drift apart
    assert _readme_commands() == [_ci_command("MAIN_COMMAND"), _ci_command("TEST_COMMAND")]
    text = CI_RUN.read_text(encoding="utf-8")
    assert 'bash -c "$MAIN_COMMAND"' in text and 'bash -c "$TEST_COMMAND"' in text


def test_the_test_command_installs_every_optional_dependency_the_suite_imports():
    # the test extra pulls minigrid and the notebook runner: nothing in the suite is
    # skipped for want of an extra (what a fresh clone would otherwise trip over)
    import tomllib

    project = tomllib.loads((README.parent / "pyproject.toml").read_text())["project"]
    test = " ".join(project["optional-dependencies"]["test"])
    for name in ("minigrid", "nbconvert", "nbformat", "ipykernel", "pytest", "hypothesis"):
        assert re.search(rf"\b{name}\b", test), f"the test extra lacks {name}"
    # the test tools are bounded above (an API that changed under us: pytest 9.2's approx)
    for req in project["optional-dependencies"]["test"]:
        if req.split(">")[0].split("[")[0] in {"pytest", "hypothesis", "ruff", "nbmake"}:
            assert "<" in req, f"{req} has no upper bound"
