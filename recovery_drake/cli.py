"""The ``recovery-drake`` command line.

Every expected failure (bad arguments, a bad scenario, an unwritable output
folder, a diverging simulation, an operating point that is no equilibrium or
cannot be linearised) prints one line ``recovery-drake: error: ...``
to stderr and exits with status 2, without a traceback.  Ctrl+C during a run
exits with status 130, also once the results are written (with ``--meshcat``,
while the replay is served, it stops the server), as a command ended by SIGINT.
A standard output closed early (``recovery-drake analyze | head``) ends the
command quietly with status 141, as a command killed by SIGPIPE.
"""

import argparse
import contextlib
import logging
import math
import os
import signal
import sys
import time
from pathlib import Path

from recovery_drake._version import __version__

EXIT_USAGE = 2
# Signals that end a command as Ctrl+C does (cleaning up what it was writing).
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for `yes | head`
# Set once a command's results are in place (the folder; whether --meshcat
# serves), so an interrupt from then on, wherever it lands, says so.
_WRITTEN = {}


class _Parser(argparse.ArgumentParser):
    def _print_message(self, message, file=None):
        # argparse drops a failed write (--version > /dev/full would exit 0);
        # here it reaches main's OSError handler: one line, exit 2.
        if message:
            (file or sys.stderr).write(message)

    def error(self, message):
        _say(f"recovery-drake: error: {message}")
        raise SystemExit(EXIT_USAGE)


def _positive_seconds(text: str) -> float:
    if "_" in text:  # Python's float() reads "1_0" as 10
        raise argparse.ArgumentTypeError(f"not a number: {text!r}")
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return value


