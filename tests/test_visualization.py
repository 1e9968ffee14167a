"""The 3-D scene: quadrotor geometry, the scene-graph diagram, Meshcat recording."""

import base64
import dataclasses
import re

import numpy as np
import pytest
from pydrake.geometry import Cylinder, Role, SceneGraph
from pydrake.systems.framework import DiagramBuilder

from recovery_drake.model import frames
from recovery_drake.report.summary import summarize
from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.diagrams import (
    QUERY_OBJECT_OUTPUT,
    MakeRecoveryDiagram,
    SetInitialConditions,
)
from recovery_drake.systems.simulation import run_scenario
from recovery_drake.visualization.meshcat import (
    CAMERA_ASPECT_RATIO,
    CAMERA_FIELD_OF_VIEW_DEG,
    CAMERA_FILL_FRACTION,
    MakeMeshcat,
    PrepareMeshcatScene,
    camera_pose_in_world,
    quadrotor_drawing_radius,
    scene_points_in_world,
    visualizer_publish_period,
)
from recovery_drake.visualization.quadrotor_geometry import (
    QUADROTOR_FRAME_NAME,
    QuadrotorGeometry,
    X_WB_from_state,
    quadrotor_shapes,
)
from recovery_drake.visualization.scene import (
    CAPTURE_SPHERE_GEOMETRY_NAME,
    CARRIER_GEOMETRY_NAME,
    CARRIER_PLATE_SIZE_M,
    RALLY_POINT_GEOMETRY_NAME,
)

# ---- the quadrotor's geometry ------------------------------------------------


def test_quadrotor_has_four_arms_of_length_l_and_four_rotors():
    shapes = {name: (X_BG, shape) for name, X_BG, shape, _ in quadrotor_shapes(0.4)}
    arms = [shapes[f"arm_{i}"] for i in range(4)]
    rotors = [shapes[f"rotor_{i}"] for i in range(4)]
    assert len(shapes) == 9 and "body" in shapes
    directions = []
    for X_BG, shape in arms:
        assert isinstance(shape, Cylinder) and shape.length() == pytest.approx(0.4)
        # The arm runs from the centre of mass to the rotor: centred at l/2
        # along its own axis (the cylinder's z), which lies in the xy plane.
        axis = X_BG.rotation().matrix()[:, 2]
        np.testing.assert_allclose(X_BG.translation(), 0.2 * axis, atol=1e-12)
        assert abs(axis[2]) < 1e-12
        directions.append(axis)
    np.testing.assert_allclose(np.sum(directions, axis=0), 0.0, atol=1e-12)
    for X_BG, _ in rotors:
        assert np.hypot(*X_BG.translation()[:2]) == pytest.approx(0.4)
        assert X_BG.translation()[2] < 0  # above the arms: z_B points down


def _quadrotor_geometry():
    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph())
    source = builder.AddSystem(QuadrotorGeometry(scene_graph, arm_length_m=0.4))
    return scene_graph, source


def test_quadrotor_geometry_registers_one_frame_of_illustration_shapes():
    scene_graph, source = _quadrotor_geometry()
    inspector = scene_graph.model_inspector()
    assert inspector.GetName(source.frame_id) == QUADROTOR_FRAME_NAME
    assert inspector.NumFramesForSource(source.source_id) == 1
    assert len(source.geometry_ids) == 9
    for geometry_id in source.geometry_ids:
        assert inspector.GetFrameId(geometry_id) == source.frame_id
        assert inspector.GetIllustrationProperties(geometry_id) is not None
        assert inspector.GetProximityProperties(geometry_id) is None
    assert source.get_quadrotor_state_input_port().get_name() == "quadrotor_state"
    assert source.get_geometry_pose_output_port().get_name() == "geometry_pose"
    with pytest.raises(ValueError, match="arm_length_m"):
        QuadrotorGeometry(SceneGraph(), arm_length_m=0.0)


