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

import functools
import hashlib
import logging
import math
import os
import time
from pathlib import Path

from recovery_drake.report.sweep_figures import (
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
    sample_scenario,
    sample_values,
)

ROWS_FOLDER = "rows"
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
)
# The outcome of a sample whose scenario the validation refused.
INVALID = "invalid"


def _number(value) -> float:
    return math.nan if value is None else float(value)


@functools.lru_cache(maxsize=4)
def _prepared(spec_yaml: str, base_yaml: str) -> tuple:
    """The spec and its base scenario, read once per worker process and sweep."""
    from pydrake.common.yaml import yaml_load_typed

    from recovery_drake.scenario.loading import LoadScenario

    spec = yaml_load_typed(schema=SweepSpec, data=spec_yaml)
    return spec, LoadScenario(data=base_yaml)


def run_sample(spec_yaml: str, base_yaml: str, index: int) -> dict:
    """One sample's row: its parameters, its outcome and the run's figures.

    Args:
        spec_yaml: the sweep spec as YAML text (spec_yaml_text).
        base_yaml: its base scenario as YAML text (base_yaml_text), so that a
            worker on another machine needs no file of ours.
        index: the sample's index.
    """
    from recovery_drake.report.summary import summarize
    from recovery_drake.systems.simulation import run_scenario

    start = time.perf_counter()
    spec, base = _prepared(spec_yaml, base_yaml)
    row = {"index": int(index)}
    row.update({f"param:{k}": v for k, v in sample_values(spec, index, base).items()})
    try:
        scenario = sample_scenario(spec, index, base)
    except ScenarioError as error:
        row.update(outcome=INVALID, reason=str(error))
        row.update({name: math.nan for name in RESULT_COLUMNS[3:]})
        row["wall_time_s"] = time.perf_counter() - start
        return row
    result = run_scenario(scenario, stop_at_capture=spec.stop_at_capture)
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
    """Writes rows to a new part file, whole or not at all (write, then rename)."""
    import pandas

    first = min(row["index"] for row in rows)
    path = folder / f"part-{first:09d}-{len(rows)}.parquet"
    temporary = folder / f".{path.name}.{os.getpid()}.tmp"
    pandas.DataFrame(rows).to_parquet(temporary, engine="pyarrow", index=False)
    with open(temporary, "rb") as file:
        os.fsync(file.fileno())
    os.replace(temporary, path)
    return path


# The spec and base scenario a folder's rows belong to (DIR/SPEC_FILE, DIR/BASE_FILE).
SPEC_FILE = "spec.yaml"
BASE_FILE = "base_scenario.yaml"


def _write_text(path: Path, text: str) -> None:
    """Writes a text file whole or not at all (write, then rename)."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, path)


def _record_spec(folder: Path, spec_text: str, base_text: str, check: bool) -> None:
    """Writes the sweep's spec and base scenario beside its rows; with ``check``
    (rows are there already) refuses a folder whose rows came from another sweep."""
    if check:
        recorded = [folder / SPEC_FILE, folder / BASE_FILE]
        same = all(p.is_file() for p in recorded) and [
            p.read_text(encoding="utf-8") for p in recorded
        ] == [spec_text, base_text]
        if not same:
            raise ScenarioError(
                f"--output {folder}: its rows come from another spec or base scenario; "
                "resume with the same spec, or choose another folder"
            )
        return
    _write_text(folder / SPEC_FILE, spec_text)
    _write_text(folder / BASE_FILE, base_text)


def load_sweep(output_dir) -> "pandas.DataFrame":  # noqa: F821
    """Every row written so far under output_dir, by index (empty if none)."""
    import pandas

    folder = Path(output_dir) / ROWS_FOLDER
    parts = sorted(folder.glob("part-*.parquet")) if folder.is_dir() else []
    if not parts:
        return pandas.DataFrame(columns=list(RESULT_COLUMNS))
    table = pandas.concat([pandas.read_parquet(p) for p in parts], ignore_index=True)
    return table.sort_values("index", kind="stable").reset_index(drop=True)


def spec_yaml_text(spec: SweepSpec) -> str:
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(spec)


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
            "bar" for a tqdm bar on stderr (quiet unless stderr is a terminal).

    Returns:
        A pandas DataFrame, one row per sample, sorted by index.
    """
    import contextlib

    from recovery_drake.report.output_set import output_lock

    check_sweep_spec(spec)
    # One sweep at a time into a folder: a second is refused at once.
    with output_lock(output_dir) if output_dir is not None else contextlib.nullcontext():
        return _run_sweep(
            spec, client, output_dir, workers, serial, resume, progress, batch_rows, batch_s
        )


