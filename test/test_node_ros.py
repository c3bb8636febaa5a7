"""The node under a real ROS 2: launched as users launch it, driven by a probe node over DDS.

Truth is the core's own evaluation of the published state (ManipulabilityAnalyzer in this
process), the parameter services' answers and the node's exit codes. Skipped without ROS 2
(see rosnode.py); CI's ROS leg runs them against the shared Jazzy runtime.
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rosnode import LATCHED, ROOT, NodeProcess, wait_for, write_params  # noqa: I100 - skips first

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool, Float64, String  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from comanip_ros import ManipulabilityAnalyzer  # noqa: E402
from comanip_ros.core.robots import PRESETS  # noqa: E402

TALOS_URDF = "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf"
FEET = ("left_sole_link", "right_sole_link")


def talos_params(**extra) -> dict:
    params = {"urdf_path": TALOS_URDF, "contacts": list(FEET),
              "contact": {f: {"kind": "surface", "source": "bool", "topic": f"/test/contact/{f}"} for f in FEET},
              "odometry_topic": "/test/odom", "diagnostics_rate": 5.0, "marker_rate": 10.0}
    params.update(extra)
    return params


def joint_state(robot, q, v=None, stamp=(0, 0), names=None) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    joints = [j for j in robot.joints if names is None or j.name in names]
    msg.name = [j.name for j in joints]
    msg.position = [float(math.atan2(q[j.idx_q + 1], q[j.idx_q])) if j.continuous else float(q[j.idx_q])
                    for j in joints]
    if v is not None:
        msg.velocity = [float(v[j.idx_v]) for j in joints]
    return msg


def odometry(quat_xyzw, twist=(0.0,) * 6) -> Odometry:
    msg = Odometry()
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in quat_xyzw)
    t = msg.twist.twist
    (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z) = (float(c) for c in twist)
    return msg


def statuses(inbox) -> dict:
    msg = inbox.last()
    return {} if msg is None else {s.name: s for s in msg.status}


def values(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def message_of(inbox, name: str, with_values: bool = False) -> str:
    """The last diagnostics' message of status ``name`` ('' when none), and its values if asked."""
    s = statuses(inbox).get(name)
    if s is None:
        return ""
    return s.message + (" " + str(values(s)) if with_values else "")


class Talker:
    """Publishes a Talos state (joints, both feet in contact, odometry) from the probe."""

    def __init__(self, probe, robot, q, v=None, quat=(0.0, 0.0, 0.0, 1.0), twist=(0.0,) * 6,
                 joint_topic="/joint_states", contacts=True):
        self.robot, self.q, self.v = robot, q, v
        self.joints = probe.publisher(JointState, joint_topic)
        self.contacts = [probe.publisher(Bool, f"/test/contact/{f}") for f in FEET] if contacts else []
        self.odom = probe.publisher(Odometry, "/test/odom")
        self.quat, self.twist = quat, twist
        self.count = 0

    def __call__(self) -> None:
        self.count += 1
        for pub in self.contacts:
            pub.publish(Bool(data=True))
        self.odom.publish(odometry(self.quat, self.twist))
        self.joints.publish(joint_state(self.robot, self.q, self.v, stamp=(7, self.count)))


def outputs(probe, node) -> dict:
    return {"radii": probe.subscribe(Vector3Stamped, node.topic("radii")),
            "axes": probe.subscribe(PoseStamped, node.topic("axes")),
            "center": probe.subscribe(Vector3Stamped, node.topic("center")),
            "area": probe.subscribe(Float64, node.topic("horizontal_area")),
            "markers": probe.subscribe(MarkerArray, node.topic("markers")),
            "diagnostics": probe.subscribe(DiagnosticArray, "/diagnostics")}


# ---------------------------------------------------------------------------- outputs
def test_outputs_equal_the_core_for_the_published_state(probe, talos, rng):
    robot, q0 = talos
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.08, -0.12, 0.9)).coeffs()
    q = q0.copy()
    q[:3], q[3:7] = 0.0, quat
    v = np.zeros(robot.nv)
    v[:6] = (0.1, -0.05, 0.02, 0.2, -0.1, 0.3)  # odometry twist, base frame
    v[6:] = 0.3 * rng.standard_normal(robot.nv - 6)
    with NodeProcess(talos_params()) as node:
        out = outputs(probe, node)
        talk = Talker(probe, robot, q, v, quat=quat, twist=v[:6])
        assert wait_for(lambda: len(out["radii"]) >= 5 and len(out["markers"]) >= 1, 30.0, talk), node.output()
        direct = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts).compute(q, v)
        R = direct.base_rotation
        radii, axes, center = out["radii"].last(), out["axes"].last(), out["center"].last()
        assert radii.header.frame_id == "base_link"
        assert radii.header.stamp.sec == 7 and radii.header.stamp.nanosec > 0
        np.testing.assert_allclose([radii.vector.x, radii.vector.y, radii.vector.z], direct.radii, rtol=1e-12)
        np.testing.assert_allclose([center.vector.x, center.vector.y, center.vector.z], R.T @ direct.center,
                                   rtol=1e-9, atol=1e-9)
        assert out["area"].last().data == pytest.approx(direct.horizontal_area, rel=1e-12)
        o = axes.pose.orientation
        frame = pin.Quaternion(o.w, o.x, o.y, o.z).matrix()
        for i in range(3):
            assert abs(frame[:, i] @ (R.T @ direct.axes[:, i])) == pytest.approx(1.0, abs=1e-9)
        p = axes.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], R.T @ direct.com, atol=1e-12)
        sphere = out["markers"].last().markers[0]
        assert sphere.type == sphere.SPHERE and sphere.header.frame_id == "base_link"
        np.testing.assert_allclose([sphere.scale.x, sphere.scale.y, sphere.scale.z],
                                   2 * direct.radii * 0.002, rtol=1e-9)
        assert wait_for(lambda: "comanip: balance" in statuses(out["diagnostics"]), 5.0, talk)
        assert node.stop() == 0


