"""The stability analysis as the summary ``recovery-drake analyze`` prints."""

import math
import textwrap

import numpy as np

from recovery_drake.analysis.analyze import StabilityAnalysis
from recovery_drake.analysis.gain_sweep import GainSweep, sweep_limits_from_margins
from recovery_drake.analysis.inverse_lqr import lqr_verdict
from recovery_drake.systems.diagrams import analysis_model_leaves_out


def _format_scale(value) -> str:
    return "none" if value is None or not math.isfinite(value) else f"{value:.4g}x"


def _format_gain_margin(value: float) -> str:
    return "inf" if not math.isfinite(value) else f"{value:.4g}"


def _open_loop_kind(eigenvalues) -> str:
    """What the open loop's eigenvalues say: integrators, or damped by drag."""
    if np.max(np.abs(eigenvalues)) < 1e-9:
        return "chains of integrators"
    return "integrators, and the velocities damped by the air's drag"


def operating_point_text(analysis: StabilityAnalysis) -> str:
    """Where the loops are linearised, and the open loop and its formulas."""
    point = analysis.quadrotor_operating_point
    offset = np.linalg.norm(point.offset_from_rally_point())
    open_eigenvalues = analysis.quadrotor_open_loop.eigenvalues()
    formulas = ", ".join(
        f"{matrix}[{row},{column}] = {text}"
        for matrix, row, column, text in analysis.symbolic.nonzero_entries()
        if text != "1"
    )
    left_out = analysis_model_leaves_out(analysis.scenario)
    return "\n".join(
        [
            *textwrap.wrap(
                ", ".join(left_out),
                width=100,
                initial_indent="left out           ",
                subsequent_indent=" " * 19,
            ),
            f"operating point    hover at {np.round(point.position, 4).tolist()} m "
            f"({offset * 1000:.3f} mm from the rally point), "
            f"F = {point.thrust_and_torques[0]:.4f} N",
            "                   arm at q* = "
            f"{np.round(np.degrees(analysis.arm_operating_point.positions), 3).tolist()} deg",
            "quad open loop     Linearize (AutoDiffXd): max |eigenvalue| "
            f"{np.max(np.abs(open_eigenvalues)):.3g} ({_open_loop_kind(open_eigenvalues)})",
            *textwrap.wrap(
                formulas,
                width=100,
                initial_indent="symbolic A, B      ",
                subsequent_indent=" " * 19,
            ),
        ]
    )


def modes_text(title: str, modes: list) -> str:
    """A table of modes: loop, eigenvalue (one line per conjugate pair), zeta, tau."""
    lines = [f"{title:<19}loop       eigenvalue              zeta    tau [s]"]
    for mode in modes:
        if mode.eigenvalue.imag < 0:
            continue
        value = mode.eigenvalue
        text = f"{value.real:.4f}" + (f" +- {value.imag:.4f}j" if value.imag > 0 else "")
        lines.append(
            f"{'':19}{mode.loop:<10} {text:<23} {mode.damping_ratio:.3f}   "
            f"{mode.time_constant_s:.4f}"
        )
    return "\n".join(lines)


def integral_design_text(analysis: StabilityAnalysis) -> str:
    """The integral controller's derived gains: its LQR weights, gains and design poles."""
    gains = analysis.integral_gains
    lines = ["integral controller  LQR on [xi, e, de/dt] of each outer loop (R = 1)"]
    for axis, K, Q, poles in (
        ("K_xy", gains.K_xy, gains.Q_xy, gains.closed_loop_poles_xy),
        ("K_z", gains.K_z, gains.Q_z, gains.closed_loop_poles_z),
    ):
        shown = ", ".join(
            f"{p.real:.3f}" + (f"{p.imag:+.3f}j" if abs(p.imag) > 1e-12 else "")
            for p in sorted(poles, key=lambda p: (p.real, p.imag))
        )
        lines.append(
            f"  {axis:<12} Q = {list(Q)}: K_i {K[0]:.4g}, K_p {K[1]:.4g}, K_d {K[2]:.4g}; "
            f"design model's poles {shown}"
        )
    return "\n".join(lines)


def lqr_text(analysis: StabilityAnalysis) -> str:
    """Each gain set's LQR verdict, and why K_arm has none."""
    lines = ["LQR weights (R = 1)"]
    verdicts = [
        (gain_set, lqr_verdict(checks)) for gain_set, checks in analysis.quadrotor_lqr.items()
    ]
    for gain_set, text in verdicts + [("K_arm", analysis.arm_lqr.reason)]:
        lines.extend(
            textwrap.wrap(
                text, width=100, initial_indent=f"  {gain_set:<12} ", subsequent_indent=" " * 15
            )
        )
    return "\n".join(lines)