def _folder(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got ''")
    return Path(text)


def _html_file(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() != ".html":
        raise argparse.ArgumentTypeError(f"must be a .html file name, got {text!r}")
    return path


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="recovery-drake",
        description=(
            "Simulate and analyse UAV recovery by a 3-DOF arm beneath a carrier "
            "(Jiang et al. 2019) with Drake."
        ),
    )
    parser.add_argument("--version", action="version", version=f"recovery-drake {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    simulate = commands.add_parser(
        "simulate",
        help="simulate a scenario and write its trajectory, summary, figures and diagram",
        description=(
            "Simulate a scenario and write trajectory.csv (sampled every log_period_s), "
            "summary.json, fig4_positions.png, fig5_angles.png, the figures the scenario "
            "has content for (fig6_disturbances.png: the air, the carrier and the "
            "limits; fig7_estimate.png: estimated sensing; fig8_grasp.png: a gripper), "
            "diagram.dot and, where "
            "Graphviz is installed, diagram.svg into the output folder; --meshcat draws the "
            "run live in a browser, --animation writes it as a page that plays offline."
        ),
    )
    simulate.add_argument(
        "--scenario",
        default="paper",
        metavar="NAME|PATH",
        help="a shipped scenario: 'paper' (section 4, the default) or 'realistic' (air, "
        "limits, sensing and a gripper), or a scenario YAML file",
    )
    simulate.add_argument(
        "--output",
        default="results/paper",
        type=_folder,
        metavar="DIR",
        help="folder to write the results into (created if missing; default results/paper)",
    )
    simulate.add_argument(
        "--duration",
        type=_positive_seconds,
        metavar="SECONDS",
        help="simulated time in seconds (default: the scenario's duration_s)",
    )
    simulate.add_argument(
        "--max-wall-time",
        type=_positive_seconds,
        metavar="SECONDS",
        help=(
            "stop the run with an error once it has taken this long in wall-clock time "
            "(default: no limit); a run longer than 2 s shows a progress bar on a terminal"
        ),
    )
    simulate.add_argument(
        "--meshcat",
        action="store_true",
        help=(
            "draw the run live in Meshcat on localhost at real-time speed (the address is "
            "printed), then keep serving its replay until Ctrl+C"
        ),
    )
    simulate.add_argument(
        "--animation",
        type=_html_file,
        metavar="FILE.html",
        help="record the run and write it as a self-contained HTML page that plays offline",
    )
    analyze = commands.add_parser(
        "analyze",
        help="linearise the loops, find the LQR origin of the gains, their margins and limits",
        description=(
            "Linearise the quadrotor and arm loops at the scenario's hover (Drake's Linearize "
            "through AutoDiffXd), check whether the paper's gains are LQR gains, compute gain, "
            "phase and delay margins and sweep each gain set from 0.1 to 10 times the paper's; "
            "write linearization.json, closed_loop_eigenvalues.png, loop_margins.png and "
            "gain_sweep.png into the output folder and print a summary."
        ),
    )
    analyze.add_argument(
        "--scenario",
        default="paper",
        metavar="NAME|PATH",
        help="a shipped scenario: 'paper' (section 4, the default) or 'realistic' (air, "
        "limits, sensing and a gripper), or a scenario YAML file",
    )
    analyze.add_argument(
        "--output",
        default="results/analysis",
        type=_folder,
        metavar="DIR",
        help="folder to write the results into (created if missing; default results/analysis)",
    )
    sweep = commands.add_parser(
        "sweep",
        help="run a Monte Carlo sweep of a scenario on Dask workers",
        description=(
            "Run every sample of a sweep spec (a base scenario and the fields to vary) on a "
            "Dask LocalCluster of worker processes, or on an existing cluster with "
            "--scheduler; rows land in DIR/rows/*.parquet as they finish, and DIR/report/ "
            "holds summary.json (the success rate with its Wilson 95% interval, the counts "
            "by outcome, the worst cases) and success_rate.png, capture_map.png and "
            "distributions.png. Shipped specs: paper_start_box, realistic_disturbances. "
            "--show INDEX prints one sample's "
            "scenario as YAML instead."
        ),
    )
    sweep.add_argument(
        "--spec",
        required=True,
        metavar="SPEC",
        help="the sweep spec: a YAML file, or a shipped spec's name",
    )
    sweep.add_argument(
        "--output",
        type=_folder,
        metavar="DIR",
        help="folder for the rows and the summary (required unless --show)",
    )
    _add_samples_option(sweep)
    _add_run_options(sweep)
    sweep.add_argument(
        "--show",
        type=_whole_number_at_least(0),
        metavar="INDEX",
        help="print sample INDEX's scenario as YAML (simulate --scenario reads it) and stop",
    )
    compare = commands.add_parser(
        "compare",
        help="run one sweep's samples under several strategies and compare them",
        description=(
            "Run every sample of a sweep spec under each strategy (the arm planner and the "
            "quadrotor controller: paper, integral, predictive), the same samples for each, "
            "on a Dask LocalCluster, an existing cluster (--scheduler) or serially; each "
            "strategy's rows land in DIR/<strategy>/rows/ as they finish, and "
            "DIR/comparison/ holds table.csv, table.md, comparison.json (each strategy's "
            "success rate with its Wilson 95% interval, capture delay after the scope entry, "
            "relative speed at the capture and peak torques; against paper, the samples only "
            "one recovered and the exact McNemar test) and success_rate.png, "
            "capture_delay.png, relative_speed.png and peak_torques.png."
        ),
    )
    compare.add_argument(
        "--spec",
        required=True,
        metavar="SPEC",
        help="the sweep spec: a YAML file, or a shipped spec's name",
    )
    compare.add_argument(
        "--strategies",
        required=True,
        metavar="A,B,...",
        help="the strategies to compare, comma-separated (paper, integral, predictive)",
    )
    compare.add_argument(
        "--output",
        required=True,
        type=_folder,
        metavar="DIR",
        help="folder for each strategy's rows and the comparison",
    )
    _add_samples_option(compare)
    _add_run_options(compare)
    return parser


def _add_samples_option(parser) -> None:
    """--samples N (sweep and compare)."""
    parser.add_argument(
        "--samples",
        type=_whole_number_at_least(1),
        metavar="N",
        help="run N samples instead of the spec's (sample i is the same either way)",
    )


def _load_spec(args):
    """The command's sweep spec, with --samples applied."""
    import dataclasses

    from recovery_drake.scenario.sweep_spec import LoadSweepSpec

    spec = LoadSweepSpec(filename=args.spec)
    if args.samples is not None:
        spec = dataclasses.replace(spec, samples=args.samples)
    return spec


def _add_run_options(parser) -> None:
    """Where a sweep's samples run, and --resume (sweep and compare)."""
    parser.add_argument(
        "--workers",
        type=_whole_number_at_least(1),
        metavar="N",
        help="worker processes of the local cluster (default: one per core)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on this Dask scheduler (tcp://host:port) instead of a local cluster",
    )
    parser.add_argument(
        "--serial",
        action="store_true",
        help="run the samples one after the other in this process, without Dask",
    )
    parser.add_argument(
        "--resume", action="store_true", help="run only the samples DIR has no row of yet"
    )


def _whole_number_at_least(minimum: int):
    """An argparse type: a whole number no less than ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        return value

    return parse


def _client(args):
    """The Dask client of --scheduler, or None (a local cluster, or --serial)."""
    import logging

    from recovery_drake.scenario.schema import ScenarioError
    from recovery_drake.sweep.engine import connect

    chosen = [
        name
        for name, given in (
            ("--serial", args.serial),
            ("--scheduler", args.scheduler is not None),
            ("--workers", args.workers is not None),
        )
        if given
    ]
    if len(chosen) > 1:
        raise ScenarioError(f"{' and '.join(chosen)}: choose one way to run the samples")
    # Dask's own log lines (a lost scheduler's reconnection attempts, a worker
    # restarted) are not the command's: it says what happened in one line.
    logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)
    return connect(args.scheduler) if args.scheduler is not None else None


def _run_with_client(args, run, *arguments):
    """``run(*arguments, client, ...)`` with the run options (sweep and compare):
    on --scheduler's cluster, a local one, or --serial."""
    client = _client(args)
    try:
        return run(
            *arguments,
            client,
            output_dir=args.output,
            workers=args.workers,
            serial=args.serial,
            resume=args.resume,
            progress="bar",
        )
    finally:
        if client is not None:
            client.close()


def _compare(args) -> int:
    from recovery_drake.sweep.compare import (
        COMPARISON_FOLDER,
        parse_strategies,
        run_comparison,
        write_comparison,
    )

    spec = _load_spec(args)
    strategies = parse_strategies(args.strategies)
    tables = _run_with_client(args, run_comparison, spec, strategies)
    summary = write_comparison(tables, spec, args.output)
    for row in summary["strategies"]:
        low, high = row["wilson_95_low"], row["wilson_95_high"]
        rate = row["success_rate"]
        shown = (
            "none valid" if rate is None else f"{rate:.3f} (Wilson 95%: {low:.3f} to {high:.3f})"
        )
        print(f"{row['strategy']:<18} {row['successes']}/{row['valid_samples']} recovered, {shown}")
    for name, counts in summary.get("against_paper", {}).items():
        print(
            f"{name} against paper: {counts['only_other_recovered']} samples only {name} "
            f"recovered, {counts['only_reference_recovered']} only paper "
            f"(McNemar exact p = {counts['mcnemar_exact_p_value']:.3g})"
        )
    print(f"comparison written to {args.output}/{COMPARISON_FOLDER}/")
    return 0


def _sweep(args) -> int:
    from recovery_drake.scenario.schema import ScenarioError, scenario_to_yaml
    from recovery_drake.scenario.sweep_spec import base_scenario, sample_scenario
    from recovery_drake.sweep.engine import run_sweep, write_report

    spec = _load_spec(args)
    if args.show is not None:
        print(scenario_to_yaml(sample_scenario(spec, args.show)), end="")
        return 0
    if args.output is None:
        raise ScenarioError("--output DIR is required to run a sweep")
    table = _run_with_client(args, run_sweep, spec)
    summary = write_report(table, args.output, base_scenario(spec))
    rate = summary["success_rate"]
    low, high = summary["success_rate_wilson_95"]
    invalid = summary["samples"] - summary["valid_samples"]
    print(
        f"samples            {summary['samples']}"
        + (f" ({invalid} invalid, left out of the rate)" if invalid else "")
    )
    if rate is None:
        print("success rate       none: no sample was valid")
    else:
        print(f"success rate       {rate:.3f} (Wilson 95%: {low:.3f} to {high:.3f})")
    print("outcomes           " + ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items()))
    print(f"rows written to    {args.output}/rows/")
    print(f"report written to  {args.output}/report/")
    return 0


