"""Throughput of ``comanip analyze`` against bare core evaluations, measured in one run.

Writes a 60 s, 1 kHz Talos bag (the demo's weight shift), then times ``analyze_bag`` (bag reading,
decoding, pipeline, CSV; no figure) and ``ManipulabilityAnalyzer.compute`` on the same samples, and
prints both throughputs and their ratio; then the same analysis with several worker processes.
Run: ``python benchmarks/bench_bag.py [--seconds 60] [--rate 1000] [--jobs 2] [--breakdown]``;
``--breakdown`` also times, in each of three rounds, the bag's reading alone (every message, as the
analysis reads them: bag/inputs.py ``mcap_chunks`` where the tree has it, else rosbags' reader) and
the parts of one analysis (evaluation, joint-state preparation, CSV, the rest) by wrapping those functions.

``--trees DIR [DIR ...]`` compares source trees instead (each a folder holding a ``comanip_ros``, e.g.
``git archive <commit> comanip_ros | tar -x -C /tmp/before``): the same bag analysed (1 process) by each
in a fresh interpreter with the tree first on PYTHONPATH, the trees' turns alternating over
``--rounds`` rounds (the machine's noise hits all alike); prints each tree's best throughput and its
ratio to the first tree's, the same of the medians, and the median over rounds of the ratio of its turn to
the first tree's in the same round. ``--write-bag`` has each analysis of
``--trees`` write the output bag too, ``--feasible-set torque`` evaluate the torque-limit set (its
topics and mesh markers in the output bag).

``--memory`` measures the memory of one analysis instead: the RSS growth from just before it to its peak
(Linux: ``/proc/self/status`` VmHWM, reset first), without and with the figure, of this tree or of each of
``--trees`` (each in a fresh interpreter, turns alternating): ``python benchmarks/bench_bag.py --memory
--seconds 600 --rounds 1 --trees /tmp/before .`` for issue 29's 10-minute bag.
"""

from __future__ import annotations

import argparse
import gc
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.bag.analysis import analyze_bag
from comanip_ros.bag.demo import TALOS_PARAMETERS, synthesize_weight_shift, write_demo_bag
from comanip_ros.core.robots import PRESETS
from comanip_ros.pipeline import PipelineConfig


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--jobs", type=int, nargs="*", default=[2, 3], help="process counts to try as well")
    parser.add_argument("--breakdown", action="store_true", help="time the parts of one analysis per sample")
    parser.add_argument("--trees", nargs="+", metavar="DIR", help="compare these source trees (PYTHONPATH each)")
    parser.add_argument("--rounds", type=int, default=5, help="rounds of --trees")
    parser.add_argument("--write-bag", action="store_true", help="--trees: write the output bag as well")
    parser.add_argument("--feasible-set", default="none", choices=("none", "torque"), help="--trees: the set evaluated")
    parser.add_argument("--memory", action="store_true",
                        help="the RSS growth of one analysis (peak less the RSS before it), without and with the "
                             "figure, of this tree or each of --trees in a fresh interpreter (e.g. --seconds 600)")
    parser.add_argument("--time-bag", metavar="BAG", help=argparse.SUPPRESS)  # --trees' child: one tree's rate
    parser.add_argument("--memory-bag", metavar="BAG", help=argparse.SUPPRESS)  # --memory's child: one analysis
    parser.add_argument("--figure", action="store_true", help=argparse.SUPPRESS)  # --memory's child: with it
    args = parser.parse_args(argv)
    config = PipelineConfig.from_parameters(dict(TALOS_PARAMETERS, feasible_set=args.feasible_set))
    if args.time_bag:
        return _time_bag(Path(args.time_bag), config, args.write_bag)
    if args.memory_bag:
        return _memory_bag(Path(args.memory_bag), config, args.figure)
    if args.memory:
        return _compare_memory(args)
    if args.trees:
        return _compare_trees(args)
    # (here, not at the top: the --trees children of trees older than the batch evaluation import this file)
    from comanip_ros.bag.replay import BlockEvaluator
    from comanip_ros.core.batch import BatchEvaluator

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "talos"
        t = time.perf_counter()
        write_demo_bag(bag, duration=args.seconds, rate=args.rate)
        print(f"wrote a {args.seconds:g} s, {args.rate:g} Hz Talos bag in {time.perf_counter() - t:.1f} s")

        robot, frames = synthesize_weight_shift(min(args.seconds, 10.0), args.rate)
        contacts = PRESETS["talos"].contacts
        analyzer = ManipulabilityAnalyzer(robot, contacts)
        samples = [(q, v) for _, q, v, _, _ in frames]

        def core_rate() -> float:
            gc.collect()
            start = time.perf_counter()
            for q, v in samples:
                analyzer.compute(q, v)
            return len(samples) / (time.perf_counter() - start)

        Q, V = np.array([q for q, _ in samples]), np.array([v for _, v in samples])
        batch = BatchEvaluator(analyzer)

        def batch_rate() -> float:
            """The batch core evaluation of the same samples, in analyze's blocks."""
            gc.collect()
            block = BlockEvaluator.BLOCK
            start = time.perf_counter()
            for k in range(0, len(Q), block):
                batch.evaluate(Q[k:k + block], V[k:k + block])
            return len(Q) / (time.perf_counter() - start)

        def analyze_rate(jobs: int) -> tuple[float, int]:
            gc.collect()
            start = time.perf_counter()
            out = Path(tmp) / f"out{jobs}"
            shutil.rmtree(out, ignore_errors=True)  # the output bag of a previous round
            summary = analyze_bag(bag, config, out, figure=False, jobs=jobs,
                                  write_bag=out / "bag" if args.write_bag else None)
            return summary.samples_read / (time.perf_counter() - start), summary.samples_read

        # Interleaved, best of three each: the machine's noise hits both alike.
        core, batched, analysis = [], [], []
        for _ in range(3):
            core.append(core_rate())
            batched.append(batch_rate())
            rate, n = analyze_rate(1)
            analysis.append(rate)
        c, b, a = max(core), max(batched), max(analysis)
        print(f"core evaluations: {c:,.0f} per s one by one, {b:,.0f} per s batched ({BlockEvaluator.BLOCK} a block); "
              f"analyze (1 process, {n} samples): {a:,.0f} samples per s = {a / b:.2f} x the batch core throughput, "
              f"{a / c:.2f} x the one-by-one core's")
        if args.breakdown:
            _breakdown(bag, config, Path(tmp) / "breakdown", core_rate)
        for jobs in args.jobs:
            rate, _ = analyze_rate(jobs)
            print(f"analyze --jobs {jobs}: {rate:,.0f} samples per s = {rate / c:.2f} x the single-process "
                  f"core throughput")
    return 0


