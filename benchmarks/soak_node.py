"""Does ``comanip_node``'s memory stay flat at 1 kHz for minutes? A soak under real ROS 2, beside a bare rclpy relay.

A soak, not a unit test: it runs the real node on a real ROS 2 runtime for ``--minutes`` and exits 1 when
the node's resident set grows. Run::

    source <a ROS 2 Jazzy environment>/setup.bash      # rclpy, CycloneDDS, with Pinocchio, numpy, psutil
    source <the colcon workspace>/install/setup.bash   # this package (or PYTHONPATH=<a tree>, below)
    export ROS_DOMAIN_ID=77 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST    # a private domain, loopback only
    python benchmarks/soak_node.py                       # 10 minutes at 1 kHz, feasible_set: none
    python benchmarks/soak_node.py --minutes 3 --feasible-set torque --json soak.json --logs soak_logs
    # another version of the package, e.g. a commit, while the checkout changes under you:
    git archive <commit> comanip_ros | tar -x -C /tmp/tree && PYTHONPATH=/tmp/tree:$PYTHONPATH python benchmarks/soak_node.py

What runs (``benchmarks/bench_node.py``'s processes, reused as they are, each its own interpreter): the
node (``comanip_ros.ros.node.main()`` from a scratch directory, so it imports the same ``comanip_ros``
as this script; the node.py it ran is printed with its sha1) with config/talos.yaml's model and the
feet as Bool contacts, ``base_orientation: contacts`` (``--base-orientation``; the path whose
quaternion-from-matrix constructor leaked 80 B an evaluation) and ``feasible_set`` from
``--feasible-set``, in ``/bench_node``; bench_node's bare rclpy relay in ``/bench_relay``; its recorder of
both outputs (``~/radii`` and the relay's Vector3Stamped, by stamp) and of ``/diagnostics``; its driver.
Unlike bench_node's interleaved rounds, the node and the relay are driven **at the same time, for the
whole run**, by one driver (bench_node's ``--mode simultaneous``): every Talos joint_states message (32
joints, unique stamp) goes to both namespaces at ``--rate`` on a schedule that does not drift, with
the Bool contacts and an odometry at 200 Hz. On 2 cores each target works under the other's load,
so the CPU figures are of both under that load; only ratios within one run count.

What it measures: every ``--sample`` s (and at t = 60 s and at the end), the resident set size
(psutil ``memory_info().rss``, MB = 10^6 B) of the node's and the relay's processes, and their
anonymous memory (``RssAnon + VmSwap`` of /proc/PID/status: the heaps, what a leak grows; the RSS also
counts file-backed pages, the libraries' code, which the kernel may drop under memory pressure and
fault in again: on a VM whose host reclaims the page cache the node's RSS was seen to fall 78 MB in
a minute, which would hide that leak for a quarter of an hour), printed as a table as it goes; t
counts from the moment the drive is commanded (the driver starts within a fraction of a second,
printed). Then: the growth of each after its first minute (at the end minus at t = 60 s; the first
minute is the warm-up: allocator pools, DDS buffers, caches), the node's growth per evaluation over
that span and its slope (least squares, MB/min), the answered
fraction (driven joint_states messages whose ``~/radii`` the recorder got, matched by stamp; the
relay's output likewise), the CPU time per message of each process (all its threads) and the ratio
node / relay, the driver's achieved rate, and the node's own /diagnostics (evaluation time and rate,
its base orientation source). ``--json FILE`` writes all of it, ``--logs DIR`` keeps the processes'
stderr.

Pass criterion: the node's RSS at the end minus its RSS at t = 60 s is at most 1 MB (``--max-growth``),
and so is its anonymous memory's (so that a leak is not passed because file pages were dropped; a
fall of the RSS is warned about). Otherwise, or when the node or the relay exits during the soak, it prints a ``FAIL:`` line and exits
1; ``PASS:`` and 0 otherwise; 2 when the run could not be made (no ROS 2, a process did not start,
a time limit); 128 + the signal when interrupted. At 1 kHz, 1 MB over 9 minutes is 1.9 B an
evaluation: the leak that was fixed (80 B) grows the node about 5 MB a minute.

Every process it starts is stopped on every way out (the end, an error, Ctrl-C, SIGTERM, SIGHUP, its
own time limit): bench_node's orderly stop (the recorder's data, then SIGINT, SIGTERM, SIGKILL), then
whatever of them or their descendants is left is terminated, then killed.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_node as bn  # noqa: E402  (the relay, driver, recorder and process management)

MB = 1e6
FIRST_MINUTE = 60.0  # s: the reference sample of the growth
WARMUP = 1.0  # s of the driver's warm-up: its messages are not counted in the answered % and CPU
START_BUDGET = 300.0  # s for the processes to come up
END_BUDGET = 180.0  # s after the soak for the driver's result


class Stop(BaseException):
    """A signal (SIGTERM, SIGHUP) or this script's own time limit (SIGALRM)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class SoakFailure(Exception):
    """The soak ran and the node (or the relay) failed it."""


