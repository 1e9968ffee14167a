"""The paper's Fig. 4 and Fig. 5, from a run."""

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from recovery_drake.model.state import (  # noqa: E402
    ARM_JOINT_COUNT,
    EULER_ANGLES,
    JOINT_ANGLES,
    POSITION,
)
from recovery_drake.systems.simulation import RunResult  # noqa: E402

_AXES = ("x (north)", "y (east)", "z (down)")


def _mark_events(ax, result: RunResult) -> None:
    for time, label, style in (
        (result.scope_entry_time_s, "scope entry", ":"),
        (result.capture_time_s, "capture", "--"),
    ):
        if math.isfinite(time):
            ax.axvline(
                time, color="0.4", linestyle=style, linewidth=1.0, label=f"{label} {time:.2f} s"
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
