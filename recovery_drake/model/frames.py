"""Every frame of the recovery system and every conversion between them.

This module is the single owner of frames.  Names follow Drake's monogram
notation (drake/multibody/multibody_doxygen.h): ``X_AB`` is the pose of frame B
measured and expressed in frame A, ``R_AB`` its rotation, ``p_AQ`` the position
of point Q measured from A's origin and expressed in A.

Frames:

- **W**, Drake's world frame: East-North-Up (x east, y north, z up), gravity
  ``(0, 0, -g)``.  This is what MultibodyPlant, SceneGraph and Meshcat use.
  Its origin is the carrier's reference point.
- **N**, the carrier's North-East-Down frame (x north, y east, z down),
  sharing W's origin.  The quadrotor's 12-state (Appendix 1) lives here, and so
  do the rally point, trajectory.csv and the figures.
  ``R_WN = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]``; ``p_WN = 0``.
- **A**, the arm's base frame: the root of ``recovery_arm.urdf``.  Joint 1
  turns about ``+z_A`` and link 1 extends along ``+z_A``.  Its pose in the
  carrier is a scenario parameter ``X_NA`` (``arm_mount``).
- **S**, the shoulder point: joint 2's axis crosses link 1's axis at
  ``p_AS = (0, 0, l1)``.  The arm reaches the sphere of radius ``l2 + l3``
  about S.
- **T**, the tip point: 0.5 m along ``+x`` of link 3.
- **G**, the turbulence axes (MIL-F-8785C at low altitude): ``x_G`` along the
  horizontal part of the air's velocity through N, ``z_G = z_N`` (down),
  ``y_G = z_G x x_G``; the Dryden components (u_g, v_g, w_g) are along them
  (R_NG_turbulence_axes).

The paper (section 2.2) says the arm uses ENU and the multicopter NED with a
shared origin, but its numbers only make sense with the arm *hanging* beneath
the carrier: the paper scenario mounts the arm with ``X_NA = identity``, so
link 1 points down (+z_N), the shoulder sits 0.5 m below the carrier, the rally
point (0.5, 0.5, 0.5)_N is level with the shoulder and 0.707 m from it, and the
start (2.657, 2, 3)_N is 3 m below the carrier.  The paper's ENU arm, upright
on a deck, is ``X_NA = R_NW`` (A = W, ``+z_A`` up); ``Rx(180 deg)`` is upright
too, turned 90 deg about the vertical.

The carrier flies at constant velocity (assumption 1), so N is an inertial
frame up to a Galilean shift: Newton's and Lagrange's equations, gravity
included, are unchanged in it, and simulating in N is exact.  Only the wind
would have to be expressed relative to the carrier, which is how the
quadrotor's external force input takes it.
"""

import numpy as np
import pydrake.math as drake_math
from pydrake.math import RigidTransform, RotationMatrix

# R_WN: columns are N's axes expressed in W. x_N (north) = y_W, y_N (east) = x_W,
# z_N (down) = -z_W.  A proper rotation (det = +1).
R_WN = RotationMatrix(np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]))
X_WN = RigidTransform(R_WN, np.zeros(3))

# Standard gravity, the same number for the quadrotor (Appendix 1, row 12) and
# for the arm's MultibodyPlant (Drake's default gravity field).
GRAVITY_M_PER_S2 = 9.81


def gravity_in_world() -> np.ndarray:
    """Returns the gravity vector expressed in W (ENU), m/s^2."""
    return np.array([0.0, 0.0, -GRAVITY_M_PER_S2])


def gravity_in_ned() -> np.ndarray:
    """Returns the gravity vector expressed in N (NED), m/s^2."""
    return np.array([0.0, 0.0, GRAVITY_M_PER_S2])


def X_WA_from_mount(X_NA: RigidTransform) -> RigidTransform:
    """Returns the arm base pose in W given its mount pose in the carrier's N."""
    return X_WN.multiply(X_NA)


