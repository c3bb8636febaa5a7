"""``comanip_node``: the thin rclpy shell around :class:`~comanip_ros.pipeline.BalancePipeline`.

It declares the parameters (with descriptions and ranges; run-time ones writable), validates them
with the pipeline's schema (unknown names included, as the bag tools do), and wires the pipeline to
ROS: the inputs (joint states, contacts, odometry, IMU) go through :class:`~.inputs.InputLoop`,
which takes them as raw CDR in send order in a thread of its own; the outputs are the topics of
:mod:`comanip_ros.pipeline.outputs` (publishers made from its table), published as the bytes of
:mod:`comanip_ros.conversion.encode` (the output bag writes the same); the markers and
diagnostics timers run in the input loop's thread too. The executor runs the parameter services,
``/robot_description`` and ``/clock``; one lock keeps the two threads from using the pipeline at once.

Topics: subscribes ``joint_states`` (configurable list), ``/robot_description``, each contact's
topic, odometry / IMU if configured; publishes the topics of ``pipeline.outputs.output_topics``
(``~/feasible/*`` advertised only while their set is selected).
"""

from __future__ import annotations

import array
import gc
import logging
import os
import signal
import sys
import threading

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterAlreadyDeclaredException,
)
from rclpy.executors import ExternalShutdownException

# Private rclpy API, on purpose: rcl's errors have no public class (rclpy raises its C extension's
# RCLError); test/test_node_rclpy_private.py fails when a ROS release changes it.
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from ..conversion.cdr import JointStateDecoder, ValueDecoder
from ..conversion.encode import CycleEncoder, diagnostic_array_bytes, marker_array_bytes
from ..conversion.messages import TYPE_NAMES, MessageTypes
from ..conversion.metrics_message import FEASIBLE_SET_CODES, metrics_bytes, metrics_message
from ..conversion.metrics_message import MSGTYPE as METRICS_MSGTYPE
from ..core.feasible_set import FeasibleSet
from ..exceptions import ComanipError
from ..pipeline import BalancePipeline, PipelineConfig
from ..pipeline.config import CONTACT_PARAMS, DYNAMIC, PARAMS, check_contact_frames
from ..pipeline.cycle_metrics import cycle_metrics
from ..pipeline.friction_supervisor import (
    FRICTION_SUPERVISION_PERIOD,
    FrictionSupervisor,
)
from ..pipeline.outputs import (
    CYCLE_TOPICS,
    DIAGNOSTICS_TOPIC,
    FEASIBLE_TOPICS,
    MARKERS_TOPIC,
    METRICS_TOPIC,
    Due,
    output_topics,
    period,
)
from ..pipeline.pipeline import excerpt
from ..pipeline.posture import PostureEvaluator, PostureRequest
from . import interrupt
from .children import end_children
from .inputs import Input, InputLoop, TakenByInputLoop

#: The evaluate service's feasible_set codes (the message's constants) and the sets they name.
FEASIBLE_SETS_OF_CODES = {code: kind for kind, code in FEASIBLE_SET_CODES.items()}

# BEST_EFFORT subscriptions match reliable and best-effort publishers alike.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
# What robot_state_publisher offers for /robot_description: late joiners still get it.
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
RCLError = _rclpy.RCLError  # what rcl raises (an unreadable parameter file ...)
#: s: the executor's longest wait. rclpy's signal thread wakes the executors (sigint guard
#: conditions) *before* it shuts the contexts down; an executor woken in between sees a valid context,
#: waits again and, with nothing of its own to wake it (our timers and inputs are the input loop's),
#: would sleep through the shutdown for ever. A bounded wait sees the shut-down context within this.
SPIN_TIMEOUT = 0.1

class _RclpyLogHandler(logging.Handler):
    """Forwards the pipeline's Python log records to the node's rclpy logger (and so to /rosout)."""

    def __init__(self, logger):
        super().__init__()
        self._rclpy_logger = logger

    def emit(self, record: logging.LogRecord) -> None:
        message = self.format(record)
        if record.levelno >= logging.ERROR:
            self._rclpy_logger.error(message)
        elif record.levelno >= logging.WARNING:
            self._rclpy_logger.warning(message)
        elif record.levelno >= logging.INFO:
            self._rclpy_logger.info(message)
        else:
            self._rclpy_logger.debug(message)


