"""Output messages: the ellipsoid as ROS messages, RViz/Foxglove markers and diagnostics.

All vectors are expressed in the output frame (by default the base frame, ``frame_id``), given as
``R`` = world-from-output rotation; the horizontal plane is the world's (normal against gravity).

Markers (namespaces stable, one id each, DELETE when they no longer apply):

- ``comanip/ellipsoid``: a SPHERE at the CoM; RViz and Foxglove take ``scale`` as diameters, so
  ``scale = 2 r * marker_scale``; its orientation is the right-handed frame of the principal axes.
- ``comanip/axes``: LINE_LIST of the three principal semi-axes (red, green, blue: largest first).
- ``comanip/horizontal``: LINE_STRIP of the horizontal projection, drawn in the horizontal plane
  through the CoM.
- ``comanip/center``: ARROW from the CoM along ``cddot_vg`` (the zero-torque acceleration).
- ``comanip/label``: TEXT_VIEW_FACING with the area and radii.

With the exact torque-limit set (``feasible_set: torque``), drawn like the ellipsoid (around the CoM,
relative to ``cddot_vg``, scaled by ``marker_scale``) so that the two overlay:

- ``comanip/feasible``: TRIANGLE_LIST of the zonotope's boundary, semi-transparent (thousands of
  points for a humanoid: sent every :data:`~comanip_ros.pipeline.pipeline.MESH_PERIOD` only);
- ``comanip/feasible_horizontal``: LINE_STRIP of its horizontal projection (a convex polygon), in the
  horizontal plane through the CoM, as ``~/feasible/horizontal_polygon`` gives it.

With the friction set (``feasible_set: friction``) the same namespaces show its projection and, at a
lower rate, its 3-D polytope (green).
"""

from __future__ import annotations

import math
from typing import Iterable, Optional, Sequence

import numpy as np

from ..core.ellipsoid import Ellipsoid
from .messages import MessageTypes, color, duration, header, point, quaternion, vector3

MARKER_NAMESPACES = ("comanip/ellipsoid", "comanip/axes", "comanip/horizontal", "comanip/center", "comanip/label")
FEASIBLE_NAMESPACES = ("comanip/feasible", "comanip/feasible_horizontal")
_AXIS_COLORS = ((0.9, 0.2, 0.2), (0.2, 0.8, 0.2), (0.2, 0.4, 0.95))
_ELLIPSE_POINTS = 48