def p_AS(l1: float) -> np.ndarray:
    """Returns the shoulder point S (joint 2 on joint 1's axis) in A."""
    return np.array([0.0, 0.0, l1])


class ArmMount:
    """The arm mount X_NA and the point/vector maps between N and A.

    The rotations and offsets are computed once, so the maps are cheap enough
    for the systems' hot path, and they act on numpy arrays of any scalar
    type (float, AutoDiffXd, Expression).
    """

    def __init__(self, X_NA: RigidTransform = None):
        self.X_NA = RigidTransform() if X_NA is None else RigidTransform(X_NA)
        X_AN = self.X_NA.inverse()
        self._R_NA = self.X_NA.rotation().matrix()
        self._p_NA = self.X_NA.translation()
        self._R_AN = X_AN.rotation().matrix()
        self._p_AN = X_AN.translation()

    def p_AQ(self, p_NQ):
        """Position of a point Q in A, given p_NQ."""
        return self._R_AN @ p_NQ + self._p_AN

    def p_NQ(self, p_AQ):
        """Position of a point Q in N, given p_AQ."""
        return self._R_NA @ p_AQ + self._p_NA

    def v_A(self, v_N):
        """A free vector (e.g. a velocity) expressed in N, re-expressed in A."""
        return self._R_AN @ v_N


def p_WQ_from_p_NQ(p_NQ):
    """Re-expresses a point given in N as a point in W."""
    return R_WN.matrix() @ np.asarray(p_NQ)


def R_NB_from_euler(phi, theta, psi):
    """The quadrotor attitude R_NB for ZYX (yaw-pitch-roll) Euler angles.

    ``R_NB = Rz(psi) Ry(theta) Rx(phi)``, the convention behind Appendix 1's
    kinematic rows (its rows 1-3 are the ZYX Euler-rate map).  B is the
    quadrotor body frame: x forward, y right, z down; thrust acts along -z_B.
    """
    return RotationMatrix.MakeZRotation(psi).multiply(
        RotationMatrix.MakeYRotation(theta).multiply(RotationMatrix.MakeXRotation(phi))
    )


def R_NB_matrix(phi, theta, psi) -> np.ndarray:
    """R_NB of R_NB_from_euler as a 3 x 3 array of any scalar type.

    ``Rz(psi) Ry(theta) Rx(phi)`` written out, for the systems that must run on
    AutoDiffXd and Expression (tests/test_aerodynamics.py holds it to
    R_NB_from_euler).
    """
    c_phi, s_phi = drake_math.cos(phi), drake_math.sin(phi)
    c_theta, s_theta = drake_math.cos(theta), drake_math.sin(theta)
    c_psi, s_psi = drake_math.cos(psi), drake_math.sin(psi)
    return np.array(
        [
            [
                c_psi * c_theta,
                c_psi * s_theta * s_phi - s_psi * c_phi,
                c_psi * s_theta * c_phi + s_psi * s_phi,
            ],
            [
                s_psi * c_theta,
                s_psi * s_theta * s_phi + c_psi * c_phi,
                s_psi * s_theta * c_phi - c_psi * s_phi,
            ],
            [-s_theta, c_theta * s_phi, c_theta * c_phi],
        ]
    )


def R_NG_turbulence_axes(v_air_N) -> np.ndarray:
    """R_NG: the turbulence axes G in N, for the air's mean velocity v_air_N through N.

    ``x_G`` is the unit horizontal part of v_air_N (the direction the frozen
    turbulence field streams past the carrier), ``z_G = z_N``, ``y_G = z_G x x_G``.

    Raises:
        ValueError: v_air_N has no horizontal part (validation refuses it first).
    """
    horizontal = np.array([v_air_N[0], v_air_N[1], 0.0], dtype=float)
    norm = float(np.linalg.norm(horizontal))
    if norm == 0.0:
        raise ValueError("the turbulence axes need a horizontal air velocity")
    x_G = horizontal / norm
    z_G = np.array([0.0, 0.0, 1.0])
    return np.column_stack([x_G, np.cross(z_G, x_G), z_G])
