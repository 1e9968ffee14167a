"""Closed-form FK/IK (eqs 1-4, Appendix 3 corrected) against the MultibodyPlant."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import JacobianWrtVariable

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ARM_LINK_LENGTHS_M, ArmKinematics
from recovery_drake.systems.arm_plant import TIP_FRAME_NAME, MakeArmPlant, link_lengths_from_plant

KINEMATICS = ArmKinematics()


@pytest.fixture(scope="module", params=["hanging", "tilted"])
def mounted_plant(request):
    X_NA = (
        RigidTransform()
        if request.param == "hanging"
        else RigidTransform(RollPitchYaw(0.4, -0.3, 0.9), [0.2, 0.1, -0.3])
    )
    plant = MakeArmPlant(X_NA)
    return plant, X_NA


def test_link_lengths_match_urdf(mounted_plant):
    plant, _ = mounted_plant
    assert link_lengths_from_plant(plant) == pytest.approx(ARM_LINK_LENGTHS_M)


def test_forward_kinematics_matches_plant(mounted_plant):
    plant, X_NA = mounted_plant
    context = plant.CreateDefaultContext()
    tip = plant.GetFrameByName(TIP_FRAME_NAME)
    rng = np.random.default_rng(1)
    for _ in range(30):
        q = rng.uniform(-np.pi, np.pi, 3)
        plant.SetPositions(context, q)
        p_WT = plant.CalcPointsPositions(context, tip, np.zeros(3), plant.world_frame())[:, 0]
        p_NT = frames.ArmMount(X_NA).p_NQ(KINEMATICS.forward(q))
        np.testing.assert_allclose(frames.p_WQ_from_p_NQ(p_NT), p_WT, atol=1e-12)


def test_jacobian_matches_plant():
    plant = MakeArmPlant(RigidTransform())
    context = plant.CreateDefaultContext()
    tip = plant.GetFrameByName(TIP_FRAME_NAME)
    rng = np.random.default_rng(2)
    R_NW = frames.R_WN.inverse().matrix()
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 3)
        plant.SetPositions(context, q)
        J_W = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kQDot, tip, np.zeros(3), plant.world_frame(),
            plant.world_frame(),
        )  # fmt: skip
        np.testing.assert_allclose(KINEMATICS.jacobian(q), R_NW @ J_W, atol=1e-12)
        # and against automatic differentiation of forward().
        J_ad = ExtractGradient(KINEMATICS.forward(InitializeAutoDiff(q).flatten()))
        np.testing.assert_allclose(KINEMATICS.jacobian(q), J_ad, atol=1e-12)


def _workspace_samples(rng, count):
    """Points of the reachable ball about the shoulder, off the base axis."""
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    radius = KINEMATICS.reach * rng.uniform(0.02, 0.999, count) ** (1 / 3)
    return KINEMATICS.p_AS() + direction * radius[:, None]


@pytest.mark.parametrize("elbow_sign", [1.0, -1.0])
def test_fk_of_ik_is_identity(elbow_sign):
    rng = np.random.default_rng(3)
    for p in _workspace_samples(rng, 500):
        q = KINEMATICS.inverse(p, elbow_sign, 0.0)
        assert elbow_sign * q[2] >= 0.0
        np.testing.assert_allclose(KINEMATICS.forward(q), p, atol=1e-10)


def test_paper_formula_as_printed_misses_the_target():
    """Appendix 3 as printed (q3 = pi - acos(c), swapped atan2) is not FK's inverse.

    At the paper's rally point (0.5, 0.5, 0.5) c = 0, where both typos cancel
    (pi - acos(0) = acos(0), and atan2(0.5, 0.5) is symmetric): the printed
    formula is right there and only there, which is why the paper's run works.
    """

    def printed_ik(p):
        l1, l2, l3 = ARM_LINK_LENGTHS_M
        x, y, z = p
        c = ((z - l1) ** 2 + x**2 + y**2 - l2**2 - l3**2) / (2 * l2 * l3)
        q3 = np.pi - np.arccos(c)
        q2 = np.arctan2(z - l1, np.hypot(x, y)) - np.arctan2(l2 + l3 * np.cos(q3), l3 * np.sin(q3))
        return np.array([np.arctan2(y, x), q2, q3])

    rally = np.array([0.5, 0.5, 0.5])
    np.testing.assert_allclose(KINEMATICS.forward(printed_ik(rally)), rally, atol=1e-12)
    p = np.array([0.6, 0.2, 0.9])
    assert np.linalg.norm(KINEMATICS.forward(printed_ik(p)) - p) > 0.1
    np.testing.assert_allclose(KINEMATICS.forward(KINEMATICS.inverse(p, 1.0, 0.0)), p, atol=1e-12)


def test_reach_boundary_and_beyond():
    S = KINEMATICS.p_AS()
    direction = np.array([0.6, -0.8, 0.0])
    on_boundary = S + KINEMATICS.reach * direction
    q = KINEMATICS.inverse(on_boundary, 1.0, 0.0)
    assert q[2] == pytest.approx(0.0, abs=1e-7)  # fully stretched
    np.testing.assert_allclose(KINEMATICS.forward(q), on_boundary, atol=1e-7)
    far = S + 3.0 * direction
    nearest = KINEMATICS.nearest_reachable(far)
    np.testing.assert_allclose(nearest, on_boundary, atol=1e-12)
    inside = S + 0.3 * direction
    np.testing.assert_array_equal(KINEMATICS.nearest_reachable(inside), inside)


def test_target_above_the_base_axis_keeps_q1():
    for height in (-0.4, 0.2, 0.9):
        p = np.array([0.0, 0.0, KINEMATICS.l1 + height])
        q = KINEMATICS.inverse(p, 1.0, 0.7)
        assert q[0] == 0.7
        np.testing.assert_allclose(KINEMATICS.forward(q), p, atol=1e-10)


def test_joint_velocities_realise_tip_velocity():
    q = np.array([0.3, 0.4, 1.2])
    v = np.array([0.1, -0.2, 0.3])
    qdot = KINEMATICS.joint_velocities(q, v)
    np.testing.assert_allclose(KINEMATICS.jacobian(q) @ qdot, v, atol=1e-3)
    # At full stretch (singular) the damped solve stays bounded.
    qdot_singular = KINEMATICS.joint_velocities(np.array([0.0, 0.0, 0.0]), [1.0, 0.0, 0.0])
    assert np.all(np.isfinite(qdot_singular)) and np.linalg.norm(qdot_singular) < 1.0