class _RclpyStore:
    """What the CDR decoders fall back to for what they do not read themselves (another encoding):
    rclpy's deserialiser, which raises for a corrupt message."""

    def __init__(self, types: MessageTypes):
        self._classes = {full: types.classes[short] for full, short in TYPE_NAMES.items()}

    def deserialize_cdr(self, raw, msgtype: str):
        return deserialize_message(bytes(raw), self._classes[msgtype])


def _plain(value):
    """Parameter values as the schema expects them (arrays arrive as array.array)."""
    if isinstance(value, (array.array, tuple)):
        return list(value)
    return value


class ComanipNode(Node):
    # Attribute names here must not shadow rclpy.node.Node's own (``_subscriptions``, ``_timers``,
    # ``_clock`` ...): a test checks it.
    def __init__(self, **kwargs):
        super().__init__("comanip", **kwargs)
        self.types = MessageTypes.from_ros()
        handler = _RclpyLogHandler(self.get_logger())
        handler.setFormatter(logging.Formatter("%(message)s"))
        py_logger = logging.getLogger("comanip_ros")
        py_logger.handlers = [handler]
        py_logger.setLevel(logging.INFO)
        py_logger.propagate = False

        params = self._declare_parameters()
        self.config = PipelineConfig.from_parameters(params)  # ParameterError: reported by main()
        self.pipeline = BalancePipeline(self.config, self.types)
        if not self.pipeline.model.loaded and not self.config.robot_description_topic:
            raise ComanipError("no robot model: set robot_description, urdf_path or robot_description_topic")
        self.pipeline_lock = threading.Lock()
        self.callback_errors = 0
        # The package's generated interfaces (a colcon build): ~/metrics and ~/evaluate; a pip install
        # of the package has none (its ROS users build it with colcon), which is said once, here.
        self.metrics_class, self.evaluate_class, missing = _interfaces()
        if missing:
            self.get_logger().warning(f"no ~/metrics and no ~/evaluate: the package's interfaces are not built "
                                      f"({missing}); build it with colcon")

        # the topics of pipeline/outputs.py: those of every set now, the feasible set's while it is
        # selected (switchable at run time); each publishes the encoder's bytes
        self.output_publishers: dict = {}
        self._update_output_publishers()
        self._cycle_publish = tuple(self.output_publishers[t.name].publish for t in CYCLE_TOPICS)
        metrics = self.output_publishers.get(METRICS_TOPIC.name)
        self._metrics_publish = None if metrics is None else metrics.publish
        self.pub_markers = self.output_publishers[MARKERS_TOPIC.name]
        self.pub_diagnostics = self.output_publishers[DIAGNOSTICS_TOPIC.name]
        # feasible_set friction: a worker process, replaced when it fails (pipeline/friction_supervisor.py)
        self.friction_supervisor = FrictionSupervisor(self._on_friction)
        self.pipeline.status_prefix = self.get_fully_qualified_name().lstrip("/")  # as diagnostic_updater
        self._encoder = CycleEncoder(getattr(self.pipeline, "frame_id", ""))

        group = TakenByInputLoop()
        self.marker_timer = self.create_timer(period(Due.MARKERS, self.config), _never_called, callback_group=group)
        self.diagnostics_timer = self.create_timer(period(Due.DIAGNOSTICS, self.config), _never_called,
                                                   callback_group=group)
        self.friction_timer = self.create_timer(FRICTION_SUPERVISION_PERIOD, _never_called, callback_group=group)
        self._update_friction_worker()
        self.input_loop = InputLoop(self.context, self._make_inputs(group), self._process_inputs,
                                    [(self.marker_timer, self._publish_markers),
                                     (self.diagnostics_timer, self._publish_diagnostics),
                                     (self.friction_timer, self._supervise_friction)], self._input_error)
        if self.evaluate_class is not None:  # answered by the executor's thread, beside the input loop's cycles
            self.posture_evaluator = PostureEvaluator()
            self.create_service(self.evaluate_class, "~/evaluate", self._on_evaluate,
                                callback_group=MutuallyExclusiveCallbackGroup())
        if self.config.robot_description_topic and not self.pipeline.model_from_parameters:
            self.create_subscription(self.types.String, self.config.robot_description_topic,
                                     self._guard(self._on_description), DESCRIPTION_QOS)
        # Registered last: declare_parameter() would call it for every declaration.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Everything built so far lives as long as the node: keep the cyclic collector off it, so
        # that collections on the 1 kHz path only look at the cycle's short-lived objects.
        gc.collect()
        gc.freeze()
        self.get_logger().info(
            f"comanip ready: {len(self.config.contacts)} contact(s), weighting {self.config.weighting}, "
            f"outputs in frame '{getattr(self.pipeline, 'frame_id', '') or '(model pending)'}'")

    def start(self) -> None:
        """Start taking inputs (the executor's spin does the rest)."""
        self.input_loop.start()

    def stop(self) -> None:
        """Stop taking inputs and end the friction worker (within about 3 s, whatever its state: a
        stopped or hung one is killed), every child process reaped; call before :meth:`destroy_node`."""
        self.input_loop.stop()
        self.friction_supervisor.close()
        left = end_children(1.0)  # a worker still starting, multiprocessing's resource tracker: none outlives us
        if left:
            self.get_logger().error(f"child processes {left} could not be reaped before the node's exit")

    # ------------------------------------------------------------------ parameters
    def _declare(self, name: str, default, param) -> object:
        descriptor = ParameterDescriptor(description=param.full_description, read_only=not param.dynamic)
        if param.range is not None and isinstance(default, float):
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(param.range[0]),
                                                                  to_value=float(param.range[1]), step=0.0)]
        elif param.range is not None and isinstance(default, int) and not isinstance(default, bool):
            descriptor.integer_range = [IntegerRange(from_value=int(param.range[0]), to_value=int(param.range[1]),
                                                     step=1)]
        try:
            value = _plain(self.declare_parameter(name, default, descriptor).value)
            # `name: []` in a parameter file has no type for rcl: it arrives unset (None). An empty list.
            return [] if value is None and isinstance(default, list) else value
        except InvalidParameterTypeException as exc:
            raise ComanipError(f"parameter '{name}' has the wrong type: {exc} (default is {default!r})") from exc
        except InvalidParameterValueException as exc:
            raise ComanipError(f"parameter '{name}': {exc}") from exc
        except ParameterAlreadyDeclaredException as exc:
            raise ComanipError(f"parameter '{name}' is given twice") from exc

    def _declare_parameters(self) -> dict:
        rclpy_own = set(self.get_parameters_by_prefix(""))  # use_sim_time, start_type_description_service ...
        params = {p.name: self._declare(p.name, p.default, p) for p in PARAMS}
        for frame in check_contact_frames(params["contacts"]):  # a repeated frame: refused before declaring
            for p in CONTACT_PARAMS:
                name = f"contact.{frame}.{p.name}"
                params[name] = self._declare(name, p.default, p)
        # Overrides of names we do not declare are dropped by rclpy without a word: hand them to the
        # schema, which refuses unknown names as it does for the bag tools. (rclpy keeps the
        # overrides in a private attribute; there is no public accessor: test_node_rclpy_private.py.)
        for name, parameter in getattr(self, "_parameter_overrides", {}).items():
            if name not in params and name not in rclpy_own and not name.startswith("qos_overrides."):
                params[name] = _plain(parameter.value)
        return params

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        changes = {p.name: _plain(p.value) for p in parameters if p.name in DYNAMIC}
        if not changes:
            return SetParametersResult(successful=True, reason="")
        with self.pipeline_lock:
            try:
                self.pipeline.set_parameters(changes)
            except ComanipError as exc:
                self.get_logger().warning(f"refused parameter change {changes}: {exc}")
                return SetParametersResult(successful=False, reason=str(exc))
            self.config = self.pipeline.config
            if "feasible_set" in changes:  # (under the lock: no cycle publishes on a publisher destroyed here)
                self._update_output_publishers()
        if "feasible_set" in changes:
            self._update_friction_worker()
        for timer, rate, due in ((self.marker_timer, "marker_rate", Due.MARKERS),
                                 (self.diagnostics_timer, "diagnostics_rate", Due.DIAGNOSTICS)):
            if rate in changes:  # the input loop waits on these timers: change them, do not replace them
                timer.timer_period_ns = int(round(1e9 * period(due, self.config)))
                timer.reset()
        self.get_logger().info(f"parameters changed: {changes}")
        return SetParametersResult(successful=True, reason="")

    def _update_output_publishers(self) -> None:
        """The publishers of the selected ``feasible_set``'s topics made (``pipeline/outputs.py``), the
        others destroyed (a topic nobody will publish on is not advertised). Called at start and, under
        the pipeline's lock, when ``feasible_set`` changes."""
        wanted = {t.name: t for t in output_topics(self.config.feasible_set)}
        for name in [n for n in self.output_publishers if n not in wanted]:
            self.destroy_publisher(self.output_publishers.pop(name))
        for name, topic in wanted.items():
            if name not in self.output_publishers:
                if topic.msgtype == METRICS_MSGTYPE:
                    if self.metrics_class is None:
                        continue  # (not built: said at start)
                    cls = self.metrics_class
                else:
                    cls = self.types.classes[TYPE_NAMES[topic.msgtype]]
                self.output_publishers[name] = self.create_publisher(cls, name, OUTPUT_QOS)
        self._feasible_publish = tuple(self.output_publishers[t.name].publish
                                       for t in FEASIBLE_TOPICS[FeasibleSet(self.config.feasible_set)])

    # ------------------------------------------------------------------ inputs
    def _make_inputs(self, group: TakenByInputLoop) -> list[Input]:
        """One raw subscription per input topic, taken by the input loop (not the executor)."""
        store = _RclpyStore(self.types)
        inputs = []

        def subscribe(cls, topic: str, handle) -> None:
            sub = self.create_subscription(cls, topic, _never_called, SENSOR_QOS, callback_group=group, raw=True)
            inputs.append(Input(sub, handle))

        for topic in self.config.joint_states_topics:
            subscribe(self.types.JointState, topic, self._joint_state_handler(JointStateDecoder(store), topic))
        for c in self.config.contacts:
            if c.source == "always":
                continue
            cls = self.types.Bool if c.source == "bool" else self.types.WrenchStamped
            decoder = ValueDecoder(store, self.types.type_name(cls))
            subscribe(cls, c.topic, self._value_handler(decoder, c.topic, "contact",
                                                        lambda value, now, f=c.frame:
                                                        self.pipeline.on_contact_value(f, value, now)))
        if self.config.odometry_topic:
            decoder = ValueDecoder(store, "nav_msgs/msg/Odometry")
            subscribe(self.types.Odometry, self.config.odometry_topic,
                      self._value_handler(decoder, self.config.odometry_topic, "base",
                                          lambda values, now: self.pipeline.on_odometry_values(*values, now)))
        if self.config.imu_topic:
            decoder = ValueDecoder(store, "sensor_msgs/msg/Imu")
            subscribe(self.types.Imu, self.config.imu_topic,
                      self._value_handler(decoder, self.config.imu_topic, "base",
                                          lambda values, now: self.pipeline.on_imu_values(*values, now)))
        return inputs

    def _joint_state_handler(self, decoder: JointStateDecoder, topic: str):
        pipeline = self.pipeline
        publishers = self._cycle_publish

        def handle(raw: bytes, now: float) -> None:
            try:
                sample = decoder.decode(raw)
            except Exception as exc:  # noqa: BLE001 - whatever the deserialiser raises for a corrupt message
                pipeline.reject_input("undecodable", f"undecodable JointState on {topic}: {excerpt(exc)}")
                return
            result = pipeline.on_joint_state(sample, now, messages=False)
            if result is not None:
                encoder = self._encoder
                if encoder.frame_id != pipeline.frame_id:  # a new model: a new root link
                    encoder = self._encoder = CycleEncoder(pipeline.frame_id)
                for publish, data in zip(publishers, encoder.cycle(result)):
                    publish(data)
                config = pipeline.config
                if self._metrics_publish is not None:
                    self._metrics_publish(metrics_bytes(cycle_metrics(result, config, pipeline.frame_id,
                                                                      friction=pipeline.fresh_friction(now))))
                if config.feasible_set == FeasibleSet.TORQUE:
                    for publish, data in zip(self._feasible_publish, encoder.feasible(result, config.marker_scale)):
                        publish(data)
                elif config.feasible_set == FeasibleSet.FRICTION and pipeline.friction_due(now):
                    if self.friction_supervisor.submit(result):
                        pipeline.asked_friction(now)

        return handle

    def _value_handler(self, decoder: ValueDecoder, topic: str, reason: str, take):
        pipeline = self.pipeline

        def handle(raw: bytes, now: float) -> None:
            try:
                value = decoder.decode(raw)
            except Exception as exc:  # noqa: BLE001 - whatever the deserialiser raises for a corrupt message
                pipeline.reject_input(reason, f"undecodable message on {topic}: {excerpt(exc)}")
                return
            take(value, now)

        return handle

    def _process_inputs(self, batch: list) -> None:
        """A batch of input messages in send order (the input loop's thread)."""
        with self.pipeline_lock:
            now = self._now()
            for handle, raw in batch:
                handle(raw, now)

    def _input_error(self, exc: BaseException) -> None:
        self.callback_errors += 1
        self.get_logger().error(f"{type(exc).__name__} in the input loop: {excerpt(exc, 200)}",
                                throttle_duration_sec=5.0)

    # ------------------------------------------------------------------ executor callbacks
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _guard(self, callback):
        """Any unexpected exception is logged and counted; the node keeps serving."""

        def guarded(*args):
            try:
                callback(*args)
            except Exception as exc:  # noqa: BLE001 - a bad message must not stop the node
                self.callback_errors += 1
                self.get_logger().error(f"{type(exc).__name__} in {getattr(callback, '__name__', 'callback')}: "
                                        f"{excerpt(exc, 200)}", throttle_duration_sec=5.0)

        return guarded

    # ------------------------------------------------------------------ the friction set
    def _update_friction_worker(self) -> None:
        """A worker while ``feasible_set`` is ``friction`` (made again for a new model), none otherwise;
        never waits for a process (a parameter call answers at once)."""
        self.friction_supervisor.update(self.pipeline.model, self.pipeline.config)

    def _supervise_friction(self) -> None:
        """The friction worker's watchdog (the input loop's thread, every FRICTION_SUPERVISION_PERIOD):
        what went wrong is logged and reported in the diagnostics."""
        message = self.friction_supervisor.supervise(self.pipeline.config)
        if message:
            self.get_logger().error(message)
            with self.pipeline_lock:
                self.pipeline.friction_error = message

    def _on_friction(self, meta, numbers, error: str) -> None:
        """A friction set from the worker (its results thread), with what it was asked for: the
        generation and the cycle. Kept for the diagnostics and markers and published, unless it
        belongs to an earlier generation (another feasible_set or model since)."""
        with self.pipeline_lock:
            if not self.friction_supervisor.accepts(meta) or self.pipeline.config.feasible_set != FeasibleSet.FRICTION:
                return
            cycle = meta.cycle
            if numbers is None:
                self.pipeline.friction_error = error
                if error:
                    self.get_logger().error(f"friction set: {error}", throttle_duration_sec=10.0)
                return
            self.pipeline.set_friction(numbers, cycle)
            data = self._encoder.friction(numbers, self.pipeline.config.marker_scale)
            # Published under the lock: a switch of feasible_set (which takes it) cannot come between
            # the check above and the publication.
            try:
                for publish, message in zip(self._feasible_publish, data):
                    publish(message)
            except RCLError:
                if self.context.ok():  # (after a shutdown: "publisher's context is invalid", not an error)
                    raise

    # ------------------------------------------------------------------ the evaluate service
    def _on_evaluate(self, request, response):
        """``~/evaluate``: one posture, with the contacts to assume, evaluated with the node's model and
        parameters on parts of its own (``pipeline/posture.py``): the cycles, ``~/metrics`` and every other
        output stay as they were. A bad request answers ``success = false`` and its reason."""
        codes = FEASIBLE_SETS_OF_CODES
        js = request.joint_state
        pipeline = self.pipeline
        try:
            if request.feasible_set not in codes:
                raise ComanipError(f"feasible_set {request.feasible_set} is none of "
                                   + ", ".join(f"{kind.name}={code}" for code, kind in codes.items()))
            o, t = request.base_orientation, request.base_twist
            posture = PostureRequest(
                tuple(js.name), list(js.position), list(js.velocity), tuple(request.contacts),
                (o.x, o.y, o.z, o.w) if request.has_base_orientation else None,
                (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z)
                if request.has_base_twist else None,
                codes[request.feasible_set], js.header.stamp)
            model, config = pipeline.model, pipeline.config  # (each replaced whole: read once)
            answer = self.posture_evaluator.evaluate(model, config, posture, self.types, pipeline.model_error)
            if answer.success and answer.result is not None:
                fields = cycle_metrics(answer.result, config, model.frame_id, answer.feasible_set, answer.friction)
                response.metrics = metrics_message(self.metrics_class, fields, self.types)
            response.success, response.reason = answer.success, answer.reason or "ok"
        except Exception as exc:  # noqa: BLE001 - a request never takes the node down
            self.callback_errors += 1
            response.success, response.reason = False, excerpt(exc, 200)
        if not response.success:
            self.get_logger().info(f"~/evaluate refused: {response.reason}", throttle_duration_sec=1.0)
        return response

    def _on_description(self, msg) -> None:
        source = f"topic {self.config.robot_description_topic}"
        try:
            model = self.pipeline.load_description(msg.data, source)  # slow: outside the lock
        except ComanipError as exc:
            with self.pipeline_lock:
                self.pipeline.reject_input("description", str(exc))
            self.get_logger().error(f"new robot description refused, keeping the previous model: {exc}")
            return
        if model is not None:
            with self.pipeline_lock:
                self.pipeline.install_model(model)
            self._update_friction_worker()

    def _publish_markers(self) -> None:  # (the input loop's thread, between two batches)
        with self.pipeline_lock:
            markers = self.pipeline.marker_set(self._now())
        if markers is not None:  # as bytes: a feasible set's mesh as Point objects took 10 ms
            self.pub_markers.publish(marker_array_bytes(markers))

    def _publish_diagnostics(self) -> None:
        state = self.friction_supervisor.state
        with self.pipeline_lock:
            self.pipeline.friction_worker_state = state
            diagnostics = self.pipeline.diagnostics(self._now())
        self.pub_diagnostics.publish(diagnostic_array_bytes(diagnostics))


