"""The predictive intercept planner: the tip meets the quadrotor on its path.

Not in the paper.  The paper's planner (ik_planner.py) waits until the
quadrotor is inside the reach and then chases its current position, so the
tip arrives late and the catch comes 1.6 s after the entry.  This planner
forecasts the quadrotor's path from what the controllers see, with the
quadrotor's known closed loop (model/intercept.py, accurate to millimetres
over 1.5 s once the flight has settled), and puts the tip on that path ahead
of the quadrotor, moving along it, so that the quadrotor catches up with a
tip that moves nearly as it does:

1. **Move** (every ``planning_period_s``, a periodic discrete update, until
   the meeting): the meeting time ``t_m`` is the first forecast time at which
   the point ``lead_s`` ahead on the path, ``p(t_m + lead_s)``, is
   ``reach_margin_m`` inside the reach.  The arm goes there on a cubic
   Hermite spline in joint space (Drake's PiecewisePolynomial) from the
   current reference, ending on the IK of that point (Appendix 3,
   arm_kinematics) with the joint rates of the lead phase's velocity (the
   damped inverse of the arm's Jacobian).  A meeting whose spline would
   exceed ``speed_limit_fraction`` of a joint's speed limit or
   ``torque_limit_fraction`` of its effort limit (the plant's inverse
   dynamics along it, gravity included) is moved later, sample by sample of
   the forecast.  Within ``freeze_s`` of the meeting the plan is kept.
2. **Converge** (from ``t_m``): the tip's reference is the forecast point
   ``delta(t)`` ahead on the path from the current state, with the lead
   ``delta = lead_s (1 - (t - t_m) / converge_s)^2`` shrinking to zero: the
   tip slides back along the path to meet the quadrotor, their relative
   speed about ``|v| |d delta / dt|`` and falling as they close.
3. **Track** (from ``t_m + converge_s``, ``delta = 0``, or at once when the
   tip comes within the capture radius of the seen quadrotor): the reference
   is the quadrotor's seen position, as the paper's, with its velocity.

Along the spline and the convergence, the reference sent to eq (11) is the
joint trajectory plus ``Kp^-1 (M vdot + C v)``, so that on the trajectory
the PD + gravity torque is its inverse dynamics: a feedforward through the
stiffness (eq 11 is unchanged, and the arm does not lag its plan; without
it the tip trailed its reference by 1 to 2 cm).

Why a spline and not an optimisation: both ends of the move are fixed by the
meeting, a cubic meets them exactly in closed form, and checking the limits
costs a few inverse-dynamics calls every 50 ms; a receding-horizon
MathematicalProgram on the arm's nonlinear dynamics would put a solver in the
loop of every sample of a sweep for the same end conditions.

A float-only LeafSystem (the spline and the inverse dynamics are
double-valued); ``desired_state`` and ``scope_entry`` are as the paper
planner's, so the rest of the diagram is unchanged.
"""

import math

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ELBOW_SIGN, ArmKinematics
from recovery_drake.model.intercept import forecast_states, forecast_transitions
from recovery_drake.model.state import (
    ARM_JOINT_COUNT,
    ARM_STATE_SIZE,
    JOINT_ANGLES,
    POSITION,
    QUADROTOR_STATE_SIZE,
    VELOCITY,
    ArmState,
)
from recovery_drake.scenario import PredictivePlannerParameters
from recovery_drake.systems.event_latch import EventLatch

# The plan's modes: before the first plan, on the spline, converging and
# tracking (from the meeting on; the reference's lead then tells which).
HOLD, MOVING, MEETING, CAUGHT = 0.0, 1.0, 2.0, 3.0
# The plan, held in discrete state: the mode, the spline's start time and
# the meeting time, and the spline's end states.
_MODE, _T0, _T1 = 0, 1, 2
_Q0 = slice(3, 6)
_V0 = slice(6, 9)
_Q1 = slice(9, 12)
_V1 = slice(12, 15)
PLAN_SIZE = 15
# Samples of a spline at which the limits are checked.
_LIMIT_SAMPLES = 9
# The convergence's forecast is interpolated between transitions this far apart (s).
_FINE_STEP_S = 0.002
# The time constant of the estimate of the acceleration the model leaves out (s).
DISTURBANCE_TIME_CONSTANT_S = 0.5
# The observer's discrete state: that estimate (along N), the seen state and
# the time of the last planning step, and whether there was one.
_C_HAT = slice(0, 3)
_X_PREV = slice(3, 15)
_T_PREV, _HAS_PREV = 15, 16
OBSERVER_SIZE = 17


