"""Times the paper scenario in Drake beside an independent scipy integration.

Run ``python benchmarks/bench_paper.py`` (``make bench``).  It prints:

1. the Drake run (recovery_drake.simulation.run_scenario, 15 s simulated) with
   each backend (``systems: compiled``, the default, and ``systems: python``):
   wall time of the best of 3 runs, split into building the diagram and the
   rest, the real-time factor (simulated seconds per wall second), the
   integrator's steps and derivative evaluations, and the cost of one
   derivative evaluation of the whole recovery diagram, beside that of the
   arm's MultibodyPlant with its JointStiffnessController alone (C++ in both
   backends: the floor no backend of ours goes below);
2. scipy ``solve_ivp`` of the same closed loop written in plain ``math``
   (benchmarks/scipy_peer.py, what a user would write for speed; and, as an
   equation check, through the package's own model functions,
   tests/oracles/scipy_reference.py) with LSODA, BDF and RK45 at the Drake run's
   accuracy (``rtol = atol = simulator_config.accuracy``) and at 1e-7, each
   compared with the Drake run's state at t = 15 s and at its logged samples,
   and all of them (Drake included) with a tight DOP853 solution
   (rtol = atol = 1e-11), whose difference from Drake is Drake's own error;
3. the ratio drake_wall / best_scipy_wall for each backend, all measured in
   this process, at equal tolerance and at matched accuracy.  Drake's step is capped by
   max_step_size and the 0.01 s logging period, so at a loose accuracy it is
   far more accurate than a scipy run at the same tolerance;
4. the paper run for 15, 60 and 600 s simulated, each in a fresh process:
   wall time and peak memory (linear cost, flat memory);
5. a cProfile of one Drake run of each backend: the top 15 functions by
   total (own) time and by cumulative time.
"""

import cProfile
import dataclasses
import math
import pstats
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from benchmarks.scipy_peer import PlainClosedLoop
from benchmarks.timing import REPEATS, best_of, microseconds_per_derivative
from recovery_drake.model.state import POSITION as QUADROTOR_POSITION
from recovery_drake.report.model_effects import variants
from recovery_drake.scenario import SYSTEMS_BACKENDS, LoadScenario
from recovery_drake.systems.arm_plant import MakeArmPlant
from recovery_drake.systems.diagrams import AddPdGravityController
from recovery_drake.systems.names import RECOVERY_DIAGRAM
from recovery_drake.systems.simulation import MakeRunDiagram, MakeSimulationDiagram, run_scenario
from recovery_drake.systems.simulator import MakeSimulator, advance
from tests.oracles.scipy_reference import POSITIONS, ClosedLoopModel, simulate

METHODS = ("LSODA", "BDF", "RK45")
EXTRA_TOLERANCE = 1e-7
TIGHT_TOLERANCE = 1e-11
PROFILE_ROWS = 15
AGREEMENT_GOAL = 1e-4
# A scipy run counts as "as accurate as Drake" within this factor of its error.
MATCHED_ERROR_FACTOR = 2.0


def drake_final_state(run) -> np.ndarray:
    """The 18-state [quadrotor (12), q (3), w (3)] of a Drake run's last sample."""
    return np.concatenate([run.quadrotor_state[-1], run.arm_state[-1]])


def max_differences(state, reference):
    """(max |dp_quad|, max |dq_arm|, max over all 18 states)."""
    difference = np.abs(np.asarray(state) - np.asarray(reference))
    return difference[QUADROTOR_POSITION].max(), difference[POSITIONS].max(), difference.max()


def short_name(function_key) -> str:
    filename, line, name = function_key
    if filename == "~":
        return name
    return f"{Path(filename).name}:{line}({name})"


def profile_table(stats: pstats.Stats, sort_key: str, rows: int):
    """Lines of the top functions by ``sort_key`` ("tottime" or "cumtime")."""
    column = {"tottime": 2, "cumtime": 3}[sort_key]
    entries = sorted(stats.stats.items(), key=lambda item: item[1][column], reverse=True)
    lines = [f"  {'ncalls':>9} {'tottime':>8} {'cumtime':>8}  function"]
    for key, (_, ncalls, tottime, cumtime, _) in entries[:rows]:
        lines.append(f"  {ncalls:>9} {tottime:>8.3f} {cumtime:>8.3f}  {short_name(key)}")
    return lines


