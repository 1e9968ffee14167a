"""A run's key figures: the numbers summary.json holds and the CLI prints.

Settling is measured against the hover the closed loop converges to, the
equilibrium found by analysis/operating_point.find_quadrotor_equilibrium (in
the final air: the gusts built up, the carrier at its velocity after its
manoeuvres, final_air): the
rally point without wind, and the offset hover a constant ``wind_force_N``
or the air's drag pushes it to (the paper's controller has no integral action, so under wind it
never reaches the rally point, and settling against the rally point would read
"never").  Where no hover exists the rally point is the reference.
"""

import dataclasses
import math

import numpy as np

from recovery_drake.analysis.linearize import AnalysisError
from recovery_drake.analysis.operating_point import find_quadrotor_equilibrium
from recovery_drake.model.actuators import joint_torque_limits, mixing_matrix
from recovery_drake.model.aerodynamics import GustRow
from recovery_drake.model.arm_kinematics import ArmKinematics
from recovery_drake.model.carrier import carrier_velocity_change
from recovery_drake.model.grasp import tip_velocity
from recovery_drake.model.state import (
    JOINT_RATES,
    POSITION,
    QUADROTOR_STATE_SIZE,
    VELOCITY,
    QuadrotorState,
)
from recovery_drake.scenario import Scenario, ScenarioError, Turbulence
from recovery_drake.systems.actuators import joint_motor_limits
from recovery_drake.systems.aerodynamics import gust_table
from recovery_drake.systems.carrier import manoeuvre_table
from recovery_drake.systems.names import ARM_PLANT, RECOVERY_DIAGRAM
from recovery_drake.systems.simulation import RunResult

# The tighter tolerance of tip_converged_1mm_time_s (m).
FINE_TOLERANCE_M = 0.001
# How close to the stow pose each joint of a held run's arm stays once stowed (rad).
STOW_TOLERANCE_RAD = 0.01


def settle_time(times: np.ndarray, error: np.ndarray, tolerance: float) -> float:
    """First sample time after which ``error`` stays below ``tolerance``.

    Returns NaN if the error is above the tolerance at the last sample.
    """
    outside = np.flatnonzero(error >= tolerance)
    if outside.size == 0:
        return float(times[0])
    if outside[-1] == len(times) - 1:
        return math.nan
    return float(times[outside[-1] + 1])


def final_air(scenario: Scenario) -> Scenario:
    """The scenario in the air the quadrotor is left in once the timed inputs are over.

    A gust, once built up, holds its speed (MIL-F-8785C's 1-cosine shape), and
    each carrier manoeuvre changes the carrier's velocity for good
    (model/carrier.py); the hover the quadrotor settles to is that of the
    mean wind plus the gusts, at the carrier's final velocity.  The
    turbulence, random about that mean, is left out.
    """
    air = scenario.air
    if not scenario.carrier_manoeuvres and not air.gusts and not air.turbulence.is_on():
        return scenario
    wind = np.array(air.mean_wind_m_per_s, dtype=float)
    for row in gust_table(air):
        g = GustRow(row)
        wind = wind + g.amplitude * np.array([g.x, g.y, g.z])
    carrier = np.array(air.carrier_velocity_m_per_s, dtype=float)
    if scenario.carrier_manoeuvres and air.has_drag():
        table = manoeuvre_table(scenario)
        over = float(np.max(table[:, 0] + table[:, 1])) + 1.0  # every manoeuvre is over
        carrier = carrier + carrier_velocity_change(over, table)
    final = dataclasses.replace(
        air,
        mean_wind_m_per_s=[float(v) for v in wind],
        carrier_velocity_m_per_s=[float(v) for v in carrier],
        gusts=[],
        turbulence=Turbulence(),
    )
    return dataclasses.replace(scenario, air=final, carrier_manoeuvres=[])


def settle_reference(scenario: Scenario):
    """The point the quadrotor settles to, in N, and what it is (module doc).

    Returns:
        (point, ``"hover"``) for the closed loop's hover, or (rally point,
        ``"rally_point"``) where the scenario's wind leaves no hover.
    """
    try:
        final = final_air(scenario)
        return np.array(find_quadrotor_equilibrium(final).position, dtype=float), "hover"
    except (AnalysisError, ScenarioError):
        # No hover (AnalysisError), or a final air beyond the model's bounds
        # (a wind past MAX_AIR_SPEED_M_PER_S after the gusts): the rally point.
        return np.array(scenario.rally_point_m, dtype=float), "rally_point"


