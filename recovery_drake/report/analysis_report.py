"""The stability analysis of a scenario: one call, its JSON, its figures, its summary.

``analyze`` runs everything in ``linearization`` and ``gain_analysis`` for a
scenario and keeps the results in a ``StabilityAnalysis``;
``analysis_json`` turns that into the dictionary written as
``linearization.json`` (documented in the README's Analysis section),
``summary_text`` into the printed summary, and the ``figure_*`` functions
into matplotlib Figures (made without pyplot, so they work with any backend
and in notebooks).  ``write_analysis`` writes them all, atomically, into a
folder.
"""

import json
import math
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from recovery_drake.analysis import gain_analysis as gains_module
from recovery_drake.analysis import linearization
from recovery_drake.analysis.gain_analysis import (
    ARM_LOOP_STATES,
    GAIN_SET_LOOPS,
    QUADROTOR_LOOP_STATES,
    ArmLqrCheck,
    GainSweep,
    LqrCheck,
    Margins,
)
from recovery_drake.analysis.linearization import (
    ARM_STATE_NAMES,
    GAIN_SETS,
    QUADROTOR_INPUT_NAMES,
    QUADROTOR_STATE_NAMES,
    ArmOperatingPoint,
    LinearModel,
    QuadrotorOperatingPoint,
    SymbolicLinearization,
)
from recovery_drake.scenario import Scenario

JSON_NAME = "linearization.json"
FIGURE_NAMES = ("closed_loop_eigenvalues.png", "loop_margins.png", "gain_sweep.png")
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


def _require_closed_loops(scenario: Scenario) -> None:
    """Every gain of every loop must be positive for the PD analysis to apply."""
    gain_sets = {
        f"cascade_gains.{name}": getattr(scenario.cascade_gains, name)
        for name in ("K_z", "K_xy", "K_tau_roll", "K_tau_pitch", "K_tau_yaw")
    }
    gain_sets["arm_gains.kp"] = scenario.arm_gains.kp
    gain_sets["arm_gains.kd"] = scenario.arm_gains.kd
    for name, gains in gain_sets.items():
        if not min(gains) > 0:
            raise linearization.AnalysisError(
                f"{name} = {list(gains)} has a gain that is not positive: that loop is "
                "not a closed PD loop, so it has no LQR design, margins or sweep to analyse"
            )


