"""Run a sweep's samples on Dask workers and land their rows as Parquet files.

Each sample is a task ``run_sample(spec_yaml, index)``: a worker regenerates
the sample's scenario from the spec's text and the index alone (Drake objects
do not pickle; the YAML text does), runs it and returns one row.  The client
writes the rows as they finish into ``DIR/rows/part-*.parquet``, each written
to a temporary name and renamed once complete, so a sweep killed at any moment
leaves whole files of whole rows only.  A worker that dies loses nothing: the
scheduler runs its tasks again elsewhere, and each index is written once (one
future per index).  ``--resume`` reads the rows already there and runs the rest.
"""

import contextlib
import dataclasses
import functools
import hashlib
import itertools
import logging
import math
import os
import re
import sys
import threading
import time
from pathlib import Path

from recovery_drake.report.sweep_figures import (
    INVALID,
    SUCCESSES,
    SWEEP_FIGURES,
    sweep_figures,
    wilson_interval,
)
from recovery_drake.scenario.schema import ScenarioError
from recovery_drake.scenario.sweep_spec import (
    SweepSpec,
    base_scenario,
    check_sweep_spec,
    sample_count,
    sample_values,
    scenario_with_values,
)

ROWS_FOLDER = "rows"
# What DIR/report holds: replaced as one set (report/output_set.py) each time
# a sweep ends, so that its summary and figures always describe the same rows.
REPORT_FOLDER = "report"
REPORT_FILES = ("summary.json",) + SWEEP_FIGURES
# The columns every row has, before the varied parameters' (named by path).
RESULT_COLUMNS = (
    "index",
    "outcome",
    "reason",
    "scope_entry_time_s",
    "capture_time_s",
    "relative_speed_at_capture_m_per_s",
    "closest_approach_m",
    "max_abs_joint_torque_1_Nm",
    "max_abs_joint_torque_2_Nm",
    "max_abs_joint_torque_3_Nm",
    "simulated_s",
    "wall_time_s",
    # The sweep's identity (a digest of its spec and base scenario).
    "sweep_id",
)


def _number(value) -> float:
    return math.nan if value is None else float(value)


@functools.lru_cache(maxsize=4)
def _prepared(spec_yaml: str, base_yaml: str) -> tuple:
    """The spec and its base scenario, read once per worker process and sweep."""
    from recovery_drake.scenario.loading import LoadScenario

    return spec_from_yaml_text(spec_yaml), LoadScenario(data=base_yaml)


_THREAD = threading.local()


# The diagram structures a sweep worker keeps (DiagramCache).
SWEEP_DIAGRAMS = 8


def _diagram_cache():
    """This thread's DiagramCache: a worker reuses one diagram per structure.

    One per thread: a worker of an external cluster may run samples in several
    threads, and a diagram's Python systems keep caches of their own.
    """
    from recovery_drake.systems.simulation import DiagramCache

    if not hasattr(_THREAD, "diagram_cache"):
        # realistic_disturbances draws four satellite latencies, four
        # structures; a comparison of two strategies on it, eight.
        _THREAD.diagram_cache = DiagramCache(size=SWEEP_DIAGRAMS)
    return _THREAD.diagram_cache


def run_sample(spec_yaml: str, base_yaml: str, index: int) -> dict:
    """One sample's row: its parameters, its outcome and the run's figures.

    Args:
        spec_yaml: the sweep spec as YAML text (spec_yaml_text).
        base_yaml: its base scenario as YAML text (base_yaml_text), so that a
            worker on another machine needs no file of ours.
        index: the sample's index.
    """
    from recovery_drake.report.summary import summarize
    from recovery_drake.systems.simulation import RunFailedAtOnce, run_scenario

    start = time.perf_counter()
    spec, base = _prepared(spec_yaml, base_yaml)
    row = {"index": int(index)}
    values = sample_values(spec, index, base)
    row.update({f"param:{k}": v for k, v in values.items()})

    def without_run(outcome, error):
        row.update(outcome=outcome, reason=str(error))
        row.update({name: math.nan for name in RESULT_COLUMNS[3:]})
        row["wall_time_s"] = time.perf_counter() - start
        return row

    try:
        scenario = scenario_with_values(base, values, index)
    except ScenarioError as error:
        return without_run(INVALID, error)
    try:
        result = run_scenario(
            scenario, stop_at_capture=spec.stop_at_capture, diagram_cache=_diagram_cache()
        )
    except RunFailedAtOnce as error:  # before its first sample (a user's strategy)
        return without_run("diverged", error)
    summary = summarize(result)
    torques = summary["max_abs_joint_torque_Nm"]
    row.update(
        outcome=result.outcome,
        reason=result.divergence_reason or "",
        scope_entry_time_s=_number(summary["scope_entry_time_s"]),
        capture_time_s=_number(summary["capture_time_s"]),
        relative_speed_at_capture_m_per_s=_number(summary["relative_speed_at_capture_m_per_s"]),
        closest_approach_m=_number(summary["closest_approach_m"]),
        max_abs_joint_torque_1_Nm=float(torques[0]),
        max_abs_joint_torque_2_Nm=float(torques[1]),
        max_abs_joint_torque_3_Nm=float(torques[2]),
        simulated_s=float(result.duration_s),
        wall_time_s=time.perf_counter() - start,
    )
    return row


