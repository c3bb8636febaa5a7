"""Fleet throughput of ``comanip analyze BAG [BAG ...]`` and the Parquet writer's cost, measured in one run.

Writes one Talos bag (the demo's weight shift, ``--seconds`` at ``--rate``) and copies it into a fleet
of ``--bags`` bags, then times the same fleet (each bag analysed as ``comanip analyze`` does, without
figures) in rounds, interleaved so that the machine's noise hits each alike:

- one process (``run_fleet`` in this process, one bag after the other);
- ``--jobs 2``: two bags at a time in a spawned pool of two processes (its start counted);
- a dask.distributed LocalCluster of two workers, started once in a process of its own (as an existing
  cluster is: its scheduler's event loop in this process would take the GIL from the analysis of the
  one-process mode, about 20 % here); its start is reported apart, and so is the first round on it,
  whose workers still import the package and load the model.

Then the engine's per-bag overhead (a task that does nothing, through the scheduler and back, and
the fleet's wall time against the time its workers spent in the bags), and the per-sample table's
writers on the rows of one analysis: CSV (``%.9g`` text) against Parquet (pyarrow), best of rounds.
Run: ``python benchmarks/bench_fleet.py [--bags 6] [--seconds 10] [--rate 1000] [--rounds 2]``.
"""

from __future__ import annotations

import argparse
import gc
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from comanip_ros.bag.analysis import analyze, analyze_bag
from comanip_ros.bag.csv_table import write_csv
from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag
from comanip_ros.bag.fleet import BagJob, Executor, find_bags, run_fleet
from comanip_ros.bag.options import AnalysisOptions
from comanip_ros.bag.tables import write_samples
from comanip_ros.pipeline import PipelineConfig


#: The cluster's own process: a LocalCluster of two workers on the loopback, its address on stdout,
#: closed when its stdin is.
CLUSTER = """
import sys, distributed
if __name__ == "__main__":
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None, silence_logs=40,
                                       scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    print(cluster.scheduler_address, flush=True)
    sys.stdin.read()
    cluster.close()
"""


