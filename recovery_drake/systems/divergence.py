"""When a run has diverged: the limits and the Simulator monitor that applies them."""

import math

import numpy as np
from pydrake.systems.framework import Diagram, EventStatus

from recovery_drake.model.state import (
    BODY_RATES,
    JOINT_RATES,
    POSITION,
    ArmState,
    QuadrotorState,
)
from recovery_drake.scenario import Scenario
from recovery_drake.systems.names import ARM_PLANT, QUADROTOR

# Past these a run is stopped as diverged.  A joint rate five times the URDF's
# velocity limit: the arm's loop has gone unstable (rad/s).
MAX_JOINT_RATE_RAD_PER_S = 50.0
# A body rate of 16 turns a second: the attitude loop has gone unstable (rad/s).
MAX_BODY_RATE_RAD_PER_S = 100.0
# Appendix 1's rows 1-3 divide by cos(theta): at theta = +-90 deg the ZYX Euler
# angles are singular and the 12-state no longer describes the attitude.
MIN_ABS_COS_PITCH = 1e-3
# The quadrotor this much farther from the rally point than it started: it has
# flown or fallen away for good (m).
MAX_EXTRA_DISTANCE_M = 100.0


_THETA = QuadrotorState.get_fields().index("theta")
# A monitor's usual answer, made once: building an EventStatus costs a pybind call.
_SUCCEEDED = EventStatus.Succeeded()


class SimulationDiverged(RuntimeError):
    """The state left the model's domain (see DivergenceMonitor), or Drake failed."""


class DivergenceMonitor:
    """A Simulator monitor that stops a run whose state left the model's domain.

    It fails on a non-finite quadrotor or arm state; at the pitch singularity
    of the Euler angles (``|cos theta| < MIN_ABS_COS_PITCH``, where Appendix 1
    is undefined); when a body rate passes MAX_BODY_RATE_RAD_PER_S or a joint
    rate MAX_JOINT_RATE_RAD_PER_S (a loop has gone unstable); and when the
    quadrotor is more than MAX_EXTRA_DISTANCE_M farther from the rally point
    than it started.  A large tilt alone is no divergence: past the thrust
    guard of eq (13b) the controller holds no altitude, but a run that starts
    tilted and rights itself is a valid run.  The reason is kept in
    ``failure`` for the caller's error message.

    Args:
        diagram: the root diagram the Simulator runs.
        recovery_diagram: the recovery diagram inside it (or the root itself).
        scenario: the scenario (rally point, initial state).
    """

    def __init__(self, diagram: Diagram, recovery_diagram: Diagram, scenario: Scenario):
        self._diagram = diagram
        quadrotor = recovery_diagram.GetSubsystemByName(QUADROTOR)
        plant = recovery_diagram.GetSubsystemByName(ARM_PLANT)
        self._rally_point = [float(v) for v in scenario.rally_point_m]
        self._max_distance = flew_away_distance(scenario)
        self.failure = None
        # Where the quadrotor's 12-state and the arm's [q, v] sit in the root
        # context's continuous state: found once by writing 0, 1, 2, ... into
        # a context and reading the two back, so that each step reads one
        # vector instead of walking to two subsystem contexts.
        context = diagram.CreateDefaultContext()
        state = context.get_mutable_continuous_state_vector()
        state.SetFromVector(np.arange(state.size(), dtype=float))
        quadrotor_context = quadrotor.GetMyContextFromRoot(context)
        self._quadrotor_index = (
            quadrotor_context.get_continuous_state_vector().CopyToVector().astype(int)
        )
        self._arm_index = plant.GetPositionsAndVelocities(
            plant.GetMyContextFromRoot(context)
        ).astype(int)
        self._theta_index = int(self._quadrotor_index[_THETA])
        self._body_rates = self._quadrotor_index[BODY_RATES].tolist()
        self._position = self._quadrotor_index[POSITION].tolist()
        self._joint_rates = self._arm_index[JOINT_RATES].tolist()

    def state_of(self, root_context) -> np.ndarray:
        """The quadrotor's 12-state and the arm's [q, w] in a root context."""
        state = root_context.get_continuous_state_vector().CopyToVector()
        return np.concatenate([state[self._quadrotor_index], state[self._arm_index]])

    def _fail(self, message: str):
        self.failure = message
        # The status names the root diagram: naming a Python leaf system here
        # crashes pydrake 1.51 when the Simulator formats its message.
        return EventStatus.Failed(self._diagram, message)

    def __call__(self, root_context):
        state = root_context.get_continuous_state_vector().CopyToVector()
        # Every step passes here: one pass over plain floats tests all the
        # limits below, and the checks that name the quantity run only once
        # one is broken.
        values = state.tolist()
        if all(map(math.isfinite, values)):
            theta = values[self._theta_index]
            rates_ok = all(abs(values[i]) <= MAX_BODY_RATE_RAD_PER_S for i in self._body_rates)
            joints_ok = all(abs(values[i]) <= MAX_JOINT_RATE_RAD_PER_S for i in self._joint_rates)
            position = [values[i] for i in self._position]
            if (
                rates_ok
                and joints_ok
                and abs(math.cos(theta)) >= MIN_ABS_COS_PITCH
                and math.dist(position, self._rally_point) <= self._max_distance
            ):
                return _SUCCEEDED
        return self._check(
            root_context.get_time(), state[self._quadrotor_index], state[self._arm_index]
        )

    def _check(self, time, x, arm):
        found = divergence(time, x, arm, self._rally_point, self._max_distance)
        if found is None:
            return EventStatus.Succeeded()
        return self._fail(found[1])


