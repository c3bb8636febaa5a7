"""Does ``comanip_node`` keep up with 1 kHz Talos joint_states? Measured against a bare rclpy relay.

A benchmark, not a test: it runs the real node on a real ROS 2 runtime and prints numbers. Run::

    source <a ROS 2 Jazzy environment>/setup.bash   # rclpy 7.1.3, CycloneDDS on loopback
    export ROS_DOMAIN_ID=42 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST    # a private domain
    python benchmarks/bench_node.py                  # 1 kHz, 20 s measured per target (2 rounds of 10 s)
    python benchmarks/bench_node.py --rate 1000 500 --lean --breakdown --json out.json
    python benchmarks/bench_node.py --breakdown-only # only where the time goes (about 40 s)
    # another version of the package, e.g. a commit, while the checkout changes under you:
    git archive <commit> comanip_ros | tar -x -C /tmp/tree && PYTHONPATH=/tmp/tree:$PYTHONPATH python benchmarks/bench_node.py

``--rounds 4`` gives steadier ratios on a busy machine; ``--logs DIR`` keeps the processes' stderr.
``--before DIR`` also drives, as the target ``before`` in its own turns of the same run, the node of
another source tree (a folder holding a ``comanip_ros``, e.g. ``git worktree add /tmp/before <commit>``;
its ``comanip_ros`` first on that process's PYTHONPATH, namespace ``/bench_before``), and prints the
node's figures as ratios to it.
A run warns when another process publishes on its topics (a leftover run in the same domain).

Processes (each its own interpreter, so that CPU is attributed by process):

- the node: ``comanip_ros.ros.node.main()`` in a fresh interpreter (``--node-cmd`` to run another
  command, e.g. the colcon-installed ``comanip_node``), run from a scratch directory so that it
  imports the same ``comanip_ros`` as this script (put another tree first on ``PYTHONPATH`` to
  measure that one; the node.py it ran, with its sha1, is printed). Parameters: config/talos.yaml
  (written to a temporary YAML), but the two feet as ``surface`` contacts with ``bool`` sources on
  two std_msgs/Bool topics and ``odometry_topic`` set, in namespace ``/bench_node``;
- the relay: ``bench_node.py --relay``, a bare rclpy node spun by ``rclpy.spin``: JointState in, a
  Vector3Stamped (header stamp copied) and a Float64 out, with the node's QoS, in ``/bench_relay``;
- with ``--lean``, the lean prototype: ``bench_node.py --lean-node``, :class:`LeanNode` (the
  breakdown's recommendations put together: raw inputs in one wait set, the project's CDR readers,
  the pipeline, struct-packed outputs published as bytes, timers in the same loop), ``/bench_lean``;
- the driver: ``bench_node.py --driver``: the 32 movable joints of talos_reduced, half-sitting plus
  a 0.02 rad, 0.5 Hz sinusoid (positions and velocities), each message stamped with a unique
  wall-clock time (ns), at ``--rate`` on a schedule that does not drift (``time.sleep`` until
  ``--spin-us`` before the due time, then a busy wait on ``perf_counter``); the two Bool contacts
  and a nav_msgs/Odometry at 200 Hz. It reads every process's CPU times (``psutil``) when the
  measured window opens and closes, and reports the rate it achieved and its late intervals;
- the recorder: ``bench_node.py --recorder``: takes the node's ``~/radii``, the relay's and the
  prototype's outputs raw in a lean loop (one wait set, every ready message taken at once) and
  stores (stamp, receive time); it also keeps the node's ``/diagnostics``. Latency = receive time -
  stamp, both ``CLOCK_REALTIME`` of this machine (rmw_cyclonedds's ``received_timestamp`` is the
  take time, so it does not help). It is kept light to steal little of the two cores; what it
  adds, it adds to every target alike.

QoS as the node's: publishers BEST_EFFORT depth 50 (the node subscribes BEST_EFFORT depth 50), the
outputs RELIABLE depth 10, taken by a RELIABLE reader.

**How the targets are driven: one after the other, interleaved, in the same run** (``--mode
interleaved``, the default). Each round drives one target alone, and the rounds go ABBA (relay,
node, node, relay, ...), ``--rounds`` per target and rate, each with its own warm-up; the targets
not driven get no traffic and sit idle. Driving all at once from one driver (``--mode
simultaneous``, there for comparison) would measure each under the others' load: on 2 cores, a
node that needs a whole core at 1 kHz takes the CPU from the relay, from DDS's threads and from the
recorder, so the relay's figures would no longer say what rclpy itself costs, and the ratio would
mix the two. Interleaving short rounds instead lets the slow drifts of this machine's load (other
developers run their tests on the same 2 cores) hit every target alike. Only ratios within one run
count; the absolute numbers move from run to run.

Reported per target and rate: the fraction of measured joint_states messages whose output arrived,
publish -> output latency p50/p90/p99/max (ms, over the messages that got one), the CPU time of the
target's process per published message (us; "main" is its main thread, the rest are DDS's and
rclpy's threads), its CPU load (% of one core), p99 and CPU ratios to the relay, per-round figures,
the driver's achieved rate, and the node's own /diagnostics (evaluation mean time, rates, rejections).

``--breakdown`` then measures in this process where a joint_states message's time goes
(benchmarks/node_breakdown.py says what it measures).

The code: this file is the command line, the orchestration of the processes and the rounds, and the
figures; node_roles.py the processes' roles (relay, lean process, recorder, driver); node_breakdown.py
the breakdown and the lean prototype. The node's process, its parameter file and the Talos stream
are the node tests' harness (``test/harness/``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.append(str(Path(__file__).resolve().parents[1] / "test"))  # the node harness (test/harness/)
from harness.process import ChildProcess, NodeProcess, write_params  # noqa: E402
from harness.talos import talos_parameters  # noqa: E402
from node_roles import (BEFORE_NS, NODE_NS, SCRIPT, SIDE_RATE, TARGETS, _sha1, _start_recorder, _stop_recorder,  # noqa: E402
                        run_driver, run_lean, run_recorder, run_relay)


def run_breakdown(args) -> list:
    """The breakdown (node_breakdown.py), imported only when asked for."""
    from node_breakdown import run_breakdown as breakdown

    return breakdown(args)


# ============================================================================ the orchestration
class Run:
    """The processes of one benchmark run."""

    def __init__(self, args, tmp: Path):
        self.args, self.tmp = args, tmp
        self.procs = {}  # name: Popen
        self.logs = {}  # name: the log's file object
        self.children = {}  # name: the harness's ChildProcess (all but the recorder)

    def _keep(self, name: str, child: ChildProcess) -> subprocess.Popen:
        self.children[name] = child
        self.logs[name] = child.log
        self.procs[name] = child.process
        return child.process

    def _popen(self, name: str, cmd: list, **kwargs) -> subprocess.Popen:
        # cwd: not the checkout, whose comanip_ros would shadow the one this process imports; the
        # environment as it is, and in this process's group (Ctrl-C here reaches it too)
        return self._keep(name, ChildProcess(cmd, self.tmp / f"{name}.log", cwd=self.tmp, unbuffered=False,
                                             own_session=False, **kwargs))

    def start(self):
        params = write_params(talos_parameters(self.args.param), self.tmp, "talos_bench.yaml")
        node_cmd = shlex.split(self.args.node_cmd) if self.args.node_cmd else [
            sys.executable, "-c", "import sys, hashlib, comanip_ros.ros.node as m; "
            "print('BENCH node.py', m.__file__, hashlib.sha1(open(m.__file__, 'rb').read()).hexdigest()[:10], "
            "file=sys.stderr, flush=True); sys.exit(m.main())"]
        self._keep("node", NodeProcess(params, command=node_cmd, namespace=NODE_NS, directory=self.tmp,
                                       log_name="node.log", cwd=self.tmp, unbuffered=False, own_session=False))
        if self.args.before:
            tree = os.path.realpath(self.args.before)
            path = [tree] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])
            self._keep("before", NodeProcess(params, command=node_cmd, namespace=BEFORE_NS, directory=self.tmp,
                                             log_name="before.log", cwd=self.tmp, unbuffered=False, own_session=False,
                                             env={"PYTHONPATH": os.pathsep.join(path)}))
        self._popen("relay", [sys.executable, SCRIPT, "--relay"])
        if "lean" in self.args.targets:
            self._popen("lean", [sys.executable, SCRIPT, "--lean-node"])
        self.record_out = str(self.tmp / "recorded")
        rec = _start_recorder(self.record_out, [f"geometry_msgs/msg/Vector3Stamped:{TARGETS[t]['out']}"
                                                for t in self.args.targets], diagnostics=True)
        self.procs["recorder"] = rec
        publishers = json.loads(self._expect(rec, "READY", "recorder (waiting for the targets' outputs)") or "{}")
        for topic, count in publishers.items():
            if count != 1:
                print(f"WARNING: {count} publishers on {topic}: another run (or a leftover process) in "
                      f"ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID')}? The figures would be wrong.", flush=True)
        driver = self._popen("driver", [sys.executable, SCRIPT, "--driver"],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self._expect(driver, "READY", "driver")
        self.pids = {name: p.pid for name, p in self.procs.items()}
        self.node_source = next((line.split(" ", 1)[1].strip() for line in
                                 (self.tmp / "node.log").read_text().splitlines() if line.startswith("BENCH node.py")),
                                "(given by --node-cmd)")
        print(f"node process runs {self.node_source}", flush=True)
        if self.args.before:
            self.before_source = next((line.split(" ", 1)[1].strip() for line in
                                       (self.tmp / "before.log").read_text().splitlines()
                                       if line.startswith("BENCH node.py")), "(given by --node-cmd)")
            print(f"before process runs {self.before_source}", flush=True)
            if f" {os.path.realpath(self.args.before)}/" not in self.before_source:
                self.stop()
                raise RuntimeError(f"the before node ran {self.before_source}, not {self.args.before}'s")

    def _expect(self, proc, word: str, what: str) -> str:
        line = proc.stdout.readline()
        if line.split(" ", 1)[0].strip() != word:
            self.stop()
            logs = "".join(f"\n--- {n}.log\n" + (self.tmp / f"{n}.log").read_text()[-3000:] for n in self.logs)
            raise RuntimeError(f"{what} did not start (exit {proc.poll()}){logs}")
        return line.split(" ", 1)[1] if " " in line.strip() else ""

    def round(self, targets: list, rate: float) -> dict:
        a = self.args
        driver = self.procs["driver"]
        driver.stdin.write(json.dumps({"op": "round", "targets": targets, "rate": rate, "warmup": a.warmup,
                                       "seconds": a.seconds / a.rounds, "spin_us": a.spin_us,
                                       "pids": self.pids}) + "\n")
        driver.stdin.flush()
        line = driver.stdout.readline()
        if not line:
            raise RuntimeError("the driver ended: " + (self.tmp / "driver.log").read_text()[-3000:])
        time.sleep(a.drain)  # outputs still in flight
        return json.loads(line)

    def stop(self) -> dict:
        series = meta = None
        rec = self.procs.get("recorder")
        if rec is not None and rec.poll() is None:
            try:
                series, meta = _stop_recorder(rec, self.record_out)
            except Exception as exc:  # noqa: BLE001
                print(f"recorder: {exc}", file=sys.stderr)
            if rec.poll() is None:
                rec.kill()
        driver = self.procs.get("driver")
        if driver is not None and driver.poll() is None:
            driver.stdin.write(json.dumps({"op": "quit"}) + "\n")
            driver.stdin.flush()
        # SIGINT, then SIGTERM after 10 s, then SIGKILL after 5 more (the recorder is stopped already)
        codes = {name: child.end(timeout=10.0, term_timeout=5.0) for name, child in self.children.items()}
        for log in self.logs.values():
            log.close()
        return {"series": series, "meta": meta, "exit_codes": codes}


def _percentiles(latency_ms: np.ndarray) -> dict:
    if latency_ms.size == 0:
        return {k: float("nan") for k in ("p50", "p90", "p99", "max")}
    p50, p90, p99 = np.percentile(latency_ms, [50, 90, 99])
    return {"p50": p50, "p90": p90, "p99": p99, "max": float(latency_ms.max())}


def round_stats(result: dict, target: str, series: dict) -> dict:
    stamps = np.asarray(result["stamps"], dtype=np.int64)
    rec_stamps, rec_times = series[TARGETS[target]["out"]]
    order = np.argsort(rec_stamps, kind="stable")
    rec_stamps, rec_times = rec_stamps[order], rec_times[order]
    idx = np.searchsorted(rec_stamps, stamps)
    idx[idx >= rec_stamps.size] = 0
    hit = rec_stamps[idx] == stamps if rec_stamps.size else np.zeros(stamps.size, dtype=bool)
    latency = (rec_times[idx[hit]] - stamps[hit]) * 1e-6
    n = stamps.size
    c0, c1 = result["cpu0"][target], result["cpu1"][target]
    window = result["window"]
    cpu = {k: (c1[k] - c0[k]) for k in ("total", "main")}
    other = {name: (result["cpu1"][name]["total"] - result["cpu0"][name]["total"]) / window * 100
             for name in ("driver", "recorder")}
    return {"n": n, "kept": int(hit.sum()), "latency": latency, "window": window,
            "cpu_us": cpu["total"] / n * 1e6, "cpu_main_us": cpu["main"] / n * 1e6,
            "cpu_load": cpu["total"] / window * 100, "rate": result["achieved_rate"], "late": result["late"],
            "interval_max_us": result["interval_max_us"], "driver_load": other["driver"],
            "recorder_load": other["recorder"], "t_start": stamps[0], "t_end": stamps[-1]}


def _summarise(rounds: list) -> dict:
    latency = np.concatenate([r["latency"] for r in rounds])
    n, kept = sum(r["n"] for r in rounds), sum(r["kept"] for r in rounds)
    out = {"n": n, "kept": kept, "fraction": kept / n, **_percentiles(latency)}
    for key in ("cpu_us", "cpu_main_us", "cpu_load", "rate", "driver_load", "recorder_load"):
        out[key] = statistics.fmean(r[key] for r in rounds)
    out["late"] = sum(r["late"] for r in rounds)
    out["rounds"] = rounds
    return out


def ros_environment() -> bool:
    """Whether rclpy and psutil are there (said on stderr when not); a private ROS_DOMAIN_ID (42 when
    none is set, said) and discovery on this host only, for every process started from here."""
    try:
        for module in ("psutil", "rclpy"):  # only their presence: the processes import them
            importlib.import_module(module)
    except ImportError as exc:
        print(f"needs a ROS 2 runtime and psutil ({exc}): source a ROS 2 Jazzy environment", file=sys.stderr)
        return False
    if "ROS_DOMAIN_ID" not in os.environ:
        os.environ["ROS_DOMAIN_ID"] = "42"
        print("ROS_DOMAIN_ID not set: using 42 (export a private one)", file=sys.stderr)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return True


def node_status(rec: dict, task: str, target: str = "node") -> dict:
    """The status ``task`` of a recorded /diagnostics message: named ``<node>: <task>``, the node's
    name with its namespace (``bench_node/comanip: evaluation``), as ROS 2's diagnostic_updater does;
    ``target`` the node's (``node`` or ``before``, each its own namespace)."""
    ns = (BEFORE_NS if target == "before" else NODE_NS).strip("/")
    return next((status for name, status in rec["status"].items()
                 if name.endswith(f"comanip: {task}") and ns in name), {})


