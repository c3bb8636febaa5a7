"""The node's friction set for a shift beside a robot, under a real ROS 2: each set belongs to its own
cycle, a switch of set drops what is in flight, a dead, stopped or hung worker is reported and
replaced, Ctrl-C ends the node whatever the worker's state, parameter calls answer at once, and
several nodes' diagnostics can be told apart.

Truth: the core's friction sets of the published states (computed in this process), the node's
stamps, its process tree (psutil) and exit codes. Skipped without ROS 2 (see rosnode.py).
"""

from __future__ import annotations

import signal
import statistics
import threading
import time

import numpy as np
import pytest

from rosnode import NodeProcess, wait_for  # noqa: I100 - skips first
from test_node_ros import joint_state, odometry, statuses, talos_params

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PolygonStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool, Float64  # noqa: E402

from comanip_ros import ManipulabilityAnalyzer  # noqa: E402
from comanip_ros.core.robots import PRESETS  # noqa: E402

FEET = ("left_sole_link", "right_sole_link")
MARKER_SCALE = 0.002  # marker_scale's default: the polygon's metres per m/s^2


class Stream:
    """Publishes a Talos state from a thread of its own at ``rate`` Hz: the feet in contact as
    ``left(k)`` and ``right(k)`` say for the k-th joint state (stamped (7 s, k ns)), their Bools sent
    just before the joint state they hold for."""

    def __init__(self, probe, robot, q, rate: float = 500.0, right=lambda k: True, joint_topic="/joint_states",
                 left=lambda k: True):
        self.robot, self.q, self.period, self.left, self.right = robot, q, 1.0 / rate, left, right
        self.joints = probe.publisher(JointState, joint_topic)
        self.contacts = [probe.publisher(Bool, f"/test/contact/{f}") for f in FEET]
        self.odom = probe.publisher(Odometry, "/test/odom")
        self.count = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        due = time.monotonic()
        while not self._stop.is_set():
            k = self.count = self.count + 1
            self.contacts[0].publish(Bool(data=bool(self.left(k))))
            self.contacts[1].publish(Bool(data=bool(self.right(k))))
            self.odom.publish(odometry((0.0, 0.0, 0.0, 1.0)))
            self.joints.publish(joint_state(self.robot, self.q, stamp=(7, k)))
            due += self.period
            time.sleep(max(0.0, due - time.monotonic()))

    def __enter__(self) -> "Stream":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(5.0)


