"""The private rclpy API the node relies on (docs/architecture.md, "The node shell thin"), checked
under a real ROS 2 so that a release that changes it fails here, by name, not as a silent node:

- ``rclpy.impl.implementation_singleton.rclpy_implementation.RCLError`` (ros/node.py): what rcl
  raises (rcl's errors have no public class), e.g. for a parameter file it cannot parse;
- its ``WaitSet`` with a subscription handle's ``take_message(type, raw)`` and a timer handle's
  ``is_timer_ready`` / ``call_timer`` (ros/inputs.py): one wait on every input, raw CDR taken with
  its source timestamp (rclpy's executor has no public path that takes raw messages in one wait);
- ``Node._parameter_overrides`` (ros/node.py): the overrides rclpy keeps of undeclared names.

Truth: a message published here and rclpy's public serialiser. Skipped without ROS 2 (rosnode.py).
"""

from __future__ import annotations

import time

import pytest

from rosnode import RELIABLE  # noqa: I100 - skips first

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402


@pytest.fixture
def context():
    made = Context()
    rclpy.init(context=made)
    yield made
    rclpy.try_shutdown(context=made)


def test_rcl_error_is_what_rcl_raises_for_an_unparsable_parameter_file(tmp_path):
    assert issubclass(_rclpy.RCLError, Exception)
    bad = tmp_path / "bad.yaml"
    bad.write_text("comanip: {ros__parameters: [unclosed\n")
    made = Context()
    with pytest.raises(_rclpy.RCLError, match="params"):
        rclpy.init(args=["--ros-args", "--params-file", str(bad)], context=made)
    rclpy.try_shutdown(context=made)


def test_the_wait_set_takes_raw_messages_with_their_source_timestamp(context):
    node = Node("comanip_private_api_probe", context=context)
    try:
        sub = node.create_subscription(Float64, "/test/private_api", lambda msg: None, RELIABLE, raw=True)
        pub = node.create_publisher(Float64, "/test/private_api", RELIABLE)
        timer = node.create_timer(0.01, lambda: None)
        assert all(hasattr(_rclpy.WaitSet, name) for name in
                   ("clear_entities", "add_subscription", "add_timer", "add_guard_condition", "wait")), \
            "rclpy's WaitSet changed: ros/inputs.py InputLoop uses these"
        with context.handle, sub.handle, timer.handle:
            wait_set = _rclpy.WaitSet(1, 0, 1, 0, 0, 0, context.handle)  # the argument order InputLoop uses
            deadline = time.monotonic() + 10.0
            while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
                time.sleep(0.01)
            sent = Float64(data=2.5)
            before = time.time_ns()
            pub.publish(sent)
            taken = None
            while taken is None and time.monotonic() < deadline:
                wait_set.clear_entities()
                wait_set.add_subscription(sub.handle)
                wait_set.add_timer(timer.handle)
                wait_set.wait(100_000_000)
                taken = sub.handle.take_message(sub.msg_type, True)
            assert taken is not None, "no message taken through the private WaitSet within 10 s"
            raw, info = taken
            assert bytes(raw) == serialize_message(sent)
            assert abs(info["source_timestamp"] - before) < 5e9  # ns, the publisher's clock
            assert sub.handle.take_message(sub.msg_type, True) is None  # one message sent, one taken
            assert until_ready(timer.handle, deadline), "the timer handle never became ready"
            timer.handle.call_timer()
    finally:
        node.destroy_node()


def until_ready(handle, deadline: float) -> bool:
    while time.monotonic() < deadline:
        if handle.is_timer_ready():
            return True
        time.sleep(0.005)
    return False


def test_the_parameter_overrides_of_undeclared_names_are_kept(context):
    node = Node("comanip_private_api_overrides", context=context,
                cli_args=["--ros-args", "-p", "not_declared_anywhere:=3"])
    try:
        overrides = getattr(node, "_parameter_overrides", None)
        assert isinstance(overrides, dict), "rclpy no longer keeps _parameter_overrides: the node's unknown-name check"
        assert overrides["not_declared_anywhere"].value == 3
    finally:
        node.destroy_node()