def test_the_torque_limit_set_topics(probe, talos):
    from geometry_msgs.msg import PolygonStamped

    robot, q = talos
    with NodeProcess(talos_params(feasible_set="torque", guaranteed_acceleration_warn=1e3)) as node:
        area = probe.subscribe(Float64, node.topic("feasible/horizontal_area"))
        guaranteed = probe.subscribe(Float64, node.topic("feasible/guaranteed_acceleration"))
        polygon = probe.subscribe(PolygonStamped, node.topic("feasible/horizontal_polygon"))
        markers = probe.subscribe(MarkerArray, node.topic("markers"))
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(polygon) > 2 and len(markers) > 1 and len(diagnostics) > 1, 30.0, talk), \
            node.output()
        z = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts).compute(q).feasible
        assert area.last().data == pytest.approx(z.horizontal.area, rel=1e-9)
        assert guaranteed.last().data == pytest.approx(z.horizontal.guaranteed_acceleration, rel=1e-9)
        assert len(polygon.last().polygon.points) == len(z.horizontal.vertices)
        assert polygon.last().header.frame_id == "base_link"
        assert "comanip/feasible_horizontal" in {m.ns for m in markers.last().markers}

        def mesh():  # the zonotope's triangles, sent every MESH_PERIOD
            sent = [m for a in markers.all() for m in a.markers if m.ns == "comanip/feasible" and m.action == m.ADD]
            return sent[-1] if sent else None

        assert wait_for(lambda: mesh() is not None, 5.0, talk)
        triangles = mesh()
        assert triangles.type == triangles.TRIANGLE_LIST and len(triangles.points) > 1000
        corners = np.array([[p.x, p.y, p.z] for p in triangles.points])
        sphere = markers.last().markers[0].pose.position  # at the CoM, in the output frame
        com = np.array([sphere.x, sphere.y, sphere.z])
        hull = (corners - com) / 0.002 + z.center  # marker_scale's default; the base is the world's here
        assert np.all(z.contains(hull, tol=1e-6))
        balance = statuses(diagnostics)["comanip: balance"]
        assert balance.level == DiagnosticStatus.WARN and "guaranteed horizontal acceleration" in balance.message
        # the thresholds at run time: good values take effect, bad ones are refused with the reason
        assert probe.set_parameters(node.name, guaranteed_acceleration_warn=0.0)[0].successful
        assert wait_for(lambda: statuses(diagnostics)["comanip: balance"].level == DiagnosticStatus.OK, 5.0, talk)
        assert probe.set_parameters(node.name, guaranteed_acceleration_error=1e3)[0].successful
        assert wait_for(lambda: statuses(diagnostics)["comanip: balance"].level == DiagnosticStatus.ERROR, 5.0, talk)
        refused = probe.set_parameters(node.name, guaranteed_acceleration_warn=10.0)[0]  # below the error one
        assert not refused.successful and "guaranteed_acceleration_error" in refused.reason
        for name, value in (("guaranteed_acceleration_warn", -1.0), ("feasible_rate", 1e9), ("feasible_rate", 0.0)):
            result = probe.set_parameters(node.name, **{name: value})[0]
            assert not result.successful and (name in result.reason or "range" in result.reason), (name, result.reason)
        assert probe.set_parameters(node.name, feasible_rate=10.0)[0].successful
        assert probe.set_parameters(node.name, feasible_set="none")[0].successful
        time.sleep(0.3)
        area.clear()
        wait_for(lambda: False, 1.0, talk)
        assert len(area) == 0
        assert not probe.set_parameters(node.name, feasible_set="friction_cones")[0].successful
        assert node.stop() == 0


def test_the_feasible_topics_are_advertised_only_while_their_set_is_selected(probe, talos):
    """``~/feasible/*``: none with feasible_set none; the torque set's three, then the friction set's four
    when switched at run time, and none again when switched back (counted from the ROS graph)."""
    robot, q = talos
    names = ("horizontal_area", "guaranteed_acceleration", "horizontal_polygon", "friction_empty")
    with NodeProcess(talos_params()) as node:
        topics = [node.topic(f"feasible/{name}") for name in names]

        def advertised() -> list:
            return [probe.node.count_publishers(topic) for topic in topics]

        assert node.wait_output("comanip ready", 60.0), node.output()
        assert wait_for(lambda: probe.node.count_publishers(node.topic("radii")) == 1, 10.0)
        assert advertised() == [0, 0, 0, 0]
        talk = Talker(probe, robot, q)
        for feasible_set, expected in (("torque", [1, 1, 1, 0]), ("friction", [1, 1, 1, 1]), ("none", [0, 0, 0, 0]),
                                       ("torque", [1, 1, 1, 0])):
            assert probe.set_parameters(node.name, feasible_set=feasible_set)[0].successful
            assert wait_for(lambda: advertised() == expected, 10.0), (feasible_set, advertised())
        # the torque set's numbers come on the publishers made at run time
        area = probe.subscribe(Float64, node.topic("feasible/horizontal_area"))
        assert wait_for(lambda: len(area) > 2, 20.0, talk), node.output()
        assert node.stop() == 0


def test_the_friction_set_topics(probe, talos):
    """feasible_set friction: a worker process computes it at feasible_rate beside the evaluations;
    its topics equal the friction set of the same state; an unkeepable contact makes it empty,
    an ERROR naming the contact."""
    from geometry_msgs.msg import PolygonStamped

    robot, q = talos
    with NodeProcess(talos_params(feasible_set="friction", feasible_rate=20.0, diagnostics_rate=4.0)) as node:
        area = probe.subscribe(Float64, node.topic("feasible/horizontal_area"))
        empty = probe.subscribe(Bool, node.topic("feasible/friction_empty"))
        polygon = probe.subscribe(PolygonStamped, node.topic("feasible/horizontal_polygon"))
        radii = probe.subscribe(Vector3Stamped, node.topic("radii"))
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(area) > 3 and len(diagnostics) > 1, 40.0, talk), node.output()
        f = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts).compute(q).friction
        assert area.last().data == pytest.approx(f.horizontal.area, rel=1e-6)
        assert empty.last().data is False and len(polygon.last().polygon.points) == len(f.horizontal.vertices)
        assert wait_for(lambda: "friction set: guaranteed horizontal acceleration" in message_of(
            diagnostics, "comanip: balance"), 5.0, talk)
        # the friction sets come at about feasible_rate while every joint state is evaluated
        area.clear()
        radii.clear()
        wait_for(lambda: False, 2.0, talk)
        assert 10 <= len(area) <= 45 and len(radii) > 100
        # Ctrl-C in a terminal reaches the whole group, the worker too, while results are in flight:
        # a clean stop, no traceback from the worker or the results thread.
        assert node.stop(signal.SIGINT, group=True) == 0
        assert "Traceback" not in node.output() and "[comanip] stopped" in node.output(), node.output()
    params = talos_params(feasible_set="friction", feasible_rate=20.0, diagnostics_rate=4.0)
    params["contact"]["left_sole_link"]["f_min"] = 5000.0  # five body weights on the left foot: cannot be kept
    with NodeProcess(params) as node:
        empty = probe.subscribe(Bool, node.topic("feasible/friction_empty"))
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(empty) > 2 and "EMPTY" in message_of(diagnostics, "comanip: balance"), 40.0,
                        talk), node.output()
        assert empty.last().data is True
        balance = statuses(diagnostics)["comanip: balance"]
        assert balance.level == DiagnosticStatus.ERROR and "left_sole_link" in balance.message
        assert node.stop() == 0