def shoelace(polygon: PolygonStamped) -> float:
    """The area of a horizontal polygon message, in (m/s^2)^2 (its points are in m of marker)."""
    xy = np.array([[p.x, p.y] for p in polygon.polygon.points]) / MARKER_SCALE
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def friction_workers(node) -> list:
    """The node's friction worker processes (multiprocessing's spawned children), zombies included."""
    import psutil

    try:
        children = psutil.Process(node.process.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    found = []
    for child in children:
        try:
            if "spawn_main" in " ".join(child.cmdline()) or child.status() == psutil.STATUS_ZOMBIE:
                found.append(child)
        except psutil.Error:
            pass
    return found


def live_worker(node):
    import psutil

    live = [p for p in friction_workers(node) if p.status() != psutil.STATUS_ZOMBIE]
    return live[0] if len(live) == 1 else None


def friction_status(diagnostics, name: str = "comanip: friction set"):
    return statuses(diagnostics).get(name)


@pytest.fixture(scope="module")
def talos_areas(talos):
    """The friction set's horizontal area of the standing Talos in double and in left-foot support."""
    robot, q = talos
    left, right = PRESETS["talos"].contacts
    assert (left.frame, right.frame) == FEET
    both = ManipulabilityAnalyzer(robot, [left, right]).compute(q).friction.horizontal.area
    single = ManipulabilityAnalyzer(robot, [left]).compute(q).friction.horizontal.area
    assert abs(both - single) > 0.1 * both  # tell apart at a glance
    return {True: both, False: single}


def test_each_friction_set_is_the_set_of_its_own_cycle(probe, talos, talos_areas):
    """The right foot toggled on every joint state at 500 Hz: every published friction polygon, stamped
    with a joint state, has the area of the contacts the node evaluated that very joint state with (its
    ~/radii of the same stamp say which), and no cycle is stamped twice: the cycle travels with the
    request and comes back with its result. (Which contacts a joint state meets is the input loop's
    business: a Bool sent just before may reach it just after; the radii tell.)"""
    from geometry_msgs.msg import Vector3Stamped

    robot, q = talos
    left, right = PRESETS["talos"].contacts
    radii_of = {True: ManipulabilityAnalyzer(robot, [left, right]).compute(q).radii,
                False: ManipulabilityAnalyzer(robot, [left]).compute(q).radii}
    with NodeProcess(talos_params(feasible_set="friction", feasible_rate=250.0)) as node:
        polygons = probe.subscribe(PolygonStamped, node.topic("feasible/horizontal_polygon"))
        radii = probe.subscribe(Vector3Stamped, node.topic("radii"))
        with Stream(probe, robot, q, 500.0, right=lambda k: k % 2 == 0):
            assert wait_for(lambda: len(polygons) > 5, 40.0), node.output()
            polygons.clear()
            wait_for(lambda: False, 4.0)
        wait_for(lambda: False, 0.5)  # the last radii
        sets = polygons.all()
        assert len(sets) > 40, len(sets)
        stamps = [p.header.stamp.nanosec for p in sets]
        assert len(set(stamps)) == len(stamps), "a cycle's stamp on two friction sets"
        evaluated = {}  # stamp -> double support?
        for m in radii.all():
            r = np.array([m.vector.x, m.vector.y, m.vector.z])
            evaluated[m.header.stamp.nanosec] = next(
                (both for both, expected in radii_of.items() if np.allclose(r, expected, rtol=1e-6)), None)
        # (the first joint states may come before any contact message: evaluated without contacts)
        assert sum(both is None for both in evaluated.values()) <= 5, evaluated
        assert {True, False} <= set(evaluated[k] for k in stamps if k in evaluated)  # both states among the sets
        wrong = [(k, evaluated.get(k), shoelace(p)) for k, p in zip(stamps, sets)
                 if evaluated.get(k) is None or shoelace(p) != pytest.approx(talos_areas[evaluated[k]], rel=1e-3)]
        assert not wrong, f"{len(wrong)} of {len(sets)} sets carry another cycle's area: {wrong[:5]}"
        assert node.stop() == 0


def test_a_switch_of_set_drops_the_friction_results_in_flight(probe, talos, talos_areas):
    """friction -> torque, twelve times under a 500 Hz stream: once the torque set's values have begun on
    ~/feasible/horizontal_area no friction value follows, and no friction_empty comes after the switch."""
    robot, q = talos
    torque_area = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts).compute(q).feasible.horizontal.area
    assert abs(torque_area - talos_areas[True]) > 10.0
    with NodeProcess(talos_params(feasible_set="friction", feasible_rate=500.0)) as node:
        area = probe.subscribe(Float64, node.topic("feasible/horizontal_area"))
        empty = probe.subscribe(Bool, node.topic("feasible/friction_empty"))
        with Stream(probe, robot, q, 500.0):
            assert wait_for(lambda: len(area) > 5, 40.0), node.output()
            late = []
            for _ in range(12):
                assert probe.set_parameters(node.name, feasible_set="friction")[0].successful
                assert wait_for(lambda: area.last() is not None
                                and area.last().data == pytest.approx(talos_areas[True], rel=1e-3), 30.0)
                time.sleep(0.15)  # sets in flight
                area.clear()
                assert probe.set_parameters(node.name, feasible_set="torque")[0].successful
                switched = time.monotonic()
                empty.clear()
                wait_for(lambda: False, 0.3)
                values = [m.data for m in area.all()]
                first_torque = next((i for i, v in enumerate(values) if v == pytest.approx(torque_area, rel=1e-6)),
                                    len(values))
                late += [v for v in values[first_torque:] if v != pytest.approx(torque_area, rel=1e-6)]
                late += [("friction_empty", t - switched) for t in list(empty.times) if t > switched + 0.05]
            assert not late, late
        assert node.stop() == 0


