"""The whole recovery system (Fig. 3 of the paper) as a Drake diagram.

Builds ``recovery_system`` from the shipped paper scenario, simulates it for
one second, and writes its block diagram beside this script as
``recovery_system.svg`` (Graphviz, from the diagram's own GetGraphvizString).
Run: ``.venv/bin/python diagrams/recovery_system.py``.
"""

from pathlib import Path

from recovery_drake.outputs import write_diagram_files
from recovery_drake.scenario import load_scenario
from recovery_drake.simulation import run_scenario


def main() -> None:
    result = run_scenario(load_scenario("paper"), duration_s=1.0)
    diagram = result.diagram.GetSubsystemByName("recovery_system")
    here = Path(__file__).resolve().parent
    written = write_diagram_files(diagram, here, stem="recovery_system", keep_dot=False)
    x = result.quadrotor_state[-1]
    print(f"simulated 1.0 s: quadrotor at ({x[6]:.3f}, {x[7]:.3f}, {x[8]:.3f}) m in N")
    for path in written:
        print(f"wrote {path.relative_to(here.parent)}")


if __name__ == "__main__":
    main()
