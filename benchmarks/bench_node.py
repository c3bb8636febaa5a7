"""Does ``comanip_node`` keep up with 1 kHz Talos joint_states? Measured against a bare rclpy relay.

A benchmark, not a test: it runs the real node on a real ROS 2 runtime and prints numbers. Run::

    source ../shared/ros2-jazzy/activate.sh          # rclpy 7.1.3, CycloneDDS on loopback
    export ROS_DOMAIN_ID=42 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST    # a private domain
    python benchmarks/bench_node.py                  # 1 kHz, 20 s measured per target (2 rounds of 10 s)
    python benchmarks/bench_node.py --rate 1000 500 --lean --breakdown --json out.json
    python benchmarks/bench_node.py --breakdown-only # only where the time goes (about 40 s)
    # another version of the package, e.g. a commit, while the checkout changes under you:
    git archive <commit> comanip_ros | tar -x -C /tmp/tree && PYTHONPATH=/tmp/tree:$PYTHONPATH python benchmarks/bench_node.py

``--rounds 4`` gives steadier ratios on a busy machine; ``--logs DIR`` keeps the processes' stderr.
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

``--breakdown`` then measures in this process, under the same runtime and with the project's real
classes, where a joint_states message's time goes, in us per call and per joint_states message
(calls per message: the contacts and odometry are 3 x 200 Hz, markers 30 Hz, diagnostics 1 Hz):
deserialising a 32-joint JointState (``take_message`` with and without ``raw=True``,
``deserialize_message``, the project's ``JointStateDecoder``), the pipeline per message (with and
without building the output messages), building, serialising and publishing the four outputs
(message objects vs ``Publisher.publish(bytes)`` of struct-packed CDR, checked byte for byte, to a
matched reader in another process), markers and diagnostics, the executor per callback
(``SingleThreadedExecutor`` on nodes shaped like the relay and like the comanip node as node.py
builds it: as it is, fixed, without the default QoS-event handlers, without parameter services;
``MultiThreadedExecutor``; a lean loop with one wait set made once), each measured as rclpy.spin
meets a stream (a thread of this process publishes at the rate; main-thread CPU per callback), and
the relay, the node and the lean prototype end to end in this process. It also prints what rclpy
offers (``Publisher.publish`` of bytes, ``rclpy.experimental`` / ``EventsExecutor``), read from its
source. Tight-loop figures (pipeline, messages) are warm-cache; in the live loop, woken once per
message, the same work costs more (compare the end-to-end rows).
"""

from __future__ import annotations

import argparse
import array
import contextlib
import json
import importlib
import math
import os
import shlex
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Optional

import numpy as np

NODE_NS, RELAY_NS, LEAN_NS = "/bench_node", "/bench_relay", "/bench_lean"
TARGETS = {
    "node": {"joint_states": f"{NODE_NS}/joint_states", "left": f"{NODE_NS}/left_contact",
             "right": f"{NODE_NS}/right_contact", "odom": f"{NODE_NS}/odom", "out": f"{NODE_NS}/comanip/radii"},
    "relay": {"joint_states": f"{RELAY_NS}/joint_states", "left": f"{RELAY_NS}/left_contact",
              "right": f"{RELAY_NS}/right_contact", "odom": f"{RELAY_NS}/odom", "out": f"{RELAY_NS}/relay/vector"},
    "lean": {"joint_states": f"{LEAN_NS}/joint_states", "left": f"{LEAN_NS}/left_contact",
             "right": f"{LEAN_NS}/right_contact", "odom": f"{LEAN_NS}/odom", "out": f"{LEAN_NS}/radii"},
}
SIDE_RATE = 200.0  # Hz of the Bool contacts and the odometry
TALOS_URDF = "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf"
_STAMP = struct.Struct("<iI")  # CDR: 4-byte encapsulation, then header.stamp (sec, nanosec)


def _qos():
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    sensor = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
    output = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
    record = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    return sensor, output, record


def _msg_class(name: str):
    import importlib

    package, _, cls = name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), cls)


def _write_node_params(path: Path, extra: Optional[list] = None) -> None:
    """config/talos.yaml, with Bool contacts and odometry (topics relative: in the node's namespace);
    ``extra``: more ``name=value`` parameters (``--param``, e.g. ``feasible_set=torque``)."""
    lines = "".join(f"    {name}: {value}\n" for name, _, value in (p.partition("=") for p in extra or ()))
    path.write_text(f"""/**:
  ros__parameters:
    urdf_path: {TALOS_URDF}
    floating_base: true
    weighting: torque_limits
    joint_states_topics: [joint_states]
    contacts: [left_sole_link, right_sole_link]
    contact:
      left_sole_link: {{kind: surface, source: bool, topic: left_contact}}
      right_sole_link: {{kind: surface, source: bool, topic: right_contact}}
    base_orientation: auto
    odometry_topic: odom
    marker_scale: 0.002
    area_warn: 2500.0
    area_error: 1000.0
{lines}""")


# ============================================================================ the relay
class Relay:
    """The relay's subscription, publishers and callback on ``node`` (the benchmark's relay process
    and the breakdown's in-process copy are the same code)."""

    def __init__(self, node, vector_topic: str = "~/vector", value_topic: str = "~/value",
                 input_topic: str = "joint_states"):
        from geometry_msgs.msg import Vector3Stamped
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        sensor, output, _ = _qos()
        self.node, self.count = node, 0
        pub_vector = node.create_publisher(Vector3Stamped, vector_topic, output)
        pub_value = node.create_publisher(Float64, value_topic, output)

        def on_joint_state(msg):
            out = Vector3Stamped()
            out.header.stamp = msg.header.stamp
            out.header.frame_id = "base_link"
            p = msg.position
            out.vector.x, out.vector.y, out.vector.z = p[0], p[1], p[2]
            pub_vector.publish(out)
            pub_value.publish(Float64(data=p[3]))
            self.count += 1

        node.create_subscription(JointState, input_topic, on_joint_state, sensor)


def run_relay(ros_args: list) -> int:
    """A bare rclpy relay: JointState in; a Vector3Stamped (stamp copied) and a Float64 out."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=["relay", *ros_args])
    node = rclpy.create_node("relay", namespace=RELAY_NS)
    Relay(node)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_lean() -> int:
    """The breakdown's lean prototype (:class:`LeanNode`) as a process, in ``/bench_lean``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rosbags.typesys import Stores, get_typestore

    from comanip_ros.conversion.cdr import JointStateDecoder, ValueDecoder
    from comanip_ros.conversion.messages import MessageTypes

    rclpy.init(args=["lean"])
    node = rclpy.create_node("lean", namespace=LEAN_NS, start_parameter_services=False)
    store = get_typestore(Stores.ROS2_JAZZY)
    lean = LeanNode(node, LEAN_NS, MessageTypes.from_ros(), {t: ValueDecoder(store, t) for t in
                                                             ("std_msgs/msg/Bool", "nav_msgs/msg/Odometry")},
                    JointStateDecoder(store), _rclpy)
    try:
        while rclpy.ok():
            lean.spin_once()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        lean.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# ============================================================================ the recorder
