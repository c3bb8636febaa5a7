"""Where ``comanip_node``'s time goes, per joint_states message: ``bench_node.py --breakdown`` (or
``--breakdown-only``).

It measures in one process (bench_node.py's), under the same runtime and with the project's real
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

The lean prototype (:class:`LeanNode`) also runs as a process of its own: ``bench_node.py --lean``.
"""

from __future__ import annotations

import contextlib
import statistics
import struct
import tempfile
import threading
import time
from pathlib import Path

from harness.process import wait_matched, write_params
from harness.talos import TalosStream, talos_parameters
from node_roles import SIDE_RATE, Relay, _msg_class, _qos, _sha1, _start_recorder, _stop_recorder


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
    params_yaml = write_params(talos_parameters(), tmp, "talos_bench.yaml")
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
        pipeline = BalancePipeline(PipelineConfig.from_parameters(talos_parameters()), types)
        obj_pubs = [helper.create_publisher(_msg_class(t), f"{ns}/obj/{k}", output) for k, t in out_types.items()]
        raw_pubs = [helper.create_publisher(_msg_class(t), f"{ns}/raw/{k}", output) for k, t in out_types.items()]
        markers_pub = helper.create_publisher(_msg_class("visualization_msgs/msg/MarkerArray"), f"{ns}/obj/markers",
                                              output)
        diagnostics_pub = helper.create_publisher(_msg_class("diagnostic_msgs/msg/DiagnosticArray"),
                                                  f"{ns}/obj/diagnostics", output)
        sink_ready = sink.stdout.readline().startswith("READY")
        wait_matched(obj_pubs + raw_pubs + [markers_pub])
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
        cases, closers = _end_to_end_cases(helper, ns, params_yaml, fresh_js, odom, true, _rclpy, value_decoders,
                                           decoder, types)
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
        for close in closers:
            close()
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
    """(name, spin_once, feeds(rate), counter) for the relay, the node and the lean prototype, and what
    ends them (the node's input loop)."""
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    import rclpy

    sensor, _, _ = _qos()
    cases, closers = [], []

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
            closers.append(node.stop)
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
    wait_matched(matched)
    time.sleep(0.3)
    return cases, closers


class LeanNode:
    """What the recommendations add up to, in a few lines: the joint_states, Bool and odometry
    subscriptions raw in one wait set made once, every ready message taken per wake-up (in send
    order per topic), the project's CDR readers, the pipeline without output messages, the four
    outputs struct-packed and published as bytes, markers and diagnostics due checked in the same
    loop. It is a measurement, not the node: no parameters, no /robot_description."""

    def __init__(self, helper, prefix: str, types, value_decoders, decoder, _rclpy):
        from comanip_ros.pipeline import BalancePipeline, PipelineConfig

        sensor, output, _ = _qos()
        self.pipeline = BalancePipeline(PipelineConfig.from_parameters(talos_parameters()), types)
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


#: s: the longest wait of one spin_once in an end-to-end pass
SPIN_WAIT = 0.05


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
    while True:
        left = end - time.perf_counter()
        if left <= 0.0:
            break
        # Bounded: the comanip node's executor has nothing of the stream to wake it (its input loop
        # takes the inputs in a thread of its own), and an unbounded spin_once() waited for ever.
        spin_once(timeout_sec=min(SPIN_WAIT, left))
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