def _print_summary(summary: dict, output: Path) -> None:
    def show(value, unit):
        return "never" if value is None else f"{value:.3f} {unit}"

    torques = ", ".join(f"{v:.1f}" for v in summary["max_abs_joint_torque_Nm"])
    outcome = summary["outcome"]
    if summary["divergence"] is not None:
        outcome += f" (the run stopped: {summary['divergence']})"
    print(f"outcome            {outcome}")
    print(f"scope entry        {show(summary['scope_entry_time_s'], 's')}")
    print(f"capture            {show(summary['capture_time_s'], 's')}")
    if summary["outcome"] == "held":
        # Carried to the stow pose, it settles neither at the hover nor on the tip.
        print("quadrotor settled  not measured: held, it is carried to the stow pose")
        print(f"arm stowed         {show(summary['stowed_time_s'], 's')}")
    else:
        print(f"quadrotor settled  {show(summary['quad_settle_time_s'], 's')}")
        print(f"tip converged      {show(summary['tip_converged_time_s'], 's')}")
    tip_error = summary["final_tip_error_m"]
    print(
        f"final tip error    {'undefined' if tip_error is None else f'{tip_error * 1000:.3f} mm'}"
    )
    print(f"max |joint torque| [{torques}] N m")
    print(f"results written to {output}/")