def test_each_joint_state_meets_the_contacts_in_force_when_it_was_sent(probe, talos):
    """A backlog (the node stopped, then continued) is taken in send order: the joint states sent
    before a foot lifted are evaluated in double support, the ones after in single support."""
    robot, q = talos
    with NodeProcess(talos_params(joint_timeout=5.0, **{f"contact.{f}.timeout": 5.0 for f in FEET})) as node:
        radii = probe.subscribe(Vector3Stamped, node.topic("radii"))
        joints = probe.publisher(JointState, "/joint_states")
        feet = {f: probe.publisher(Bool, f"/test/contact/{f}") for f in FEET}

        def both():
            for pub in feet.values():
                pub.publish(Bool(data=True))
            joints.publish(joint_state(robot, q, stamp=(1, 0)))

        assert wait_for(lambda: len(radii) > 3, 30.0, both), node.output()
        time.sleep(0.3)
        node.send(signal.SIGSTOP)
        try:
            for k in range(1, 41):
                if k == 21:
                    feet[FEET[1]].publish(Bool(data=False))  # the right foot lifts between 20 and 21
                joints.publish(joint_state(robot, q, stamp=(2, k)))
                time.sleep(0.002)
        finally:
            node.send(signal.SIGCONT)
        assert wait_for(lambda: sum(m.header.stamp.sec == 2 for m in radii.all()) >= 40, 15.0), node.output()
        by_stamp = {m.header.stamp.nanosec: m.vector.x for m in radii.all() if m.header.stamp.sec == 2}
        double = [by_stamp[k] for k in range(1, 21)]
        single = [by_stamp[k] for k in range(21, 41)]
        assert max(double) - min(double) < 1e-9 * max(double)
        assert max(single) - min(single) < 1e-9 * max(single)
        assert abs(double[0] - single[0]) > 1e-3 * double[0]
        analyzer = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts)
        assert double[0] == pytest.approx(analyzer.compute(q).radii[0], rel=1e-12)
        assert single[0] == pytest.approx(analyzer.compute(q, contacts=[PRESETS["talos"].contacts[0]]).radii[0],
                                          rel=1e-12)


# ---------------------------------------------------------------------------- model
def test_late_joining_description_and_a_new_one_rebuilding_the_model(probe, talos, tmp_path):
    robot, q = talos
    xml = PRESETS["talos"].urdf_path().read_text()
    params = talos_params(urdf_path="", robot_description_topic="/test/robot_description")
    description = probe.publisher(String, "/test/robot_description", LATCHED)
    description.publish(String(data=xml))  # before the node starts: transient local reaches it
    with NodeProcess(params) as node:
        out = outputs(probe, node)
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(out["area"]) > 2, 30.0, talk), node.output()
        first = out["area"].last().data
        description.publish(String(data=xml.replace('effort="160"', 'effort="320"')))
        assert wait_for(lambda: out["area"].last().data > first * 1.01, 20.0, talk), node.output()
        assert wait_for(lambda: "topic /test/robot_description" in message_of(out["diagnostics"], "comanip: model"),
                        10.0, talk)
        assert statuses(out["diagnostics"])["comanip: model"].level == DiagnosticStatus.OK
    # A node started first gets a description published afterwards too.
    late = probe.publisher(String, "/test/robot_description_2", LATCHED)
    with NodeProcess(talos_params(urdf_path="", robot_description_topic="/test/robot_description_2")) as node:
        out = outputs(probe, node)
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: "comanip: model" in statuses(out["diagnostics"]), 30.0, talk), node.output()
        assert statuses(out["diagnostics"])["comanip: model"].level == DiagnosticStatus.ERROR  # no model yet
        late.publish(String(data=xml))
        assert wait_for(lambda: len(out["area"]) > 2, 20.0, talk), node.output()