# The intervals of a limit's activity that summary.json lists (the first ones).
MAX_LISTED_INTERVALS = 10


def _activity(times: np.ndarray, active: np.ndarray, end: float, listed) -> dict:
    """When a limit was active: its total time and its intervals, in time.

    Each logged row stands for the time to the next row (the last one's to
    ``end``, the run's end), whatever the rows' spacing (a log period, or
    every step with publish_every_time_step); an interval runs from its first
    active row to the row after its last.  ``listed``: how many intervals to
    list (None: all).
    """
    active = np.asarray(active, dtype=bool)
    bounds = np.append(times, max(float(end), float(times[-1])))
    widths = np.diff(bounds)
    edges = np.diff(np.concatenate([[0], active.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    intervals = [
        [_number(bounds[a]), _number(bounds[b])] for a, b in zip(starts, ends, strict=True)
    ]
    return {
        "active_s": _number(widths[active].sum()),
        "first_s": intervals[0][0] if intervals else None,
        "intervals": intervals if listed is None else intervals[:listed],
        "interval_count": len(intervals),
    }


def limit_activity(result: RunResult, listed=MAX_LISTED_INTERVALS) -> dict:
    """When and how long each limit of the run was active (at the logged rows),
    with the first ``listed`` intervals of each (None: all, as Fig. 6 draws).

    ``thrust_guard``: eq (13b)'s floor on cos(phi) cos(theta); ``rotor_thrust``
    (rotors: limited): a rotor's commanded thrust M^-1 [F, tau] outside
    [0, max_thrust_per_rotor_N]; ``joint_effort``: a commanded joint torque
    beyond the URDF's effort limit; ``joint_torque_speed`` (arm_motor_model:
    torque_speed): beyond the motor's torque-speed curve (model/actuators.py).
    """
    scenario = result.scenario
    end = result.duration_s
    times = result.times
    signals = result.signals
    s = QuadrotorState(result.quadrotor_state.T)
    activity = {
        "thrust_guard": _activity(
            times,
            np.cos(s.phi) * np.cos(s.theta) < scenario.cascade_gains.min_cos_tilt,
            end,
            listed,
        )
    }
    if scenario.rotors.is_limited():
        M = mixing_matrix(scenario.quadrotor.arm_length_m, scenario.rotors.yaw_torque_per_thrust_m)
        commanded = signals["thrust_and_torques"] @ np.linalg.inv(M).T
        beyond = (commanded < -LIMIT_TOLERANCE) | (
            commanded > scenario.rotors.max_thrust_per_rotor_N + LIMIT_TOLERANCE
        )
        activity["rotor_thrust"] = _activity(times, beyond.any(axis=1), end, listed)
    plant = result.diagram.GetSubsystemByName(RECOVERY_DIAGRAM).GetSubsystemByName(ARM_PLANT)
    efforts, speeds = joint_motor_limits(plant)
    command = signals["joint_torque_command"]
    activity["joint_effort"] = _activity(
        times, (np.abs(command) > efforts + LIMIT_TOLERANCE).any(axis=1), end, listed
    )
    if scenario.arm_motor_model == "torque_speed":
        bounds = np.array(
            [
                [
                    joint_torque_limits(float(w), e, v)
                    for w, e, v in zip(row, efforts, speeds, strict=True)
                ]
                for row in result.arm_state[:, JOINT_RATES]
            ]
        )
        lower, upper = bounds[:, :, 0], bounds[:, :, 1]
        beyond = (command < lower - LIMIT_TOLERANCE) | (command > upper + LIMIT_TOLERANCE)
        activity["joint_torque_speed"] = _activity(times, beyond.any(axis=1), end, listed)
    return activity


# A command this far past a limit counts as limited (N, N m): rounding at the
# limit itself is not.
LIMIT_TOLERANCE = 1e-9


def relative_speed_at_capture(result: RunResult) -> float:
    """|v_NT - v_NQ| at the capture itself (m/s; NaN without one).

    From the state the run recorded at the step its capture event fired
    (RunResult.state_at_capture), whatever log_period_s: a logged row can be
    far from the capture, and from the capture on a gripper pulls the two
    together.  The tip's velocity is the arm's Jacobian
    (model/arm_kinematics.py) times the joint rates, re-expressed from A in N
    by the mount.
    """
    if not math.isfinite(result.capture_time_s) or result.state_at_capture is None:
        return math.nan
    x = result.state_at_capture[1 : 1 + QUADROTOR_STATE_SIZE]
    arm = result.state_at_capture[1 + QUADROTOR_STATE_SIZE :]
    R_NA = result.scenario.arm_mount.GetDeterministicValue().rotation().matrix()
    v_NT = tip_velocity(arm, ArmKinematics(), R_NA)
    return float(np.linalg.norm(v_NT - x[VELOCITY]))


def _max_after(times: np.ndarray, values: np.ndarray, start: float) -> float:
    """The largest value from ``start`` on (NaN if start is NaN or past the log)."""
    after = values[times >= start] if math.isfinite(start) else values[:0]
    return float(after.max()) if after.size else math.nan


def _number(value):
    return None if not math.isfinite(value) else round(float(value), 6)


def summarize(result: RunResult) -> dict:
    """The run's key figures (each defined in the README)."""
    scenario = result.scenario
    position = result.quadrotor_state[:, POSITION]
    rally_point = np.array(scenario.rally_point_m, dtype=float)
    hover, reference_kind = settle_reference(scenario)
    quad_error = np.linalg.norm(position - rally_point, axis=1)
    hover_error = np.linalg.norm(position - hover, axis=1)
    tip_error = np.linalg.norm(result.tip_position - position, axis=1)
    tolerance = scenario.settle_tolerance_m
    held = result.outcome == "held"
    # Held, the gripper carries the quadrotor to the stow pose: it settles
    # neither at the hover nor on the tip (the spring sags under it), so those
    # figures are left out (null) and the arm's stow is timed instead.
    stowed = None
    if held:
        stow = np.asarray(scenario.grasp.stow_positions_rad, dtype=float)
        joint_error = np.abs(result.arm_state[:, :3] - stow).max(axis=1)
        stowed = _number(settle_time(result.times, joint_error, STOW_TOLERANCE_RAD))
    quad_settle = None if held else _number(settle_time(result.times, hover_error, tolerance))
    tip_settle = None if held else _number(settle_time(result.times, tip_error, tolerance))
    tip_fine = None if held else _number(settle_time(result.times, tip_error, FINE_TOLERANCE_M))
    return {
        "outcome": result.outcome,
        "divergence": result.divergence,
        "divergence_reason": result.divergence_reason,
        "scope_entry_time_s": _number(result.scope_entry_time_s),
        "capture_time_s": _number(result.capture_time_s),
        "quad_settle_time_s": quad_settle,
        "settle_reference_m": [_number(v) for v in hover],
        "settle_reference": reference_kind,
        "hover_offset_m": (
            _number(np.linalg.norm(hover - rally_point)) if reference_kind == "hover" else None
        ),
        "tip_converged_time_s": tip_settle,
        "tip_converged_1mm_time_s": tip_fine,
        "stowed_time_s": stowed,
        "final_tip_error_m": _number(tip_error[-1]),
        "closest_approach_m": _number(tip_error.min()),
        "relative_speed_at_capture_m_per_s": _number(relative_speed_at_capture(result)),
        "max_tip_error_after_capture_m": _number(
            _max_after(result.times, tip_error, result.capture_time_s)
        ),
        "final_quad_error_m": None if held else _number(quad_error[-1]),
        "max_abs_joint_torque_Nm": [
            _number(v) for v in np.max(np.abs(result.joint_torque), axis=0)
        ],
        "limits": limit_activity(result),
        "settle_tolerance_m": tolerance,
        "capture_radius_m": scenario.capture_radius_m,
        "duration_s": _number(result.duration_s),
        "horizontal_model": scenario.horizontal_model,
    }
