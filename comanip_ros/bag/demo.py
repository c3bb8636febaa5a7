"""The built-in demo: Talos shifts its weight onto its left foot, lifts the right one, puts it back.

The motion is synthesised on the real Talos model of example-robot-data: the base moves sideways
over the left foot while both soles stay on the ground (closed-loop inverse kinematics of the legs),
the right foot is lifted 5 cm, held, and put down again, and the weight shifts back. The ankle
force sensors read the weight share of each foot. It is written as a real rosbag2 recording
(``/joint_states``, ``/left_ankle_ft``, ``/right_ankle_ft``, ``/base_imu``) and analysed like any bag.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import pinocchio as pin

from ..core.robots import PRESETS

GRAVITY = 9.81

#: The parameters of config/talos.yaml, thresholds included.
TALOS_PARAMETERS = {
    "urdf_path": "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf",
    "contacts": ["left_sole_link", "right_sole_link"],
    "contact": {
        "left_sole_link": {"kind": "surface", "source": "wrench", "topic": "/left_ankle_ft",
                           "force_on": 60.0, "force_off": 30.0},
        "right_sole_link": {"kind": "surface", "source": "wrench", "topic": "/right_ankle_ft",
                            "force_on": 60.0, "force_off": 30.0},
    },
    "imu_topic": "/base_imu",
    "area_warn": 2500.0,
    "area_error": 1000.0,
}


def _smooth(x: float) -> float:
    """0 -> 1 with zero slope at both ends."""
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def weight_shift_profile(t: float, duration: float) -> tuple[float, float]:
    """(lateral shift 0..1 over the left foot, right-foot lift 0..1) at time t."""
    s = t / duration
    shift = _smooth((s - 0.08) / 0.22) - _smooth((s - 0.72) / 0.2)
    lift = _smooth((s - 0.33) / 0.08) - _smooth((s - 0.58) / 0.08)
    return shift, lift


def synthesize_weight_shift(duration: float = 12.0, rate: float = 200.0, lift_height: float = 0.05,
                            progress: Optional[Callable[[int], None]] = None):
    """Frames ``(t, q, v, left_force, right_force)`` of the motion (forces: N, vertical). ``progress``
    is called with the number of frames made since its last call, every 1 % or so."""
    preset = PRESETS["talos"]
    robot = preset.load()
    model, data = robot.model, robot.model.createData()
    q = preset.standing_configuration(robot)
    left, right = (robot.frame_id(c.frame) for c in preset.contacts)
    pin.framesForwardKinematics(model, data, q)
    left_target, right_target = data.oMf[left].copy(), data.oMf[right].copy()
    base0 = q[:3].copy()
    # Over the left foot, keeping a margin inside its sole.
    lateral = 0.85 * (left_target.translation[1] - base0[1])
    legs = [robot.joint(f"leg_{side}_{i}_joint").idx_v for side in ("left", "right") for i in range(1, 7)]
    legs_q = [robot.joint(f"leg_{side}_{i}_joint").idx_q for side in ("left", "right") for i in range(1, 7)]
    weight = pin.computeTotalMass(model) * GRAVITY
    frames = []
    n = int(round(duration * rate)) + 1
    every = max(1, n // 100)
    previous = None
    for k in range(n):
        if progress is not None and k and k % every == 0:
            progress(every)
        t = k / rate
        shift, lift = weight_shift_profile(t, duration)
        q[:3] = base0 + np.array([0.0, lateral * shift, -0.01 * shift])
        swing = right_target.copy()
        swing.translation = swing.translation + np.array([0.0, 0.0, lift_height * lift])
        for _ in range(20):  # Newton steps on the 12 leg joints, base and arms as given
            pin.framesForwardKinematics(model, data, q)
            errors = [pin.log6(data.oMf[fid].actInv(target)).vector for fid, target in
                      ((left, left_target), (right, swing))]
            err = np.concatenate(errors)
            if np.linalg.norm(err) < 1e-10:
                break
            pin.computeJointJacobians(model, data, q)
            J = np.vstack([pin.getFrameJacobian(model, data, fid, pin.LOCAL)[:, legs] for fid in (left, right)])
            q[legs_q] += np.linalg.solve(J, err)
        v = np.zeros(model.nv) if previous is None else pin.difference(model, previous, q) * rate
        previous = q.copy()
        left_share = 0.5 + 0.5 * shift if lift == 0.0 else 1.0
        right_force = weight * (1.0 - left_share) * (1.0 - min(lift * 20.0, 1.0))
        frames.append((t, q.copy(), v, weight - right_force, right_force))
    if progress is not None:
        progress(n - (n - 1) // every * every)  # the frames since the last call
    return robot, frames


def demo_bag_name(storage: str) -> str:
    """The folder name of the demo's bag in ``storage`` (mcap or sqlite3)."""
    return f"talos_weight_shift_{storage}"