def _raise_stop(signum, _frame):
    raise Stop(signum)


# ============================================================================ supervision
def _descendants() -> list:
    import psutil

    try:
        return psutil.Process().children(recursive=True)
    except psutil.Error:
        return []


def _reap(run: bn.Run, known: list) -> None:
    """Terminate, then kill, whatever this run started that is still alive (its processes and any
    descendant of them), signals ignored meanwhile so that a second Ctrl-C cannot cut it short."""
    import psutil

    saved = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        procs = {}
        for p in [*known, *_descendants()]:
            procs[p.pid] = p
        for popen in run.procs.values():
            if popen.poll() is None:
                try:
                    p = psutil.Process(popen.pid)
                    procs[p.pid] = p
                    for child in p.children(recursive=True):
                        procs[child.pid] = child
                except psutil.Error:
                    pass
        alive = [p for p in procs.values() if p.is_running()]
        for end in (psutil.Process.terminate, psutil.Process.kill):
            for p in alive:
                try:
                    end(p)
                except psutil.Error:
                    pass
            _, alive = psutil.wait_procs(alive, timeout=3)
        for p in alive:
            print(f"soak: could not kill process {p.pid}", file=sys.stderr)
        for popen in run.procs.values():  # collect the exit statuses (no zombies)
            try:
                popen.wait(timeout=1)
            except Exception:  # noqa: BLE001
                pass
        for log in run.logs.values():
            log.close()
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)


# ============================================================================ the soak
def _schedule(total: float, every: float) -> list:
    times = {round(k * every, 6) for k in range(int(total / every + 1e-9) + 1)}
    return sorted(times | {FIRST_MINUTE, round(total, 6)})