@pytest.mark.parametrize(
    "psi, front_W",
    [(0.0, [0.0, 1.0, 0.0]), (0.5 * np.pi, [1.0, 0.0, 0.0])],
    ids=["facing_north", "facing_east"],
)
def test_quadrotor_pose_is_the_ned_state_in_enu(psi, front_W):
    """At hover, N's (1, 2, 3) is W's (2, 1, -3); heading psi turns the nose."""
    _, source = _quadrotor_geometry()
    context = source.CreateDefaultContext()
    x = np.zeros(12)
    x[2] = psi
    x[6:9] = [1.0, 2.0, 3.0]
    source.get_quadrotor_state_input_port().FixValue(context, x)
    poses = source.get_geometry_pose_output_port().Eval(context)
    X_WB = poses.value(source.frame_id)
    np.testing.assert_allclose(X_WB.translation(), [2.0, 1.0, -3.0], atol=1e-12)
    # The body's x axis (forward) points along front_W, its z axis (down) to -z_W.
    np.testing.assert_allclose(X_WB.rotation().matrix()[:, 0], front_W, atol=1e-12)
    np.testing.assert_allclose(X_WB.rotation().matrix()[:, 2], [0, 0, -1], atol=1e-12)


def test_tilted_pose_matches_frames_module():
    x = np.array([0.5, 0.5, 0.2, 0, 0, 0, 2.657, 2.0, 3.0, 0, 0, 0])
    X_WB = X_WB_from_state(x)
    R_WB = frames.R_WN.matrix() @ frames.R_NB_from_euler(0.5, 0.5, 0.2).matrix()
    np.testing.assert_allclose(X_WB.rotation().matrix(), R_WB, atol=1e-12)
    np.testing.assert_allclose(X_WB.translation(), frames.p_WQ_from_p_NQ(x[6:9]))


# ---- the recovery diagram with its SceneGraph ---------------------------------


@pytest.fixture(scope="module")
def drawn_diagram(paper_scenario):
    return MakeRecoveryDiagram(paper_scenario, scene_graph=True)


def test_default_diagram_holds_no_geometry(paper_scenario):
    diagram = MakeRecoveryDiagram(paper_scenario)
    assert not diagram.HasSubsystemNamed("scene_graph")
    assert not diagram.HasSubsystemNamed("quadrotor_geometry")
    assert not diagram.HasOutputPort(QUERY_OBJECT_OUTPUT)


def test_drawn_diagram_adds_a_scene_graph_to_the_same_system(drawn_diagram, paper_scenario):
    plain = MakeRecoveryDiagram(paper_scenario)
    for i in range(plain.num_output_ports()):
        assert drawn_diagram.HasOutputPort(plain.get_output_port(i).get_name())
    names = {system.get_name() for system in drawn_diagram.GetSystems()}
    assert names == {system.get_name() for system in plain.GetSystems()} | {
        "scene_graph",
        "quadrotor_geometry",
    }
    assert drawn_diagram.HasOutputPort(QUERY_OBJECT_OUTPUT)


def _world_poses(diagram, context):
    """(name, X_WG) of every illustration geometry (URDF visuals share names)."""
    query = diagram.GetOutputPort(QUERY_OBJECT_OUTPUT).Eval(context)
    inspector = query.inspector()
    return [
        (inspector.GetName(geometry_id), query.GetPoseInWorld(geometry_id))
        for geometry_id in inspector.GetAllGeometryIds(Role.kIllustration)
    ]


def test_scene_geometry_sits_in_the_right_frames(drawn_diagram, paper_scenario):
    context = drawn_diagram.CreateDefaultContext()
    SetInitialConditions(drawn_diagram, context, paper_scenario)
    plant = drawn_diagram.GetSubsystemByName("arm_plant")
    plant.SetPositions(drawn_diagram.GetMutableSubsystemContext(plant, context), [0.3, 0.6, 0.9])
    named = _world_poses(drawn_diagram, context)
    # Every part of the picture is there: base, three links and capture sphere
    # of the arm, nine quadrotor shapes, the carrier and the rally point.
    assert sum(name.startswith("recovery_arm::") for name, _ in named) == 5
    assert sum(name.startswith("quadrotor_") for name, _ in named) == 9
    assert len(named) == 5 + 9 + 2
    poses = dict(named)
    # The rally point, given in N, drawn in W.
    np.testing.assert_allclose(
        poses[RALLY_POINT_GEOMETRY_NAME].translation(),
        frames.p_WQ_from_p_NQ(paper_scenario.rally_point_m),
    )
    # The carrier plate lies above the hanging arm (z_W up), at its base.
    plate = poses[CARRIER_GEOMETRY_NAME].translation()
    assert plate[2] - 0.5 * CARRIER_PLATE_SIZE_M[2] >= 0.0
    np.testing.assert_allclose(plate[:2], [0.0, 0.0])
    # The capture sphere follows the tip: where the capture monitor says it is.
    (sphere,) = [name for name in poses if name.endswith(CAPTURE_SPHERE_GEOMETRY_NAME)]
    p_NT = drawn_diagram.GetOutputPort("tip_position").Eval(context)
    np.testing.assert_allclose(poses[sphere].translation(), frames.p_WQ_from_p_NQ(p_NT), atol=1e-12)
    # The quadrotor body at its start, 3 m below the carrier.
    np.testing.assert_allclose(poses["quadrotor_body"].translation(), [2.0, 2.657, -3.0])


