"""An independent scipy ``solve_ivp`` model of the recovery system's closed loop.

The same equations as the Drake diagram (recovery_drake.recovery_diagram), but
with none of its machinery: no MultibodyPlant, no systems, no witness
functions.  It reuses only the pure functions that *define* the model:

- the quadrotor, Appendix 1: ``quadrotor_dynamics.quadrotor_state_derivative``;
- its cascade controller, eqs (13)-(15): ``cascade_controller.cascade_control_law``;
- the arm, eq (8) in closed form: ``arm_closed_form`` (M, C, G of Appendix 2
  with its corrections, instead of Drake's MultibodyPlant);
- the arm controller, eq (11): ``tau = Kp (q_d - q) + Kd (w_d - w) + tau_com``
  with ``tau_com = G(q)`` of the mount (eq 12 for the upright arm, -eq 12 for
  the hanging arm of the paper scenario), saturated at the URDF effort limit;
- the IK planner, Appendix 3: ``arm_kinematics.ArmKinematics.inverse`` of
  ``nearest_reachable`` of the quadrotor's CoM.  Until the CoM enters the
  reach (the sphere of radius ``l2 + l3`` about the shoulder S) the arm holds
  its initial configuration; the entry is a terminal ``solve_ivp`` event, after
  which the integration restarts engaged from the event state.  A second,
  non-terminal event records the capture time (assumption 8).

State ``y = [x (12, quadrotor in N), q (3), w (3)]``.
"""

import functools
import math
import time
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ELBOW_SIGN, ArmKinematics
from recovery_drake.model.cascade_law import cascade_control_law
from recovery_drake.model.quadrotor_dynamics import HORIZONTAL_SIGN, quadrotor_state_derivative
from recovery_drake.scenario import Scenario
from recovery_drake.systems.arm_plant import ARM_JOINT_NAMES, models_directory
from recovery_drake.systems.cascade_controller import cascade_parameter_vector
from tests.oracles import arm_closed_form

QUADROTOR = slice(0, 12)
POSITIONS = slice(12, 15)
VELOCITIES = slice(15, 18)
STATE_SIZE = 18


def urdf_effort_limits() -> np.ndarray:
    """The ``effort`` limits of the arm's joints, read from the URDF text."""
    root = ElementTree.parse(models_directory() / "recovery_arm.urdf").getroot()
    limits = {
        joint.get("name"): float(joint.find("limit").get("effort"))
        for joint in root.iter("joint")
        if joint.find("limit") is not None
    }
    return np.array([limits[name] for name in ARM_JOINT_NAMES])


@dataclass
class ReferenceResult:
    """One scipy run."""

    method: str
    rtol: float
    atol: float
    t_final: float
    state: np.ndarray  # y at t_final, (18,)
    scope_entry_time_s: float  # NaN if never entered
    capture_time_s: float  # NaN if never captured
    nfev: int
    njev: int
    wall_time_s: float
    times: np.ndarray = None  # the requested t_eval samples, if any
    trajectory: np.ndarray = None  # (len(times), 18) states at those samples

    @property
    def quadrotor_position(self) -> np.ndarray:
        return self.state[6:9]

    @property
    def arm_positions(self) -> np.ndarray:
        return self.state[POSITIONS]


