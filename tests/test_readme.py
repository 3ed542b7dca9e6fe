"""The README's Python examples run as written (so the README stays true)."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    assert len(blocks) >= 3
    monkeypatch.chdir(tmp_path)  # the examples write files (a checkpoint)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)  # noqa: S102
    plt.close("all")
    assert (tmp_path / "agent.nc").exists()
    assert namespace["sel"].n_tasks_ == 10
    # what the README says of the example: the φ2 prior speeds up the first episodes
    ns = namespace
    assert ns["with_prior"].returns[:10].mean() > ns["without"].returns[:10].mean()
