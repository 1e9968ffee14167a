"""The layers of docs/ARCHITECTURE.md: imports run downward only.

Every module of the package is parsed (not imported) and each import of
``recovery_drake`` is checked against the layer order; the runtime package
never imports the repository's tests, tools, benchmarks or diagram scripts.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "recovery_drake"
# Lowest first: a module may import its own layer and those before it.
LAYERS = ("model", "scenario", "visualization", "systems", "analysis", "report", "cli")
TOP_LEVEL_MODULES = {"scenario": "scenario", "cli": "cli", "__main__": "cli"}
OUTSIDE_THE_PACKAGE = ("tests", "tools", "benchmarks", "diagrams", "_script")
MODULES = sorted(p for p in PACKAGE.rglob("*.py") if p.name != "__init__.py" or p.parent != PACKAGE)


def layer_of(module: str) -> str:
    """The layer of a dotted module name inside recovery_drake."""
    parts = module.split(".")
    assert parts[0] == "recovery_drake", module
    if len(parts) == 1:
        raise AssertionError("import the specific module, not the package's re-exports")
    if parts[1] in TOP_LEVEL_MODULES:
        return TOP_LEVEL_MODULES[parts[1]]
    assert parts[1] in LAYERS, f"{module}: not in a layer of {LAYERS}"
    return parts[1]


def module_name(path: Path) -> str:
    relative = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(relative.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> list:
    """Every module a file imports: (dotted name, line)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module_name(path).rsplit(".", 1)[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                name = f"{base}.{node.module}" if node.module else base
            else:
                name = node.module
            found.append((name, node.lineno))
            if name == "recovery_drake":
                found += [(f"recovery_drake.{alias.name}", node.lineno) for alias in node.names]
    return found


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_run_downward(path):
    own = layer_of(module_name(path))
    for name, line in imports_of(path):
        top = name.split(".")[0]
        assert top not in OUTSIDE_THE_PACKAGE, f"{path.name}:{line} imports {name}"
        if top != "recovery_drake" or name == "recovery_drake":
            continue
        theirs = layer_of(name)
        assert LAYERS.index(theirs) <= LAYERS.index(own), (
            f"{path.relative_to(PACKAGE)}:{line}: the {own} layer imports {name} "
            f"from the {theirs} layer above it"
        )


def test_library_code_imports_specific_pydrake_modules():
    for path in MODULES:
        for name, line in imports_of(path):
            assert name != "pydrake.all", f"{path.name}:{line} imports pydrake.all"


def test_the_check_catches_an_upward_import(tmp_path):
    """The rule can fail: a model module importing systems is refused."""
    assert LAYERS.index(layer_of("recovery_drake.systems.quadrotor")) > LAYERS.index(
        layer_of("recovery_drake.model.frames")
    )
    with pytest.raises(AssertionError):
        layer_of("recovery_drake.utils")


def test_architecture_document_names_every_layer():
    text = (PACKAGE.parent / "docs" / "ARCHITECTURE.md").read_text()
    for layer in LAYERS:
        assert layer in text, layer
    for folder in (p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name in LAYERS):
        assert f"{folder}/" in text, folder