def _time_bag(bag: Path, config: PipelineConfig, write_bag: bool = False) -> int:
    """Print this interpreter's comanip_ros and its best analysis throughput of ``bag`` (1 process) of two
    (``write_bag``: the output bag written too)."""
    import comanip_ros

    rates = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(2):  # the first also pays the lazy imports and the model's loading
            gc.collect()
            start = time.perf_counter()
            out = Path(tmp) / f"out{k}"
            summary = analyze_bag(bag, config, out, figure=False, write_bag=out / "bag" if write_bag else None)
            rates.append(summary.samples_read / (time.perf_counter() - start))
    print(f"{Path(comanip_ros.__file__).parent} {max(rates)!r}")
    return 0


def _status_kb(key: str) -> int:
    """A line of /proc/self/status in kB (VmRSS, VmHWM)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"no {key} in /proc/self/status (Linux only)")


def _memory_bag(bag: Path, config: PipelineConfig, figure: bool) -> int:
    """Print this interpreter's comanip_ros, its RSS before one analysis of ``bag`` and the growth to the
    analysis' peak (MB), and the samples read."""
    import comanip_ros

    if figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401 - imported before the measurement, as the bag tools are
    with tempfile.TemporaryDirectory() as tmp:
        gc.collect()
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")  # the peak (VmHWM) reset to the RSS now
        before = _status_kb("VmRSS")
        summary = analyze_bag(bag, config, Path(tmp) / "out", figure=figure)
        peak = _status_kb("VmHWM")
    print(f"{Path(comanip_ros.__file__).parent} {before / 1024!r} {(peak - before) / 1024!r} {summary.samples_read}")
    return 0


def _compare_memory(args) -> int:
    """The RSS growth of one analysis, without and with the figure, of each tree (``--trees``, or the
    comanip_ros imported here), each in a fresh interpreter, the trees' turns alternating."""
    import comanip_ros

    trees = [str(Path(t).resolve()) for t in args.trees] if args.trees else [str(Path(comanip_ros.__file__).parents[1])]
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "talos"
        write_demo_bag(bag, duration=args.seconds, rate=args.rate)
        print(f"a {args.seconds:g} s, {args.rate:g} Hz Talos bag; feasible_set {args.feasible_set}; RSS growth over "
              f"one analysis (its peak less the RSS before it), one process, {args.rounds} round(s)")
        growth: dict = {}
        for r in range(args.rounds):
            for figure in (False, True):
                for tree in (trees if r % 2 == 0 else trees[::-1]):
                    path = [tree] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])
                    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
                    command = [sys.executable, __file__, "--memory-bag", str(bag), "--feasible-set", args.feasible_set]
                    done = subprocess.run(command + (["--figure"] if figure else []), env=env, capture_output=True,
                                          text=True, check=False)
                    if done.returncode:
                        print(done.stderr, file=sys.stderr)
                        return 1
                    package, before, grown, n = done.stdout.split()[-4:]
                    if not package.startswith(tree):
                        print(f"'{tree}' ran the comanip_ros of '{package}'", file=sys.stderr)
                        return 1
                    growth.setdefault((tree, figure), []).append(float(grown))
                    print(f"  round {r + 1}: {tree}{' with the figure' if figure else ''}: RSS {float(before):.0f} MB "
                          f"before, +{float(grown):.0f} MB at the peak ({int(n):,} samples)", flush=True)
    for figure in (False, True):
        first = min(growth[(trees[0], figure)])
        for tree in trees:
            low = min(growth[(tree, figure)])
            print(f"{tree}{' with the figure' if figure else ''}: +{low:.0f} MB (least of the rounds) = "
                  f"{low / first:.2f} x the first tree's")
    return 0