def run_recorder(out: str, record: list, sink: list, diagnostics: bool) -> int:
    """Take ``record`` topics (stamped messages, raw) and ``sink`` topics (``TYPE:TOPIC``) in a lean
    loop until stdin says ``stop`` (or closes); write what was recorded to ``out`` (.npz + .json)."""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    _, output, record_qos = _qos()
    rclpy.init(args=["recorder"])
    node = rclpy.create_node("bench_recorder", start_parameter_services=False)
    entries = []  # (subscription, class, raw, kind, topic)
    for spec in record + sink:
        type_name, _, topic = spec.partition(":")
        cls = _msg_class(type_name)
        sub = node.create_subscription(cls, topic, lambda _m: None, record_qos, raw=True)
        entries.append((sub, cls, True, "record" if spec in record else "sink", topic))
    if diagnostics:
        from diagnostic_msgs.msg import DiagnosticArray

        sub = node.create_subscription(DiagnosticArray, "/diagnostics", lambda _m: None, output)
        entries.append((sub, DiagnosticArray, False, "diagnostics", "/diagnostics"))
    stamps = {topic: array.array("q") for _, _, _, kind, topic in entries if kind == "record"}
    received = {topic: array.array("q") for topic in stamps}
    counts = {topic: 0 for _, _, _, _, topic in entries}
    diag_records = []
    stop = threading.Event()

    def watch_stdin():
        for line in sys.stdin:
            if line.strip() == "stop":
                break
        stop.set()

    threading.Thread(target=watch_stdin, daemon=True).start()
    # Ready when every recorded topic has a publisher (the node is up, its model loaded); sink
    # topics are matched by their publishers' owners.
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and not stop.is_set():
        if all(sub.get_publisher_count() > 0 for sub, _, _, kind, _ in entries if kind == "record"):
            break
        time.sleep(0.05)
    time.sleep(0.5)  # discovery of any other publisher on these topics
    print("READY " + json.dumps({topic: sub.get_publisher_count() for sub, _, _, kind, topic in entries
                                 if kind == "record"}), flush=True)
    with contextlib.ExitStack() as stack:
        handles = [sub.handle for sub, *_ in entries]
        for h in handles:  # kept alive while the loop uses them, as rclpy's executor does
            stack.enter_context(h)
        stack.enter_context(node.context.handle)
        wait_set = _rclpy.WaitSet(len(handles), 0, 0, 0, 0, 0, node.context.handle)
        by_pointer = {h.pointer: (h, e) for h, e in zip(handles, entries)}
        time_ns, unpack = time.time_ns, _STAMP.unpack_from
        while not stop.is_set():
            wait_set.clear_entities()
            for h in handles:
                wait_set.add_subscription(h)
            wait_set.wait(100_000_000)
            for pointer in wait_set.get_ready_entities("subscription"):
                h, (_, cls, raw, kind, topic) = by_pointer[pointer]
                while True:
                    taken = h.take_message(cls, raw)
                    if taken is None:
                        break
                    t = time_ns()
                    counts[topic] += 1
                    msg = taken[0]
                    if kind == "record":
                        sec, nanosec = unpack(msg, 4)
                        stamps[topic].append(sec * 1_000_000_000 + nanosec)
                        received[topic].append(t)
                    elif kind == "diagnostics":
                        diag_records.append({"t": t, "status": {
                            s.name: {"level": int.from_bytes(s.level, "little") if isinstance(s.level, bytes)
                                     else int(s.level), "message": s.message,
                                     "values": {kv.key: kv.value for kv in s.values}} for s in msg.status}})
    arrays = {}
    for k, topic in enumerate(stamps):
        arrays[f"stamp{k}"] = np.frombuffer(stamps[topic], dtype=np.int64)
        arrays[f"recv{k}"] = np.frombuffer(received[topic], dtype=np.int64)
    np.savez(out, **arrays)
    Path(out + ".json").write_text(json.dumps({"topics": list(stamps), "counts": counts,
                                               "diagnostics": diag_records}))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _start_recorder(out: str, record: list, sink: list = (), diagnostics: bool = False) -> subprocess.Popen:
    cmd = [sys.executable, os.path.abspath(__file__), "--recorder", "--out", out]
    for spec in record:
        cmd += ["--record", spec]
    for spec in sink:
        cmd += ["--sink", spec]
    if diagnostics:
        cmd.append("--diagnostics")
    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=tempfile.gettempdir())


def _stop_recorder(proc: subprocess.Popen, out: str):
    proc.stdin.write("stop\n")
    proc.stdin.flush()
    proc.wait(timeout=60)
    data = np.load(out + ".npz")
    meta = json.loads(Path(out + ".json").read_text())
    series = {topic: (data[f"stamp{k}"], data[f"recv{k}"]) for k, topic in enumerate(meta["topics"])}
    return series, meta


# ============================================================================ the driver
class TalosStream:
    """The 32 joints of talos_reduced: half-sitting plus a small sinusoid, as JointState messages."""

    AMPLITUDE = 0.02  # rad
    FREQUENCY = 0.5  # Hz

    def __init__(self):
        from comanip_ros.core.robots import PRESETS

        preset = PRESETS["talos"]
        robot = preset.load()
        q = preset.standing_configuration(robot)
        self.names = [j.name for j in robot.joints]
        self.q0 = np.array([q[j.idx_q] for j in robot.joints])
        self.phase = np.linspace(0.0, 2.0 * math.pi, len(self.names), endpoint=False)
        self.omega = 2.0 * math.pi * self.FREQUENCY

    def fill(self, msg, t: float) -> None:
        angle = self.omega * t + self.phase
        msg.position = array.array("d", (self.q0 + self.AMPLITUDE * np.sin(angle)).tobytes())
        msg.velocity = array.array("d", (self.AMPLITUDE * self.omega * np.cos(angle)).tobytes())

    def message(self, t: float = 0.0):
        from sensor_msgs.msg import JointState

        msg = JointState()
        msg.header.frame_id = ""
        msg.name = list(self.names)
        self.fill(msg, t)
        return msg


def _cpu_snapshot(pids: dict) -> dict:
    import psutil

    snap = {}
    for name, pid in pids.items():
        try:
            p = psutil.Process(pid)
            t = p.cpu_times()
            main = [th for th in p.threads() if th.id == pid]
            main_time = main[0].user_time + main[0].system_time if main else float("nan")
            snap[name] = {"total": t.user + t.system, "main": main_time}
        except psutil.Error:
            snap[name] = {"total": float("nan"), "main": float("nan")}
    return snap


