"""frames.py: the NED/ENU rotation and the point conversions."""

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from recovery_drake.model import frames


def test_R_WN_is_the_enu_ned_rotation():
    R = frames.R_WN.matrix()
    assert np.linalg.det(R) == 1.0
    np.testing.assert_array_equal(R @ [1, 0, 0], [0, 1, 0])  # north is +y_W
    np.testing.assert_array_equal(R @ [0, 0, 1], [0, 0, -1])  # down is -z_W
    np.testing.assert_allclose(
        frames.R_WN.inverse().matrix() @ frames.gravity_in_world(), frames.gravity_in_ned()
    )


def test_point_conversions_round_trip():
    X_NA = RigidTransform(RollPitchYaw(0.3, -0.2, 1.1), [0.1, -0.4, 0.2])
    p_NQ = np.array([1.0, 2.0, 3.0])
    mount = frames.ArmMount(X_NA)
    p_AQ = mount.p_AQ(p_NQ)
    np.testing.assert_allclose(mount.p_NQ(p_AQ), p_NQ, atol=1e-14)
    np.testing.assert_allclose(X_NA.multiply(p_AQ), p_NQ, atol=1e-14)
    v_N = np.array([0.3, -0.1, 0.2])
    np.testing.assert_allclose(X_NA.rotation().multiply(mount.v_A(v_N)), v_N, atol=1e-14)


def test_paper_mount_numbers():
    """With the arm hanging (X_NA = I), the section-4 numbers make sense."""
    from recovery_drake.model.arm_kinematics import ArmKinematics

    kinematics = ArmKinematics()
    X_NA = RigidTransform()
    assert kinematics.distance_from_shoulder(X_NA, [0.5, 0.5, 0.5]) == np.sqrt(0.5)
    assert kinematics.distance_from_shoulder(X_NA, [2.657, 2.0, 3.0]) > kinematics.reach
    # The shoulder is 0.5 m below the carrier: +z_N is down.
    np.testing.assert_allclose(frames.X_WA_from_mount(X_NA).multiply([0, 0, 0.5]), [0, 0, -0.5])