def node_diagnostics(meta: dict, windows: list, target: str = "node") -> dict:
    """The node's /diagnostics published inside its measured windows (ns of the wall clock)."""
    ev_mean, ev_rate, js_rate, rejected = [], [], [], 0
    for rec in meta["diagnostics"]:
        if not any(a + 1.5e9 <= rec["t"] <= b for a, b in windows):  # skip the window straddling the start
            continue
        ev = node_status(rec, "evaluation", target).get("values", {})
        js = node_status(rec, "joint_states", target).get("values", {})
        if "mean time (us)" in ev:
            ev_mean.append(float(ev["mean time (us)"]))
        if "rate (Hz)" in ev:
            ev_rate.append(float(ev["rate (Hz)"]))
        if "rate (Hz)" in js:
            js_rate.append(float(js["rate (Hz)"]))
        rejected += int(js.get("rejected in window", 0) or 0)
    mean = lambda x: statistics.fmean(x) if x else float("nan")  # noqa: E731
    return {"eval_mean_us": mean(ev_mean), "eval_rate": mean(ev_rate), "js_rate": mean(js_rate),
            "rejected": rejected, "windows": len(ev_mean)}


def run_benchmark(args) -> dict:
    import comanip_ros

    node_src = Path(comanip_ros.__file__).parent / "ros" / "node.py"
    print(f"comanip_ros from {Path(comanip_ros.__file__).parent} (node.py sha1 {_sha1(node_src)}); "
          f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')}; {os.cpu_count()} cores; "
          f"load average {os.getloadavg()[0]:.2f}", flush=True)
    with tempfile.TemporaryDirectory(prefix="bench_node_") as tmp:
        run = Run(args, Path(tmp))
        results = {}
        try:
            t = time.perf_counter()
            run.start()
            print(f"node, relay, recorder and driver up in {time.perf_counter() - t:.1f} s", flush=True)
            raw = []
            for rate in args.rate:
                for r in range(args.rounds):
                    order = args.targets if r % 2 == 0 else args.targets[::-1]  # ABBA
                    schedule = [order] if args.mode == "simultaneous" else [[t] for t in order]
                    for targets in schedule:
                        result = run.round(targets, rate)
                        raw.append((rate, targets, result))
                        print(f"  {rate:g} Hz round {r + 1}/{args.rounds} {'+'.join(targets)}: published "
                              f"{result['achieved_rate']:.1f} Hz, {result['late']} late intervals (max "
                              f"{result['interval_max_us'] / 1000:.1f} ms; CPU probe {result['snapshot_us']:.0f} us), "
                              f"load {os.getloadavg()[0]:.2f}", flush=True)
        finally:
            stopped = run.stop()
            if args.logs:  # the processes' stderr (the node's log included)
                import shutil

                Path(args.logs).mkdir(parents=True, exist_ok=True)
                for log in Path(tmp).glob("*.log"):
                    shutil.copy(log, Path(args.logs) / log.name)
        series, meta = stopped["series"], stopped["meta"]
        if series is None:
            raise RuntimeError("no recording")
        for rate in args.rate:
            per = {}
            for target in args.targets:
                rounds = [round_stats(res, target, series) for rt, targets, res in raw
                          if rt == rate and target in targets]
                per[target] = _summarise(rounds)
            for node in ("node", "before"):
                if node in per:
                    windows = [(r["t_start"], r["t_end"]) for r in per[node]["rounds"]]
                    per[node]["diagnostics"] = node_diagnostics(meta, windows, node)
            results[rate] = per
        results["exit_codes"] = stopped["exit_codes"]
        results["counts"] = meta["counts"]
    _print_results(args, results)
    return results