# Simulated durations of the scaling rows: the cost should grow linearly, the
# memory stay flat (the log grows by 25 doubles per 0.01 s: 30 MB at 600 s).
SCALING_DURATIONS = (15.0, 60.0, 600.0)
_SCALING_CHILD = """
import resource, sys, time
from recovery_drake import LoadScenario, run_scenario
scenario = LoadScenario(scenario_name="paper")
run_scenario(scenario, duration_s=0.1)  # imports and first-call costs out of the timing
start = time.perf_counter()
run_scenario(scenario, duration_s=float(sys.argv[1]))
wall = time.perf_counter() - start
print(wall, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def scaling(durations):
    """(simulated s, wall s, peak RSS MB) of the paper run, each in a new process."""
    rows = []
    for seconds in durations:
        completed = subprocess.run(
            [sys.executable, "-c", _SCALING_CHILD, str(seconds)],
            capture_output=True,
            text=True,
            check=True,
        )
        wall, peak_mb = (float(v) for v in completed.stdout.split())
        rows.append((seconds, wall, peak_mb))
    return rows


def integrator_counts(scenario):
    """(steps, derivative evaluations) of the logged run of a scenario."""
    diagram, _ = MakeSimulationDiagram(scenario)
    simulator = MakeSimulator(
        diagram, scenario, recovery_diagram=diagram.GetSubsystemByName(RECOVERY_DIAGRAM)
    )
    advance(simulator, scenario.duration_s)
    integrator = simulator.get_integrator()
    return integrator.get_num_steps_taken(), integrator.get_num_derivative_evaluations()


def arm_floor_diagram(scenario):
    """The arm plant with its PD + gravity controller and a constant desired state."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MakeArmPlant(scenario.arm_mount.GetDeterministicValue()))
    pd_gravity = AddPdGravityController(builder, plant, scenario.arm_gains)
    desired = builder.AddSystem(ConstantVectorSource(np.zeros(2 * plant.num_positions())))
    builder.Connect(desired.get_output_port(), pd_gravity.get_input_port_desired_state())
    return builder.Build()


def realistic_costs(paper_wall: float) -> None:
    """The realistic scenario on each backend, and each of its models on its own,
    timed in this process beside the paper run (best of REPEATS)."""
    print()
    print("the realistic scenario (scenarios/realistic.yaml) and each of its models alone:")
    print(f"  {'run':<40}{'wall s':>8}{'RTF':>7}{'nfev':>7}{'x paper':>9}  outcome")
    realistic = LoadScenario(scenario_name="realistic")
    rows = [
        (f"realistic, {name} backend", dataclasses.replace(realistic, systems=name))
        for name in SYSTEMS_BACKENDS
    ]
    rows += [(name, scenario) for name, scenario in variants() if name != "paper"][:-1]
    for name, scenario in rows:
        wall, run = best_of(lambda s=scenario: run_scenario(s))
        _, evaluations = integrator_counts(scenario)
        print(
            f"  {name:<40}{wall:>8.3f}{scenario.duration_s / wall:>7.1f}{evaluations:>7}"
            f"{wall / paper_wall:>9.2f}  {run.outcome}"
        )


