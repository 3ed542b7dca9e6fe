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
assert (imp["delta_draws"] > 0).all()                               # a band, not a test
assert str(imp["delta"].idxmax().values) == "noise"
assert abs(float(imp["delta"].sel(feature="noise")) - 0.70) < 0.005
""",
    "bfs.collect_counts(": """
assert counts.sizes["task"] == 4
assert bfs.select_features(counts, rule="bayes") == ["row", "col", "passenger", "destination"]
""",
    'structural_counts("plugin_bias"': """
assert bfs.select_features(counts) == ["d1", "d3", "d5", "d6"]
assert bfs.select_features(counts, rule="bayes") == ["r0", "r1", "r2"]
assert path.attrs["selected"] == ["r0", "r1", "r2"] and path.attrs["stop"] == 7
""",
    "bfs.pooled_prior(": """
assert pooled.kappa.sizes["level"] == 3
assert all(abs(k / ref - 1) < 0.01 for k, ref in zip(pooled.kappa.values, [183, 58.4, 510]))
pooled_score, phi4_score, phi2_score = score(prior=pooled), score(features=phi4, prior=0.5), \
    score(features=phi2, prior=0.5)
assert abs(pooled_score - (-0.816)) < 0.0005 and abs(phi4_score - (-0.987)) < 0.0005
assert abs(phi2_score - (-0.864)) < 0.0005
assert pooled_score > phi2_score > phi4_score
""",
    "bfs.learn_task(": """
assert bfs.evaluate_greedy(task, Q).completed.all()
assert with_prior.returns[:10].mean() > without.returns[:10].mean()
""",
    "OnlineFeatureSelector()": """
import os
assert sel.n_tasks_ == 10 and os.path.exists("agent.nc")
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