# ---------------------------------------------------------------------------- parameters
def test_every_run_time_parameter_takes_effect_or_is_refused_with_its_reason(probe, talos):
    robot, q = talos
    with NodeProcess(talos_params()) as node:
        out = outputs(probe, node)
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(out["area"]) > 2 and len(out["markers"]) > 2, 30.0, talk), node.output()
        name = node.name

        def area_after(**change):
            assert all(r.successful for r in probe.set_parameters(name, **change)), change
            out["area"].clear()
            assert wait_for(lambda: len(out["area"]) > 2, 10.0, talk)
            return out["area"].last().data

        base = out["area"].last().data
        assert area_after(weighting="identity") != pytest.approx(base, rel=1e-6)
        diag = area_after(weights=[1.0], weighting="diagonal")  # one at a time: weights first
        assert area_after(weights=[4.0]) == pytest.approx(diag / 4, rel=1e-9)  # A scales by 1/w, so does the area
        accel = area_after(joint_weights=[1.0], weighting="joint_accelerations")
        assert area_after(joint_weights=[4.0]) == pytest.approx(accel / 4, rel=1e-9)
        assert area_after(weighting="torque_limits") == pytest.approx(base, rel=1e-12)

        # max_rate: at most that many evaluations per second while joint states come at ~100 Hz
        assert probe.set_parameters(name, max_rate=4.0)[0].successful
        time.sleep(0.3)
        out["area"].clear()
        wait_for(lambda: False, 2.0, talk)
        assert 4 <= len(out["area"]) <= 11
        assert probe.set_parameters(name, max_rate=0.0)[0].successful

        # marker_rate, marker_scale, diagnostics_rate: the timers and the markers follow
        assert probe.set_parameters(name, marker_rate=2.0, marker_scale=0.004, diagnostics_rate=10.0)[0].successful
        time.sleep(0.3)
        out["markers"].clear()
        out["diagnostics"].clear()
        wait_for(lambda: False, 2.0, talk)
        assert 2 <= len(out["markers"]) <= 6
        assert 14 <= len(out["diagnostics"]) <= 26
        sphere = out["markers"].last().markers[0]
        radii = out["radii"].last().vector
        assert sphere.scale.x == pytest.approx(2 * radii.x * 0.004, rel=1e-9)

        # area thresholds: the balance status follows
        assert probe.set_parameters(name, area_warn=1e9)[0].successful
        assert wait_for(lambda: statuses(out["diagnostics"]).get("comanip: balance") is not None and
                        statuses(out["diagnostics"])["comanip: balance"].level == DiagnosticStatus.WARN, 5.0, talk)
        assert probe.set_parameters(name, area_error=1e10)[0].successful is False  # error above warn

        refused = {
            "weighting": "fastest", "marker_rate": 1.0e-12, "diagnostics_rate": 1.0e+12, "max_rate": -1.0,
            "marker_scale": 1.0e+308, "weights": [1.0e-308], "joint_weights": [1.0e+308], "area_warn": -1.0,
        }
        for key, value in refused.items():
            result = probe.set_parameters(name, **{key: value})[0]
            assert not result.successful, key
            assert key in result.reason or "range" in result.reason, (key, result.reason)
        assert not probe.set_parameters(name, marker_rate="fast")[0].successful  # a type change
        assert not probe.set_parameters(name, urdf_path="/tmp/x.urdf")[0].successful  # read-only
        assert probe.get_parameters(name, "marker_rate", "weighting") == [2.0, "torque_limits"]
        out["area"].clear()
        assert wait_for(lambda: len(out["area"]) > 2, 10.0, talk)  # still serving
        assert node.stop() == 0


def test_parameters_are_declared_with_descriptions_and_ranges(probe):
    from rcl_interfaces.srv import DescribeParameters

    with NodeProcess(talos_params()) as node:
        assert node.wait_output("comanip ready"), node.output()
        names = probe.list_parameters(node.name)
        assert {"weighting", "marker_rate", "contact.left_sole_link.kind", "use_sim_time"} <= set(names)
        described = probe.call(DescribeParameters, f"{node.name}/describe_parameters",
                               DescribeParameters.Request(names=["marker_rate", "urdf_path"])).descriptors
        rate, urdf = described
        assert "Hz" in rate.description and not rate.read_only
        assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) == (0.01, 100.0)
        assert urdf.read_only
        # the whole-number and list ranges the schema enforces are declared and described too
        faces, offset = probe.call(DescribeParameters, f"{node.name}/describe_parameters", DescribeParameters.Request(
            names=["contact.left_sole_link.pyramid_faces", "contact.left_sole_link.sole_offset"])).descriptors
        assert (faces.integer_range[0].from_value, faces.integer_range[0].to_value) == (3, 64)
        assert "[3 .. 64]" in faces.description and "[-10 .. 10]" in offset.description


# ---------------------------------------------------------------------------- bad input
def test_bad_inputs_are_reported_in_diagnostics_while_the_node_serves(probe, talos):
    robot, q = talos
    params = talos_params(imu_topic="/test/imu", diagnostics_rate=4.0)
    params["contact"][FEET[0]] = {"kind": "surface", "source": "wrench", "topic": "/test/left_ft", "timeout": 0.3}
    with NodeProcess(params) as node:
        out = outputs(probe, node)
        talk = Talker(probe, robot, q, contacts=False)
        right = probe.publisher(Bool, f"/test/contact/{FEET[1]}")
        left = probe.publisher(WrenchStamped, "/test/left_ft")

        def good():
            right.publish(Bool(data=True))
            w = WrenchStamped()
            w.wrench.force.z = 400.0
            left.publish(w)
            talk()

        assert wait_for(lambda: len(out["area"]) > 3, 30.0, good), node.output()

        def bad(**change):
            def send():
                good()
                msg = joint_state(robot, q, stamp=(9, 0))
                if "nan" in change:
                    msg.position[3] = float("nan")
                if "unknown" in change:
                    msg.name = list(msg.name) + ["finger_7"]
                    msg.position = list(msg.position) + [0.1]
                if "short" in change:
                    msg.position = list(msg.position)[:-1]
                talk.joints.publish(msg)
                if "wrench" in change:
                    w = WrenchStamped()
                    w.wrench.force.z = float("nan")
                    left.publish(w)
            return send

        def status_has(name, text, level=None):
            s = statuses(out["diagnostics"]).get(name)
            return s is not None and text in s.message + str(values(s)) and (level is None or s.level == level)

        WARN = DiagnosticStatus.WARN
        assert wait_for(lambda: status_has("comanip: joint_states", "rejected (nan)", WARN), 10.0, bad(nan=1))
        assert wait_for(lambda: status_has("comanip: joint_states", "rejected (length)", WARN), 10.0, bad(short=1))
        assert wait_for(lambda: status_has("comanip: joint_states", "finger_7"), 10.0, bad(unknown=1))
        assert wait_for(lambda: status_has("comanip: contacts", "non-finite force", WARN), 10.0, bad(wrench=1))
        # a missing joint: a second stream names one joint the first one stops sending
        # the contact source falls silent: stale
        assert wait_for(lambda: status_has("comanip: contacts", "stale or absent: left_sole_link", WARN), 10.0, talk)
        out["area"].clear()
        assert wait_for(lambda: len(out["area"]) > 3, 10.0, good)  # still serving
        assert node.alive() and "Traceback" not in node.output()
        assert node.stop() == 0


