"""Meshcat for the recovery scene: a local server, the view, and a visualiser.

The geometry itself is registered by ``MakeRecoveryDiagram(scene_graph=True)``
(the arm's URDF visuals and the capture sphere through the plant,
QuadrotorGeometry, and scene.py's carrier underside and rally point); this
module adds the viewer.  A run records into Meshcat's animation
(simulation.run_scenario with ``meshcat=``), and ``Meshcat.StaticHtml()`` then
gives a self-contained page, with meshcat's JavaScript inline, that plays the
recording offline in a browser (report/files.write_animation_html).

Meshcat serves on this machine only (``localhost``): the viewer is for the
person at the keyboard, not the network.
"""

import math

import numpy as np
from pydrake.geometry import (
    Box,
    Cylinder,
    Meshcat,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
    Sphere,
    SurfaceTriangle,
    TriangleSurfaceMesh,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder, OutputPort

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ArmKinematics
from recovery_drake.scenario import Scenario
from recovery_drake.visualization.quadrotor_geometry import quadrotor_shapes
from recovery_drake.visualization.scene import CARRIER_PLATE_SIZE_M, X_A_carrier

MESHCAT_HOST = "localhost"
VISUALIZER_NAME = "meshcat_visualizer"
# The longest frame period the animation should have (at least 30 frames/s).
MAX_FRAME_PERIOD_S = 1.0 / 30.0
# The view: a 45 deg vertical field of view (Meshcat's default is 75, which
# leaves the scene small) in a 16:10 window (a laptop's screen, and the
# 1280 x 800 of tools/screenshot.py); the scene fills 90% of the binding
# dimension, leaving a 5% margin on each side.
CAMERA_FIELD_OF_VIEW_DEG = 45.0
CAMERA_ASPECT_RATIO = 1.6
CAMERA_FILL_FRACTION = 0.9
# The direction from the scene to the camera: from just south of west
# (azimuth 190 deg from east, counter-clockwise), 4 deg above level.  The
# carrier's long side (along north) then spans the view's width; the
# quadrotor's start (north-east of the arm, 3 m below the carrier) lies beyond
# the arm, so its climb runs from the lower left up to the arm; the arm's
# links are seen a little from below and obliquely to the plane they fold in,
# so the elbow shows and the links do not hide the rally point.
CAMERA_AZIMUTH_DEG = 190.0
CAMERA_ELEVATION_DEG = 4.0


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
    """The points the view must hold, in W.

    The carrier plate's eight corners; the arm's base, shoulder and tip at its
    initial joint angles; and, about the quadrotor's start and the rally point,
    the six points one drawing radius (the rotor discs' rim) away along W's
    axes.  The arm moves within the hull of these during a run; the quadrotor
    leaves it only by its overshoot.

    Returns:
        An (n, 3) array.
    """
    X_WA = frames.X_WA_from_mount(scenario.arm_mount.GetDeterministicValue())
    half_size = 0.5 * np.asarray(CARRIER_PLATE_SIZE_M)
    X_WCarrier = X_WA.multiply(X_A_carrier())
    corners = [
        X_WCarrier.multiply(half_size * np.array([sx, sy, sz]))
        for sx in (-1, 1)
        for sy in (-1, 1)
        for sz in (-1, 1)
    ]
    kinematics = ArmKinematics()
    arm = [
        X_WA.translation(),
        X_WA.multiply(kinematics.p_AS()),
        X_WA.multiply(kinematics.forward(np.asarray(scenario.arm_initial_positions_rad))),
    ]
    radius = quadrotor_drawing_radius(scenario.quadrotor.arm_length_m)
    offsets = radius * np.vstack([np.eye(3), -np.eye(3)])
    quadrotor = [
        frames.p_WQ_from_p_NQ(p_NQ) + offset
        for p_NQ in (scenario.quadrotor_initial_state.position_m, scenario.rally_point_m)
        for offset in offsets
    ]
    return np.array(corners + arm + quadrotor)


def quadrotor_drawing_radius(arm_length_m: float) -> float:
    """The radius of the ball about the quadrotor's centre that holds its drawing.

    Each of quadrotor_shapes' shapes lies within its centre's distance plus
    the shape's own bounding radius (for the rotor discs, their rim).
    """
    radius = 0.0
    for _, X_BG, shape, _ in quadrotor_shapes(arm_length_m):
        if isinstance(shape, Box):
            extent = 0.5 * np.linalg.norm([shape.width(), shape.depth(), shape.height()])
        elif isinstance(shape, Cylinder):
            extent = np.hypot(shape.radius(), 0.5 * shape.length())
        elif isinstance(shape, Sphere):
            extent = shape.radius()
        else:
            raise TypeError(f"no bounding radius for a {type(shape).__name__}")
        radius = max(radius, np.linalg.norm(X_BG.translation()) + extent)
    return float(radius)


def camera_axes_in_world() -> tuple:
    """Returns (forward, right, up), the camera's unit axes in W.

    Meshcat keeps the camera's up in the vertical plane of its view direction
    (z_W up), so right = forward x z_W and up = right x forward.
    """
    azimuth, elevation = np.radians(CAMERA_AZIMUTH_DEG), np.radians(CAMERA_ELEVATION_DEG)
    towards_camera = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    forward = -towards_camera
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return forward, right, np.cross(right, forward)


def camera_pose_in_world(scenario: Scenario, *, aspect_ratio: float = CAMERA_ASPECT_RATIO) -> tuple:
    """Returns (p_WCamera, p_WTarget): the view that the scene fills.

    The camera looks along camera_axes_in_world's forward f, and stands as
    close to the scene as it can while every scene_points_in_world point
    stays within CAMERA_FILL_FRACTION of the view's half-width w and
    half-height h (as tangents of the half-angles), centred between them.
    A point p is inside those bounds, seen from c, when for each of the four
    normals n = +-r - w f and n = +-u - h f, ``(p - c) . n <= 0``: half-spaces
    linear in c, ``c . n >= beta = max over p of p . n``.  Writing
    ``c = a r + b u + d f``, the right and left bounds (``beta_+`` for
    ``+r - w f``, ``beta_-`` for ``-r - w f``) give
    ``d <= -(beta_+ + beta_-) / (2 w)``, reached with
    ``a = (beta_+ - beta_-) / 2`` (both bounds touched, equal margins), and the
    upper and lower ones the same in b and h.  The camera takes the smaller d,
    so the binding dimension is filled and the other one centred.  The target, on the view's axis at
    the depth of the points' centroid, is where Meshcat's orbit turns.

    Args:
        scenario: where the arm, its carrier, the rally point and the
            quadrotor's start are.
        aspect_ratio: the window's width over its height.

    Returns:
        Two 3-vectors in W.
    """
    forward, right, up = camera_axes_in_world()
    points = scene_points_in_world(scenario)
    half_height = CAMERA_FILL_FRACTION * np.tan(np.radians(CAMERA_FIELD_OF_VIEW_DEG) / 2)
    half_width = aspect_ratio * half_height

    def bounds(axis, half_extent):
        beta_positive = np.max(points @ (axis - half_extent * forward))
        beta_negative = np.max(points @ (-axis - half_extent * forward))
        offset = 0.5 * (beta_positive - beta_negative)
        return offset, -(beta_positive + beta_negative) / (2 * half_extent)

    a, d_horizontal = bounds(right, half_width)
    b, d_vertical = bounds(up, half_height)
    camera = a * right + b * up + min(d_horizontal, d_vertical) * forward
    depth = (points.mean(axis=0) - camera) @ forward
    return camera, camera + depth * forward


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


# The wind arrow on the quadrotor: the air's velocity through N, drawn from
# the quadrotor's centre, WIND_ARROW_M_PER_M_PER_S metres long per m/s.
WIND_ARROW_PATH = "/wind"
WIND_ARROW_M_PER_M_PER_S = 0.1
WIND_ARROW_RGBA = Rgba(0.1, 0.45, 0.95, 0.9)
_WIND_SHAFT_RADIUS_M = 0.012
_WIND_HEAD_RADIUS_M = 0.035
_WIND_HEAD_LENGTH_M = 0.08


def _cone(radius: float, length: float, sides: int = 16) -> TriangleSurfaceMesh:
    """A cone along +z from its base at z = 0 to its tip at z = length."""
    angles = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    rim = [np.array([radius * np.cos(a), radius * np.sin(a), 0.0]) for a in angles]
    vertices = rim + [np.array([0.0, 0.0, length]), np.zeros(3)]
    tip, centre = sides, sides + 1
    triangles = []
    for i in range(sides):
        j = (i + 1) % sides
        triangles.append(SurfaceTriangle(i, j, tip))
        triangles.append(SurfaceTriangle(j, i, centre))
    return TriangleSurfaceMesh(triangles, vertices)


def AddWindArrow(meshcat: Meshcat, recording, times, p_NQ, v_air_N, frame_period_s: float):
    """Draws the air's velocity as an arrow on the quadrotor, frame by frame.

    Args:
        meshcat: the Meshcat the run was drawn in.
        recording: the visualiser's recording (get_mutable_recording()),
            before it is published.
        times, p_NQ, v_air_N: the logged times, quadrotor positions and air
            velocities through N (rows).
        frame_period_s: the recording's frame period (a multiple of the
            log period, visualizer_publish_period).
    """
    shaft = f"{WIND_ARROW_PATH}/pose/length/shaft"
    head = f"{WIND_ARROW_PATH}/pose/head"
    meshcat.SetObject(shaft, Cylinder(_WIND_SHAFT_RADIUS_M, 1.0), WIND_ARROW_RGBA)
    # The unit shaft spans z in [0, 1] of "length", whose scale stretches it.
    meshcat.SetTransform(shaft, RigidTransform([0.0, 0.0, 0.5]))
    meshcat.SetObject(head, _cone(_WIND_HEAD_RADIUS_M, _WIND_HEAD_LENGTH_M), WIND_ARROW_RGBA)
    times = np.asarray(times, dtype=float)
    step = max(1, round(frame_period_s / (times[1] - times[0]))) if times.size > 1 else 1
    R_WN = frames.R_WN.matrix()
    for k in range(0, times.size, step):
        frame = recording.frame(float(times[k]))
        v_W = R_WN @ np.asarray(v_air_N[k], dtype=float)
        speed = float(np.linalg.norm(v_W))
        visible = speed > 1e-6
        recording.SetProperty(frame, WIND_ARROW_PATH, "visible", visible)
        if not visible:
            continue
        length = speed * WIND_ARROW_M_PER_M_PER_S
        R_WA = RotationMatrix.MakeFromOneVector(v_W, 2)
        recording.SetTransform(
            frame,
            f"{WIND_ARROW_PATH}/pose",
            RigidTransform(R_WA, frames.p_WQ_from_p_NQ(p_NQ[k])),
        )
        recording.SetProperty(frame, f"{WIND_ARROW_PATH}/pose/length", "scale", [1.0, 1.0, length])
        recording.SetTransform(frame, head, RigidTransform([0.0, 0.0, length]))


# The gripper at the arm's tip: a sphere of the capture radius, open (grey)
# until the capture, closed (green) while it holds, red once the grasp broke;
# while closed, an orange line stands for the spring from the tip to the
# quadrotor's centre of mass.
GRASP_PATH = "/gripper"
GRASP_STATES = {
    "open": Rgba(0.6, 0.6, 0.6, 0.35),
    "closed": Rgba(0.1, 0.75, 0.2, 0.6),
    "lost": Rgba(0.9, 0.1, 0.1, 0.6),
}
GRASP_SPRING_RGBA = Rgba(1.0, 0.55, 0.0, 0.9)
_GRASP_SPRING_RADIUS_M = 0.006


def grasp_state(time: float, capture_time_s: float, lost_time_s: float) -> str:
    """The gripper's GRASP_STATES entry at a time (NaN event times: never)."""
    if time >= lost_time_s:
        return "lost"
    if time >= capture_time_s:
        return "closed"
    return "open"


def AddGraspMarkers(
    meshcat: Meshcat,
    recording,
    times,
    p_NT,
    p_NQ,
    capture_radius_m: float,
    capture_time_s: float,
    lost_time_s: float,
    frame_period_s: float,
):
    """Draws the gripper at the tip and, while it holds, its spring, frame by frame.

    Args:
        meshcat: the Meshcat the run was drawn in.
        recording: the visualiser's recording, before it is published.
        times, p_NT, p_NQ: the logged times, tip positions and quadrotor
            positions in N (rows).
        capture_radius_m: the sphere's radius.
        capture_time_s, lost_time_s: when the gripper closed and broke (NaN: never).
        frame_period_s: the recording's frame period (visualizer_publish_period).
    """
    for state, rgba in GRASP_STATES.items():
        meshcat.SetObject(f"{GRASP_PATH}/{state}", Sphere(capture_radius_m), rgba)
    spring = f"{GRASP_PATH}/spring"
    meshcat.SetObject(
        f"{spring}/length/line", Cylinder(_GRASP_SPRING_RADIUS_M, 1.0), GRASP_SPRING_RGBA
    )
    meshcat.SetTransform(f"{spring}/length/line", RigidTransform([0.0, 0.0, 0.5]))
    times = np.asarray(times, dtype=float)
    step = max(1, round(frame_period_s / (times[1] - times[0]))) if times.size > 1 else 1
    for k in range(0, times.size, step):
        frame = recording.frame(float(times[k]))
        state = grasp_state(float(times[k]), capture_time_s, lost_time_s)
        p_WT = frames.p_WQ_from_p_NQ(p_NT[k])
        for name in GRASP_STATES:
            recording.SetProperty(frame, f"{GRASP_PATH}/{name}", "visible", name == state)
            recording.SetTransform(frame, f"{GRASP_PATH}/{name}", RigidTransform(p_WT))
        p_TQ_W = frames.p_WQ_from_p_NQ(p_NQ[k]) - p_WT
        length = float(np.linalg.norm(p_TQ_W))
        visible = state == "closed" and length > 1e-6
        recording.SetProperty(frame, spring, "visible", visible)
        if visible:
            R_WS = RotationMatrix.MakeFromOneVector(p_TQ_W, 2)
            recording.SetTransform(frame, spring, RigidTransform(R_WS, p_WT))
            recording.SetProperty(frame, f"{spring}/length", "scale", [1.0, 1.0, length])
