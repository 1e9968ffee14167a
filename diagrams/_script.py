"""The command line shared by the scripts in this folder (development tooling).

Each script imports this module from its own folder (Python puts a script's
folder first on sys.path), so it lives outside the runtime package.
"""

import argparse
import sys
from pathlib import Path

from recovery_drake.report.files import write_diagram_files


def run_diagram_script(
    name: str, make_diagram, simulate, description: str, folder: Path, argv=None
) -> None:
    """The command line shared by the scripts in diagrams/.

    Builds the diagram, simulates it briefly (printing the one-line account
    ``simulate`` returns), and writes ``name.svg`` into ``--output`` (default
    ``folder``, the script's own folder).

    Args:
        name: the diagram's name and the SVG's stem.
        make_diagram: ``() -> Diagram``.
        simulate: ``(Diagram) -> str``.
        description: the script's --help text.
        folder: the default output folder.
        argv: the arguments (default: sys.argv[1:]).
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--output", type=Path, default=folder, help="folder for the SVG")
    args = parser.parse_args(argv)
    args.output.mkdir(parents=True, exist_ok=True)
    diagram = make_diagram()
    print(simulate(diagram))
    written = write_diagram_files(diagram, args.output, stem=name, keep_dot=False)
    if not written:  # drawing the SVG is this script's whole job
        message = f"Graphviz's dot is not installed; {name}.svg not drawn"
        sys.stderr.write(f"{Path(sys.argv[0]).name}: error: {message}\n")
        raise SystemExit(2)
    for path in written:
        print(f"wrote {path}")
