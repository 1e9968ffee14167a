"""The arm's rigid-body dynamics in closed form: Appendix 2 (eq 8) and eq 12.

``tau = M(q) qddot + C(q, qdot) + G(q)`` (eq 8) for the 3-DOF arm of
recovery_arm.urdf, written out by hand so that it can be checked term by term
against Drake's MultibodyPlant (tests/test_arm_dynamics.py) and integrated
without Drake (benchmarks/scipy_reference.py).  Every function is generic in
the scalar type (float, AutoDiffXd, Expression).

Geometry (recovery_arm.urdf, eqs 1-4): joint 1 turns about ``+z_A`` and link 1
extends ``l1`` along ``+z_A``; the shoulder frame is ``Rx(90 deg)`` at
``(0, 0, l1)`` (eq 2) and joints 2 and 3 turn about its z axis; links 2 and 3
extend ``l2``, ``l3`` along their own +x with their centres of mass at
``r_2com = l2 / 2`` and ``r_3com = l3 / 2``.  ``C(q, qdot)`` is the paper's
*vector* of Coriolis and centrifugal torques, i.e. Drake's
``CalcBiasTerm`` ``C(q, v) v``; Drake's ``CalcGravityGeneralizedForces`` is
``tau_g = -G(q)``.

Inertia axis convention (the one that makes Appendix 2 consistent): ``I_ixx``
is link i's moment of inertia about its CoM and its *long* axis (x_i, along
the link), ``I_iyy`` about the transverse axis y_i that lies in the arm's
vertical plane, ``I_izz`` about the transverse axis z_i parallel to the joint
axis; ``I_1zz`` is link 1's moment about its long axis, which is joint 1's
axis.  This is the URDF's body-frame convention for links 2 and 3.  With it
every printed term below agrees with the plant except those listed; with
``I_xx`` and ``I_yy`` swapped the (correct) ``(I_2yy - I_2xx) cos 2q2`` terms of
``m11``, ``C1`` and ``C2`` would change sign.  The link angular velocities are
``w_2 = (qd1 s2, qd1 c2, qd2)`` and ``w_3 = (qd1 s23, qd1 c23, qd2 + qd3)`` in
their own frames, so ``T_rot = (I_ixx s^2 + I_iyy c^2) qd1^2 / 2 + ...``.

Corrections to Appendix 2 as printed (each is shown numerically by
tests/test_arm_dynamics.py, which asserts that the printed term differs from
the plant by exactly the amount below, and that the corrected form matches):

1. ``m11``, constant part: printed ``(I_2xx + I_3xx + I_2yy)/2 + I_3yy + I_1zz``;
   correct ``(I_2xx + I_2yy + I_3xx + I_3yy)/2 + I_1zz``: the ``/2`` must cover
   ``I_3yy`` too (printed - correct = ``I_3yy / 2``).
2. ``m11``, the ``cos(2q2 + 2q3)`` term: printed
   ``-(I_3xx + I_3yy + m3 r_3com^2) cos(2q2 + 2q3) / 2``; correct
   ``+(I_3yy - I_3xx + m3 r_3com^2) cos(2q2 + 2q3) / 2``: the signs of ``I_3yy``
   and ``m3 r_3com^2`` are flipped (printed - correct =
   ``-(I_3yy + m3 r_3com^2) cos(2q2 + 2q3)``).  The printed ``C1`` and ``C3``
   carry the correct combination ``I_3yy - I_3xx + m3 r_3com^2``, and m11's
   link-2 counterpart ``(I_2yy - I_2xx + l2^2 m3 + m2 r_2com^2) cos 2q2 / 2`` is
   printed correctly, so this is a transcription error in ``m11`` alone.
3. ``C1``, the ``sin(2q2 + q3)`` coefficient: printed
   ``(2 l2 m3 qd2 r_3com + l2 m3 qd2 r_3com)`` = ``3 l2 m3 r_3com qd2``; correct
   ``l2 m3 r_3com (2 qd2 + qd3)``: the second ``qd2`` must be ``qd3`` (from
   ``d m11 / d q3``).
4. ``C2``: printed ``-((I_3xx qd1^2 + I_3yy qd1^2) sin(2q2 + 2q3)) / 2``;
   correct ``-((I_3xx qd1^2 - I_3yy qd1^2) sin(2q2 + 2q3)) / 2`` (sign of
   ``I_3yy``; printed - correct = ``-I_3yy qd1^2 sin(2q2 + 2q3)``).
5. ``G``: the printed ``G`` is the *negative* of the gravity vector of the
   upright ENU arm (link 1 pointing up, against gravity) and thus of eq (12);
   under eq (8) the compensation must be ``tau_com = G``, so Appendix 2's ``G``
   and eq (12) contradict each other.  Eq (12) is correct for the upright arm
   (``X_NA = Rx(180 deg)``, ``+z_A`` up; then ``X_WA = Rz(90 deg)``, while
   ``X_NA = R_NW`` gives ``X_WA = identity``: M, C and G do not depend on the
   base's yaw about the vertical); the printed ``G`` is correct for the
   hanging arm (``X_NA = identity``, gravity along ``+z_A``) that the paper's
   numbers imply (frames.py) -- for that mount eq (12) as printed has the
   wrong sign: ``tau_com = -eq12``.
6. Correct as printed: ``m12 = m13 = 0``, ``m22``, ``m23 = m32``, ``m33``, the rest
   of ``m11``, the other terms of ``C1`` and ``C2``, all of ``C3``.  (The main
   text, after eq 8, refers to "Appendix 1" for M, C, G; they are in
   Appendix 2.)

The corrected M is written once (mass_matrix), its analytic partial
derivatives once (mass_matrix_partials), ``C`` follows from them through the
Christoffel symbols of the first kind (coriolis_vector), and ``G`` is eq (12)
times the mount's gravity sign (gravity_vector).  The printed Appendix 2 is
kept, as transcribed, only in the ``*_as_printed`` functions, which nothing
but the tests uses.
"""