def analyze(
    scenario: Scenario, *, source: str = "scenario", sweep_scales=None
) -> StabilityAnalysis:
    """Linearises the scenario's loops and analyses their gains.

    Args:
        scenario: a validated scenario.
        source: how the scenario was named (for the report).
        sweep_scales: the gain factors of the sweep (default 41 from 0.1 to 10).

    Raises:
        AnalysisError: no hover, no arm equilibrium, a gain set with a zero
            gain (an open loop has no LQR design or margins), or a failed
            linearisation.
    """
    _require_closed_loops(scenario)
    quadrotor_point = linearization.find_quadrotor_equilibrium(scenario)
    try:
        arm_point = linearization.arm_equilibrium(scenario, quadrotor_point.position)
    except linearization.AnalysisError as error:
        offset = quadrotor_point.offset_from_rally_point()
        if np.linalg.norm(offset) == 0:
            raise
        raise linearization.AnalysisError(
            f"{error} (the hover is {np.round(offset, 4).tolist()} m from the rally point: "
            "the cascade controller has no integral action against wind_force_N "
            f"{list(scenario.wind_force_N)} or rally_velocity_m_per_s "
            f"{list(scenario.rally_velocity_m_per_s)})"
        ) from None
    open_loop = linearization.quadrotor_open_loop(scenario, quadrotor_point)
    D = linearization.cascade_controller_jacobian(scenario, quadrotor_point)
    closed_loop = linearization.quadrotor_closed_loop(scenario, quadrotor_point)
    arm_open = linearization.arm_open_loop(scenario, arm_point)
    arm_D = linearization.arm_controller_jacobian(scenario, arm_point)
    arm_closed = linearization.arm_closed_loop(scenario, arm_point)
    design = gains_module.quadrotor_design_models(open_loop, D, scenario.cascade_gains)
    quadrotor_lqr = {
        gain_set: [gains_module.inverse_lqr(model) for model in models]
        for gain_set, models in design.items()
    }
    arm_lqr = gains_module.arm_inverse_lqr(
        gains_module.arm_design_models(scenario, arm_open, arm_point),
        arm_point,
        scenario.arm_gains.kd,
    )
    loops = gains_module.quadrotor_broken_loops(open_loop, D) + gains_module.arm_broken_loops(
        arm_open, arm_D
    )
    return StabilityAnalysis(
        scenario=scenario,
        source=source,
        quadrotor_operating_point=quadrotor_point,
        arm_operating_point=arm_point,
        quadrotor_open_loop=open_loop,
        cascade_jacobian=D,
        quadrotor_closed_loop=closed_loop,
        quadrotor_modes=gains_module.classify_modes(
            closed_loop.A, QUADROTOR_STATE_NAMES, QUADROTOR_LOOP_STATES
        ),
        symbolic=linearization.symbolic_hover_linearization(scenario),
        arm_open_loop=arm_open,
        arm_controller_jacobian=arm_D,
        arm_closed_loop=arm_closed,
        arm_modes=gains_module.classify_modes(arm_closed.A, ARM_STATE_NAMES, ARM_LOOP_STATES),
        quadrotor_lqr=quadrotor_lqr,
        arm_lqr=arm_lqr,
        broken_loops={loop.name: loop for loop in loops},
        margins={loop.name: gains_module.loop_margins(loop) for loop in loops},
        design_margins={
            gain_set: gains_module.loop_margins(models[0].broken_loop())
            for gain_set, models in design.items()
        },
        sweeps={
            gain_set: gains_module.gain_sweep(
                scenario, gain_set, sweep_scales, arm_operating_point=arm_point
            )
            for gain_set in GAIN_SETS
        },
    )


# ---- JSON -------------------------------------------------------------------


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


def lqr_verdict(checks: list) -> str:
    """Which of a gain set's models reproduce its gains, roundest weights first."""
    exact = sorted(
        (check for check in checks if check.exact), key=lambda check: check.significant_digits
    )
    if not exact:
        return "no model reproduces the gains as an LQR gain with diagonal Q and R = 1"

    def describe(check):
        weights = ", ".join(f"{q:g}" for q in check.Q)
        digits = check.significant_digits
        return (
            f"{check.model.name}: Q = diag({weights}) "
            f"({digits} significant digit{'s' if digits > 1 else ''})"
        )

    text = f"reproduced by the {describe(exact[0])}"
    if len(exact) > 1:
        others = "; ".join(describe(check) for check in exact[1:])
        text += f"; also by the {others}, less round, so the first is the likely design model"
    failing = [check.model.name for check in checks if not check.exact]
    if failing:
        text += f"; not by the {', '.join(failing)}"
    return text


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


def sweep_limits_from_margins(analysis: StabilityAnalysis, gain_set: str) -> dict:
    """The stability limits of a gain set's scale that its loops' gain margins predict."""
    loops = SWEEP_LOOPS[gain_set]
    if not loops:
        return None
    return {
        "upper": _number(min(analysis.margins[loop].gain_margin for loop in loops)),
        "lower": _number(max(analysis.margins[loop].gain_margin_lower for loop in loops)),
    }


def _sweep_json(analysis: StabilityAnalysis, sweep: GainSweep) -> dict:
    return {
        "scales": [_number(k) for k in sweep.scales],
        "max_real_part": [_number(v) for v in sweep.max_real_part],
        "eigenvalues": [_complex_list(row) for row in sweep.eigenvalues],
        "stable_at_paper_gains": sweep.stable_at_paper_gains,
        "stable_over_range": bool(np.all(sweep.max_real_part < 0)),
        "lower_limit": sweep.lower_limit,
        "upper_limit": sweep.upper_limit,
        "limits_from_gain_margins": sweep_limits_from_margins(analysis, sweep.gain_set),
    }