def test_missing_joints_are_named_in_the_diagnostics(probe, talos):
    robot, q = talos
    legs = [j.name for j in robot.joints if j.name.startswith("leg")]
    with NodeProcess(talos_params()) as node:
        out = outputs(probe, node)
        joints = probe.publisher(JointState, "/joint_states")
        assert wait_for(lambda: "comanip: joint_states" in statuses(out["diagnostics"]), 30.0,
                        lambda: joints.publish(joint_state(robot, q, names=legs))), node.output()
        s = statuses(out["diagnostics"])["comanip: joint_states"]
        assert s.level == DiagnosticStatus.ERROR and "no position yet" in s.message
        assert "rejected (missing)" in values(s)


def test_the_statuses_before_a_model_are_what_the_docs_say(probe):
    """docs/node.md lists each status's level and message before the model comes (a description topic
    that stays silent): the node says exactly those."""
    import re

    text = " ".join((ROOT / "docs" / "node.md").read_text().split())
    sentence = re.search(r"Before the model comes[^:]*:(.*?)\.", text)
    assert sentence, "docs/node.md no longer says what the statuses are before the model"
    documented = re.findall(r'`(comanip: [a-z_ ]+)` (OK|WARN|ERROR|STALE) "([^"]+)"', sentence.group(1))
    assert len(documented) >= 5, sentence.group(1)
    params = {"robot_description_topic": "/test/silent_description", "diagnostics_rate": 5.0}
    with NodeProcess(params) as node:
        diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
        assert wait_for(lambda: all(name in statuses(diagnostics) for name, _, _ in documented), 30.0), node.output()
        time.sleep(0.5)  # (past the first period: "no evaluation in the last period")
        said = {name: s for name, s in statuses(diagnostics).items()}
        levels = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR,
                  "STALE": DiagnosticStatus.STALE}
        assert [(name, said[name].level, said[name].message) for name, _, _ in documented] == \
            [(name, levels[level], message) for name, level, message in documented]
        assert node.stop() == 0


# ---------------------------------------------------------------------------- time
def test_use_sim_time_follows_clock(probe, talos):
    robot, q = talos
    clock = probe.publisher(Clock, "/clock")
    sim = {"t": 1000.0}

    def tick(dt=0.01):
        sim["t"] += dt
        msg = Clock()
        msg.clock.sec = int(sim["t"])
        msg.clock.nanosec = int(round((sim["t"] % 1.0) * 1e9)) % 1_000_000_000
        clock.publish(msg)

    with NodeProcess(talos_params(use_sim_time=True, max_rate=20.0)) as node:
        out = outputs(probe, node)
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(out["diagnostics"]) > 1 and len(out["markers"]) > 1, 30.0,
                        lambda: (tick(), talk())), node.output()
        stamp = out["diagnostics"].last().header.stamp
        assert 1000 <= stamp.sec <= sim["t"] + 1
        # max_rate counts in sim time: 0.01 s of sim time per round, at most 20 Hz: one output each 5 rounds
        out["area"].clear()
        rounds = 100
        for _ in range(rounds):
            tick()
            talk()
            time.sleep(0.01)
        time.sleep(0.3)
        assert rounds / 5 * 0.5 <= len(out["area"]) <= rounds / 5 + 3
        # the joints stop while the clock runs on: stale after joint_timeout of sim time
        assert wait_for(lambda: "stale" in message_of(out["diagnostics"], "comanip: joint_states"), 10.0,
                        lambda: tick(0.05))
        # the clock jumps back (a bag played with --loop): outputs resume at once, and it is reported
        sim["t"] = 500.0
        out["area"].clear()
        assert wait_for(lambda: len(out["area"]) > 2, 10.0, lambda: (tick(), talk())), node.output()
        assert wait_for(lambda: "clock jumped back" in message_of(out["diagnostics"], "comanip: evaluation", True),
                        10.0, lambda: (tick(), talk()))
        assert node.stop() == 0


# ---------------------------------------------------------------------------- start and stop
@pytest.mark.parametrize("how, sig, group, repeat", [
    ("module", signal.SIGINT, False, 1), ("module", signal.SIGTERM, False, 1), ("module", signal.SIGINT, False, 3),
    ("module", signal.SIGINT, False, 12), ("launch", signal.SIGINT, True, 2),
    ("run", signal.SIGINT, True, 1), ("run", signal.SIGTERM, True, 1),
    ("launch", signal.SIGINT, False, 1), ("launch", signal.SIGINT, True, 1), ("launch", signal.SIGTERM, True, 1),
    ("module", signal.SIGHUP, False, 1), ("module", signal.SIGHUP, False, 2), ("run", signal.SIGHUP, True, 1),
    ("launch", signal.SIGHUP, True, 1),
])
def test_the_node_ends_cleanly_on_sigint_sigterm_and_sighup(how, sig, group, repeat, tmp_path):
    """Ctrl-C, SIGTERM and SIGHUP (a closed terminal; rclpy leaves it to its default, which kills the
    process without its cleanup) end the node cleanly: exit code 0, no traceback, nothing left running.
    ``python -m`` gets the signal itself. ``ros2 run`` forwards none and ``ros2 launch`` forwards
    SIGINT only (SIGTERM kills it and orphans its processes, by design upstream), so for those the
    signal goes to the process group, as a terminal's Ctrl-C or systemd's stop does; their exit
    code is then the node's (ros2 run, SIGINT; ros2 launch, SIGINT) or their own death by the
    signal, and the node's clean end shows in its "stopped" line. A Ctrl-C to ``ros2 launch``'s
    group reaches the node twice (the terminal's and the one launch forwards), and an impatient
    user presses it again: neither may interrupt the shutdown."""

    params = write_params(talos_params(), tmp_path)
    launch_args = [f"params_file:={params}"] if how == "launch" else []
    node = NodeProcess(params if how != "launch" else None, how=how, launch_args=launch_args)
    with node:
        assert node.wait_output("comanip ready", 40.0), node.output()
        time.sleep(0.5)
        code = node.stop(sig, group=group, repeat=repeat)
    output = node.output()
    assert "Traceback" not in output, output
    if not (how == "launch" and sig != signal.SIGINT):  # (a killed launch takes the node's output pipe along)
        assert "[comanip] stopped" in output, (output, "still running after 20 s:", node.leftovers)
    if how == "module" or sig == signal.SIGINT:
        assert code == 0, output  # (ros2 run itself dies of SIGTERM and SIGHUP)
    if how == "launch" and sig == signal.SIGINT:
        assert "process has finished cleanly" in output, output
    assert not node.leftovers, node.leftovers


