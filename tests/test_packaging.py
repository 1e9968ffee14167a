"""The wheel: built offline without a warning, with the whole package and nothing else.

The build runs on a copy of the source tree (setuptools writes build/ and
*.egg-info into the folder it builds), with the venv's setuptools
(``--no-build-isolation``, so no index is needed).  PYTHONDONTWRITEBYTECODE is
dropped for the build: under it setuptools warns that it skips byte-compiling.
"""

import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from importlib.metadata import version
from pathlib import Path

import pytest
from packaging.version import Version

ROOT = Path(__file__).parents[1]
PACKAGE = ROOT / "recovery_drake"
SUBPACKAGES = {"model", "systems", "analysis", "report", "visualization"}
NOT_COPIED = shutil.ignore_patterns(
    ".git", ".venv", "build", "dist", "results", "*.egg-info", "__pycache__", ".*_cache"
)


def _expected_package_files() -> set:
    """Every module of every subpackage, and the data files of models/ and scenarios/
    (with the shipped sweep specs, scenarios/sweeps/)."""
    modules = {path for path in PACKAGE.rglob("*.py") if "__pycache__" not in path.parts}
    data = {
        *PACKAGE.glob("models/*.urdf"),
        PACKAGE / "models" / "package.xml",
        *PACKAGE.glob("scenarios/*.yaml"),
        *PACKAGE.glob("scenarios/sweeps/*.yaml"),
    }
    return {path.relative_to(ROOT).as_posix() for path in modules | data}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """(the wheel's file names, its METADATA, pip's verbose output)."""
    setuptools_version = version("setuptools")
    assert Version(setuptools_version) >= Version("77"), (
        f"setuptools {setuptools_version} cannot build the SPDX license; "
        "make test installs setuptools>=77 in the venv"
    )
    folder = tmp_path_factory.mktemp("packaging")
    source = folder / "source"
    shutil.copytree(ROOT, source, ignore=NOT_COPIED)
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    completed = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "--no-build-isolation"]
        + ["--no-index", "-w", str(folder / "wheel"), str(source)],
        capture_output=True,
        text=True,
        env=environment,
        timeout=600,
    )
    output = completed.stdout + completed.stderr
    assert completed.returncode == 0, output
    (path,) = (folder / "wheel").glob("recovery_drake-*.whl")
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        (metadata,) = [name for name in names if name.endswith(".dist-info/METADATA")]
        return names, archive.read(metadata).decode(), output


def test_build_prints_no_warning(wheel):
    _, _, output = wheel
    noisy = [line for line in output.splitlines() if re.search(r"warn|deprecat", line, re.I)]
    assert not noisy, "\n".join(noisy)


def test_wheel_holds_every_subpackage_and_the_data(wheel):
    names, _, _ = wheel
    assert {f"recovery_drake/{name}/__init__.py" for name in SUBPACKAGES} <= names
    assert {"recovery_drake/models/package.xml", "recovery_drake/scenarios/paper.yaml"} <= names
    assert {name for name in names if name.startswith("recovery_drake/")} == (
        _expected_package_files()
    )


def test_wheel_holds_nothing_else(wheel):
    """No tests/, tools/, benchmarks/ or diagrams/: the package and its metadata only."""
    names, _, _ = wheel
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert {name.split("/")[0] for name in names} == {
        "recovery_drake",
        f"recovery_drake-{project['version']}.dist-info",
    }


def test_license_is_an_spdx_expression_with_its_text(wheel):
    names, metadata, _ = wheel
    assert "License-Expression: BSD-3-Clause" in metadata.splitlines()
    assert "License-File: LICENSE" in metadata.splitlines()
    assert any(name.endswith(".dist-info/licenses/LICENSE") for name in names)