def analysis_json(analysis: StabilityAnalysis) -> dict:
    """The content of linearization.json (keys documented in the README)."""
    scenario = analysis.scenario
    quad_point = analysis.quadrotor_operating_point
    arm_point = analysis.arm_operating_point
    open_loop = analysis.quadrotor_open_loop
    cascade = scenario.cascade_gains
    lqr = {}
    for gain_set, checks in analysis.quadrotor_lqr.items():
        entry = {"gains": list(getattr(cascade, gain_set)), "loop": GAIN_SET_LOOPS[gain_set]}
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
    return {
        "scenario": analysis.source,
        "horizontal_model": scenario.horizontal_model,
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
            "parameters": [
                linearization.PARAMETER_SYMBOLS.get(n, n) for n in analysis.symbolic.parameters
            ],
            "nonzero": [
                f"{matrix}[{row}, {column}] = {text}"
                for matrix, row, column, text in analysis.symbolic.nonzero_entries()
            ],
        },
        "cascade_controller_jacobian": _matrix(analysis.cascade_jacobian),
        "quad_closed_loop_eigenvalues": _modes_json(
            analysis.quadrotor_modes, QUADROTOR_LOOP_STATES
        ),
        "arm_closed_loop_eigenvalues": _modes_json(analysis.arm_modes, ARM_LOOP_STATES),
        "lqr_weights": lqr,
        "margins": {
            name: {"broken_at": analysis.broken_loops[name].broken_at, **_margins_json(margins)}
            for name, margins in analysis.margins.items()
        },
        "gain_sweep": {
            gain_set: _sweep_json(analysis, sweep) for gain_set, sweep in analysis.sweeps.items()
        },
    }


# ---- the printed summary ----------------------------------------------------


def _format_scale(value) -> str:
    return "none" if value is None or not math.isfinite(value) else f"{value:.4g}x"