def _write_part(rows: list, folder: Path) -> Path:
    """Writes rows to a new part file, whole or not at all (write, then rename).

    Raises:
        OutputError: the file cannot be written (a full disk), naming it; no
            temporary is left behind.
    """
    import pandas

    from recovery_drake.report.output_set import OutputError, replaced_whole

    first = min(row["index"] for row in rows)
    path = folder / f"part-{first:09d}-{len(rows)}.parquet"
    try:
        with replaced_whole(path) as temporary:
            pandas.DataFrame(rows).to_parquet(temporary, engine="pyarrow", index=False)
    except OSError as error:
        detail = error.strerror or " ".join(str(error).split()).split(" Detail: ")[-1]
        raise OutputError(
            f"{path}: cannot be written ({detail}); the rows written before are whole, "
            "and --resume completes the sweep"
        ) from None
    return path


# The spec and base scenario a folder's rows belong to (DIR/SPEC_FILE, DIR/BASE_FILE).
SPEC_FILE = "spec.yaml"
BASE_FILE = "base_scenario.yaml"


def _write_text(path: Path, text: str) -> None:
    """Writes a text file whole or not at all (write, then rename)."""
    from recovery_drake.report.output_set import OutputError, replaced_whole

    try:
        with replaced_whole(path) as temporary:
            temporary.write_text(text, encoding="utf-8")
    except OSError as error:
        raise OutputError(f"{path}: cannot be written ({error.strerror or error})") from None


def identity_text(spec: SweepSpec) -> str:
    """The spec's YAML without what does not change a sample: without a grid,
    sample i is drawn from (seed, i) alone, so the sample count is left out and
    a sweep may be extended with more samples (``--resume``)."""
    if any(parameter.distribution == "grid" for parameter in spec.parameters):
        return spec_yaml_text(spec)
    return spec_yaml_text(dataclasses.replace(spec, samples=0))


def _recorded_spec(path: Path):
    """The SweepSpec recorded in a folder, or None where it does not read as one."""
    try:
        return spec_from_yaml_text(path.read_text(encoding="utf-8"))
    except Exception:  # anything unreadable is another sweep's, or no sweep's
        return None


def _record_spec(folder: Path, spec: SweepSpec, base_text: str, rows_exist: bool) -> None:
    """Writes the sweep's spec and base scenario beside its rows, or, where either
    is there already (or rows are), refuses a folder of another sweep.  A folder
    of the same sweep with fewer samples (and no grid) is extended: its spec is
    rewritten with the new count; fewer samples than recorded are refused."""
    recorded = [folder / SPEC_FILE, folder / BASE_FILE]
    spec_text = spec_yaml_text(spec)
    if rows_exist or any(p.exists() for p in recorded) or (folder / REPORT_FOLDER).exists():
        old = _recorded_spec(recorded[0]) if recorded[0].is_file() else None
        same = (
            old is not None
            and recorded[1].is_file()
            and recorded[1].read_text(encoding="utf-8", errors="replace") == base_text
            and identity_text(old) == identity_text(spec)
        )
        if not same:
            raise ScenarioError(
                f"{folder}: holds another sweep's spec, base scenario or results; "
                "resume with the same spec, or choose another folder"
            )
        if spec.samples < old.samples:
            raise ScenarioError(
                f"{folder}: holds a sweep of {old.samples} samples; resume it with at "
                f"least {old.samples}"
            )
        if spec.samples > old.samples:
            _write_text(folder / SPEC_FILE, spec_text)
        return
    _write_text(folder / SPEC_FILE, spec_text)
    _write_text(folder / BASE_FILE, base_text)


