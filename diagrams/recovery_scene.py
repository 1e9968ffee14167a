"""The recovery system with its SceneGraph, as Meshcat draws it.

Builds ``recovery_system`` with ``scene_graph=True``
(systems/diagrams.py MakeRecoveryDiagram): the same dynamics plus a SceneGraph
holding the arm's URDF visuals and capture sphere (through the plant), the
quadrotor (QuadrotorGeometry) and the carrier underside and rally point
(scene.py).  Simulates it for one second with a MeshcatVisualizer on
localhost (visualization.AddRecoveryVisualizer), and writes the block diagram beside
this script as ``recovery_scene.svg`` (Graphviz, from GetGraphvizString).
Run: ``.venv/bin/python diagrams/recovery_scene.py [--output DIR]``.
"""

import logging
from pathlib import Path

from _script import run_diagram_script
from pydrake.systems.framework import DiagramBuilder

from recovery_drake.model.state import QuadrotorState
from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.diagrams import (
    QUERY_OBJECT_OUTPUT,
    MakeRecoveryDiagram,
)
from recovery_drake.systems.names import RECOVERY_SCENE_DIAGRAM
from recovery_drake.systems.simulator import MakeSimulator
from recovery_drake.visualization.meshcat import (
    AddRecoveryVisualizer,
    MakeMeshcat,
    PrepareMeshcatScene,
    visualizer_publish_period,
)

NAME = RECOVERY_SCENE_DIAGRAM
HERE = Path(__file__).resolve().parent


def make_diagram():
    """The diagram this script draws."""
    return MakeRecoveryDiagram(LoadScenario(scenario_name="paper"), scene_graph=True)


def simulate(diagram, duration_s: float = 1.0) -> str:
    """Simulates the diagram briefly, drawn in Meshcat; returns a one-line account."""
    scenario = LoadScenario(scenario_name="paper")
    builder = DiagramBuilder()
    recovery = builder.AddSystem(diagram)
    logging.getLogger("drake").setLevel(logging.WARNING)
    meshcat = MakeMeshcat()
    PrepareMeshcatScene(meshcat, scenario)
    AddRecoveryVisualizer(
        builder,
        recovery.GetOutputPort(QUERY_OBJECT_OUTPUT),
        meshcat,
        visualizer_publish_period(scenario.log_period_s),
    )
    simulator = MakeSimulator(builder.Build(), scenario, recovery_diagram=diagram)
    simulator.AdvanceTo(duration_s)
    context = simulator.get_context()
    x = QuadrotorState(
        diagram.GetOutputPort("quadrotor_state").Eval(diagram.GetMyContextFromRoot(context))
    )
    return (
        f"simulated {duration_s} s, drawn in Meshcat at {meshcat.web_url()}: "
        f"quadrotor at ({x.x:.3f}, {x.y:.3f}, {x.z:.3f}) m in N"
    )


def main(argv=None) -> None:
    run_diagram_script(NAME, make_diagram, simulate, __doc__.splitlines()[0], HERE, argv)


if __name__ == "__main__":
    main()