def p99(latency: np.ndarray) -> float:
    return float(np.percentile(latency, 99)) if latency.size else float("nan")


def _print_results(args, results: dict) -> None:
    print(f"\nmode {args.mode}; {args.rounds} round(s) per target, {args.seconds / args.rounds:g} s measured each "
          f"(+{args.warmup:g} s warm-up); Talos 32 joints, contacts + odometry at {SIDE_RATE:g} Hz")
    head = (f"{'rate':>6} {'target':>6} {'published':>10} {'kept':>8} {'p50':>7} {'p90':>7} {'p99':>7} {'max':>7} "
            f"{'CPU/msg':>8} {'main':>7} {'load':>6}")
    print(head + "\n" + f"{'Hz':>6} {'':>6} {'Hz':>10} {'%':>8} {'ms':>7} {'ms':>7} {'ms':>7} {'ms':>7} "
          f"{'us':>8} {'us':>7} {'%core':>6}")
    for rate in args.rate:
        per = results[rate]
        for target in args.targets:
            s = per[target]
            print(f"{rate:6g} {target:>6} {s['rate']:10.1f} {100 * s['fraction']:8.2f} {s['p50']:7.2f} "
                  f"{s['p90']:7.2f} {s['p99']:7.2f} {s['max']:7.1f} {s['cpu_us']:8.0f} {s['cpu_main_us']:7.0f} "
                  f"{s['cpu_load']:6.0f}")
        relay = per.get("relay")
        for target in args.targets:
            s = per[target]
            rounds = ", ".join(f"{100 * r['kept'] / r['n']:.1f} % {p99(r['latency']):.2f} ms" for r in s["rounds"])
            ratio = ""
            if relay is not None and target != "relay":
                per_round = statistics.median(p99(r["latency"]) for r in s["rounds"]) / statistics.median(
                    p99(r["latency"]) for r in relay["rounds"])
                ratio = (f"p99 / relay p99 = {s['p99'] / relay['p99']:.2f} (medians of the rounds' p99: "
                         f"{per_round:.2f}), CPU/msg / relay = {s['cpu_us'] / relay['cpu_us']:.2f}; ")
            print(f"{'':6} {target:>6}: {ratio}rounds (kept, p99): {rounds}; driver load {s['driver_load']:.0f} %, "
                  f"recorder load {s['recorder_load']:.0f} %, {s['late']} late publish intervals")
        for node in ("node", "before"):
            d = per.get(node, {}).get("diagnostics")
            if d:
                print(f"{'':6} {node} /diagnostics: evaluation mean {d['eval_mean_us']:.0f} us, evaluations "
                      f"{d['eval_rate']:.0f} Hz of joint_states {d['js_rate']:.0f} Hz, {d['rejected']} rejected "
                      f"({d['windows']} windows)")
        if "before" in per:
            n, b = per["node"], per["before"]
            med = lambda s, f: statistics.median(f(r) for r in s["rounds"])  # noqa: E731
            dn, db = n.get("diagnostics", {}), b.get("diagnostics", {})
            print(f"{'':6} node / before: answered {n['fraction'] / b['fraction']:.3f}, p99 {n['p99'] / b['p99']:.2f} "
                  f"(medians of the rounds' p99: {med(n, lambda r: p99(r['latency'])) / med(b, lambda r: p99(r['latency'])):.2f}), "
                  f"CPU/msg {n['cpu_us'] / b['cpu_us']:.3f} (medians of the rounds': "
                  f"{med(n, lambda r: r['cpu_us']) / med(b, lambda r: r['cpu_us']):.3f}), evaluation mean "
                  f"{dn.get('eval_mean_us', float('nan')) / db.get('eval_mean_us', float('nan')):.3f}")
    print(f"exit codes after SIGINT: {results['exit_codes']}")