class ClosedLoopModel:
    """The closed-loop right-hand side of a scenario."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.X_NA = scenario.arm_mount.GetDeterministicValue()
        # Point and vector maps between N and A, from X_NA directly.
        X_AN = self.X_NA.inverse()
        self._R_AN, self._p_AN = X_AN.rotation().matrix(), X_AN.translation()
        self._R_NA, self._p_NA = self.X_NA.rotation().matrix(), self.X_NA.translation()
        self.kinematics = ArmKinematics()
        self.params = arm_closed_form.arm_parameters_from_geometry(
            (self.kinematics.l1, self.kinematics.l2, self.kinematics.l3)
        )
        self.gravity_sign = arm_closed_form.gravity_sign_for_mount(self.X_NA)
        self.effort_limits = urdf_effort_limits()
        self.kp = np.array(scenario.arm_gains.kp, dtype=float)
        self.kd = np.array(scenario.arm_gains.kd, dtype=float)
        self.hold_positions = np.array(scenario.arm_initial_positions_rad, dtype=float)
        self.elbow_sign = ELBOW_SIGN[scenario.elbow_branch]
        self.jacobian_reference = scenario.joint_velocity_reference == "jacobian"
        self.x_desired = np.concatenate(
            [scenario.rally_point_m, scenario.rally_velocity_m_per_s]
        ).astype(float)
        self.wind = np.array(scenario.wind_force_N, dtype=float)
        self.horizontal_sign = HORIZONTAL_SIGN[scenario.horizontal_model]
        self.cascade_parameters = cascade_parameter_vector(
            scenario.cascade_gains, scenario.quadrotor.mass_kg
        )
        quadrotor = scenario.quadrotor
        self.quadrotor_constants = dict(
            mass=quadrotor.mass_kg,
            Ixx=quadrotor.Ixx_kg_m2,
            Iyy=quadrotor.Iyy_kg_m2,
            Izz=quadrotor.Izz_kg_m2,
            Jr=quadrotor.Jr_kg_m2,
            gravity=frames.GRAVITY_M_PER_S2,
            horizontal_sign=self.horizontal_sign,
        )

    def initial_state(self) -> np.ndarray:
        s = self.scenario
        return np.concatenate(
            [
                s.quadrotor_initial_state.to_vector(),
                s.arm_initial_positions_rad,
                s.arm_initial_velocities_rad_per_s,
            ]
        ).astype(float)

    def p_A_quadrotor(self, y) -> np.ndarray:
        return self._R_AN @ y[6:9] + self._p_AN

    def desired_joint_state(self, y, engaged: bool):
        """The IK planner: (q_d, w_d)."""
        if not engaged:
            return self.hold_positions, np.zeros(3)
        kinematics = self.kinematics
        target = kinematics.nearest_reachable(self.p_A_quadrotor(y))
        q_d = kinematics.inverse(target, self.elbow_sign, y[12])
        if self.jacobian_reference:
            w_d = kinematics.joint_velocities(q_d, self._R_AN @ y[9:12])
        else:
            w_d = np.zeros(3)
        return q_d, w_d

    def joint_torque(self, y, engaged: bool) -> np.ndarray:
        """Eq (11) with tau_com = G(q), saturated at the effort limits."""
        q, w = y[POSITIONS], y[VELOCITIES]
        q_d, w_d = self.desired_joint_state(y, engaged)
        tau_com = arm_closed_form.gravity_vector(q, self.params, self.gravity_sign)
        tau = self.kp * (q_d - q) + self.kd * (w_d - w) + tau_com
        return np.clip(tau, -self.effort_limits, self.effort_limits)

    def derivative(self, t, y, engaged: bool) -> np.ndarray:
        x = y[QUADROTOR]
        u = cascade_control_law(
            x,
            self.x_desired,
            self.cascade_parameters,
            self.horizontal_sign,
        )
        xdot = quadrotor_state_derivative(x, u, self.wind, **self.quadrotor_constants)
        q, w = y[POSITIONS], y[VELOCITIES]
        wdot = arm_closed_form.forward_dynamics(
            q, w, self.joint_torque(y, engaged), self.params, self.gravity_sign
        )
        return np.concatenate([xdot, w, wdot])

    def distance_outside_reach(self, t, y) -> float:
        offset = self.p_A_quadrotor(y) - self.kinematics.p_AS()
        return float(np.linalg.norm(offset)) - self.kinematics.reach

    def tip_position(self, y) -> np.ndarray:
        """p_NT, the arm tip in N."""
        return self._R_NA @ self.kinematics.forward(y[POSITIONS]) + self._p_NA

    def distance_outside_capture(self, t, y) -> float:
        distance = float(np.linalg.norm(self.tip_position(y) - y[6:9]))
        return distance - self.scenario.capture_radius_m


def simulate(
    scenario: Scenario,
    method: str = "LSODA",
    rtol: float = None,
    atol: float = None,
    duration_s: float = None,
    t_eval=None,
    model_class=None,
) -> ReferenceResult:
    """Integrates the closed loop of ``scenario`` with ``solve_ivp``.

    Args:
        scenario: a validated Scenario.
        method: a solve_ivp method ("LSODA", "BDF", "RK45", ...).
        rtol, atol: tolerances; both default to simulator_config.accuracy.
        duration_s: overrides scenario.duration_s.
        t_eval: optional sample times in [0, duration] at which to also
            return the state (``times``, ``trajectory``).
        model_class: the right-hand side's class (default ClosedLoopModel;
            benchmarks/scipy_peer.PlainClosedLoop is the same in plain math).

    Returns:
        The ReferenceResult at ``t = duration``.
    """
    accuracy = scenario.simulator_config.accuracy
    rtol = accuracy if rtol is None else rtol
    atol = accuracy if atol is None else atol
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    model = (ClosedLoopModel if model_class is None else model_class)(scenario)

    def enters_reach(t, y):
        return model.distance_outside_reach(t, y)

    enters_reach.terminal = True
    enters_reach.direction = -1.0

    def captured(t, y):
        return model.distance_outside_capture(t, y)

    captured.terminal = False
    captured.direction = -1.0

    start = time.perf_counter()
    y = model.initial_state()
    t = 0.0
    nfev = njev = 0
    entry_time = capture_time = math.nan
    t_eval = None if t_eval is None else np.asarray(t_eval, dtype=float)
    sampled_times, sampled_states = [], []
    # The planner's initialization event: engaged at once if already inside.
    engaged = model.distance_outside_reach(t, y) <= 0.0
    if engaged:
        entry_time = 0.0
    if model.distance_outside_capture(t, y) <= 0.0:
        capture_time = 0.0
    while t < duration:
        events = [captured] if engaged else [enters_reach, captured]
        segment_t_eval = None
        if t_eval is not None:
            # Each sample once: the first segment takes [0, t_event], the next (t_event, ...].
            after = t_eval >= t if not sampled_times else t_eval > t
            segment_t_eval = t_eval[after & (t_eval < duration)]
            # The end point is always evaluated: it is the final state.
            segment_t_eval = np.append(segment_t_eval, duration)
        solution = solve_ivp(
            functools.partial(model.derivative, engaged=engaged),
            (t, duration),
            y,
            method=method,
            rtol=rtol,
            atol=atol,
            events=events,
            t_eval=segment_t_eval,
        )
        if solution.status < 0:
            raise RuntimeError(f"solve_ivp {method} failed at t = {t}: {solution.message}")
        nfev += solution.nfev
        if t_eval is not None:
            keep = solution.t < duration
            if solution.status == 0 and np.any(t_eval == duration):
                keep[-1] = True
            sampled_times.append(solution.t[keep])
            sampled_states.append(solution.y.T[keep])
        njev += solution.njev
        capture_events = solution.t_events[-1]
        if math.isnan(capture_time) and capture_events.size:
            capture_time = float(capture_events[0])
        if solution.status == 1:  # the reach event: continue engaged from it
            t = float(solution.t_events[0][0])
            y = solution.y_events[0][0]
            engaged = True
            entry_time = t
        else:
            t = float(solution.t[-1])
            y = solution.y[:, -1]
    return ReferenceResult(
        method=method,
        rtol=rtol,
        atol=atol,
        t_final=t,
        state=np.array(y),
        scope_entry_time_s=entry_time,
        capture_time_s=capture_time,
        nfev=nfev,
        njev=njev,
        wall_time_s=time.perf_counter() - start,
        times=np.concatenate(sampled_times) if t_eval is not None else None,
        trajectory=np.vstack(sampled_states) if t_eval is not None else None,
    )