def test_drawing_adds_no_contact_between_links(drawn_diagram, paper_scenario):
    """Folded so that link 3 passes through link 1, the arm feels no contact."""
    context = drawn_diagram.CreateDefaultContext()
    plant = drawn_diagram.GetSubsystemByName("arm_plant")
    plant_context = drawn_diagram.GetMutableSubsystemContext(plant, context)
    plant.SetPositions(plant_context, [0.0, -0.5 * np.pi, np.pi - 0.05])
    contact = plant.get_contact_results_output_port().Eval(plant_context)
    assert contact.num_point_pair_contacts() == 0
    query = drawn_diagram.GetOutputPort(QUERY_OBJECT_OUTPUT).Eval(context)
    assert len(query.ComputePointPairPenetration()) == 0


# ---- Meshcat --------------------------------------------------------------------


@pytest.mark.parametrize(
    "log_period, expected", [(0.01, 0.03), (0.001, 0.033), (0.02, 0.02), (0.1, 0.1)]
)
def test_visualizer_publishes_on_logger_samples(log_period, expected):
    period = visualizer_publish_period(log_period)
    assert period == pytest.approx(expected)
    multiple = period / log_period
    assert multiple == pytest.approx(round(multiple))
    assert period <= max(1.0 / 30.0, log_period) + 1e-12


def _view_coordinates(points, camera, target, aspect_ratio):
    """Where points appear: (x, y) with the view's edges at +-1, and their depth."""
    forward = (target - camera) / np.linalg.norm(target - camera)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    half_height = np.tan(np.radians(CAMERA_FIELD_OF_VIEW_DEG) / 2)
    v = np.asarray(points) - camera
    depth = v @ forward
    return v @ right / depth / (half_height * aspect_ratio), v @ up / depth / half_height, depth


_TALLER_SCENARIO = """
quadrotor_initial_state: {position_m: [-1.0, 1.5, 4.0]}
rally_point_m: [0.2, -0.6, 0.7]
arm_initial_positions_rad: [0.5, -0.3, 0.4]
"""


@pytest.mark.parametrize("aspect_ratio", [CAMERA_ASPECT_RATIO, 1.0, 2.0])
@pytest.mark.parametrize("scenario_data", [None, _TALLER_SCENARIO], ids=["paper", "other"])
def test_scene_fills_the_view_with_a_margin(scenario_data, aspect_ratio):
    """The scene's points fill the binding dimension to the margin, centred."""
    scenario = LoadScenario(scenario_name="paper", data=scenario_data)
    camera, target = camera_pose_in_world(scenario, aspect_ratio=aspect_ratio)
    points = scene_points_in_world(scenario)
    x, y, depth = _view_coordinates(points, camera, target, aspect_ratio)
    assert camera[2] < 0.0  # below the carrier, looking at its underside
    assert np.all(depth > 0.5)
    edge = CAMERA_FILL_FRACTION + 1e-9
    assert np.all(np.abs(x) <= edge) and np.all(np.abs(y) <= edge)
    # One dimension is filled edge to edge (to the margin), the other centred.
    extents = [(coordinate.min(), coordinate.max()) for coordinate in (x, y)]
    assert max(high - low for low, high in extents) == pytest.approx(2 * CAMERA_FILL_FRACTION)
    for low, high in extents:
        assert abs(low + high) < 0.1
    # The target is on the view's axis, among the scene's points.
    assert np.linalg.norm(target - points.mean(axis=0)) < np.ptp(points, axis=0).max()


