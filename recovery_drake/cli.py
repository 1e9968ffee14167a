"""The ``recovery-drake`` command line.

Every expected failure (bad arguments, a bad scenario, an unwritable output
folder, a diverging simulation) prints one line ``recovery-drake: error: ...``
to stderr and exits with status 2, without a traceback.
"""

import argparse
import math
import sys
from pathlib import Path

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f"recovery-drake: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return value


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="recovery-drake",
        description=(
            "Simulate and analyse UAV recovery by a 3-DOF arm beneath a carrier "
            "(Jiang et al. 2019) with Drake."
        ),
    )
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    simulate = commands.add_parser(
        "simulate",
        help="simulate a scenario and write its trajectory, summary, figures and diagram",
        description=(
            "Simulate a scenario and write trajectory.csv (sampled every log_period_s), "
            "summary.json, fig4_positions.png, fig5_angles.png, diagram.dot and, where "
            "Graphviz is installed, diagram.svg into the output folder."
        ),
    )
    simulate.add_argument(
        "--scenario",
        default="paper",
        metavar="paper|PATH",
        help="'paper' for the shipped section-4 scenario (default), or a scenario YAML file",
    )
    simulate.add_argument(
        "--output",
        default="results/paper",
        type=Path,
        metavar="DIR",
        help="folder to write the results into (created if missing; default results/paper)",
    )
    simulate.add_argument(
        "--duration",
        type=_positive_seconds,
        metavar="SECONDS",
        help="simulated time in seconds (default: the scenario's duration_s)",
    )
    return parser


def _print_summary(summary: dict, output: Path) -> None:
    def show(value, unit):
        return "never" if value is None else f"{value:.3f} {unit}"

    torques = ", ".join(f"{v:.1f}" for v in summary["max_abs_joint_torque_Nm"])
    print(f"scope entry        {show(summary['scope_entry_time_s'], 's')}")
    print(f"capture            {show(summary['capture_time_s'], 's')}")
    print(f"quadrotor settled  {show(summary['quad_settle_time_s'], 's')}")
    print(f"tip converged      {show(summary['tip_converged_time_s'], 's')}")
    print(f"final tip error    {summary['final_tip_error_m'] * 1000:.3f} mm")
    print(f"max |joint torque| [{torques}] N m")
    print(f"results written to {output}/")


def _simulate(args) -> None:
    from recovery_drake.outputs import write_run
    from recovery_drake.scenario import load_scenario
    from recovery_drake.simulation import run_scenario

    scenario = load_scenario(args.scenario)
    result = run_scenario(scenario, duration_s=args.duration)
    summary = write_run(result, args.output)
    _print_summary(summary, args.output)


def main(argv=None) -> int:
    """Entry point of the ``recovery-drake`` console script."""
    from recovery_drake.outputs import OutputError
    from recovery_drake.scenario import ScenarioError
    from recovery_drake.simulation import SimulationDiverged

    args = _build_parser().parse_args(argv)
    try:
        if args.command == "simulate":
            _simulate(args)
    except (ScenarioError, OutputError, SimulationDiverged) as error:
        message = " ".join(str(error).split())
        sys.stderr.write(f"recovery-drake: error: {message}\n")
        return EXIT_USAGE
    return 0


if __name__ == "__main__":
    sys.exit(main())
