"""Robot states for the feasible-set tests: the presets' standing configurations, perturbed ones with
velocities that satisfy the contacts, and the paper's planar chains as robots."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from comanip_ros import RobotModel
from comanip_ros.core.robots import PRESETS
from oracle import consistent_velocity
from planar import planar_chain_urdf


def perturbed(robot: RobotModel, q: np.ndarray, rng, scale: float) -> np.ndarray:
    """``q`` with every joint moved by about ``scale`` rad (the base left where it is)."""
    dv = scale * rng.normal(size=robot.nv)
    if robot.floating_base:
        dv[:6] = 0.0
    return pin.integrate(robot.model, q, dv)


def robot_states(robots, name: str, rng, count: int, scale: float = 0.15):
    """``(robot, contacts, q, v)``: the preset's standing configuration, then perturbed ones with
    velocities that satisfy the contacts."""
    preset, robot = PRESETS[name], robots[name]
    q0 = preset.standing_configuration(robot)
    states = [(robot, preset.contacts, q0, np.zeros(robot.nv))]
    for _ in range(count - 1):
        q = perturbed(robot, q0, rng, scale)
        states.append((robot, preset.contacts, q, consistent_velocity(robot, preset.contacts, q, rng, scale=0.5)))
    return states


def planar_robot(links: int) -> RobotModel:
    return RobotModel.from_urdf(planar_chain_urdf(links), floating_base=False, passive_joints=("joint1",),
                                gravity=(0.0, 0.0, 0.0))