def _format_gain_margin(value: float) -> str:
    return "inf" if not math.isfinite(value) else f"{value:.4g}"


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
    return "\n".join(
        [
            f"operating point    hover at {np.round(point.position, 4).tolist()} m "
            f"({offset * 1000:.3f} mm from the rally point), "
            f"F = {point.thrust_and_torques[0]:.4f} N",
            "                   arm at q* = "
            f"{np.round(np.degrees(analysis.arm_operating_point.positions), 3).tolist()} deg",
            "quad open loop     Linearize (AutoDiffXd): max |eigenvalue| "
            f"{np.max(np.abs(open_eigenvalues)):.3g} (chains of integrators)",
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
    return "\n".join(lines)


def sweep_text(analysis: StabilityAnalysis) -> str:
    """Each gain set's stability limits in the sweep, and those its gain margins predict."""
    first = next(iter(analysis.sweeps.values()))
    lines = [
        f"gain sweep         {first.scales[0]:g}x to {first.scales[-1]:g}x the paper's gains "
        f"({len(first.scales)} scales)"
    ]
    for gain_set, sweep in analysis.sweeps.items():
        text = sweep_limits_text(sweep)
        predicted = sweep_limits_from_margins(analysis, gain_set)
        if predicted is not None:
            bounds = []
            if predicted["lower"]:
                bounds.append(f"unstable below {_format_scale(predicted['lower'])}")
            if predicted["upper"] is not None:
                bounds.append(f"unstable above {_format_scale(predicted['upper'])}")
            text += f" (gain margins: {', '.join(bounds) or 'stable at any scale'})"
        lines.append(f"  {gain_set:<12} {text}")
    return "\n".join(lines)


def sweep_limits_text(sweep: GainSweep) -> str:
    """Where a sweep loses stability, in words."""
    if not sweep.stable_at_paper_gains:
        return "unstable at the paper's gains"
    found = []
    if sweep.lower_limit is not None:
        found.append(f"below {_format_scale(sweep.lower_limit)}")
    if sweep.upper_limit is not None:
        found.append(f"above {_format_scale(sweep.upper_limit)}")
    return f"loses stability {' and '.join(found)}" if found else "stable over the range"


def summary_text(analysis: StabilityAnalysis) -> str:
    """A readable summary of the analysis (what ``recovery-drake analyze`` prints)."""
    return "\n".join(
        [
            operating_point_text(analysis),
            modes_text("quad closed loop", analysis.quadrotor_modes),
            modes_text("arm closed loop", analysis.arm_modes),
            lqr_text(analysis),
            margins_text(analysis),
            sweep_text(analysis),
        ]
    )


# ---- figures ----------------------------------------------------------------

_LOOP_COLOURS = {
    "altitude": "tab:blue",
    "x": "tab:orange",
    "y": "tab:green",
    "roll": "tab:red",
    "pitch": "tab:purple",
    "yaw": "tab:brown",
    "joint1": "tab:blue",
    "joint2": "tab:orange",
    "joint3": "tab:green",
}


def figure_eigenvalues(analysis: StabilityAnalysis) -> Figure:
    """The closed-loop eigenvalues of the quadrotor and the arm, coloured by loop."""
    figure = Figure(figsize=(11, 4.5), layout="constrained")
    axes = figure.subplots(1, 2)
    for ax, modes, title in (
        (axes[0], analysis.quadrotor_modes, "quadrotor + cascade controller"),
        (axes[1], analysis.arm_modes, "arm + PD/gravity (target fixed)"),
    ):
        for number, loop in enumerate(dict.fromkeys(m.loop for m in modes)):
            values = np.array([m.eigenvalue for m in modes if m.loop == loop])
            ax.scatter(
                values.real,
                values.imag,
                s=70 - 8 * number,  # loops with equal eigenvalues stay visible
                marker="osD^vP"[number % 6],
                label=loop,
                color=_LOOP_COLOURS.get(loop),
            )
        ax.axvline(0.0, color="k", linewidth=0.8)
        ax.set_xscale("symlog", linthresh=1.0)
        # Room on the left for the fastest pole (the yaw loop's -160.7 1/s).
        fastest = min(m.eigenvalue.real for m in modes)
        ax.set_xlim(left=min(-10.0, 2.0 * fastest), right=1.0)
        ax.set_xlabel("Re [1/s] (symlog)")
        ax.set_ylabel("Im [rad/s]")
        ax.set_title(title, fontsize="medium")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    figure.suptitle("Closed-loop eigenvalues at the operating point")
    return figure


def figure_margins(analysis: StabilityAnalysis) -> Figure:
    """Bode plots of every broken loop, with the crossovers marked."""
    figure = Figure(figsize=(12, 7), layout="constrained")
    axes = figure.subplots(2, 2, sharex="col")
    groups = (tuple(QUADROTOR_LOOP_STATES), tuple(ARM_LOOP_STATES))
    for column, names in enumerate(groups):
        for name in names:
            # y and pitch repeat x and roll exactly: drawn dashed on top, so
            # both stay visible.
            style = "--" if name in ("y", "pitch") else "-"
            loop = analysis.broken_loops[name]
            margins = analysis.margins[name]
            w = gains_module.default_frequencies(loop)
            response = loop.frequency_response(w)
            colour = _LOOP_COLOURS.get(name)
            label = (
                f"{name}: PM {margins.phase_margin_deg:.1f} deg, "
                f"DM {margins.delay_margin_s * 1000:.1f} ms"
            )
            axes[0, column].semilogx(
                w, 20 * np.log10(np.abs(response)), style, color=colour, label=label
            )
            phase = np.degrees(np.unwrap(np.angle(response)))
            # Shift by whole turns so that the high-frequency end lies in (-360, 0].
            phase -= 360.0 * np.ceil(phase[-1] / 360.0)
            axes[1, column].semilogx(w, phase, style, color=colour, label=name)
            if math.isfinite(margins.crossover_rad_s):
                axes[0, column].plot(margins.crossover_rad_s, 0.0, "o", color=colour)
        axes[0, column].axhline(0.0, color="k", linewidth=0.8)
        axes[1, column].axhline(-180.0, color="k", linewidth=0.8)
        axes[0, column].set_ylabel("|L(jw)| [dB]")
        axes[1, column].set_ylabel("angle L(jw) [deg]")
        axes[1, column].set_xlabel("w [rad/s]")
        axes[0, column].legend(fontsize="x-small")
        for ax in axes[:, column]:
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_title("quadrotor loops, each broken with the others closed", fontsize="medium")
    axes[0, 1].set_title("arm joints, each broken at its torque", fontsize="medium")
    figure.suptitle("Loop transfer functions L(jw)")
    return figure


def figure_gain_sweep(analysis: StabilityAnalysis) -> Figure:
    """Root-locus style: closed-loop eigenvalues as each gain set is scaled."""
    figure = Figure(figsize=(13, 8), layout="constrained")
    axes = figure.subplots(2, 3).ravel()
    scatter = None
    for ax, (gain_set, sweep) in zip(axes, analysis.sweeps.items(), strict=True):
        colour = np.repeat(np.log10(sweep.scales), sweep.eigenvalues.shape[1])
        values = sweep.eigenvalues.ravel()
        scatter = ax.scatter(
            values.real, values.imag, c=colour, cmap="viridis", s=8, vmin=-1, vmax=1
        )
        paper = np.linalg.eigvals(
            analysis.arm_closed_loop.A if gain_set == "K_arm" else analysis.quadrotor_closed_loop.A
        )
        ax.scatter(paper.real, paper.imag, marker="x", color="k", s=30, label="paper's gains")
        ax.axvline(0.0, color="r", linewidth=0.8)
        ax.set_xscale("symlog", linthresh=1.0)
        limits = []
        if sweep.lower_limit is not None:
            limits.append(f"unstable below {sweep.lower_limit:.3g}x")
        if sweep.upper_limit is not None:
            limits.append(f"unstable above {sweep.upper_limit:.3g}x")
        ax.set_title(
            f"{gain_set}: " + (", ".join(limits) or "stable throughout"), fontsize="medium"
        )
        ax.set_xlabel("Re [1/s] (symlog)")
        ax.set_ylabel("Im [rad/s]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize="small")
    colour_bar = figure.colorbar(scatter, ax=list(axes), shrink=0.8)
    colour_bar.set_label("log10(scale of the gain set)")
    figure.suptitle("Closed-loop eigenvalues as each gain set is scaled (P and D alike)")
    return figure


def figure_delay_confirmation(
    analysis: StabilityAnalysis, loops=("altitude", "x", "roll", "joint1"), fraction: float = 0.03
) -> Figure:
    """Each loop simulated through a delay just under and just over its delay margin.

    Uses gain_analysis.confirm_delay_margin (Drake's DiscreteTimeDelay).
    """
    figure = Figure(figsize=(12, 2.6 * len(loops)), layout="constrained")
    axes = np.atleast_1d(figure.subplots(len(loops), 1))
    for ax, name in zip(axes, loops, strict=True):
        margins = analysis.margins[name]
        for response, style in zip(
            gains_module.confirm_delay_margin(
                analysis.broken_loops[name], margins, fraction=fraction
            ),
            ("-", "--"),
            strict=True,
        ):
            verdict = "decays" if response.stable else "grows"
            ax.semilogy(
                response.times,
                np.abs(response.output),
                style,
                linewidth=0.8,
                label=f"delay {response.delay_s * 1000:.2f} ms: {verdict} "
                f"(x{response.growth_ratio:.3g} per quarter)",
            )
        ax.set_title(
            f"{name}: delay margin {margins.delay_margin_s * 1000:.2f} ms", fontsize="medium"
        )
        ax.set_ylabel("|cut signal|")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="upper left")
    axes[-1].set_xlabel("time [s]")
    figure.suptitle(f"Delay margins confirmed: delays {1 - fraction:g}x and {1 + fraction:g}x")
    return figure


def write_analysis(analysis: StabilityAnalysis, output_dir: Path) -> dict:
    """Writes linearization.json and the figures into output_dir, all or none.

    Returns:
        The JSON dictionary.
    """
    from recovery_drake.report.files import staged_output

    content = analysis_json(analysis)
    with staged_output(Path(output_dir)) as staging:
        (staging / JSON_NAME).write_text(json.dumps(content, indent=1, allow_nan=False) + "\n")
        for name, make in zip(
            FIGURE_NAMES, (figure_eigenvalues, figure_margins, figure_gain_sweep), strict=True
        ):
            make(analysis).savefig(staging / name, dpi=110)
    return content