def test_paper_scene_spans_most_of_the_view(paper_scenario):
    """The paper's scene covers most of both dimensions of a 16:10 view."""
    camera, target = camera_pose_in_world(paper_scenario)
    x, y, _ = _view_coordinates(
        scene_points_in_world(paper_scenario), camera, target, CAMERA_ASPECT_RATIO
    )
    assert np.ptp(x) / 2 > 0.6 and np.ptp(y) / 2 > 0.85


def test_scene_points_hold_the_carrier_arm_and_quadrotor(paper_scenario):
    points = scene_points_in_world(paper_scenario)
    assert points.shape == (8 + 3 + 12, 3)
    radius = quadrotor_drawing_radius(paper_scenario.quadrotor.arm_length_m)
    # The rotor discs' rim: l = 0.4 m out, plus the disc's 0.11 m radius.
    assert radius == pytest.approx(0.4 + 0.11, abs=0.01)
    start = frames.p_WQ_from_p_NQ(paper_scenario.quadrotor_initial_state.position_m)
    distances = np.linalg.norm(points - start, axis=1)
    assert np.sum(np.isclose(distances, radius)) == 6
    # The plate's corners: 2.4 m apart along its length.
    assert np.ptp(points[:8], axis=0).max() == pytest.approx(CARRIER_PLATE_SIZE_M[0])


@pytest.fixture(scope="module")
def drawn_run(paper_scenario):
    meshcat = MakeMeshcat()
    result = run_scenario(paper_scenario, meshcat=meshcat)
    return result, meshcat


def test_drawing_a_run_does_not_change_it(drawn_run, paper_run):
    result, _ = drawn_run
    assert result.diagram.HasSubsystemNamed("meshcat_visualizer")
    np.testing.assert_allclose(
        result.trajectory_table(), paper_run.trajectory_table(), rtol=0, atol=1e-9
    )
    assert summarize(result) == summarize(paper_run)


def _commands(html: str) -> list:
    """The msgpack commands a static Meshcat page replays, as raw bytes."""
    payloads = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [base64.b64decode(payload) for payload in payloads]


def test_static_html_holds_the_recording(drawn_run, paper_scenario):
    _, meshcat = drawn_run
    html = meshcat.StaticHtml()
    commands = _commands(html)
    animations = [c for c in commands if b"set_animation" in c]
    assert len(animations) == 1
    animation = animations[0]
    # Every moving frame is animated: the quadrotor and the arm's links.
    paths = set(re.findall(rb"/drake/visualizer/[A-Za-z0-9_/]+", animation))
    assert {b"/drake/visualizer/quadrotor_body", b"/drake/visualizer/recovery_arm/link3"} <= paths
    # Self-contained: no script or style fetched from anywhere.
    assert not re.search(r"<script[^>]+src=", html)
    assert "https://" not in html.split("<script", 1)[0]
    # An empty Meshcat's page has no animation.
    empty = MakeMeshcat()
    PrepareMeshcatScene(empty, paper_scenario)
    assert not any(b"set_animation" in c for c in _commands(empty.StaticHtml()))