def run_driver() -> int:
    """Publishers for both targets; drives one round per command line (JSON) read from stdin."""
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    sensor, _, _ = _qos()
    rclpy.init(args=["driver"])
    node = rclpy.create_node("bench_driver", start_parameter_services=False)
    stream = TalosStream()
    pubs = {}
    for target, topics in TARGETS.items():
        pubs[target] = {"joint_states": node.create_publisher(JointState, topics["joint_states"], sensor),
                        "left": node.create_publisher(Bool, topics["left"], sensor),
                        "right": node.create_publisher(Bool, topics["right"], sensor),
                        "odom": node.create_publisher(Odometry, topics["odom"], sensor)}
    print("READY", flush=True)
    for line in sys.stdin:
        cmd = json.loads(line)
        if cmd.get("op") != "round":
            break
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not all(
                pubs[t]["joint_states"].get_subscription_count() > 0 for t in cmd["targets"]):
            time.sleep(0.05)
        result = _drive(stream, [pubs[t] for t in cmd["targets"]], cmd["rate"], cmd["warmup"], cmd["seconds"],
                        cmd["spin_us"] * 1e-6, cmd["pids"])
        print(json.dumps(result), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _drive(stream: TalosStream, targets: list, rate: float, warmup: float, seconds: float, spin: float,
           pids: dict) -> dict:
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Bool

    msg = stream.message()
    contact = Bool(data=True)
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = "odom", "base_link"
    odom.pose.pose.orientation.w = 1.0
    period = 1.0 / rate
    n_warm, n_meas = max(1, int(round(warmup * rate))), int(round(seconds * rate))
    n = n_warm + n_meas
    stamps = np.zeros(n_meas, dtype=np.int64)
    pub_times = np.zeros(n)
    side_period, last_ns = 1.0 / SIDE_RATE, 0
    perf, sleep, time_ns = time.perf_counter, time.sleep, time.time_ns
    cpu0 = None
    snapshot_us = float("nan")
    _cpu_snapshot(pids)  # imports psutil, opens the processes: not in the window
    t0 = perf() + 0.01
    next_side = t0
    for k in range(n):
        due = t0 + k * period
        wait = due - perf()
        if wait > spin:
            sleep(wait - spin)
        while perf() < due:
            pass
        stream.fill(msg, k * period)
        ns = time_ns()
        if ns <= last_ns:
            ns = last_ns + 1
        last_ns = ns
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        for pub in (targets if k % 2 == 0 else targets[::-1]):  # simultaneous: alternate the order
            pub["joint_states"].publish(msg)
        now = perf()
        pub_times[k] = now
        if k >= n_warm:
            stamps[k - n_warm] = ns
        elif k == n_warm - 1:  # the window opens after the last warm-up message
            cpu0 = _cpu_snapshot(pids)
            snapshot_us = (perf() - now) * 1e6
        if now >= next_side:
            odom.header.stamp = msg.header.stamp
            for pub in targets:
                pub["left"].publish(contact)
                pub["right"].publish(contact)
                pub["odom"].publish(odom)
            next_side += side_period
            if next_side < now:  # far behind: do not burst
                next_side = now + side_period
    cpu1 = _cpu_snapshot(pids)
    window = pub_times[n - 1] - pub_times[n_warm - 1]
    intervals = np.diff(pub_times[n_warm - 1:])
    return {"stamps": stamps.tolist(), "window": window, "achieved_rate": n_meas / window,
            "snapshot_us": snapshot_us,
            "interval_p99_us": float(np.percentile(intervals, 99) * 1e6), "interval_max_us": float(intervals.max() * 1e6),
            "late": int((intervals > 2 * period).sum()), "cpu0": cpu0, "cpu1": cpu1}


# ============================================================================ the orchestration
class Run:
    """The processes of one benchmark run."""

    def __init__(self, args, tmp: Path):
        self.args, self.tmp = args, tmp
        self.procs = {}
        self.logs = {}

    def _popen(self, name: str, cmd: list, **kwargs) -> subprocess.Popen:
        log = open(self.tmp / f"{name}.log", "w")
        self.logs[name] = log
        kwargs.setdefault("stdout", log)
        # cwd: not the checkout, whose comanip_ros would shadow the one this process imports
        proc = subprocess.Popen(cmd, stderr=log, cwd=self.tmp, **kwargs)
        self.procs[name] = proc
        return proc

    def start(self):
        params = self.tmp / "talos_bench.yaml"
        _write_node_params(params, self.args.param)
        node_cmd = shlex.split(self.args.node_cmd) if self.args.node_cmd else [
            sys.executable, "-c", "import sys, hashlib, comanip_ros.ros.node as m; "
            "print('BENCH node.py', m.__file__, hashlib.sha1(open(m.__file__, 'rb').read()).hexdigest()[:10], "
            "file=sys.stderr, flush=True); sys.exit(m.main())"]
        self._popen("node", [*node_cmd, "--ros-args", "-r", f"__ns:={NODE_NS}", "--params-file", str(params)])
        self._popen("relay", [sys.executable, os.path.abspath(__file__), "--relay"])
        if "lean" in self.args.targets:
            self._popen("lean", [sys.executable, os.path.abspath(__file__), "--lean-node"])
        self.record_out = str(self.tmp / "recorded")
        rec = _start_recorder(self.record_out, [f"geometry_msgs/msg/Vector3Stamped:{TARGETS[t]['out']}"
                                                for t in self.args.targets], diagnostics=True)
        self.procs["recorder"] = rec
        publishers = json.loads(self._expect(rec, "READY", "recorder (waiting for the targets' outputs)") or "{}")
        for topic, count in publishers.items():
            if count != 1:
                print(f"WARNING: {count} publishers on {topic}: another run (or a leftover process) in "
                      f"ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID')}? The figures would be wrong.", flush=True)
        driver = self._popen("driver", [sys.executable, os.path.abspath(__file__), "--driver"],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self._expect(driver, "READY", "driver")
        self.pids = {name: p.pid for name, p in self.procs.items()}
        self.node_source = next((line.split(" ", 1)[1].strip() for line in
                                 (self.tmp / "node.log").read_text().splitlines() if line.startswith("BENCH node.py")),
                                "(given by --node-cmd)")
        print(f"node process runs {self.node_source}", flush=True)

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
        codes = {}
        for name, p in self.procs.items():
            if name == "recorder":
                continue
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
            try:
                codes[name] = p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.terminate()
                try:
                    codes[name] = f"SIGINT ignored 10 s; SIGTERM: {p.wait(timeout=5)}"
                except subprocess.TimeoutExpired:
                    p.kill()
                    codes[name] = "killed"
        for log in self.logs.values():
            log.close()
        return {"series": series, "meta": meta, "exit_codes": codes}


def _percentiles(latency_ms: np.ndarray) -> dict:
    if latency_ms.size == 0:
        return {k: float("nan") for k in ("p50", "p90", "p99", "max")}
    p50, p90, p99 = np.percentile(latency_ms, [50, 90, 99])
    return {"p50": p50, "p90": p90, "p99": p99, "max": float(latency_ms.max())}


def _round_stats(result: dict, target: str, series: dict) -> dict:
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


def _node_diagnostics(meta: dict, windows: list) -> dict:
    """The node's /diagnostics published inside its measured windows (ns of the wall clock)."""
    ev_mean, ev_rate, js_rate, rejected = [], [], [], 0
    for rec in meta["diagnostics"]:
        if not any(a + 1.5e9 <= rec["t"] <= b for a, b in windows):  # skip the window straddling the start
            continue
        ev = rec["status"].get("comanip: evaluation", {}).get("values", {})
        js = rec["status"].get("comanip: joint_states", {}).get("values", {})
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
                rounds = [_round_stats(res, target, series) for rt, targets, res in raw
                          if rt == rate and target in targets]
                per[target] = _summarise(rounds)
            if "node" in per:
                windows = [(r["t_start"], r["t_end"]) for r in per["node"]["rounds"]]
                per["node"]["diagnostics"] = _node_diagnostics(meta, windows)
            results[rate] = per
        results["exit_codes"] = stopped["exit_codes"]
        results["counts"] = meta["counts"]
    _print_results(args, results)
    return results


def _sha1(path: Path) -> str:
    import hashlib

    try:
        return hashlib.sha1(path.read_bytes()).hexdigest()[:10]
    except OSError:
        return "?"


def _p99(latency: np.ndarray) -> float:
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
            rounds = ", ".join(f"{100 * r['kept'] / r['n']:.1f} % {_p99(r['latency']):.2f} ms" for r in s["rounds"])
            ratio = ""
            if relay is not None and target != "relay":
                per_round = statistics.median(_p99(r["latency"]) for r in s["rounds"]) / statistics.median(
                    _p99(r["latency"]) for r in relay["rounds"])
                ratio = (f"p99 / relay p99 = {s['p99'] / relay['p99']:.2f} (medians of the rounds' p99: "
                         f"{per_round:.2f}), CPU/msg / relay = {s['cpu_us'] / relay['cpu_us']:.2f}; ")
            print(f"{'':6} {target:>6}: {ratio}rounds (kept, p99): {rounds}; driver load {s['driver_load']:.0f} %, "
                  f"recorder load {s['recorder_load']:.0f} %, {s['late']} late publish intervals")
        d = per.get("node", {}).get("diagnostics")
        if d:
            print(f"{'':6} node /diagnostics: evaluation mean {d['eval_mean_us']:.0f} us, evaluations "
                  f"{d['eval_rate']:.0f} Hz of joint_states {d['js_rate']:.0f} Hz, {d['rejected']} rejected "
                  f"({d['windows']} windows)")
    print(f"exit codes after SIGINT: {results['exit_codes']}")


# ============================================================================ the breakdown
def _timeit(fn, n: int, repeat: int = 5, clock=time.perf_counter) -> float:
    """Median over ``repeat`` of the mean us per call of ``fn`` over ``n`` calls."""
    runs = []
    for _ in range(repeat):
        start = clock()
        for _ in range(n):
            fn()
        runs.append((clock() - start) / n * 1e6)
    return statistics.median(runs)


def _rclpy_facts() -> list:
    """What this rclpy offers (checked in its source, not assumed)."""
    import importlib.util
    import inspect

    import rclpy
    import rclpy.executors
    import rclpy.publisher

    facts = []
    version = "?"
    pkg_xml = Path(rclpy.__file__).parents[4] / "share" / "rclpy" / "package.xml"
    if pkg_xml.is_file():
        import re

        m = re.search(r"<version>([^<]+)</version>", pkg_xml.read_text())
        version = m.group(1) if m else "?"
    facts.append(f"rclpy {version} ({Path(rclpy.__file__).parent})")
    publish = inspect.getsource(rclpy.publisher.Publisher.publish)
    facts.append("Publisher.publish(bytes): " + ("yes, isinstance(msg, bytes) -> publish_raw" if "publish_raw" in publish
                                                 else "no"))
    facts.append("rclpy.experimental: " + ("exists" if importlib.util.find_spec("rclpy.experimental") else "does not exist"))
    events = [n for n in dir(rclpy.executors) if "Events" in n]
    facts.append(f"EventsExecutor: {events or 'not in rclpy.executors'}; executors: "
                 + ", ".join(n for n in dir(rclpy.executors) if n.endswith("Executor")))
    return facts


def _talos_parameters() -> dict:
    """The parameters of the benchmark's YAML as the pipeline's schema takes them."""
    return {"urdf_path": TALOS_URDF, "floating_base": True, "weighting": "torque_limits",
            "joint_states_topics": ["joint_states"], "contacts": ["left_sole_link", "right_sole_link"],
            "contact": {"left_sole_link": {"kind": "surface", "source": "bool", "topic": "left_contact"},
                        "right_sole_link": {"kind": "surface", "source": "bool", "topic": "right_contact"}},
            "base_orientation": "auto", "odometry_topic": "odom", "marker_scale": 0.002,
            "area_warn": 2500.0, "area_error": 1000.0}


def run_breakdown(args) -> list:
    """Per-component microseconds, in this process, on the real runtime (see the module docstring)."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, Float64

    import comanip_ros
    from comanip_ros.conversion.messages import MessageTypes
    from comanip_ros.pipeline import BalancePipeline, PipelineConfig

    rows = []
    rates = args.rate

    def row(section, what, us, per_js=1.0, note=""):
        """``per_js``: calls per joint_states message (a number, or a function of the rate)."""
        per = [us * (per_js(rate) if callable(per_js) else per_js) for rate in rates]
        rows.append({"section": section, "what": what, "us_per_call": us,
                     "us_per_joint_states": dict(zip(map(str, rates), per)), "note": note})
        print(f"  {section:9} {what:72} {us:8.1f}  " + "".join(f"{p:8.1f}" for p in per) + f"  {note}", flush=True)

    node_src = Path(comanip_ros.__file__).parent / "ros" / "node.py"
    print(f"\nbreakdown: comanip_ros from {Path(comanip_ros.__file__).parent} (node.py sha1 {_sha1(node_src)})")
    for fact in _rclpy_facts():
        print("  " + fact)
    print(f"  {'':9} {'':72} {'us/call':>8}  " + "".join(f"{f'@{r:g}Hz':>8}" for r in rates)
          + "  (us per joint_states message)")

    tmp = Path(tempfile.mkdtemp(prefix="bench_node_bd_"))
    params_yaml = tmp / "talos_bench.yaml"
    _write_node_params(params_yaml)
    ns = "/bench_bd"
    out_types = {"radii": "geometry_msgs/msg/Vector3Stamped", "axes": "geometry_msgs/msg/PoseStamped",
                 "center": "geometry_msgs/msg/Vector3Stamped", "horizontal_area": "std_msgs/msg/Float64"}
    sink_topics = ([f"{t}:{ns}/obj/{k}" for k, t in out_types.items()]
                   + [f"{t}:{ns}/raw/{k}" for k, t in out_types.items()]
                   + [f"{t}:{ns}/lean/{k}" for k, t in out_types.items()]
                   + [f"{t}:{ns}/comanip/{k}" for k, t in out_types.items()]
                   + ["visualization_msgs/msg/MarkerArray:" + f"{ns}/obj/markers",
                      "geometry_msgs/msg/Vector3Stamped:" + f"{ns}/r/relay/vector",
                      "std_msgs/msg/Float64:" + f"{ns}/r/relay/value"])
    # Every output has a subscriber in another process, as a consumer would be (publishing to a
    # matched remote reader costs more than publishing to nobody).
    sink = _start_recorder(str(tmp / "sink"), [], sink_topics)
    rclpy.init(args=["breakdown"])
    _, output, _ = _qos()
    stream = TalosStream()
    try:
        helper = rclpy.create_node("bench_bd_helper", namespace=ns, start_parameter_services=False)
        types = MessageTypes.from_ros()
        pipeline = BalancePipeline(PipelineConfig.from_parameters(_talos_parameters()), types)
        obj_pubs = [helper.create_publisher(_msg_class(t), f"{ns}/obj/{k}", output) for k, t in out_types.items()]
        raw_pubs = [helper.create_publisher(_msg_class(t), f"{ns}/raw/{k}", output) for k, t in out_types.items()]
        markers_pub = helper.create_publisher(_msg_class("visualization_msgs/msg/MarkerArray"), f"{ns}/obj/markers",
                                              output)
        diagnostics_pub = helper.create_publisher(_msg_class("diagnostic_msgs/msg/DiagnosticArray"),
                                                  f"{ns}/obj/diagnostics", output)
        sink_ready = sink.stdout.readline().startswith("READY")
        _wait_matched(obj_pubs + raw_pubs + [markers_pub])
        if not sink_ready:
            print("  (the sink did not start: publishing costs are to no subscriber)")

        # ------------------------------------------------ the JointState in
        js = stream.message(0.3)

        def fresh_js():
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
            return js

        js_bytes = serialize_message(fresh_js())
        row("message", f"driver: build a 32-joint JointState ({len(js_bytes)} B of CDR)",
            _timeit(lambda: stream.fill(js, 0.3), 2000), 0, "driver side")
        row("message", "driver: serialize_message(JointState)", _timeit(lambda: serialize_message(js), 3000), 0,
            "driver side")
        row("message", "deserialize_message(JointState bytes)", _timeit(lambda: deserialize_message(js_bytes, JointState),
                                                                       3000))
        take_costs = _take_costs(helper, js, ns)
        for raw in (False, True):
            row("take", f"Subscription take_message(raw={raw}) (rclpy C++ take + {'Python message' if not raw else 'bytes'})",
                take_costs[raw])
        decoder = value_decoders = None
        try:
            from rosbags.typesys import Stores, get_typestore

            from comanip_ros.conversion.cdr import JointStateDecoder, ValueDecoder

            store = get_typestore(Stores.ROS2_JAZZY)
            decoder = JointStateDecoder(store)
            value_decoders = {t: ValueDecoder(store, t) for t in ("std_msgs/msg/Bool", "nav_msgs/msg/Odometry")}
            row("message", "project CDR reader JointStateDecoder.decode(bytes)", _timeit(lambda: decoder.decode(js_bytes), 5000),
                note="instead of deserialising")
        except ImportError as exc:
            print(f"  (no project CDR reader: {exc})")

        # ------------------------------------------------ the pipeline, at one fixed time: contacts and
        # odometry stay fresh, the base orientation comes from the odometry (as under the driver)
        odom = Odometry()
        odom.pose.pose.orientation.w = 1.0
        true = Bool(data=True)
        t_fixed = time.time()
        for frame in ("left_sole_link", "right_sole_link"):
            pipeline.on_contact(frame, true, t_fixed)
        pipeline.on_odometry(odom, t_fixed)
        result = pipeline.on_joint_state(fresh_js(), t_fixed)
        assert result is not None, pipeline.last_reason
        print(f"  (pipeline: base orientation from {result.base.source}, {len(result.contacts)} contacts)")
        pipeline.window.reset(t_fixed)
        row("pipeline", "on_joint_state(rclpy JointState), output messages built",
            _timeit(lambda: pipeline.on_joint_state(js, t_fixed), 2000))
        w = pipeline.window
        row("pipeline", "  of which the evaluation (the pipeline's own timer, as in /diagnostics)",
            w.eval_time_sum / max(w.evaluations, 1) * 1e6)
        row("pipeline", "on_joint_state(rclpy JointState), messages=False",
            _timeit(lambda: pipeline.on_joint_state(js, t_fixed, messages=False), 2000))
        if decoder is not None:
            sample = decoder.decode(js_bytes)
            row("pipeline", "on_joint_state(project-decoded sample), messages=False",
                _timeit(lambda: pipeline.on_joint_state(sample, t_fixed, messages=False), 2000))
        row("pipeline", "on_contact(frame, Bool)", _timeit(lambda: pipeline.on_contact("left_sole_link", true, t_fixed), 5000),
            lambda rate: 2 * SIDE_RATE / rate)
        row("pipeline", "on_odometry(Odometry)", _timeit(lambda: pipeline.on_odometry(odom, t_fixed), 5000),
            lambda rate: SIDE_RATE / rate)

        # ------------------------------------------------ the outputs
        result = pipeline.on_joint_state(fresh_js(), t_fixed)
        outs = [result.radii, result.axes, result.center, result.horizontal_area]
        encoded = [serialize_message(m) for m in outs]
        encoder = OutputEncoder(pipeline.frame_id)
        print(f"  (struct-packed CDR of the 4 outputs == serialize_message of the pipeline's messages: "
              f"{encoder.encode(result, js.header.stamp) == encoded})")
        from comanip_ros.conversion.outputs import ellipsoid_messages

        row("outputs", "ellipsoid_messages(): build the 4 rclpy output messages",
            _timeit(lambda: ellipsoid_messages(types, result.ellipsoid, result.rotation, result.com, js.header.stamp,
                                               pipeline.frame_id), 3000))
        row("outputs", "serialize_message x4 (radii, axes, center, area)",
            _timeit(lambda: [serialize_message(m) for m in outs], 2000))
        row("outputs", "struct-packed CDR x4 straight from the result (no message objects)",
            _timeit(lambda: encoder.encode(result, js.header.stamp), 3000), note="replaces building + serialising")
        row("outputs", "publish x4 message objects (matched reader in another process)",
            _timeit(lambda: [p.publish(m) for p, m in zip(obj_pubs, outs)], 2000))
        row("outputs", "publish x4 pre-serialised bytes (Publisher.publish(bytes))",
            _timeit(lambda: [p.publish(b) for p, b in zip(raw_pubs, encoded)], 2000))
        rv, rf = Vector3Stamped(), Float64(data=1.0)
        row("outputs", "relay: publish a Vector3Stamped + a Float64 (objects)",
            _timeit(lambda: (obj_pubs[0].publish(rv), obj_pubs[3].publish(rf)), 2000), 0, "relay")

        # ------------------------------------------------ the timers
        marker_rate, diagnostics_rate = pipeline.config.marker_rate, pipeline.config.diagnostics_rate
        markers = pipeline.markers(t_fixed)
        row("timers", f"pipeline.markers() ({len(markers.markers)} markers)", _timeit(lambda: pipeline.markers(t_fixed), 300),
            lambda rate: marker_rate / rate, f"{marker_rate:g} Hz")
        row("timers", "publish the MarkerArray", _timeit(lambda: markers_pub.publish(markers), 300),
            lambda rate: marker_rate / rate, f"{marker_rate:g} Hz")
        row("timers", "pipeline.diagnostics() + publish",
            _timeit(lambda: diagnostics_pub.publish(pipeline.diagnostics(t_fixed)), 50, 3),
            lambda rate: diagnostics_rate / rate, f"{diagnostics_rate:g} Hz")

        # ------------------------------------------------ the executor, per callback
        shape = _node_shape(params_yaml, ns)
        print(f"  (the node's entities: {shape['description']})")
        feed_rate = rates[0]
        print(f"  executor, per callback: main-thread CPU while a thread publishes JointState at {feed_rate:g} Hz "
              f"(no-op callback, raw take), {args.breakdown_passes} interleaved passes of {args.breakdown_pass:g} s")
        n_subs, n_pubs, n_timers, dup = shape["subs"], shape["pubs"], shape["timers"], shape["duplicated"]
        specs = [("relay shape: 1 sub, 2 pubs, parameter services", SingleThreadedExecutor, 1, 2, 0, False, True, True),
                 (f"node shape{' now' if dup else ''}: {n_subs} subs{' each twice' if dup else ''}, {n_pubs} pubs, "
                  f"{n_timers} timers", SingleThreadedExecutor, n_subs, n_pubs, n_timers, dup, True, True)]
        if dup:
            specs.append((f"node shape fixed: {n_subs} subs once, {n_pubs} pubs, {n_timers} timers",
                          SingleThreadedExecutor, n_subs, n_pubs, n_timers, False, True, True))
        specs += [("node shape without the default QoS-event handlers (use_default_callbacks=False)",
                   SingleThreadedExecutor, n_subs, n_pubs, n_timers, False, True, False),
                  ("node shape without parameter services", SingleThreadedExecutor, n_subs, n_pubs, n_timers, False,
                   False, True),
                  ("MultiThreadedExecutor, relay shape", MultiThreadedExecutor, 1, 2, 0, False, True, True)]
        shapes = [Shape(*spec, js=js) for spec in specs]
        shapes.append(LeanLoop("lean loop: one wait set made once, wait + take every ready message (raw)", js, _rclpy))
        _measure_interleaved(shapes, feed_rate, args.breakdown_passes, args.breakdown_pass)
        for sh in shapes:
            row("executor", sh.label + (f" [{sh.waitables} waitables]" if sh.waitables is not None else ""), sh.result,
                1.0 if sh.per_js else 0, f"{sh.batch:.2f} msg/wake" if sh.batch else "")
            sh.destroy()

        # ------------------------------------------------ end to end in this process: the relay, the
        # node and a lean prototype, fed from a thread at the rate (+ Bools and odometry at 200 Hz)
        print("  end to end in this process, fed from a thread (CPU of this process minus the feeder's thread, "
              "per joint_states message):")
        cases = _end_to_end_cases(helper, ns, params_yaml, fresh_js, odom, true, _rclpy, value_decoders, decoder,
                                  types)
        for rate in rates:
            totals = {name: [0.0, 0.0, 0] for name, *_ in cases}
            for _ in range(args.breakdown_passes):
                for name, spin, feeds, counter in cases:
                    cpu, main_cpu, n = _spin_fed(spin, feeds(rate), counter, args.breakdown_pass)
                    totals[name][0] += cpu
                    totals[name][1] += main_cpu
                    totals[name][2] += n
            for name, *_ in cases:
                cpu, main_cpu, n = totals[name]
                expected = int(args.breakdown_passes * args.breakdown_pass * rate)
                row("end2end", f"{name} at {rate:g} Hz", cpu / max(n, 1) * 1e6, 0,
                    f"main thread {main_cpu / max(n, 1) * 1e6:.0f} us; {n}/{expected} evaluated")
    finally:
        with contextlib.suppress(Exception):
            _stop_recorder(sink, str(tmp / "sink"))
        if sink.poll() is None:
            sink.kill()
        rclpy.try_shutdown()
    return rows


def _take_costs(helper, js, ns: str, k: int = 400) -> dict:
    """us per ``take_message`` of a queued JointState, raw and not (a reader of depth k)."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=k, reliability=ReliabilityPolicy.RELIABLE)
    pub = helper.create_publisher(JointState, f"{ns}/take", deep)
    subs = {raw: helper.create_subscription(JointState, f"{ns}/take", lambda _m: None, deep, raw=raw)
            for raw in (False, True)}
    time.sleep(0.3)
    costs = {False: [], True: []}
    for _ in range(5):
        for raw in (False, True):
            for _ in range(k):
                pub.publish(js)
            time.sleep(0.05)
            h, other = subs[raw].handle, subs[not raw].handle
            with h:
                start, got = time.perf_counter(), 0
                while h.take_message(JointState, raw) is not None:
                    got += 1
                costs[raw].append((time.perf_counter() - start) / max(got, 1) * 1e6)
            with other:
                while other.take_message(JointState, not raw) is not None:
                    pass
    return {raw: statistics.median(v) for raw, v in costs.items()}


def _node_shape(params_yaml: Path, ns: str) -> dict:
    """The entities of a ComanipNode as node.py builds it now (counted on an instance)."""
    try:
        from comanip_ros.ros.node import ComanipNode

        node = ComanipNode(namespace=f"{ns}/shape", cli_args=["--ros-args", "--params-file", str(params_yaml)])
    except Exception as exc:  # noqa: BLE001 - node.py may be mid-change: fall back to the known shape
        return {"subs": 5, "pubs": 7, "timers": 2, "duplicated": False,
                "description": f"ComanipNode could not be built here ({type(exc).__name__}: {exc}); "
                               "assumed 5 subscriptions, 7 publishers, 2 timers"}
    subs = list(node.subscriptions)
    unique = list(dict.fromkeys(subs))
    shape = {"subs": len(unique), "pubs": len(list(node.publishers)), "timers": len(list(node.timers)),
             "duplicated": len(subs) > len(unique)}
    shape["description"] = (
        f"{len(unique)} subscriptions ({len(subs)} entries in node.subscriptions"
        f"{': each twice, the _subscriptions defect' if shape['duplicated'] else ''}), {shape['pubs']} publishers "
        f"(/parameter_events included), {shape['timers']} timers, {len(list(node.services))} services, "
        f"{len(list(node.waitables))} waitables (QoS-event handlers, 2 per publisher and subscription)")
    with contextlib.suppress(Exception):
        node._subscriptions[:] = unique
        node.destroy_node()
    return shape


def _end_to_end_cases(helper, ns, params_yaml, fresh_js, odom, true, _rclpy, value_decoders, decoder, types):
    """(name, spin_once, feeds(rate), counter) for the relay, the node and the lean prototype."""
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    import rclpy

    sensor, _, _ = _qos()
    cases = []

    def feeds_for(prefix):
        js_pub = helper.create_publisher(JointState, f"{prefix}/joint_states", sensor)
        side = [helper.create_publisher(Bool, f"{prefix}/{s}_contact", sensor) for s in ("left", "right")]
        odom_pub = helper.create_publisher(Odometry, f"{prefix}/odom", sensor)
        return js_pub, side, odom_pub

    def feeds(js_pub, side, odom_pub, with_side=True):
        def at(rate):
            out = [(lambda: js_pub.publish(fresh_js()), rate)]
            if with_side:
                out += [(lambda p=p: p.publish(true), SIDE_RATE) for p in side] + [(lambda: odom_pub.publish(odom),
                                                                                    SIDE_RATE)]
            return out
        return at

    # the relay, as its process runs it
    relay = Relay(rclpy.create_node("relay", namespace=f"{ns}/r"))
    relay_executor = SingleThreadedExecutor()
    relay_executor.add_node(relay.node)
    relay_feed = feeds_for(f"{ns}/r")
    cases.append(("relay (rclpy.spin's executor)", relay_executor.spin_once, feeds(*relay_feed, with_side=False),
                  lambda: relay.count))
    # the node, as node.py builds it
    try:
        from comanip_ros.ros.node import ComanipNode

        node = ComanipNode(namespace=ns, cli_args=["--ros-args", "--params-file", str(params_yaml)])
        if hasattr(node, "start"):  # a node that takes its inputs in a thread of its own
            node.start()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node_feed = feeds_for(ns)
        cases.append(("comanip node (node.py as it is)", executor.spin_once, feeds(*node_feed),
                      lambda: node.pipeline.totals["evaluations"]))
    except Exception as exc:  # noqa: BLE001
        print(f"  (ComanipNode could not be built here: {type(exc).__name__}: {exc})")
    # the lean prototype: what the recommendations add up to
    if decoder is not None:
        lean = LeanNode(helper, f"{ns}/lean", types, value_decoders, decoder, _rclpy)
        cases.append(("lean prototype (raw inputs in one wait set, CDR in and out)", lean.spin_once,
                      feeds(*feeds_for(f"{ns}/lean")), lambda: lean.pipeline.totals["evaluations"]))
    matched = [p for p in relay.node.publishers if "/relay/" in p.topic_name]
    if "node" in locals():
        matched += [getattr(node, name) for name in ("pub_radii", "pub_axes", "pub_center", "pub_area")
                    if hasattr(node, name)]
    if decoder is not None:
        matched += lean.pubs
    _wait_matched(matched)
    time.sleep(0.3)
    return cases


class LeanNode:
    """What the recommendations add up to, in a few lines: the joint_states, Bool and odometry
    subscriptions raw in one wait set made once, every ready message taken per wake-up (in send
    order per topic), the project's CDR readers, the pipeline without output messages, the four
    outputs struct-packed and published as bytes, markers and diagnostics due checked in the same
    loop. It is a measurement, not the node: no parameters, no /robot_description."""

    def __init__(self, helper, prefix: str, types, value_decoders, decoder, _rclpy):
        from comanip_ros.pipeline import BalancePipeline, PipelineConfig

        sensor, output, _ = _qos()
        self.pipeline = BalancePipeline(PipelineConfig.from_parameters(_talos_parameters()), types)
        self.encoder = OutputEncoder(self.pipeline.frame_id)
        self.decoder = decoder
        bool_decoder, odom_decoder = value_decoders["std_msgs/msg/Bool"], value_decoders["nav_msgs/msg/Odometry"]
        p = self.pipeline
        self.pubs = [helper.create_publisher(_msg_class(t), f"{prefix}/{k}", output) for k, t in
                     (("radii", "geometry_msgs/msg/Vector3Stamped"), ("axes", "geometry_msgs/msg/PoseStamped"),
                      ("center", "geometry_msgs/msg/Vector3Stamped"), ("horizontal_area", "std_msgs/msg/Float64"))]
        self.markers_pub = helper.create_publisher(_msg_class("visualization_msgs/msg/MarkerArray"), f"{prefix}/markers",
                                                   output)
        self.diagnostics_pub = helper.create_publisher(_msg_class("diagnostic_msgs/msg/DiagnosticArray"),
                                                       f"{prefix}/diagnostics", output)
        publish = [pub.publish for pub in self.pubs]

        def on_js(raw, now):
            sample = decoder.decode(raw)
            result = p.on_joint_state(sample, now, messages=False)
            if result is not None:
                for pub, data in zip(publish, self.encoder.encode(result, sample.header.stamp)):
                    pub(data)

        handlers = [("joint_states", "sensor_msgs/msg/JointState", on_js),
                    ("left_contact", "std_msgs/msg/Bool",
                     lambda raw, now: p.on_contact_value("left_sole_link", bool_decoder.decode(raw), now)),
                    ("right_contact", "std_msgs/msg/Bool",
                     lambda raw, now: p.on_contact_value("right_sole_link", bool_decoder.decode(raw), now)),
                    ("odom", "nav_msgs/msg/Odometry",
                     lambda raw, now: p.on_odometry_values(*odom_decoder.decode(raw), now))]
        self.subs = []
        for topic, type_name, handler in handlers:
            cls = _msg_class(type_name)
            sub = helper.create_subscription(cls, f"{prefix}/{topic}", lambda _m: None, sensor, raw=True)
            self.subs.append((sub.handle, cls, handler))
        self._stack = contextlib.ExitStack()
        for h, _, _ in self.subs:
            self._stack.enter_context(h)
        self._stack.enter_context(helper.context.handle)
        self.wait_set = _rclpy.WaitSet(len(self.subs), 0, 0, 0, 0, 0, helper.context.handle)
        self.by_pointer = {h.pointer: (h, cls, handler) for h, cls, handler in self.subs}
        self.next_markers = self.next_diagnostics = 0.0

    def spin_once(self, timeout_sec=None):
        ws = self.wait_set
        ws.clear_entities()
        for h, _, _ in self.subs:
            ws.add_subscription(h)
        ws.wait(100_000_000 if timeout_sec is None else int(timeout_sec * 1e9))
        ready = ws.get_ready_entities("subscription")
        if ready:
            now = time.time()
            for pointer in ready:
                h, cls, handler = self.by_pointer[pointer]
                while (taken := h.take_message(cls, True)) is not None:
                    handler(taken[0], now)
        t = time.perf_counter()
        if t >= self.next_markers:  # the timers, in the same loop
            self.next_markers = t + 1.0 / self.pipeline.config.marker_rate
            markers = self.pipeline.markers(time.time())
            if markers is not None:
                self.markers_pub.publish(markers)
        if t >= self.next_diagnostics:
            self.next_diagnostics = t + 1.0 / self.pipeline.config.diagnostics_rate
            self.diagnostics_pub.publish(self.pipeline.diagnostics(time.time()))

    def close(self):
        self._stack.close()


class OutputEncoder:
    """The CDR of ~/radii, ~/axes, ~/center and ~/horizontal_area straight from a cycle's result
    with ``struct`` (what a node publishing serialised messages would do); checked byte for byte
    against ``serialize_message`` of the pipeline's messages."""

    def __init__(self, frame_id: str):
        from comanip_ros.conversion.outputs import output_frame

        self._output_frame = output_frame
        name = frame_id.encode() + b"\0"
        prefix = struct.pack("<I", len(name)) + name
        prefix += b"\0" * ((-(8 + len(prefix))) % 8)  # the doubles are 8-aligned in the payload
        self._v3 = struct.Struct(f"<4xiI{len(prefix)}s3d")
        self._pose = struct.Struct(f"<4xiI{len(prefix)}s7d")
        self._prefix = prefix
        self._area = struct.Struct("<4xd")

    def encode(self, result, stamp) -> list:
        (r1, r2, r3), quat, center = self._output_frame(result.ellipsoid, result.rotation)
        px, py, pz = result.com.tolist()
        sec, nsec, pre = stamp.sec, stamp.nanosec, self._prefix
        out = [self._v3.pack(sec, nsec, pre, r1, r2, r3), self._pose.pack(sec, nsec, pre, px, py, pz, *quat),
               self._v3.pack(sec, nsec, pre, *center), self._area.pack(float(result.ellipsoid.horizontal_area))]
        return [b"\x00\x01\x00\x00" + m[4:] for m in out]


def _wait_matched(publishers, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end and not all(p.get_subscription_count() > 0 for p in publishers):
        time.sleep(0.05)


def _spin_fed(spin_once, feeds: list, counter, seconds: float) -> tuple:
    """Call ``spin_once()`` for ``seconds`` while a thread calls each ``(publish, rate)`` of
    ``feeds`` at its rate. Returns (CPU of this process minus the feeder thread's, CPU of the
    calling thread, callbacks counted), CPU in seconds."""
    stop = threading.Event()
    feeder_cpu = [0.0]

    def feeder():
        t0 = time.thread_time()
        start = time.perf_counter()
        due = [start] * len(feeds)
        while not stop.is_set():
            now = time.perf_counter()
            for k, (publish, rate) in enumerate(feeds):
                if now >= due[k]:
                    publish()
                    due[k] += 1.0 / rate
            time.sleep(max(0.0, min(due) - time.perf_counter()))
        feeder_cpu[0] = time.thread_time() - t0

    thread = threading.Thread(target=feeder, daemon=True)
    c0 = counter()
    p0, t0 = time.process_time(), time.thread_time()
    thread.start()
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        spin_once()
    main_cpu = time.thread_time() - t0
    n = counter() - c0
    stop.set()
    thread.join()
    cpu = time.process_time() - p0 - feeder_cpu[0]
    for _ in range(200):  # take what is still queued, not counted
        spin_once(timeout_sec=0)
    return cpu, main_cpu, n


class Shape:
    """A node of a given shape in its own executor, one of its subscriptions (raw, a no-op
    callback) fed from another node of this process."""

    def __init__(self, label, executor_cls, n_subs, n_pubs, n_timers, duplicate, params, events, js):
        import rclpy
        from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool, Float64

        self.label, self.js, self.cpu, self.n = label, js, 0.0, 0
        self.per_js = executor_cls.__name__ == "SingleThreadedExecutor"
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
        tag = f"x{time.monotonic_ns()}"
        self.node = node = rclpy.create_node(f"bench_shape_{tag}", namespace="/bench_bd",
                                             start_parameter_services=params)
        sub_events = {} if events else {"event_callbacks": SubscriptionEventCallbacks(use_default_callbacks=False)}
        pub_events = {} if events else {"event_callbacks": PublisherEventCallbacks(use_default_callbacks=False)}
        self.calls = 0

        def callback(_msg):
            self.calls += 1

        node.create_subscription(JointState, f"shape_{tag}/joint_states", callback, qos, raw=True, **sub_events)
        for k in range(n_subs - 1):
            node.create_subscription(Bool, f"shape_{tag}/other{k}", lambda _m: None, qos, raw=True, **sub_events)
        for _ in range(n_timers):
            node.create_timer(3600.0, lambda: None)
        for k in range(n_pubs - len(list(node.publishers))):  # /parameter_events counts too
            node.create_publisher(Float64, f"shape_{tag}/out{k}", 10, **pub_events)
        if duplicate:  # what ComanipNode's own self._subscriptions list does to rclpy's
            node._subscriptions.extend(list(node._subscriptions))
        self.waitables = len(list(node.waitables))
        self.feeder = rclpy.create_node(f"bench_feed_{tag}", namespace="/bench_bd", start_parameter_services=False)
        self.pub = self.feeder.create_publisher(JointState, f"/bench_bd/shape_{tag}/joint_states", qos)
        self.executor = executor_cls()
        self.executor.add_node(node)

    def spin_once(self, timeout_sec=None):
        self.executor.spin_once(timeout_sec=timeout_sec)

    def run(self, rate: float, seconds: float) -> None:
        _, cpu, n = _spin_fed(self.spin_once, [(lambda: self.pub.publish(self.js), rate)], lambda: self.calls, seconds)
        self.cpu += cpu
        self.n += n

    batch = None

    @property
    def result(self):
        return self.cpu / max(self.n, 1) * 1e6

    def destroy(self):
        self.executor.shutdown()
        self.node._subscriptions[:] = list(dict.fromkeys(self.node._subscriptions))  # else destroy_node fails
        self.node.destroy_node()
        self.feeder.destroy_node()


class LeanLoop(Shape):
    """One subscription, one wait set made once and reused, every ready message taken (raw)."""

    def __init__(self, label, js, _rclpy):
        import rclpy
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        self.label, self.js, self.cpu, self.n, self.wakes, self.waitables = label, js, 0.0, 0, 0, None
        self.per_js, self.calls = False, 0
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
        tag = f"x{time.monotonic_ns()}"
        self.node = rclpy.create_node(f"bench_lean_{tag}", namespace="/bench_bd", start_parameter_services=False)
        self.sub = self.node.create_subscription(JointState, f"lean_{tag}/joint_states", lambda _m: None, qos, raw=True)
        self.feeder = rclpy.create_node(f"bench_lfeed_{tag}", namespace="/bench_bd", start_parameter_services=False)
        self.pub = self.feeder.create_publisher(JointState, f"/bench_bd/lean_{tag}/joint_states", qos)
        self.stack = contextlib.ExitStack()
        self.stack.enter_context(self.sub.handle)
        self.stack.enter_context(self.node.context.handle)
        self.wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self.node.context.handle)
        self.msg_type = JointState

    def spin_once(self, timeout_sec=None):
        h, ws = self.sub.handle, self.wait_set
        ws.clear_entities()
        ws.add_subscription(h)
        ws.wait(100_000_000 if timeout_sec is None else int(timeout_sec * 1e9))
        if ws.get_ready_entities("subscription"):
            self.wakes += 1
            while h.take_message(self.msg_type, True) is not None:
                self.calls += 1

    @property
    def batch(self):
        return self.calls / max(self.wakes, 1)

    def destroy(self):
        self.stack.close()
        self.node.destroy_node()
        self.feeder.destroy_node()


def _measure_interleaved(shapes: list, rate: float, passes: int, seconds: float) -> None:
    for sh in shapes:  # warm-up, not counted
        sh.run(rate, 0.1)
        sh.cpu, sh.n = 0.0, 0
    for _ in range(passes):
        for sh in shapes:
            sh.run(rate, seconds)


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
    args.targets = ["relay", "node"] + (["lean"] if args.lean else [])
    if args.relay:
        return run_relay(ros_args)
    if args.lean_node:
        return run_lean()
    if args.driver:
        return run_driver()
    if args.recorder:
        return run_recorder(args.out, args.record, args.sink, args.diagnostics)
    try:
        for module in ("psutil", "rclpy"):  # only their presence: the processes import them
            importlib.import_module(module)
    except ImportError as exc:
        print(f"needs a ROS 2 runtime and psutil ({exc}): source ../shared/ros2-jazzy/activate.sh", file=sys.stderr)
        return 2
    if "ROS_DOMAIN_ID" not in os.environ:
        os.environ["ROS_DOMAIN_ID"] = "42"
        print("ROS_DOMAIN_ID not set: using 42 (export a private one)", file=sys.stderr)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    results = {}
    if not args.breakdown_only:
        results = run_benchmark(args)
    if args.breakdown or args.breakdown_only:
        results["breakdown"] = run_breakdown(args)
    if args.json:
        Path(args.json).write_text(json.dumps(_jsonable(results), indent=1))
    return 0


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items() if k != "latency"}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


if __name__ == "__main__":
    sys.exit(main())
