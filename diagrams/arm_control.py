"""The arm with its IK planner and PD + gravity controller alone (Fig. 3, eq 11).

Builds ``arm_control`` (systems/diagrams.py MakeArmControlDiagram) from the
shipped paper scenario, holds its ``quadrotor_state`` input at a hover on the
rally point, lets the arm reach for it for five seconds, and writes its block
diagram beside this script as ``arm_control.svg`` (Graphviz, from the
diagram's GetGraphvizString).
Run: ``.venv/bin/python diagrams/arm_control.py [--output DIR]``.
"""

from pathlib import Path

import numpy as np
from _script import run_diagram_script
from pydrake.systems.analysis import Simulator

from recovery_drake.model.arm_kinematics import ArmKinematics
from recovery_drake.model.frames import ArmMount
from recovery_drake.model.state import JOINT_ANGLES, POSITION, QuadrotorState
from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.diagrams import MakeArmControlDiagram
from recovery_drake.systems.names import ARM_CONTROL_DIAGRAM

NAME = ARM_CONTROL_DIAGRAM
HERE = Path(__file__).resolve().parent


def make_diagram():
    """The diagram this script draws."""
    return MakeArmControlDiagram(LoadScenario(scenario_name="paper"))


def simulate(diagram, duration_s: float = 5.0) -> str:
    """Simulates the diagram briefly; returns a one-line account."""
    scenario = LoadScenario(scenario_name="paper")
    hover = QuadrotorState.Zero()
    hover[POSITION] = scenario.rally_point_m
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    context.SetAccuracy(scenario.simulator_config.accuracy)
    diagram.GetInputPort("quadrotor_state").FixValue(context, np.array(hover[:], dtype=float))
    simulator.AdvanceTo(duration_s)
    q = diagram.GetOutputPort("arm_state").Eval(context)[JOINT_ANGLES]
    p_NT = ArmMount(scenario.arm_mount.GetDeterministicValue()).p_NQ(ArmKinematics().forward(q))
    error = np.linalg.norm(p_NT - np.array(hover[POSITION], dtype=float))
    return f"simulated {duration_s} s: arm tip {error * 1000:.3f} mm from the hovering quadrotor"


def main(argv=None) -> None:
    run_diagram_script(NAME, make_diagram, simulate, __doc__.splitlines()[0], HERE, argv)


if __name__ == "__main__":
    main()