def _run_sweep(spec, client, output_dir, workers, serial, resume, progress, batch_rows, batch_s):
    import pandas
    from distributed import Client, LocalCluster, as_completed

    total = sample_count(spec)
    folder = None
    done = set()
    rows = []
    text, base_text = spec_yaml_text(spec), base_yaml_text(spec)
    if output_dir is not None:
        folder = Path(output_dir) / ROWS_FOLDER
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise ScenarioError(
                f"--output {output_dir}: cannot be made a folder: {error.strerror or error}"
            ) from None
        for stale in Path(output_dir).glob(".*.tmp"):
            stale.unlink()
        for stale in folder.glob(".part-*.tmp"):
            stale.unlink()
        existing = load_sweep(output_dir)
        if len(existing) and not resume:
            raise ScenarioError(
                f"--output {output_dir}: holds rows of a sweep already; --resume to complete it"
            )
        _record_spec(Path(output_dir), text, base_text, check=len(existing) > 0)
        done = set(int(i) for i in existing["index"])
        rows = existing.to_dict("records")
    todo = [i for i in range(total) if i not in done]
    bar = None
    if progress == "bar":
        import sys

        from tqdm import tqdm

        bar = tqdm(
            total=total,
            initial=len(done),
            unit="run",
            desc="sweep",
            smoothing=0.1,
            file=sys.stderr,
            disable=not sys.stderr.isatty(),
            dynamic_ncols=True,
        )

        def progress(count, _total, successes, bar=bar):
            # update(), not n =: tqdm's runs per second and time left follow it.
            bar.set_postfix_str(f"{successes} recovered", refresh=False)
            bar.update(count - bar.n)

    # Keys unique to this spec and base, so that two sweeps on one cluster
    # never share a task.
    digest = hashlib.sha256((text + base_text).encode()).hexdigest()[:16]
    own_cluster = None
    if client is None and todo and not serial:
        own_cluster = LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            # A free port: with None the scheduler's HTTP server still tries
            # 8787, and warns when another cluster (another sweep) holds it.
            dashboard_address=":0",
            # The workers' warnings (a task cancelled as a failed sweep stops)
            # are Dask's bookkeeping, not the user's: errors only.
            silence_logs=logging.ERROR,
        )
        client = Client(own_cluster)
    try:
        pending = []
        last_write = time.monotonic()
        successes = sum(1 for r in rows if r["outcome"] in SUCCESSES)
        if progress is not None:
            progress(len(rows), total, successes)
        if serial:
            finished = (run_sample(text, base_text, i) for i in todo)
        else:
            futures = [
                client.submit(
                    run_sample, text, base_text, i, key=f"recovery-sample-{digest}-{i}", pure=False
                )
                for i in todo
            ]
            finished = (future.result() for future in as_completed(futures))
        for row in finished:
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
        if pending:
            if folder is not None:
                _write_part(pending, folder)
            rows.extend(pending)
    finally:
        if bar is not None:
            bar.close()
        if own_cluster is not None:
            client.close()
            own_cluster.close()
    table = pandas.DataFrame(rows)
    return table.sort_values("index", kind="stable").reset_index(drop=True)


# How long the command waits for a scheduler that does not answer (s).
CONNECT_TIMEOUT_S = 5.0


def connect(address: str):
    """A Client of the Dask scheduler at ``address``; ScenarioError within
    CONNECT_TIMEOUT_S if none answers there."""
    from distributed import Client

    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ScenarioError(
            f"--scheduler {address}: no Dask scheduler answered within "
            f"{CONNECT_TIMEOUT_S:g} s ({first})"
        ) from None


def sweep_summary(table) -> dict:
    """summary.json: the success rate and its Wilson 95 % interval, the counts by
    outcome, the worst cases by index (the misses closest to a catch last)."""
    samples = len(table)
    successes = int(table["outcome"].isin(SUCCESSES).sum())
    low, high = wilson_interval(successes, samples)
    failures = table[~table["outcome"].isin(SUCCESSES)]
    worst = failures.sort_values("closest_approach_m", ascending=False, na_position="first")
    return {
        "samples": samples,
        "successes": successes,
        "success_rate": successes / samples if samples else math.nan,
        "success_rate_wilson_95": [low, high],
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


# What DIR/report holds: replaced as one set (report/output_set.py) each time
# a sweep ends, so that its summary and figures always describe the same rows.
REPORT_FOLDER = "report"
REPORT_FILES = ("summary.json",) + SWEEP_FIGURES


def write_report(table, output_dir, base=None) -> dict:
    """Writes DIR/report/: summary.json and the sweep's figures; returns the summary.

    Args:
        table: the sweep's rows (run_sweep, load_sweep).
        output_dir: the sweep's folder.
        base: its base Scenario (the rally point and capture radius on the figures).
    """
    import json

    import matplotlib.pyplot as plt

    from recovery_drake.report.output_set import output_set

    summary = sweep_summary(table)
    with output_set(Path(output_dir) / REPORT_FOLDER, REPORT_FILES) as staging:
        (staging / "summary.json").write_text(
            json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8"
        )
        for name, figure in sweep_figures(table, base).items():
            figure.savefig(staging / name, dpi=110)
            plt.close(figure)
    return summary