def rotation_to_quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (det +1): Shepperd's method,
    which divides by the largest of the four candidate terms (stable for every rotation)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(R, dtype=float).tolist()
    trace = m00 + m11 + m22
    if trace > max(m00, m11, m22):
        s = 2.0 * math.sqrt(1.0 + trace)
        x, y, z, w = (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s
    elif m00 >= m11 and m00 >= m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        x, y, z, w = 0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s
    elif m11 >= m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        x, y, z, w = (m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        x, y, z, w = (m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if w < 0:
        n = -n
    return (x / n, y / n, z / n, w / n)


def output_frame(e: Ellipsoid, R: np.ndarray) -> tuple[list, tuple, list]:
    """Radii, the principal axes as a quaternion (x, y, z, w) and the centre, in the output frame
    whose world-from-output rotation is ``R``: what the messages and the bag CSV report."""
    Rt = R.T
    return e.radii.tolist(), rotation_to_quaternion(Rt @ e.axes), (Rt @ e.center).tolist()


def rotations_to_quaternions(R: np.ndarray) -> np.ndarray:
    """:func:`rotation_to_quaternion` of each of the ``(n, 3, 3)`` rotations ``R``, vectorised
    (the same branches and operations, so the same numbers): ``(n, 4)`` as (x, y, z, w)."""
    R = np.asarray(R, dtype=float)
    m00, m01, m02 = R[:, 0, 0], R[:, 0, 1], R[:, 0, 2]
    m10, m11, m12 = R[:, 1, 0], R[:, 1, 1], R[:, 1, 2]
    m20, m21, m22 = R[:, 2, 0], R[:, 2, 1], R[:, 2, 2]
    trace = m00 + m11 + m22
    branch = np.where(trace > np.maximum(np.maximum(m00, m11), m22), 0,
                      np.where((m00 >= m11) & (m00 >= m22), 1, np.where(m11 >= m22, 2, 3)))
    with np.errstate(invalid="ignore", divide="ignore"):  # the branches not taken may be NaN
        s = 2.0 * np.sqrt(np.choose(branch, (1.0 + trace, 1.0 + m00 - m11 - m22, 1.0 + m11 - m00 - m22,
                                             1.0 + m22 - m00 - m11)))
        candidates = np.array([
            [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s],
            [0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s],
            [(m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s],
            [(m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s],
        ])  # (branch, component, n)
    xyzw = candidates[branch, :, np.arange(len(branch))]
    x, y, z, w = xyzw.T
    n = np.sqrt(x * x + y * y + z * z + w * w)
    n = np.where(w < 0, -n, n)
    return xyzw / n[:, None]


def output_frames(radii: np.ndarray, axes: np.ndarray, centers: np.ndarray, R: np.ndarray) -> np.ndarray:
    """:func:`output_frame` of ``n`` evaluations at once (bag analysis): ``radii`` (n, 3), ``axes``
    (n, 3, 3, columns), ``centers`` (n, 3) in the world, ``R`` (n, 3, 3) world from output. Returns
    ``(n, 10)``: r1 r2 r3, axes quaternion (x, y, z, w), centre in the output frame."""
    Rt = np.transpose(R, (0, 2, 1))
    return np.hstack((radii, rotations_to_quaternions(Rt @ axes), (Rt @ centers[:, :, None])[:, :, 0]))


def ellipsoid_messages(types: MessageTypes, e: Ellipsoid, R: np.ndarray, com: np.ndarray, stamp, frame_id: str):
    """``(radii Vector3Stamped, axes PoseStamped, center Vector3Stamped, horizontal_area Float64)``.

    ``R``: world-from-output rotation; ``com``: CoM position in the output frame (m). The three
    stamped messages share one Header object.
    """
    (r1, r2, r3), (qx, qy, qz, qw), (cx, cy, cz) = output_frame(e, R)
    px, py, pz = com.tolist()
    h = types.Header(stamp=stamp, frame_id=frame_id)
    radii = types.Vector3Stamped(header=h, vector=types.Vector3(x=r1, y=r2, z=r3))
    pose = types.PoseStamped(header=h, pose=types.Pose(position=types.Point(x=px, y=py, z=pz),
                                                       orientation=types.Quaternion(x=qx, y=qy, z=qz, w=qw)))
    center = types.Vector3Stamped(header=h, vector=types.Vector3(x=cx, y=cy, z=cz))
    return radii, pose, center, types.Float64(data=float(e.horizontal_area))


def horizontal_polygon(vertices, center, R: np.ndarray, com: np.ndarray, scale: float) -> np.ndarray:
    """A polygon of horizontal CoM accelerations as drawn: its ``vertices`` (n, 2; world x, y, m/s^2)
    taken relative to ``center`` (``cddot_vg``), scaled by ``scale`` (m per m/s^2) and put in the
    horizontal plane through the CoM ``com`` (output frame, m): ``(n, 3)`` points in the output frame
    (world-from-output ``R``)."""
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 2) - np.asarray(center, dtype=float)[:2]
    world = np.zeros((len(vertices), 3))
    world[:, :2] = scale * vertices
    return com + world @ R  # rows: R^T (scale v)


def feasible_polygon(zonotope, R: np.ndarray, com: np.ndarray, scale: float) -> np.ndarray:
    """The horizontal projection of the torque-limit set as drawn (:func:`horizontal_polygon`)."""
    return horizontal_polygon(zonotope.horizontal.vertices, zonotope.center, R, com, scale)


def polygon_stamped(types: MessageTypes, points: np.ndarray, stamp, frame_id: str):
    return types.PolygonStamped(header=header(types, stamp, frame_id), polygon=types.Polygon(
        points=[types.Point32(x=float(x), y=float(y), z=float(z)) for x, y, z in points.tolist()]))


def feasible_messages(types: MessageTypes, result, scale: float, stamp, frame_id: str):
    """``(~/feasible/horizontal_area Float64, ~/feasible/guaranteed_acceleration Float64,
    ~/feasible/horizontal_polygon PolygonStamped)`` of a cycle's torque-limit set."""
    z = result.ellipsoid.feasible
    polygon = polygon_stamped(types, feasible_polygon(z, result.rotation, result.com, scale), stamp, frame_id)
    return (types.Float64(data=float(z.horizontal.area)),
            types.Float64(data=float(z.horizontal.guaranteed_acceleration)), polygon)


def friction_messages(types: MessageTypes, numbers, scale: float, frame_id: str):
    """The same three messages for a friction set (``numbers``: a
    :class:`~comanip_ros.pipeline.friction.FrictionNumbers` of a cycle), and ``~/feasible/friction_empty``
    (Bool): no torque in the box keeps every contact."""
    points = horizontal_polygon(numbers.vertices, numbers.center, numbers.rotation, numbers.com, scale)
    return (types.Float64(data=float(numbers.area)), types.Float64(data=float(numbers.guaranteed_acceleration)),
            polygon_stamped(types, points, numbers.stamp, frame_id), types.Bool(data=bool(numbers.empty)))


def _marker(types: MessageTypes, stamp, frame_id: str, ns: str, kind: int, action: int, *, position=(0, 0, 0),
            orientation=(0, 0, 0, 1), scale=(1, 1, 1), rgba=(1, 1, 1, 1), points: Sequence = (),
            colors: Sequence = (), text: str = "", lifetime: float = 0.0):
    """A Marker with every field given (rosbags needs them; Jazzy has texture and mesh_file)."""
    return types.Marker(
        header=header(types, stamp, frame_id),
        ns=ns,
        id=0,
        type=kind,
        action=action,
        pose=types.Pose(position=point(types, position), orientation=quaternion(types, orientation)),
        scale=vector3(types, scale),
        color=color(types, *rgba),
        lifetime=duration(types, lifetime),
        frame_locked=False,
        points=list(points),
        colors=list(colors),
        texture_resource="",
        texture=types.CompressedImage(header=header(types, stamp, ""), format="", data=types.uint8s([])),
        uv_coordinates=[],
        text=text,
        mesh_resource="",
        mesh_file=types.MeshFile(filename="", data=types.uint8s([])),
        mesh_use_embedded_materials=False,
    )


def ellipsoid_markers(types: MessageTypes, e: Ellipsoid, R: np.ndarray, com: np.ndarray, stamp, frame_id: str,
                      scale: float, lifetime: float = 1.0):
    """The MarkerArray of one evaluation (see the module docstring). ``scale``: m per m/s^2."""
    M = types.Marker
    axes = R.T @ e.axes
    radii = e.radii
    quat = rotation_to_quaternion(axes)
    diam = [max(2.0 * r * scale, 1e-4) for r in radii.tolist()]  # a zero radius still draws, flat
    markers = [
        _marker(types, stamp, frame_id, MARKER_NAMESPACES[0], M.SPHERE, M.ADD, position=com, orientation=quat,
                scale=diam, rgba=(0.2, 0.6, 1.0, 0.35), lifetime=lifetime),
    ]
    line_points, line_colors = [], []
    for i in range(3):
        tip = axes[:, i] * radii[i] * scale
        line_points += [point(types, com - tip), point(types, com + tip)]
        line_colors += [color(types, *_AXIS_COLORS[i]), color(types, *_AXIS_COLORS[i])]
    width = max(0.05 * scale * float(radii[0]), 0.002)
    markers.append(_marker(types, stamp, frame_id, MARKER_NAMESPACES[1], M.LINE_LIST, M.ADD, scale=(width, 0, 0),
                           points=line_points, colors=line_colors, lifetime=lifetime))
    h = e.horizontal
    u = np.array([math.cos(h.angle), math.sin(h.angle), 0.0])
    w = np.array([-math.sin(h.angle), math.cos(h.angle), 0.0])
    ring = []
    for k in range(_ELLIPSE_POINTS + 1):
        t = 2 * math.pi * k / _ELLIPSE_POINTS
        world = scale * (h.semi_major * math.cos(t) * u + h.semi_minor * math.sin(t) * w)
        ring.append(point(types, com + R.T @ world))
    markers.append(_marker(types, stamp, frame_id, MARKER_NAMESPACES[2], M.LINE_STRIP, M.ADD, scale=(width, 0, 0),
                           rgba=(1.0, 0.75, 0.1, 1.0), points=ring, lifetime=lifetime))
    center = R.T @ e.center * scale
    markers.append(_marker(types, stamp, frame_id, MARKER_NAMESPACES[3], M.ARROW, M.ADD,
                           scale=(width, 2 * width, 3 * width), rgba=(0.8, 0.3, 0.9, 1.0),
                           points=[point(types, com), point(types, com + center)], lifetime=lifetime))
    up = R.T @ np.array([0.0, 0.0, 1.0])
    label = (f"area {e.horizontal_area:.0f} (m/s^2)^2\n"
             f"radii {radii[0]:.0f} {radii[1]:.0f} {radii[2]:.0f} m/s^2")
    markers.append(_marker(types, stamp, frame_id, MARKER_NAMESPACES[4], M.TEXT_VIEW_FACING, M.ADD,
                           position=com + up * (scale * float(radii[0]) + 0.1), scale=(0, 0, 0.06),
                           rgba=(1, 1, 1, 1), text=label, lifetime=lifetime))
    return types.MarkerArray(markers=markers)


def feasible_markers(types: MessageTypes, zonotope, R: np.ndarray, com: np.ndarray, stamp, frame_id: str,
                     scale: float, lifetime: float = 1.0, mesh_lifetime: Optional[float] = None) -> list:
    """The torque-limit set's markers (see the module docstring): its horizontal projection as a
    closed line and, when ``mesh_lifetime`` is given, its boundary as triangles (thousands of points
    for a humanoid: the caller sends them less often, to last that long), both around the CoM like the
    ellipsoid's."""
    M = types.Marker
    ring = feasible_polygon(zonotope, R, com, scale).tolist()
    ring.append(ring[0])
    reach = float(np.abs(np.asarray(zonotope.horizontal.vertices) - zonotope.center[:2]).max(initial=0.0))
    width = max(0.02 * scale * reach, 0.002)
    markers = [_marker(types, stamp, frame_id, FEASIBLE_NAMESPACES[1], M.LINE_STRIP, M.ADD, scale=(width, 0, 0),
                       rgba=(0.95, 0.4, 0.05, 1.0), points=[types.Point(x=x, y=y, z=z) for x, y, z in ring],
                       lifetime=lifetime)]
    if mesh_lifetime is not None:
        corners = zonotope.vertices[zonotope.triangles.reshape(-1)] - zonotope.center
        points = (com + scale * corners @ R).tolist()  # rows: R^T (scale v), in the output frame
        markers.insert(0, _marker(types, stamp, frame_id, FEASIBLE_NAMESPACES[0], M.TRIANGLE_LIST, M.ADD,
                                  rgba=(0.95, 0.55, 0.1, 0.25), points=[types.Point(x=x, y=y, z=z) for x, y, z in points],
                                  lifetime=mesh_lifetime))
    return markers


def friction_markers(types: MessageTypes, numbers, stamp, frame_id: str, scale: float, lifetime: float = 1.0,
                     mesh_lifetime: Optional[float] = None) -> list:
    """A friction set's markers: its horizontal projection as a closed line and, when computed and
    ``mesh_lifetime`` is given, its 3-D polytope as triangles, in the namespaces of the torque-limit
    set's (one feasible set at a time)."""
    M = types.Marker
    R, com = numbers.rotation, numbers.com
    ring = horizontal_polygon(numbers.vertices, numbers.center, R, com, scale).tolist()
    markers = []
    if numbers.polytope is not None and mesh_lifetime is not None:
        vertices, triangles = numbers.polytope
        corners = vertices[triangles.reshape(-1)] - numbers.center
        points = (com + scale * corners @ R).tolist()
        markers.append(_marker(types, stamp, frame_id, FEASIBLE_NAMESPACES[0], M.TRIANGLE_LIST, M.ADD,
                               rgba=(0.2, 0.75, 0.35, 0.25), points=[types.Point(x=x, y=y, z=z) for x, y, z in points],
                               lifetime=mesh_lifetime))
    if ring:
        ring.append(ring[0])
        width = max(0.02 * scale * float(np.abs(np.asarray(numbers.vertices) - numbers.center[:2]).max()), 0.002)
        markers.append(_marker(types, stamp, frame_id, FEASIBLE_NAMESPACES[1], M.LINE_STRIP, M.ADD, scale=(width, 0, 0),
                               rgba=(0.1, 0.6, 0.2, 1.0), points=[types.Point(x=x, y=y, z=z) for x, y, z in ring],
                               lifetime=lifetime))
    return markers


def delete_markers(types: MessageTypes, stamp, frame_id: str, namespaces: Iterable[str] = MARKER_NAMESPACES):
    """DELETE for each namespace (id 0): the markers no longer apply."""
    M = types.Marker
    return types.MarkerArray(markers=[_marker(types, stamp, frame_id, ns, M.SPHERE, M.DELETE) for ns in namespaces])


# ---------------------------------------------------------------------------- diagnostics
def diagnostic_status(types: MessageTypes, level: str, name: str, message: str, hardware_id: str,
                      values: dict):
    """One DiagnosticStatus; ``level`` is OK, WARN, ERROR or STALE (taken from the class: rclpy
    spells levels as bytes, rosbags as ints)."""
    cls = types.DiagnosticStatus
    return cls(level=getattr(cls, level), name=name, message=message, hardware_id=hardware_id,
               values=[types.KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()])


def diagnostic_array(types: MessageTypes, stamp, statuses: list):
    return types.DiagnosticArray(header=header(types, stamp, ""), status=statuses)


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