def test_a_killed_or_stopped_worker_is_reported_and_replaced(probe, talos, talos_areas):
    """kill -9 of the friction worker (the OOM killer, a crash in a solver): within a second an error in
    the log and an ERROR friction-set status, the dead process reaped, a new worker, the sets again.
    SIGSTOP of the worker: reported and replaced once it is overdue. And Ctrl-C with a stopped worker
    ends the node within 2 s."""
    import psutil

    robot, q = talos
    params = talos_params(feasible_set="friction", feasible_rate=50.0, diagnostics_rate=10.0)
    with NodeProcess(params) as node:
        area = probe.subscribe(Float64, node.topic("feasible/horizontal_area"))
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        with Stream(probe, robot, q, 200.0):
            assert wait_for(lambda: len(area) > 3 and friction_status(diagnostics) is not None, 40.0), node.output()
            assert wait_for(lambda: friction_status(diagnostics).level == DiagnosticStatus.OK, 10.0), \
                friction_status(diagnostics).message
            worker = live_worker(node)
            assert worker is not None, friction_workers(node)
            worker.kill()
            killed = time.monotonic()
            assert wait_for(lambda: friction_status(diagnostics).level == DiagnosticStatus.ERROR, 5.0)
            assert time.monotonic() - killed < 1.5
            assert "SIGKILL" in friction_status(diagnostics).message, friction_status(diagnostics).message
            assert wait_for(lambda: "friction set: the friction worker process ended (killed by SIGKILL)"
                            in node.output(), 2.0), node.output()
            # a new worker, the sets again, the dead one reaped (no zombie)
            area.clear()
            assert wait_for(lambda: len(area) > 3, 40.0), node.output()
            assert area.last().data == pytest.approx(talos_areas[True], rel=1e-3)
            assert wait_for(lambda: friction_status(diagnostics).level == DiagnosticStatus.OK, 5.0)
            assert not [p for p in friction_workers(node) if p.status() == psutil.STATUS_ZOMBIE]
            assert not psutil.pid_exists(worker.pid) or worker.status() != psutil.STATUS_ZOMBIE

            # stopped: overdue after its timeout (2 s), then replaced
            worker = live_worker(node)
            worker.suspend()
            assert wait_for(lambda: "stopped or hung" in friction_status(diagnostics).message, 10.0), \
                friction_status(diagnostics).message
            assert friction_status(diagnostics).level == DiagnosticStatus.ERROR
            area.clear()
            assert wait_for(lambda: len(area) > 3, 40.0), node.output()
            assert wait_for(lambda: not psutil.pid_exists(worker.pid) or worker.status() == psutil.STATUS_ZOMBIE,
                            5.0)

            # Ctrl-C while the worker is stopped
            worker = live_worker(node)
            worker.suspend()
            time.sleep(0.2)
            start = time.monotonic()
            node.send(signal.SIGINT)
            code = node.wait(10.0)
            took = time.monotonic() - start
        assert code == 0 and took < 2.0, (code, took, node.output())
        assert "[comanip] stopped" in node.output() and "Traceback" not in node.output(), node.output()
        assert not psutil.pid_exists(worker.pid) or worker.status() == psutil.STATUS_ZOMBIE


@pytest.mark.parametrize("moment", ["starting", "serving"])
def test_no_child_of_the_node_outlives_it(moment, probe, talos, talos_areas):
    """Ctrl-C while the friction worker starts (a spawn takes seconds) or serves: once the node has
    exited, none of its children (the worker, multiprocessing's resource tracker) remains, alive or a
    zombie (one stayed ``[python] <defunct>`` in ros2 launch's group for about a minute)."""
    import psutil

    robot, q = talos
    with NodeProcess(talos_params(feasible_set="friction", feasible_rate=20.0)) as node:
        area = probe.subscribe(Float64, node.topic("feasible/horizontal_area"))
        assert node.wait_output("comanip ready", 40.0), node.output()
        if moment == "serving":
            with Stream(probe, robot, q, 100.0):
                assert wait_for(lambda: len(area) > 2, 40.0), node.output()
        else:
            assert wait_for(lambda: friction_workers(node), 5.0, period=0.02), "no worker process started"
        children = psutil.Process(node.pid).children(recursive=True)
        assert children, "the node has no child process to watch"
        node.send(signal.SIGINT)
        assert node.wait(20.0) == 0, node.output()  # the node's own exit, not its group's (stop() waits for that)

        def remaining() -> list:
            left = []
            for child in children:
                try:
                    left.append(f"{child.pid} {child.status()}: {' '.join(child.cmdline())[:60]}")
                except psutil.NoSuchProcess:
                    pass
            return left

        assert remaining() == [], node.output()  # at once: the node reaped them before it exited
        time.sleep(1.0)  # (an orphan would end later: the worker at its pipe's end, the tracker at its own)
        assert remaining() == [], node.output()
        assert node.stop() == 0
        assert "Traceback" not in node.output() and "[comanip] stopped" in node.output(), node.output()


