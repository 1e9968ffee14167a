"""Is the shipped integrator accurate enough?  Each sweep spec's samples, twice.

Run ``python -m benchmarks.accuracy`` (``make bench-accuracy``).  For the
first ``--samples`` samples of each shipped sweep spec it runs every sample
with the scheme its scenario ships (``realistic``: fixed 5 ms RK3 steps on the
sensors' grid; ``paper``: error-controlled RK3 at 1e-5) and again with a
tight reference, runge_kutta5 with error control at ``--tight`` (1e-10 by
default) and steps of at most 5 ms, on a local Dask cluster.  It prints, per
spec: the samples whose outcome differs (there should be none), and the
largest differences in scope-entry and capture time among the samples where
both have the event (the speed issue asks for 2 ms at most), with the sample
that has it, and the samples with an event more than 2 ms off; the rows go to
``build/accuracy/<spec>.csv``.  Exit status 1 if a target is missed.

A sample is run exactly as a sweep runs it (sweep/engine.py: its
scenario_with_values scenario, stop_at_capture as the spec says).
"""

import argparse
import copy
import csv
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUTCOME_TARGET = 0
EVENT_TARGET_S = 2e-3


def run_pair(spec_name: str, index: int, tight: float) -> dict:
    """One sample with the shipped scheme and with the tight reference."""
    from recovery_drake.scenario.sweep_spec import (
        LoadSweepSpec,
        base_scenario,
        sample_values,
        scenario_with_values,
    )
    from recovery_drake.systems.simulation import run_scenario

    spec = LoadSweepSpec(filename=spec_name)
    base = base_scenario(spec)
    scenario = scenario_with_values(base, sample_values(spec, index, base), index)
    reference = copy.deepcopy(scenario)
    config = reference.simulator_config
    config.integration_scheme = "runge_kutta5"
    config.use_error_control = True
    config.accuracy = tight
    config.max_step_size = 0.005
    row = {"index": index}
    for label, which in (("shipped", scenario), ("tight", reference)):
        start = time.perf_counter()
        result = run_scenario(which, stop_at_capture=spec.stop_at_capture)
        row[f"{label}_wall_s"] = time.perf_counter() - start
        row[f"{label}_outcome"] = result.outcome
        row[f"{label}_entry_s"] = result.scope_entry_time_s
        row[f"{label}_capture_s"] = result.capture_time_s
    return row


def _largest(rows, key):
    """(largest |shipped - tight| of an event time where both have it, its index)."""
    best, where = 0.0, None
    for row in rows:
        a, b = row[f"shipped_{key}_s"], row[f"tight_{key}_s"]
        if math.isfinite(a) and math.isfinite(b) and abs(a - b) >= best:
            best, where = abs(a - b), row["index"]
    return best, where


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--specs", default="paper_start_box,realistic_disturbances")
    parser.add_argument("--tight", type=float, default=1e-10)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)

    from distributed import Client, LocalCluster, as_completed

    missed = False
    with (
        LocalCluster(
            n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        for spec_name in args.specs.split(","):
            start = time.perf_counter()
            futures = client.map(
                run_pair, [spec_name] * args.samples, range(args.samples), tight=args.tight
            )
            rows = [future.result() for future in as_completed(futures)]
            rows.sort(key=lambda row: row["index"])
            wall = time.perf_counter() - start
            changed = [r["index"] for r in rows if r["shipped_outcome"] != r["tight_outcome"]]
            entry, entry_at = _largest(rows, "entry")
            capture, capture_at = _largest(rows, "capture")
            outcomes = {}
            for row in rows:
                outcomes[row["shipped_outcome"]] = outcomes.get(row["shipped_outcome"], 0) + 1
            beyond = [
                r["index"]
                for r in rows
                if any(
                    abs(r[f"shipped_{key}_s"] - r[f"tight_{key}_s"]) > EVENT_TARGET_S
                    for key in ("entry", "capture")
                    if math.isfinite(r[f"shipped_{key}_s"]) and math.isfinite(r[f"tight_{key}_s"])
                )
            ]
            table = ROOT / "build" / "accuracy" / f"{spec_name}.csv"
            table.parent.mkdir(parents=True, exist_ok=True)
            with table.open("w", newline="") as stream:
                writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
                writer.writeheader()
                writer.writerows(rows)
            shipped = sum(r["shipped_wall_s"] for r in rows)
            tight = sum(r["tight_wall_s"] for r in rows)
            print(f"\n{spec_name}: {len(rows)} samples ({wall:.0f} s on {args.workers} workers)")
            print(f"  outcomes (shipped scheme): {outcomes}")
            print(f"  samples whose outcome differs from the tight run: {len(changed)} {changed}")
            print(f"  largest entry difference:   {entry * 1e3:.4f} ms (sample {entry_at})")
            print(f"  largest capture difference: {capture * 1e3:.4f} ms (sample {capture_at})")
            print(f"  samples with an event more than 2 ms off: {len(beyond)} {beyond}")
            print(f"  run time, shipped / tight: {shipped:.0f} s / {tight:.0f} s; rows in {table}")
            if len(changed) > OUTCOME_TARGET or max(entry, capture) > EVENT_TARGET_S:
                missed = True
                print("  TARGET MISSED (same outcomes, events within 2 ms)")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
