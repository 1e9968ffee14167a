"""The arm as a Drake MultibodyPlant, parsed from the shipped URDF.

The URDF and its ``package.xml`` live in ``recovery_drake/models``; the parser
finds them through Drake's PackageMap as ``package://recovery_drake/...``, so
an installed wheel works without the source tree.
"""

from importlib import resources
from pathlib import Path

from pydrake.geometry import CollisionFilterDeclaration, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ARM_LINK_LENGTHS_M
from recovery_drake.systems.names import ARM_PLANT
from recovery_drake.visualization.scene import AddCaptureSphere

ARM_URDF_URL = "package://recovery_drake/recovery_arm.urdf"
ARM_MODEL_NAME = "recovery_arm"
ARM_JOINT_NAMES = ("joint1", "joint2", "joint3")
TIP_FRAME_NAME = "tip"


def models_directory() -> Path:
    """Returns the folder that holds package.xml and the URDF."""
    return Path(str(resources.files("recovery_drake") / "models"))


def ConfigureParser(parser: Parser) -> None:
    """Registers the recovery_drake package on a parser's PackageMap."""
    package_map = parser.package_map()
    if not package_map.Contains("recovery_drake"):
        package_map.AddPackageXml(str(models_directory() / "package.xml"))


def AddRecoveryArm(plant: MultibodyPlant, X_WA: RigidTransform):
    """Adds the arm to an unfinalized plant, welds its base at X_WA.

    Also adds the tip frame T on link 3.

    Args:
        plant: an unfinalized MultibodyPlant.
        X_WA: the arm base pose in Drake's world W (frames.X_WA_from_mount).

    Returns:
        The arm's ModelInstanceIndex.
    """
    parser = Parser(plant)
    ConfigureParser(parser)
    (instance,) = parser.AddModels(url=ARM_URDF_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", instance), X_WA)
    link3 = plant.GetBodyByName("link3", instance)
    plant.AddFrame(
        FixedOffsetFrame(
            TIP_FRAME_NAME,
            link3.body_frame(),
            RigidTransform([ARM_LINK_LENGTHS_M[2], 0.0, 0.0]),
        )
    )
    return instance


def MakeArmPlant(
    X_NA: RigidTransform | None = None,
    *,
    scene_graph: SceneGraph | None = None,
    capture_radius_m: float | None = None,
) -> MultibodyPlant:
    """A finalized continuous-time plant holding only the arm, mounted at X_NA.

    Gravity is Drake's default, ``(0, 0, -9.81)`` in W (model/frames.py).

    Args:
        X_NA: the arm base pose in the carrier's N (identity: hanging).
        scene_graph: if given, the plant registers the URDF's geometry with
            it, and collisions among the arm's links are filtered out (the
            geometry is for looking at and adds no contact force).  The caller
            connects the geometry ports once both are in a builder.
        capture_radius_m: with ``scene_graph``, also the capture ball of
            assumption 8 on the tip (visualization/scene.AddCaptureSphere).

    Returns:
        The plant, named ``arm_plant``.
    """
    plant = MultibodyPlant(time_step=0.0)
    plant.set_name(ARM_PLANT)
    if scene_graph is not None:
        plant.RegisterAsSourceForSceneGraph(scene_graph)
    X_NA = RigidTransform() if X_NA is None else X_NA
    instance = AddRecoveryArm(plant, frames.X_WA_from_mount(X_NA))
    if scene_graph is not None and capture_radius_m is not None:
        AddCaptureSphere(plant, plant.GetFrameByName(TIP_FRAME_NAME), capture_radius_m)
    plant.mutable_gravity_field().set_gravity_vector(frames.gravity_in_world())
    plant.Finalize()
    if scene_graph is not None:
        bodies = [plant.get_body(index) for index in plant.GetBodyIndices(instance)]
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(plant.CollectRegisteredGeometries(bodies))
        )
    return plant


def link_lengths_from_plant(plant: MultibodyPlant) -> tuple:
    """Reads l1, l2, l3 back from the parsed plant's joint offsets and tip."""
    joint2 = plant.GetJointByName("joint2")
    joint3 = plant.GetJointByName("joint3")
    tip = plant.GetFrameByName(TIP_FRAME_NAME)
    l1 = joint2.frame_on_parent().GetFixedPoseInBodyFrame().translation()[2]
    l2 = joint3.frame_on_parent().GetFixedPoseInBodyFrame().translation()[0]
    l3 = tip.GetFixedPoseInBodyFrame().translation()[0]
    return (float(l1), float(l2), float(l3))
