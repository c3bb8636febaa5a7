"""Real ROS 2 Jazzy messages for the tests, from the rosbags typestore (same fields as rclpy's)."""

from __future__ import annotations

import numpy as np
from rosbags.typesys import Stores, get_typestore

from comanip_ros.conversion import MessageTypes

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = MessageTypes.from_rosbags(TYPESTORE)


def stamp(t: float):
    sec = int(np.floor(t))
    return T.Time(sec=sec, nanosec=int(round((t - sec) * 1e9)))


def joint_state(names, positions, velocities=None, t: float = 0.0, efforts=None):
    return T.JointState(
        header=T.Header(stamp=stamp(t), frame_id=""),
        name=list(names),
        position=np.asarray(positions, dtype=float),
        velocity=np.asarray([] if velocities is None else velocities, dtype=float),
        effort=np.asarray([] if efforts is None else efforts, dtype=float),
    )


def joint_state_of(robot, q, v=None, t: float = 0.0, only=None):
    """The JointState of every single-DoF joint of ``robot`` at ``q`` (angles of continuous joints)."""
    names, pos, vel = [], [], []
    for j in robot.joints:
        if only is not None and j.name not in only:
            continue
        names.append(j.name)
        pos.append(float(np.arctan2(q[j.idx_q + 1], q[j.idx_q])) if j.continuous else float(q[j.idx_q]))
        vel.append(0.0 if v is None else float(v[j.idx_v]))
    return joint_state(names, pos, vel if v is not None else None, t)


def wrench(fz: float, t: float = 0.0, frame: str = "ft", fx: float = 0.0):
    return T.WrenchStamped(header=T.Header(stamp=stamp(t), frame_id=frame),
                           wrench=T.Wrench(force=T.Vector3(x=fx, y=0.0, z=fz), torque=T.Vector3(x=0.0, y=0.0, z=0.0)))


def boolean(value: bool):
    return T.Bool(data=bool(value))


def odometry(quat_xyzw, twist=(0, 0, 0, 0, 0, 0), t: float = 0.0):
    x, y, z, w = quat_xyzw
    lin, ang = twist[:3], twist[3:]
    return T.Odometry(
        header=T.Header(stamp=stamp(t), frame_id="odom"), child_frame_id="base",
        pose=T.PoseWithCovariance(pose=T.Pose(position=T.Point(x=0.0, y=0.0, z=0.0),
                                              orientation=T.Quaternion(x=x, y=y, z=z, w=w)),
                                  covariance=np.zeros(36)),
        twist=T.TwistWithCovariance(twist=T.Twist(linear=T.Vector3(x=lin[0], y=lin[1], z=lin[2]),
                                                  angular=T.Vector3(x=ang[0], y=ang[1], z=ang[2])),
                                    covariance=np.zeros(36)))


def imu(quat_xyzw, omega=(0, 0, 0), t: float = 0.0, has_orientation: bool = True):
    x, y, z, w = quat_xyzw
    cov = np.zeros(9)
    if not has_orientation:
        cov[0] = -1.0
    return T.Imu(header=T.Header(stamp=stamp(t), frame_id="imu"), orientation=T.Quaternion(x=x, y=y, z=z, w=w),
                 orientation_covariance=cov, angular_velocity=T.Vector3(x=omega[0], y=omega[1], z=omega[2]),
                 angular_velocity_covariance=np.zeros(9),
                 linear_acceleration=T.Vector3(x=0.0, y=0.0, z=9.81), linear_acceleration_covariance=np.zeros(9))


def serialize(msg) -> bytes:
    """CDR bytes: fails unless every field is given with the type Jazzy defines."""
    return TYPESTORE.serialize_cdr(msg, msg.__msgtype__)


def roundtrip(msg):
    return TYPESTORE.deserialize_cdr(serialize(msg), msg.__msgtype__)