def _never_called(*args) -> None:
    raise AssertionError("the input loop takes these subscriptions and timers, not the executor")


def _rcl_error_line(exc: BaseException) -> str:
    """rcl's error (``failed to initialize rcl: Couldn't parse params file: ..., at parser.c:271, at ...``)
    without the C source positions, on one line."""
    text = " ".join(str(exc).split())
    return text.split(", at /")[0].split(" at /")[0]


def _interfaces() -> tuple:
    """``(BalanceMetrics, EvaluatePosture, '')``: the package's generated interfaces, or ``(None, None, why)``
    where they are not built (the package installed by pip, beside a sourced ROS)."""
    try:
        from comanip_ros.msg import BalanceMetrics
        from comanip_ros.srv import EvaluatePosture
    except ImportError as exc:
        return None, None, str(exc)
    return BalanceMetrics, EvaluatePosture, ""


def _spin(node: Node) -> None:
    """``rclpy.spin(node)`` with bounded waits (:data:`SPIN_TIMEOUT`): returns once the context is
    shut down, even when the signal's wake-up came before the shutdown (see :data:`SPIN_TIMEOUT`),
    and at once when a signal shut it down before the spin began (rclpy's global executor is then
    None: it is dropped on shutdown)."""
    if not node.context.ok():
        return
    executor = rclpy.get_global_executor()
    if executor is None:
        return
    try:
        executor.add_node(node)
        try:
            while executor.context.ok():
                executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        finally:
            executor.remove_node(node)
    except Exception:  # noqa: BLE001 - the signal thread's shutdown of the executor raced the spin
        if node.context.ok():
            raise


