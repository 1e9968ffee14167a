"""The stability analysis of a scenario in one call: ``analyze``.

It runs every step of ``analysis`` (operating points, linearisations, the
symbolic form, modes, the LQR origin of the gains, margins and the gain sweep)
and keeps the results in a ``StabilityAnalysis``; ``report/analysis_*`` turn
that into JSON, text and figures.
"""

from dataclasses import dataclass

import numpy as np

from recovery_drake.analysis import linear_models
from recovery_drake.analysis.broken_loops import arm_broken_loops, quadrotor_broken_loops
from recovery_drake.analysis.design_models import arm_design_models, quadrotor_design_models
from recovery_drake.analysis.gain_sweep import gain_sweep
from recovery_drake.analysis.inverse_lqr import ArmLqrCheck, arm_inverse_lqr, inverse_lqr
from recovery_drake.analysis.linearize import AnalysisError, LinearModel
from recovery_drake.analysis.loops import (
    ARM_LOOP_STATES,
    ARM_STATE_NAMES,
    CASCADE_GAIN_SET_NAMES,
    GAIN_SETS,
    INTEGRAL_LOOP_STATES,
    QUADROTOR_LOOP_STATES,
)
from recovery_drake.analysis.margins import loop_margins
from recovery_drake.analysis.modes import classify_modes
from recovery_drake.analysis.operating_point import (
    ArmOperatingPoint,
    QuadrotorOperatingPoint,
    arm_equilibrium,
    find_quadrotor_equilibrium,
)
from recovery_drake.analysis.symbolic import SymbolicLinearization, symbolic_hover_linearization
from recovery_drake.scenario import Scenario
from recovery_drake.systems.integral_controller import IntegralGains, derive_integral_gains


@dataclass
class StabilityAnalysis:
    """Every result of ``analyze`` for one scenario."""

    scenario: Scenario
    source: str
    quadrotor_operating_point: QuadrotorOperatingPoint
    arm_operating_point: ArmOperatingPoint
    quadrotor_open_loop: LinearModel
    cascade_jacobian: np.ndarray  # D = du/dx of the cascade controller
    quadrotor_closed_loop: LinearModel
    quadrotor_modes: list
    symbolic: SymbolicLinearization
    arm_open_loop: LinearModel
    arm_controller_jacobian: np.ndarray
    arm_closed_loop: LinearModel
    arm_modes: list
    quadrotor_lqr: dict  # gain set -> [LqrCheck, ...] (package model first)
    arm_lqr: ArmLqrCheck
    broken_loops: dict  # loop -> BrokenLoop
    margins: dict  # loop -> Margins
    design_margins: dict  # gain set -> Margins of its design model
    sweeps: dict  # gain set -> GainSweep
    # The integral controller's derived gains (systems/integral_controller.py),
    # or None for the cascade (whose gains the inverse LQR explains).
    integral_gains: IntegralGains = None

    @property
    def quadrotor_controller(self) -> str:
        return self.scenario.quadrotor_controller


def _require_closed_loops(scenario: Scenario) -> None:
    """Every gain of every loop must be positive for the PD analysis to apply.

    The integral controller's outer gains are derived (positive); its
    attitude gains are the scenario's cascade_gains.K_tau_*.
    """
    names = CASCADE_GAIN_SET_NAMES
    if scenario.quadrotor_controller == "integral":
        names = tuple(name for name in names if name.startswith("K_tau"))
    elif scenario.quadrotor_controller != "cascade":
        raise AnalysisError(
            f"quadrotor_controller {scenario.quadrotor_controller!r}: the analysis covers the "
            "cascade and the integral controllers"
        )
    gain_sets = {f"cascade_gains.{name}": getattr(scenario.cascade_gains, name) for name in names}
    gain_sets["arm_gains.kp"] = scenario.arm_gains.kp
    gain_sets["arm_gains.kd"] = scenario.arm_gains.kd
    for name, gains in gain_sets.items():
        if not min(gains) > 0:
            raise AnalysisError(
                f"{name} = {list(gains)} has a gain that is not positive: that loop is "
                "not a closed PD loop, so it has no LQR design, margins or sweep to analyse"
            )