CTRL_C_IN_FINALISERS = """
import gc, os, signal, sys
import rclpy
from comanip_ros.ros import interrupt

class Finalised:  # what an rclpy logger is: an object whose __del__ runs Python code
    def __del__(self):
        sum(range(50))

if sys.argv[1] == "handler":
    ctrl_c = interrupt.install()
rclpy.init()
if sys.argv[1] == "handler":
    ctrl_c.rclpy_runs()
for k in range(20000):
    cycle = [Finalised()]
    cycle.append(cycle)  # collected by gc, in whatever code runs then
    if k % 2000 == 0:
        os.kill(os.getpid(), signal.SIGINT)
gc.collect()
print("ran to the end; rclpy.ok():", rclpy.ok(), flush=True)
"""


@pytest.mark.parametrize("handler", ["handler", "python's default"])
def test_ctrl_c_after_rclpy_init_shuts_down_without_a_keyboard_interrupt(handler, tmp_path):
    """Ten Ctrl-Cs in a process busy collecting objects with finalisers: with
    :mod:`comanip_ros.ros.interrupt` installed before ``rclpy.init``, rclpy shuts the context down and
    no KeyboardInterrupt is raised, in a finaliser or anywhere else. With Python's default handler
    the same process dies of a KeyboardInterrupt (the check that the test can fail)."""
    script = tmp_path / "ctrl_c.py"
    script.write_text(CTRL_C_IN_FINALISERS)
    run = subprocess.run([sys.executable, str(script), handler], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])})
    if handler == "handler":
        assert run.returncode == 0 and "KeyboardInterrupt" not in run.stderr, run.stderr
        assert "ran to the end; rclpy.ok(): False" in run.stdout, (run.stdout, run.stderr)
    else:
        assert "KeyboardInterrupt" in run.stderr, (run.returncode, run.stdout, run.stderr)


def test_the_interrupt_handler_raises_only_until_rclpy_runs():
    from comanip_ros.ros import interrupt

    before = signal.getsignal(signal.SIGINT)
    try:
        ctrl_c = interrupt.install()
        assert signal.getsignal(signal.SIGINT) is ctrl_c
        with pytest.raises(KeyboardInterrupt):
            ctrl_c(signal.SIGINT, None)
        ctrl_c.rclpy_runs()
        assert ctrl_c(signal.SIGINT, None) is None
    finally:
        signal.signal(signal.SIGINT, before)


def test_sighup_stays_ignored_under_nohup():
    """Started under ``nohup`` (SIGHUP ignored), the node leaves SIGHUP ignored: it runs on when the
    terminal closes, as nohup asks."""
    from comanip_ros.ros import node

    before = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        node._stop_on_hang_up()
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
        node._stop_on_hang_up()
        assert callable(signal.getsignal(signal.SIGHUP))
    finally:
        signal.signal(signal.SIGHUP, before)


SHIMS = Path(__file__).parent / "shims"


def test_sigterm_ends_the_node_even_when_the_executor_wakes_before_the_shutdown(tmp_path):
    """rclpy's signal thread wakes the executors *before* it shuts the contexts down; an executor
    woken in between waits again, and one with nothing of its own to wake it slept through the
    shutdown for ever (seen 1 run in 4-25 in CI on SIGTERM). An LD_PRELOAD shim that delays
    ``rcl_shutdown`` by 200 ms makes that window certain: the node must still end within seconds."""

    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler (cc or gcc) to build the LD_PRELOAD shim that delays rcl_shutdown")
    shim = tmp_path / "slow_rcl_shutdown.so"
    subprocess.run([compiler, "-shared", "-fPIC", "-o", str(shim), str(SHIMS / "slow_rcl_shutdown.c"), "-ldl"],
                   check=True, capture_output=True)
    node = NodeProcess(talos_params(), how="module",
                       env={"LD_PRELOAD": str(shim), "SLOW_RCL_SHUTDOWN_MS": "200"})
    with node:
        assert node.wait_output("comanip ready", 40.0), node.output()
        time.sleep(0.5)
        node.send(signal.SIGTERM)
        ended = wait_for(lambda: not node.alive(), 10.0, period=0.05)
        output = node.output()
        assert ended, ("still running 10 s after SIGTERM", output)
        assert node.process.returncode == 0, output
    assert "[comanip] stopped" in output, output
    assert "Traceback" not in output and "input loop" not in output, output


SIGNAL_AT = """
import os, signal, sys, time
import rclpy
from comanip_ros.ros import node as comanip_node

def shut_down_here():  # a real SIGTERM; rclpy's signal thread shuts the context down
    os.kill(os.getpid(), signal.SIGTERM)
    end = time.monotonic() + 5.0
    while rclpy.ok() and time.monotonic() < end:
        time.sleep(0.01)

moment, cls = sys.argv[1], comanip_node.ComanipNode
if moment == "building":  # at the node's first parameter: the rest is built on a shut-down context
    declare, first = cls.declare_parameter, [True]
    def declare_parameter(self, *args, **kwargs):
        if first[0]:
            first[0] = False
            shut_down_here()
        return declare(self, *args, **kwargs)
    cls.declare_parameter = declare_parameter
else:  # "starting": after "comanip ready", before the input loop and the spin start
    start = cls.start
    def start_late(self):
        shut_down_here()
        start(self)
    cls.start = start_late
sys.exit(comanip_node.main(["comanip_node"] + sys.argv[2:]))
"""