class InterceptPlanner(LeafSystem):
    """Desired joint state that meets the quadrotor on its forecast path.

    .. pydrake_system::

        name: InterceptPlanner
        input_ports:
        - quadrotor_state
        - arm_state
        output_ports:
        - desired_state
        - scope_entry

    Args:
        plant: the finalized arm MultibodyPlant (its inverse dynamics and
            limits check the plan; the planner keeps a context of its own).
        X_NA: the arm mount.
        forecast_model: ``(A, c, x_h)``, the quadrotor's closed loop
            linearised at hover on its target (model/intercept.py).
        arm_stiffness: eq (11)'s Kp (the diagonal), for the reference's
            feedforward (below).
        parameters: PredictivePlannerParameters.
        hold_positions: the arm's configuration before the first plan.
        elbow_branch: ``"positive"`` or ``"negative"`` (the IK's q3 sign).
        link_lengths_m: the arm's link lengths (from the plant).
        check_every_step: test the scope entry at every step (a sampled
            estimate jumps into the reach between steps).
        capture_radius_m: once the tip is this close to the seen quadrotor
            (assumption 8's capture), it follows the quadrotor and leads it
            no more: a gripper holds it (with the lead, the tip pulled the
            held quadrotor along the path past the grasp's 40 N).
    """

    def __init__(
        self,
        plant,
        X_NA: RigidTransform,
        forecast_model,
        arm_stiffness,
        parameters: PredictivePlannerParameters = None,
        hold_positions=(0.0, 0.0, 0.0),
        elbow_branch: str = "positive",
        link_lengths_m=None,
        check_every_step: bool = False,
        capture_radius_m: float = 0.05,
    ):
        LeafSystem.__init__(self)
        self._capture_radius = float(capture_radius_m)
        if elbow_branch not in ELBOW_SIGN:
            raise ValueError(f"elbow_branch must be one of {sorted(ELBOW_SIGN)}")
        self._parameters = parameters if parameters is not None else PredictivePlannerParameters()
        p = self._parameters
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._forces = MultibodyForces(plant)
        self._speed_limits = p.speed_limit_fraction * np.abs(plant.GetVelocityUpperLimits())
        self._torque_limits = p.torque_limit_fraction * np.abs(plant.GetEffortUpperLimits())
        self._stiffness = np.asarray(arm_stiffness, float)
        self._mount = frames.ArmMount(X_NA)
        self._A, self._c, self._x_h = (np.asarray(m, float) for m in forecast_model)
        step = p.planning_period_s
        self._lead_steps = int(round(p.lead_s / step))
        count = int(np.floor((p.horizon_s + p.lead_s) / step + 1e-9)) + 1
        self._times = step * np.arange(count)
        self._transitions = forecast_transitions(self._A, self._c, step, count)
        # The convergence's forecast, on a finer grid over [0, lead_s].
        self._fine_step = _FINE_STEP_S
        fine_count = int(np.ceil(p.lead_s / _FINE_STEP_S - 1e-9)) + 2
        self._fine_times = _FINE_STEP_S * np.arange(fine_count)
        self._fine = forecast_transitions(self._A, self._c, _FINE_STEP_S, fine_count)
        self._hold = np.array(hold_positions, float)
        self._elbow_sign = ELBOW_SIGN[elbow_branch]
        self._kinematics = ArmKinematics(link_lengths_m) if link_lengths_m else ArmKinematics()
        self._spline_cache = (None, None)
        self._quadrotor_state_port = self.DeclareVectorInputPort(
            "quadrotor_state", QUADROTOR_STATE_SIZE
        )
        self._arm_state_port = self.DeclareVectorInputPort("arm_state", ARM_STATE_SIZE)
        initial = np.zeros(PLAN_SIZE)
        initial[_MODE] = HOLD
        initial[_Q0] = initial[_Q1] = self._hold
        self._plan_index = self.DeclareDiscreteState(BasicVector(initial))
        self._observer_index = self.DeclareDiscreteState(OBSERVER_SIZE)
        self._reference_index = self.DeclareDiscreteState(
            BasicVector(np.concatenate([self._hold, np.zeros(ARM_JOINT_COUNT)]))
        )
        # The reference is computed every reference_period_s and held between:
        # a discrete update whose output Drake caches, not a Python evaluation
        # at every integration step.
        self.DeclarePeriodicDiscreteUpdateEvent(p.reference_period_s, 0.0, self._update)
        self._engagement = EventLatch(
            self,
            float,
            "quadrotor enters the arm's reach",
            self._distance_outside_reach,
            output_port_name="scope_entry",
            check_every_step=check_every_step,
        )
        # [q_d, v_d], held between updates: its port depends on discrete
        # state alone, so Drake caches it.
        self._desired_state_port = self.DeclareStateOutputPort(
            "desired_state", self._reference_index
        )

    @property
    def kinematics(self) -> ArmKinematics:
        return self._kinematics

    def get_quadrotor_state_input_port(self):
        return self._quadrotor_state_port

    def get_arm_state_input_port(self):
        return self._arm_state_port

    def get_desired_state_output_port(self):
        return self._desired_state_port

    def get_scope_entry_output_port(self):
        """``[engaged, scope_entry_time_s]`` (EventState; time NaN before)."""
        return self._engagement.output_port

    def engagement(self, context):
        """Returns (entered, scope_entry_time_s) from a context of this system."""
        return self._engagement.read(context)

    def plan(self, context) -> dict:
        """The current plan: its mode, the spline's start, the meeting and its state."""
        plan = context.get_discrete_state(self._plan_index).get_value()
        return {
            "mode": {HOLD: "hold", MOVING: "moving", MEETING: "meeting", CAUGHT: "caught"}[
                float(plan[_MODE])
            ],
            "start_s": float(plan[_T0]),
            "meeting_s": float(plan[_T1]),
            "meeting_positions": plan[_Q1].copy(),
            "meeting_velocities": plan[_V1].copy(),
        }

    def DoGetWitnessFunctions(self, context):
        return self._engagement.witness_functions(context)

    def _distance_outside_reach(self, context):
        x = self._quadrotor_state_port.Eval(context)
        return self._kinematics.distance_outside_reach(self._mount.p_AQ(x[POSITION]))

    def _spline(self, plan):
        key = tuple(plan)
        if self._spline_cache[0] != key:
            spline = _hermite(plan[_T0], plan[_T1], plan[_Q0], plan[_V0], plan[_Q1], plan[_V1])
            self._spline_cache = (key, spline)
        return self._spline_cache[1]

    def _spline_reference(self, plan, t):
        """The plan's (q, v, vdot) at time t, before the meeting (the hold before a plan)."""
        if plan[_MODE] == HOLD:
            zero = np.zeros(ARM_JOINT_COUNT)
            return self._hold.copy(), zero, zero
        t = min(max(t, plan[_T0]), plan[_T1])
        spline = self._spline(plan)
        return tuple(spline.EvalDerivative(t, order).ravel() for order in range(3))

    def _lead(self, t_since_meeting):
        """``(delta, d delta/dt, d^2 delta/dt^2)`` of the convergence (module doc)."""
        p = self._parameters
        remaining = max(0.0, 1.0 - t_since_meeting / p.converge_s)
        if remaining == 0.0:
            return 0.0, 0.0, 0.0
        return (
            p.lead_s * remaining**2,
            -2.0 * p.lead_s / p.converge_s * remaining,
            2.0 * p.lead_s / p.converge_s**2,
        )

    def _forecast_at(self, x, tau, acceleration):
        """The forecast 12-state ``tau`` ahead (0 <= tau <= lead_s) and its derivative."""
        position = tau / self._fine_step
        k = min(int(position), len(self._fine_times) - 2)
        w = position - k
        pair = tuple(m[k : k + 2] for m in self._fine)
        states = forecast_states(pair, self._x_h, x, acceleration)
        state = (1.0 - w) * states[0] + w * states[1]
        derivative = self._A @ (state - self._x_h) + self._c
        derivative[VELOCITY] += acceleration
        return state, derivative

    def _meeting_reference(self, x, t_since_meeting, q1_now, acceleration):
        """(q, v, vdot) of the convergence and the tracking: the path's point delta ahead."""
        delta, rate, curvature = self._lead(t_since_meeting)
        state, derivative = self._forecast_at(x, delta, acceleration)
        v_N = state[VELOCITY] * (1.0 + rate)
        a_N = derivative[VELOCITY] * (1.0 + rate) ** 2 + state[VELOCITY] * curvature
        kinematics = self._kinematics
        target = kinematics.nearest_reachable(self._mount.p_AQ(state[POSITION]))
        q = kinematics.inverse(target, self._elbow_sign, q1_now)
        v = kinematics.joint_velocities(q, self._mount.v_A(v_N))
        # The tip's acceleration through the Jacobian (its J-dot v term is left out).
        vdot = kinematics.joint_velocities(q, self._mount.v_A(a_N))
        return q, v, vdot

    def _feedforward_offset(self, q, v, vdot):
        """``Kp^-1 (M(q) vdot + C(q, v) v)``: the reference offset that makes eq (11)'s
        PD + gravity torque the trajectory's inverse dynamics when the arm is on it."""
        plant, context = self._plant, self._plant_context
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        torque = plant.CalcMassMatrix(context) @ vdot + plant.CalcBiasTerm(context)
        return torque / self._stiffness

    def _reference(self, plan, t, x, q1_now, acceleration):
        """``[q_d, v_d]`` for eq (11) at time t: the plan's, with the feedforward."""
        if plan[_MODE] == CAUGHT:
            # The tip follows the quadrotor it holds as the paper's planner
            # does, the IK of its position with zero rates, and no longer
            # leads it.  With the quadrotor's velocity fed forward the arm
            # chased the quadrotor it was itself pulling (by the spring's sag)
            # and folded at the elbow within the 0.5 s of confirmation.
            q, _, _ = self._meeting_reference(x, math.inf, q1_now, np.zeros(3))
            return np.concatenate([q, np.zeros(ARM_JOINT_COUNT)])
        if plan[_MODE] == MEETING or (plan[_MODE] == MOVING and t >= plan[_T1]):
            q, v, vdot = self._meeting_reference(x, t - plan[_T1], q1_now, acceleration)
        else:
            q, v, vdot = self._spline_reference(plan, t)
        if plan[_MODE] != HOLD:
            q = q + self._feedforward_offset(q, v, vdot)
        return np.concatenate([q, v])

    def _within_limits(self, spline, t0, t1) -> bool:
        plant, context = self._plant, self._plant_context
        for t in np.linspace(t0, t1, _LIMIT_SAMPLES):
            q, v = spline.value(t).ravel(), spline.EvalDerivative(t, 1).ravel()
            if np.any(np.abs(v) > self._speed_limits):
                return False
            plant.SetPositions(context, q)
            plant.SetVelocities(context, v)
            # Drake's inverse dynamics leaves the force elements (gravity) to
            # the caller: the motors hold the weight too.
            torque = plant.CalcInverseDynamics(
                context, spline.EvalDerivative(t, 2).ravel(), self._forces
            ) - plant.CalcGravityGeneralizedForces(context)
            if np.any(np.abs(torque) > self._torque_limits):
                return False
        return True

    def _observe(self, observer, x, t):
        """Updates the estimate of the acceleration the forecast model leaves out.

        The innovation is the seen velocity against the forecast from the
        last planning step's state, over that step; a first-order filter of
        time constant DISTURBANCE_TIME_CONSTANT_S (a disturbance observer on
        the translational model).
        """
        if observer[_HAS_PREV] > 0.5:
            # Planning steps are planning_period_s apart (validated a multiple
            # of the reference's period): the forecast's first step is that one.
            dt = self._parameters.planning_period_s
            one_step = tuple(m[1:2] for m in self._transitions)
            forecast = forecast_states(one_step, self._x_h, observer[_X_PREV], observer[_C_HAT])[0]
            innovation = (x[VELOCITY] - forecast[VELOCITY]) / dt
            observer[_C_HAT] += min(1.0, dt / DISTURBANCE_TIME_CONSTANT_S) * innovation
        observer[_X_PREV] = x
        observer[_T_PREV] = t
        observer[_HAS_PREV] = 1.0

    def _caught(self, arm_state, x) -> bool:
        """Whether the tip is within the capture radius of the seen quadrotor."""
        p_AT = self._kinematics.forward(ArmState(arm_state)[JOINT_ANGLES])
        return bool(np.linalg.norm(self._mount.p_NQ(p_AT) - x[POSITION]) < self._capture_radius)

    def _replan(self, plan, t, x, q1_now, acceleration) -> None:
        """Plans the move to the meeting (module doc, step 1), in place."""
        p = self._parameters
        if plan[_MODE] in (MEETING, CAUGHT):
            return
        if plan[_MODE] == MOVING and t >= plan[_T1] - p.freeze_s - 1e-9:
            if t >= plan[_T1] - 1e-9:
                plan[_MODE] = MEETING
            return
        states = forecast_states(self._transitions, self._x_h, x, acceleration)
        positions, velocities = states[:, POSITION], states[:, VELOCITY]
        kinematics = self._kinematics
        q_now, v_now, _ = self._spline_reference(plan, t)
        _, rate, _ = self._lead(0.0)
        # The earliest meeting that keeps within the limits, and, planned again,
        # no sooner than the freeze after now: the plan is then kept.
        first = 1
        if plan[_MODE] == MOVING:
            first = int(np.ceil(p.freeze_s / p.planning_period_s - 1e-9)) + 1
        for k in range(first, len(self._times) - self._lead_steps):
            p_A = self._mount.p_AQ(positions[k + self._lead_steps])
            if kinematics.distance_outside_reach(p_A) > -p.reach_margin_m:
                continue
            q_m = kinematics.inverse(kinematics.nearest_reachable(p_A), self._elbow_sign, q1_now)
            v_m = kinematics.joint_velocities(
                q_m, self._mount.v_A(velocities[k + self._lead_steps] * (1.0 + rate))
            )
            t_m = t + self._times[k]
            spline = _hermite(t, t_m, q_now, v_now, q_m, v_m)
            if self._within_limits(spline, t, t_m):
                plan[_MODE] = MOVING
                plan[_T0], plan[_T1] = t, t_m
                plan[_Q0], plan[_V0], plan[_Q1], plan[_V1] = q_now, v_now, q_m, v_m
                return

    def _update(self, context, discrete_state):
        plan = context.get_discrete_state(self._plan_index).get_value().copy()
        observer = context.get_discrete_state(self._observer_index).get_value().copy()
        t = context.get_time()
        p = self._parameters
        x = np.asarray(self._quadrotor_state_port.Eval(context), float)
        q1_now = ArmState(self._arm_state_port.Eval(context)).q1
        if (
            observer[_HAS_PREV] < 0.5
            or t >= observer[_T_PREV] + p.planning_period_s - 0.5 * p.reference_period_s
        ):
            self._observe(observer, x, t)
            self._replan(plan, t, x, q1_now, observer[_C_HAT])
            discrete_state.set_value(self._observer_index, observer)
        if plan[_MODE] != CAUGHT and self._caught(self._arm_state_port.Eval(context), x):
            plan[_MODE] = CAUGHT
        discrete_state.set_value(self._plan_index, plan)
        discrete_state.set_value(
            self._reference_index, self._reference(plan, t, x, q1_now, observer[_C_HAT])
        )
        return EventStatus.Succeeded()


def _hermite(t0, t1, q0, v0, q1, v1) -> PiecewisePolynomial:
    """Drake's cubic Hermite spline from (q0, v0) at t0 to (q1, v1) at t1."""
    return PiecewisePolynomial.CubicHermite(
        [float(t0), float(t1)],
        np.column_stack([q0, q1]),
        np.column_stack([v0, v1]),
    )
