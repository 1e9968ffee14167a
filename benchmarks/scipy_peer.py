"""The closed loop as a careful user would write it for scipy: plain ``math``.

The bench's speed peer.  ``tests/oracles/scipy_reference.py`` checks the
package's equations by calling the package's own model functions (which go
through ``pydrake.math`` scalar by scalar); a user who wants speed writes the
same closed loop with ``math`` on floats instead, which is what this is.  It
is a peer, not a second source of the model: its trajectories are held to the
package's in ``tests/test_scipy_peer.py``.  Equations:

- the quadrotor, Appendix 1 (eq 10) as printed, Omega = 0;
- its cascade controller, eqs (13)-(15), with the thrust guard of eq (13b) and
  the asin arguments clipped;
- the arm, eq (8) with the corrected M, C, G of Appendix 2 (the closed form of
  ``tests/oracles/arm_closed_form.py``, whose parameters it takes), the PD +
  gravity law of eq (11) saturated at the URDF effort limit;
- the IK planner, Appendix 3 with its corrections, of the CoM mapped to the
  nearest reachable point, holding the initial pose until the CoM enters the
  reach (a terminal ``solve_ivp`` event).

Only what the paper scenario uses: ``joint_velocity_reference: zero`` and a
mount whose gravity is along z_A.
"""

import math

import numpy as np

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ELBOW_SIGN, ArmKinematics
from recovery_drake.model.quadrotor_dynamics import HORIZONTAL_SIGN
from recovery_drake.scenario import Scenario
from tests.oracles import arm_closed_form
from tests.oracles.scipy_reference import ClosedLoopModel, urdf_effort_limits


