"""The stamped message and the evaluate service under a real ROS 2 (issue 28): every ``~/metrics`` stamp is
a sent joint state's and its values the standard topics'; ``~/evaluate`` of the posture the node evaluated
gives ``~/metrics``' numbers, of another posture the independent KKT truth, of a bad request a reason, and
the node keeps serving with its own outputs unchanged. They need the package's generated interfaces (a
colcon build): skipped without them, failed with ``COMANIP_REQUIRE_ROS=1``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rosnode import REQUIRED, NodeProcess, wait_for  # noqa: I100 - skips first

from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from comanip_ros.core.contacts import Contact  # noqa: E402
from oracle import constrained_jtau, kkt_com_acceleration  # noqa: E402
from test_node_ros import FEET, Talker, joint_state, talos_params  # noqa: E402

try:
    from comanip_ros.msg import BalanceMetrics
    from comanip_ros.srv import EvaluatePosture
except ImportError as exc:  # the package installed by pip, or not built
    if REQUIRED:
        raise
    pytest.skip(f"the package's interfaces are not built ({exc}): build it with colcon", allow_module_level=True)


def _stamp(msg) -> tuple:
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


def _request(robot, q, contacts=FEET, feasible_set=EvaluatePosture.Request.NONE, quat=None):
    request = EvaluatePosture.Request()
    request.joint_state = joint_state(robot, q, stamp=(3, 4))
    request.contacts = list(contacts)
    request.feasible_set = feasible_set
    if quat is not None:
        request.has_base_orientation = True
        o = request.base_orientation
        o.x, o.y, o.z, o.w = (float(c) for c in quat)
    return request


def test_every_metrics_stamp_is_a_sent_joint_states_and_its_values_the_topics(probe, talos):
    robot, q = talos
    with NodeProcess(talos_params(feasible_set="torque")) as node:
        metrics = probe.subscribe(BalanceMetrics, node.topic("metrics"))
        radii = probe.subscribe(Vector3Stamped, node.topic("radii"))
        area = probe.subscribe(Float64, node.topic("feasible/horizontal_area"))
        talk = Talker(probe, robot, q)
        assert wait_for(lambda: len(metrics) >= 20 and len(radii) >= 20, 30.0, talk), node.output()
        sent = {(7, k) for k in range(1, talk.count + 1)}
        got = metrics.all()
        assert {_stamp(m) for m in got} <= sent  # every stamp one of a sent joint state's
        by_stamp = {_stamp(r): r for r in radii.all()}
        paired = [(m, by_stamp[_stamp(m)]) for m in got if _stamp(m) in by_stamp]
        assert len(paired) >= 10
        for m, r in paired:
            assert tuple(m.radii) == (r.vector.x, r.vector.y, r.vector.z)  # the same numbers, bit for bit
            assert m.header.frame_id == r.header.frame_id == "base_link"
            assert m.feasible_set == BalanceMetrics.TORQUE and list(m.contacts) == list(FEET)
            assert not math.isnan(m.torque_horizontal_area) and len(m.torque_horizontal_polygon) > 2
        assert area.last().data in {m.torque_horizontal_area for m in got}
        assert node.stop() == 0


def test_the_evaluate_service_answers_without_changing_the_node(probe, talos, rng):
    robot, q0 = talos
    with NodeProcess(talos_params()) as node:
        metrics = probe.subscribe(BalanceMetrics, node.topic("metrics"))
        talk = Talker(probe, robot, q0)
        assert wait_for(lambda: len(metrics) >= 5, 30.0, talk), node.output()
        live = metrics.last()
        service = node.topic("evaluate")

        # the posture the node evaluates (its odometry's level base): the same numbers as ~/metrics
        same = probe.call(EvaluatePosture, service, _request(robot, q0, quat=(0.0, 0.0, 0.0, 1.0)))
        assert same.success and same.reason == "ok", same.reason
        m = same.metrics
        np.testing.assert_allclose(m.radii, live.radii, rtol=1e-9)
        assert m.horizontal_area == pytest.approx(live.horizontal_area, rel=1e-9)
        np.testing.assert_allclose([m.center.x, m.center.y, m.center.z],
                                   [live.center.x, live.center.y, live.center.z], rtol=1e-9, atol=1e-9)
        assert _stamp(m) == (3, 4)

        # another posture, on one foot, the base tilted: the independent KKT truth
        q = q0.copy()
        q[7:] += rng.uniform(-0.05, 0.05, robot.nv - 6)
        quat = np.array([0.03, -0.02, 0.2, 1.0])
        quat /= np.linalg.norm(quat)
        other = probe.call(EvaluatePosture, service, _request(robot, q, contacts=FEET[:1], quat=quat))
        assert other.success, other.reason
        qe = q.copy()
        qe[:3], qe[3:7] = 0.0, quat
        contacts = [Contact(FEET[0], "surface")]
        Jtau = constrained_jtau(robot, contacts, qe)
        A = (Jtau * (robot.num_actuated * robot.effort_limits ** 2)) @ Jtau.T  # torque_limits' W^-1
        radii = np.sqrt(np.clip(np.linalg.eigvalsh(A)[::-1], 0.0, None))
        np.testing.assert_allclose(other.metrics.radii, radii, rtol=1e-9)
        center = kkt_com_acceleration(robot, contacts, qe, np.zeros(robot.nv), np.zeros(robot.num_actuated))
        import pinocchio as pin
        R = pin.Quaternion(quat[3], *quat[:3]).matrix()  # the outputs are in the base frame
        c = other.metrics.center
        np.testing.assert_allclose([c.x, c.y, c.z], R.T @ center, rtol=1e-9, atol=1e-9)
        assert list(other.metrics.contacts) == [FEET[0]]

        # bad requests: a reason each, and the node keeps serving
        missing = _request(robot, q0)
        missing.joint_state.name = missing.joint_state.name[1:]
        missing.joint_state.position = missing.joint_state.position[1:]
        nan = _request(robot, q0)
        nan.joint_state.position[2] = math.nan
        for request, expected in ((_request(robot, q0, contacts=("no_such_frame",)), "no_such_frame"),
                                  (missing, "no position"), (nan, "position"),
                                  (_request(robot, q0, feasible_set=7), "feasible_set")):
            answer = probe.call(EvaluatePosture, service, request)
            assert not answer.success and expected in answer.reason, answer.reason
        count = len(metrics)
        assert wait_for(lambda: len(metrics) > count + 5, 10.0, talk)
        after = metrics.last()
        assert after.horizontal_area == pytest.approx(live.horizontal_area, rel=1e-12)  # its state unchanged
        assert list(after.contacts) == list(FEET)
        assert node.stop() == 0