def _start_meshcat():
    from recovery_drake.report.files import OutputError
    from recovery_drake.visualization.meshcat import MakeMeshcat

    # Drake logs the address at INFO; the command prints it itself with --meshcat.
    drake_logger = logging.getLogger("drake")
    level = drake_logger.level
    drake_logger.setLevel(logging.WARNING)
    try:
        return MakeMeshcat()
    except RuntimeError as error:
        first_line = str(error).strip().splitlines()[0]
        raise OutputError(f"meshcat: cannot serve on localhost: {first_line}") from None
    finally:
        drake_logger.setLevel(level)


def _serve_until_interrupted(meshcat) -> None:
    """Serves the replay until Ctrl+C; the caller catches the KeyboardInterrupt."""
    print(f"meshcat: replay at {meshcat.web_url()}; press Ctrl+C to stop serving", flush=True)
    while True:
        time.sleep(0.5)


def _simulate(args) -> int:
    from recovery_drake.report.files import (
        RUN_FILE_NAMES,
        animation_in_folder,
        check_animation_path,
        check_output_folder,
    )
    from recovery_drake.report.output_set import output_lock
    from recovery_drake.scenario import scenario_from_argument

    scenario = scenario_from_argument(args.scenario)
    # An animation inside the output folder is part of the run's set.
    animation_name = animation_in_folder(args.animation, args.output)
    check_output_folder(args.output, RUN_FILE_NAMES + ((animation_name,) if animation_name else ()))
    if args.animation is not None:
        check_animation_path(args.animation, args.output)
    with output_lock(args.output):
        return _simulate_locked(args, scenario, animation_name)


def _simulate_locked(args, scenario, animation_name) -> int:
    """The run and its writes, while this process holds the output folder."""
    from recovery_drake.report.files import write_animation_html, write_run
    from recovery_drake.systems.simulation import run_scenario

    meshcat = None
    if args.meshcat or args.animation is not None:
        meshcat = _start_meshcat()
    if args.meshcat:
        print(f"meshcat: {meshcat.web_url()} (drawing the run live)", flush=True)
    result = run_scenario(
        scenario,
        duration_s=args.duration,
        meshcat=meshcat,
        realtime_rate=1.0 if args.meshcat else None,
        max_wall_time_s=args.max_wall_time,
        progress=True,
    )
    # Ctrl+C is held while the results and the animation are written, so they
    # are written all or not at all; one pressed meanwhile is raised once every
    # file is in place.  The try is entered before the handler is put back, so
    # no Ctrl+C can fall between the two.
    written = None
    try:
        with _sigint_deferred() as pressed:
            if args.animation is not None and animation_name is None:
                # Outside the folder: in place before the set, so a failure
                # here leaves the older results as they were.
                write_animation_html(meshcat.StaticHtml(), args.animation)
            written = write_run(
                result,
                args.output,
                animation=(animation_name, meshcat.StaticHtml()) if animation_name else None,
            )
            _WRITTEN.update(output=args.output, meshcat=args.meshcat)
        # Every file is in place.  With --meshcat, a Ctrl+C from here on, even
        # while the summary is printed, only stops the server; without it, the
        # command says that the results were written.
        if pressed:
            raise KeyboardInterrupt
        for note in written.notes:
            _say(f"recovery-drake: note: {note}")
        _print_summary(written.summary, args.output)
        if args.animation is not None:
            print(f"animation written to {args.animation}", flush=True)
        if args.meshcat:
            _serve_until_interrupted(meshcat)
    except KeyboardInterrupt:
        if written is None:
            raise  # before the results were complete: "interrupted", nothing new
        return _interrupted()
    return 0


