"""``comanip_node`` (or another process of a ROS 2 run) in a process of its own: its command line
(module, ``ros2 run``, ``ros2 launch``, or a command given), its parameter file, its log, a supervised
stop by a signal, its process group cleaned up. Neither rclpy nor pytest is imported here."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional

ROOT = Path(__file__).resolve().parents[2]


class Unavailable(RuntimeError):
    """What a NodeProcess needs is not here (the ``ros2`` command, the package in the ament index)."""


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


def wait_matched(publishers, timeout: float = 10.0) -> bool:
    """Wait until every one of ``publishers`` (rclpy publishers) has a subscription matched."""
    return wait_for(lambda: all(p.get_subscription_count() > 0 for p in publishers), timeout, period=0.05)


def write_params(params: dict, directory: Path, name: str = "params.yaml") -> Path:
    """A ROS 2 parameter file for the node (``/**`` block) with ``params`` (nested or dotted)."""
    import yaml

    path = Path(directory) / name
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=False))
    return path


def ros2_command() -> list:
    """The ``ros2`` command line (run with this interpreter: the runtime's script may name another)."""
    ros2 = shutil.which("ros2")
    if ros2 is None:
        raise Unavailable("ros2 is not on PATH")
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


PACKAGE_MISSING = ("comanip_ros is not installed in a sourced workspace (colcon build, then source "
                   "install/setup.bash): ros2 run and ros2 launch cannot find it")


def require_package() -> None:
    if not package_installed():
        raise Unavailable(PACKAGE_MISSING)


class ChildProcess:
    """A command in a process of its own, its stdout and stderr in ``log_path`` (or stdout a pipe),
    stopped by a signal.

    ``own_session``: a session of its own, so that a signal can go to the whole group, as Ctrl-C in a
    terminal does (otherwise it shares this process's group: Ctrl-C here reaches it too).
    ``unbuffered``: ``PYTHONUNBUFFERED=1`` and ``RCUTILS_COLORIZED_OUTPUT=0`` in its environment (its
    output as it comes, without colour codes); ``env``: more variables. Without either the
    environment is this process's, as it is. ``stdin``, ``stdout``, ``text``: as ``subprocess.Popen``'s
    (stdout by default the log; stderr always the log).
    """

    def __init__(self, cmd: list, log_path: Path, *, cwd=ROOT, env=None, unbuffered: bool = True,
                 own_session: bool = True, stdin=None, stdout=None, text: bool = False):
        self.cmd = list(cmd)
        self.log_path = Path(log_path)
        self.leftovers: list = []
        self._log = open(self.log_path, "wb")
        environment = None
        if unbuffered or env:
            environment = dict(os.environ, **({"PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0"}
                                              if unbuffered else {}), **(env or {}))
        if stdout is None:
            stdout, stderr = self._log, subprocess.STDOUT
        else:
            stderr = self._log
        self.process = subprocess.Popen(self.cmd, stdin=stdin, stdout=stdout, stderr=stderr, cwd=str(cwd),
                                        env=environment, start_new_session=own_session, text=text)

    @property
    def pid(self) -> int:
        return self.process.pid

    @property
    def log(self):
        """The log's file object (closed when the process is stopped)."""
        return self._log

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
        """The live processes of the process group (its session, with ``own_session``: the node,
        ros2 run or launch and what they started), zombies left out."""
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

    def end(self, sig: int = signal.SIGINT, timeout: float = 10.0, term_timeout: float = 5.0):
        """``sig`` to the process alone, then SIGTERM after ``timeout`` s, then SIGKILL after
        ``term_timeout`` more: its exit code, or what it took (a string). The log stays open."""
        p = self.process
        if p.poll() is None:
            p.send_signal(sig)
        try:
            return p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.terminate()
            try:
                return f"{signal.Signals(sig).name} ignored {timeout:g} s; SIGTERM: {p.wait(timeout=term_timeout)}"
            except subprocess.TimeoutExpired:
                p.kill()
                return "killed"

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        if self.process.poll() is None:
            self.stop()
        elif not self._log.closed:
            self._log.close()


class NodeProcess(ChildProcess):
    """``comanip_node`` in a process of its own: started with a parameter file, stopped by a signal.

    ``how``: ``module`` (``python -m comanip_ros.ros.node``, needs no workspace; ``command``: another
    command in its place, e.g. a colcon-installed ``comanip_node``), ``run`` (``ros2 run comanip_ros
    comanip_node``) or ``launch`` (``ros2 launch comanip_ros <launch_file>``, ``launch_args`` as
    ``key:=value``; ``namespace`` is then only what the launch was given, for ``name`` and ``topic``).
    ``params``: a dict (written as a parameter file) or the Path of one. The log and the parameter
    file go to ``directory`` (a new temporary directory by default), the log named ``log_name``.
    The rest as :class:`ChildProcess`'s (by default: run from the checkout, in a session of its own).
    """

    def __init__(self, params=None, *, how: str = "module", namespace: str = "", ros_args=(), launch_args=(),
                 env=None, launch_file: str = "comanip.launch.py", command: Optional[list] = None,
                 directory: Optional[Path] = None, log_name: str = "output.log", **kwargs):
        self.tmp = Path(directory) if directory is not None else Path(tempfile.mkdtemp(prefix="comanip_node_"))
        self.namespace = namespace
        args = []
        if params is not None:
            path = params if isinstance(params, Path) else write_params(params, self.tmp)
            args += ["--params-file", str(path)]
        if namespace and how != "launch":
            args += ["-r", f"__ns:={namespace}"]
        args += list(ros_args)
        if how == "module":
            cmd = [*(command or [sys.executable, "-m", "comanip_ros.ros.node"]), "--ros-args", *args]
        elif how == "run":
            self.require_package()
            cmd = [*self.ros2_command(), "run", "comanip_ros", "comanip_node", "--ros-args", *args]
        elif how == "launch":
            self.require_package()
            cmd = [*self.ros2_command(), "launch", "comanip_ros", launch_file, *launch_args]
        else:
            raise ValueError(how)
        super().__init__(cmd, self.tmp / log_name, env=env, **kwargs)

    # What ``run`` and ``launch`` need; a test harness makes them skip or fail the test instead.
    def require_package(self) -> None:
        require_package()

    def ros2_command(self) -> list:
        return ros2_command()

    @property
    def name(self) -> str:
        return f"{self.namespace.rstrip('/')}/comanip" if self.namespace else "/comanip"

    def topic(self, suffix: str) -> str:
        return f"{self.name}/{suffix}"
