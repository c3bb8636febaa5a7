"""``comanip_node``: the thin rclpy shell around :class:`~comanip_ros.pipeline.BalancePipeline`.

It declares the parameters (with descriptions; run-time ones writable), validates them with the
pipeline's schema, and wires subscriptions, publishers and timers to the pipeline. All the logic
lives in the pipeline, which the bag tools share and the tests exercise without ROS.

Topics: subscribes ``joint_states`` (configurable list), ``/robot_description``, each contact's
topic, odometry / IMU if configured; publishes ``~/radii``, ``~/axes``, ``~/center``,
``~/horizontal_area``, ``~/markers`` and ``/diagnostics``.
"""

from __future__ import annotations

import array
import gc
import logging
import sys

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..conversion.messages import MessageTypes
from ..exceptions import ComanipError
from ..pipeline import BalancePipeline, PipelineConfig
from ..pipeline.config import CONTACT_PARAMS, DYNAMIC, PARAMS

# BEST_EFFORT subscriptions match reliable and best-effort publishers alike.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
# What robot_state_publisher offers for /robot_description: late joiners still get it.
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)


class _RclpyLogHandler(logging.Handler):
    """Forwards the pipeline's Python log records to the node's rclpy logger (and so to /rosout)."""

    def __init__(self, logger):
        super().__init__()
        self._logger = logger

    def emit(self, record: logging.LogRecord) -> None:
        message = self.format(record)
        if record.levelno >= logging.ERROR:
            self._logger.error(message)
        elif record.levelno >= logging.WARNING:
            self._logger.warning(message)
        elif record.levelno >= logging.INFO:
            self._logger.info(message)
        else:
            self._logger.debug(message)


def _plain(value):
    """Parameter values as the schema expects them (arrays arrive as array.array)."""
    if isinstance(value, (array.array, tuple)):
        return list(value)
    return value