def margins_text(analysis: StabilityAnalysis) -> str:
    """A table of every loop's gain, phase and delay margins."""
    lines = [
        "margins            loop       GM      GM low   PM [deg]  wc [rad/s]  delay margin [s]"
    ]
    for name, margins in analysis.margins.items():
        lines.append(
            f"{'':19}{name:<10} {_format_gain_margin(margins.gain_margin):<7} "
            f"{margins.gain_margin_lower:<8.4g} {margins.phase_margin_deg:<9.2f} "
            f"{margins.crossover_rad_s:<11.4g} {margins.delay_margin_s:.4g}"
        )
    rotors = analysis.scenario.rotors
    if rotors.is_limited():
        # A first-order lag 1 / (1 + tau s) in the loop takes atan(tau w) of
        # phase at the crossover w (and lowers the gain there a little, so the
        # crossover itself moves): the margins the analysed ideal actuators leave.
        tau = rotors.motor_time_constant_s
        lags = ", ".join(
            f"{name} {math.degrees(math.atan(tau * margins.crossover_rad_s)):.0f}"
            for name, margins in analysis.margins.items()
            if name in ("altitude", "x", "y", "roll", "pitch", "yaw")
            and math.isfinite(margins.crossover_rad_s)
        )
        lines.extend(
            textwrap.wrap(
                f"the {tau * 1000:g} ms motor lag, left out, would take about this much phase "
                f"(deg) at each crossover: {lags}",
                width=100,
                initial_indent=" " * 19,
                subsequent_indent=" " * 19,
            )
        )
    return "\n".join(lines)


def sweep_text(analysis: StabilityAnalysis) -> str:
    """Each gain set's stability limits in the sweep, and those its gain margins predict."""
    first = next(iter(analysis.sweeps.values()))
    lines = [
        f"gain sweep         {first.scales[0]:g}x to {first.scales[-1]:g}x the scenario's gains "
        f"({len(first.scales)} scales)"
    ]
    for gain_set, sweep in analysis.sweeps.items():
        text = sweep_limits_text(sweep)
        predicted = sweep_limits_from_margins(analysis.margins, gain_set)
        if predicted is not None:
            lower, upper = predicted
            bounds = []
            if lower > 0:
                bounds.append(f"unstable below {_format_scale(lower)}")
            if math.isfinite(upper):
                bounds.append(f"unstable above {_format_scale(upper)}")
            text += f" (gain margins: {', '.join(bounds) or 'stable at any scale'})"
        lines.append(f"  {gain_set:<12} {text}")
    return "\n".join(lines)


def sweep_limits_text(sweep: GainSweep) -> str:
    """Where a sweep loses stability, in words."""
    if not sweep.stable_at_paper_gains:
        return "unstable at the scenario's gains"
    found = []
    if sweep.lower_limit is not None:
        found.append(f"below {_format_scale(sweep.lower_limit)}")
    if sweep.upper_limit is not None:
        found.append(f"above {_format_scale(sweep.upper_limit)}")
    return f"loses stability {' and '.join(found)}" if found else "stable over the range"


def stability_text(analysis: StabilityAnalysis) -> list:
    """A warning line for each closed loop that is unstable at the scenario's gains."""
    lines = []
    for name, model in (
        ("quad closed loop", analysis.quadrotor_closed_loop),
        ("arm closed loop", analysis.arm_closed_loop),
    ):
        largest = float(np.max(model.eigenvalues().real))
        if largest >= 0:
            lines.append(
                f"UNSTABLE           {name}: an eigenvalue has real part {largest:.4g} 1/s "
                "at the scenario's gains"
            )
    return lines


def summary_text(analysis: StabilityAnalysis) -> str:
    """A readable summary of the analysis (what ``recovery-drake analyze`` prints)."""
    return "\n".join(
        [
            *stability_text(analysis),
            operating_point_text(analysis),
            modes_text("quad closed loop", analysis.quadrotor_modes),
            modes_text("arm closed loop", analysis.arm_modes),
            *([integral_design_text(analysis)] if analysis.integral_gains is not None else []),
            lqr_text(analysis),
            margins_text(analysis),
            sweep_text(analysis),
        ]
    )