def test_the_animation_draws_the_wind_as_an_arrow_on_the_quadrotor(drawn_run):
    """With the air model the recording animates /wind: placed on the quadrotor,
    along the air's velocity, 0.1 m long per m/s; still air draws none."""
    from recovery_drake.model.frames import R_WN, p_WQ_from_p_NQ
    from recovery_drake.model.state import POSITION
    from recovery_drake.visualization.meshcat import (
        WIND_ARROW_M_PER_M_PER_S,
        AddWindArrow,
    )

    _, paper_meshcat = drawn_run
    paper_animation = [c for c in _commands(paper_meshcat.StaticHtml()) if b"set_animation" in c]
    assert b"/wind" not in paper_animation[0]
    # The realistic air (its turbulence included), without the gust met at 4 s.
    realistic = LoadScenario(scenario_name="realistic")
    scenario = dataclasses.replace(
        LoadScenario(scenario_name="paper"), air=dataclasses.replace(realistic.air, gusts=[])
    )
    meshcat = MakeMeshcat()
    result = run_scenario(scenario, 1.0, meshcat=meshcat)
    (animation,) = [c for c in _commands(meshcat.StaticHtml()) if b"set_animation" in c]
    assert b"/wind/pose" in animation and b"/wind/pose/length" in animation
    # The arrow's pose and length, as AddWindArrow sets them, frame by frame:
    # recorded into a recording of our own, checked against the log.
    recorded = []

    class Recording:
        def frame(self, time):
            return time

        def SetProperty(self, frame, path, name, value):
            if name == "scale":
                recorded.append(("length", frame, value[2]))

        def SetTransform(self, frame, path, X):
            if path.endswith("/pose"):
                recorded.append(("pose", frame, X))

    v_air = result.signals["air_velocity"]
    AddWindArrow(
        MakeMeshcat(), Recording(), result.times, result.quadrotor_state[:, POSITION], v_air, 0.03
    )
    lengths = [(t, value) for kind, t, value in recorded if kind == "length"]
    poses = [(t, X) for kind, t, X in recorded if kind == "pose"]
    assert len(lengths) == len(poses) == len(result.times[::3])
    for (t, length), (_, X), k in zip(lengths, poses, range(0, len(result.times), 3), strict=True):
        assert t == result.times[k]
        assert length == pytest.approx(np.linalg.norm(v_air[k]) * WIND_ARROW_M_PER_M_PER_S)
        v_W = R_WN.matrix() @ v_air[k]
        np.testing.assert_allclose(X.rotation().col(2), v_W / np.linalg.norm(v_W), atol=1e-12)
        np.testing.assert_allclose(
            X.translation(), p_WQ_from_p_NQ(result.quadrotor_state[k, POSITION]), atol=1e-12
        )


def test_the_animation_draws_the_gripper_open_closed_and_lost_with_its_spring():
    from recovery_drake.model.frames import p_WQ_from_p_NQ
    from recovery_drake.visualization.meshcat import GRASP_PATH, AddGraspMarkers

    times = np.arange(0.0, 1.0, 0.01)
    p_NT = np.column_stack([times, np.zeros_like(times), np.full_like(times, 0.5)])
    p_NQ = p_NT + [0.0, 0.03, 0.04]  # 5 cm from the tip
    recorded = {}

    class Recording:
        def frame(self, time):
            return time

        def SetProperty(self, frame, path, name, value):
            recorded[(frame, path, name)] = value

        def SetTransform(self, frame, path, X):
            recorded[(frame, path, "X")] = X

    AddGraspMarkers(MakeMeshcat(), Recording(), times, p_NT, p_NQ, 0.05, 0.3, 0.7, 0.02)
    frames_drawn = sorted({key[0] for key in recorded})
    np.testing.assert_allclose(frames_drawn, times[::2])
    for k in range(0, times.size, 2):
        t = times[k]
        expected = "open" if t < 0.3 else "closed" if t < 0.7 else "lost"
        for state in ("open", "closed", "lost"):
            assert recorded[(t, f"{GRASP_PATH}/{state}", "visible")] == (state == expected)
            np.testing.assert_allclose(
                recorded[(t, f"{GRASP_PATH}/{state}", "X")].translation(),
                p_WQ_from_p_NQ(p_NT[k]),
                atol=1e-12,
            )
        spring = recorded[(t, f"{GRASP_PATH}/spring", "visible")]
        assert spring == (expected == "closed")
        if spring:
            assert recorded[(t, f"{GRASP_PATH}/spring/length", "scale")][2] == pytest.approx(0.05)
            X = recorded[(t, f"{GRASP_PATH}/spring", "X")]
            direction = p_WQ_from_p_NQ(p_NQ[k]) - p_WQ_from_p_NQ(p_NT[k])
            np.testing.assert_allclose(X.rotation().col(2), direction / 0.05, atol=1e-12)


def test_a_run_with_a_gripper_records_it_into_the_animation():
    meshcat = MakeMeshcat()
    run_scenario(
        LoadScenario(scenario_name="paper", data="grasp: {model: spring_damper}\n"),
        5.5,
        meshcat=meshcat,
    )
    (animation,) = [c for c in _commands(meshcat.StaticHtml()) if b"set_animation" in c]
    assert b"/gripper/closed" in animation and b"/gripper/spring" in animation