# What a sweep's folder may hold: anything else is the user's, and the folder
# is refused rather than mixed with it.
OWN_ENTRIES = ("rows", "report", "spec.yaml", "base_scenario.yaml")
# This module's temporaries (written, then renamed; a killed writer leaves them).
_OWN_TEMPORARY = re.compile(r"\.(spec\.yaml|base_scenario\.yaml)\.\d+\.tmp")
_OWN_PART_TEMPORARY = re.compile(r"\.part-\d{9}-\d+\.parquet\.\d+\.tmp")
_PART = re.compile(r"part-\d{9}-\d+\.parquet")


def _prepare_folder(output_dir: Path) -> Path:
    """Makes DIR/rows; refuses a folder holding what no sweep wrote (so that
    neither a user's file nor an older run of something else is mixed in or
    overwritten); removes this module's temporaries that a killed run left."""
    from recovery_drake.report.output_set import (
        OutputError,
        check_only_outputs,
        leftover_pattern,
        remove_leftovers,
    )

    if output_dir.exists() and not output_dir.is_dir():
        raise OutputError(f"{output_dir}: cannot hold a sweep: it is not a folder")
    # A report killed while it was written leaves its staging in DIR: the
    # sweep's own, recognised and (under the sweep's lock) removed below.
    report_leftover = leftover_pattern(output_dir / REPORT_FOLDER)
    if output_dir.is_dir():
        foreign = sorted(
            p.name
            for p in output_dir.iterdir()
            if p.name not in OWN_ENTRIES
            and not _OWN_TEMPORARY.fullmatch(p.name)
            and not report_leftover.fullmatch(p.name)
        )
        if foreign:
            shown = ", ".join(foreign[:3]) + (" ..." if len(foreign) > 3 else "")
            raise OutputError(
                f"{output_dir}: holds files that are not a sweep's ({shown}); "
                "choose an empty or new folder"
            )
        for name in ("rows", "report"):
            if (output_dir / name).exists() and not (output_dir / name).is_dir():
                raise OutputError(f"{output_dir / name}: is not a folder")
        rows = output_dir / ROWS_FOLDER
        if rows.is_dir():
            foreign = sorted(
                p.name
                for p in rows.iterdir()
                if not (_PART.fullmatch(p.name) or _OWN_PART_TEMPORARY.fullmatch(p.name))
            )
            if foreign:
                raise OutputError(
                    f"{rows}: holds files that are not a sweep's rows ({', '.join(foreign[:3])})"
                )
        # The report is replaced as a set when the sweep ends: refuse now, not then.
        check_only_outputs(output_dir / REPORT_FOLDER, REPORT_FILES)
    try:
        (output_dir / ROWS_FOLDER).mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(
            f"{output_dir}: cannot be made a folder: {error.strerror or error}"
        ) from None
    for stale in output_dir.iterdir():
        if _OWN_TEMPORARY.fullmatch(stale.name):
            stale.unlink()
    remove_leftovers(output_dir / REPORT_FOLDER)
    for stale in (output_dir / ROWS_FOLDER).iterdir():
        if _OWN_PART_TEMPORARY.fullmatch(stale.name):
            stale.unlink()
    return output_dir / ROWS_FOLDER