class ComanipNode(Node):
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
        if self.pipeline.robot is None and not self.config.robot_description_topic:
            raise ComanipError("no robot model: set robot_description, urdf_path or robot_description_topic")

        self._callback_errors = 0
        self.pub_radii = self.create_publisher(self.types.Vector3Stamped, "~/radii", OUTPUT_QOS)
        self.pub_axes = self.create_publisher(self.types.PoseStamped, "~/axes", OUTPUT_QOS)
        self.pub_center = self.create_publisher(self.types.Vector3Stamped, "~/center", OUTPUT_QOS)
        self.pub_area = self.create_publisher(self.types.Float64, "~/horizontal_area", OUTPUT_QOS)
        self.pub_markers = self.create_publisher(self.types.MarkerArray, "~/markers", OUTPUT_QOS)
        self.pub_diagnostics = self.create_publisher(self.types.DiagnosticArray, "/diagnostics", OUTPUT_QOS)

        self._subscriptions = []
        for topic in self.config.joint_states_topics:
            self._subscriptions.append(
                self.create_subscription(self.types.JointState, topic, self._guard(self._on_joint_state), SENSOR_QOS))
        if self.config.robot_description_topic:
            self._subscriptions.append(self.create_subscription(
                self.types.String, self.config.robot_description_topic, self._guard(self._on_description),
                DESCRIPTION_QOS))
        for c in self.config.contacts:
            if c.source == "always":
                continue
            cls = self.types.Bool if c.source == "bool" else self.types.WrenchStamped
            callback = self._guard(lambda msg, frame=c.frame: self.pipeline.on_contact(frame, msg, self._now()))
            self._subscriptions.append(self.create_subscription(cls, c.topic, callback, SENSOR_QOS))
        if self.config.odometry_topic:
            self._subscriptions.append(self.create_subscription(
                self.types.Odometry, self.config.odometry_topic,
                self._guard(lambda msg: self.pipeline.on_odometry(msg, self._now())), SENSOR_QOS))
        if self.config.imu_topic:
            self._subscriptions.append(self.create_subscription(
                self.types.Imu, self.config.imu_topic,
                self._guard(lambda msg: self.pipeline.on_imu(msg, self._now())), SENSOR_QOS))

        self._marker_timer = self._diagnostics_timer = None
        self._make_timers()
        # Registered last: declare_parameter() would call it for every declaration.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Everything built so far lives as long as the node: keep the cyclic collector off it, so
        # that collections on the 1 kHz path only look at the cycle's short-lived objects.
        gc.collect()
        gc.freeze()
        self.get_logger().info(
            f"comanip ready: {len(self.config.contacts)} contact(s), weighting {self.config.weighting}, "
            f"outputs in frame '{getattr(self.pipeline, 'frame_id', '') or '(model pending)'}'")

    # ------------------------------------------------------------------ parameters
    def _declare(self, name: str, default, description: str, dynamic: bool):
        descriptor = ParameterDescriptor(description=description, read_only=not dynamic)
        try:
            return _plain(self.declare_parameter(name, default, descriptor).value)
        except InvalidParameterTypeException as exc:
            raise ComanipError(f"parameter '{name}' has the wrong type: {exc} (default is {default!r})") from exc

    def _declare_parameters(self) -> dict:
        params = {p.name: self._declare(p.name, p.default, p.description, p.dynamic) for p in PARAMS}
        for frame in [f for f in params["contacts"] if f]:
            for p in CONTACT_PARAMS:
                name = f"contact.{frame}.{p.name}"
                params[name] = self._declare(name, p.default, p.description, False)
        return params

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        changes = {p.name: _plain(p.value) for p in parameters if p.name in DYNAMIC}
        if not changes:
            return SetParametersResult(successful=True, reason="")
        try:
            self.pipeline.set_parameters(changes)
        except ComanipError as exc:
            self.get_logger().warning(f"refused parameter change {changes}: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.config = self.pipeline.config
        if {"marker_rate", "diagnostics_rate"} & set(changes):
            self._make_timers()
        self.get_logger().info(f"parameters changed: {changes}")
        return SetParametersResult(successful=True, reason="")

    def _make_timers(self) -> None:
        for timer in (self._marker_timer, self._diagnostics_timer):
            if timer is not None:
                self.destroy_timer(timer)
        self._marker_timer = self.create_timer(1.0 / self.config.marker_rate, self._guard(self._publish_markers))
        self._diagnostics_timer = self.create_timer(1.0 / self.config.diagnostics_rate,
                                                    self._guard(self._publish_diagnostics))

    # ------------------------------------------------------------------ callbacks
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _guard(self, callback):
        """Any unexpected exception is logged and counted; the node keeps serving."""

        def guarded(*args):
            try:
                callback(*args)
            except Exception as exc:  # noqa: BLE001 - a bad message must not stop the node
                self._callback_errors += 1
                self.get_logger().error(f"{type(exc).__name__} in {getattr(callback, '__name__', 'callback')}: {exc}",
                                        throttle_duration_sec=5.0)

        return guarded

    def _on_joint_state(self, msg) -> None:
        result = self.pipeline.on_joint_state(msg, self._now())
        if result is not None:
            self.pub_radii.publish(result.radii)
            self.pub_axes.publish(result.axes)
            self.pub_center.publish(result.center)
            self.pub_area.publish(result.horizontal_area)

    def _on_description(self, msg) -> None:
        try:
            self.pipeline.set_robot_description(msg.data, f"topic {self.config.robot_description_topic}")
        except ComanipError as exc:
            self.get_logger().error(f"new robot description refused, keeping the previous model: {exc}")

    def _publish_markers(self) -> None:
        markers = self.pipeline.markers(self._now())
        if markers is not None:
            self.pub_markers.publish(markers)

    def _publish_diagnostics(self) -> None:
        self.pub_diagnostics.publish(self.pipeline.diagnostics(self._now()))


def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = ComanipNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ComanipError, InvalidParameterValueException) as exc:
        logging.getLogger("comanip_ros").handlers.clear()
        print(f"[comanip] error: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
