"""The recovery scene's fixed geometry: carrier underside, rally point, capture sphere.

Everything here is illustration geometry (no proximity role), registered with
a SceneGraph in Drake's world frame W (model/frames.py), so one MeshcatVisualizer
draws it beside the arm (the plant's URDF visuals) and the quadrotor
(QuadrotorGeometry):

- ``carrier_underside``: a plate standing for the carrier's belly, at the arm
  base on the side away from link 1.  It is placed in the arm base frame A,
  so for the paper's hanging arm (``X_NA = I``) the arm hangs beneath it, and
  for the upright mount (``X_NA = Rx(180 deg)``) it becomes a deck under the
  arm.  Its long side runs along x_A (north for the paper's mount).
- ``rally_point``: a small sphere at the scenario's rally point.
- ``capture_sphere``: the ball of assumption 8, radius ``capture_radius_m``.
  It is centred on the arm tip T and moves with it (registered on link 3 of
  the plant), because assumption 8 is a condition on the distance from the
  end effector: the quadrotor is captured when its centre of mass enters
  this ball.  Drawing it at the rally point would suggest a fixed target.
"""

import numpy as np
from pydrake.geometry import (
    Box,
    GeometryInstance,
    MakePhongIllustrationProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from recovery_drake.model import frames
from recovery_drake.scenario import Scenario

SCENE_SOURCE_NAME = "recovery_scene"
CARRIER_GEOMETRY_NAME = "carrier_underside"
RALLY_POINT_GEOMETRY_NAME = "rally_point"
CAPTURE_SPHERE_GEOMETRY_NAME = "capture_sphere"

# The carrier plate in A: length along x_A, width along y_A, thickness along z_A.
CARRIER_PLATE_SIZE_M = (2.4, 1.2, 0.06)
# The URDF's base disc occupies z_A in [-0.02, 0]; the plate lies just behind it.
_BASE_DISC_DEPTH_M = 0.02
RALLY_POINT_RADIUS_M = 0.03

CARRIER_COLOR = np.array([0.55, 0.58, 0.62, 1.0])
RALLY_POINT_COLOR = np.array([0.85, 0.1, 0.75, 1.0])
CAPTURE_SPHERE_COLOR = np.array([1.0, 0.85, 0.1, 0.45])


def X_A_carrier() -> RigidTransform:
    """The carrier plate's pose in the arm base frame A."""
    thickness = CARRIER_PLATE_SIZE_M[2]
    return RigidTransform([0.0, 0.0, -(_BASE_DISC_DEPTH_M + 0.5 * thickness)])


def RegisterSceneGeometry(scene_graph: SceneGraph, scenario: Scenario):
    """Registers the carrier underside and the rally point as anchored geometry.

    Args:
        scene_graph: the SceneGraph (before its context is created).
        scenario: gives the arm mount X_NA and the rally point (in N).

    Returns:
        The SourceId of the ``recovery_scene`` source.  It has no frames, so
        it needs no pose input.
    """
    source_id = scene_graph.RegisterSource(SCENE_SOURCE_NAME)
    X_WA = frames.X_WA_from_mount(scenario.arm_mount.GetDeterministicValue())
    geometries = (
        (
            CARRIER_GEOMETRY_NAME,
            X_WA.multiply(X_A_carrier()),
            Box(*CARRIER_PLATE_SIZE_M),
            CARRIER_COLOR,
        ),
        (
            RALLY_POINT_GEOMETRY_NAME,
            RigidTransform(frames.p_WQ_from_p_NQ(scenario.rally_point_m)),
            Sphere(RALLY_POINT_RADIUS_M),
            RALLY_POINT_COLOR,
        ),
    )
    for name, X_WG, shape, rgba in geometries:
        instance = GeometryInstance(X_WG, shape, name)
        instance.set_illustration_properties(MakePhongIllustrationProperties(rgba))
        scene_graph.RegisterAnchoredGeometry(source_id, instance)
    return source_id


def AddCaptureSphere(plant: MultibodyPlant, tip, capture_radius_m: float):
    """Adds the capture ball (assumption 8) on the arm tip, as visual geometry.

    Call on an unfinalized plant that is registered as a SceneGraph source and
    already holds the arm (systems/arm_plant.AddRecoveryArm).

    Args:
        plant: the plant.
        tip: the tip frame T (a FixedOffsetFrame on link 3).
        capture_radius_m: the ball's radius.

    Returns:
        The GeometryId.
    """
    return plant.RegisterVisualGeometry(
        tip.body(),
        tip.GetFixedPoseInBodyFrame(),
        Sphere(capture_radius_m),
        CAPTURE_SPHERE_GEOMETRY_NAME,
        CAPTURE_SPHERE_COLOR,
    )