def load_sweep(output_dir, samples: int = None, sweep_id: str = None) -> "pandas.DataFrame":  # noqa: F821,E501
    """Every row written so far under output_dir, by index (empty if none).

    Args:
        samples: the sweep's sample count: an index outside [0, samples) is
            refused (None: not checked).
        sweep_id: the sweep's identity (each row's ``sweep_id``): a part of
            another sweep is refused (None: not checked).

    Raises:
        ScenarioError: a part file that does not read, or an index held twice
            or out of range (a file that is not this sweep's), naming it.
    """
    import pandas
    import pyarrow

    folder = Path(output_dir) / ROWS_FOLDER
    parts = sorted(p for p in folder.glob("part-*.parquet")) if folder.is_dir() else []
    if not parts:
        return pandas.DataFrame(columns=list(RESULT_COLUMNS))
    tables = []
    for part in parts:
        try:
            table = pandas.read_parquet(part)
        except (OSError, pyarrow.ArrowException) as error:
            first = " ".join(str(error).split())[:120]
            raise ScenarioError(
                f"{part}: is not a whole part file ({first}); remove it and --resume"
            ) from None
        if "index" not in table.columns or "outcome" not in table.columns:
            raise ScenarioError(f"{part}: holds no sweep rows; remove it and --resume")
        if sweep_id is not None and (
            "sweep_id" not in table.columns or not (table["sweep_id"] == sweep_id).all()
        ):
            # Whole rows of another sweep: the folder is that sweep's (its
            # rows are data, not debris to remove).
            raise ScenarioError(
                f"{folder.parent}: holds rows of another sweep ({part.name}: another spec, "
                "seed or base scenario); resume it with that sweep's spec, or choose "
                "another folder"
            )
        tables.append((part, table))
    table = pandas.concat([t for _, t in tables], ignore_index=True)
    twice = table["index"][table["index"].duplicated()]
    if len(twice):
        index = int(twice.iloc[0])
        holders = [p.name for p, t in tables if (t["index"] == index).any()]
        raise ScenarioError(
            f"{folder}: sample {index} is in {' and '.join(holders)}; one of them is not "
            "this sweep's"
        )
    if samples is not None:
        outside = table["index"][(table["index"] < 0) | (table["index"] >= samples)]
        if len(outside):
            raise ScenarioError(
                f"{folder}: holds sample {int(outside.iloc[0])}, outside this sweep's "
                f"{samples} samples"
            )
    return table.sort_values("index", kind="stable").reset_index(drop=True)


def spec_yaml_text(spec: SweepSpec) -> str:
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(spec)


def spec_from_yaml_text(text: str) -> SweepSpec:
    """The SweepSpec of spec_yaml_text's text (read as written, not checked again)."""
    from pydrake.common.yaml import yaml_load_typed

    return yaml_load_typed(schema=SweepSpec, data=text)


def base_yaml_text(spec: SweepSpec) -> str:
    """The spec's base scenario, whole, as YAML text (what workers receive)."""
    from recovery_drake.scenario.schema import scenario_to_yaml

    return scenario_to_yaml(base_scenario(spec))


def run_sweep(
    spec: SweepSpec,
    client=None,
    *,
    output_dir=None,
    workers: int = None,
    serial: bool = False,
    resume: bool = False,
    progress=None,
    batch_rows: int = 16,
    batch_s: float = 2.0,
    label: str = "sweep",
):
    """Runs every sample of the spec and returns their rows, by index.

    Args:
        spec: a SweepSpec (LoadSweepSpec).
        client: a dask.distributed Client; None starts a LocalCluster of
            ``workers`` processes (one per core by default) for this sweep.
        serial: run every sample here, one after the other, without Dask
            (for a debugger, and as the reference a cluster's rows equal).
        output_dir: where the rows land (``rows/part-*.parquet``); None keeps
            them in memory only.
        resume: run only the samples whose rows are not in output_dir yet.
        progress: a callable(done, total, successes) called as rows land, or
            "bar" for the progress a user sees (sweep/progress.py: a tqdm bar
            on a terminal, tqdm's notebook bar in Jupyter, else a line on
            stderr every few seconds), named ``label``; with "bar", a local
            cluster started here prints its dashboard's address on stderr.

    Returns:
        A pandas DataFrame, one row per sample, sorted by index.
    """
    from recovery_drake.report.output_set import output_lock

    check_sweep_spec(spec)
    check_run_arguments(
        client=client,
        output_dir=output_dir,
        workers=workers,
        serial=serial,
        resume=resume,
        progress=progress,
        batch_rows=batch_rows,
        batch_s=batch_s,
        label=label,
    )
    # One sweep at a time into a folder: a second is refused at once.
    with output_lock(output_dir) if output_dir is not None else contextlib.nullcontext():
        return _run_sweep(
            spec, client, output_dir, workers, serial, resume, progress, batch_rows, batch_s, label
        )


