"""Meshcat for the recovery scene: a local server, the view, and a visualiser.

The geometry itself is registered by ``MakeRecoveryDiagram(scene_graph=True)``
(the arm's URDF visuals and the capture sphere through the plant,
QuadrotorGeometry, and scene.py's carrier underside and rally point); this
module adds the viewer.  A run records into Meshcat's animation
(simulation.run_scenario with ``meshcat=``), and ``Meshcat.StaticHtml()`` then
gives a self-contained page, with meshcat's JavaScript inline, that plays the
recording offline in a browser (outputs.write_animation_html).

Meshcat serves on this machine only (``localhost``): the viewer is for the
person at the keyboard, not the network.
"""

import math

import numpy as np
from pydrake.geometry import (
    Meshcat,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Role,
)
from pydrake.systems.framework import DiagramBuilder, OutputPort

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ARM_LINK_LENGTHS_M
from recovery_drake.scenario import Scenario

MESHCAT_HOST = "localhost"
VISUALIZER_NAME = "meshcat_visualizer"
# The longest frame period the animation should have (at least 30 frames/s).
MAX_FRAME_PERIOD_S = 1.0 / 30.0
# The view: a 45 deg vertical field of view (Meshcat's default is 75, which
# leaves the scene small), looking from east and south of the scene, a little
# above its centre but below the carrier, so the arm is seen hanging beneath
# the carrier's underside and the quadrotor climbing towards it.
CAMERA_FIELD_OF_VIEW_DEG = 45.0
_CAMERA_DIRECTION_W = np.array([1.0, -0.75, 0.12])
# The target lies this far from the arm's side of the scene towards the start.
_TARGET_FRACTION_TOWARDS_START = 0.42
_CAMERA_DISTANCE_PER_SPAN = 1.25
_MIN_CAMERA_DISTANCE_M = 2.5


def MakeMeshcat(port: int = None) -> Meshcat:
    """Starts a Meshcat server on localhost.

    Args:
        port: the TCP port; None takes the first free one from 7000 up.

    Returns:
        The Meshcat; ``web_url()`` is its address.

    Raises:
        RuntimeError: no port could be opened.
    """
    return Meshcat(MeshcatParams(host=MESHCAT_HOST, port=port))


def scene_points_in_world(scenario: Scenario) -> np.ndarray:
    """The points the view must hold, in W: arm base, shoulder, rally point, start.

    Returns:
        A (4, 3) array.
    """
    X_WA = frames.X_WA_from_mount(scenario.arm_mount.GetDeterministicValue())
    return np.array(
        [
            X_WA.translation(),
            X_WA.multiply(frames.p_AS(ARM_LINK_LENGTHS_M[0])),
            frames.p_WQ_from_p_NQ(scenario.rally_point_m),
            frames.p_WQ_from_p_NQ(scenario.quadrotor_initial_state.position_m),
        ]
    )


def camera_pose_in_world(scenario: Scenario) -> tuple:
    """Returns (p_WCamera, p_WTarget) that frame the scenario's scene.

    The target sits between the arm's side of the scene (the mean of the arm
    base, the shoulder and the rally point) and the quadrotor's start, nearer
    the arm, where the quadrotor spends most of the run; the camera stands
    back along _CAMERA_DIRECTION_W in proportion to the scene's span.
    """
    base, shoulder, rally, start = scene_points_in_world(scenario)
    arm_side = (base + shoulder + rally) / 3.0
    target = arm_side + _TARGET_FRACTION_TOWARDS_START * (start - arm_side)
    points = (base, shoulder, rally, start)
    span = max(np.linalg.norm(a - b) for a in points for b in points)
    distance = max(_CAMERA_DISTANCE_PER_SPAN * span, _MIN_CAMERA_DISTANCE_M)
    direction = _CAMERA_DIRECTION_W / np.linalg.norm(_CAMERA_DIRECTION_W)
    return target + distance * direction, target


def PrepareMeshcatScene(meshcat: Meshcat, scenario: Scenario) -> None:
    """Sets the camera to frame the scene and hides the ground grid and axes.

    Meshcat's grid lies on z_W = 0, which here is the carrier, not the
    ground; drawn, it would read as a floor under the arm.
    """
    meshcat.SetCamera(Meshcat.PerspectiveCamera(fov=CAMERA_FIELD_OF_VIEW_DEG))
    camera, target = camera_pose_in_world(scenario)
    meshcat.SetCameraPose(camera, target)
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)


def visualizer_publish_period(log_period_s: float) -> float:
    """The visualiser's period: the smallest multiple of the log period that
    gives at least 1 / MAX_FRAME_PERIOD_S frames per second (the log period
    itself if it is longer).

    Publishing on the logger's own sample times adds no step boundary for the
    error-controlled integrator, so a drawn run logs exactly the trajectory
    of an undrawn one (tests/test_visualization.py checks it).  Meshcat's
    default, 1/64 s, would shift the steps and the logged values by ~1e-5 m.
    """
    multiple = max(1, math.floor(MAX_FRAME_PERIOD_S / log_period_s + 1e-9))
    return multiple * log_period_s


def AddRecoveryVisualizer(
    builder: DiagramBuilder,
    query_object_port: OutputPort,
    meshcat: Meshcat,
    publish_period_s: float,
) -> MeshcatVisualizer:
    """Adds a MeshcatVisualizer named ``meshcat_visualizer`` on a query port.

    It draws the illustration role every ``publish_period_s``, which is also
    the frame period of its recordings.

    Returns:
        The visualiser (StartRecording / StopRecording / PublishRecording).
    """
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder,
        query_object_port,
        meshcat,
        MeshcatVisualizerParams(publish_period=publish_period_s, role=Role.kIllustration),
    )
    visualizer.set_name(VISUALIZER_NAME)
    return visualizer
