"""The whole recovery system (Fig. 3 of the paper) as a Drake diagram.

Builds ``recovery_system`` (systems/diagrams.py MakeRecoveryDiagram) from the
shipped paper scenario, simulates it for one second, and writes its block
diagram beside this script as ``recovery_system.svg`` (Graphviz, from the
diagram's own GetGraphvizString).
Run: ``.venv/bin/python diagrams/recovery_system.py [--output DIR]``.
"""

from pathlib import Path

from _script import run_diagram_script

from recovery_drake.model.state import QuadrotorState
from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.diagrams import MakeRecoveryDiagram
from recovery_drake.systems.names import RECOVERY_DIAGRAM
from recovery_drake.systems.simulator import MakeSimulator

NAME = RECOVERY_DIAGRAM
HERE = Path(__file__).resolve().parent


def make_diagram():
    """The diagram this script draws."""
    return MakeRecoveryDiagram(LoadScenario(scenario_name="paper"))


def simulate(diagram, duration_s: float = 1.0) -> str:
    """Simulates the diagram briefly; returns a one-line account."""
    scenario = LoadScenario(scenario_name="paper")
    simulator = MakeSimulator(diagram, scenario)
    simulator.AdvanceTo(duration_s)
    context = simulator.get_context()
    x = QuadrotorState(diagram.GetOutputPort("quadrotor_state").Eval(context))
    return f"simulated {duration_s} s: quadrotor at ({x.x:.3f}, {x.y:.3f}, {x.z:.3f}) m in N"


def main(argv=None) -> None:
    run_diagram_script(NAME, make_diagram, simulate, __doc__.splitlines()[0], HERE, argv)


if __name__ == "__main__":
    main()
