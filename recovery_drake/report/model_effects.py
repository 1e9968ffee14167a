"""How much each model of the realistic scenario changes the paper run, on its own.

Run ``.venv/bin/python -m recovery_drake.report.model_effects``: it simulates the paper
scenario as printed and on the rigid body (``horizontal_model: rigid_body``),
then the rigid-body paper scenario with one part of
``recovery_drake/scenarios/realistic.yaml`` at a time, then the realistic
scenario itself, and prints a Markdown table of the outcome, the scope entry
and capture times, the relative speed at the capture, the closest approach of
tip and quadrotor, the largest tip error after the capture (how well the tip
stays on the quadrotor; only the gripper holds it there), the final tip error
and the time each limit was active.
The README's table is its output.
"""

import dataclasses
import time

from recovery_drake.report.summary import summarize
from recovery_drake.scenario import AirParameters, LoadScenario
from recovery_drake.systems.simulation import run_scenario


def variants():
    """(name, scenario): the paper as printed and on the rigid body, each model on
    its own on the rigid body (as every scenario beyond the paper's own
    reproduction flies), and the realistic run."""
    printed = LoadScenario(scenario_name="paper")
    paper = dataclasses.replace(printed, horizontal_model="rigid_body")
    real = LoadScenario(scenario_name="realistic")
    mean_air = dataclasses.replace(
        AirParameters(),
        mean_wind_m_per_s=real.air.mean_wind_m_per_s,
        carrier_velocity_m_per_s=real.air.carrier_velocity_m_per_s,
        rotor_drag_per_s=real.air.rotor_drag_per_s,
    )
    yield "paper (as printed)", printed
    yield "paper on the rigid body", paper
    yield "drag in the mean air (headwind)", dataclasses.replace(paper, air=mean_air)
    yield (
        "+ the gust",
        dataclasses.replace(paper, air=dataclasses.replace(mean_air, gusts=real.air.gusts)),
    )
    yield (
        "+ light Dryden turbulence",
        dataclasses.replace(
            paper,
            air=dataclasses.replace(mean_air, turbulence=real.air.turbulence),
            random_seed=real.random_seed,
        ),
    )
    yield "carrier climb", dataclasses.replace(paper, carrier_manoeuvres=real.carrier_manoeuvres)
    yield "rotor limits and lag", dataclasses.replace(paper, rotors=real.rotors)
    yield "joint torque-speed", dataclasses.replace(paper, arm_motor_model=real.arm_motor_model)
    yield (
        "sensing (RTK, camera, inertial; estimated)",
        dataclasses.replace(paper, sensing=real.sensing, random_seed=real.random_seed),
    )
    yield "gripper", dataclasses.replace(paper, grasp=real.grasp)
    yield "realistic (all, rally point upwind)", real


def _millimetres(value):
    return "-" if value is None else f"{value * 1000:.1f}"


def _speed(value):
    return "-" if value is None else f"{value:.3f}"


def _seconds(value):
    return "never" if value is None else f"{value:.3f}"


def main() -> None:
    print(
        "| run | outcome | scope entry (s) | capture (s) | relative speed at capture (m/s) "
        "| closest approach (mm) "
        "| largest tip error after capture (mm) | final tip error (mm) | limits active (s) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, scenario in variants():
        start = time.perf_counter()
        summary = summarize(run_scenario(scenario))
        wall = time.perf_counter() - start
        limits = ", ".join(
            f"{key} {value['active_s']:.2f}"
            for key, value in summary["limits"].items()
            if value["active_s"]
        )
        print(
            f"| {name} | {summary['outcome']} | {_seconds(summary['scope_entry_time_s'])} "
            f"| {_seconds(summary['capture_time_s'])} "
            f"| {_speed(summary['relative_speed_at_capture_m_per_s'])} "
            f"| {summary['closest_approach_m'] * 1000:.1f} "
            f"| {_millimetres(summary['max_tip_error_after_capture_m'])} "
            f"| {summary['final_tip_error_m'] * 1000:.1f} | {limits or 'none'} |"
            f"  <!-- {wall:.1f} s -->"
        )


if __name__ == "__main__":
    main()