@contextlib.contextmanager
def _sigint_deferred():
    """Holds Ctrl+C (and SIGTERM, SIGHUP) while the block runs; yields a list
    that is non-empty if one came.

    Python runs signal handlers in the main thread whichever thread the signal
    reaches (Drake starts threads of its own), so a handler that only records
    the signal defers it reliably; the previous handler is put back after.
    """
    pressed = []
    previous = {
        number: signal.signal(number, lambda number, frame: pressed.append(number))
        for number in _STOP_SIGNALS
    }
    try:
        yield pressed
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def _analyze(args) -> int:
    from recovery_drake.analysis.analyze import analyze
    from recovery_drake.report.analysis_files import check_analysis_folder, write_analysis
    from recovery_drake.report.analysis_text import summary_text
    from recovery_drake.report.output_set import output_lock
    from recovery_drake.scenario import scenario_from_argument

    scenario = scenario_from_argument(args.scenario)
    check_analysis_folder(args.output)
    with output_lock(args.output):
        analysis = analyze(scenario, source=args.scenario)
        with _sigint_deferred() as pressed:
            write_analysis(analysis, args.output)
            _WRITTEN.update(output=args.output, meshcat=False)
    try:
        if pressed:
            raise KeyboardInterrupt
        print(summary_text(analysis))
        print(f"results written to {args.output}/")
    except KeyboardInterrupt:
        return _interrupted()
    return 0


def main(argv=None) -> int:
    """Entry point of the ``recovery-drake`` console script.

    The process's handlers of SIGINT, SIGTERM and SIGHUP are as they were when
    it returns (a caller in the same process, or the processes it starts,
    must not inherit them ignored); run_command then ignores them for the exit.

    Returns:
        The exit status: 0, EXIT_USAGE, EXIT_INTERRUPTED or EXIT_BROKEN_PIPE.
    """
    saved = {number: signal.getsignal(number) for number in _STOP_SIGNALS}
    try:
        return _run(argv)
    finally:
        for number, handler in saved.items():
            if handler is not None:  # None: installed outside Python, left alone
                signal.signal(number, handler)


def _run(argv) -> int:
    # A reader that closes the pipe early (`| head`) ends the command quietly,
    # as the Python docs recommend: stdout is pointed at devnull so that the
    # interpreter's last flush cannot fail again.  The flush here makes the
    # error happen inside the try, also for --help and --version.
    _WRITTEN.clear()
    for number in _STOP_SIGNALS[1:]:  # SIGTERM, SIGHUP: cleaned up as for Ctrl+C
        signal.signal(number, _raise_keyboard_interrupt)
    if sys.stdout is None:  # started with its stdout closed (`>&-`)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (lives as long as the process)
    if sys.stderr is None:  # started with its stderr closed (`2>&-`)
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115 (lives as long as the process)
    try:
        try:
            return _main(argv)
        finally:
            sys.stdout.flush()
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:  # while Drake is imported, say, or as the command ends
        return _interrupted()
    except ImportError as error:
        # A Ctrl+C inside a compiled module's initialisation (pydrake's)
        # reaches Python as "ImportError: initialization failed".
        if not _caused_by_interrupt(error):
            raise
        return _interrupted()
    except OSError as error:  # e.g. stdout on a full disk (`> /dev/full`)
        where = f": {error.filename}" if error.filename else ": standard output"
        _say(f"recovery-drake: error: {error.strerror or error}{where}")
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_USAGE


