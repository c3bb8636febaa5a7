"""Run ``comanip_node`` for real under ROS 2 and talk to it from a probe node (plain rclpy).

Where ROS 2 (rclpy and the message packages) is not installed the tests that import this skip
with the reason; where ``COMANIP_REQUIRE_ROS=1`` (CI's ROS leg) they fail instead, so that a
broken ROS set-up cannot pass as skipped tests. Each test run uses its own ``ROS_DOMAIN_ID``
(unless one is set) and discovery stays on the local host.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

REQUIRED = os.environ.get("COMANIP_REQUIRE_ROS") == "1"
try:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
except ImportError as exc:  # not a ROS 2 machine
    if REQUIRED:
        raise
    pytest.skip(f"ROS 2 is not installed ({exc}): the node tests run where ROS 2 Jazzy is sourced "
                "(source /opt/ros/jazzy/setup.bash)", allow_module_level=True)

import yaml  # noqa: E402

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))

ROOT = Path(__file__).resolve().parent.parent
RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def ros2_command() -> list:
    """The ``ros2`` command line (run with this interpreter: the runtime's script may name another)."""
    import shutil

    ros2 = shutil.which("ros2")
    if ros2 is None:
        pytest.fail("ros2 is not on PATH") if REQUIRED else pytest.skip("the ros2 command is not installed")
    return [sys.executable, ros2]


def package_installed() -> bool:
    """Whether ``comanip_ros`` is in the ament index (a sourced colcon workspace): ``ros2 run`` and
    ``ros2 launch`` need it."""
    try:
        from ament_index_python.packages import get_package_share_directory

        get_package_share_directory("comanip_ros")
        return True
    except Exception:  # noqa: BLE001 - PackageNotFoundError or no ament_index
        return False


def require_package() -> None:
    if not package_installed():
        message = ("comanip_ros is not installed in a sourced workspace (colcon build, then source "
                   "install/setup.bash): ros2 run and ros2 launch cannot find it")
        pytest.fail(message) if REQUIRED else pytest.skip(message)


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


def wait_for(predicate, timeout: float = 15.0, every=None, period: float = 0.01) -> bool:
    """Poll ``predicate`` until true or ``timeout`` (s); ``every()`` is called each round (publish)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if every is not None:
            every()
        if predicate():
            return True
        time.sleep(period)
    return bool(predicate())


def write_params(params: dict, directory: Path, name: str = "params.yaml") -> Path:
    """A ROS 2 parameter file for the node (``/**`` block) with ``params`` (nested or dotted)."""
    path = Path(directory) / name
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=False))
    return path


class NodeProcess:
    """``comanip_node`` in a process of its own: started with a parameter file, stopped by a signal.

    ``how``: ``module`` (``python -m comanip_ros.ros.node``, needs no workspace), ``run``
    (``ros2 run comanip_ros comanip_node``) or ``launch`` (``ros2 launch comanip_ros
    comanip.launch.py``, ``launch_args`` as ``key:=value``).
    """

    def __init__(self, params=None, *, how: str = "module", namespace: str = "", ros_args=(), launch_args=(),
                 env=None):
        self.tmp = Path(tempfile.mkdtemp(prefix="comanip_node_"))
        self.log_path = self.tmp / "output.log"
        self.namespace = namespace
        self.leftovers: list = []
        args = []
        if params is not None:
            path = params if isinstance(params, Path) else write_params(params, self.tmp)
            args += ["--params-file", str(path)]
        if namespace and how != "launch":
            args += ["-r", f"__ns:={namespace}"]
        args += list(ros_args)
        if how == "module":
            cmd = [sys.executable, "-m", "comanip_ros.ros.node", "--ros-args", *args]
        elif how == "run":
            require_package()
            cmd = [*ros2_command(), "run", "comanip_ros", "comanip_node", "--ros-args", *args]
        elif how == "launch":
            require_package()
            cmd = [*ros2_command(), "launch", "comanip_ros", "comanip.launch.py", *launch_args]
        else:
            raise ValueError(how)
        self.cmd = cmd
        self._log = open(self.log_path, "wb")
        environment = dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0", **(env or {}))
        # A session of its own: a signal can go to the whole group, as Ctrl-C in a terminal does.
        self.process = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, cwd=str(ROOT),
                                        env=environment, start_new_session=True)

    @property
    def name(self) -> str:
        return f"{self.namespace.rstrip('/')}/comanip" if self.namespace else "/comanip"

    def topic(self, suffix: str) -> str:
        return f"{self.name}/{suffix}"

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait_output(self, text: str, timeout: float = 30.0) -> bool:
        return wait_for(lambda: text in self.output() or self.process.poll() is not None, timeout, period=0.05) \
            and text in self.output()

    def alive(self) -> bool:
        return self.process.poll() is None

    def send(self, sig: int, group: bool = False) -> None:
        if group:
            os.killpg(self.process.pid, sig)
        else:
            self.process.send_signal(sig)

    def wait(self, timeout: float = 20.0):
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def group_members(self) -> list:
        """The live processes of the node's process group (its session: the node, ros2 run or
        launch and what they started), zombies left out."""
        import psutil

        members = []
        for p in psutil.process_iter(["status"]):
            try:
                if os.getpgid(p.pid) == self.process.pid and p.info["status"] != psutil.STATUS_ZOMBIE:
                    members.append(p)
            except (ProcessLookupError, PermissionError, psutil.Error):
                pass
        return members

    def stop(self, sig: int = signal.SIGINT, group: bool = False, timeout: float = 20.0, repeat: int = 1):
        """Send ``sig`` (``repeat`` times, 20 ms apart), wait until every process of the group has
        ended, and return the exit code of the process started (None: it did not end). What is
        still running after ``timeout`` is killed and listed in ``self.leftovers``."""
        for k in range(repeat):
            if self.process.poll() is None:
                if k:
                    time.sleep(0.02)
                self.send(sig, group)
        code = self.wait(timeout)
        wait_for(lambda: not self.group_members(), timeout, period=0.05)
        self.leftovers = [" ".join(p.cmdline()) for p in self.group_members()]
        if code is None or self.leftovers:
            try:
                os.killpg(self.process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.process.wait(5)
        self._log.close()
        return code

    def __enter__(self) -> "NodeProcess":
        return self

    def __exit__(self, *exc) -> None:
        if self.process.poll() is None:
            self.stop()
        elif not self._log.closed:
            self._log.close()