class PlainClosedLoop:
    """``derivative(t, y, engaged)`` and the two event distances, in plain math.

    State ``y = [x (12, quadrotor in N), q (3), w (3)]``, as in
    scipy_reference.ClosedLoopModel, whose simulate() drives either.
    """

    def __init__(self, scenario: Scenario):
        if scenario.joint_velocity_reference != "zero":
            raise ValueError("the plain peer implements joint_velocity_reference: zero only")
        self.scenario = scenario
        X_NA = scenario.arm_mount.GetDeterministicValue()
        X_AN = X_NA.inverse()
        self._R_AN = [list(row) for row in X_AN.rotation().matrix()]
        self._p_AN = list(X_AN.translation())
        self._R_NA = [list(row) for row in X_NA.rotation().matrix()]
        self._p_NA = list(X_NA.translation())
        kinematics = ArmKinematics()
        self.l1, self.l2, self.l3, self.reach = (
            kinematics.l1,
            kinematics.l2,
            kinematics.l3,
            kinematics.reach,
        )
        self.p_AS = list(kinematics.p_AS())
        p = arm_closed_form.arm_parameters_from_geometry((self.l1, self.l2, self.l3))
        self.gravity_sign = arm_closed_form.gravity_sign_for_mount(X_NA)
        # Appendix 2's M, C (Christoffel symbols of the corrected M) and eq (12).
        self.a0, self.a2, self.a23, self.b = arm_closed_form._m11_coefficients(p)
        self.m22_0 = p.m3 * p.l2**2 + p.m2 * p.r2com**2 + p.m3 * p.r3com**2 + p.I2zz + p.I3zz
        self.m23_0 = p.m3 * p.r3com**2 + p.I3zz
        self.m33 = p.m3 * p.r3com**2 + p.I3zz
        self.g2_23 = p.l3 / 2 * p.m3 * p.g
        self.g2_2 = p.l2 / 2 * p.m2 * p.g + p.m3 * p.g * p.l2
        self.effort = [float(v) for v in urdf_effort_limits()]
        self.kp = [float(v) for v in scenario.arm_gains.kp]
        self.kd = [float(v) for v in scenario.arm_gains.kd]
        self.hold = [float(v) for v in scenario.arm_initial_positions_rad]
        self.elbow = ELBOW_SIGN[scenario.elbow_branch]
        self.target = [
            *map(float, scenario.rally_point_m),
            *map(float, scenario.rally_velocity_m_per_s),
        ]
        self.wind = [float(v) for v in scenario.wind_force_N]
        self.sign = HORIZONTAL_SIGN[scenario.horizontal_model]
        q = scenario.quadrotor
        self.m, self.Ixx, self.Iyy, self.Izz = q.mass_kg, q.Ixx_kg_m2, q.Iyy_kg_m2, q.Izz_kg_m2
        self.g = frames.GRAVITY_M_PER_S2
        k = scenario.cascade_gains
        self.K_z, self.K_xy = list(k.K_z), list(k.K_xy)
        self.K_roll, self.K_pitch, self.K_yaw = (
            list(k.K_tau_roll),
            list(k.K_tau_pitch),
            list(k.K_tau_yaw),
        )
        self.min_cos_tilt = k.min_cos_tilt

    # The start is no part of the right-hand side: the oracle's, shared.
    initial_state = ClosedLoopModel.initial_state

    def _p_A(self, x, y, z):
        R, p = self._R_AN, self._p_AN
        return [R[i][0] * x + R[i][1] * y + R[i][2] * z + p[i] for i in range(3)]

    def derivative(self, t, y, engaged: bool):
        phi, theta, psi, p, q, r, x, yy, z, vx, vy, vz, q1, q2, q3, w1, w2, w3 = y.tolist()
        sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        sp, cp = math.sin(psi), math.cos(psi)
        d = self.target
        # eq (13a), (13b) with the thrust guard
        u_z = self.K_z[0] * (d[2] - z) + self.K_z[1] * (d[5] - vz)
        cos_tilt = min(max(cf * ct, self.min_cos_tilt), 1.0)
        F = max(self.m * (self.g - u_z) / cos_tilt, 0.0)
        # eq (14a), eqs (15a)-(15c)
        u_xd = self.sign * (self.K_xy[0] * (d[0] - x) + self.K_xy[1] * (d[3] - vx))
        u_yd = self.sign * (self.K_xy[0] * (d[1] - yy) + self.K_xy[1] * (d[4] - vy))
        phi_d = math.asin(min(max(sp * u_xd - cp * u_yd, -1.0), 1.0))
        theta_d = math.asin(min(max((cp * u_xd + sp * u_yd) / math.cos(phi_d), -1.0), 1.0))
        tau_x = self.K_roll[0] * (phi_d - phi) - self.K_roll[1] * p
        tau_y = self.K_pitch[0] * (theta_d - theta) - self.K_pitch[1] * q
        tau_z = self.K_yaw[0] * (0.0 - psi) - self.K_yaw[1] * r
        # Appendix 1
        tt = st / ct
        m = self.m
        xdot = [
            p + q * sf * tt + r * cf * tt,
            q * cf - r * sf,
            (q * sf + r * cf) / ct,
            ((self.Iyy - self.Izz) * q * r + tau_x) / self.Ixx,
            ((self.Izz - self.Ixx) * p * r + tau_y) / self.Iyy,
            ((self.Ixx - self.Iyy) * p * q + tau_z) / self.Izz,
            vx,
            vy,
            vz,
            self.sign * (cf * st * cp + sf * sp) * F / m + self.wind[0] / m,
            self.sign * (cf * st * sp - sf * cp) * F / m + self.wind[1] / m,
            self.g - cf * ct * F / m + self.wind[2] / m,
        ]
        # Appendix 3: IK of the CoM mapped into the reach, or the hold pose.
        if engaged:
            a = self._p_A(x, yy, z)
            o = [a[i] - self.p_AS[i] for i in range(3)]
            distance = math.sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2])
            if distance > self.reach:
                scale = self.reach / max(distance, 1e-9)
                a = [self.p_AS[i] + o[i] * scale for i in range(3)]
            rho = math.sqrt(a[0] * a[0] + a[1] * a[1])
            qd1 = math.atan2(a[1], a[0]) if rho > 1e-9 else q1
            dz = a[2] - self.l1
            c3 = (rho * rho + dz * dz - self.l2**2 - self.l3**2) / (2 * self.l2 * self.l3)
            qd3 = self.elbow * math.acos(min(max(c3, -1.0), 1.0))
            qd2 = math.atan2(dz, rho) - math.atan2(
                self.l3 * math.sin(qd3), self.l2 + self.l3 * math.cos(qd3)
            )
            qd = (qd1, qd2, qd3)
        else:
            qd = self.hold
        # eq (12) times the mount's sign: G(q); eq (11), saturated
        c2, c23 = math.cos(q2), math.cos(q2 + q3)
        G2 = self.gravity_sign * (self.g2_23 * c23 + self.g2_2 * c2)
        G3 = self.gravity_sign * self.g2_23 * c23
        qs, ws, Gs = (q1, q2, q3), (w1, w2, w3), (0.0, G2, G3)
        tau = [
            min(
                max(self.kp[i] * (qd[i] - qs[i]) - self.kd[i] * ws[i] + Gs[i], -self.effort[i]),
                self.effort[i],
            )
            for i in range(3)
        ]
        # eq (8): M qdd = tau - C - G, M = [[m11, 0, 0], [0, m22, m23], [0, m23, m33]]
        s3, c3q = math.sin(q3), math.cos(q3)
        s_2q23, s_2q2q3 = math.sin(2 * q2 + 2 * q3), math.sin(2 * q2 + q3)
        b = self.b
        m11 = (
            self.a0
            + self.a2 * math.cos(2 * q2)
            + self.a23 * math.cos(2 * q2 + 2 * q3)
            + b * (c3q + math.cos(2 * q2 + q3))
        )
        m22 = self.m22_0 + 2 * b * c3q
        m23 = self.m23_0 + b * c3q
        d11_2 = -2 * self.a2 * math.sin(2 * q2) - 2 * self.a23 * s_2q23 - 2 * b * s_2q2q3
        d11_3 = -2 * self.a23 * s_2q23 - b * (s3 + s_2q2q3)
        C1 = d11_2 * w1 * w2 + d11_3 * w1 * w3
        C2 = -2 * b * s3 * w2 * w3 - b * s3 * w3 * w3 - 0.5 * d11_2 * w1 * w1
        C3 = -0.5 * d11_3 * w1 * w1 + b * s3 * w2 * w2
        r1, r2, r3 = tau[0] - C1, tau[1] - C2 - G2, tau[2] - C3 - G3
        det = m22 * self.m33 - m23 * m23
        wdot = [r1 / m11, (self.m33 * r2 - m23 * r3) / det, (m22 * r3 - m23 * r2) / det]
        return np.array([*xdot, w1, w2, w3, *wdot])

    def distance_outside_reach(self, t, y) -> float:
        a = self._p_A(y[6], y[7], y[8])
        o = [a[i] - self.p_AS[i] for i in range(3)]
        return math.sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]) - self.reach

    def distance_outside_capture(self, t, y) -> float:
        q1, q2, q3 = y[12], y[13], y[14]
        radial = self.l2 * math.cos(q2) + self.l3 * math.cos(q2 + q3)
        height = self.l2 * math.sin(q2) + self.l3 * math.sin(q2 + q3)
        tip_A = (math.cos(q1) * radial, math.sin(q1) * radial, self.l1 + height)
        R, p = self._R_NA, self._p_NA
        tip_N = [
            R[i][0] * tip_A[0] + R[i][1] * tip_A[1] + R[i][2] * tip_A[2] + p[i] for i in range(3)
        ]
        offset = [tip_N[i] - y[6 + i] for i in range(3)]
        distance = math.sqrt(offset[0] ** 2 + offset[1] ** 2 + offset[2] ** 2)
        return distance - self.scenario.capture_radius_m