@pytest.mark.parametrize("moment", ["building", "starting"])
def test_a_signal_while_the_node_is_built_or_starts_is_a_clean_stop(moment, tmp_path):
    """SIGTERM while the node is being built (rcl then fails: "publisher's context is invalid") or
    just after "comanip ready" (the input loop's wait set on a shut-down context; rclpy's global
    executor already dropped) is the requested stop: exit code 0, the stopped line, no traceback and
    no error (found by a probe: exit code 2, thread tracebacks, 1 run in 20 exit code 1)."""

    params = write_params(talos_params(), tmp_path)
    driver = tmp_path / "signal_at.py"
    driver.write_text(SIGNAL_AT)
    done = subprocess.run([sys.executable, str(driver), moment, "--ros-args", "--params-file", str(params)],
                          capture_output=True, text=True, timeout=60, cwd=str(ROOT),
                          env=dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0"))
    output = done.stdout + done.stderr
    assert done.returncode == 0, output
    assert "[comanip] stopped" in output, output
    assert "Traceback" not in output and "Exception" not in output and "error" not in output.lower(), output


CTRL_C_IN_IMPORTS = """
import os, signal, sys
import comanip_ros  # (the package's top level, which the entry point's wrapper imports before main)

class CtrlCAtImport:  # a real SIGINT as rclpy starts to be imported, the node's modules half loaded
    def find_spec(self, name, path=None, target=None):
        if name == "rclpy":
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None

sys.meta_path.insert(0, CtrlCAtImport())
from comanip_ros.ros import main
sys.exit(main(["comanip_node"]))
"""


def test_ctrl_c_while_the_node_modules_load_is_a_quiet_stop(tmp_path):
    """Ctrl-C as ``comanip_node`` imports rclpy and the node's modules: the documented Ctrl-C end (exit
    code 0, the stopped line), no KeyboardInterrupt traceback."""
    driver = tmp_path / "ctrl_c.py"
    driver.write_text(CTRL_C_IN_IMPORTS)
    done = subprocess.run([sys.executable, str(driver)], capture_output=True, text=True, timeout=60, cwd=str(ROOT),
                          env=dict(os.environ, PYTHONUNBUFFERED="1"))
    output = done.stdout + done.stderr
    assert done.returncode == 0 and "[comanip] stopped" in output, (done.returncode, output)
    assert "Traceback" not in output and "KeyboardInterrupt" not in output, output


@pytest.mark.parametrize("argv", [["--help"], ["-h"], ["--help", "--ros-args", "-p", "feasible_set:=torque"]])
def test_help_prints_the_usage_and_starts_no_node(argv, probe, tmp_path):
    """``ros2 run comanip_ros comanip_node --help``: the usage on stdout, exit code 0, no node (an
    argument after ``--ros-args`` is rclpy's: ``-p x:=--help`` is not a help request)."""
    from harness.process import ChildProcess
    from rosnode import ros2_command, require_package

    require_package()
    before = set(probe.node.get_node_names())
    with ChildProcess([*ros2_command(), "run", "comanip_ros", "comanip_node", *argv], tmp_path / "help.log",
                      stdout=subprocess.PIPE, text=True) as run:
        code = run.wait(30.0)
        started = "comanip" in set(probe.node.get_node_names()) - before
        run.stop(signal.SIGINT, group=True, timeout=10.0)  # (a node started instead: ended, with its group)
        stdout, stderr = run.process.stdout.read(), run.output()
    assert code == 0, (code, stdout, stderr)
    assert stdout.startswith("usage: comanip_node") and "--ros-args" in stdout, stdout
    assert "comanip ready" not in stdout + stderr and not started


def test_an_argument_after_ros_args_is_not_a_help_request():
    from comanip_ros.ros import _own_arguments

    assert _own_arguments(["--ros-args", "-p", "name:=--help"]) == []
    assert _own_arguments(["-h", "--ros-args", "-p", "a:=1"]) == ["-h"]


def test_an_unreadable_parameter_file_is_one_line_and_exit_code_2(tmp_path):
    for path in (tmp_path / "missing.yaml", tmp_path / "broken.yaml"):
        if path.name == "broken.yaml":
            path.write_text("/**:\n  ros__parameters: {max_rate: [1\n")
        with NodeProcess(path) as node:
            assert node.wait() == 2, node.output()
            output = node.output()
            errors = [line for line in output.splitlines() if line.startswith("[comanip] error")]
            assert len(errors) == 1 and "params file" in errors[0] and ".c:" not in errors[0], output
            assert "Traceback" not in output


def test_empty_lists_may_be_written_as_such(probe, talos, tmp_path):
    robot, q = talos
    params = talos_params(passive_joints=[], effort_limit_joints=[], effort_limit_values=[])
    with NodeProcess(params) as node:
        area = probe.subscribe(Float64, node.topic("horizontal_area"))
        assert wait_for(lambda: len(area) > 2, 30.0, Talker(probe, robot, q)), node.output()


def test_a_namespace_moves_every_topic_and_the_node(probe, talos):
    robot, q = talos
    with NodeProcess(talos_params(), namespace="/robot7") as node:
        radii = probe.subscribe(Vector3Stamped, "/robot7/comanip/radii")
        talk = Talker(probe, robot, q, joint_topic="/robot7/joint_states")
        assert wait_for(lambda: len(radii) > 2, 30.0, talk), node.output()
        assert probe.get_parameters("/robot7/comanip", "weighting") == ["torque_limits"]


@pytest.mark.parametrize("robot_name", ["talos", "go2", "g1", "default"])
def test_every_shipped_parameter_file_launches_and_serves(robot_name, probe, robots):
    ns = f"/shipped_{robot_name}"
    node = NodeProcess(how="launch", namespace=ns, launch_args=[f"robot:={robot_name}", f"namespace:={ns}"])
    with node:
        out = outputs(probe, node)
        preset = PRESETS["talos" if robot_name == "default" else robot_name]
        robot = robots["talos" if robot_name == "default" else robot_name]
        q = preset.standing_configuration(robot)
        joints = probe.publisher(JointState, f"{ns}/joint_states")
        contact_pubs = []
        # the shipped files name the sensor topics relative: they follow the namespace
        if robot_name == "talos":
            contact_pubs = [(probe.publisher(WrenchStamped, f"{ns}/{t}"), "wrench")
                            for t in ("left_ankle_ft", "right_ankle_ft")]
        elif robot_name == "g1":
            contact_pubs = [(probe.publisher(WrenchStamped, f"{ns}/{t}"), "wrench")
                            for t in ("left_foot_wrench", "right_foot_wrench")]
        elif robot_name == "go2":
            contact_pubs = [(probe.publisher(Bool, f"{ns}/foot_contact/{leg}"), "bool") for leg in ("FL", "FR", "RL", "RR")]
        else:  # default.yaml: the model comes from /robot_description
            description = probe.publisher(String, "/robot_description", LATCHED)
            description.publish(String(data=preset.urdf_path().read_text()))

        def talk():
            for pub, kind in contact_pubs:
                if kind == "bool":
                    pub.publish(Bool(data=True))
                else:
                    w = WrenchStamped()
                    w.wrench.force.z = 500.0
                    pub.publish(w)
            joints.publish(joint_state(robot, q, stamp=(3, 0)))

        assert wait_for(lambda: len(out["radii"]) > 2 and len(out["diagnostics"]) > 0, 40.0, talk), node.output()
        names = probe.list_parameters(node.name)
        assert {"urdf_path", "weighting", "contacts", "marker_rate"} <= set(names)
        contacts = probe.get_parameters(node.name, "contacts")[0]
        assert list(contacts) == [c.frame for c in preset.contacts] or robot_name == "default"
        if robot_name != "default":  # (the base orientation comes from the contacts here: not q's exactly)
            analyzer = ManipulabilityAnalyzer(robot, preset.contacts)
            assert out["area"].last().data == pytest.approx(analyzer.compute(q).horizontal_area, rel=1e-3)
        assert node.stop(signal.SIGINT) == 0


# ---------------------------------------------------------------------------- the shell itself
def test_the_node_shadows_no_rclpy_node_attribute():
    """``ComanipNode`` once assigned ``self._subscriptions``, rclpy's own list: Ctrl-C then
    ended in a traceback and ``use_sim_time`` never got ``/clock``. No name it sets or defines may
    be one of rclpy's ``Node``."""
    import ast
    import inspect

    import rclpy
    from rclpy.node import Node

    from comanip_ros.ros import node as node_module

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        plain = Node("comanip_shadow_probe", context=context)
        taken = set(dir(Node)) | set(vars(plain))
        plain.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    tree = ast.parse(inspect.getsource(node_module.ComanipNode))
    assigned = {t.attr for n in ast.walk(tree) if isinstance(n, (ast.Assign, ast.AugAssign, ast.AnnAssign))
                for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
                for t in ast.walk(t) if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name)
                and t.value.id == "self"}
    defined = {n.name for n in tree.body[0].body if isinstance(n, ast.FunctionDef)} - {"__init__"}
    assert assigned, "the check found no assignment: it would pass whatever the code"
    assert not (assigned | defined) & taken, sorted((assigned | defined) & taken)


