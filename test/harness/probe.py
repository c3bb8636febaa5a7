"""A probe node of one's own (plain rclpy, spun in a thread, in a context of its own) and the
inboxes of the topics it takes. Needs rclpy."""

from __future__ import annotations

import os
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class Inbox:
    """Messages of one topic as they arrive (thread-safe), with their arrival times."""

    def __init__(self):
        self._lock = threading.Lock()
        self.messages: list = []
        self.times: list = []

    def __call__(self, msg) -> None:
        with self._lock:
            self.messages.append(msg)
            self.times.append(time.monotonic())

    def __len__(self) -> int:
        with self._lock:
            return len(self.messages)

    def last(self):
        with self._lock:
            return self.messages[-1] if self.messages else None

    def all(self) -> list:
        with self._lock:
            return list(self.messages)

    def clear(self) -> None:
        with self._lock:
            self.messages.clear()
            self.times.clear()


class Probe:
    """A node of the test's own, spun in a thread, in a context of its own."""

    _count = 0

    def __init__(self):
        Probe._count += 1
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(f"comanip_probe_{os.getpid()}_{Probe._count}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shut down
            pass

    def subscribe(self, cls, topic: str, qos=RELIABLE) -> Inbox:
        inbox = Inbox()
        self.node.create_subscription(cls, topic, inbox, qos)
        return inbox

    def publisher(self, cls, topic: str, qos=RELIABLE):
        return self.node.create_publisher(cls, topic, qos)

    def call(self, srv_type, service: str, request, timeout: float = 10.0):
        client = self.node.create_client(srv_type, service)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise AssertionError(f"service {service} not available")
            future = client.call_async(request)
            end = time.monotonic() + timeout
            while not future.done() and time.monotonic() < end:
                time.sleep(0.01)
            if not future.done():
                raise AssertionError(f"no answer from {service}")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def set_parameters(self, node: str, **values) -> list:
        """``SetParameters`` on ``node`` (its full name): the results, one per parameter."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return self.call(SetParameters, f"{node}/set_parameters", request).results

    def get_parameters(self, node: str, *names) -> list:
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        result = self.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=list(names)))
        return [parameter_value_to_python(v) for v in result.values]

    def list_parameters(self, node: str) -> list:
        from rcl_interfaces.srv import ListParameters

        return list(self.call(ListParameters, f"{node}/list_parameters", ListParameters.Request()).result.names)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(5.0)
