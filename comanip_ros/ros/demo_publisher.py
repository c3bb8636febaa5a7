"""``comanip_demo_publisher``: the built-in demo's Talos motion, live and looped at real time.

The motion is the one of ``comanip demo`` (:func:`comanip_ros.bag.demo.synthesize_weight_shift`:
Talos shifts its weight onto its left foot, lifts the right one, puts it back). One loop of it is
computed at startup and its messages built once; a timer on the steady clock then publishes them
sample after sample, the loop over and over, stamped with the current ROS time. The schedule does
not drift: sample ``k`` is due at ``start + k / rate`` and the timer publishes every sample that is
due (a late wake-up catches up, a long stall skips ahead).

Publishes, all names relative (``--ros-args -r __ns:=/r1`` moves them):

- ``joint_states`` (sensor_msgs/JointState) at ``rate``;
- ``left_ankle_ft``, ``right_ankle_ft`` (geometry_msgs/WrenchStamped, frames ``left_sole_link`` /
  ``right_sole_link``: the weight share of each foot) at ``rate``;
- ``base_imu`` (sensor_msgs/Imu, the base's orientation and angular velocity) at ``rate / 2``;
- ``robot_description`` (std_msgs/String, the Talos URDF) once, RELIABLE and TRANSIENT_LOCAL with
  depth 1, as robot_state_publisher offers it;
- ``/tf`` (tf2_msgs/TFMessage): ``odom_frame`` -> ``base_frame``, the base's pose in the motion
  (it moves a few centimetres sideways over the left foot), at ``rate``.

Parameters (read at startup): ``rate`` (Hz, 200), ``duration`` (s, one loop: 12), ``odom_frame``
(``odom``), ``base_frame`` (``base_link``), ``publish_tf`` (true).
"""

from __future__ import annotations

import array
import math
import signal
import sys
import time

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from . import interrupt

# RELIABLE: what robot_state_publisher's joint_states subscription asks for; best-effort
# subscribers (comanip_node's sensor inputs) match it too.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
GRAVITY = 9.81
#: s: the most a late wake-up catches up on; beyond it the schedule skips ahead to the present.
MAX_CATCH_UP = 0.25


class Sample:
    """The messages of one instant of the loop (their stamps are set when they are published)."""

    __slots__ = ("joints", "left", "right", "imu", "tf")

    def __init__(self, joints, left, right, imu, tf):
        self.joints, self.left, self.right, self.imu, self.tf = joints, left, right, imu, tf


def _wrench(force: float, frame: str) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.frame_id = frame
    msg.wrench.force.z = float(force)
    return msg


def build_samples(robot, frames, rate: float, odom_frame: str, base_frame: str) -> list:
    """One loop of messages from demo.py's frames ``(t, q, v, left_force, right_force)``. The last
    frame is the first one's pose again (the motion starts and ends standing on both feet): it is
    left out, so that the loop does not repeat an instant."""
    loop = frames[:-1] if len(frames) > 1 else frames
    names = [j.name for j in robot.joints]
    samples = []
    for k, (_t, q, v, f_left, f_right) in enumerate(loop):
        joints = JointState()
        joints.name = names
        positions = []
        for j in robot.joints:
            if j.continuous:  # (cos, sin) in Pinocchio, an angle in JointState
                positions.append(math.atan2(q[j.idx_q + 1], q[j.idx_q]))
            else:
                positions.append(float(q[j.idx_q]))
        joints.position = array.array("d", positions)
        joints.velocity = array.array("d", (float(v[j.idx_v]) for j in robot.joints))
        imu = None
        if k % 2 == 0:  # the IMU at half the joint rate, as in the demo's bag
            imu = Imu()
            imu.header.frame_id = "imu_link"
            x, y, z, w = (float(c) for c in q[3:7])
            imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = x, y, z, w
            imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = (float(c) for c in v[3:6])
            imu.linear_acceleration.z = GRAVITY
        transform = TransformStamped()
        transform.header.frame_id = odom_frame
        transform.child_frame_id = base_frame
        transform.transform.translation.x, transform.transform.translation.y, transform.transform.translation.z = \
            (float(c) for c in q[0:3])
        r = transform.transform.rotation
        r.x, r.y, r.z, r.w = (float(c) for c in q[3:7])
        samples.append(Sample(joints, _wrench(f_left, "left_sole_link"), _wrench(f_right, "right_sole_link"), imu,
                              TFMessage(transforms=[transform])))
    return samples