def _arm_operating_point(scenario: Scenario, quadrotor_point) -> ArmOperatingPoint:
    """The arm's equilibrium at the hover point, the error naming any offset hover."""
    try:
        return arm_equilibrium(scenario, quadrotor_point.position)
    except AnalysisError as error:
        offset = quadrotor_point.offset_from_rally_point()
        if np.linalg.norm(offset) == 0:
            raise
        raise AnalysisError(
            f"{error} (the hover is {np.round(offset, 4).tolist()} m from the rally point: "
            "the cascade controller has no integral action against wind_force_N "
            f"{list(scenario.wind_force_N)} or rally_velocity_m_per_s "
            f"{list(scenario.rally_velocity_m_per_s)})"
        ) from None


def analyze(
    scenario: Scenario, *, source: str = "scenario", sweep_scales=None
) -> StabilityAnalysis:
    """Linearises the scenario's loops and analyses their gains.

    Args:
        scenario: a validated scenario.
        source: how the scenario was named (for the report).
        sweep_scales: the gain factors of the sweep (default 41 from 0.1 to 10).

    Returns:
        The StabilityAnalysis.

    Raises:
        AnalysisError: no hover, no arm equilibrium, a gain set with a zero
            gain (an open loop has no LQR design or margins), or a failed
            linearisation; its message starts with ``source``.
    """
    try:
        return _analyze(scenario, source, sweep_scales)
    except AnalysisError as error:
        raise AnalysisError(f"{source}: {error}") from None


def _analyze(scenario: Scenario, source: str, sweep_scales) -> StabilityAnalysis:
    _require_closed_loops(scenario)
    integral = scenario.quadrotor_controller == "integral"
    quadrotor_point = find_quadrotor_equilibrium(scenario)
    arm_point = _arm_operating_point(scenario, quadrotor_point)
    open_loop = linear_models.quadrotor_open_loop(scenario, quadrotor_point)
    D = linear_models.quadrotor_controller_jacobian(scenario, quadrotor_point)
    closed_loop = linear_models.quadrotor_closed_loop(scenario, quadrotor_point)
    arm_open = linear_models.arm_open_loop(scenario, arm_point)
    arm_D = linear_models.arm_controller_jacobian(scenario, arm_point)
    arm_closed = linear_models.arm_closed_loop(scenario, arm_point)
    # The cascade's gains are explained by inverse LQR on each gain set's
    # model; the integral controller's are LQR gains by construction.
    design = {} if integral else quadrotor_design_models(open_loop, D, scenario.cascade_gains)
    loops = quadrotor_broken_loops(open_loop, D, closed_loop if integral else None)
    loops += arm_broken_loops(arm_open, arm_D)
    # The gain sweep scales the cascade's gain sets in its Context parameters;
    # with the integral controller, the arm's alone.
    swept = ("K_arm",) if integral else GAIN_SETS
    return StabilityAnalysis(
        scenario=scenario,
        source=source,
        quadrotor_operating_point=quadrotor_point,
        arm_operating_point=arm_point,
        quadrotor_open_loop=open_loop,
        cascade_jacobian=D,
        quadrotor_closed_loop=closed_loop,
        quadrotor_modes=classify_modes(
            closed_loop.A,
            closed_loop.state_names,
            INTEGRAL_LOOP_STATES if integral else QUADROTOR_LOOP_STATES,
        ),
        symbolic=symbolic_hover_linearization(scenario),
        arm_open_loop=arm_open,
        arm_controller_jacobian=arm_D,
        arm_closed_loop=arm_closed,
        arm_modes=classify_modes(arm_closed.A, ARM_STATE_NAMES, ARM_LOOP_STATES),
        quadrotor_lqr={
            gain_set: [inverse_lqr(model) for model in models]
            for gain_set, models in design.items()
        },
        arm_lqr=arm_inverse_lqr(
            arm_design_models(scenario, arm_open, arm_point), arm_point, scenario.arm_gains.kd
        ),
        broken_loops={loop.name: loop for loop in loops},
        margins={loop.name: loop_margins(loop) for loop in loops},
        design_margins={
            gain_set: loop_margins(models[0].broken_loop()) for gain_set, models in design.items()
        },
        sweeps={
            gain_set: gain_sweep(scenario, gain_set, sweep_scales, arm_operating_point=arm_point)
            for gain_set in swept
        },
        integral_gains=derive_integral_gains(scenario.integral_controller) if integral else None,
    )
