"""The package's shape: public modules reachable, the registry's public resolution."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import motionzoo
from motionzoo.models import ConfigError, resolve_config


@pytest.mark.slow
def test_training_is_reachable_as_an_attribute_without_library_modules_importing_it():
    code = ("import sys, motionzoo; "
            "assert not {'motionzoo.training', 'motionzoo.presets', 'motionzoo.demo', "
            "'motionzoo.cli'} & set(sys.modules), sorted(sys.modules); "
            "from motionzoo.training import train_run; "
            "assert motionzoo.training.train_run is train_run; print('ok')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
    assert "training" in dir(motionzoo)


def test_motionzoo_training_is_a_deprecated_alias_of_motionzoo_runs(monkeypatch):
    import importlib

    import motionzoo.runs as runs
    from motionzoo.runs import directory, plan, train

    monkeypatch.delitem(sys.modules, "motionzoo.training", raising=False)
    with pytest.warns(DeprecationWarning, match="motionzoo.training is deprecated.*motionzoo.runs"):
        training = importlib.import_module("motionzoo.training")
    assert (training.train_run, training.load_run, training.run_splits) == \
        (runs.train_run, runs.load_run, runs.run_splits)
    assert training.RunError is runs.RunError and training._Plan is plan._Plan
    assert training._load_model is directory._load_model and training._train_locked is train._train_locked
    assert {"runs", "training"} <= set(motionzoo._SUBMODULES)


def test_resolve_config_is_public_and_returns_a_copy():
    cfg = resolve_config("lstm3")
    cfg["architecture"]["units"] = 1
    assert resolve_config("lstm3")["architecture"]["units"] == 1000
    assert resolve_config(resolve_config("lstm3_small")) == resolve_config("lstm3_small")
    with pytest.raises(ConfigError, match="unknown model 'lstm33'"):
        resolve_config("lstm33")


# ------------------------------------------------------------------ the import graph
PACKAGE_DIR = Path(motionzoo.__file__).resolve().parent

#: The layers, lowest first. A module may import its own layer and the ones below, never one
#: above; modules not named here are the library (layer 0). docs/architecture.md states this.
LAYERS = {
    "motionzoo.training": 1, "motionzoo.presets": 1, "motionzoo.presets._make": 1,
    **{f"motionzoo.runs{m}": 1 for m in ("", ".errors", ".checks", ".directory", ".lock", ".callbacks",
                                         ".staging", ".fingerprint", ".plan", ".follower", ".train")},
    "motionzoo.demo": 2, "motionzoo.cli": 3, "motionzoo.__main__": 3,
}


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path) -> dict[str, set[str]]:
    """module -> the package's modules it imports (top level, in functions, and
    ``importlib.import_module("literal")``), read with ``ast`` from the files under ``root``.

    ``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else to ``pkg``.
    """
    files = {_module_name(p, root): p for p in root.rglob("*.py")}
    graph = {}
    for name, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        targets: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = package[:len(package) - node.level + 1] if node.level else []
                module = ".".join(base + ([node.module] if node.module else []))
                subs = {f"{module}.{alias.name}" for alias in node.names}
                found = subs & set(files)
                targets.update(found)
                if len(found) < len(subs):
                    targets.add(module)
            elif isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "import_module" \
                    and node.args and isinstance(node.args[0], ast.Constant) \
                    and isinstance(node.args[0].value, str):
                targets.add(node.args[0].value)
        graph[name] = {t for t in targets if t in files and t != name}
    return graph


def back_edges(graph: dict[str, set[str]], layers: dict[str, int]) -> list[str]:
    return sorted(f"{a} (layer {layers.get(a, 0)}) imports {b} (layer {layers.get(b, 0)})"
                  for a, targets in graph.items() for b in targets
                  if layers.get(b, 0) > layers.get(a, 0))


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as ``[a, b, ..., a]``, or None."""
    state: dict[str, int] = {}   # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start)):
            return cycle
    return None


def test_no_library_module_imports_the_application_layers():
    graph = import_graph(PACKAGE_DIR)
    assert set(LAYERS) <= set(graph)          # the layer table names real modules
    assert back_edges(graph, LAYERS) == []


def test_no_import_cycles_between_modules():
    assert find_cycle(import_graph(PACKAGE_DIR)) is None


def test_the_checks_catch_a_back_edge_and_a_cycle(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "app.py").write_text("from pkg import lib\n")
    (pkg / "lib.py").write_text("def f():\n    from pkg.app import main\n")
    (pkg / "sub" / "__init__.py").write_text("from .a import x\n")
    (pkg / "sub" / "a.py").write_text("import importlib\nimportlib.import_module('pkg.sub')\n")
    graph = import_graph(pkg)
    assert graph["pkg.lib"] == {"pkg.app"} and graph["pkg.sub"] == {"pkg.sub.a"}
    assert back_edges(graph, {"pkg.app": 1}) == ["pkg.lib (layer 0) imports pkg.app (layer 1)"]
    assert find_cycle(graph) == ["pkg.app", "pkg.lib", "pkg.app"]
    del graph["pkg.app"]
    assert find_cycle(graph) == ["pkg.sub", "pkg.sub.a", "pkg.sub"]
