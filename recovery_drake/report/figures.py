"""The paper's Fig. 4 and Fig. 5, Fig. 6 (the air and the limits), Fig. 7
(the estimate against the truth) and Fig. 8 (the catch and the carry), from a
run."""

import math

import matplotlib.pyplot as plt
import numpy as np

from recovery_drake.model import frames
from recovery_drake.model.actuators import mixing_matrix
from recovery_drake.model.state import (
    ARM_JOINT_COUNT,
    EULER_ANGLES,
    JOINT_ANGLES,
    POSITION,
)
from recovery_drake.report.summary import limit_activity
from recovery_drake.systems.simulation import RunResult

_AXES = ("x (north)", "y (east)", "z (down)")


def _mark_events(ax, result: RunResult, labelled: bool = True) -> None:
    for time, label, style in (
        (result.scope_entry_time_s, "scope entry", ":"),
        (result.capture_time_s, "capture", "--"),
    ):
        if math.isfinite(time):
            ax.axvline(
                time,
                color="0.4",
                linestyle=style,
                linewidth=1.0,
                label=f"{label} {time:.2f} s" if labelled else None,
            )


def figure4_positions(result: RunResult):
    """Fig. 4: positions vs time of the quadrotor CoM and the arm tip, in N."""
    figure, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 8), constrained_layout=True)
    rally = result.scenario.rally_point_m
    for i, ax in enumerate(axes):
        ax.plot(result.times, result.quadrotor_state[:, POSITION][:, i], label="quadrotor CoM")
        ax.plot(result.times, result.tip_position[:, i], label="arm tip")
        ax.axhline(rally[i], color="k", linewidth=0.8, linestyle="-.", label="rally point")
        _mark_events(ax, result)
        ax.set_ylabel(f"{_AXES[i]} [m]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    figure.suptitle("Fig. 4: positions in the carrier's NED frame")
    return figure


def figure5_angles(result: RunResult):
    """Fig. 5: quadrotor Euler angles and arm joint angles vs time."""
    figure, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 6.5), constrained_layout=True)
    for i, name in enumerate(("roll phi", "pitch theta", "yaw psi")):
        axes[0].plot(
            result.times, np.degrees(result.quadrotor_state[:, EULER_ANGLES][:, i]), label=name
        )
    for i in range(ARM_JOINT_COUNT):
        axes[1].plot(
            result.times,
            np.degrees(result.arm_state[:, JOINT_ANGLES][:, i]),
            label=f"joint q{i + 1}",
        )
    for ax, title in zip(axes, ("quadrotor attitude", "arm joints"), strict=True):
        _mark_events(ax, result)
        ax.set_ylabel("angle [deg]")
        ax.set_title(title, fontsize="medium")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small", framealpha=0.9)
    axes[-1].set_xlabel("time [s]")
    figure.suptitle("Fig. 5: angles in the system")
    return figure


def _shade(ax, activity: dict, color: str, label: str) -> None:
    """Shades the intervals in which a limit was active (report/summary.limit_activity)."""
    for i, (start, end) in enumerate(activity["intervals"]):
        ax.axvspan(start, end, color=color, alpha=0.15, label=label if i == 0 else None)