def _tree_sha1(package: Path) -> str:
    """One fingerprint of the package's Python files (node.py's alone does not tell two trees apart)."""
    import hashlib

    digest = hashlib.sha1()
    for path in sorted(package.rglob("*.py")):
        digest.update(str(path.relative_to(package)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:10]


def _memory(process) -> tuple:
    """(RSS, anonymous memory) in MB. The anonymous memory, RssAnon + VmSwap of /proc/PID/status (Linux;
    NaN elsewhere), is what a leak grows; the RSS also holds file-backed pages (the libraries' code),
    which the kernel may drop under pressure and fault in again (a VM's host can take the page cache)."""
    rss = process.memory_info().rss / MB
    anon = float("nan")
    try:
        fields = dict(line.split(":", 1) for line in Path(f"/proc/{process.pid}/status").read_text().splitlines()
                      if ":" in line)
        anon = sum(int(fields.get(k, "0 kB").split()[0]) for k in ("RssAnon", "VmSwap")) * 1024 / MB
    except (OSError, ValueError):
        pass
    return rss, anon


def soak(args, report: dict) -> dict:
    """The soak; ``report`` gets the samples as they come (kept when the soak fails or is cut short)."""
    import psutil

    total = args.minutes * 60.0
    params = [f"feasible_set={args.feasible_set}", f"base_orientation={args.base_orientation}"]
    # bench_node's Run, driven as one simultaneous round for the whole soak (after a 1 s warm-up)
    run_args = SimpleNamespace(param=params, node_cmd="", targets=["relay", "node"], warmup=WARMUP,
                               seconds=total - WARMUP, rounds=1, spin_us=args.spin_us, drain=1.0, before=None)
    import comanip_ros

    package = Path(comanip_ros.__file__).parent
    report["package"] = {"path": str(package), "sha1": _tree_sha1(package)}
    print(f"comanip_ros from {package} (sha1 of its .py files {report['package']['sha1']}); "
          f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')}; "
          f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}", flush=True)
    print(f"soak: {args.minutes:g} min at {args.rate:g} Hz to the node and the relay at once; node parameters "
          f"{', '.join(params)}; RSS every {args.sample:g} s; pass: node growth after {FIRST_MINUTE:g} s "
          f"<= {args.max_growth:g} MB", flush=True)
    report.update({"args": dict(vars(args)), "samples": []})
    known = []
    with tempfile.TemporaryDirectory(prefix="soak_node_") as tmp:
        run = bn.Run(run_args, Path(tmp))
        stopped = None
        try:
            t = time.perf_counter()
            run.start()
            print(f"node, relay, recorder and driver up in {time.perf_counter() - t:.1f} s", flush=True)
            report["node_source"] = run.node_source
            known = _descendants()
            watched = {name: psutil.Process(run.procs[name].pid) for name in ("node", "relay")}
            outcome = {}

            def drive():
                try:
                    outcome["result"] = run.round(["relay", "node"], args.rate)
                except BaseException as exc:  # noqa: BLE001  (reported by the main thread)
                    outcome["error"] = exc

            since = f"since {FIRST_MINUTE:g} s"
            print("\n" + " ".join(f"{h:>11}" for h in ("t", "node RSS", "relay RSS", "node RSS", "relay RSS",
                                                        "node anon", "relay anon", "node anon", "load")))
            print(" ".join(f"{h:>11}" for h in ("", "", "", since, since, "", "", since, "1 min")))
            print(" ".join(f"{h:>11}" for h in ("s", "MB", "MB", "MB", "MB", "MB", "MB", "MB", "")), flush=True)
            t_cmd, wall_cmd = time.monotonic(), time.time_ns()
            worker = threading.Thread(target=drive, name="soak-drive", daemon=True)
            worker.start()
            ref = None
            for t_nominal in _schedule(total, args.sample):
                due = t_cmd + t_nominal
                while True:
                    _check(run, outcome, time.monotonic() - t_cmd)
                    wait = due - time.monotonic()
                    if wait <= 0:
                        break
                    time.sleep(min(wait, 0.5))
                wall = time.time_ns()
                try:
                    (node_mb, node_anon), (relay_mb, relay_anon) = _memory(watched["node"]), _memory(watched["relay"])
                except psutil.Error:
                    _check(run, outcome, time.monotonic() - t_cmd)
                    raise
                t_s = (time.monotonic() - t_cmd)
                if ref is None and t_nominal >= FIRST_MINUTE:
                    ref = (node_mb, relay_mb, node_anon)
                sample = {"t": t_s, "t_nominal": t_nominal, "wall_ns": wall, "node_mb": node_mb, "relay_mb": relay_mb,
                          "node_anon_mb": node_anon, "relay_anon_mb": relay_anon, "load": os.getloadavg()[0]}
                report["samples"].append(sample)
                delta = ([node_mb - ref[0], relay_mb - ref[1], node_anon - ref[2]] if ref is not None
                         else [None] * 3)
                cells = [f"{x:+11.3f}" if x is not None else " " * 11 for x in delta]
                print(f"{t_s:11.1f} {node_mb:11.3f} {relay_mb:11.3f} {cells[0]} {cells[1]} {node_anon:11.3f} "
                      f"{relay_anon:11.3f} {cells[2]} {sample['load']:11.2f}", flush=True)
            worker.join(timeout=END_BUDGET)
            _check(run, outcome, time.monotonic() - t_cmd, finished=True)
            if "result" not in outcome:
                raise RuntimeError(f"the driver did not report within {END_BUDGET:g} s of the soak's end")
            signal.alarm(0)
            stopped = run.stop()
        finally:
            signal.alarm(0)
            if stopped is None:
                try:
                    run.stop()
                except BaseException as exc:  # noqa: BLE001  (e.g. a second Ctrl-C: straight to killing)
                    print(f"soak: orderly stop cut short ({type(exc).__name__}: {exc}); killing", file=sys.stderr)
            _reap(run, known)
            if args.logs:
                Path(args.logs).mkdir(parents=True, exist_ok=True)
                for log in Path(tmp).glob("*.log"):
                    shutil.copy(log, Path(args.logs) / log.name)
    return _analyse(args, report, outcome["result"], stopped, wall_cmd)


def _check(run: bn.Run, outcome: dict, t: float, finished: bool = False) -> None:
    """The node and the relay must live through the soak; the driver must not fail."""
    for name in ("node", "relay"):
        code = run.procs[name].poll()
        if code is not None:
            log = (run.tmp / f"{name}.log").read_text(errors="replace")[-3000:]
            raise SoakFailure(f"the {name} exited (code {code}) at t = {t:.1f} s of the soak\n--- {name}.log\n{log}")
    if "error" in outcome:
        raise RuntimeError(f"the driver failed at t = {t:.1f} s: {outcome['error']}")
    if not finished and "result" in outcome:
        raise RuntimeError(f"the driver finished early, at t = {t:.1f} s")


def _analyse(args, report: dict, result: dict, stopped: dict, wall_cmd: int) -> dict:
    series, meta = stopped["series"], stopped["meta"]
    if series is None:
        raise RuntimeError("the recorder wrote nothing")
    stats = {target: bn.round_stats(result, target, series) for target in ("node", "relay")}
    diagnostics = bn.node_diagnostics(meta, [(stats["node"]["t_start"], stats["node"]["t_end"])])
    sources = Counter()
    for rec in meta["diagnostics"]:
        source = bn.node_status(rec, "base orientation").get("values", {}).get("source")
        if source:
            sources[source] += 1
    samples = report["samples"]
    ref = next(s for s in samples if s["t_nominal"] >= FIRST_MINUTE)
    end = samples[-1]
    after = [s for s in samples if s["t_nominal"] >= FIRST_MINUTE]
    slope = {}
    for who in ("node", "relay"):
        t = np.array([s["t"] for s in after]) / 60.0
        y = np.array([s[f"{who}_mb"] for s in after])
        slope[who] = float(np.polyfit(t, y, 1)[0]) if len(after) >= 2 else float("nan")
    # the node's evaluations between the two samples: its outputs received in that span
    _, node_recv = series[bn.TARGETS["node"]["out"]]
    evaluations = int(((node_recv >= ref["wall_ns"]) & (node_recv <= end["wall_ns"])).sum())
    growth = {who: end[f"{who}_mb"] - ref[f"{who}_mb"] for who in ("node", "relay", "node_anon", "relay_anon")}
    # the largest fall of the node's RSS between two samples: file-backed pages the kernel dropped
    falls = [(b["t"], a["node_mb"] - b["node_mb"]) for a, b in zip(samples, samples[1:])]
    fall_t, fall = max(falls, key=lambda x: x[1]) if falls else (float("nan"), 0.0)
    drive_start = (int(result["stamps"][0]) - wall_cmd) / 1e9 - WARMUP if result["stamps"] else float("nan")
    summary = {
        "node_growth_mb": growth["node"], "relay_growth_mb": growth["relay"],
        "node_anon_growth_mb": growth["node_anon"], "relay_anon_growth_mb": growth["relay_anon"],
        "node_rss_largest_fall_mb": fall, "node_rss_largest_fall_t": fall_t,
        "reference_t": ref["t"], "end_t": end["t"],
        "node_slope_mb_per_min": slope["node"], "relay_slope_mb_per_min": slope["relay"],
        "node_evaluations_in_span": evaluations,
        "node_bytes_per_evaluation": growth["node"] * MB / evaluations if evaluations else float("nan"),
        "node_answered": stats["node"]["kept"] / stats["node"]["n"],
        "relay_answered": stats["relay"]["kept"] / stats["relay"]["n"],
        "messages": stats["node"]["n"],
        "node_cpu_us": stats["node"]["cpu_us"], "relay_cpu_us": stats["relay"]["cpu_us"],
        "cpu_ratio": stats["node"]["cpu_us"] / stats["relay"]["cpu_us"],
        "node_load": stats["node"]["cpu_load"], "relay_load": stats["relay"]["cpu_load"],
        "node_p99_ms": bn.p99(stats["node"]["latency"]), "relay_p99_ms": bn.p99(stats["relay"]["latency"]),
        "achieved_rate": result["achieved_rate"], "late_intervals": result["late"],
        "interval_max_ms": result["interval_max_us"] / 1000, "driver_load": stats["node"]["driver_load"],
        "recorder_load": stats["node"]["recorder_load"], "drive_start_s": drive_start,
        "diagnostics": diagnostics, "base_sources": dict(sources),
        "exit_codes": stopped["exit_codes"], "counts": meta["counts"],
    }
    # the given criterion (RSS), and the anonymous memory's growth likewise: a leak the kernel's dropping
    # of file-backed pages hides from the RSS still fails
    summary["passed"] = growth["node"] <= args.max_growth and not growth["node_anon"] > args.max_growth
    report["summary"] = summary
    _print_summary(args, summary)
    return report


def _print_summary(args, s: dict) -> None:
    print(f"\n(the driver began {s['drive_start_s']:.2f} s after t = 0; it published {s['messages']} measured "
          f"messages to each target at {s['achieved_rate']:.1f} Hz, {s['late_intervals']} late intervals, max "
          f"{s['interval_max_ms']:.1f} ms; driver load {s['driver_load']:.0f} %, recorder {s['recorder_load']:.0f} %"
          f" of a core)")
    print(f"RSS growth after the first minute (t = {s['reference_t']:.1f} s -> {s['end_t']:.1f} s): "
          f"node {s['node_growth_mb']:+.3f} MB ({s['node_slope_mb_per_min']:+.3f} MB/min fitted; "
          f"{s['node_bytes_per_evaluation']:+.1f} B per evaluation over {s['node_evaluations_in_span']} "
          f"evaluations), relay {s['relay_growth_mb']:+.3f} MB ({s['relay_slope_mb_per_min']:+.3f} MB/min); "
          f"anonymous memory: node {s['node_anon_growth_mb']:+.3f} MB, relay {s['relay_anon_growth_mb']:+.3f} MB")
    print(f"answered: node {100 * s['node_answered']:.2f} % (~/radii), relay {100 * s['relay_answered']:.2f} %; "
          f"latency p99 node {s['node_p99_ms']:.2f} ms, relay {s['relay_p99_ms']:.2f} ms")
    print(f"CPU per message: node {s['node_cpu_us']:.0f} us, relay {s['relay_cpu_us']:.0f} us, node / relay = "
          f"{s['cpu_ratio']:.2f} (load {s['node_load']:.0f} % and {s['relay_load']:.0f} % of a core)")
    d = s["diagnostics"]
    print(f"node /diagnostics: evaluation mean {d['eval_mean_us']:.0f} us, evaluations {d['eval_rate']:.0f} Hz of "
          f"joint_states {d['js_rate']:.0f} Hz, {d['rejected']} rejected; base orientation source "
          f"{s['base_sources'] or '(none reported)'}")
    print(f"exit codes after SIGINT: {s['exit_codes']}")
    if s["node_rss_largest_fall_mb"] > 1.0:
        print(f"WARNING: the node's RSS fell {s['node_rss_largest_fall_mb']:.1f} MB before t = "
              f"{s['node_rss_largest_fall_t']:.0f} s: the kernel dropped file-backed pages, and may fault them in "
              f"again; the anonymous memory is the measure of a leak then")
    if s["node_answered"] < 0.9:
        print(f"WARNING: the node answered {100 * s['node_answered']:.0f} % of the messages (a busy machine, or "
              f"a node slower than {args.rate:g} Hz): a leak per evaluation grows it that much less than at the "
              f"full rate; see the B per evaluation above")


# ============================================================================ main
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="length of the soak (default 10)")
    parser.add_argument("--rate", type=float, default=1000.0, help="joint_states rate, Hz (default 1000)")
    parser.add_argument("--feasible-set", choices=("none", "torque"), default="none",
                        help="the node's feasible_set parameter (default none)")
    parser.add_argument("--base-orientation", choices=("contacts", "auto"), default="contacts",
                        help="the node's base_orientation: contacts (default; the path that leaked) or auto (the "
                             "driver's odometry)")
    parser.add_argument("--sample", type=float, default=10.0, help="s between RSS samples (default 10)")
    parser.add_argument("--max-growth", type=float, default=1.0, help="MB the node may grow after its first minute")
    parser.add_argument("--spin-us", type=float, default=50.0,
                        help="the driver's busy wait before each publish, us (bench_node's default is 200: kept "
                             "shorter here to leave the 2 cores to the targets)")
    parser.add_argument("--json", help="write the samples and the summary here")
    parser.add_argument("--logs", help="copy the processes' logs (stderr) into this folder")
    args = parser.parse_args(argv)
    if args.minutes * 60.0 < FIRST_MINUTE + args.sample:
        parser.error(f"--minutes must leave at least one sample after the first minute ({args.minutes:g} min)")
    if not (args.sample > 0 and args.rate > 0):
        parser.error("--sample and --rate must be positive")
    if not bn.ros_environment():
        return 2

    for s in (signal.SIGTERM, signal.SIGHUP, signal.SIGALRM):
        signal.signal(s, _raise_stop)
    budget = START_BUDGET + args.minutes * 60.0 + END_BUDGET
    signal.alarm(int(budget) + 1)  # the whole run's time limit (stopping has its own bounds)
    report = {}
    try:
        soak(args, report)
        code = 0 if report["summary"]["passed"] else 1
        s = report["summary"]
        if code:
            print(f"FAIL: the node grew after its first minute (t = {s['reference_t']:.0f} s -> {s['end_t']:.0f} s): "
                  f"RSS {s['node_growth_mb']:+.3f} MB, anonymous memory {s['node_anon_growth_mb']:+.3f} MB; limit "
                  f"{args.max_growth:g} MB (the relay: RSS {s['relay_growth_mb']:+.3f} MB)")
        else:
            print(f"PASS: the node grew after its first minute (t = {s['reference_t']:.0f} s -> {s['end_t']:.0f} s): "
                  f"RSS {s['node_growth_mb']:+.3f} MB, anonymous memory {s['node_anon_growth_mb']:+.3f} MB; limit "
                  f"{args.max_growth:g} MB")
    except SoakFailure as exc:
        print(f"FAIL: {exc}")
        code = 1
    except KeyboardInterrupt:
        print("ABORTED: interrupted (SIGINT); every process stopped", file=sys.stderr)
        code = 128 + signal.SIGINT
    except Stop as exc:
        if exc.signum == signal.SIGALRM:
            print(f"ERROR: the soak took longer than its {budget:.0f} s limit; every process stopped", file=sys.stderr)
            code = 2
        else:
            print(f"ABORTED: {exc}; every process stopped", file=sys.stderr)
            code = 128 + exc.signum
    except RuntimeError as exc:
        print(f"ERROR: {exc}", file=sys.stderr)
        code = 2
    finally:
        signal.alarm(0)
    if args.json and report:
        report["exit_code"] = code
        Path(args.json).write_text(json.dumps(bn.jsonable(report), indent=1))
    return code


if __name__ == "__main__":
    sys.exit(main())