import math
from dataclasses import dataclass

import numpy as np

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ARM_LINK_LENGTHS_M

# gravity_sign of the two mounts of frames.py: +1 upright (gravity along -z_A,
# eq 12 is G), -1 hanging (gravity along +z_A, G = -eq 12).
GRAVITY_SIGN = {"upright": 1.0, "hanging": -1.0}

# Section 4.1's link geometry.
LINK1_RADIUS_M = 0.03
LINK_SIDE_M = 0.05  # links 2 and 3: square 0.05 x 0.05 cross-section
ALUMINIUM_DENSITY_KG_PER_M3 = 2700.0


@dataclass(frozen=True)
class ArmParameters:
    """The symbols of Appendix 2 (SI units), axis convention of the module doc.

    ``I_1xx`` and ``I_1yy`` (link 1's transverse moments) do not enter the
    dynamics, since link 1 only turns about its long axis; they are kept to
    check the URDF.
    """

    l1: float
    l2: float
    l3: float
    m1: float
    m2: float
    m3: float
    r2com: float
    r3com: float
    I1xx: float
    I1yy: float
    I1zz: float
    I2xx: float
    I2yy: float
    I2zz: float
    I3xx: float
    I3yy: float
    I3zz: float
    g: float = frames.GRAVITY_M_PER_S2


def arm_parameters_from_geometry(
    link_lengths_m=ARM_LINK_LENGTHS_M,
    link1_radius_m: float = LINK1_RADIUS_M,
    link_side_m: float = LINK_SIDE_M,
    density_kg_per_m3: float = ALUMINIUM_DENSITY_KG_PER_M3,
    gravity: float = frames.GRAVITY_M_PER_S2,
) -> ArmParameters:
    """Masses and inertias of section 4.1's links from their geometry.

    With the paper's numbers (rho = 2700 kg/m^3, L = 0.5 m):

    - link 1, solid cylinder r = 0.03 m along its axis z:
      ``m1 = rho pi r^2 L = 2700 pi 0.0009 0.5 = 1.215 pi = 3.817035 kg``;
      ``I_1zz = m1 r^2 / 2 = 3.817035 * 0.00045 = 0.001717666 kg m^2``;
      ``I_1xx = I_1yy = m1 (3 r^2 + L^2) / 12 = 3.817035 * 0.2527 / 12
      = 0.080380397 kg m^2``.
    - links 2 and 3, cuboid a = b = 0.05 m across, L = 0.5 m along x:
      ``m = rho a b L = 2700 * 0.0025 * 0.5 = 3.375 kg``;
      ``I_xx = m (a^2 + b^2) / 12 = 3.375 * 0.005 / 12 = 0.00140625 kg m^2``;
      ``I_yy = I_zz = m (a^2 + L^2) / 12 = 3.375 * 0.2525 / 12
      = 0.071015625 kg m^2``;
      ``r_com = L / 2 = 0.25 m`` (uniform density).

    Args:
        link_lengths_m: l1, l2, l3; each link's solid is as long as the link.
        link1_radius_m: radius of link 1's cylinder.
        link_side_m: side of the square cross-section of links 2 and 3.
        density_kg_per_m3: material density of all links.
        gravity: magnitude of gravity, m/s^2.

    Returns:
        The ArmParameters.
    """
    l1, l2, l3 = (float(v) for v in link_lengths_m)
    rho, r, a = float(density_kg_per_m3), float(link1_radius_m), float(link_side_m)
    m1 = rho * math.pi * r**2 * l1
    I1_axial = m1 * r**2 / 2.0
    I1_transverse = m1 * (3.0 * r**2 + l1**2) / 12.0

    def cuboid(length):
        mass = rho * a * a * length
        return mass, mass * (a**2 + a**2) / 12.0, mass * (a**2 + length**2) / 12.0

    m2, I2_axial, I2_transverse = cuboid(l2)
    m3, I3_axial, I3_transverse = cuboid(l3)
    return ArmParameters(
        l1=l1,
        l2=l2,
        l3=l3,
        m1=m1,
        m2=m2,
        m3=m3,
        r2com=l2 / 2.0,
        r3com=l3 / 2.0,
        I1xx=I1_transverse,
        I1yy=I1_transverse,
        I1zz=I1_axial,
        I2xx=I2_axial,
        I2yy=I2_transverse,
        I2zz=I2_transverse,
        I3xx=I3_axial,
        I3yy=I3_transverse,
        I3zz=I3_transverse,
        g=float(gravity),
    )


