"""The speed issue's before and after, side by side in one process.

Run ``python -m benchmarks.before_after`` (the first part of ``make bench``).
The package as it was before the speed issue (benchmarks/baseline.py:
BASELINE_COMMIT, extracted from git) and the package as it is now are both
imported into this process.  For the paper and the realistic scenario, each
version's run (MakeSimulationDiagram, MakeSimulator, advance: what
run_scenario does, with the integrator's counters kept) is timed in turns,
before, after, before, after ..., best of ``--repeats``; then:

- wall time and real-time factor (simulated seconds per wall second);
- the integrator's steps and derivative evaluations;
- microseconds per derivative evaluation of the logged diagram (best of 3
  over 2000 states near the start, benchmarks/timing.py);
- the leaf systems of the logged diagram;
- the outcome, entry and capture of each, and the ratio before / after.

The ratios are what to read: absolute times on this shared 2-core machine
vary between sessions by up to 2.5x.
"""

import argparse
import time

from pydrake.systems.framework import Diagram

from benchmarks.baseline import baseline_version, current_version, using
from benchmarks.timing import microseconds_per_derivative

SCENARIOS = ("paper", "realistic")


def leaf_systems(system) -> int:
    if isinstance(system, Diagram):
        return sum(leaf_systems(child) for child in system.GetSystems())
    return 1


def timed_run(version, name):
    """One full run of a shipped scenario with this version: (wall s, figures)."""
    scenario_module = version.module("recovery_drake.scenario")
    simulation = version.module("recovery_drake.systems.simulation")
    simulator_module = version.module("recovery_drake.systems.simulator")
    scenario = scenario_module.LoadScenario(scenario_name=name)
    start = time.perf_counter()
    diagram, logger = simulation.MakeSimulationDiagram(scenario)
    simulator = simulator_module.MakeSimulator(diagram, scenario)
    simulator_module.advance(simulator, scenario.duration_s)
    wall = time.perf_counter() - start
    recovery = diagram.GetSubsystemByName("recovery_system")
    context = simulator.get_context()
    entry, capture = simulator_module.event_times(recovery, recovery.GetMyContextFromRoot(context))
    integrator = simulator.get_integrator()
    return wall, {
        "duration": scenario.duration_s,
        "steps": integrator.get_num_steps_taken(),
        "evaluations": integrator.get_num_derivative_evaluations(),
        "entry": entry,
        "capture": capture,
        "samples": logger.FindLog(context).num_samples(),
        "diagram": diagram,
    }


def measure(versions, name, repeats):
    best = {version.name: None for version in versions}
    figures = {}
    for _ in range(repeats):
        for version in versions:
            with using(version):
                wall, result = timed_run(version, name)
            if best[version.name] is None or wall < best[version.name]:
                best[version.name] = wall
            figures[version.name] = result
    for version in versions:
        result = figures[version.name]
        with using(version):
            result["us_per_evaluation"], _ = microseconds_per_derivative(result["diagram"])
        result["leaves"] = leaf_systems(result["diagram"])
        result["wall"] = best[version.name]
    return figures


def report(name, figures):
    before, after = figures["before"], figures["after"]
    print(f"\n{name} ({before['duration']:g} s simulated)")
    header = f"{'':<26} {'before':>12} {'after':>12} {'before/after':>13}"
    print(header)
    rows = (
        ("wall (s, best)", "wall", "{:.3f}"),
        ("steps", "steps", "{:d}"),
        ("derivative evaluations", "evaluations", "{:d}"),
        ("us per evaluation", "us_per_evaluation", "{:.1f}"),
        ("leaf systems", "leaves", "{:d}"),
    )
    for label, key, form in rows:
        ratio = before[key] / after[key] if after[key] else float("nan")
        print(
            f"{label:<26} {form.format(before[key]):>12} {form.format(after[key]):>12} "
            f"{ratio:>13.2f}"
        )
    rates = [f["duration"] / f["wall"] for f in (before, after)]
    print(
        f"{'real-time factor':<26} {rates[0]:>12.2f} {rates[1]:>12.2f} {rates[1] / rates[0]:>13.2f}"
    )
    print(f"{'scope entry (s)':<26} {before['entry']:>12.4f} {after['entry']:>12.4f}")
    print(f"{'capture (s)':<26} {before['capture']:>12.4f} {after['capture']:>12.4f}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = parser.parse_args(argv)
    versions = (baseline_version(), current_version())
    print(f"before: {versions[0].module('recovery_drake').__file__}")
    print(f"after:  {versions[1].module('recovery_drake').__file__}")
    for name in args.scenarios.split(","):
        report(name, measure(versions, name, args.repeats))


if __name__ == "__main__":
    main()
