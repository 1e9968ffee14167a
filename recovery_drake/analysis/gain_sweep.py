"""The closed-loop eigenvalues as one gain set is scaled, and where stability is lost.

A cascade gain set (K_z, K_xy, K_tau_*) is scaled in the Context of one
``MakeQuadrotorControlDiagram``: ``CascadeController.SetGains`` changes the
controller's numeric parameter, the equilibrium is solved again in that
context (it moves under wind) and the closed loop linearised there.  K_arm
rebuilds the arm loop per scale (see gain_sweep).
"""

import math
from dataclasses import dataclass

import numpy as np

from recovery_drake.analysis.linear_models import arm_closed_loop, linearize_quadrotor_closed_loop
from recovery_drake.analysis.loops import CASCADE_GAIN_SET_NAMES, GAIN_SETS
from recovery_drake.analysis.operating_point import (
    ArmOperatingPoint,
    arm_equilibrium,
    find_quadrotor_equilibrium,
    solve_quadrotor_equilibrium,
)
from recovery_drake.scenario import ArmGains, Scenario
from recovery_drake.systems.diagrams import MakeQuadrotorControlDiagram
from recovery_drake.systems.names import CASCADE_CONTROLLER

DEFAULT_SWEEP_SCALES = np.logspace(-1.0, 1.0, 41)
# Which broken loops bound each gain set's sweep (scaling the set scales their loop gain).
SWEEP_LOOPS = {
    "K_z": ("altitude",),
    "K_xy": ("x", "y"),
    "K_tau_roll": ("roll",),
    "K_tau_pitch": ("pitch",),
    "K_tau_yaw": ("yaw",),
    "K_arm": (),
}


@dataclass
class GainSweep:
    """Closed-loop eigenvalues as one gain set is scaled (P and D alike)."""

    gain_set: str
    scales: np.ndarray
    eigenvalues: np.ndarray  # (len(scales), n) complex
    stable_at_paper_gains: bool
    lower_limit: float | None  # the scale below 1 where stability is lost (None: not in range)
    upper_limit: float | None  # the scale above 1 where stability is lost (None: not in range)

    @property
    def max_real_part(self) -> np.ndarray:
        return self.eigenvalues.real.max(axis=1)


def _check_gain_set(gain_set: str) -> None:
    if gain_set not in GAIN_SETS:
        raise ValueError(f"gain_set must be one of {list(GAIN_SETS)}, got {gain_set!r}")


def cascade_closed_loop_at_scale(scenario: Scenario, gain_set: str):
    """``scale -> closed-loop A`` with one cascade gain set scaled, on one diagram.

    The returned function keeps one MakeQuadrotorControlDiagram and its
    Context; each call sets the scaled gains with ``SetGains``, solves the
    equilibrium in that context and linearises there.
    """
    if gain_set not in CASCADE_GAIN_SET_NAMES:
        raise ValueError(
            f"gain_set must be one of {list(CASCADE_GAIN_SET_NAMES)}, got {gain_set!r}"
        )
    diagram = MakeQuadrotorControlDiagram(scenario)
    context = diagram.CreateDefaultContext()
    controller = diagram.GetSubsystemByName(CASCADE_CONTROLLER)
    controller_context = controller.GetMyMutableContextFromRoot(context)
    paper_gains = [float(k) for k in getattr(scenario.cascade_gains, gain_set)]

    def closed(scale: float) -> np.ndarray:
        controller.SetGains(controller_context, gain_set, [scale * k for k in paper_gains])
        point = solve_quadrotor_equilibrium(diagram, context, scenario)
        return linearize_quadrotor_closed_loop(diagram, context, point.state).A

    return closed


def arm_closed_loop_at_scale(scenario: Scenario, arm_operating_point: ArmOperatingPoint):
    """``scale -> closed-loop A`` of the arm with K_arm (kp and kd) scaled.

    Drake's JointStiffnessController holds kp and kd as constructor constants
    (pydrake 1.51 gives it no Context parameters for them), so each scale
    rebuilds the arm loop (MakeArmClosedLoop) instead of changing a Context.
    """
    gains = scenario.arm_gains

    def closed(scale: float) -> np.ndarray:
        scaled = ArmGains(kp=[scale * k for k in gains.kp], kd=[scale * k for k in gains.kd])
        return arm_closed_loop(scenario, arm_operating_point, gains=scaled).A

    return closed


def _boundary(max_real, stable_scale: float, unstable_scale: float) -> float:
    """The scale between two where the largest real part crosses zero (log bisection)."""
    for _ in range(40):
        middle = math.sqrt(stable_scale * unstable_scale)
        if max_real(middle) < 0:
            stable_scale = middle
        else:
            unstable_scale = middle
    return math.sqrt(stable_scale * unstable_scale)


def gain_sweep(
    scenario: Scenario,
    gain_set: str,
    scales=None,
    *,
    arm_operating_point: ArmOperatingPoint | None = None,
) -> GainSweep:
    """Scales one of GAIN_SETS from the paper's and tracks the closed-loop eigenvalues.

    At each scale the closed loop is linearised again at its own equilibrium
    (module doc).  The stability limits are the scales nearest 1 on either
    side where the largest real part crosses zero, refined by bisection.

    Args:
        scenario: the scenario whose gains are scaled.
        gain_set: one of GAIN_SETS.
        scales: the factors (default DEFAULT_SWEEP_SCALES, 0.1 to 10).
        arm_operating_point: the arm's (for K_arm; arm_equilibrium by default).

    Raises:
        ValueError: an unknown gain set, or scales that are not finite positive
            numbers (at least one).
    """
    _check_gain_set(gain_set)
    scales = np.asarray(DEFAULT_SWEEP_SCALES if scales is None else scales, float).ravel()
    if scales.size == 0 or not np.all(np.isfinite(scales)) or not np.all(scales > 0):
        raise ValueError(f"scales must be finite positive numbers, at least one; got {scales}")
    if gain_set == "K_arm" and arm_operating_point is None:
        hover = find_quadrotor_equilibrium(scenario).position
        arm_operating_point = arm_equilibrium(scenario, hover)
    if gain_set == "K_arm":
        closed = arm_closed_loop_at_scale(scenario, arm_operating_point)
    else:
        closed = cascade_closed_loop_at_scale(scenario, gain_set)

    def max_real(scale):
        return float(np.max(np.linalg.eigvals(closed(scale)).real))

    eigenvalues = np.array([np.sort_complex(np.linalg.eigvals(closed(k))) for k in scales])
    stable_at_one = max_real(1.0) < 0
    lower = upper = None
    if stable_at_one:
        unstable = eigenvalues.real.max(axis=1) >= 0
        above = [k for k, bad in zip(scales, unstable, strict=True) if bad and k > 1.0]
        below = [k for k, bad in zip(scales, unstable, strict=True) if bad and k < 1.0]
        if above:
            upper = _boundary(max_real, 1.0, min(above))
        if below:
            lower = _boundary(max_real, 1.0, max(below))
    return GainSweep(gain_set, scales, eigenvalues, stable_at_one, lower, upper)


def sweep_limits_from_margins(margins: dict, gain_set: str) -> tuple | None:
    """``(lower, upper)``: the scales of a gain set at which its loops' gain margins say
    stability is lost (0 and inf where never); None for a set with no broken loop.

    Args:
        margins: loop name -> Margins (loop_margins).
        gain_set: one of GAIN_SETS.
    """
    loops = SWEEP_LOOPS[gain_set]
    if not loops:
        return None
    return (
        max(margins[loop].gain_margin_lower for loop in loops),
        min(margins[loop].gain_margin for loop in loops),
    )
