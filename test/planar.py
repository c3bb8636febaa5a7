"""The paper's illustrative planar chains, written as URDF.

Every link has unit mass and unit length with its CoM at the middle; the first joint attaches the
chain to the ground and is passive, the others are actuated revolute joints (axis z, so the chain
moves in the horizontal xy plane and the horizontal projection is the ellipse itself). A ``tip``
frame marks the end point of the last link.
"""


def planar_chain_urdf(links: int, effort: float = 1.0) -> str:
    parts = ['<?xml version="1.0"?>', f'<robot name="planar_{links}">', '  <link name="ground"/>']
    for i in range(1, links + 1):
        parts.append(
            f'  <link name="link{i}"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>'
            f'<inertia ixx="0.001" iyy="{1 / 12}" izz="{1 / 12}" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
        parent = "ground" if i == 1 else f"link{i - 1}"
        offset = "0 0 0" if i == 1 else "1 0 0"
        parts.append(
            f'  <joint name="joint{i}" type="revolute"><parent link="{parent}"/><child link="link{i}"/>'
            f'<origin xyz="{offset}"/><axis xyz="0 0 1"/>'
            f'<limit effort="{effort}" lower="-3.1416" upper="3.1416" velocity="10"/></joint>'
        )
    parts.append('  <link name="tip"/>')
    parts.append(
        f'  <joint name="tip_joint" type="fixed"><parent link="link{links}"/><child link="tip"/>'
        '<origin xyz="1 0 0"/></joint>'
    )
    parts.append("</robot>")
    return "\n".join(parts)
