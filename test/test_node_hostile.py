"""The live node under hostile input, under a real ROS 2 (issue 12): each probe that once broke
it, as a regression test. Skipped without ROS 2 (see rosnode.py)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from rosnode import LATCHED, NodeProcess, wait_for  # noqa: I100 - skips first

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rcl_interfaces.msg import Log  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Bool, Float64, String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from comanip_ros.core.robots import PRESETS  # noqa: E402
from test_node_ros import FEET, Talker, joint_state, message_of, statuses, talos_params, values  # noqa: E402


def _started(node) -> bool:
    return node.wait_output("comanip ready", 40.0)


# ---------------------------------------------------------------------------- security
def test_a_description_message_is_never_opened_as_a_file(probe, talos, tmp_path):
    robot, q = talos
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:TOP-SECRET-LINE\n" * 20)
    params = talos_params(urdf_path="", robot_description_topic="/test/hostile_description")
    with NodeProcess(params) as node:
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        rosout = probe.subscribe(Log, "/rosout")
        assert _started(node), node.output()
        description = probe.publisher(String, "/test/hostile_description", LATCHED)
        for text in (str(secret), "/etc/passwd", "  " + str(secret)):
            description.publish(String(data=text))
            time.sleep(0.3)
        assert wait_for(lambda: "not URDF XML" in message_of(diagnostics, "comanip: model", True), 10.0), \
            node.output()
        seen = node.output() + " ".join(str(m.status) for m in diagnostics.all()) + \
            " ".join(m.msg for m in rosout.all())
        assert "TOP-SECRET" not in seen and "root:x:0" not in seen
        assert all(len(s.message) < 400 for m in diagnostics.all() for s in m.status)
        # and the node still takes a real description afterwards
        description.publish(String(data=PRESETS["talos"].urdf_path().read_text()))
        area = probe.subscribe(Float64, node.topic("horizontal_area"))
        assert wait_for(lambda: len(area) > 2, 20.0, Talker(probe, robot, q)), node.output()


# ---------------------------------------------------------------------------- dies or spins
@pytest.mark.parametrize("name, value", [("marker_rate", 1.0e-12), ("diagnostics_rate", 1.0e-11),
                                         ("marker_rate", 1.0e+12), ("diagnostics_rate", 1.0e+12)])
def test_absurd_rates_are_refused_at_run_time_and_at_start(name, value, probe, talos, tmp_path):
    import psutil

    robot, q = talos
    with NodeProcess(talos_params()) as node:
        area = probe.subscribe(Float64, node.topic("horizontal_area"))
        assert wait_for(lambda: len(area) > 2, 30.0, Talker(probe, robot, q)), node.output()
        result = probe.set_parameters(node.name, **{name: value})[0]
        assert not result.successful and name in result.reason + " " + name, result.reason
        time.sleep(1.0)
        cpu = psutil.Process(node.process.pid).cpu_percent(interval=1.0)
        assert node.alive() and cpu < 60.0, cpu  # neither dead nor spinning
        assert probe.get_parameters(node.name, name)[0] in (30.0, 10.0, 5.0)
    with NodeProcess(talos_params(**{name: value})) as node:
        assert node.wait() == 2, node.output()
        lines = [line for line in node.output().splitlines() if "error" in line.lower()]
        assert len(lines) == 1 and name in lines[0], node.output()
        assert "Traceback" not in node.output()


@pytest.mark.parametrize("params, culprit", [
    ({"contacts": ["left_sole_link", "left_sole_link"]}, "listed twice"),
    ({"max_rat": 5.0}, "max_rat"),
    ({"contact": {"left_sole_link": {"kindd": "surface"}}}, "contact.left_sole_link.kindd"),
    ({"frame_id": "no_such_frame"}, "no_such_frame"),
    ({"weights": [1.0e-308], "weighting": "diagonal"}, "weights"),
])
def test_a_bad_parameter_file_stops_the_node_with_one_line_naming_it(params, culprit, tmp_path):
    base = talos_params()
    base.update(params)
    if "contact" in params:
        base["contact"] = {**talos_params()["contact"], **params["contact"]}
        base["contact"]["left_sole_link"] = {**talos_params()["contact"]["left_sole_link"],
                                             **params["contact"]["left_sole_link"]}
    with NodeProcess(base) as node:
        assert node.wait() == 2, node.output()
        output = node.output()
        assert "Traceback" not in output, output
        errors = [line for line in output.splitlines() if "error" in line.lower()]
        assert len(errors) == 1 and culprit in errors[0], output


# ---------------------------------------------------------------------------- silent non-finite or wrong outputs
@pytest.mark.parametrize("where", ["joint velocity", "imu", "odometry"])
def test_huge_velocities_never_give_non_finite_outputs(where, probe, talos):
    robot, q = talos
    params = talos_params(imu_topic="/test/imu")
    with NodeProcess(params) as node:
        center = probe.subscribe(Vector3Stamped, node.topic("center"))
        markers = probe.subscribe(MarkerArray, node.topic("markers"))
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        imu_pub = probe.publisher(Imu, "/test/imu")
        v = np.zeros(robot.nv)
        if where == "joint velocity":
            v[10] = 1e160
        talk = Talker(probe, robot, q, v=v, twist=(0, 0, 0, 0, 0, 1e200) if where == "odometry" else (0.0,) * 6)

        def send():
            if where == "imu":
                msg = Imu()
                msg.orientation.w = 1.0
                msg.angular_velocity.x = 1e180
                imu_pub.publish(msg)
            talk()

        wait_for(lambda: False, 2.0, send)
        numbers = [c for m in center.all() for c in (m.vector.x, m.vector.y, m.vector.z)]
        numbers += [p.x for m in markers.all() for mk in m.markers for p in mk.points]
        assert all(math.isfinite(x) for x in numbers)
        status = "comanip: joint_states" if where == "joint velocity" else "comanip: base orientation"
        assert wait_for(lambda: "rejected" in message_of(diagnostics, status, True), 5.0, send), node.output()
        assert "Warning" not in node.output()
        if where != "joint velocity":  # the base falls back to the contacts, and outputs go on
            assert len(center) > 5


def test_the_robot_description_parameter_takes_precedence_over_the_topic(probe, talos):
    robot, q = talos
    xml = PRESETS["talos"].urdf_path().read_text()
    params = talos_params(urdf_path="", robot_description=xml)
    with NodeProcess(params) as node:
        area = probe.subscribe(Float64, node.topic("horizontal_area"))
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(area) > 2, 30.0, talk), node.output()
        first = area.last().data
        probe.publisher(String, "/robot_description", LATCHED).publish(
            String(data=xml.replace('effort="160"', 'effort="320"')))
        wait_for(lambda: False, 2.0, talk)
        assert area.last().data == first


# ---------------------------------------------------------------------------- resources and diagnostics
def test_a_flood_of_unknown_joint_names_stays_bounded(probe, talos):
    import psutil

    robot, q = talos
    with NodeProcess(talos_params(diagnostics_rate=2.0)) as node:
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(diagnostics) > 1, 30.0, talk), node.output()
        joints = probe.publisher(JointState, "/joint_states")
        process = psutil.Process(node.process.pid)
        good = joint_state(robot, q)
        k = [0]

        def flood():
            k[0] += 1
            msg = joint_state(robot, q)
            msg.name = list(good.name) + [f"junk_{k[0]}_{i}" for i in range(100)]
            msg.position = list(good.position) + [0.0] * 100
            joints.publish(msg)
            talk()

        wait_for(lambda: False, 1.5, flood)
        rss_start = process.memory_info().rss
        wait_for(lambda: False, 6.0, flood)
        rss_growth = process.memory_info().rss - rss_start
        huge = joint_state(robot, q)
        huge.name = list(good.name) + [f"name{i}" * 20 for i in range(10_000)]
        huge.position = list(good.position) + [0.0] * 10_000
        joints.publish(huge)
        wait_for(lambda: False, 1.5, talk)
        assert k[0] > 200
        assert rss_growth < 8e6, rss_growth  # unbounded, it grew 1.3 MB/s here
        warnings = [line for line in node.output().splitlines() if "ignoring joints" in line]
        assert len(warnings) <= 2 and all(len(w) < 2000 for w in warnings)
        last = diagnostics.last()
        assert sum(len(kv.value) for s in last.status for kv in s.values) < 4000
        ignored = values(statuses(diagnostics)["comanip: joint_states"])["ignored joint names"]
        assert len(ignored) < 400 and int(ignored.split(":")[0]) > 20_000


def test_fast_diagnostics_beside_slow_joint_states_do_not_cry_wolf(probe, talos):
    robot, q = talos
    with NodeProcess(talos_params(diagnostics_rate=100.0)) as node:
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(diagnostics) > 50, 30.0, talk, period=0.05), node.output()
        diagnostics.clear()
        wait_for(lambda: False, 2.0, talk, period=0.05)  # joint states at about 20 Hz
        levels = [s.level for m in diagnostics.all() for s in m.status if s.name == "comanip: evaluation"]
        assert len(levels) > 100
        assert levels.count(DiagnosticStatus.WARN) == 0, levels.count(DiagnosticStatus.WARN)


def test_bad_contact_imu_and_odometry_messages_show_in_their_own_status(probe, talos):
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry

    robot, q = talos
    params = talos_params(imu_topic="/test/imu")
    params["contact"][FEET[0]] = {"kind": "surface", "source": "wrench", "topic": "/test/left_ft"}
    with NodeProcess(params) as node:
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        talk = Talker(probe, robot, q, contacts=False)
        right = probe.publisher(Bool, f"/test/contact/{FEET[1]}")
        left = probe.publisher(WrenchStamped, "/test/left_ft")
        imu_pub = probe.publisher(Imu, "/test/imu")
        odom_pub = probe.publisher(Odometry, "/test/odom")

        def send():
            right.publish(Bool(data=True))
            w = WrenchStamped()
            w.wrench.force.z = float("nan")
            left.publish(w)
            zero = Imu()
            zero.orientation.w = 0.0  # a zero quaternion (the message's default is the identity)
            imu_pub.publish(zero)
            bad = Odometry()
            bad.pose.pose.orientation.w = float("inf")
            odom_pub.publish(bad)
            talk.joints.publish(joint_state(robot, q))

        assert wait_for(lambda: "rejected" in message_of(diagnostics, "comanip: contacts")
                        and "rejected" in message_of(diagnostics, "comanip: base orientation"), 30.0, send), \
            node.output()
        joint_states = statuses(diagnostics)["comanip: joint_states"]
        assert "rejected" not in joint_states.message, joint_states.message
