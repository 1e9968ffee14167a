"""The stability analysis as the dictionary written to ``linearization.json``.

The keys are documented in the README's Analysis section; ``None`` stands for
an infinite value (JSON has no infinity).
"""

import math

import numpy as np

from recovery_drake.analysis.analyze import StabilityAnalysis
from recovery_drake.analysis.gain_sweep import GainSweep, sweep_limits_from_margins
from recovery_drake.analysis.inverse_lqr import LqrCheck, lqr_verdict
from recovery_drake.analysis.loops import (
    ARM_LOOP_STATES,
    GAIN_SET_LOOPS,
    INTEGRAL_LOOP_STATES,
    QUADROTOR_INPUT_NAMES,
    QUADROTOR_LOOP_STATES,
    QUADROTOR_STATE_NAMES,
)
from recovery_drake.analysis.margins import Margins
from recovery_drake.analysis.symbolic import PARAMETER_SYMBOLS
from recovery_drake.systems.diagrams import analysis_model_leaves_out

JSON_NAME = "linearization.json"


def _number(value):
    """A finite float, or None (JSON has no infinity; the README says what None means)."""
    value = float(value)
    return value if math.isfinite(value) else None


def _matrix(matrix) -> list:
    return [[_number(v) for v in row] for row in np.atleast_2d(matrix)]


def _complex_list(values) -> list:
    return [[_number(v.real), _number(v.imag)] for v in values]


def _modes_json(modes: list, loops) -> dict:
    entries = [
        {
            "eigenvalue": [_number(m.eigenvalue.real), _number(m.eigenvalue.imag)],
            "loop": m.loop,
            "damping_ratio": _number(m.damping_ratio),
            "natural_frequency_rad_s": _number(m.natural_frequency_rad_s),
            "time_constant_s": _number(m.time_constant_s),
            "participation": {k: round(v, 6) for k, v in sorted(m.participation.items())},
        }
        for m in modes
    ]
    values = [m.eigenvalue for m in modes]
    return {
        "eigenvalues": _complex_list(values),
        "stable": bool(max(v.real for v in values) < 0),
        "max_real_part": _number(max(v.real for v in values)),
        "modes": entries,
        "by_loop": {
            loop: [entry for entry in entries if entry["loop"] == loop]
            for loop in loops
            if any(entry["loop"] == loop for entry in entries)
        },
    }


def _lqr_json(check: LqrCheck) -> dict:
    model = check.model
    return {
        "model": model.name,
        "A": _matrix(model.A),
        "B": _matrix(model.B),
        "K": _matrix(model.K),
        "exact": check.exact,
        "Q": None if check.Q is None else [_number(q) for q in check.Q],
        "R": check.R,
        "significant_digits": check.significant_digits,
        "Q_fit": [_number(q) for q in check.Q_fit],
        "inverse_residual": _number(check.inverse_residual),
        "lqr_gains": None if check.lqr_gains is None else _matrix(check.lqr_gains),
        "max_gain_error": None if check.max_gain_error is None else _number(check.max_gain_error),
        "model_fit_residual": None if model.fit_residual is None else _number(model.fit_residual),
        "closed_loop_damping_ratio": _number(check.closed_loop_damping_ratio),
        "reason": check.reason,
    }


def _margins_json(margins: Margins) -> dict:
    return {
        "closed_loop_stable": margins.closed_loop_stable,
        "gain_margin": _number(margins.gain_margin),
        "gain_margin_db": _number(margins.gain_margin_db),
        "gain_margin_lower": _number(margins.gain_margin_lower),
        "phase_margin_deg": _number(margins.phase_margin_deg),
        "crossover_rad_s": _number(margins.crossover_rad_s),
        "delay_margin_s": _number(margins.delay_margin_s),
        "gain_crossovers_rad_s": [_number(w) for w in margins.gain_crossovers_rad_s],
        "phase_crossovers_rad_s": [_number(w) for w in margins.phase_crossovers_rad_s],
    }


def _sweep_json(analysis: StabilityAnalysis, sweep: GainSweep) -> dict:
    predicted = sweep_limits_from_margins(analysis.margins, sweep.gain_set)
    return {
        "scales": [_number(k) for k in sweep.scales],
        "max_real_part": [_number(v) for v in sweep.max_real_part],
        "eigenvalues": [_complex_list(row) for row in sweep.eigenvalues],
        "stable_at_paper_gains": sweep.stable_at_paper_gains,
        "stable_over_range": bool(np.all(sweep.max_real_part < 0)),
        "lower_limit": sweep.lower_limit,
        "upper_limit": sweep.upper_limit,
        "limits_from_gain_margins": None
        if predicted is None
        else {"upper": _number(predicted[1]), "lower": _number(predicted[0])},
    }


