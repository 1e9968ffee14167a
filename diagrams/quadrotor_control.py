"""The quadrotor with its cascade controller alone (eqs 10, 13-15).

Builds ``quadrotor_control`` (systems/diagrams.py MakeQuadrotorControlDiagram)
from the shipped paper scenario, flies it from the paper's start towards the
rally point for five seconds, and writes its block diagram beside this script
as ``quadrotor_control.svg`` (Graphviz, from the diagram's GetGraphvizString).
Run: ``.venv/bin/python diagrams/quadrotor_control.py [--output DIR]``.
"""

from pathlib import Path

import numpy as np
from _script import run_diagram_script
from pydrake.systems.analysis import Simulator

from recovery_drake.model.state import POSITION
from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.diagrams import MakeQuadrotorControlDiagram
from recovery_drake.systems.names import QUADROTOR_CONTROL_DIAGRAM

NAME = QUADROTOR_CONTROL_DIAGRAM
HERE = Path(__file__).resolve().parent


def make_diagram():
    """The diagram this script draws."""
    return MakeQuadrotorControlDiagram(LoadScenario(scenario_name="paper"))


def simulate(diagram, duration_s: float = 5.0) -> str:
    """Simulates the diagram briefly; returns a one-line account."""
    scenario = LoadScenario(scenario_name="paper")
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration_s)
    x = diagram.GetOutputPort("quadrotor_state").Eval(simulator.get_context())
    error = np.linalg.norm(x[POSITION] - np.array(scenario.rally_point_m))
    return f"simulated {duration_s} s: quadrotor {error:.3f} m from the rally point"


def main(argv=None) -> None:
    run_diagram_script(NAME, make_diagram, simulate, __doc__.splitlines()[0], HERE, argv)


if __name__ == "__main__":
    main()