def _compare_trees(args) -> int:
    """The same bag analysed by each of ``args.trees`` in turn, ``args.rounds`` rounds; best rate each."""
    trees = [str(Path(t).resolve()) for t in args.trees]
    for tree in trees:
        if not (Path(tree) / "comanip_ros" / "__init__.py").is_file():
            print(f"no comanip_ros in '{tree}'", file=sys.stderr)
            return 2
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "talos"
        write_demo_bag(bag, duration=args.seconds, rate=args.rate)
        print(f"a {args.seconds:g} s, {args.rate:g} Hz Talos bag; {args.rounds} rounds, the trees' turns alternating"
              f"; feasible_set {args.feasible_set}{', output bag written' if args.write_bag else ''}")
        rates: dict = {tree: [] for tree in trees}
        for r in range(args.rounds):
            for tree in (trees if r % 2 == 0 else trees[::-1]):
                path = [tree] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])
                env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
                command = [sys.executable, __file__, "--time-bag", str(bag), "--feasible-set", args.feasible_set]
                done = subprocess.run(command + (["--write-bag"] if args.write_bag else []), env=env,
                                      capture_output=True, text=True, check=False)
                if done.returncode:
                    print(done.stderr, file=sys.stderr)
                    return 1
                package, rate = done.stdout.split()[-2:]
                if not package.startswith(tree):
                    print(f"'{tree}' ran the comanip_ros of '{package}'", file=sys.stderr)
                    return 1
                rates[tree].append(float(rate))
                print(f"  round {r + 1}: {tree}: {float(rate):,.0f} samples per s", flush=True)
    import statistics

    first, first_median = max(rates[trees[0]]), statistics.median(rates[trees[0]])
    for tree in trees:
        best, median = max(rates[tree]), statistics.median(rates[tree])
        adjacent = statistics.median(x / y for x, y in zip(rates[tree], rates[trees[0]]))  # same round: neighbours
        print(f"{tree}: best {best:,.0f} samples per s = {best / first:.3f} x the first tree's; median {median:,.0f} = "
              f"{median / first_median:.3f} x; median of the rounds' ratios {adjacent:.3f}")
    return 0


def _breakdown(bag: Path, config: PipelineConfig, out: Path, core_rate) -> None:
    """Per-sample microseconds of the analysis' parts, median of three rounds."""
    import statistics

    from rosbags.rosbag2 import Reader

    from comanip_ros.bag import csv_table, replay
    from comanip_ros.bag import inputs as bag_inputs

    spent = {}

    def timed(name, function):
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[name] = spent.get(name, 0.0) + time.perf_counter() - start
        return wrapper

    # (the CSV's lines are written as the rows are finished: inside the read-ahead's flush mostly)
    originals = replay.evaluate_block, replay.JointReadAhead.flush, csv_table.CsvTable.take
    replay.evaluate_block = timed("evaluation", originals[0])
    replay.JointReadAhead.flush = timed("flush", originals[1])
    csv_table.CsvTable.take = timed("csv", originals[2])
    rounds = []
    try:
        for _ in range(3):
            core = 1e6 / core_rate()
            with Reader(bag) as reader:
                start = time.perf_counter()
                chunks = getattr(bag_inputs, "mcap_chunks", lambda reader, connections: None)
                found = chunks(reader, list(reader.connections))  # (None: rosbags reads the bag)
                for _ in (reader.messages() if found is None else found):
                    pass
                reading = time.perf_counter() - start
            spent.clear()
            start = time.perf_counter()
            n = analyze_bag(bag, config, out, figure=False).samples_read
            total = time.perf_counter() - start
            rounds.append({"bare core evaluation": core, "analysis": 1e6 * total / n,
                           "evaluation": 1e6 * spent["evaluation"] / n,
                           "joint-state preparation": 1e6 * (spent["flush"] - spent["evaluation"] - spent["csv"]) / n,
                           "bag reading": 1e6 * reading / n, "CSV": 1e6 * spent["csv"] / n,
                           "rest (message handling ...)": 1e6 * (total - spent["flush"] - reading) / n})
    finally:
        replay.evaluate_block, replay.JointReadAhead.flush, csv_table.CsvTable.take = originals
    print("per sample, median of 3 rounds (us): " + ", ".join(
        f"{k} {statistics.median(r[k] for r in rounds):.1f}" for k in rounds[0]))


if __name__ == "__main__":
    sys.exit(main())