def write_demo_bag(path: Path, duration: float = 12.0, rate: float = 200.0, storage: str = "mcap",
                   progress: bool = False) -> Path:
    """Synthesise the motion and write it as a rosbag2 bag at ``path`` (a new directory); ``progress``:
    a progress bar of the synthesis on stderr (tqdm; the inverse kinematics take about half of a demo's
    time)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    T = store.types
    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=int(round(duration * rate)) + 1, unit="sample", file=sys.stderr, desc="synthesising",
                       mininterval=0.5)
        except ImportError:
            pass
    try:
        robot, frames = synthesize_weight_shift(duration, rate, progress=None if bar is None else bar.update)
    finally:
        if bar is not None:
            bar.close()
    names = [j.name for j in robot.joints]
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    start_ns = 1_700_000_000_000_000_000
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Vector3 = T["geometry_msgs/msg/Vector3"]
    with Writer(Path(path), version=9, storage_plugin=plugin) as writer:
        topics = {"/joint_states": "sensor_msgs/msg/JointState", "/left_ankle_ft": "geometry_msgs/msg/WrenchStamped",
                  "/right_ankle_ft": "geometry_msgs/msg/WrenchStamped", "/base_imu": "sensor_msgs/msg/Imu",
                  "/tf": "tf2_msgs/msg/TFMessage", "/robot_description": "std_msgs/msg/String"}
        conn = {t: writer.add_connection(t, m, typestore=store) for t, m in topics.items()}
        # The URDF once, first, for a viewer (RViz's robot model) when the bag is played; the
        # analysis takes the model from the parameters (urdf_path) and leaves it out.
        description = T["std_msgs/msg/String"](data=PRESETS["talos"].urdf_path().read_text())
        writer.write(conn["/robot_description"], start_ns, store.serialize_cdr(description, description.__msgtype__))
        for t, q, v, f_left, f_right in frames:  # sensors first, then the joints of the same instant
            ns = start_ns + int(round(t * 1e9))
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            for topic, force, frame in (("/left_ankle_ft", f_left, "left_sole_link"),
                                        ("/right_ankle_ft", f_right, "right_sole_link")):
                w = T["geometry_msgs/msg/WrenchStamped"](
                    header=Header(stamp=stamp, frame_id=frame),
                    wrench=T["geometry_msgs/msg/Wrench"](force=Vector3(x=0.0, y=0.0, z=float(force)),
                                                         torque=Vector3(x=0.0, y=0.0, z=0.0)))
                writer.write(conn[topic], ns, store.serialize_cdr(w, w.__msgtype__))
            if round(t * rate) % 2 == 0:  # the IMU at half the joint rate
                x, y, z, w_ = q[3:7]
                imu = T["sensor_msgs/msg/Imu"](
                    header=Header(stamp=stamp, frame_id="imu_link"),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w_),
                    orientation_covariance=np.zeros(9), angular_velocity=Vector3(x=v[3], y=v[4], z=v[5]),
                    angular_velocity_covariance=np.zeros(9), linear_acceleration=Vector3(x=0.0, y=0.0, z=GRAVITY),
                    linear_acceleration_covariance=np.zeros(9))
                writer.write(conn["/base_imu"], ns, store.serialize_cdr(imu, imu.__msgtype__))
                # odom -> base_link, the base's pose, for a viewer (not read by the analysis)
                tf = T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
                    header=Header(stamp=stamp, frame_id="odom"), child_frame_id="base_link",
                    transform=T["geometry_msgs/msg/Transform"](
                        translation=Vector3(x=float(q[0]), y=float(q[1]), z=float(q[2])),
                        rotation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w_)))])
                writer.write(conn["/tf"], ns, store.serialize_cdr(tf, tf.__msgtype__))
            js = T["sensor_msgs/msg/JointState"](
                header=Header(stamp=stamp, frame_id=""), name=names,
                position=np.array([q[j.idx_q] for j in robot.joints]),
                velocity=np.array([v[j.idx_v] for j in robot.joints]), effort=np.zeros(0))
            writer.write(conn["/joint_states"], ns, store.serialize_cdr(js, js.__msgtype__))
    return Path(path)


__all__ = ["TALOS_PARAMETERS", "demo_bag_name", "synthesize_weight_shift", "weight_shift_profile", "write_demo_bag"]