def gravity_sign_for_mount(X_NA) -> float:
    """The gravity_sign of an arm mounted at X_NA in the carrier's frame N.

    +1 when gravity points along ``-z_A`` (upright: ``X_NA = Rx(180 deg)``),
    -1 when it points along ``+z_A`` (hanging: ``X_NA = identity``).

    Raises:
        ValueError: gravity is not along ``z_A`` (a tilted mount); then gravity
            also loads joint 1 and the closed form of eq (12) does not apply.
    """
    R_WA = frames.X_WA_from_mount(X_NA).rotation().matrix()
    g_A = R_WA.T @ frames.gravity_in_world() / frames.GRAVITY_M_PER_S2
    if np.allclose(g_A, [0.0, 0.0, -1.0], atol=1e-12):
        return GRAVITY_SIGN["upright"]
    if np.allclose(g_A, [0.0, 0.0, 1.0], atol=1e-12):
        return GRAVITY_SIGN["hanging"]
    raise ValueError(f"gravity in A is {g_A}, not along z_A; the closed form needs it to be")


def _m11_coefficients(p: ArmParameters):
    """``m11 = a0 + a2 cos 2q2 + a23 cos(2q2 + 2q3) + b (cos q3 + cos(2q2 + q3))``."""
    a0 = (
        p.I1zz
        + (p.I2xx + p.I2yy + p.I3xx + p.I3yy) / 2.0
        + (p.m2 * p.r2com**2 + p.m3 * p.l2**2 + p.m3 * p.r3com**2) / 2.0
    )
    a2 = (p.I2yy - p.I2xx + p.m3 * p.l2**2 + p.m2 * p.r2com**2) / 2.0
    a23 = (p.I3yy - p.I3xx + p.m3 * p.r3com**2) / 2.0
    b = p.l2 * p.m3 * p.r3com
    return a0, a2, a23, b


def mass_matrix(q, params: ArmParameters):
    """M(q) of eq (8), Appendix 2 with corrections 1 and 2 (any scalar type).

    Returns:
        A 3 x 3 numpy array.
    """
    p = params
    a0, a2, a23, b = _m11_coefficients(p)
    q2, q3 = q[1], q[2]
    c3 = np.cos(q3)
    zero = 0.0 * q2
    # Appendix 2, M of eq (8), corrected.
    m11 = a0 + a2 * np.cos(2 * q2) + a23 * np.cos(2 * q2 + 2 * q3) + b * (c3 + np.cos(2 * q2 + q3))
    m22 = p.m3 * p.l2**2 + 2 * b * c3 + p.m2 * p.r2com**2 + p.m3 * p.r3com**2 + p.I2zz + p.I3zz
    m23 = p.m3 * p.r3com**2 + b * c3 + p.I3zz
    m33 = p.m3 * p.r3com**2 + p.I3zz + zero
    return np.array([[m11, zero, zero], [zero, m22, m23], [zero, m23, m33]])