def check_run_arguments(
    *, client, output_dir, workers, serial, resume, progress, batch_rows=16, batch_s=2.0, label=""
) -> None:
    """Refuses run_sweep's (and run_comparison's) arguments of the wrong kind
    with one ScenarioError naming the argument, before anything runs."""
    from pathlib import PurePath

    if output_dir is not None and not isinstance(output_dir, (str, PurePath)):
        raise ScenarioError(f"output_dir must be a folder's path or None, got {output_dir!r}")
    if isinstance(output_dir, str) and not output_dir.strip():
        raise ScenarioError("output_dir must be a folder's path or None, got ''")
    if not (progress is None or progress == "bar" or callable(progress)):
        raise ScenarioError(
            f'progress must be None, "bar" or a callable(done, total, successes), got {progress!r}'
        )
    for name, value in (("serial", serial), ("resume", resume)):
        if not isinstance(value, bool):
            raise ScenarioError(f"{name} must be True or False, got {value!r}")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ScenarioError(f"workers must be a whole number of at least 1, got {workers!r}")
    if client is not None and serial:
        raise ScenarioError("client and serial=True cannot be combined: a serial sweep runs here")
    if client is not None and workers is not None:
        raise ScenarioError(
            "client and workers cannot be combined: the client's cluster has its own"
        )
    if isinstance(batch_rows, bool) or not isinstance(batch_rows, int) or batch_rows < 1:
        raise ScenarioError(f"batch_rows must be a whole number of at least 1, got {batch_rows!r}")
    if (
        isinstance(batch_s, bool)
        or not isinstance(batch_s, (int, float))
        or not math.isfinite(batch_s)
        or batch_s < 0
    ):
        raise ScenarioError(f"batch_s must be a non-negative number of seconds, got {batch_s!r}")
    if not isinstance(label, str):
        raise ScenarioError(f"label must be text, got {label!r}")


# How many samples wait on the cluster per worker: enough to keep each busy,
# few enough that a long sweep holds a bounded number of futures.
SUBMITTED_PER_WORKER = 8
# The most worker processes a LocalCluster starts, per core.
MAX_WORKERS_PER_CORE = 4


def check_workers(workers) -> int:
    """The LocalCluster's worker count: one per core by default, at most
    MAX_WORKERS_PER_CORE per core (each is a process of some 200 MB)."""
    cores = os.cpu_count() or 1
    if workers is None:
        return cores
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ScenarioError(f"workers must be a whole number of at least 1, got {workers!r}")
    if workers > MAX_WORKERS_PER_CORE * cores:
        raise ScenarioError(
            f"workers: {workers} is more than {MAX_WORKERS_PER_CORE} per core "
            f"({MAX_WORKERS_PER_CORE * cores} on this machine)"
        )
    return workers


def _finished_rows(client, text, base_text, todo, digest):
    """Rows as their samples finish, with a bounded number submitted at a time."""
    from distributed import as_completed

    def submit(i):
        return client.submit(
            run_sample, text, base_text, i, key=f"recovery-sample-{digest}-{i}", pure=False
        )

    window = SUBMITTED_PER_WORKER * max(1, len(client.scheduler_info().get("workers", {})))
    queue = iter(todo)
    running = as_completed([submit(i) for i in itertools.islice(queue, window)])
    for future in running:
        try:
            row = future.result()
        except Exception as error:  # the scheduler lost, a task cancelled
            if isinstance(error, ScenarioError):
                raise
            first = " ".join(str(error).split())[:160] or type(error).__name__
            if future.status == "error" and type(error).__name__ != "KilledWorker":
                # The sample's own code raised on a live worker: running it
                # again fails again, so say which sample and why.
                sample = str(future.key).rsplit("-", 1)[-1]
                raise SweepInterrupted(
                    f"sample {sample} failed on its worker ({type(error).__name__}: {first}); "
                    "the rows written so far are whole"
                ) from None
            raise SweepInterrupted(
                f"the Dask cluster stopped answering mid-sweep ({type(error).__name__}: {first}); "
                "the rows written so far are whole, and --resume completes the sweep"
            ) from None
        for i in itertools.islice(queue, 1):
            running.add(submit(i))
        yield row


class SweepInterrupted(ScenarioError):
    """The cluster failed mid-sweep: the rows so far are written, --resume goes on."""


# Each recovery diagram a worker builds leaks some 2 to 3 MB in pydrake 1.51
# (RobotLocomotion/drake#23161: Python systems in a diagram stay referenced).
# A LocalCluster's worker is restarted by its nanny at 95 % of an even share
# of this machine's memory (some 4000 paper samples a worker here); the sample
# it was running runs again, as when a worker is killed (each index is written
# once).  Dask's pause, spill and target are off: they wait for memory to be
# freed, and leaked memory never is.