def _raise_keyboard_interrupt(number, frame):
    raise KeyboardInterrupt


def _interrupted() -> int:
    """Reports an interrupt once: that the results were written, if they were."""
    _ignore_stop_signals()  # a second signal must not cut this message
    if not _WRITTEN:
        _say("recovery-drake: interrupted")
        return EXIT_INTERRUPTED
    if _WRITTEN["meshcat"]:
        with contextlib.suppress(OSError, ValueError):
            print("meshcat: stopped", flush=True)
    _say(f"recovery-drake: interrupted; the results were written to {_WRITTEN['output']}/")
    return EXIT_INTERRUPTED


def _ignore_stop_signals() -> None:
    """From here on the command only reports and exits: Ctrl+C, SIGTERM and
    SIGHUP are ignored, so a second one cannot cut its message or exit status."""
    # Blocked first, so none lands between two of the three changes.
    signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    for number in _STOP_SIGNALS:
        signal.signal(number, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)


def _say(line: str) -> None:
    """Writes one line to stderr; a closed or full stderr is no second error."""
    try:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass


def _caused_by_interrupt(error: BaseException) -> bool:
    """Whether a KeyboardInterrupt is in the error's chain of causes."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, KeyboardInterrupt):
            return True
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return False


def _import_drake() -> None:
    """Imports pydrake's compiled modules with the stop signals held back.

    A Ctrl+C inside pydrake's own initialisation makes it log a critical
    message and a C++ trace of some 40 lines to stderr before Python sees the
    interrupt; held back, the signal lands once the import is done (at most a
    second or two later) and the command stops with its one line.
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        import pydrake.multibody.plant  # noqa: F401
        import pydrake.systems.analysis  # noqa: F401
        import pydrake.systems.framework  # noqa: F401
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)


def _main(argv) -> int:
    _import_drake()
    # After pydrake (imported with the stop signals held back): the commands
    # write figures to files, so no window, whatever the desktop.  The library
    # leaves the backend to its caller: one that drew already (Jupyter's
    # inline backend) keeps its own.
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    from recovery_drake.analysis.linearize import AnalysisError
    from recovery_drake.report.files import OutputError
    from recovery_drake.scenario import ScenarioError
    from recovery_drake.systems.divergence import SimulationDiverged
    from recovery_drake.systems.simulator import WallTimeExceeded

    args = _build_parser().parse_args(argv)
    try:
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "compare":
            return _compare(args)
        return _analyze(args)
    except (
        ScenarioError,
        OutputError,
        SimulationDiverged,
        WallTimeExceeded,
        AnalysisError,
    ) as error:
        message = " ".join(str(error).split())
        _say(f"recovery-drake: error: {message}")
        return EXIT_USAGE
    except KeyboardInterrupt:
        # Ctrl+C during a run or an analysis: the staged outputs are discarded
        # (or, once in place, kept and said to be).
        return _interrupted()


def run_command() -> int:
    """The console script: main(), then Ctrl+C ignored while the interpreter exits.

    Python resets SIGINT to the operating system's default while it finalizes,
    so a Ctrl+C after the command has finished (while Drake's modules unload)
    would kill the process by the signal; the command is over, so it is
    ignored, and so are SIGTERM and SIGHUP, whose handlers would otherwise
    raise into the interpreter's exit.
    """
    status = None
    while True:  # a stop signal may land anywhere, even in _ignore_stop_signals
        try:
            if status is None:
                status = main()
            _ignore_stop_signals()
            break
        except KeyboardInterrupt:
            if status is None:
                status = _interrupted()
    if status == EXIT_INTERRUPTED:
        # Interrupted inside pydrake's initialisation, the process was at times
        # killed by SIGINT after the message (about 1 in 10 at 0.3 s after the
        # start): the interpreter's finalisation is skipped, every stream
        # flushed first (the results are all or nothing already).
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(status)
    return status


if __name__ == "__main__":
    sys.exit(run_command())
