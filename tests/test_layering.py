"""docs/design.md section 6: imports point one way."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "skytwin"
HEAVY = {"gymnasium", "torch", "matplotlib", "stable_baselines3"}
LOW_LAYERS = ["world", "radio", "twin", "scheduling"]
UPPER = {"skytwin.env", "skytwin.agents", "skytwin.learning", "skytwin.evaluate", "skytwin.jobs"}


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)  # "from a import b": b may be a module (a package import)
            names.update(f"{node.module}.{a.name}" for a in node.names)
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


def test_only_the_top_layer_imports_the_jobs_and_learning_never_the_top():
    for path in PKG.rglob("*.py"):
        top = path.parent.name == "jobs"  # experiments sit below the commands that run them
        for name in _imports(path):
            if name.startswith("skytwin.jobs"):
                assert top, f"{path} imports {name}"
            if path.parent.name == "learning":
                assert not name.startswith(("skytwin.experiments", "skytwin.jobs")), name


def test_matplotlib_only_in_plotting_modules():
    for path in PKG.rglob("*.py"):
        if "matplotlib" in {n.split(".")[0] for n in _imports(path)}:
            drawing = "render" in path.stem or "plot" in path.stem or path.stem.startswith("fig_")
            assert drawing, f"{path} imports matplotlib"


def test_the_layering_test_would_catch_a_violation(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import torch\nfrom gymnasium import spaces\n")
    assert {"torch", "gymnasium"} <= _imports(bad)


def _module_name(path: Path) -> str:
    parts = path.relative_to(PKG.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph() -> dict[str, set[str]]:
    """Module -> the skytwin modules it imports (at any depth: function-level too)."""
    modules = {_module_name(p): p for p in PKG.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        targets = set()
        for imported in _imports(path):
            while imported and imported not in modules:  # "from a.b import c": a.b
                imported = imported.rpartition(".")[0]
            if imported and imported != name:
                targets.add(imported)
        graph[name] = targets
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (a list of modules, first = last), or None."""
    done: set[str] = set()

    def visit(stack: list[str]) -> list[str] | None:
        for nxt in sorted(graph.get(stack[-1], ())):
            if nxt in stack:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in done and (found := visit([*stack, nxt])):
                return found
        done.add(stack[-1])
        return None

    for start in sorted(graph):
        if start not in done and (found := visit([start])):
            return found
    return None


def test_no_import_cycles_between_modules():
    graph = _import_graph()
    packages = {n for n in graph if (PKG.parent / n.replace(".", "/") / "__init__.py").exists()}
    # a package's __init__ re-exporting its modules is not a cycle of ideas
    pruned = {n: {t for t in ts if t not in packages} for n, ts in graph.items()}
    assert _cycle(pruned) is None, _cycle(pruned)
    assert _cycle({"a": {"b"}, "b": {"a"}}) is not None  # the check can fail


def test_a_package_level_import_is_an_edge_of_the_graph(tmp_path):
    """``from skytwin.experiments import hard`` imports the module ``hard`` (issue 38)."""
    path = tmp_path / "m.py"
    path.write_text("def f():\n    from skytwin.experiments import hard, report\n")
    assert {"skytwin.experiments.hard", "skytwin.experiments.report"} <= _imports(path)


def test_nothing_in_the_package_edits_sys_path():
    for path in PKG.rglob("*.py"):
        assert "sys.path" not in path.read_text(encoding="utf-8"), path


def test_only_skytwin_paths_derives_paths_from_file():
    users = [p.name for p in PKG.rglob("*.py") if "__file__" in p.read_text(encoding="utf-8")]
    assert users == ["paths.py"], users


def test_the_registry_and_the_policy_loader_load_no_torch_on_import():
    """skytwin.agents' names load on first use: importing the registry, the env factory,
    the policy loader, the evaluation or the planners does not load torch (a planner's
    evaluation never needs it); the agents' names still resolve from the package."""
    import subprocess
    import sys

    import skytwin.agents as agents

    assert sorted(agents.__all__) == sorted(agents._MODULE_OF)
    assert all(getattr(agents, name) is not None for name in agents.__all__)
    code = (
        "import sys\n"
        "import skytwin.methods, skytwin.env.factory, skytwin.agents.policies\n"
        "import skytwin.evaluate, skytwin.planning, skytwin.jobs.mission\n"
        "print('torch' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr


def _model_name_reads(tree: ast.AST) -> list[int]:
    """Lines reading ``<x>.sensing.model`` outside an f-string (an error text may name it)."""
    in_text = {id(n) for s in ast.walk(tree) if isinstance(s, ast.JoinedStr) for n in ast.walk(s)}
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and node.attr == "model"
        and isinstance(node.value, ast.Attribute)
        and node.value.attr == "sensing"
        and id(node) not in in_text
    ]


def test_only_the_config_reads_the_sensing_models_name():
    """Sensing is a type (issue 38): each twin class answers for itself (``exact``,
    ``look``, ``metrics``); only ``skytwin.config`` (and ``make_twin``'s choice through
    ``SensingConfig.exact``) knows the names."""
    reads = {
        str(path.relative_to(PKG)): lines
        for path in sorted(PKG.rglob("*.py"))
        if "config" not in path.relative_to(PKG).parts[:1]
        and (lines := _model_name_reads(ast.parse(path.read_text(encoding="utf-8"))))
    }
    assert reads == {}
    planted = ast.parse('if cfg.sensing.model == "none":\n    pass\nf"{cfg.sensing.model}"\n')
    assert _model_name_reads(planted) == [1]  # the test would catch a new dispatch


def test_no_module_is_over_500_lines():
    """Issue 38: a module holds one idea; past 500 lines it holds several."""
    long = {
        str(path.relative_to(PKG)): n
        for path in sorted(PKG.rglob("*.py"))
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > 500
    }
    assert long == {}
