"""The paper's illustrative robots: planar serial chains.

Every link has unit mass and unit length with its CoM at the middle; the first joint attaches the
chain to the ground and is passive, the others are actuated revolute joints (axis z, so the chain
moves in the world's xy plane). A ``tip`` frame marks the end point of the last link: a point
contact there is the paper's "end point fixed". With gravity in the plane of motion (``gravity``
along -y, say) the chain stands in a vertical plane, as in the paper's Figs. 2 and 3.
"""

from __future__ import annotations

from typing import Optional, Sequence, Union

import numpy as np

from .model import RobotModel


def _unit_links(links: int, first_parent: str, axis: str, bound: float, effort: float) -> list:
    """URDF lines of ``links`` unit links (1 kg, centre of mass at mid-length, inertia of a thin rod
    about y and z) joined end to end by revolute joints about ``axis`` (limits +-``bound`` rad,
    ``effort`` N m), the first carried by ``first_parent``, then a fixed ``tip`` at the end."""
    parts = []
    for i in range(1, links + 1):
        parts.append(
            f'  <link name="link{i}"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>'
            f'<inertia ixx="0.001" iyy="{1 / 12}" izz="{1 / 12}" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
        parent = first_parent if i == 1 else f"link{i - 1}"
        offset = "0 0 0" if i == 1 else "1 0 0"
        parts.append(
            f'  <joint name="joint{i}" type="revolute"><parent link="{parent}"/><child link="link{i}"/>'
            f'<origin xyz="{offset}"/><axis xyz="{axis}"/>'
            f'<limit effort="{effort}" lower="-{bound}" upper="{bound}" velocity="10"/></joint>'
        )
    parts.append('  <link name="tip"/>')
    parts.append(f'  <joint name="tip_joint" type="fixed"><parent link="link{links}"/><child link="tip"/>'
                 '<origin xyz="1 0 0"/></joint>')
    return parts


def planar_chain_urdf(links: int, effort: float = 1.0) -> str:
    """The URDF of a chain of ``links`` unit links (effort limit ``effort`` on every joint, N m)."""
    parts = ['<?xml version="1.0"?>', f'<robot name="planar_{links}">', '  <link name="ground"/>']
    parts += _unit_links(links, "ground", "0 0 1", 3.1416, effort)
    parts.append("</robot>")
    return "\n".join(parts)


def planar_chain(links: int, torque_limits: Optional[Union[Sequence[float], np.ndarray]] = None,
                 gravity: Sequence[float] = (0.0, 0.0, 0.0)) -> RobotModel:
    """The chain as a fixed-base model, first joint passive; ``torque_limits`` (N m) of the
    ``links - 1`` actuated joints (default 1 each), ``gravity`` (m/s^2, world frame)."""
    robot = RobotModel.from_urdf(planar_chain_urdf(links), floating_base=False, passive_joints=("joint1",),
                                 gravity=gravity)
    if torque_limits is not None:
        robot.set_effort_limits({f"joint{i + 2}": float(t) for i, t in enumerate(torque_limits)})
    return robot


def standing_chain_urdf(links: int, effort: float = 50.0) -> str:
    """A chain of ``links`` unit links standing in the vertical xz plane (joints about y, gravity
    along -z): a planar free base (``base_x``, ``base_z`` prismatic, passive) carries the first joint
    (passive, the ankle). The frame ``foot`` at the ankle translates with the base and does not
    rotate (its axes are the world's): a point contact there is the chain's foot on the ground, as in
    the paper's Figs. 2 and 3; ``tip`` is the end point of the last link (the second foot of Fig. 3)."""
    parts = ['<?xml version="1.0"?>', f'<robot name="standing_{links}">', '  <link name="ground"/>',
             '  <link name="slider_x"/>', '  <link name="foot"/>',
             '  <joint name="base_x" type="prismatic"><parent link="ground"/><child link="slider_x"/>'
             '<axis xyz="1 0 0"/><limit effort="1" lower="-100" upper="100" velocity="10"/></joint>',
             '  <joint name="base_z" type="prismatic"><parent link="slider_x"/><child link="foot"/>'
             '<axis xyz="0 0 1"/><limit effort="1" lower="-100" upper="100" velocity="10"/></joint>']
    parts += _unit_links(links, "foot", "0 1 0", 6.3, effort)
    parts.append("</robot>")
    return "\n".join(parts)


def standing_chain(links: int, effort: float = 50.0) -> RobotModel:
    """:func:`standing_chain_urdf` as a model: the base slides and the ankle are passive; every
    other joint has the torque limit ``effort`` (N m); gravity along -z."""
    return RobotModel.from_urdf(standing_chain_urdf(links, effort), floating_base=False,
                                passive_joints=("base_x", "base_z", "joint1"))


__all__ = ["planar_chain", "planar_chain_urdf", "standing_chain", "standing_chain_urdf"]
