"""Output messages: the ellipsoid as ROS messages, RViz/Foxglove markers and diagnostics.

The numbers the outputs carry (:func:`output_frame`, the polygons, the :class:`MarkerSpec` of each
marker) are made here once; the node and the output bag write them as bytes of
:mod:`.encode`. The message-object builders (:func:`ellipsoid_messages`, :func:`cycle_messages`,
:func:`feasible_messages`, :func:`friction_messages`, :func:`marker_array`) remain for the tests, which
serialise them with rosbags' and rclpy's serialisers as the independent truth of those bytes, and for
Python callers who want message objects (``BalancePipeline.on_joint_state(..., messages=True)``, its
``markers`` and ``friction_messages``; the benchmarks); neither the node nor the output bag calls them.
A cycle's messages, bytes and stamped metrics read one computation of its output-frame numbers
(``CycleResult.output`` and ``com``, made with :func:`output_frame`).
:func:`diagnostic_status` and :func:`diagnostic_array` build the diagnostics the pipeline returns
(both shells then write :func:`~.encode.diagnostic_array_bytes` of them).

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
from dataclasses import dataclass, field
from typing import Any, Iterable, NamedTuple, Optional

import numpy as np

from ..core.ellipsoid import Ellipsoid
from .messages import MessageTypes, color, copy_stamp, duration, header, point, quaternion, vector3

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
    return _ellipsoid_messages(types, output_frame(e, R), com.tolist(), e.horizontal_area, stamp, frame_id)


def cycle_messages(types: MessageTypes, result, stamp, frame_id: str):
    """:func:`ellipsoid_messages` of a cycle (a :class:`~comanip_ros.pipeline.evaluation.CycleResult`), from
    the output-frame numbers it computed once (``output``, ``com``) for every output of the cycle."""
    return _ellipsoid_messages(types, result.output, result.com.tolist(), result.ellipsoid.horizontal_area,
                               stamp, frame_id)


def _ellipsoid_messages(types: MessageTypes, output: tuple, com: list, area: float, stamp, frame_id: str):
    (r1, r2, r3), (qx, qy, qz, qw), (cx, cy, cz) = output
    px, py, pz = com
    if types.positional:  # the same messages, each field by position (messages.POSITIONAL_FIELDS: rosbags')
        h = types.Header(stamp, frame_id)
        return (types.Vector3Stamped(h, types.Vector3(r1, r2, r3)),
                types.PoseStamped(h, types.Pose(types.Point(px, py, pz), types.Quaternion(qx, qy, qz, qw))),
                types.Vector3Stamped(h, types.Vector3(cx, cy, cz)), types.Float64(float(area)))
    h = types.Header(stamp=stamp, frame_id=frame_id)
    radii = types.Vector3Stamped(header=h, vector=types.Vector3(x=r1, y=r2, z=r3))
    pose = types.PoseStamped(header=h, pose=types.Pose(position=types.Point(x=px, y=py, z=pz),
                                                       orientation=types.Quaternion(x=qx, y=qy, z=qz, w=qw)))
    center = types.Vector3Stamped(header=h, vector=types.Vector3(x=cx, y=cy, z=cz))
    return radii, pose, center, types.Float64(data=float(area))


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


#: Marker ``type`` and ``action`` values (fixed by ``visualization_msgs/Marker``; a test compares them).
ARROW, SPHERE, LINE_STRIP, LINE_LIST, TEXT_VIEW_FACING, TRIANGLE_LIST = 0, 2, 4, 5, 9, 11
ADD, DELETE = 0, 2
_NO_POINTS = np.zeros((0, 3))
_NO_COLORS = np.zeros((0, 4))
_NO_POINTS.flags.writeable = _NO_COLORS.flags.writeable = False


@dataclass(frozen=True)
class MarkerSpec:
    """What one Marker (id 0 of its namespace) says, as numbers: :func:`marker_array` makes the
    message objects of a list of them (bags, tests), :func:`~comanip_ros.conversion.encode.marker_array_bytes`
    its serialised bytes (the node). A feasible set's mesh has thousands of points: as an ``(n, 3)``
    array they cost microseconds to serialise, as Point objects milliseconds."""

    ns: str
    kind: int
    action: int = ADD
    position: tuple = (0.0, 0.0, 0.0)  # m, output frame
    orientation: tuple = (0.0, 0.0, 0.0, 1.0)  # x, y, z, w
    scale: tuple = (1.0, 1.0, 1.0)
    rgba: tuple = (1.0, 1.0, 1.0, 1.0)
    points: np.ndarray = field(default_factory=lambda: _NO_POINTS)  # (n, 3), m, output frame
    colors: np.ndarray = field(default_factory=lambda: _NO_COLORS)  # (n, 4) rgba, one per point or none
    text: str = ""
    lifetime: float = 0.0  # s; 0: until replaced
    stamp: Any = None  # None: the array's


class MarkerSet(NamedTuple):
    """The markers of one sending: their specs, the stamp (``sec``, ``nanosec``) and frame of their headers."""

    specs: list
    stamp: Any
    frame_id: str


def marker_array(types: MessageTypes, markers: MarkerSet):
    """The MarkerArray message of ``markers``, every field given (rosbags needs them; Jazzy has
    texture and mesh_file)."""
    out = []
    for m in markers.specs:
        stamp = markers.stamp if m.stamp is None else m.stamp
        if not isinstance(stamp, types.Time):  # the bag decoders' plain stamps
            stamp = copy_stamp(types, stamp)
        out.append(types.Marker(
            header=header(types, stamp, markers.frame_id),
            ns=m.ns,
            id=0,
            type=m.kind,
            action=m.action,
            pose=types.Pose(position=point(types, m.position), orientation=quaternion(types, m.orientation)),
            scale=vector3(types, m.scale),
            color=color(types, *m.rgba),
            lifetime=duration(types, m.lifetime),
            frame_locked=False,
            points=[types.Point(x=x, y=y, z=z) for x, y, z in m.points.tolist()],
            colors=[types.ColorRGBA(r=r, g=g, b=b, a=a) for r, g, b, a in m.colors.tolist()],
            texture_resource="",
            texture=types.CompressedImage(header=header(types, stamp, ""), format="", data=types.uint8s([])),
            uv_coordinates=[],
            text=m.text,
            mesh_resource="",
            mesh_file=types.MeshFile(filename="", data=types.uint8s([])),
            mesh_use_embedded_materials=False,
        ))
    return types.MarkerArray(markers=out)


def ellipsoid_markers(e: Ellipsoid, R: np.ndarray, com: np.ndarray, scale: float, lifetime: float = 1.0) -> list:
    """The markers of one evaluation (see the module docstring). ``scale``: m per m/s^2."""
    axes = R.T @ e.axes
    radii = e.radii
    com = np.asarray(com, dtype=float)
    position = tuple(com.tolist())
    diam = tuple(max(2.0 * r * scale, 1e-4) for r in radii.tolist())  # a zero radius still draws, flat
    markers = [MarkerSpec(MARKER_NAMESPACES[0], SPHERE, position=position, orientation=rotation_to_quaternion(axes),
                          scale=diam, rgba=(0.2, 0.6, 1.0, 0.35), lifetime=lifetime)]
    tips = (axes * (radii * scale)).T  # row i: semi-axis i
    line_points = np.empty((6, 3))
    line_points[0::2], line_points[1::2] = com - tips, com + tips
    line_colors = np.repeat(np.array([c + (1.0,) for c in _AXIS_COLORS]), 2, axis=0)
    width = max(0.05 * scale * float(radii[0]), 0.002)
    markers.append(MarkerSpec(MARKER_NAMESPACES[1], LINE_LIST, scale=(width, 0.0, 0.0), points=line_points,
                              colors=line_colors, lifetime=lifetime))
    h = e.horizontal
    t = np.linspace(0.0, 2.0 * math.pi, _ELLIPSE_POINTS + 1)
    c, s = math.cos(h.angle), math.sin(h.angle)
    world = np.zeros((_ELLIPSE_POINTS + 1, 3))
    a, b = scale * h.semi_major * np.cos(t), scale * h.semi_minor * np.sin(t)
    world[:, 0], world[:, 1] = a * c - b * s, a * s + b * c
    markers.append(MarkerSpec(MARKER_NAMESPACES[2], LINE_STRIP, scale=(width, 0.0, 0.0), rgba=(1.0, 0.75, 0.1, 1.0),
                              points=com + world @ R, lifetime=lifetime))  # rows: R^T world
    center = R.T @ e.center * scale
    markers.append(MarkerSpec(MARKER_NAMESPACES[3], ARROW, scale=(width, 2 * width, 3 * width),
                              rgba=(0.8, 0.3, 0.9, 1.0), points=np.array([com, com + center]), lifetime=lifetime))
    up = R.T @ np.array([0.0, 0.0, 1.0])
    label = (f"area {e.horizontal_area:.0f} (m/s^2)^2\n"
             f"radii {radii[0]:.0f} {radii[1]:.0f} {radii[2]:.0f} m/s^2")
    markers.append(MarkerSpec(MARKER_NAMESPACES[4], TEXT_VIEW_FACING,
                              position=tuple((com + up * (scale * float(radii[0]) + 0.1)).tolist()),
                              scale=(0.0, 0.0, 0.06), text=label, lifetime=lifetime))
    return markers


def _mesh(vertices: np.ndarray, triangles: np.ndarray, center: np.ndarray, R: np.ndarray, com: np.ndarray,
          scale: float) -> np.ndarray:
    """A TRIANGLE_LIST's points: each triangle's corners (acceleration vertices, world) relative to
    ``center``, scaled and put around the CoM in the output frame."""
    corners = vertices[triangles.reshape(-1)] - center
    return com + scale * corners @ R  # rows: R^T (scale v)


def feasible_markers(zonotope, R: np.ndarray, com: np.ndarray, scale: float, lifetime: float = 1.0,
                     mesh_lifetime: Optional[float] = None) -> list:
    """The torque-limit set's markers (see the module docstring): its horizontal projection as a
    closed line and, when ``mesh_lifetime`` is given, its boundary as triangles (thousands of points
    for a humanoid: the caller sends them less often, to last that long), both around the CoM like the
    ellipsoid's."""
    ring = feasible_polygon(zonotope, R, com, scale)
    reach = float(np.abs(np.asarray(zonotope.horizontal.vertices) - zonotope.center[:2]).max(initial=0.0))
    width = max(0.02 * scale * reach, 0.002)
    markers = [MarkerSpec(FEASIBLE_NAMESPACES[1], LINE_STRIP, scale=(width, 0.0, 0.0), rgba=(0.95, 0.4, 0.05, 1.0),
                          points=np.vstack((ring, ring[:1])), lifetime=lifetime)]
    if mesh_lifetime is not None:
        markers.insert(0, MarkerSpec(FEASIBLE_NAMESPACES[0], TRIANGLE_LIST, rgba=(0.95, 0.55, 0.1, 0.25),
                                     points=_mesh(zonotope.vertices, zonotope.triangles, zonotope.center, R, com,
                                                  scale), lifetime=mesh_lifetime))
    return markers