class DemoPublisher(Node):
    """The thin rclpy shell: parameters, publishers, the robot description and the timer."""

    def __init__(self):
        super().__init__("comanip_demo")
        self.rate = float(self.declare_parameter("rate", 200.0).value)
        duration = float(self.declare_parameter("duration", 12.0).value)
        odom_frame = str(self.declare_parameter("odom_frame", "odom").value)
        base_frame = str(self.declare_parameter("base_frame", "base_link").value)
        publish_tf = bool(self.declare_parameter("publish_tf", True).value)
        if not (self.rate > 0.0 and math.isfinite(self.rate)) or not (duration > 0.0 and math.isfinite(duration)):
            raise ValueError(f"rate ({self.rate}) and duration ({duration}) must be positive")

        from ..bag.demo import synthesize_weight_shift
        from ..core.robots import PRESETS

        self.pub_description = self.create_publisher(String, "robot_description", DESCRIPTION_QOS)
        self.pub_description.publish(String(data=PRESETS["talos"].urdf_path().read_text()))
        started = time.monotonic()
        robot, frames = synthesize_weight_shift(duration, self.rate)
        self.samples = build_samples(robot, frames, self.rate, odom_frame, base_frame)
        self.pub_joints = self.create_publisher(JointState, "joint_states", SENSOR_QOS)
        self.pub_left = self.create_publisher(WrenchStamped, "left_ankle_ft", SENSOR_QOS)
        self.pub_right = self.create_publisher(WrenchStamped, "right_ankle_ft", SENSOR_QOS)
        self.pub_imu = self.create_publisher(Imu, "base_imu", SENSOR_QOS)
        self.pub_tf = self.create_publisher(TFMessage, "/tf", TF_QOS) if publish_tf else None
        self.get_logger().info(
            f"comanip demo: Talos weight shift, {len(self.samples)} samples ({len(self.samples) / self.rate:g} s) "
            f"at {self.rate:g} Hz computed in {time.monotonic() - started:.1f} s, looped at real time")
        # The schedule: sample n (counted from the start, over the loops) is due at start + n / rate.
        self._start = time.monotonic()
        self._start_ns = self.get_clock().now().nanoseconds
        self._next = 0
        self._timer = self.create_timer(1.0 / self.rate, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _tick(self) -> None:
        due = int((time.monotonic() - self._start) * self.rate)
        if due - self._next > MAX_CATCH_UP * self.rate:  # a long stall: do not flood, skip to the present
            self._next = due
        while self._next <= due:
            self._publish(self._next)
            self._next += 1

    def _publish(self, n: int) -> None:
        sample = self.samples[n % len(self.samples)]
        ns = self._start_ns + round(n * 1e9 / self.rate)
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        # sensors first, then the joints of the same instant (as in the demo's bag)
        sample.left.header.stamp = stamp
        self.pub_left.publish(sample.left)
        sample.right.header.stamp = stamp
        self.pub_right.publish(sample.right)
        if sample.imu is not None:
            sample.imu.header.stamp = stamp
            self.pub_imu.publish(sample.imu)
        sample.joints.header.stamp = stamp
        self.pub_joints.publish(sample.joints)
        if self.pub_tf is not None:
            sample.tf.transforms[0].header.stamp = stamp
            self.pub_tf.publish(sample.tf)


def main(args=None) -> int:
    ctrl_c = interrupt.install()  # (before rclpy.init, which chains its handler to this one)
    try:
        rclpy.init(args=args)
    except KeyboardInterrupt:
        return 0
    ctrl_c.rclpy_runs()
    node = None
    code = 0
    try:
        node = DemoPublisher()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - a signal while the node was being built shows as rcl errors
        if rclpy.ok():
            print(f"[comanip_demo] error: {exc}", file=sys.stderr)
            code = 2
    finally:
        # Ctrl-C in a terminal reaches the node and ros2 launch forwards another: the second one must
        # not interrupt the shutdown.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