# ============================================================================ main
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rate", type=float, nargs="+", default=[1000.0], help="joint_states rates, Hz")
    parser.add_argument("--seconds", type=float, default=20.0, help="measured seconds per target and rate")
    parser.add_argument("--rounds", type=int, default=2, help="rounds per target and rate (the seconds split)")
    parser.add_argument("--warmup", type=float, default=2.0, help="s of warm-up before each round")
    parser.add_argument("--drain", type=float, default=0.5, help="s after each round for outputs in flight")
    parser.add_argument("--mode", choices=("interleaved", "simultaneous"), default="interleaved")
    parser.add_argument("--lean", action="store_true",
                        help="also drive the lean prototype (the breakdown's LeanNode) in a process of its own")
    parser.add_argument("--spin-us", type=float, default=200.0, help="busy-wait this long before each publish")
    parser.add_argument("--node-cmd", default="", help="command of the node (default: comanip_ros.ros.node.main() in "
                                                     "this interpreter)")
    parser.add_argument("--breakdown", action="store_true", help="also measure where the node's time goes")
    parser.add_argument("--breakdown-only", action="store_true")
    parser.add_argument("--breakdown-passes", type=int, default=4, help="interleaved passes per executor variant")
    parser.add_argument("--breakdown-pass", type=float, default=0.5, help="s of one pass")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="another parameter of the node (repeatable), e.g. feasible_set=torque")
    parser.add_argument("--before", metavar="DIR", help="also drive the node of this source tree (target 'before')")
    parser.add_argument("--json", help="write the results here")
    parser.add_argument("--logs", help="copy the processes' logs (stderr) into this folder")
    # internal roles
    parser.add_argument("--relay", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--lean-node", dest="lean_node", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--driver", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--recorder", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    parser.add_argument("--record", action="append", default=[], help=argparse.SUPPRESS)
    parser.add_argument("--sink", action="append", default=[], help=argparse.SUPPRESS)
    parser.add_argument("--diagnostics", action="store_true", help=argparse.SUPPRESS)
    args, ros_args = parser.parse_known_args(argv)
    args.targets = ["relay", "node"] + (["before"] if args.before else []) + (["lean"] if args.lean else [])
    if args.relay:
        return run_relay(ros_args)
    if args.lean_node:
        return run_lean()
    if args.driver:
        return run_driver()
    if args.recorder:
        return run_recorder(args.out, args.record, args.sink, args.diagnostics)
    if not ros_environment():
        return 2
    results = {}
    if not args.breakdown_only:
        results = run_benchmark(args)
    if args.breakdown or args.breakdown_only:
        results["breakdown"] = run_breakdown(args)
    if args.json:
        Path(args.json).write_text(json.dumps(jsonable(results), indent=1))
    return 0


def jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items() if k != "latency"}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


if __name__ == "__main__":
    sys.exit(main())
