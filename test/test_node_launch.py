"""The node under rclpy and launch_testing: publish JointState and contacts, receive every output
topic, change parameters at run time. Runs under ``colcon test`` on a ROS 2 Jazzy machine (with
example-robot-data installed); skipped, with the reason, elsewhere.
"""

import os
import time
import unittest

import pytest

try:
    import launch
    import launch_ros.actions
    import launch_testing
    import launch_testing.actions
    import launch_testing.asserts
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, Vector3Stamped
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool, Float64
    from visualization_msgs.msg import MarkerArray
except ImportError as exc:  # not a ROS 2 machine
    if os.environ.get("COMANIP_REQUIRE_ROS") == "1":  # CI's ROS leg: a broken set-up must not pass as skipped
        raise
    pytest.skip(f"ROS 2 (rclpy, launch_testing) is not installed ({exc}); the node tests run under "
                "`colcon test` on a ROS 2 Jazzy machine", allow_module_level=True)

if int(pytest.__version__.split(".")[0]) >= 9:
    _REASON = ("launch_testing's pytest plugin does not load under pytest 9; run the node tests with "
               "pytest < 9 (Ubuntu 24.04 ships 7.4)")
    if os.environ.get("COMANIP_REQUIRE_ROS") == "1":  # CI's ROS leg: as for a missing ROS piece, fail
        pytest.fail(f"{_REASON}, and COMANIP_REQUIRE_ROS is set: pytest {pytest.__version__} cannot run them",
                    pytrace=False)
    pytest.skip(_REASON, allow_module_level=True)

# A private, local DDS domain for this test run.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))

FEET = ("FL_foot", "FR_foot", "RL_foot", "RR_foot")
GO2_JOINTS = [f"{leg}_{j}_joint" for leg in ("FL", "FR", "RL", "RR") for j in ("hip", "thigh", "calf")]
STANDING = {"hip": 0.0, "thigh": 0.8, "calf": -1.5}


def _parameters():
    params = {
        "urdf_path": "package://example-robot-data/robots/go2_description/urdf/go2.urdf",
        "contacts": list(FEET),
        "marker_rate": 20.0,
        "diagnostics_rate": 2.0,
        "area_warn": 1.0,
    }
    for foot in FEET:
        params[f"contact.{foot}.kind"] = "point"
        params[f"contact.{foot}.source"] = "bool"
        params[f"contact.{foot}.topic"] = f"/test/contact/{foot}"
    return params


def _truth_areas():
    """``pi sqrt(det A_xy)`` of the torque-limit ellipsoid (17) and of the identity weighting's, for Go2
    standing on its four feet, level (its feet are at one height: the contacts' orientation is level too),
    from the oracle's Jtau (a dense KKT solve, test/oracle.py)."""
    import math

    import numpy as np

    from comanip_ros.core.robots import PRESETS
    from oracle import constrained_jtau

    robot = PRESETS["go2"].load()
    q = robot.neutral()
    for name in GO2_JOINTS:
        q[robot.joint(name).idx_q] = STANDING[name.split("_")[1]]
    Jtau = constrained_jtau(robot, PRESETS["go2"].contacts, q)

    def area(winv):
        A = (Jtau * winv) @ Jtau.T
        return math.pi * math.sqrt(np.linalg.det(A[:2, :2]))

    return area(robot.num_actuated * robot.effort_limits**2), area(np.ones(robot.num_actuated))


@pytest.mark.launch_test
def generate_test_description():
    node = launch_ros.actions.Node(package="comanip_ros", executable="comanip_node", name="comanip",
                                   parameters=[_parameters()], output="screen")
    return launch.LaunchDescription([node, launch_testing.actions.ReadyToTest()]), {"comanip": node}