def mass_matrix_partials(q, params: ArmParameters):
    """The analytic partials ``dM/dq_k`` of mass_matrix, k = 1, 2, 3.

    Returns:
        A list of three 3 x 3 numpy arrays.
    """
    _, a2, a23, b = _m11_coefficients(params)
    q2, q3 = q[1], q[2]
    s3 = np.sin(q3)
    s_2q2_q3 = np.sin(2 * q2 + q3)
    s_2q23 = np.sin(2 * q2 + 2 * q3)
    zero = 0.0 * q2
    dm11_dq2 = -2 * a2 * np.sin(2 * q2) - 2 * a23 * s_2q23 - 2 * b * s_2q2_q3
    dm11_dq3 = -2 * a23 * s_2q23 - b * (s3 + s_2q2_q3)
    dM_dq1 = np.full((3, 3), zero)
    dM_dq2 = np.full((3, 3), zero)
    dM_dq2[0, 0] = dm11_dq2
    dM_dq3 = np.full((3, 3), zero)
    dM_dq3[0, 0] = dm11_dq3
    dM_dq3[1, 1] = -2 * b * s3
    dM_dq3[1, 2] = dM_dq3[2, 1] = -b * s3
    return [dM_dq1, dM_dq2, dM_dq3]


def coriolis_vector(q, v, params: ArmParameters):
    """C(q, qdot) of eq (8), the Coriolis/centrifugal torques (any scalar type).

    Exact, from the Christoffel symbols of the first kind of the corrected M:
    ``C_i = sum_jk (dM_ij/dq_k - dM_jk/dq_i / 2) v_j v_k``.  Appendix 2's C
    with corrections 3 and 4.  Drake's ``CalcBiasTerm``.

    Returns:
        A length-3 numpy array.
    """
    dM = mass_matrix_partials(q, params)
    v = np.asarray(v)
    Mdot_v = sum(dM[k] @ v * v[k] for k in range(3))
    return np.array([Mdot_v[i] - 0.5 * v.dot(dM[i] @ v) for i in range(3)])


def gravity_compensation_eq12(q, params: ArmParameters):
    """tau_com of eq (12), as printed; it is G(q) of the upright arm.

    Returns:
        A length-3 numpy array.
    """
    p = params
    q2, q3 = q[1], q[2]
    c2, c23 = np.cos(q2), np.cos(q2 + q3)
    # eq (12)
    tau_com_2 = p.l3 / 2 * p.m3 * p.g * c23 + p.l2 / 2 * p.m2 * p.g * c2 + p.m3 * p.g * p.l2 * c2
    tau_com_3 = p.l3 / 2 * p.m3 * p.g * c23
    return np.array([0.0 * q2, tau_com_2, tau_com_3])


def gravity_vector(q, params: ArmParameters, gravity_sign: float):
    """G(q) of eq (8): eq (12) times the mount's gravity sign (correction 5).

    Eq (12) uses ``l_i / 2`` for the CoM distance, which is ``r_icom`` for
    uniform links; arm_parameters_from_geometry guarantees it.

    Args:
        q: joint angles.
        params: ArmParameters.
        gravity_sign: +1 upright (gravity along -z_A), -1 hanging (along
            +z_A); see gravity_sign_for_mount.

    Returns:
        A length-3 numpy array; Drake's tau_g is its negative.
    """
    return gravity_sign * gravity_compensation_eq12(q, params)


def inverse_dynamics(q, v, vdot, params: ArmParameters, gravity_sign: float):
    """The joint torques that produce ``vdot`` at state (q, v).

    Returns:
        tau of eq (8).
    """
    M = mass_matrix(q, params)
    # eq (8)
    return (
        M @ np.asarray(vdot)
        + coriolis_vector(q, v, params)
        + gravity_vector(q, params, gravity_sign)
    )


def forward_dynamics(q, v, tau, params: ArmParameters, gravity_sign: float):
    """qddot from eq (8) for applied joint torques ``tau`` (any scalar type).

    Solves ``M qddot = tau - (C + G)``, with ``C + G`` evaluated as
    inverse_dynamics at ``qddot = 0``.
    """
    bias = inverse_dynamics(q, v, np.zeros(3), params, gravity_sign)
    return _solve_3x3(mass_matrix(q, params), np.asarray(tau) - bias)