def test_the_markers_bytes_are_what_rclpy_serialises():
    """The node publishes ``~/markers`` as bytes of its own (``marker_array_bytes``): rclpy's
    serialisation of the same MarkerArray built from rclpy's classes gives the same bytes, mesh,
    DELETEs and non-ASCII frame included."""
    from rclpy.serialization import serialize_message

    from comanip_ros.conversion.encode import marker_array_bytes
    from comanip_ros.conversion.messages import MessageTypes
    from comanip_ros.conversion.outputs import marker_array
    from comanip_ros.pipeline import BalancePipeline, PipelineConfig

    types = MessageTypes.from_ros()
    robot = PRESETS["talos"].load()
    q = PRESETS["talos"].standing_configuration(robot)
    pipeline = BalancePipeline(PipelineConfig.from_parameters(talos_params(feasible_set="torque")), types)
    pipeline.model.frame_id = "pelvis_ütf8"
    msg = JointState(name=[j.name for j in robot.joints], position=[float(q[j.idx_q]) for j in robot.joints])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    for foot in FEET:  # (a contact never heard from is unknown: no evaluation, no markers)
        pipeline.on_contact_value(foot, True, 0.0)
    pipeline.on_joint_state(msg, now=0.0)
    markers = pipeline.marker_set(0.01)
    assert any(len(m.points) > 1000 for m in markers.specs)  # the zonotope's mesh
    assert marker_array_bytes(markers) == bytes(serialize_message(marker_array(types, markers)))
    stale = pipeline.marker_set(100.0)
    assert {m.action for m in stale.specs} == {2}
    assert marker_array_bytes(stale) == bytes(serialize_message(marker_array(types, stale)))


def test_the_diagnostics_bytes_are_what_rclpy_serialises():
    """The node publishes ``/diagnostics`` as the bytes the output bag writes (``diagnostic_array_bytes``,
    from the rclpy DiagnosticArray the pipeline builds: levels are bytes there): rclpy's serialisation
    of the same message gives the same bytes, every level and non-ASCII text included."""
    from rclpy.serialization import serialize_message

    from comanip_ros.conversion.encode import diagnostic_array_bytes
    from comanip_ros.conversion.messages import MessageTypes
    from comanip_ros.pipeline import BalancePipeline, PipelineConfig

    types = MessageTypes.from_ros()
    robot = PRESETS["talos"].load()
    q = PRESETS["talos"].standing_configuration(robot)
    pipeline = BalancePipeline(PipelineConfig.from_parameters(talos_params(feasible_set="friction")), types)
    pipeline.status_prefix = "r1/comanip_ü"
    msg = JointState(name=[j.name for j in robot.joints], position=[float(q[j.idx_q]) for j in robot.joints])
    levels = set()
    for k in range(3):
        msg.header.stamp.sec = 12 + k
        pipeline.on_joint_state(msg, now=0.6 * k)
        array_msg = pipeline.diagnostics(0.6 * k + 0.1)
        levels |= {s.level for s in array_msg.status}
        assert diagnostic_array_bytes(array_msg) == bytes(serialize_message(array_msg))
    assert len(levels) >= 2
    cls = types.DiagnosticStatus
    every = types.DiagnosticArray(status=[cls(level=level, name="ä" * k, values=[types.KeyValue(key="k", value="v")])
                                          for k, level in enumerate((cls.OK, cls.WARN, cls.ERROR, cls.STALE))])
    assert diagnostic_array_bytes(every) == bytes(serialize_message(every))