#: The signals that end the node cleanly: rclpy's own two, and the hang-up of a closed terminal.
_STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


def _stop_on_hang_up() -> None:
    """SIGHUP (the terminal the node runs in closed, an ssh session lost) ends the node as SIGTERM does:
    rclpy handles only SIGINT and SIGTERM, and SIGHUP's default kills the process without its cleanup.
    The handler sends the process a SIGTERM, which takes rclpy's own path. (Not rclpy's shutdown from
    the handler: it runs between two bytecodes of the main thread, which may hold the context's lock
    at that moment, in ``Context.ok()``, and the lock is not reentrant.)"""
    if hasattr(signal, "SIGHUP") and signal.getsignal(signal.SIGHUP) is signal.SIG_DFL:  # (nohup: ignored)
        signal.signal(signal.SIGHUP, lambda signum, frame: os.kill(os.getpid(), signal.SIGTERM))


def main(args=None) -> int:
    try:
        return _run(args)
    except KeyboardInterrupt:  # a second Ctrl-C before the shutdown could ignore it: still a clean end
        return 0


def _run(args) -> int:
    ctrl_c = interrupt.install()  # (before rclpy.init, which chains its handler to this one)
    try:
        rclpy.init(args=args)  # SIGINT and SIGTERM shut the context down: _spin() returns, exit code 0
    except RCLError as exc:  # a parameter file rcl cannot open or parse, bad --ros-args
        print(f"[comanip] error: {_rcl_error_line(exc)}", file=sys.stderr)
        return 2
    ctrl_c.rclpy_runs()
    _stop_on_hang_up()
    node = None
    code = 0
    try:
        node = ComanipNode()
        node.start()
        _spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ComanipError, InvalidParameterValueException, RCLError) as exc:
        # A signal that shuts the context down while the node is built or starts makes rcl fail
        # ("publisher's context is invalid", "failed to initialize wait set: the given context is
        # not valid": seen in CI on SIGTERM): that is the requested shutdown, not an error.
        if rclpy.ok():
            logging.getLogger("comanip_ros").handlers.clear()
            text = _rcl_error_line(exc) if isinstance(exc, RCLError) else str(exc)
            print(f"[comanip] error: {text}", file=sys.stderr)
            code = 2
    finally:
        # The first signal ended the spin; a second one (Ctrl-C in a terminal reaches the node, and
        # ros2 launch forwards another) must not interrupt the shutdown with a KeyboardInterrupt.
        for signum in _STOP_SIGNALS:
            signal.signal(signum, signal.SIG_IGN)
        if node is not None:
            node.stop()
            node.destroy_node()
        if code == 0:  # (also when a signal came while the node was being built)
            try:  # the logger may be shut down already, and a killed ros2 launch takes the pipe with it
                print("[comanip] stopped", file=sys.stderr, flush=True)
            except OSError:
                pass
        try:
            rclpy.try_shutdown()
        except RCLError:  # "rcl_shutdown already called": the signal thread's shutdown came first
            pass
    return code


if __name__ == "__main__":
    sys.exit(main())