def _solve_3x3(A, b):
    """Solves A x = b for a 3 x 3 A by Cramer's rule (any scalar type)."""
    if A.dtype != object and np.asarray(b).dtype != object:
        return np.linalg.solve(A, b)

    def det(m):
        return (
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        )

    determinant = det(A)
    solution = []
    for column in range(3):
        replaced = [[b[i] if j == column else A[i][j] for j in range(3)] for i in range(3)]
        solution.append(det(replaced) / determinant)
    return np.array(solution)


# --- Appendix 2 exactly as printed: documentation only, see the tests. ---


def mass_matrix_as_printed(q, params: ArmParameters):
    """Appendix 2's M as printed (m11 with errors 1 and 2).

    ``m12 .. m33`` as printed are the correct ones (item 6), so they are taken
    from mass_matrix.
    """
    p = params
    q2, q3 = q[1], q[2]
    m11 = (
        (p.I2xx + p.I3xx + p.I2yy) / 2
        + p.I3yy
        + p.I1zz
        - (p.I3xx + p.I3yy + p.m3 * p.r3com**2) * np.cos(2 * q2 + 2 * q3) / 2
        + (p.l2**2 * p.m3 + p.m2 * p.r2com**2 + p.m3 * p.r3com**2) / 2
        + (p.I2yy - p.I2xx + p.l2**2 * p.m3 + p.m2 * p.r2com**2) * np.cos(2 * q2) / 2
        + p.l2 * p.m3 * p.r3com * np.cos(q3)
        + p.l2 * p.m3 * p.r3com * np.cos(2 * q2 + q3)
    )
    M = mass_matrix(q, params)
    M[0, 0] = m11
    return M


def coriolis_vector_as_printed(q, v, params: ArmParameters):
    """Appendix 2's C(q, qdot) as printed (errors 3 and 4)."""
    p = params
    q2, q3 = q[1], q[2]
    qd1, qd2, qd3 = v[0], v[1], v[2]
    l2, m2, m3, r2, r3 = p.l2, p.m2, p.m3, p.r2com, p.r3com
    s3, s_2q2 = np.sin(q3), np.sin(2 * q2)
    s_2q23, s_2q2_q3 = np.sin(2 * q2 + 2 * q3), np.sin(2 * q2 + q3)
    c1 = -qd1 * (
        (p.I2yy * qd2 - p.I2xx * qd2 + l2**2 * m3 * qd2 + m2 * qd2 * r2**2) * s_2q2
        + (
            p.I3yy * qd3
            + p.I3yy * qd2
            - p.I3xx * qd3
            - p.I3xx * qd2
            + m3 * qd2 * r3**2
            + m3 * qd3 * r3**2
        )
        * s_2q23
        + (2 * l2 * m3 * qd2 * r3 + l2 * m3 * qd2 * r3) * s_2q2_q3
        + l2 * m3 * qd3 * r3 * s3
    )
    c2 = (
        ((p.I2yy * qd1**2 - p.I2xx * qd1**2) * s_2q2) / 2
        - ((p.I3xx * qd1**2 + p.I3yy * qd1**2) * s_2q23) / 2
        + ((l2**2 * m3 * qd1**2 + m2 * qd1**2 * r2**2) * s_2q2) / 2
        + (m3 * qd1**2 * r3**2 * s_2q23) / 2
        - l2 * m3 * qd3**2 * r3 * s3
        + l2 * m3 * qd1**2 * r3 * s_2q2_q3
        - 2 * l2 * m3 * qd2 * qd3 * r3 * s3
    )
    c3 = (
        (p.I3yy * qd1**2 * s_2q23) / 2
        - (p.I3xx * qd1**2 * s_2q23) / 2
        + (m3 * qd1**2 * r3**2 * s_2q23) / 2
        + (l2 * m3 * qd1**2 * r3 * s3) / 2
        + l2 * m3 * qd2**2 * r3 * s3
        + (l2 * m3 * qd1**2 * r3 * s_2q2_q3) / 2
    )
    return np.array([c1, c2, c3])


def gravity_vector_as_printed(q, params: ArmParameters):
    """Appendix 2's G(q) as printed (error 5: it is -eq 12)."""
    p = params
    q2, q3 = q[1], q[2]
    c23 = np.cos(q2) * np.cos(q3) - np.sin(q2) * np.sin(q3)
    return np.array(
        [
            0.0 * q2,
            -p.m3 * p.g * (p.r3com * c23 + p.l2 * np.cos(q2)) - p.m2 * p.g * p.r2com * np.cos(q2),
            -p.m3 * p.g * p.r3com * c23,
        ]
    )
