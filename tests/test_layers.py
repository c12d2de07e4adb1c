"""The folder tree is the architecture: each folder is a layer and imports only from its own layer and below.

The contract (docs/architecture.md draws it): common < core < model < transport < control < emulator < robots
< data < learning < runtime < apps < cli. Heavy third-party packages stay in their layer: MuJoCo in the emulator,
pinocchio in the model, torch in learning. The root modules are re-exports for users; no layer imports them.
"""

import ast
import tomllib
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "gac_runtime"
LAYERS = ["common", "core", "model", "transport", "control", "emulator", "robots", "data", "learning", "runtime", "apps", "cli"]
RANK = {name: i for i, name in enumerate(LAYERS)}
THIRD_PARTY_HOME = {"mujoco": {"emulator"}, "pinocchio": {"model"}, "torch": {"learning"}, "numba": {"core"}}
SHIMS = {"geometry", "kinematics", "admittance", "gains", "dataset", "gain_client"}


def _modules():
    for f in sorted(PKG.rglob("*.py")):
        rel = f.relative_to(PKG)
        yield rel, (rel.parts[0] if len(rel.parts) > 1 else None), ast.parse(f.read_text(), str(f))


def _imports(tree):
    """Every module an import statement names, at any depth (lazy imports in functions count too)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module, node.lineno
            if node.module == "gac_runtime":
                for a in node.names:
                    yield f"gac_runtime.{a.name}", node.lineno


def test_every_module_sits_in_a_layer():
    folders = {p.name for p in PKG.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders == set(LAYERS), "a new folder needs its place in LAYERS (and in docs/architecture.md)"
    roots = {p.stem for p in PKG.glob("*.py")} - {"__init__", "__main__"}
    assert roots == SHIMS, "root modules are re-exports only"


@pytest.mark.parametrize("layer", LAYERS)
def test_imports_go_only_downward(layer):
    bad = []
    for rel, home, tree in _modules():
        if home != layer:
            continue
        for name, line in _imports(tree):
            parts = name.split(".")
            if parts[0] == "gac_runtime" and len(parts) > 1 and parts[1] not in ("__version__",):
                target = parts[1]
                if target in SHIMS:
                    bad.append(f"{rel}:{line} imports the re-export gac_runtime.{target}")
                elif target in RANK and RANK[target] > RANK[layer]:
                    bad.append(f"{rel}:{line} ({layer}) imports {name} ({target}, a layer above)")
            elif parts[0] in THIRD_PARTY_HOME and layer not in THIRD_PARTY_HOME[parts[0]]:
                bad.append(f"{rel}:{line} ({layer}) imports {parts[0]}, which lives in {THIRD_PARTY_HOME[parts[0]]}")
    assert not bad, "\n".join(bad)


def test_the_layer_test_catches_an_upward_import(tmp_path):
    tree = ast.parse("def f():\n    from gac_runtime.runtime.loop import Runtime\n")
    assert ("gac_runtime.runtime.loop", 2) in list(_imports(tree))


def test_pyproject_lists_every_package():
    listed = set(tomllib.loads((PKG.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(("gac_runtime",) + p.relative_to(PKG).parent.parts).rstrip(".") for p in PKG.rglob("__init__.py")}
    assert found <= listed, f"not in pyproject.toml's packages: {sorted(found - listed)}"
    assert {"gac_runtime.configs", "gac_runtime.configs.tasks"} <= listed
