"""Convex polygons of horizontal CoM accelerations: what the feasible sets' horizontal projections and
level cuts are (the torque-limit zonotope's :class:`~comanip_ros.feasible.zonotope.Zonogon` and level
cut, the friction set's :class:`~comanip_ros.feasible.friction.FrictionPolygon`).

A polygon's ``guaranteed_acceleration`` is the balance measure the node publishes: the largest ``a``
(m/s^2) such that every horizontal acceleration of norm ``<= a`` is feasible, the origin's least signed
distance to an edge's line.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .cache import cached_property

_ONES2 = np.ones(2)


class ConvexPolygon:
    """A convex polygon of horizontal CoM accelerations (world x, y; m/s^2), possibly empty: the level
    cut ``cddot_z = 0`` of a :class:`TorqueZonotope`.

    - ``vertices``: counter-clockwise (n x 2, m/s^2); ``n = 0`` when empty, 1 for a point, 2 for a
      segment (the plane only touches the set).
    - ``is_empty``: no vertex.
    - ``area``: (m/s^2)^2; 0 for a point, a segment or the empty set.
    - ``guaranteed_acceleration``: the largest ``a`` (m/s^2) such that every acceleration of norm
      ``<= a`` lies in it: the minimum over edges of the origin's signed distance to the edge's line
      (negative when the origin is outside). A point or a segment holds no disc: minus the origin's
      distance to it (0 when the origin lies on it). ``-inf`` when empty: no acceleration at all is
      feasible.
    """

    def __init__(self, vertices, area: Optional[float] = None, guaranteed_acceleration: Optional[float] = None):
        self.vertices = np.asarray(vertices, dtype=float).reshape(-1, 2)
        # Known already to whoever built it: then the cached properties are not computed.
        if area is not None:
            self.area = area
        if guaranteed_acceleration is not None:
            self.guaranteed_acceleration = guaranteed_acceleration

    @classmethod
    def from_checked(cls, vertices: np.ndarray, area: float, guaranteed_acceleration: float) -> "ConvexPolygon":
        """From vertices already checked (n x 2 floats) and their area and guaranteed acceleration."""
        polygon = cls.__new__(cls)
        polygon.vertices, polygon.area, polygon.guaranteed_acceleration = vertices, area, guaranteed_acceleration
        return polygon

    def __repr__(self) -> str:
        return f"ConvexPolygon({len(self.vertices)} vertices, area {self.area:.6g})"

    @property
    def is_empty(self) -> bool:
        return not len(self.vertices)

    @cached_property
    def area(self) -> float:
        p = self.vertices
        if len(p) < 3:
            return 0.0
        q = _next_rows(p)
        return 0.5 * float((p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]).sum())

    @cached_property
    def guaranteed_acceleration(self) -> float:
        p = self.vertices
        if not len(p):
            return -math.inf
        if len(p) < 3:
            return -origin_distance(p)
        e = _next_rows(p) - p
        return float(((p[:, 0] * e[:, 1] - p[:, 1] * e[:, 0]) / np.sqrt((e * e) @ _ONES2)).min())


def convex_polygon(points: np.ndarray, length_tol: float, area_tol: float) -> ConvexPolygon:
    """The convex polygon whose boundary points (in convex position, with repeats) are ``points``:
    sorted by angle about their mean, repeats within ``length_tol`` dropped. A polygon whose area is
    at most ``area_tol`` times its squared size lies on a line: its two ends (or a point)."""
    if not len(points):
        return ConvexPolygon(points)
    mean = points.sum(axis=0) / len(points)
    d = points - mean
    p = points.take(np.argsort(np.arctan2(d[:, 1], d[:, 0])), axis=0)
    gap = _next_rows(p) - p
    distinct = (gap * gap) @ _ONES2 > length_tol * length_tol
    if not distinct.all():
        if not distinct.any():
            return ConvexPolygon(p[:1], 0.0)
        p = p[distinct]
    d = p - mean
    size2 = float(((d * d) @ _ONES2).max())
    if len(p) >= 3:
        q = _next_rows(p)
        area = 0.5 * float((p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]).sum())
        if area > area_tol * size2:
            return ConvexPolygon(p, area)
    far = d[np.argmax((d * d) @ _ONES2)]
    along = d @ far
    ends = p[[int(np.argmin(along)), int(np.argmax(along))]]
    if float(np.sqrt(((ends[1] - ends[0]) ** 2).sum())) <= length_tol:
        return ConvexPolygon(ends[:1], 0.0)
    return ConvexPolygon(ends, 0.0)


def origin_distance(points: np.ndarray) -> float:
    """Distance from the origin to a point (1 x 2) or a segment (2 x 2)."""
    a = points[0]
    if len(points) == 1:
        return float(np.sqrt(a @ a))
    e = points[1] - a
    t = min(max(-(a @ e) / (e @ e), 0.0), 1.0) if e @ e > 0.0 else 0.0
    closest = a + t * e
    return float(np.sqrt(closest @ closest))


def _next_rows(p: np.ndarray) -> np.ndarray:
    """``p`` shifted up by one row, cyclically (the next vertex of each)."""
    return np.concatenate((p[1:], p[:1]))


__all__ = ["ConvexPolygon"]