def _local_cluster(workers: int, memory_limit=None):
    """A LocalCluster of ``workers`` single-threaded processes, each restarted
    by its nanny at 95 % of ``memory_limit`` (default: an even share of this
    machine's memory)."""
    import dask
    from distributed import LocalCluster

    if memory_limit is None:
        memory_limit = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // max(1, workers)
    # No pausing, spilling or target: they wait for memory to be freed, and
    # leaked memory never is; the restart at "terminate" is what frees it.
    memory = {
        "distributed.worker.memory.target": False,
        "distributed.worker.memory.spill": False,
        "distributed.worker.memory.pause": False,
        "distributed.worker.memory.terminate": 0.95,
    }
    with dask.config.set(memory):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            memory_limit=memory_limit,
            # A free port: with None the scheduler's HTTP server still tries
            # 8787, and warns when another cluster (another sweep) holds it.
            dashboard_address=":0",
            # The workers' warnings (a task cancelled as a failed sweep stops,
            # a restart for memory) are Dask's bookkeeping: errors only.
            silence_logs=logging.ERROR,
        )


@contextlib.contextmanager
def local_client(workers: int):
    """A Client of a LocalCluster of ``workers`` processes (_local_cluster), closed after.

    Ctrl+C reaches the whole process group: the workers leave it to the client's
    process, which writes the finished rows and stops them.
    """
    from distributed import Client

    cluster = _local_cluster(workers)
    client = Client(cluster)
    try:
        client.run(_ignore_interrupts)
        yield client
    finally:
        client.close()
        cluster.close()


