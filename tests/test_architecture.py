"""The layers of docs/ARCHITECTURE.md: imports run downward only.

Every module of the package is parsed (not imported) and each import of
``recovery_drake`` is checked against the layer order: ``import`` and ``from``
statements (relative ones resolved), ``importlib.import_module`` and
``__import__`` with a literal name, and attribute chains on an imported
``recovery_drake`` (``recovery_drake.systems.diagrams``).  The runtime package
never imports the repository's tests, tools, benchmarks or diagram scripts.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "recovery_drake"
# Lowest first: a module may import its own layer and those before it.
LAYERS = ("model", "scenario", "visualization", "systems", "analysis", "report", "sweep", "cli")
# Modules directly in the package and the layer each belongs to.
TOP_LEVEL_MODULES = {"_version": "model", "cli": "cli", "__main__": "cli", "_entry": "cli"}
OUTSIDE_THE_PACKAGE = ("tests", "tools", "benchmarks", "diagrams", "_script")
MODULES = sorted(p for p in PACKAGE.rglob("*.py") if p != PACKAGE / "__init__.py")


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
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute name of ``from <level dots><name> import ...`` in ``module``."""
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _literal_import_call(node: ast.Call) -> str | None:
    """``importlib.import_module("x")`` or ``__import__("x")``: "x"."""
    function = node.func
    named = (isinstance(function, ast.Attribute) and function.attr == "import_module") or (
        isinstance(function, ast.Name) and function.id in ("import_module", "__import__")
    )
    if named and node.args and isinstance(node.args[0], ast.Constant):
        return str(node.args[0].value)
    return None


def _attribute_chain(node: ast.Attribute) -> str | None:
    """``recovery_drake.a.b`` as a dotted name, or None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name) and node.id == "recovery_drake":
        return ".".join(["recovery_drake", *reversed(parts)])
    return None


def imports_of(source: str, module: str, is_package: bool = False) -> list:
    """Every module a file's source imports: (dotted name, line)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                name = _resolve(module, is_package, node.level, node.module)
            else:
                name = node.module
            if node.module is None or name == "recovery_drake":
                # `from . import frames`, `from recovery_drake import systems`
                found += [(f"{name}.{alias.name}", node.lineno) for alias in node.names]
            else:
                found.append((name, node.lineno))
        elif isinstance(node, ast.Call) and _literal_import_call(node):
            found.append((_literal_import_call(node), node.lineno))
        elif isinstance(node, ast.Attribute) and _attribute_chain(node):
            chain = _attribute_chain(node).split(".")
            if len(chain) > 2 and chain[1] in LAYERS + tuple(TOP_LEVEL_MODULES):
                found.append((".".join(chain[:2]), node.lineno))
    return found


def violations(source: str, module: str, is_package: bool = False) -> list:
    """The imports of ``source`` (the module ``module``) that break the layers."""
    own = layer_of(module)
    broken = []
    for name, line in imports_of(source, module, is_package):
        top = name.split(".")[0]
        if top in OUTSIDE_THE_PACKAGE:
            broken.append(f"line {line}: imports {name} from outside the package")
        if top != "recovery_drake":
            continue
        if name == "recovery_drake":
            broken.append(f"line {line}: imports the package itself; import a module")
            continue
        theirs = layer_of(name)
        if LAYERS.index(theirs) > LAYERS.index(own):
            broken.append(f"line {line}: the {own} layer imports {name} from the {theirs} layer")
    return broken


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_run_downward(path):
    module = module_name(path)
    assert violations(path.read_text(), module, path.name == "__init__.py") == []


def test_library_code_imports_specific_pydrake_modules():
    for path in MODULES:
        for name, line in imports_of(path.read_text(), module_name(path)):
            assert name != "pydrake.all", f"{path.name}:{line} imports pydrake.all"


@pytest.mark.parametrize(
    "source",
    [
        "from recovery_drake.systems.quadrotor import Quadrotor",
        "import recovery_drake.analysis.analyze",
        "from ..systems import diagrams",
        "import importlib\nimportlib.import_module('recovery_drake.report.files')",
        "__import__('recovery_drake.analysis.analyze')",
        "import recovery_drake\nrecovery_drake.systems.diagrams.MakeRecoveryDiagram",
        "import recovery_drake",
        "from tools import screenshot",
    ],
)
def test_the_check_catches_an_upward_import(source):
    assert violations(source, "recovery_drake.model.frames") != []


@pytest.mark.parametrize(
    "source, module, is_package",
    [
        ("from . import frames", "recovery_drake.model", True),
        ("from .state import QuadrotorState", "recovery_drake.model.cascade_law", False),
        ("from recovery_drake.model import frames", "recovery_drake.systems.quadrotor", False),
        ("from recovery_drake._version import __version__", "recovery_drake.cli", False),
    ],
)
def test_the_check_allows_a_downward_or_sideways_import(source, module, is_package):
    assert violations(source, module, is_package) == []


def test_architecture_document_names_every_layer():
    text = (PACKAGE.parent / "docs" / "ARCHITECTURE.md").read_text()
    for layer in LAYERS:
        assert layer in text, layer
    for folder in (p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name in LAYERS):
        assert f"{folder}/" in text, folder


def test_importing_the_package_leaves_matplotlibs_backend_to_its_caller():
    """A library that picks a backend on import takes Jupyter's inline figures away."""
    import subprocess
    import sys

    code = (
        "import matplotlib; matplotlib.use('svg'); import recovery_drake; "
        "import recovery_drake.report.figures, recovery_drake.report.comparison, "
        "recovery_drake.report.sweep_figures, recovery_drake.report.analysis_figures; "
        "print(matplotlib.get_backend())"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert done.stdout.split()[-1] == "svg"