# Why a run diverged: the reason codes of divergence() and of the outcome port
# (systems/outcome.py), in this order.
DIVERGENCE_REASONS = (
    "non_finite_state",
    "pitch_singularity",
    "body_rate",
    "joint_rate",
    "flew_away",
    "simulation_failed",
)


def divergence(time, x, arm, rally_point, max_distance):
    """Whether a state has left the model's domain (DivergenceMonitor's limits).

    Args:
        time: the state's time (s).
        x: the quadrotor 12-state; arm: the arm's [q, w].
        rally_point: the rally point in N; max_distance: the distance from it
            past which the quadrotor has flown away (m).

    Returns:
        None, or (a DIVERGENCE_REASONS entry, the one-line message naming the
        quantity and the time).
    """
    for name, value in zip(QuadrotorState.get_fields(), x, strict=True):
        if not math.isfinite(value):
            return "non_finite_state", f"quadrotor {name} = {value} at t = {time:.4f} s"
    for name, value in zip(ArmState.get_fields(), arm, strict=True):
        if not math.isfinite(value):
            return "non_finite_state", f"arm {name} = {value} at t = {time:.4f} s"
    s = QuadrotorState(x)
    if abs(math.cos(s.theta)) < MIN_ABS_COS_PITCH:
        return "pitch_singularity", (
            f"quadrotor pitch theta = {s.theta:.4f} rad at t = {time:.4f} s reached the "
            "Euler-angle singularity (+-90 deg), where Appendix 1 is undefined"
        )
    joints = ArmState(arm)
    for view, names, limit, what, loop, reason in (
        (
            s,
            ("p", "q", "r"),
            MAX_BODY_RATE_RAD_PER_S,
            "quadrotor body rate",
            "attitude",
            "body_rate",
        ),
        (joints, ("w1", "w2", "w3"), MAX_JOINT_RATE_RAD_PER_S, "arm", "arm", "joint_rate"),
    ):
        for name in names:
            value = getattr(view, name)
            if abs(value) > limit:
                return reason, (
                    f"{what} {name} = {value:.1f} rad/s at t = {time:.4f} s exceeds "
                    f"{limit:g} rad/s: the {loop} diverged"
                )
    distance = math.dist((s.x, s.y, s.z), rally_point)
    if distance > max_distance:
        return "flew_away", (
            f"quadrotor {distance:.1f} m from the rally point at t = {time:.4f} s, "
            f"{MAX_EXTRA_DISTANCE_M:g} m farther than it started: it flew away"
        )
    return None


def flew_away_distance(scenario: Scenario) -> float:
    """The distance from the rally point past which the quadrotor has flown away (m)."""
    start = QuadrotorState(scenario.quadrotor_initial_state.to_vector())
    rally_point = np.array(scenario.rally_point_m, dtype=float)
    return float(np.linalg.norm(np.array([start.x, start.y, start.z]) - rally_point)) + (
        MAX_EXTRA_DISTANCE_M
    )