def main():
    scenario = LoadScenario(scenario_name="paper")
    duration = scenario.duration_s
    accuracy = scenario.simulator_config.accuracy
    config = scenario.simulator_config
    print(
        f"paper scenario: {duration:g} s simulated, Drake {config.integration_scheme}, "
        f"accuracy {accuracy:g}, max_step {config.max_step_size:g}; best of {REPEATS} runs"
    )
    backends = {name: dataclasses.replace(scenario, systems=name) for name in SYSTEMS_BACKENDS}
    drake = {}
    for name, backend_scenario in backends.items():
        build_wall, _ = best_of(lambda s=backend_scenario: MakeSimulationDiagram(s))
        wall, run = best_of(lambda s=backend_scenario: run_scenario(s))
        if not math.isclose(run.times[-1], duration):
            raise RuntimeError(f"the Drake log ends at {run.times[-1]}, not {duration}")
        steps, evaluations = integrator_counts(backend_scenario)
        # The recovery diagram the run simulates (the fused build's, for fused).
        per_evaluation = microseconds_per_derivative(MakeRunDiagram(backend_scenario))[0]
        drake[name] = (build_wall, wall, run, steps, evaluations, per_evaluation)
    floor_us = microseconds_per_derivative(arm_floor_diagram(scenario))[0]
    default = scenario.systems
    drake_run = drake[default][2]
    drake_state = drake_final_state(drake_run)

    samples = drake_run.times
    drake_trajectory = np.hstack([drake_run.quadrotor_state, drake_run.arm_state])
    for name, (_, _, run, *_) in drake.items():
        if not np.array_equal(run.times, samples):
            raise RuntimeError(f"the {name} backend's samples differ from the {default} one's")

    def run_scipy(method, tolerance, model_class=PlainClosedLoop):
        return simulate(
            scenario, method, tolerance, tolerance, t_eval=samples, model_class=model_class
        )

    tight = run_scipy("DOP853", TIGHT_TOLERANCE)
    rows, oracle_rows = [], []
    for tolerance in (accuracy, EXTRA_TOLERANCE):
        for method in METHODS:
            wall, result = best_of(lambda m=method, t=tolerance: run_scipy(m, t))
            rows.append((f"scipy {method}", tolerance, wall, result))
            wall, result = best_of(
                lambda m=method, t=tolerance: run_scipy(m, t, ClosedLoopModel), repeats=1
            )
            oracle_rows.append((f"oracle {method}", tolerance, wall, result))

    print()
    header = (
        f"{'run':<16}{'tol':>7}{'wall s':>8}{'RTF':>7}{'nfev':>7}{'entry s':>11}"
        f"{'capture s':>11}{'final |dp|':>12}{'final |dq|':>12}{'max |dp|':>10}{'max |dq|':>10}"
        f"{'error':>9}"
    )
    print(header)
    print("-" * len(header))

    def error(trajectory):
        """Max |dp|, |dq| from the tight DOP853 solution over the samples."""
        along = np.abs(trajectory - tight.trajectory)
        return max(along[:, QUADROTOR_POSITION].max(), along[:, POSITIONS].max())

    errors = {}
    for name, (build_wall, wall, run, _steps, evaluations, _) in drake.items():
        trajectory = np.hstack([run.quadrotor_state, run.arm_state])
        errors[name] = error(trajectory)
        along = np.abs(trajectory - drake_trajectory)
        print(
            f"{'Drake ' + name:<16}{accuracy:>7.0e}{wall:>8.3f}{duration / wall:>7.1f}"
            f"{evaluations:>7}{run.scope_entry_time_s:>11.6f}{run.capture_time_s:>11.6f}"
            f"{'':>24}{along[:, QUADROTOR_POSITION].max():>10.1e}"
            f"{along[:, POSITIONS].max():>10.1e}{errors[name]:>9.1e}"
        )
        simulate_wall = wall - build_wall
        print(f"{'  diagram':<16}{'':>7}{build_wall:>8.3f}")
        print(f"{'  simulate':<16}{'':>7}{simulate_wall:>8.3f}{duration / simulate_wall:>7.1f}")
    worst = 0.0
    for name, tolerance, wall, result in (
        rows + oracle_rows + [("scipy DOP853", TIGHT_TOLERANCE, tight.wall_time_s, tight)]
    ):
        if not np.array_equal(result.times, samples):
            raise RuntimeError(f"{name}: the samples differ from the Drake log's")
        dp, dq = max_differences(result.state, drake_state)[:2]
        along = np.abs(result.trajectory - drake_trajectory)
        dp_max, dq_max = along[:, QUADROTOR_POSITION].max(), along[:, POSITIONS].max()
        if result is not tight:
            worst = max(worst, dp, dq)
        print(
            f"{name:<16}{tolerance:>7.0e}{wall:>8.3f}{duration / wall:>7.1f}"
            f"{result.nfev:>7}{result.scope_entry_time_s:>11.6f}{result.capture_time_s:>11.6f}"
            f"{dp:>12.1e}{dq:>12.1e}{dp_max:>10.1e}{dq_max:>10.1e}"
            f"{error(result.trajectory) if result is not tight else 0.0:>9.1e}"
        )
    notes = (
        f"|dp| quadrotor position (m), |dq| joint angles (rad): max abs difference from the Drake "
        f"{default}",
        f"run at t = {duration:g} s (final) and over its {samples.size} logged samples (max).",
        "The DOP853 run (tol 1e-11) is the accurate solution: its row is the Drake run's own",
        "error.  error: max of |dp|, |dq| over the samples from DOP853.  nfev: derivative",
        "evaluations (Drake: the integrator's count).",
        "scipy: the closed loop in plain math (benchmarks/scipy_peer.py), what a user",
        "would write for speed; oracle: the same through the package's own model",
        "functions (tests/oracles/scipy_reference.py, one run each), an equation check.",
        f"wall: best of {REPEATS} (DOP853: one run).  RTF: simulated s / wall s.",
    )
    print("\n".join("  " + line for line in notes))
    print(
        f"  Drake's scope entry is {drake_run.scope_entry_time_s - tight.scope_entry_time_s:+.1e} s"
        " from DOP853's (witness isolation at the Drake accuracy)."
    )

    print()
    print("one derivative evaluation (CalcTimeDerivatives, best of 3 x 2000 states):")
    for name, (_, wall, _, steps, evaluations, per_evaluation) in drake.items():
        print(
            f"  recovery diagram, {name:<8} {per_evaluation:6.1f} us   "
            f"(run: {steps} steps, {evaluations} evaluations, "
            f"{wall / evaluations * 1e6:6.1f} us of wall per evaluation)"
        )
    print(
        f"  arm plant + JointStiffnessController alone {floor_us:6.1f} us   (C++ in both backends: "
        f"{drake[default][4]} evaluations of it take {drake[default][4] * floor_us * 1e-6:.3f} s)"
    )

    comparable = [row for row in rows if row[1] == accuracy]
    best_method, _, best_wall, _ = min(comparable, key=lambda row: row[2])
    best_method = best_method.removeprefix("scipy ")
    print()
    for name, (_, wall, *_rest) in drake.items():
        print(
            f"{name:<8} drake_wall / best_scipy_wall = {wall:.3f} / {best_wall:.3f} "
            f"= {wall / best_wall:.2f}  (scipy {best_method}, tol {accuracy:g}; "
            f"Drake including diagram build)"
        )
        matched = [
            row for row in rows if error(row[3].trajectory) <= MATCHED_ERROR_FACTOR * errors[name]
        ]
        if matched:
            scipy_name, tolerance, scipy_wall, _ = min(matched, key=lambda row: row[2])
            print(
                f"{name:<8} at matched accuracy (error <= {MATCHED_ERROR_FACTOR:g} x Drake's "
                f"{errors[name]:.1e}): drake_wall / best_scipy_wall = {wall / scipy_wall:.2f}  "
                f"({scipy_name}, tol {tolerance:g})"
            )
        else:
            print(f"{name:<8} no scipy run is as accurate as the Drake run ({errors[name]:.1e})")
    compiled_wall, python_wall = drake["compiled"][1], drake["python"][1]
    print(
        f"python_wall / compiled_wall = {python_wall:.3f} / {compiled_wall:.3f} "
        f"= {python_wall / compiled_wall:.2f}"
    )
    print(
        f"max final |dp|, |dq| of LSODA/BDF/RK45 vs Drake: {worst:.1e} "
        f"({'within' if worst <= AGREEMENT_GOAL else 'ABOVE'} the {AGREEMENT_GOAL:g} goal)"
    )

    print()
    print(
        f"cost against simulated time ({default} backend, each in a fresh process: wall of "
        "the run alone, peak RSS)"
    )
    for seconds, wall, peak_mb in scaling(SCALING_DURATIONS):
        print(
            f"  {seconds:>5g} s simulated: {wall:7.2f} s wall, {seconds / wall:6.1f}x real time, "
            f"{wall / seconds * 15:6.3f} s per 15 s, peak {peak_mb:5.0f} MB"
        )

    realistic_costs(drake[default][1])

    for name, backend_scenario in backends.items():
        profiler = cProfile.Profile()
        start = time.perf_counter()
        profiler.enable()
        run_scenario(backend_scenario)
        profiler.disable()
        profiled_wall = time.perf_counter() - start
        stats = pstats.Stats(profiler)
        print()
        print(f"cProfile of one Drake run, {name} backend: {profiled_wall:.3f} s profiled")
        print(f"top {PROFILE_ROWS} by total (own) time:")
        print("\n".join(profile_table(stats, "tottime", PROFILE_ROWS)))
        print(f"top {PROFILE_ROWS} by cumulative time:")
        print("\n".join(profile_table(stats, "cumtime", PROFILE_ROWS)))


if __name__ == "__main__":
    main()