def _ignore_interrupts() -> None:
    """Run on each worker (in its main thread): SIGINT is the client's to handle."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_sweep(
    spec, client, output_dir, workers, serial, resume, progress, batch_rows, batch_s, label
):
    import pandas

    total = sample_count(spec)
    folder = None
    done = set()
    rows = []
    text, base_text = spec_yaml_text(spec), base_yaml_text(spec)
    workers = None if serial or client is not None else check_workers(workers)
    # The sweep's identity: its spec (its sample count aside, without a grid)
    # and base; each row carries it, and tasks' keys on a shared cluster are
    # unique to it.
    digest = hashlib.sha256((identity_text(spec) + base_text).encode()).hexdigest()[:16]
    if output_dir is not None:
        folder = _prepare_folder(Path(output_dir))
        existing = load_sweep(output_dir, sweep_id=digest)
        if len(existing) and not resume:
            raise ScenarioError(
                f"{output_dir}: holds rows of a sweep already; --resume to complete it"
            )
        _record_spec(Path(output_dir), spec, base_text, rows_exist=len(existing) > 0)
        existing = load_sweep(output_dir, samples=total, sweep_id=digest)
        done = set(int(i) for i in existing["index"])
        rows = existing.to_dict("records")
    todo = [i for i in range(total) if i not in done]
    bar = None
    if progress == "bar":
        from recovery_drake.sweep.progress import SweepProgress

        bar = progress = SweepProgress(total, len(done), label)

    pending = []
    own_cluster = contextlib.ExitStack()
    try:
        if client is None and todo and not serial:
            client = own_cluster.enter_context(local_client(workers))
            if bar is not None:
                print(f"{label}: Dask dashboard at {client.dashboard_link}", file=sys.stderr)
        last_write = time.monotonic()
        successes = sum(1 for r in rows if r["outcome"] in SUCCESSES)
        if progress is not None:
            progress(len(rows), total, successes)
        if serial:
            finished = (run_sample(text, base_text, i) for i in todo)
        else:
            finished = _finished_rows(client, text, base_text, todo, digest) if todo else ()
        for row in finished:
            row["sweep_id"] = digest
            pending.append(row)
            successes += row["outcome"] in SUCCESSES
            if folder is not None and (
                len(pending) >= batch_rows or time.monotonic() - last_write > batch_s
            ):
                _write_part(pending, folder)
                rows.extend(pending)
                pending, last_write = [], time.monotonic()
            if progress is not None:
                progress(len(rows) + len(pending), total, successes)
    finally:
        # The rows that finished are written even when the sweep stops early
        # (Ctrl+C, a lost cluster): --resume then runs only the rest.
        if pending and folder is not None:
            _write_part(pending, folder)
        rows.extend(pending)
        if bar is not None:
            bar.close()
        own_cluster.close()
    table = pandas.DataFrame(rows)
    return table.sort_values("index", kind="stable").reset_index(drop=True)


# How long the command waits for a scheduler that does not answer (s), and
# then for its first worker.
CONNECT_TIMEOUT_S = 5.0
WORKER_TIMEOUT_S = 30.0


def connect(address: str, worker_timeout_s: float = WORKER_TIMEOUT_S):
    """A Client of the Dask scheduler at ``address``, with at least one worker.

    Raises:
        ScenarioError: within CONNECT_TIMEOUT_S when nothing there answers as a
            Dask scheduler does (a closed port, another server, garbage), and
            within ``worker_timeout_s`` more when no worker has joined it.
    """
    import threading

    from distributed import Client

    if not isinstance(address, str) or not address.strip():
        raise ScenarioError(
            f"--scheduler must be an address such as tcp://host:8786, got {address!r}"
        )
    outcome = {}

    def attempt():
        try:
            outcome["client"] = Client(address, timeout=CONNECT_TIMEOUT_S)
        except BaseException as error:  # anything, from any comm: reported below
            outcome["error"] = error

    # Dask's own timeout covers the connection, not a server that accepts it and
    # never answers: the attempt runs in a thread given a deadline of its own.
    thread = threading.Thread(target=attempt, daemon=True, name="recovery-drake-connect")
    thread.start()
    thread.join(CONNECT_TIMEOUT_S + 2.0)
    if thread.is_alive() or "client" not in outcome:
        error = outcome.get("error")
        reason = (
            "no answer"
            if error is None
            else (" ".join(str(error).split())[:160] or type(error).__name__)
        )
        raise ScenarioError(
            f"--scheduler {address}: no Dask scheduler answered within "
            f"{CONNECT_TIMEOUT_S:g} s ({reason})"
        )
    client = outcome["client"]
    try:
        client.wait_for_workers(1, timeout=worker_timeout_s)
    except Exception:  # distributed raises TimeoutError
        client.close()
        raise ScenarioError(
            f"--scheduler {address}: no worker joined the scheduler within "
            f"{worker_timeout_s:g} s; start one with dask worker {address}"
        ) from None
    return client


def sweep_summary(table) -> dict:
    """summary.json: the success rate over the valid samples (an ``invalid``
    sample never ran) and its Wilson 95 % interval, the counts by outcome, the
    worst cases by index (the misses closest to a catch last)."""
    samples = len(table)
    valid = table[table["outcome"] != INVALID]
    successes = int(valid["outcome"].isin(SUCCESSES).sum())
    low, high = wilson_interval(successes, len(valid))
    failures = valid[~valid["outcome"].isin(SUCCESSES)]
    worst = failures.sort_values("closest_approach_m", ascending=False, na_position="first")
    return {
        "samples": samples,
        "valid_samples": len(valid),
        "successes": successes,
        "success_rate": successes / len(valid) if len(valid) else None,
        "success_rate_wilson_95": [None if math.isnan(v) else v for v in (low, high)],
        "outcomes": {k: int(v) for k, v in table["outcome"].value_counts().sort_index().items()},
        "worst_cases": [
            {
                "index": int(row["index"]),
                "outcome": row["outcome"],
                "closest_approach_m": None
                if math.isnan(row["closest_approach_m"])
                else float(row["closest_approach_m"]),
            }
            for _, row in worst.head(10).iterrows()
        ],
    }


def write_report(table, output_dir, base=None) -> dict:
    """Writes DIR/report/: summary.json and the sweep's figures; returns the summary.

    Args:
        table: the sweep's rows (run_sweep, load_sweep).
        output_dir: the sweep's folder.
        base: its base Scenario (the rally point and capture radius on the figures).
    """
    import json

    import matplotlib.pyplot as plt

    from recovery_drake.report.output_set import output_lock, output_set

    summary = sweep_summary(table)
    # Under the folder's lock, as the sweep wrote its rows: a second sweep
    # into DIR meanwhile is told another run is writing there.
    with (
        output_lock(output_dir),
        output_set(Path(output_dir) / REPORT_FOLDER, REPORT_FILES) as staging,
    ):
        (staging / "summary.json").write_text(
            json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8"
        )
        for name, figure in sweep_figures(table, base).items():
            figure.savefig(staging / name, dpi=110)
            plt.close(figure)
    return summary
