"""Today's package beside the package as it was before the speed issue, in one process.

The speed issue's ratios are measured side by side in one process: the
package at BASELINE_COMMIT (the last commit before the speed redesign) is
extracted from git (``git archive``) into ``build/baseline-<commit>/`` and
imported from there as a second set of ``recovery_drake`` modules.  ``using``
puts one set or the other into ``sys.modules`` for the length of a ``with``
block, so each version's functions, and the imports they make as they run,
find their own modules.  Drake and numpy are shared: the same libraries, the
same process, the same machine state, only our code differs.
"""

import contextlib
import importlib
import subprocess
import sys
from pathlib import Path

# The last commit before issue 23 (the realistic run at 20x real time).
BASELINE_COMMIT = "bc1ba318a9611ec84fe413a38e5b64856426cad8"
PACKAGE = "recovery_drake"
ROOT = Path(__file__).resolve().parent.parent
# The modules a benchmark calls; the rest load as they are first used.
ENTRY_MODULES = (
    "recovery_drake.scenario",
    "recovery_drake.systems.diagrams",
    "recovery_drake.systems.simulation",
    "recovery_drake.systems.simulator",
    "recovery_drake.sweep.engine",
)


def _own(name: str) -> bool:
    return name == PACKAGE or name.startswith(PACKAGE + ".")


def _take_out() -> dict:
    """Removes our modules from sys.modules and returns them."""
    return {name: sys.modules.pop(name) for name in [n for n in sys.modules if _own(n)]}


def baseline_source(commit: str = BASELINE_COMMIT) -> Path:
    """The folder holding the baseline's ``recovery_drake`` (extracted once)."""
    folder = ROOT / "build" / f"baseline-{commit[:12]}"
    if (folder / PACKAGE / "__init__.py").exists():
        return folder
    partial = folder.with_name(folder.name + ".partial")
    subprocess.run(["rm", "-rf", str(partial)], check=True)
    partial.mkdir(parents=True)
    try:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", commit, PACKAGE],
            check=True,
            capture_output=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError) as error:
        raise SystemExit(
            f"benchmarks: the baseline commit {commit[:12]} cannot be read from git "
            f"(a clone with its history is needed): {error}"
        ) from None
    subprocess.run(["tar", "-x", "-C", str(partial)], input=archive, check=True)
    partial.rename(folder)
    return folder


class Version:
    """One set of our modules: ``version.module("recovery_drake.x")`` inside ``using``."""

    def __init__(self, name: str, modules: dict):
        self.name = name
        self.modules = modules

    def module(self, name: str):
        return self.modules[name] if name in self.modules else importlib.import_module(name)


@contextlib.contextmanager
def using(version: Version):
    """Our modules of ``version`` in sys.modules for the block (and those it imports)."""
    current = _take_out()
    sys.modules.update(version.modules)
    try:
        yield version
    finally:
        version.modules.update(_take_out())
        sys.modules.update(current)


def current_version() -> Version:
    for name in ENTRY_MODULES:
        importlib.import_module(name)
    return Version("after", {name: module for name, module in sys.modules.items() if _own(name)})


def baseline_version(commit: str = BASELINE_COMMIT) -> Version:
    """The baseline's modules, imported from its extracted source."""
    folder = str(baseline_source(commit))
    saved = _take_out()
    sys.path.insert(0, folder)
    try:
        for name in ENTRY_MODULES:
            importlib.import_module(name)
        modules = _take_out()
    finally:
        sys.path.remove(folder)
        sys.modules.update(saved)
    origin = Path(modules[PACKAGE].__file__).resolve()
    if not origin.is_relative_to(Path(folder).resolve()):
        raise RuntimeError(f"the baseline's package was imported from {origin}, not {folder}")
    return Version("before", modules)
