"""docs/design.md section 6: imports point one way."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "skytwin"
HEAVY = {"gymnasium", "torch", "matplotlib", "stable_baselines3"}
LOW_LAYERS = ["world", "radio", "twin", "scheduling"]
UPPER = {"skytwin.env", "skytwin.agents", "skytwin.train", "skytwin.evaluate", "skytwin.cli"}


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _files(sub: str) -> list[Path]:
    return sorted((PKG / sub).rglob("*.py"))


@pytest.mark.parametrize("layer", LOW_LAYERS)
def test_low_layers_are_numpy_only(layer):
    for path in _files(layer):
        for name in _imports(path):
            root = name.split(".")[0]
            assert root not in HEAVY, f"{path.name} imports {name}"
            assert not any(name.startswith(u) for u in UPPER), f"{path.name} imports {name}"


def test_agents_never_import_the_env():
    for path in _files("agents"):
        for name in _imports(path):
            assert not name.startswith("skytwin.env"), f"{path.name} imports {name}"
            assert not name.startswith("skytwin.simulator"), f"{path.name} imports {name}"


def test_matplotlib_only_in_plotting_modules():
    for path in PKG.rglob("*.py"):
        if "matplotlib" in {n.split(".")[0] for n in _imports(path)}:
            assert "render" in path.stem or "plot" in path.stem, f"{path} imports matplotlib"


def test_the_layering_test_would_catch_a_violation(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import torch\nfrom gymnasium import spaces\n")
    assert {"torch", "gymnasium"} <= _imports(bad)