def _rolling(t, values, reduce):
    """``reduce`` (np.min, np.max, np.mean) of each column over ENVELOPE_S about each row."""
    rows = max(1, round(ENVELOPE_S / max(float(np.median(np.diff(t))), 1e-12)))
    padded = np.pad(values, ((rows // 2, rows - 1 - rows // 2), (0, 0)), mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, rows, axis=0)
    return reduce(windows, axis=-1)


# The window of a command's drawn range (s).
ENVELOPE_S = 0.1


def figure6_disturbances(result: RunResult, limits: dict = None):
    """Fig. 6 (not in the paper): the air, the forces and the actuator limits.

    Four panels against time: the air's velocity through N; the external
    force on the quadrotor from the air and the carrier (wind force, drag,
    the carrier's fictitious force; not the gripper's pull, Fig. 8); the
    rotor thrusts, applied as their mean over ENVELOPE_S and the four
    commands as the band of their range over it (they chatter), against [0, max]
    (with ideal rotors: the total thrust F, commanded = applied); the joint
    torques, commanded and applied, against the effort limit.  Shaded: every
    interval in which a limit was active (``limits``: limit_activity's with
    every interval, computed from the run when None or truncated).
    """
    scenario = result.scenario
    signals = result.signals
    t = result.times
    if limits is None or any(
        len(activity["intervals"]) < activity["interval_count"] for activity in limits.values()
    ):
        limits = limit_activity(result, listed=None)
    figure, axes = plt.subplots(4, 1, sharex=True, figsize=(8, 10), constrained_layout=True)
    for i, name in enumerate(_AXES):
        axes[0].plot(t, signals["air_velocity"][:, i], label=name)
        axes[1].plot(t, signals["quadrotor_external_force"][:, i], label=name)
    axes[0].set_ylabel("air velocity\nthrough N [m/s]")
    axes[1].set_ylabel("force of the air and\nthe carrier on the\nquadrotor [N]")
    rotors = scenario.rotors
    if rotors.is_limited():
        M = mixing_matrix(scenario.quadrotor.arm_length_m, rotors.yaw_torque_per_thrust_m)
        inverse = np.linalg.inv(M).T
        commanded = signals["thrust_and_torques"] @ inverse
        applied = signals["applied_thrust_and_torques"] @ inverse
        # The commands chatter by more than the thrust's range: drawn as the
        # band of all four's range over ENVELOPE_S, the applied thrusts as
        # their mean over it.
        axes[2].fill_between(
            t,
            _rolling(t, commanded, np.min).min(axis=1),
            _rolling(t, commanded, np.max).max(axis=1),
            color="0.6",
            alpha=0.4,
            linewidth=0,
            label="commands' range",
        )
        mean = _rolling(t, applied, np.mean)
        for i in range(applied.shape[1]):
            axes[2].plot(t, mean[:, i], label=f"rotor {i + 1}", linewidth=1.0)
        for bound in (0.0, rotors.max_thrust_per_rotor_N):
            axes[2].axhline(bound, color="k", linewidth=0.8, linestyle="-.")
        axes[2].set_ylim(-0.5 * rotors.max_thrust_per_rotor_N, 1.5 * rotors.max_thrust_per_rotor_N)
        _shade(axes[2], limits["rotor_thrust"], "tab:red", "thrust limited")
        axes[2].set_ylabel(
            f"rotor thrust [N]\n(over {ENVELOPE_S:g} s: mean\napplied, band: commands)"
        )
    else:
        axes[2].plot(t, signals["applied_thrust_and_torques"][:, 0], label="F (ideal rotors)")
        axes[2].set_ylabel("total thrust F [N]")
    _shade(axes[2], limits["thrust_guard"], "tab:purple", "tilt guard (13b)")
    for i in range(ARM_JOINT_COUNT):
        (line,) = axes[3].plot(t, signals["joint_torque"][:, i], label=f"tau{i + 1}")
        axes[3].plot(
            t,
            signals["joint_torque_command"][:, i],
            color=line.get_color(),
            linestyle=":",
            linewidth=0.8,
        )
    _shade(axes[3], limits["joint_effort"], "tab:red", "effort limited")
    if "joint_torque_speed" in limits:
        _shade(axes[3], limits["joint_torque_speed"], "tab:orange", "torque-speed limited")
    axes[3].set_ylabel("joint torque [N m]\n(dotted: command)")
    for ax in axes:
        _mark_events(ax, result)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="x-small", ncol=2, framealpha=0.9)
    axes[-1].set_xlabel("time [s]")
    figure.suptitle("Fig. 6: air, external forces and actuator limits")
    return figure


def _measurements(signals: dict, name: str):
    """(sample times, values (k, 3)) of the distinct valid samples of a measurement."""
    block = signals[name]
    valid = block[:, 4] > 0.5
    times, first = np.unique(block[valid, 3], return_index=True)
    return times, block[valid][first, :3]


def figure7_estimate(result: RunResult):
    """Fig. 7 (not in the paper): what the controllers saw against the truth.

    For each axis of N, the estimated position with its +-2 sigma band, the
    true position and the measurements the filter received (satellite fixes
    and camera samples, at their sample times); below, the estimation error
    with the same band and the measurements' errors; the vision hand-over
    (the first camera sample received) marked.  With ``sensing: exact`` the
    estimate is the truth and there are no measurements.
    """
    scenario = result.scenario
    t = result.times
    signals = result.signals
    estimate = signals["estimate"]
    truth = result.quadrotor_state[:, POSITION]
    figure, axes = plt.subplots(3, 2, sharex=True, figsize=(10, 8), constrained_layout=True)
    exact = not scenario.sensing.is_estimated()
    seen = signals["vision_measurement"][:, 4] > 0.5
    handover = t[np.argmax(seen)] if seen.any() else math.nan
    samples = {
        "satellite": (_measurements(signals, "satellite_measurement"), "tab:orange", 4),
        "camera": (_measurements(signals, "vision_measurement"), "tab:green", 2),
    }
    for i, name in enumerate(_AXES):
        value, sigma = estimate[:, i], estimate[:, 9 + i]
        ax, error_ax = axes[i]
        ax.plot(t, truth[:, i], color="k", linewidth=1.0, label="truth")
        ax.plot(t, value, color="tab:blue", linewidth=1.0, label="estimate")
        ax.fill_between(
            t, value - 2 * sigma, value + 2 * sigma, color="tab:blue", alpha=0.2, label="+-2 sigma"
        )
        error_ax.plot(t, value - truth[:, i], color="tab:blue", linewidth=1.0)
        error_ax.fill_between(t, -2 * sigma, 2 * sigma, color="tab:blue", alpha=0.2)
        for label, ((times, values), color, marker_size) in samples.items():
            if times.size:
                ax.plot(times, values[:, i], ".", color=color, markersize=marker_size, label=label)
                error = values[:, i] - np.interp(times, t, truth[:, i])
                error_ax.plot(times, error, ".", color=color, markersize=marker_size)
        ax.set_ylabel(f"{name} [m]")
        error_ax.set_ylabel("error [m]")
        for a in (ax, error_ax):
            if math.isfinite(handover):
                a.axvline(
                    handover,
                    color="tab:green",
                    linestyle="--",
                    linewidth=1.0,
                    label=f"vision from {handover:.2f} s",
                )
            _mark_events(a, result)
            a.grid(True, alpha=0.3)
    if not exact:
        # The prior's +-2 m at t = 0 would hide the errors of the rest of the run:
        # the error panels show the middle 98 % of the satellite's errors, or
        # 3 times the filter's typical band, whichever is wider.
        (times, values), _, _ = samples["satellite"]
        for i, error_ax in enumerate(axes[:, 1]):
            sigma = estimate[:, 9 + i]
            band = 3.0 * 2.0 * np.nanmedian(sigma) if np.isfinite(sigma).any() else 0.0
            if times.size:
                error = values[:, i] - np.interp(times, t, truth[:, i])
                band = max(band, 1.2 * np.nanpercentile(np.abs(error), 98))
            if math.isfinite(band) and band > 0.0:
                error_ax.set_ylim(-band, band)
    axes[0][0].legend(loc="upper right", fontsize="x-small")
    for a in axes[-1]:
        a.set_xlabel("time [s]")
    title = "exact state (sensing: exact)" if exact else "Kalman filter on satellite and vision"
    figure.suptitle(f"Fig. 7: the position the controllers act on, {title}")
    return figure


def figure8_grasp(result: RunResult):
    """Fig. 8 (not in the paper): the catch and the carry (model/grasp.py).

    Five panels against time: the gripper's force on the quadrotor (its
    size and components) against its limit; the tip-to-quadrotor distance
    against the capture radius; the quadrotor's applied thrust against hover
    and idle; the joint torques against the effort limit; the joint angles
    and the stow pose.  Marked: the capture, the end of the confirmation
    time (the thrust ramp and the stow begin), the end of the stow and, if
    it broke, the loss.  Without a gripper the force is zero throughout.
    """
    scenario = result.scenario
    grasp = scenario.grasp
    signals = result.signals
    t = result.times
    figure, axes = plt.subplots(5, 1, sharex=True, figsize=(8, 12), constrained_layout=True)
    force = signals["grasp_force"]
    axes[0].plot(t, np.linalg.norm(force, axis=1), color="k", label="|f|")
    for i, name in enumerate(_AXES):
        axes[0].plot(t, force[:, i], linewidth=0.8, label=name)
    axes[0].set_ylabel("gripper force on\nthe quadrotor [N]")
    distance = np.linalg.norm(result.tip_position - result.quadrotor_state[:, POSITION], axis=1)
    axes[1].plot(t, 100.0 * distance, color="k", label="|p_T - p_Q|")
    axes[1].axhline(
        100.0 * scenario.capture_radius_m, color="tab:red", linestyle="-.", label="capture radius"
    )
    axes[1].set_ylim(0.0, max(4.0 * 100.0 * scenario.capture_radius_m, 1.0))
    axes[1].set_ylabel("tip to quadrotor [cm]")
    weight = scenario.quadrotor.mass_kg * frames.GRAVITY_M_PER_S2
    axes[2].plot(t, signals["applied_thrust_and_torques"][:, 0], color="k", label="applied F")
    axes[2].axhline(weight, color="0.5", linestyle=":", label=f"hover m g {weight:.1f} N")
    angles = result.arm_state[:, JOINT_ANGLES]
    for i in range(ARM_JOINT_COUNT):
        axes[3].plot(t, result.joint_torque[:, i], label=f"tau{i + 1}")
        axes[4].plot(t, angles[:, i], label=f"q{i + 1}")
    axes[3].set_ylabel("joint torque [N m]")
    axes[4].set_ylabel("joint angle [rad]")
    held_from = result.capture_time_s + grasp.confirmation_s
    title = "Fig. 8: the catch and the carry"
    if grasp.is_on():
        axes[0].axhline(grasp.max_force_N, color="tab:red", linestyle="-.", label="force limit")
        idle = grasp.idle_thrust_fraction * weight
        axes[2].axhline(idle, color="tab:green", linestyle=":", label=f"idle {idle:.2f} N")
        for i, angle in enumerate(grasp.stow_positions_rad):
            axes[4].axhline(angle, color=f"C{i}", linestyle=":", linewidth=0.8)
        axes[4].plot([], [], color="0.5", linestyle=":", label="stow pose")
        title += f", {result.outcome}"
    else:
        title += " (no gripper: grasp.model none)"
    axes[2].set_ylabel("quadrotor thrust [N]")
    for k, ax in enumerate(axes):
        # The events' lines are in every panel, their legend in the top one.
        labelled = k == 0
        _mark_events(ax, result, labelled)
        if grasp.is_on() and math.isfinite(held_from):
            ax.axvline(
                held_from,
                color="tab:green",
                linestyle="--",
                linewidth=1.0,
                label=f"to idle and stow {held_from:.2f} s" if labelled else None,
            )
            ax.axvline(
                held_from + grasp.stow_s,
                color="tab:green",
                linestyle=":",
                linewidth=1.0,
                label=f"stowed {held_from + grasp.stow_s:.2f} s" if labelled else None,
            )
        if math.isfinite(result.grasp_lost_time_s):
            ax.axvline(
                result.grasp_lost_time_s,
                color="tab:red",
                linewidth=1.5,
                label=f"lost {result.grasp_lost_time_s:.2f} s" if labelled else None,
            )
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="x-small", ncol=2, framealpha=0.9)
    axes[-1].set_xlabel("time [s]")
    figure.suptitle(title)
    return figure