def _lqr_weights_json(analysis: StabilityAnalysis) -> dict:
    scenario = analysis.scenario
    lqr = {}
    for gain_set, checks in analysis.quadrotor_lqr.items():
        entry = {
            "gains": list(getattr(scenario.cascade_gains, gain_set)),
            "loop": GAIN_SET_LOOPS[gain_set],
        }
        entry.update(_lqr_json(checks[0]))
        entry["alternatives"] = [_lqr_json(check) for check in checks[1:]]
        entry["verdict"] = lqr_verdict(checks)
        entry["design_model_margins"] = _margins_json(analysis.design_margins[gain_set])
        lqr[gain_set] = entry
    arm = analysis.arm_lqr
    lqr["K_arm"] = {
        "gains": {"kp": list(scenario.arm_gains.kp), "kd": list(scenario.arm_gains.kd)},
        "loop": "arm",
        **_lqr_json(arm.coupled),
        "reason": arm.reason,
        "mass_matrix": _matrix(arm.mass_matrix),
        "velocity_block_asymmetry": _number(arm.velocity_block_asymmetry),
        "joints": {name: _lqr_json(check) for name, check in arm.joints.items()},
    }
    return lqr


def _integral_json(gains) -> dict:
    """The integral controller's derived gains (None for the cascade)."""
    if gains is None:
        return None
    return {
        "design": "LQR (pydrake LinearQuadraticRegulator) on [xi, e, de/dt], R = 1",
        **{
            axis: {
                "Q": [_number(q) for q in Q],
                "K_i": _number(K[0]),
                "K_p": _number(K[1]),
                "K_d": _number(K[2]),
                "design_poles": _complex_list(poles),
            }
            for axis, K, Q, poles in (
                ("K_xy", gains.K_xy, gains.Q_xy, gains.closed_loop_poles_xy),
                ("K_z", gains.K_z, gains.Q_z, gains.closed_loop_poles_z),
            )
        },
    }


def analysis_json(analysis: StabilityAnalysis) -> dict:
    """The content of linearization.json (keys documented in the README)."""
    scenario = analysis.scenario
    quad_point = analysis.quadrotor_operating_point
    arm_point = analysis.arm_operating_point
    open_loop = analysis.quadrotor_open_loop
    return {
        "scenario": analysis.source,
        "horizontal_model": scenario.horizontal_model,
        "left_out": analysis_model_leaves_out(scenario),
        "method": (
            "pydrake.systems.primitives.Linearize (AutoDiffXd) of the package's systems; "
            "LQR weights checked with pydrake.systems.controllers.LinearQuadraticRegulator"
        ),
        "operating_point": {
            "quadrotor_state": [_number(v) for v in quad_point.state],
            "thrust_and_torques": [_number(v) for v in quad_point.thrust_and_torques],
            "rally_point_m": list(scenario.rally_point_m),
            "offset_from_rally_point_m": [_number(v) for v in quad_point.offset_from_rally_point()],
            "wind_force_N": list(scenario.wind_force_N),
            "arm_target_m": [_number(v) for v in arm_point.target_p_NQ],
            "arm_positions_rad": [_number(v) for v in arm_point.positions],
            "arm_torques_Nm": [_number(v) for v in arm_point.torques],
        },
        "quad_open_loop": {
            "state_names": list(QUADROTOR_STATE_NAMES),
            "input_names": list(QUADROTOR_INPUT_NAMES),
            "A": _matrix(open_loop.A),
            "B": _matrix(open_loop.B),
            "eigenvalues": _complex_list(open_loop.eigenvalues()),
        },
        "quad_symbolic_linearization": {
            "at": "level hover at rest, F = m g, no wind",
            "parameters": [PARAMETER_SYMBOLS.get(n, n) for n in analysis.symbolic.parameters],
            "nonzero": [
                f"{matrix}[{row}, {column}] = {text}"
                for matrix, row, column, text in analysis.symbolic.nonzero_entries()
            ],
        },
        "quadrotor_controller": analysis.quadrotor_controller,
        "cascade_controller_jacobian": _matrix(analysis.cascade_jacobian),
        "quad_closed_loop_state_names": list(analysis.quadrotor_closed_loop.state_names),
        "quad_closed_loop_eigenvalues": _modes_json(
            analysis.quadrotor_modes,
            INTEGRAL_LOOP_STATES if analysis.integral_gains is not None else QUADROTOR_LOOP_STATES,
        ),
        "integral_controller": _integral_json(analysis.integral_gains),
        "arm_closed_loop_eigenvalues": _modes_json(analysis.arm_modes, ARM_LOOP_STATES),
        "lqr_weights": _lqr_weights_json(analysis),
        "margins": {
            name: {"broken_at": analysis.broken_loops[name].broken_at, **_margins_json(margins)}
            for name, margins in analysis.margins.items()
        },
        "gain_sweep": {
            gain_set: _sweep_json(analysis, sweep) for gain_set, sweep in analysis.sweeps.items()
        },
    }
