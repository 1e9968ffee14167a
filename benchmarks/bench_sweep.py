"""Times a sweep of the paper scenario's start box: serial against a local Dask cluster.

Run ``python -m benchmarks.bench_sweep`` (``make bench-sweep``).  It runs the
shipped spec ``paper_start_box`` (the paper run from a 2 m box of starts,
tilted up to 1 rad, at any heading):

1. its first ``--serial-samples`` samples one after the other in this process
   (``run_sweep(serial=True)``): runs per second;
2. all ``--samples`` samples on a LocalCluster of ``--workers`` worker
   processes (one per core by default), started here and timed on its own:
   runs per second with and without the cluster's start;
3. the scaling efficiency, cluster runs per second over (workers x serial
   runs per second), and whether the rows the two share are identical.

Both are measured in this process, one after the other, so their ratio holds
on a noisy machine better than either figure.

4. then ``--realistic-samples`` samples of ``realistic_disturbances`` on the
   same cluster: wall time, samples per second, the time 1000 would take, and
   each worker's resident memory before and after, per sample (each of these
   samples has its own wind, turbulence, camera noise and satellite latency,
   so each builds its own diagram: in pydrake 1.51 one that holds a Python
   system is never freed).
"""

import argparse
import os
import time

import pandas

from recovery_drake.scenario.sweep_spec import LoadSweepSpec, sample_count
from recovery_drake.sweep.engine import run_sweep, sweep_summary


def _comparable(table: pandas.DataFrame) -> pandas.DataFrame:
    return table.drop(columns=["wall_time_s"]).sort_values("index").reset_index(drop=True)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--serial-samples", type=int, default=200)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--realistic-samples", type=int, default=200)
    args = parser.parse_args(argv)

    from distributed import Client, LocalCluster

    spec = LoadSweepSpec(filename="paper_start_box")
    spec.samples = args.samples
    total = sample_count(spec)
    serial_spec = LoadSweepSpec(filename="paper_start_box")
    serial_spec.samples = min(args.serial_samples, args.samples)

    start = time.perf_counter()
    serial = run_sweep(serial_spec, serial=True)
    serial_wall = time.perf_counter() - start
    serial_rate = len(serial) / serial_wall

    start = time.perf_counter()
    with (
        LocalCluster(
            n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as cluster,
        Client(cluster) as client,
    ):
        client.wait_for_workers(args.workers)
        started = time.perf_counter()
        table = run_sweep(spec, client)
        finished = time.perf_counter()
        realistic = _realistic_sweep(client, args.realistic_samples)
    cluster_start = started - start
    cluster_rate = total / (finished - started)
    overall_rate = total / (finished - start)
    same = _comparable(serial).equals(_comparable(table.iloc[: len(serial)]))
    summary = sweep_summary(table)
    low, high = summary["success_rate_wilson_95"]

    print(f"paper_start_box, {os.cpu_count()} cores, {args.workers} worker processes")
    print(f"{'run':<38} {'samples':>8} {'wall (s)':>9} {'runs/s':>8}")
    print(f"{'serial, this process':<38} {len(serial):>8} {serial_wall:>9.1f} {serial_rate:>8.2f}")
    print(f"{'cluster start':<38} {'':>8} {cluster_start:>9.1f} {'':>8}")
    print(
        f"{'local cluster, after its start':<38} {total:>8} "
        f"{finished - started:>9.1f} {cluster_rate:>8.2f}"
    )
    print(
        f"{'local cluster, with its start':<38} {total:>8} "
        f"{finished - start:>9.1f} {overall_rate:>8.2f}"
    )
    print(
        f"scaling efficiency: {cluster_rate / (args.workers * serial_rate):.2f} "
        f"(cluster runs/s over {args.workers} x serial runs/s)"
    )
    print(f"speed-up over serial: {cluster_rate / serial_rate:.2f}")
    print(f"the {len(serial)} rows both ran are identical: {same}")
    print(
        f"mean simulated per sample {table['simulated_s'].mean():.2f} s, mean wall per sample "
        f"on a worker {table['wall_time_s'].mean():.3f} s"
    )
    print(
        f"success rate {summary['success_rate']:.4f} (Wilson 95%: {low:.4f} to {high:.4f}), "
        f"outcomes {summary['outcomes']}"
    )
    print(f"{total} samples would meet the 60 s target at {total / 60:.1f} runs/s")
    if realistic is not None:
        count, wall, growth, outcomes = realistic
        print(
            f"\nrealistic_disturbances, {count} samples on {args.workers} workers: {wall:.1f} s, "
            f"{count / wall:.2f} samples/s, 1000 would take {1000 / count * wall / 60:.1f} min"
        )
        print(f"  outcomes {outcomes}")
        for worker, (before, after) in sorted(growth.items()):
            print(
                f"  worker {worker}: resident {before / 1e6:.0f} MB -> {after / 1e6:.0f} MB, "
                f"{(after - before) / 1e6 / (count / args.workers):.2f} MB a sample"
            )


def _resident_bytes() -> int:
    import psutil

    return psutil.Process().memory_info().rss


def _realistic_sweep(client, samples: int):
    """(samples, wall s, {worker: (rss before, rss after)}, outcomes) or None."""
    if samples <= 0:
        return None
    spec = LoadSweepSpec(filename="realistic_disturbances")
    spec.samples = samples
    # Each worker warmed up (imports, first diagram) on the paper sweep above.
    before = client.run(_resident_bytes)
    start = time.perf_counter()
    table = run_sweep(spec, client)
    wall = time.perf_counter() - start
    after = client.run(_resident_bytes)
    growth = {worker: (before[worker], after[worker]) for worker in before}
    return samples, wall, growth, table["outcome"].value_counts().to_dict()


if __name__ == "__main__":
    main()
