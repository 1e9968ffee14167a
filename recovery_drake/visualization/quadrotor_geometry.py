"""The quadrotor's visual geometry: a SceneGraph source posed from its 12-state.

Like Drake's ``QuadrotorGeometry`` (drake/examples/quadrotor), but for the
paper's state, which lives in the carrier's NED frame N: the body pose in
Drake's world W is ``X_WB = X_WN X_NB`` with ``X_NB = (R_NB(phi, theta, psi),
p_NB = (x, y, z))`` (model/frames.py).  The shapes are primitives (box, cylinders),
so nothing needs to be downloaded.

This system is double-only on purpose: geometry is for looking at, and the
recovery diagram that has to convert to AutoDiffXd and Expression holds no
geometry (systems/diagrams.MakeRecoveryDiagram's default).
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Box,
    Cylinder,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    MakePhongIllustrationProperties,
    SceneGraph,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort

from recovery_drake.model.frames import X_WN, R_NB_from_euler
from recovery_drake.model.state import QUADROTOR_STATE_SIZE, QuadrotorState
from recovery_drake.scenario import QuadrotorParameters

QUADROTOR_SOURCE_NAME = "quadrotor_geometry"
QUADROTOR_FRAME_NAME = "quadrotor_body"

# Dimensions of the drawing (m); the arm length l is the scenario's.
_BODY_SIZE_M = (0.16, 0.16, 0.06)
_ARM_RADIUS_M = 0.012
_ROTOR_RADIUS_M = 0.11
_ROTOR_THICKNESS_M = 0.008
# Rotors sit above the arms; "above" is -z in the body frame B (z down).
_ROTOR_HEIGHT_M = 0.035

_BODY_COLOR = np.array([0.15, 0.15, 0.18, 1.0])
_ARM_COLOR = np.array([0.25, 0.25, 0.28, 1.0])
_FRONT_ROTOR_COLOR = np.array([0.9, 0.15, 0.15, 0.85])
_ROTOR_COLOR = np.array([0.3, 0.75, 0.95, 0.85])


def quadrotor_shapes(arm_length_m: float) -> list:
    """The quadrotor's shapes in its body frame B (x forward, y right, z down).

    A flat box for the body, four arms of length ``arm_length_m`` along
    +x, +y, -x, -y (the "plus" layout, matching eq 9's body-axis torques), and
    a rotor disc at the end of each arm; the front rotor (+x) is red so the
    heading shows.

    Args:
        arm_length_m: l, from the centre of mass to each rotor axis.

    Returns:
        A list of (name, X_BG, shape, rgba) tuples.
    """
    shapes = [("body", RigidTransform(), Box(*_BODY_SIZE_M), _BODY_COLOR)]
    for index, yaw in enumerate((0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi)):
        direction = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        # Drake's Cylinder runs along its own z; pitch it into the xy plane.
        R_BArm = RollPitchYaw(0.0, 0.5 * np.pi, yaw).ToRotationMatrix()
        shapes.append(
            (
                f"arm_{index}",
                RigidTransform(R_BArm, 0.5 * arm_length_m * direction),
                Cylinder(_ARM_RADIUS_M, arm_length_m),
                _ARM_COLOR,
            )
        )
        p_BRotor = arm_length_m * direction + np.array([0.0, 0.0, -_ROTOR_HEIGHT_M])
        shapes.append(
            (
                f"rotor_{index}",
                RigidTransform(p_BRotor),
                Cylinder(_ROTOR_RADIUS_M, _ROTOR_THICKNESS_M),
                _FRONT_ROTOR_COLOR if index == 0 else _ROTOR_COLOR,
            )
        )
    return shapes


def X_WB_from_state(x) -> RigidTransform:
    """The body pose in W from the 12-state (Euler angles and position in N)."""
    s = QuadrotorState(x)
    X_NB = RigidTransform(R_NB_from_euler(s.phi, s.theta, s.psi), np.array([s.x, s.y, s.z], float))
    return X_WN.multiply(X_NB)


class QuadrotorGeometry(LeafSystem):
    """Poses the quadrotor's illustration geometry in SceneGraph.

    .. pydrake_system::

        name: QuadrotorGeometry
        input_ports:
        - quadrotor_state
        output_ports:
        - geometry_pose

    ``quadrotor_state`` is the paper's 12-state in N; ``geometry_pose`` a
    FramePoseVector holding X_WB for the one frame this source registers.
    Connect it to the SceneGraph's source pose port (AddToBuilder does).
    """

    def __init__(
        self, scene_graph: SceneGraph, arm_length_m: float = QuadrotorParameters.arm_length_m
    ):
        """Registers the source, its body frame and its shapes.

        Args:
            scene_graph: the SceneGraph to register with (before its context
                is created).
            arm_length_m: the quadrotor's arm length l (section 4.1: 0.4 m).
        """
        LeafSystem.__init__(self)
        if not arm_length_m > 0:
            raise ValueError(f"arm_length_m must be positive, got {arm_length_m}")
        self._source_id = scene_graph.RegisterSource(QUADROTOR_SOURCE_NAME)
        self._frame_id = scene_graph.RegisterFrame(
            self._source_id, GeometryFrame(QUADROTOR_FRAME_NAME)
        )
        self._geometry_ids = []
        for name, X_BG, shape, rgba in quadrotor_shapes(arm_length_m):
            instance = GeometryInstance(X_BG, shape, f"quadrotor_{name}")
            instance.set_illustration_properties(MakePhongIllustrationProperties(rgba))
            self._geometry_ids.append(
                scene_graph.RegisterGeometry(self._source_id, self._frame_id, instance)
            )
        self._state_port = self.DeclareVectorInputPort("quadrotor_state", QUADROTOR_STATE_SIZE)
        self._pose_port = self.DeclareAbstractOutputPort(
            "geometry_pose",
            lambda: AbstractValue.Make(FramePoseVector()),
            self._calc_frame_poses,
        )

    @property
    def source_id(self):
        return self._source_id

    @property
    def frame_id(self):
        return self._frame_id

    @property
    def geometry_ids(self) -> list:
        return list(self._geometry_ids)

    def get_quadrotor_state_input_port(self):
        return self._state_port

    def get_geometry_pose_output_port(self) -> OutputPort:
        return self._pose_port

    def _calc_frame_poses(self, context, output):
        poses = output.get_mutable_value()
        poses.clear()
        poses.set_value(self._frame_id, X_WB_from_state(self._state_port.Eval(context)))

    @staticmethod
    def AddToBuilder(
        builder: DiagramBuilder,
        quadrotor_state_port: OutputPort,
        scene_graph: SceneGraph,
        arm_length_m: float = QuadrotorParameters.arm_length_m,
    ) -> "QuadrotorGeometry":
        """Adds a QuadrotorGeometry named ``quadrotor_geometry`` and wires it.

        Args:
            builder: the builder that holds ``scene_graph``.
            quadrotor_state_port: an output port carrying the 12-state.
            scene_graph: the SceneGraph to draw in.
            arm_length_m: the quadrotor's arm length l.

        Returns:
            The added system.
        """
        geometry = builder.AddNamedSystem(
            QUADROTOR_SOURCE_NAME, QuadrotorGeometry(scene_graph, arm_length_m)
        )
        builder.Connect(quadrotor_state_port, geometry.get_quadrotor_state_input_port())
        builder.Connect(
            geometry.get_geometry_pose_output_port(),
            scene_graph.get_source_pose_port(geometry.source_id),
        )
        return geometry
