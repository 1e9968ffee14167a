"""The stability analysis as matplotlib Figures.

Made without pyplot, so they work with any backend and in notebooks.
"""

import math

import numpy as np
from matplotlib.figure import Figure

from recovery_drake.analysis.analyze import StabilityAnalysis
from recovery_drake.analysis.delay import confirm_delay_margin
from recovery_drake.analysis.loops import ARM_LOOP_STATES, QUADROTOR_LOOP_STATES
from recovery_drake.analysis.margins import default_frequencies, undamped_poles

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
        (
            axes[0],
            analysis.quadrotor_modes,
            f"quadrotor + {analysis.quadrotor_controller} controller",
        ),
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


def _annotate_undamped_poles(axes, loop, w, magnitude_db, colour) -> None:
    """Marks each undamped pole of a cut loop: there |L| is infinite, the phase jumps."""
    for pole, zeros in undamped_poles(loop):
        frequency = pole.imag
        for ax in axes:
            ax.axvline(frequency, color=colour, linestyle=":", linewidth=0.8)
        nearest = int(np.argmin(np.abs(np.log(w / frequency))))
        zero_text = ", ".join(
            f"{z.real:.2f}" + (f"{z.imag:+.2f}j" if abs(z.imag) > 1e-9 else "")
            for z in sorted(zeros, key=lambda z: (z.real, z.imag))
            if z.imag >= -1e-9
        )
        axes[0].annotate(
            f"{loop.name}: undamped pole pair ±{frequency:.3f}j of the cut loop,\n"
            f"cancelled by no zero ({zero_text}):\n"
            "|L| is infinite there and the phase drops 180 deg;\n"
            "the spike's height is the grid's nearest point",
            xy=(w[nearest], magnitude_db[nearest]),
            xytext=(0.03, 0.2),  # the empty lower left of the magnitude plot
            textcoords="axes fraction",
            fontsize="x-small",
            va="top",
            color=colour,
            bbox={"facecolor": "white", "edgecolor": colour, "alpha": 0.9, "linewidth": 0.5},
            arrowprops={"arrowstyle": "->", "color": colour, "linewidth": 0.8},
        )


def figure_margins(analysis: StabilityAnalysis) -> Figure:
    """Bode plots of every broken loop, with the crossovers and undamped poles marked."""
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
            w = default_frequencies(loop)
            response = loop.frequency_response(w)
            magnitude_db = 20 * np.log10(np.abs(response))
            colour = _LOOP_COLOURS.get(name)
            label = (
                f"{name}: PM {margins.phase_margin_deg:.1f} deg, "
                f"DM {margins.delay_margin_s * 1000:.1f} ms"
            )
            axes[0, column].semilogx(w, magnitude_db, style, color=colour, label=label)
            phase = np.degrees(np.unwrap(np.angle(response)))
            # Shift by whole turns so that the high-frequency end lies in (-360, 0].
            phase -= 360.0 * np.ceil(phase[-1] / 360.0)
            axes[1, column].semilogx(w, phase, style, color=colour, label=name)
            if math.isfinite(margins.crossover_rad_s):
                axes[0, column].plot(margins.crossover_rad_s, 0.0, "o", color=colour)
            _annotate_undamped_poles(axes[:, column], loop, w, magnitude_db, colour)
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
    for ax in axes[len(analysis.sweeps) :]:
        ax.set_visible(False)  # the integral controller's analysis sweeps K_arm alone
    for ax, (gain_set, sweep) in zip(axes, analysis.sweeps.items(), strict=False):
        colour = np.repeat(np.log10(sweep.scales), sweep.eigenvalues.shape[1])
        values = sweep.eigenvalues.ravel()
        scatter = ax.scatter(
            values.real, values.imag, c=colour, cmap="viridis", s=8, vmin=-1, vmax=1
        )
        paper = np.linalg.eigvals(
            analysis.arm_closed_loop.A if gain_set == "K_arm" else analysis.quadrotor_closed_loop.A
        )
        ax.scatter(paper.real, paper.imag, marker="x", color="k", s=30, label="scenario's gains")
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

    Uses analysis.delay.confirm_delay_margin (Drake's DiscreteTimeDelay).
    """
    figure = Figure(figsize=(12, 2.6 * len(loops)), layout="constrained")
    axes = np.atleast_1d(figure.subplots(len(loops), 1))
    for ax, name in zip(axes, loops, strict=True):
        margins = analysis.margins[name]
        for response, style in zip(
            confirm_delay_margin(analysis.broken_loops[name], margins, fraction=fraction),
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
