"""The architecture's floors (DESIGN §1), as the import-linter contract in pyproject.toml."""

from __future__ import annotations

import pkgutil
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import bayes_featsel

ROOT = Path(__file__).resolve().parents[1]


def _layers() -> list[set[str]]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    (contract,) = [c for c in config["contracts"] if c["type"] == "layers"]
    assert contract["containers"] == ["bayes_featsel"]
    return [{name.strip() for name in re.split(r"[|:]", layer)} for layer in contract["layers"]]


def test_every_module_of_the_package_has_a_floor():
    named = set().union(*_layers())
    modules = {m.name for m in pkgutil.iter_modules(bayes_featsel.__path__)} - {"__main__"}
    assert modules <= named, f"modules without a floor: {sorted(modules - named)}"
    assert named <= modules, f"floors naming no module: {sorted(named - modules)}"


def test_the_floors_are_in_the_order_of_design():
    order = [sorted(layer) for layer in _layers()]
    floor = {name: i for i, layer in enumerate(order) for name in layer}
    # a lower floor sits later in the list: the CLI on top, the kernels at the bottom
    chain = ["cli", "experiments", "online", "selection", "entropy", "counts", "_kernels"]
    assert [floor[n] for n in chain] == sorted(floor[n] for n in chain)
    assert floor["domains"] > floor["counts"] and floor["rl"] > floor["counts"]  # know no counts
    assert floor["multitask"] < floor["selection"] and floor["pooled"] < floor["selection"]


def test_lint_imports_keeps_the_contract():
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or shutil.which(
        "lint-imports"
    )
    assert exe, "lint-imports (import-linter, in the test extra) is not installed"
    res = subprocess.run(
        [exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert re.search(r"Contracts: 1 kept, 0 broken", res.stdout), res.stdout[-2000:]