def test_parameter_calls_answer_at_once_while_a_worker_starts(probe, talos):
    """Switching to friction starts a worker process (seconds): the parameter call answers within
    100 ms (median of ten switches) and the sets come once the worker is ready."""
    robot, q = talos
    with NodeProcess(talos_params()) as node:
        area = probe.subscribe(Float64, node.topic("feasible/horizontal_area"))
        assert node.wait_output("comanip ready", 40.0), node.output()
        took = []
        for value in ("friction", "none") * 5:
            start = time.monotonic()
            assert probe.set_parameters(node.name, feasible_set=value)[0].successful
            took.append(time.monotonic() - start)
        assert statistics.median(took) < 0.1 and max(took) < 1.0, took
        assert probe.set_parameters(node.name, feasible_set="friction")[0].successful
        with Stream(probe, robot, q, 100.0):
            assert wait_for(lambda: len(area) > 3, 40.0), node.output()
        assert node.stop() == 0


def test_several_nodes_diagnostics_are_named_by_node(probe):
    """Three nodes in r1, r2, r3: each status named with its node's name, namespace included, as ROS 2's
    diagnostic_updater names them, so that an aggregator keeps them apart."""
    nodes = [NodeProcess(talos_params(feasible_set="friction"), namespace=f"/r{i}") for i in (1, 2, 3)]
    try:
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")

        def names() -> set:
            return {s.name for msg in diagnostics.all() for s in msg.status}

        expected = {f"r{i}/comanip: {task}" for i in (1, 2, 3)
                    for task in ("model", "joint_states", "contacts", "base orientation", "evaluation", "balance",
                                 "friction set")}
        assert wait_for(lambda: expected <= names(), 60.0), (sorted(names()), [n.output() for n in nodes])
        assert not {n for n in names() if n.startswith("comanip:")}
    finally:
        for node in nodes:
            assert node.stop() == 0


def test_no_contact_in_force_answers_the_point_of_gravity(probe, talos):
    """Every foot up (a flight phase) with feasible_set friction: the set is the one point gravity gives,
    as the torque-limit set answers it: area 0, not empty, no error in the log or the diagnostics (it
    was 'ValueError: cannot reshape array of size 0 into shape (0)' and no ~/feasible/* at all)."""
    robot, q = talos
    torque = ManipulabilityAnalyzer(robot, []).compute(q).feasible.horizontal
    with NodeProcess(talos_params(feasible_set="friction", feasible_rate=20.0, diagnostics_rate=5.0)) as node:
        area = probe.subscribe(Float64, node.topic("feasible/horizontal_area"))
        guaranteed = probe.subscribe(Float64, node.topic("feasible/guaranteed_acceleration"))
        empty = probe.subscribe(Bool, node.topic("feasible/friction_empty"))
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        with Stream(probe, robot, q, 100.0, left=lambda k: False, right=lambda k: False):
            assert wait_for(lambda: len(area) > 3 and friction_status(diagnostics) is not None, 40.0), node.output()
        assert area.last().data == pytest.approx(torque.area, abs=1e-9) and area.last().data == 0.0
        assert guaranteed.last().data == pytest.approx(torque.guaranteed_acceleration, abs=1e-9)
        assert empty.last().data is False
        assert wait_for(lambda: friction_status(diagnostics).level == DiagnosticStatus.OK, 10.0), \
            friction_status(diagnostics).message  # (a status sent before the first set said "none yet")
        assert "Error" not in node.output(), node.output()
        assert node.stop() == 0