class TestComanipNode(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rclpy.init()
        cls.node = rclpy.create_node("comanip_test_probe")

    @classmethod
    def tearDownClass(cls):
        cls.node.destroy_node()
        rclpy.shutdown()

    def _spin_until(self, predicate, timeout, publish=None):
        end = time.monotonic() + timeout
        while time.monotonic() < end and not predicate():
            if publish is not None:
                publish()
            rclpy.spin_once(self.node, timeout_sec=0.02)
        return predicate()

    def _set(self, name, value):
        client = self.node.create_client(SetParameters, "/comanip/set_parameters")
        self.assertTrue(client.wait_for_service(timeout_sec=10.0))
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=10.0)
        self.node.destroy_client(client)
        return future.result().results[0]

    def test_outputs_and_runtime_parameters(self, proc_output):
        received = {}
        topics = {"/comanip/radii": Vector3Stamped, "/comanip/axes": PoseStamped, "/comanip/center": Vector3Stamped,
                  "/comanip/horizontal_area": Float64, "/comanip/markers": MarkerArray, "/diagnostics": DiagnosticArray}
        subs = [self.node.create_subscription(cls, topic, lambda m, t=topic: received.setdefault(t, []).append(m), 10)
                for topic, cls in topics.items()]
        joint_pub = self.node.create_publisher(JointState, "/joint_states", 10)
        contact_pubs = [self.node.create_publisher(Bool, f"/test/contact/{foot}", 10) for foot in FEET]
        stamp = self.node.get_clock().now().to_msg()

        def publish():
            msg = JointState()
            msg.header.stamp = stamp
            msg.name = GO2_JOINTS
            msg.position = [STANDING[n.split("_")[1]] for n in GO2_JOINTS]
            joint_pub.publish(msg)
            for pub in contact_pubs:
                pub.publish(Bool(data=True))

        self.assertTrue(self._spin_until(lambda: all(t in received for t in topics), 30.0, publish),
                        f"missing outputs: {sorted(set(topics) - set(received))}")
        radii = received["/comanip/radii"][-1]
        self.assertEqual(radii.header.frame_id, "base")
        self.assertEqual((radii.header.stamp.sec, radii.header.stamp.nanosec), (stamp.sec, stamp.nanosec))
        self.assertGreater(radii.vector.x, radii.vector.z)
        self.assertGreater(radii.vector.z, 0.0)
        area = received["/comanip/horizontal_area"][-1].data
        self.assertGreater(area, 0.0)
        # The number the node exists to publish, against truth from outside the package's formulas.
        truth, identity_truth = _truth_areas()
        self.assertAlmostEqual(area / truth, 1.0, places=6)
        q = received["/comanip/axes"][-1].pose.orientation
        self.assertAlmostEqual(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, places=9)
        names = {s.name for m in received["/diagnostics"] for s in m.status}
        self.assertTrue({"comanip: balance", "comanip: contacts", "comanip: base orientation"} <= names)

        # Run-time parameters: a good change applies, a bad one and a read-only one are refused.
        self.assertTrue(self._set("weighting", "identity").successful)
        refused = self._set("weighting", "fastest")
        self.assertFalse(refused.successful)
        self.assertIn("weighting", refused.reason)
        self.assertFalse(self._set("urdf_path", "/tmp/x.urdf").successful)
        received.pop("/comanip/horizontal_area")
        self.assertTrue(self._spin_until(lambda: "/comanip/horizontal_area" in received, 10.0, publish))
        self.assertNotAlmostEqual(received["/comanip/horizontal_area"][-1].data, area, places=3)
        self.assertAlmostEqual(received["/comanip/horizontal_area"][-1].data / identity_truth, 1.0, places=6)

        # Bad input keeps the node serving: a JointState with mismatched arrays.
        bad = JointState()
        bad.name = GO2_JOINTS
        bad.position = [0.0]
        joint_pub.publish(bad)
        received.pop("/comanip/horizontal_area")
        self.assertTrue(self._spin_until(lambda: "/comanip/horizontal_area" in received, 10.0, publish))
        for sub in subs:
            self.node.destroy_subscription(sub)


@launch_testing.post_shutdown_test()
class TestComanipShutdown(unittest.TestCase):
    def test_exit_code(self, proc_info):
        # Processes stopped by launch exit with -2 (SIGINT).
        launch_testing.asserts.assertExitCodes(proc_info, allowable_exit_codes=[0, -2])
