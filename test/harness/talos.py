"""Talos (talos_reduced of example-robot-data) for the node: its joint-state stream and the node's
parameters with both feet as Bool-sourced surface contacts and an odometry."""

from __future__ import annotations

import array
import math

import numpy as np

TALOS_URDF = "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf"


def talos_parameters(extra=()) -> dict:
    """config/talos.yaml's model, the two feet as ``surface`` contacts with ``bool`` sources on
    ``left_contact`` and ``right_contact`` and ``odometry_topic: odom`` (topics relative: in the
    node's namespace); ``extra``: more ``name=value`` parameters (the value read as YAML, e.g.
    ``feasible_set=torque``), over these."""
    import yaml

    params = {"urdf_path": TALOS_URDF, "floating_base": True, "weighting": "torque_limits",
              "joint_states_topics": ["joint_states"], "contacts": ["left_sole_link", "right_sole_link"],
              "contact": {"left_sole_link": {"kind": "surface", "source": "bool", "topic": "left_contact"},
                          "right_sole_link": {"kind": "surface", "source": "bool", "topic": "right_contact"}},
              "base_orientation": "auto", "odometry_topic": "odom", "marker_scale": 0.002,
              "area_warn": 2500.0, "area_error": 1000.0}
    for name, _, value in (p.partition("=") for p in extra):
        params[name] = yaml.safe_load(value)
    return params


class TalosStream:
    """The 32 joints of talos_reduced: half-sitting plus a small sinusoid, as JointState messages."""

    AMPLITUDE = 0.02  # rad
    FREQUENCY = 0.5  # Hz

    def __init__(self):
        from comanip_ros.core.robots import PRESETS

        preset = PRESETS["talos"]
        robot = preset.load()
        q = preset.standing_configuration(robot)
        self.names = [j.name for j in robot.joints]
        self.q0 = np.array([q[j.idx_q] for j in robot.joints])
        self.phase = np.linspace(0.0, 2.0 * math.pi, len(self.names), endpoint=False)
        self.omega = 2.0 * math.pi * self.FREQUENCY

    def fill(self, msg, t: float) -> None:
        angle = self.omega * t + self.phase
        msg.position = array.array("d", (self.q0 + self.AMPLITUDE * np.sin(angle)).tobytes())
        msg.velocity = array.array("d", (self.AMPLITUDE * self.omega * np.cos(angle)).tobytes())

    def message(self, t: float = 0.0):
        from sensor_msgs.msg import JointState

        msg = JointState()
        msg.header.frame_id = ""
        msg.name = list(self.names)
        self.fill(msg, t)
        return msg