def noop(job: BagJob) -> str:
    """A task that does nothing with its bag: what the engine costs per task."""
    return job.label


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bags", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=10.0, help="each bag's length")
    parser.add_argument("--rate", type=float, default=1000.0, help="its joint_states rate, Hz")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args(argv)

    config = PipelineConfig.from_parameters(TALOS_PARAMETERS)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t = time.perf_counter()
        first = write_demo_bag(tmp / "fleet" / "bag_00", duration=args.seconds, rate=args.rate)
        for k in range(1, args.bags):
            shutil.copytree(first, tmp / "fleet" / f"bag_{k:02d}")
        bags = find_bags([str(tmp / "fleet")])
        print(f"fleet: {len(bags)} copies of a {args.seconds:g} s, {args.rate:g} Hz Talos bag "
              f"(written in {time.perf_counter() - t:.1f} s); {os.cpu_count()} cores")

        def jobs(name: str) -> list:
            return [BagJob(bag=str(b.path), label=b.label, out_dir=str(tmp / name / b.label), config=config,
                           options=AnalysisOptions(figure=False)) for b in bags]

        def fleet_rate(name: str, executor: Executor = Executor(), processes: int = 1) -> tuple:
            gc.collect()
            start = time.perf_counter()
            outcomes = run_fleet(jobs(name), executor, processes=processes)
            wall = time.perf_counter() - start
            assert all(o.ok for o in outcomes), [o.reason for o in outcomes if not o.ok]
            samples = sum(o.row["samples_read"] for o in outcomes)
            return samples / wall, wall, sum(o.seconds for o in outcomes), samples

        t = time.perf_counter()
        cluster = subprocess.Popen([sys.executable, "-c", CLUSTER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                   text=True)
        address = cluster.stdout.readline().strip()
        started = time.perf_counter() - t
        dask = Executor.parse("dask://" + address[len("tcp://"):])
        try:
            cold = fleet_rate("dask_cold", dask)
            print(f"LocalCluster of 2 workers: started in {started:.1f} s; the first fleet on it (workers importing "
                  f"the package, loading the model) {cold[0]:,.0f} samples/s")
            results: dict = {"one process": [], "--jobs 2": [], "LocalCluster, 2 workers": []}
            for r in range(args.rounds):
                results["one process"].append(fleet_rate(f"one{r}"))
                results["--jobs 2"].append(fleet_rate(f"jobs{r}", processes=2))
                results["LocalCluster, 2 workers"].append(fleet_rate(f"dask{r}", dask))
            # The machine's noise hits two busy processes more than one: the median and the best of
            # the rounds, each against the one process's.
            base = [x[0] for x in results["one process"]]
            for name, runs in results.items():
                rates = [x[0] for x in runs]
                best = max(runs, key=lambda x: x[0])
                print(f"{name:24s} median {statistics.median(rates):8,.0f} samples/s = "
                      f"{statistics.median(rates) / statistics.median(base):.2f} x one process; best "
                      f"{best[0]:,.0f} = {best[0] / max(base):.2f} x ({best[1]:.1f} s wall for {best[3]:,} samples, "
                      f"{best[2]:.1f} s inside the bags); rounds " + ", ".join(f"{r:,.0f}" for r in rates))
            _engine_overhead(address, jobs("noop"), results["LocalCluster, 2 workers"])
        finally:
            cluster.stdin.close()
            cluster.wait(timeout=60)
        _writers(first, config, tmp / "writers", args.rounds)
    return 0


def _engine_overhead(address: str, jobs: list, runs: list) -> None:
    """What the engine adds per bag: a no-op task's round trip (one at a time), and the fleet's
    worker time not spent inside a bag."""
    import distributed

    with distributed.Client(address, set_as_default=False) as client:
        trips = []
        for job in jobs * 5:
            start = time.perf_counter()
            client.submit(noop, job, pure=False).result()
            trips.append(time.perf_counter() - start)
    wall, inside = min((r[1], r[2]) for r in runs)
    idle = (2 * wall - inside) / len(jobs)
    print(f"engine per bag: a no-op task through the scheduler and back {1e3 * statistics.median(trips):.1f} ms "
          f"(median of {len(trips)}); in the fleet, worker time outside the bags (2 x wall - time in the bags, "
          f"per bag; the last bags' wait included) {1e3 * idle:.0f} ms")


def _writers(bag: Path, config: PipelineConfig, out: Path, rounds: int) -> None:
    """The per-sample table's writers on the rows of one analysis, per sample, best of rounds."""
    summary = analyze(bag, config, out, AnalysisOptions(figure=False), keep_rows=True)  # the whole table
    rows, n = summary.rows, summary.samples_read
    analysis = []
    for _ in range(max(rounds, 2)):
        start = time.perf_counter()
        analyze_bag(bag, config, out, figure=False)
        analysis.append((time.perf_counter() - start) / n)
    csv_times, parquet_times = [], []
    for _ in range(5):
        gc.collect()
        start = time.perf_counter()
        write_csv(out / "w.csv", rows)
        csv_times.append((time.perf_counter() - start) / n)
        start = time.perf_counter()
        write_samples(out / "w.parquet", rows)
        parquet_times.append((time.perf_counter() - start) / n)
    c, p, a = min(csv_times), min(parquet_times), min(analysis)
    print(f"per-sample table of {n:,} samples: CSV {1e6 * c:.2f} us/sample ({(out / 'w.csv').stat().st_size / n:.0f} "
          f"B), Parquet {1e6 * p:.2f} us/sample ({(out / 'w.parquet').stat().st_size / n:.0f} B): Parquet saves "
          f"{1e6 * (c - p):.2f} us/sample = {100 * (c - p) / a:.1f} % of the analysis ({1e6 * a:.0f} us/sample "
          f"with the CSV)")


if __name__ == "__main__":  # the pool and the cluster spawn processes that import this module
    raise SystemExit(main())
