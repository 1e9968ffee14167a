"""A run's key figures: the numbers summary.json holds and the CLI prints.

Settling is measured against the hover the closed loop converges to, the
equilibrium found by analysis/operating_point.find_quadrotor_equilibrium: the
rally point without wind, and the offset hover a constant ``wind_force_N``
pushes it to (the paper's controller has no integral action, so under wind it
never reaches the rally point, and settling against the rally point would read
"never").  Where no hover exists the rally point is the reference.
"""

import math

import numpy as np

from recovery_drake.analysis.linearize import AnalysisError
from recovery_drake.analysis.operating_point import find_quadrotor_equilibrium
from recovery_drake.model.state import POSITION
from recovery_drake.scenario import Scenario
from recovery_drake.systems.simulation import RunResult

# The tighter tolerance of tip_converged_1mm_time_s (m).
FINE_TOLERANCE_M = 0.001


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


def settle_reference(scenario: Scenario):
    """The point the quadrotor settles to, in N, and what it is (module doc).

    Returns:
        (point, ``"hover"``) for the closed loop's hover, or (rally point,
        ``"rally_point"``) where the scenario's wind leaves no hover.
    """
    try:
        return np.array(find_quadrotor_equilibrium(scenario).position, dtype=float), "hover"
    except AnalysisError:
        return np.array(scenario.rally_point_m, dtype=float), "rally_point"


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
    return {
        "outcome": result.outcome,
        "divergence": result.divergence,
        "divergence_reason": result.divergence_reason,
        "scope_entry_time_s": _number(result.scope_entry_time_s),
        "capture_time_s": _number(result.capture_time_s),
        "quad_settle_time_s": _number(settle_time(result.times, hover_error, tolerance)),
        "settle_reference_m": [_number(v) for v in hover],
        "settle_reference": reference_kind,
        "hover_offset_m": (
            _number(np.linalg.norm(hover - rally_point)) if reference_kind == "hover" else None
        ),
        "tip_converged_time_s": _number(settle_time(result.times, tip_error, tolerance)),
        "tip_converged_1mm_time_s": _number(settle_time(result.times, tip_error, FINE_TOLERANCE_M)),
        "final_tip_error_m": _number(tip_error[-1]),
        "final_quad_error_m": _number(quad_error[-1]),
        "max_abs_joint_torque_Nm": [
            _number(v) for v in np.max(np.abs(result.joint_torque), axis=0)
        ],
        "settle_tolerance_m": tolerance,
        "capture_radius_m": scenario.capture_radius_m,
        "duration_s": _number(result.duration_s),
        "horizontal_model": scenario.horizontal_model,
    }
