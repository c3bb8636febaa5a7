"""Run ``comanip_node`` for real under ROS 2 and talk to it from a probe node (plain rclpy): the
node tests' face of the shared harness (``harness/``, which the node benchmarks use too).

Where ROS 2 (rclpy and the message packages) is not installed the tests that import this skip
with the reason; where ``COMANIP_REQUIRE_ROS=1`` (CI's ROS leg) they fail instead, so that a
broken ROS set-up cannot pass as skipped tests. Each test run uses its own ``ROS_DOMAIN_ID``
(unless one is set) and discovery stays on the local host.
"""

from __future__ import annotations

import os

import pytest

REQUIRED = os.environ.get("COMANIP_REQUIRE_ROS") == "1"
try:
    import rclpy  # noqa: F401
    from rclpy.executors import SingleThreadedExecutor  # noqa: F401
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: F401
except ImportError as exc:  # not a ROS 2 machine
    if REQUIRED:
        raise
    pytest.skip(f"ROS 2 is not installed ({exc}): the node tests run where ROS 2 Jazzy is sourced "
                "(source /opt/ros/jazzy/setup.bash)", allow_module_level=True)

import yaml  # noqa: E402,F401

from harness import process as _process  # noqa: E402
from harness.probe import LATCHED, RELIABLE, Inbox, Probe  # noqa: E402,F401
from harness.process import ROOT, package_installed, wait_for, write_params  # noqa: E402,F401

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))


def _unavailable(message: str) -> None:
    pytest.fail(message) if REQUIRED else pytest.skip(message)


def ros2_command() -> list:
    """The ``ros2`` command line (run with this interpreter: the runtime's script may name another)."""
    try:
        return _process.ros2_command()
    except _process.Unavailable:
        pytest.fail("ros2 is not on PATH") if REQUIRED else pytest.skip("the ros2 command is not installed")


def require_package() -> None:
    if not package_installed():
        _unavailable(_process.PACKAGE_MISSING)


class NodeProcess(_process.NodeProcess):
    """The harness's NodeProcess (see there), run from the checkout, in a session of its own; where
    ``run`` or ``launch`` cannot be (no ``ros2``, the package not installed) the test skips, or
    fails with ``COMANIP_REQUIRE_ROS=1``."""

    def require_package(self) -> None:
        require_package()

    def ros2_command(self) -> list:
        return ros2_command()


def require_ros_package(package: str) -> None:
    """Skip (fail with ``COMANIP_REQUIRE_ROS=1``) where the ROS 2 package ``package`` is not in the
    ament index (rosbag2, robot_state_publisher, diagnostic_aggregator ...)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        get_package_share_directory(package)
    except (PackageNotFoundError, ValueError):
        _unavailable(f"the ROS 2 package {package} is not installed "
                     f"(sudo apt install ros-jazzy-{package.replace('_', '-')})")
