"""The processes of ``bench_node.py`` (see its docstring), each run as ``bench_node.py --<role>``: the
bare rclpy relay, the lean prototype's process, the recorder, the driver; and what they share (the
targets' topics, the QoS). The Talos stream comes from the node harness (``test/harness/``, put on
``sys.path`` by bench_node.py).
"""

from __future__ import annotations

import array
import contextlib
import json
import os
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from harness.process import wait_matched
from harness.talos import TalosStream

#: The script the roles run as (``bench_node.py --relay``, ``--recorder``, ...).
SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "bench_node.py")

NODE_NS, RELAY_NS, LEAN_NS = "/bench_node", "/bench_relay", "/bench_lean"
BEFORE_NS = "/bench_before"  # bench_node.py --before DIR: the node of another source tree
TARGETS = {
    "node": {"joint_states": f"{NODE_NS}/joint_states", "left": f"{NODE_NS}/left_contact",
             "right": f"{NODE_NS}/right_contact", "odom": f"{NODE_NS}/odom", "out": f"{NODE_NS}/comanip/radii"},
    "before": {"joint_states": f"{BEFORE_NS}/joint_states", "left": f"{BEFORE_NS}/left_contact",
               "right": f"{BEFORE_NS}/right_contact", "odom": f"{BEFORE_NS}/odom",
               "out": f"{BEFORE_NS}/comanip/radii"},
    "relay": {"joint_states": f"{RELAY_NS}/joint_states", "left": f"{RELAY_NS}/left_contact",
              "right": f"{RELAY_NS}/right_contact", "odom": f"{RELAY_NS}/odom", "out": f"{RELAY_NS}/relay/vector"},
    "lean": {"joint_states": f"{LEAN_NS}/joint_states", "left": f"{LEAN_NS}/left_contact",
             "right": f"{LEAN_NS}/right_contact", "odom": f"{LEAN_NS}/odom", "out": f"{LEAN_NS}/radii"},
}
SIDE_RATE = 200.0  # Hz of the Bool contacts and the odometry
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


def _sha1(path: Path) -> str:
    import hashlib

    try:
        return hashlib.sha1(path.read_bytes()).hexdigest()[:10]
    except OSError:
        return "?"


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

    from node_breakdown import LeanNode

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
    cmd = [sys.executable, SCRIPT, "--recorder", "--out", out]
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
        wait_matched([pubs[t]["joint_states"] for t in cmd["targets"]], 60.0)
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