def friction_markers(numbers, scale: float, lifetime: float = 1.0, mesh_lifetime: Optional[float] = None) -> list:
    """A friction set's markers, stamped with its own stamp: its horizontal projection as a closed
    line and, when computed and ``mesh_lifetime`` is given, its 3-D polytope as triangles, in the
    namespaces of the torque-limit set's (one feasible set at a time)."""
    R, com, stamp = numbers.rotation, numbers.com, numbers.stamp
    markers = []
    if numbers.polytope is not None and mesh_lifetime is not None:
        vertices, triangles = numbers.polytope
        markers.append(MarkerSpec(FEASIBLE_NAMESPACES[0], TRIANGLE_LIST, rgba=(0.2, 0.75, 0.35, 0.25),
                                  points=_mesh(vertices, triangles, numbers.center, R, com, scale),
                                  lifetime=mesh_lifetime, stamp=stamp))
    ring = horizontal_polygon(numbers.vertices, numbers.center, R, com, scale)
    if len(ring):
        width = max(0.02 * scale * float(np.abs(np.asarray(numbers.vertices) - numbers.center[:2]).max()), 0.002)
        markers.append(MarkerSpec(FEASIBLE_NAMESPACES[1], LINE_STRIP, scale=(width, 0.0, 0.0),
                                  rgba=(0.1, 0.6, 0.2, 1.0), points=np.vstack((ring, ring[:1])), lifetime=lifetime,
                                  stamp=stamp))
    return markers


def delete_markers(namespaces: Iterable[str] = MARKER_NAMESPACES) -> list:
    """DELETE for each namespace (id 0): the markers no longer apply."""
    return [MarkerSpec(ns, SPHERE, DELETE) for ns in namespaces]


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
