"""The exact set of CoM accelerations the torque box can produce: a zonotope.

With ``cddot = Jtau tau + cddot_vg`` (``docs: com-manipulability.md``), ``k`` actuated DoF and torque
limits ``tau_max`` (N m), the CoM accelerations of every torque in the box ``|tau_i| <= tau_max_i`` are

    Z = { c + Jtau tau : |tau_i| <= tau_max_i } = c + sum_i [-1, 1] g_i,    g_i = tau_max_i Jtau[:, i],

with ``c = cddot_vg`` (m/s^2) and the generators ``g_i`` (m/s^2). The torque-limit ellipsoid (17)
contains it. Everything about ``Z`` has a closed form (``docs: feasible-sets.md``, section 1):

- generators, cleaned: those shorter than ``tolerance`` times the longest are dropped, parallel ones
  (same or opposite direction) merged into one whose length is the sum of theirs;
- support function ``h_Z(d) = d . c + sum_i |d . g_i|``;
- facets: two generators ``g_i, g_j`` span the unit normal ``n = g_i x g_j / |g_i x g_j|`` of the two
  facets ``+-n . x <= +-n . c + sum_l |n . g_l|``. The ``+n`` facet is the parallelogram (a larger
  zonogon when more generators lie in the plane of ``g_i, g_j``) of those generators around
  ``c + sum_{l off the plane} sign(n . g_l) g_l``; the ``-n`` facet is its mirror image through ``c``;
- vertices ``c + sum_l s_l g_l`` for sign patterns ``s``: ``m (m - 1) + 2`` of them in general position;
- volume ``8 sum_{i<j<l} |det(g_i, g_j, g_l)|``;
- horizontal projection: the zonogon of the generators' ``(x, y)`` around ``(c_x, c_y)``, area
  ``4 sum_{i<j} |p_i x p_j|``;
- level cut ``cddot_z = 0``: the polygon where that plane crosses the facets;
- guaranteed horizontal acceleration of a polygon ``Q``: the largest ``a`` such that every horizontal
  acceleration of norm ``<= a`` lies in ``Q``, the minimum over its edges of the origin's signed distance
  to the edge's line (negative when the origin is outside);
- ellipsoid tightness ``s_in`` (largest scale with ``c + s E`` inside ``Z``) and ``s_out`` (smallest
  with ``Z`` inside ``c + s E``) for the ellipsoid ``E = {d : d^T A^-1 d <= 1}``.

:func:`torque_zonotope` builds a :class:`TorqueZonotope` from ``Jtau`` (3 x k), or a :class:`Zonogon`
for a planar robot (``Jtau`` 2 x k). Every attribute is computed on first access and then kept, so a
caller pays only for what it reads. Degenerate sets (no actuated joint, generators all coplanar or
parallel) are answered, not refused: see each attribute.

Speed (it runs every control cycle): at these sizes (m = 29 generators, 406 pairs for Talos) a numpy
call costs about a microsecond whatever it computes, so the code keeps their number low. Arrays of
3-vectors are stored a component per row (3 x n), where broadcasts run along long rows; every cross
product ``u_i x u_j`` comes from one matrix product, which also finds the parallel generators; the
facets' signs are one quotient ``D / |D|``. The vertices come from the normal fan's sign patterns,
without any search for duplicates (:meth:`TorqueZonotope._fan_vertices`; with the generators turned so
that the fan's ``q . g > 0``, one product with a cached pair-difference matrix), the zonogon's from a
cached matrix of its sign patterns; the level cut from the traces of the facets that cross the plane;
``s_in`` and ``s_out`` from a cofactor inverse. Index bookkeeping that depends only on m (or on which
generators are parallel) is cached. The horizontal projection needs only the cleaned generators, not
the facets. The triangulated boundary (for markers) matches corners to vertices by their sign patterns
and costs more than the rest.

Even so the numpy code spends most of its time in call overhead (Talos: 190 us, 3.3 x the ellipsoid's
evaluation). Where the package was built with a C compiler, the general-position path of each group of
attributes (cleaned generators; facets with half-spaces, volume and vertices; projection; level cut;
``s_in``/``s_out``) runs in one call of the compiled kernel (``_zonotope_kernel.c``, 80 us), which
returns the degenerate cases to the numpy code below; :func:`compiled` says whether it is in use. The
two give the same results to round-off, in the same order (``test/test_zonotope_kernel.py``).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional, Union

import numpy as np

from ..exceptions import SetTooLargeError
from .cache import cached_property, filled_by
from .generators import (
    TOLERANCE,
    Edges,
    checked_inputs,
    checked_tolerance,
    clean_generators,  # noqa: F401 - part of this module's interface (the tests')
    merge_plan,
    merged_lengths,
    require_finite,
    zonogon_edges,
)
from .kernel import KERNEL_VERSION, usable  # noqa: F401 - (the kernel tests)
from .kernel import kernel as _kernel
from .polygon import ConvexPolygon, convex_polygon, origin_distance
from .zonotope_boundary import ZonotopeBoundary
from .zonotope_math import (  # noqa: F401 - FAN_Q: the kernel's tests read it here
    FAN_MARGIN,
    FAN_Q,
    FAN_W,
    ONES3,
    REDUCE_MAX,
    REDUCE_MIN,
    REDUCE_SUM,
    ZERO_EIGENVALUE_RTOL,  # noqa: F401 - part of this module's interface
    column_dots,
    contains_points,
    cross_rows,
    cut_ring,
    inner_scale,
    next_corner,
    ones_vector,
    orthonormal_complement,
    outer_scale,
    pair_crosses,
    pair_differences,
    pair_indices,
    require_matrix,
    spd_inverse3,
    zonogon_signs,
)

#: The most cleaned generators whose facets are computed. The facets and everything made of them
#: (``normals``, ``offsets``, ``contains``, ``vertices``, ``triangles``, ``level_cut``, ``s_in``,
#: ``s_out``) take O(m^3) memory, the sign of every generator for every facet: about 0.3 GB at 400
#: generators (1 GB with the triangles), 3.7 GB at 1,000. Beyond it they raise :class:`SetTooLargeError`;
#: ``rank``, ``volume`` (by blocks), ``support``, ``generators`` and the horizontal projection are
#: computed at any size, in O(m^2) memory. Robots have tens of actuated joints.
MAX_FACET_GENERATORS = 400

#: Bytes per array of a block of the volume's shadows beyond :data:`MAX_FACET_GENERATORS` (4 MB; about ten of them).
_VOLUME_BLOCK = 1 << 22

_ONES2 = np.ones(2)


#: Consecutive facet traces in the level cut closer to parallel than this (sine of their angle) are
#: intersected from the facets' corners instead (the intersection of nearly parallel lines is
#: ill-conditioned).
_TRACE_SINE = 1e-7

_PLUS_MINUS = np.array([[1.0], [-1.0]])  # times a row: the row and its negation, as a 2 x n array


# What the kernel's functions return instead of a count for the cases they leave to the numpy code,
# for an empty level cut and for an overflow; the most generators it takes (more: the numpy code).
_FALLBACK, _EMPTY, _OVERFLOW, _KERNEL_MAX = ((_kernel.FALLBACK, _kernel.EMPTY, _kernel.OVERFLOW, _kernel.MAX_GENERATORS)
                                             if _kernel is not None else (-1, -2, -3, 0))
_ZERO3 = np.zeros(3)


def _overflow() -> ValueError:
    return ValueError("a generator's squared length overflows (a value beyond about 1e154 m/s^2): "
                      "the set cannot be computed in floating point")


def compiled() -> bool:
    """Whether the compiled kernel (``feasible/_zonotope_kernel.c``) is in use. Without it (no C compiler
    when the package was installed) every attribute comes from the numpy code, which gives the same
    results to round-off and is the kernel's reference in the tests, at about 2.3 times the cost."""
    return _kernel is not None


def torque_zonotope(
    Jtau,
    tau_max,
    center,
    A=None,
    *,
    tolerance: float = TOLERANCE,
) -> Union["TorqueZonotope", "Zonogon"]:
    """The set of CoM accelerations of every torque in the box ``|tau_i| <= tau_max_i``.

    :param Jtau: CoM acceleration per unit actuated torque, 3 x k ((m/s^2) / (N m)), world frame; a
        planar robot may pass its 2 x k in-plane rows. ``Ellipsoid.Jtau`` is this matrix.
    :param tau_max: the k torque limits (N m, or N for prismatic joints), ``>= 0``, in the order of
        ``Jtau``'s columns (``RobotModel.torque_limits()``).
    :param center: ``cddot_vg`` (3 or 2 values, m/s^2), the CoM acceleration at zero torque
        (``Ellipsoid.center``).
    :param A: the ellipsoid matrix (3 x 3 or 2 x 2, (m/s^2)^2, ``Ellipsoid.matrix``), needed only for
        ``s_in`` and ``s_out``.
    :param tolerance: see :data:`TOLERANCE`.
    :returns: a :class:`TorqueZonotope` (3-D) or a :class:`Zonogon` (2-D).
    :raises ValueError: on arrays of inconsistent shapes, non-finite values or a negative limit.
    """
    Jtau = np.asarray(Jtau, dtype=float)
    if Jtau.ndim != 2 or Jtau.shape[0] not in (2, 3):
        raise ValueError(f"Jtau must be 3 x k (or 2 x k for a planar robot), got shape {Jtau.shape}")
    dim, k = Jtau.shape
    tau_max = np.asarray(tau_max, dtype=float).reshape(-1)
    if tau_max.shape != (k,):
        raise ValueError(f"tau_max must have {k} values (one per column of Jtau), got {tau_max.size}")
    center = np.ascontiguousarray(np.asarray(center, dtype=float).reshape(-1))  # (the kernel reads buffers)
    if center.shape != (dim,):
        raise ValueError(f"center must have {dim} values, got {center.size}")
    if A is not None:
        A = np.ascontiguousarray(A, dtype=float)  # (the kernel reads buffers)
        if A.shape != (dim, dim):
            raise ValueError(f"A must be {dim} x {dim}, got shape {A.shape}")
    GT = np.multiply(Jtau, tau_max, order="C")  # the generators g_i as columns
    # One sum is the cheap finiteness test; the element-wise checks only name the culprit (and let
    # huge but finite values, whose sum overflows, pass).
    total = REDUCE_SUM(GT, None) + REDUCE_SUM(center) + (0.0 if A is None else REDUCE_SUM(A, None))
    if not math.isfinite(float(total)):
        require_finite(("Jtau", Jtau), ("tau_max", tau_max), ("center", center), ("A", A))
    if k and float(REDUCE_MIN(tau_max)) < 0.0:
        raise ValueError("tau_max must be non-negative")
    tolerance = checked_tolerance(tolerance)
    if dim == 2:
        return Zonogon._from_columns(GT, center, A, tolerance)
    return TorqueZonotope._from_columns(GT, center, A, tolerance)


# ---------------------------------------------------------------------------------------------- 2-D


class Zonogon:
    """A zonogon ``c + sum_i [-1, 1] p_i`` in a plane: a planar robot's feasible set, or the horizontal
    projection of a :class:`TorqueZonotope` (world x and y).

    - ``generators``: the cleaned generators ``p_i`` (m x 2, m/s^2), no two parallel.
    - ``center``: ``c`` (2, m/s^2).
    - ``matrix``: the ellipse's ``A`` (2 x 2, (m/s^2)^2) or None.
    - ``rank``: dimension of the set: 2 (a polygon), 1 (a segment), 0 (the point ``c``).
    - ``vertices``: counter-clockwise (2m x 2, m/s^2), starting from the lowest; ``[c - p, c + p]``
      for a segment, ``[c]`` for a point.
    - ``area``: ``4 sum_{i<j} |p_i x p_j|`` ((m/s^2)^2); 0 for a segment or a point.
    - ``normals``, ``offsets``: H-representation ``normals @ x <= offsets`` (unit normals; offsets in
      m/s^2). For a polygon ``normals[t]`` is the outward normal of the edge from ``vertices[t]`` to
      ``vertices[t + 1]``. A segment has its two sides (equal offsets up to sign: its line) and two
      end caps; a point ``+-x`` and ``+-y``.
    - ``guaranteed_acceleration``: the largest ``a`` (m/s^2) such that the disc of radius ``a`` around
      the origin lies in the set: ``min(offsets)``, the origin's signed distance to the nearest edge
      line, negative when the origin is outside. A segment or a point holds no disc: minus the
      origin's distance to it (0 when the origin lies on it).
    - ``s_in``, ``s_out``: tightness of the ellipse ``c + {d : d^T A^+ d <= 1}``, as for
      :class:`TorqueZonotope`; they need ``matrix``.

    Built from any generators (k x 2, m/s^2), cleaned (:func:`clean_generators`) when first needed;
    ``support`` takes them as given.
    """

    def __init__(self, generators, center, matrix=None, tolerance: float = TOLERANCE, scale: Optional[float] = None):
        self._init(*checked_inputs(generators, center, matrix, tolerance, 2), scale)

    def _init(self, PT: np.ndarray, center: np.ndarray, matrix: Optional[np.ndarray], tolerance: float,
              scale: Optional[float]) -> None:
        self._rawT = PT  # (2, k): the generators as columns
        self.center = center
        self.matrix = matrix
        self.tolerance = tolerance
        self._scale = scale  # what "negligible" is relative to (a projection: the 3-D generators)

    @classmethod
    def _from_columns(cls, PT: np.ndarray, center: np.ndarray, matrix: Optional[np.ndarray], tolerance: float,
                      scale: Optional[float] = None) -> "Zonogon":
        """From arrays already checked: ``PT`` (2 x k), ``center`` (2,), ``matrix`` (2 x 2) or None;
        ``PT`` and ``center`` C-contiguous (the kernel reads them as buffers)."""
        z = cls.__new__(cls)
        z._init(PT, center, matrix, tolerance, scale)
        return z

    def __repr__(self) -> str:
        return f"Zonogon({len(self.generators)} generators, rank {self.rank}, area {self.area:.6g})"

    def support(self, d) -> Union[float, np.ndarray]:
        """``h(d) = d . c + sum_i |d . p_i|`` for a direction (2,) or directions (n x 2), m/s^2 when
        ``d`` is a unit vector."""
        d = np.asarray(d, dtype=float)
        return d @ self.center + np.abs(d @ self._rawT).sum(axis=-1)

    def contains(self, x, tol: float = 1e-9) -> Union[bool, np.ndarray]:
        """Whether the point (2,) or points (n x 2) lie in the set, to ``tol`` (m/s^2)."""
        return contains_points(self.normals, self.offsets, x, tol)

    @cached_property
    def _edges(self) -> Edges:
        PT, tol = self._rawT, self.tolerance
        if _kernel is not None and PT.shape[1] <= _KERNEL_MAX:
            edges = self._compiled_edges(PT)
            if edges is not None:
                return edges
        lengths = np.hypot(PT[0], PT[1])
        if lengths.size:
            top = float(REDUCE_MAX(lengths)) if self._scale is None else self._scale
            if float(REDUCE_MIN(lengths)) <= tol * top:
                keep = lengths > tol * top  # negligible generators out
                PT, lengths = PT[:, keep], lengths[keep]
        edges, parallel = zonogon_edges(PT, lengths, self.center, tol)
        if edges is None:  # parallel generators: merged first
            assert parallel is not None  # (the one or the other)
            OT, lengths, first, second = parallel
            merged, stays = merged_lengths(lengths, first, second)
            edges, _ = zonogon_edges(OT[:, stays] * (merged / lengths[stays]), merged, self.center, tol)
        assert edges is not None  # merged: no two parallel
        return edges

    def _compiled_edges(self, PT: np.ndarray) -> Optional[Edges]:
        """:attr:`_edges`, and the area, vertices and guaranteed acceleration with them, from the kernel;
        None for the cases it leaves to the numpy code (fewer than two generators, parallel ones)."""
        assert _kernel is not None  # (called only with the kernel)
        k = PT.shape[1]
        rows, V = np.empty((7, k)), np.empty((2, 2 * k))  # o_x, o_y, n_x, n_y, lengths, width, n . c
        m, area, guaranteed = _kernel.zonogon(PT, k, self.center, self.tolerance,
                                              -1.0 if self._scale is None else self._scale,
                                              rows[:2], rows[4], rows[2:4], rows[5], rows[6], V)
        if m == _FALLBACK:
            return None
        if m < k:
            rows, V = rows[:, :m], V[:, :2 * m]
        self.area, self.vertices, self.guaranteed_acceleration = area, V.T, guaranteed
        return Edges(rows[:2], rows[4], rows[2:4], rows[5], rows[6])

    @property
    def generators(self) -> np.ndarray:
        """The cleaned generators, turned into the upper half plane and sorted by angle: the edge
        directions of the counter-clockwise boundary from the lowest vertex on (m x 2, m/s^2)."""
        return self._edges.OT.T

    @property
    def rank(self) -> int:
        return min(len(self._edges.lengths), 2)

    @filled_by("_edges")
    def area(self) -> float:
        # Each generator p_l gives two edges of length 2 |p_l| at the distance w_l from the centre.
        edges = self._edges
        return 2.0 * float(edges.lengths @ edges.width)

    @filled_by("_edges")
    def vertices(self) -> np.ndarray:
        OT, c = self._edges.OT, self.center
        m = OT.shape[1]
        if not m:
            return c[None].copy()
        # Each vertex from its sign pattern (one product, no running sum): from the lowest, c - sum o_l.
        return (OT @ zonogon_signs(m) + c[:, None]).T

    @cached_property
    def _hrep(self) -> tuple[np.ndarray, np.ndarray]:
        edges, c = self._edges, self.center
        if not len(edges.lengths):
            eye = np.eye(2)
            return np.concatenate((eye, -eye)), np.concatenate((c, -c))
        nT, width, nc = edges.nT, edges.width, edges.nc
        normals, offsets = [nT, -nT], [nc + width, width - nc]
        if len(edges.lengths) == 1:  # a segment: its end caps too
            uT = edges.OT / edges.lengths
            uc = c @ uT
            normals += [uT, -uT]
            offsets += [uc + edges.lengths, edges.lengths - uc]
        return np.concatenate(normals, axis=1).T, np.concatenate(offsets)

    @property
    def normals(self) -> np.ndarray:
        return self._hrep[0]

    @property
    def offsets(self) -> np.ndarray:
        return self._hrep[1]

    @filled_by("_edges")
    def guaranteed_acceleration(self) -> float:
        if self.rank == 2:  # min(offsets): each edge line pair +-n_l, offsets w_l +- n_l . c
            edges = self._edges
            return float(REDUCE_MIN(edges.width - np.abs(edges.nc)))
        return -origin_distance(self.vertices)

    @cached_property
    def s_in(self) -> float:
        return inner_scale(self.normals.T, self.offsets, self.center, require_matrix(self.matrix, "s_in"))

    @cached_property
    def s_out(self) -> float:
        return outer_scale((self.vertices - self.center).T, require_matrix(self.matrix, "s_out"), self.tolerance)


# ---------------------------------------------------------------------------------------------- 3-D


class _Clean(NamedTuple):
    """The cleaned generators, turned so that ``q . g_l >= 0`` for the fan frame's ``q``
    (:attr:`TorqueZonotope._fan`; a generator's sign does not change the set), and the cross products of
    their directions. Arrays of 3-vectors are stored a component per row (3 x n, C order): numpy's
    element-wise operations and broadcasts are about twice as fast along rows of length n as along
    rows of length 3."""

    GT: np.ndarray  # (3, m): the turned generators h_l = flip_l g_l as columns
    norms: np.ndarray  # (m,)
    UT: np.ndarray  # (3, m): their directions u_l
    flip: np.ndarray  # (m,): +-1, the turn of each cleaned generator (g_l = flip_l h_l)
    XT: np.ndarray  # (3, P): u_i x u_j for the pairs i < j of pair_indices
    sine: np.ndarray  # (P,): |u_i x u_j|, the sine of the angle of g_i and g_j (> tolerance)


class _Facets(NamedTuple):
    """The cleaned (turned) generators and, for every pair ``p = (i[p], j[p])``, ``i < j``, their plane.
    The row views (``G``, ``N``, ``B``) and the column arrays (``NT``, ``BT``) share their data."""

    G: np.ndarray  # (m, 3): the turned generators h_l (a view of GT)
    norms: np.ndarray  # (m,)
    UT: np.ndarray  # (3, m): the unit generators as columns
    i: np.ndarray  # (P,)
    j: np.ndarray  # (P,)
    sine: np.ndarray  # (P,): |u_i x u_j|, the sine of the angle of g_i and g_j
    N: np.ndarray  # (P, 3): unit normal of the plane of g_i, g_j (h_i x h_j normalised)
    width: np.ndarray  # (P,): sum_l |N . g_l| = h_Z(N) - N . c
    S: np.ndarray  # (P, m): sign(N . h_l), 0 for the generators in the plane
    B: np.ndarray  # (P, 3): S @ G, the +N facet's centre minus c
    in_plane: Optional[np.ndarray]  # (P, m) bool, None when every plane holds exactly two generators
    keep: Optional[np.ndarray]  # (P,) bool: i, j are the first two of their plane; None: all
    NT: np.ndarray  # (3, P): N as columns
    BT: np.ndarray  # (3, P): B as columns


class TorqueZonotope(ZonotopeBoundary):
    """The zonotope ``Z = c + sum_i [-1, 1] g_i`` of CoM accelerations under torque limits, world frame.

    Built by :func:`torque_zonotope` (or from any generators, k x 3, m/s^2: they are cleaned when first
    needed); every attribute is computed on first access.

    - ``generators``: the cleaned generators ``g_i`` (m x 3, m/s^2), no two parallel.
    - ``center``: ``c = cddot_vg`` (3, m/s^2).
    - ``matrix``: the ellipsoid's ``A`` (3 x 3, (m/s^2)^2) or None.
    - ``rank``: dimension of ``Z``: 3, 2 (every generator in one plane: a flat zonogon), 1 (a segment),
      0 (no generator: the single point ``c``, e.g. no actuated joint).
    - ``normals``, ``offsets``: the H-representation ``normals @ cddot <= offsets`` (F x 3 unit
      normals, F offsets in m/s^2). Rank 3: one facet pair ``+-n`` per plane spanned by generators
      (``m (m - 1)`` facets in general position): the ``+n`` facets first, then the ``-n`` ones in the
      same order (which of a pair is ``+n`` is arbitrary). Rank 2: the plane (``+-n0``, equal offsets
      up to sign) and the flat zonogon's edges. Rank 1: the segment's end caps and two pairs for its
      line. Rank 0: ``+-x, +-y, +-z``.
    - ``vertices``: (V x 3, m/s^2), ``m (m - 1) + 2`` in general position, in no particular order.
    - ``triangles``: the boundary as (T x 3) index triples into ``vertices``, counter-clockwise seen
      from outside (outward normals); the facets fanned from a corner (two triangles per
      parallelogram). A flat zonogon (rank 2) is covered from both sides; rank 1 or 0: none.
    - ``volume``: ``8 sum_{i<j<l} |det(g_i, g_j, g_l)|`` ((m/s^2)^3), 0 below rank 3.
    - ``horizontal``: the horizontal projection, a :class:`Zonogon` (world x, y) with the ellipse of
      ``A``'s top-left block; ``horizontal_area`` its area ((m/s^2)^2), as ``Ellipsoid.horizontal_area``
      for the ellipsoid.
    - ``level_cut``: ``Z`` cut by the plane ``cddot_z = 0`` (the horizontal accelerations that keep the
      CoM height), a :class:`ConvexPolygon`; empty when no torque in the box can hold the CoM height.
    - ``s_in``: the largest ``s`` with ``c + s E`` inside ``Z``, ``E = {d : d^T A^+ d <= 1}``:
      ``min`` over facets of ``(b_f - n_f . c) / sqrt(n_f^T A n_f)``; facets along which the
      ellipsoid is flat (``n^T A n = 0``) do not bound it (``inf`` if none does). 0 when ``Z`` is flat
      and the ellipsoid is not.
    - ``s_out``: the smallest ``s`` with ``Z`` inside ``c + s E``: the largest ``sqrt(d^T A^+ d)``
      over the vertices ``c + d``; ``inf`` when ``Z`` leaves the span of a degenerate ``A``. With the
      torque-limit weighting (17), ``s_out <= 1``.

    Arrays of 3-vectors returned (``normals``, ``vertices``) may be transposed views (Fortran order).
    """

    def __init__(self, generators, center, matrix=None, tolerance: float = TOLERANCE):
        self._init(*checked_inputs(generators, center, matrix, tolerance, 3))

    def _init(self, GT: np.ndarray, center: np.ndarray, matrix: Optional[np.ndarray], tolerance: float) -> None:
        self._rawT = GT  # (3, k), C order: the generators as columns
        self.center = center
        self.matrix = matrix
        self.tolerance = tolerance

    @classmethod
    def _from_columns(cls, GT: np.ndarray, center: np.ndarray, matrix: Optional[np.ndarray],
                      tolerance: float) -> "TorqueZonotope":
        """From arrays already checked (:func:`torque_zonotope`): ``GT`` (3 x k), ``center`` and
        ``matrix`` C-contiguous (the kernel reads them as buffers)."""
        z = cls.__new__(cls)
        z._init(GT, center, matrix, tolerance)
        return z

    def __repr__(self) -> str:
        return f"TorqueZonotope({len(self.generators)} generators, rank {self.rank})"

    # ------------------------------------------------------------------ basics
    def support(self, d) -> Union[float, np.ndarray]:
        """``h_Z(d) = d . c + sum_i |d . g_i|`` for a direction (3,) or directions (n x 3): the largest
        ``d . cddot`` over the set (m/s^2 for a unit ``d``)."""
        d = np.asarray(d, dtype=float)
        return d @ self.center + np.abs(d @ self._rawT).sum(axis=-1)

    def contains(self, x, tol: float = 1e-9) -> Union[bool, np.ndarray]:
        """Whether the CoM acceleration (3,) or accelerations (n x 3) lie in the set, to ``tol`` (m/s^2)."""
        return contains_points(self.normals, self.offsets, x, tol)

    @cached_property
    def generators(self) -> np.ndarray:
        clean = self._clean
        return (clean.GT * clean.flip).T  # turned back

    @cached_property
    def _length_tolerance(self) -> float:
        """Lengths below this (m/s^2) are zero: ``tolerance`` times the set's size."""
        return self.tolerance * max(float(REDUCE_SUM(self._clean.norms)), max(map(abs, self.center.tolist())), 1e-300)

    @cached_property
    def _clean(self) -> _Clean:
        """The cleaned generators (:func:`clean_generators`), their lengths and directions, turned so
        that ``q . g_l >= 0``, and the cross products of the pairs of directions (which find the
        parallel ones, and which the facets need)."""
        tol2 = self.tolerance * self.tolerance
        GT = self._rawT
        if _kernel is not None and GT.shape[1] <= _KERNEL_MAX:
            k = GT.shape[1]
            P = k * (k - 1) // 2
            # Sized for all k generators; the kernel writes the m it keeps from the start of each.
            GT, norms, UT, flip, XT, sine = (np.empty(3 * k), np.empty(k), np.empty(3 * k), np.empty(k),
                                             np.empty(3 * P), np.empty(P))
            m = _kernel.clean(self._rawT, k, tol2, FAN_Q, GT, norms, UT, flip, XT, sine)
            if m == _OVERFLOW:
                raise _overflow()
            P = m * (m - 1) // 2
            return _Clean(GT[:3 * m].reshape(3, m), norms[:m], UT[:3 * m].reshape(3, m), flip[:m],
                          XT[:3 * P].reshape(3, P), sine[:P])
        n2 = ONES3 @ (GT * GT)
        if n2.size and not float(REDUCE_MAX(n2)) < math.inf:
            raise _overflow()
        if n2.size and float(REDUCE_MIN(n2)) <= tol2 * float(REDUCE_MAX(n2)):
            GT = GT[:, n2 > tol2 * float(REDUCE_MAX(n2))]  # negligible generators out
            n2 = ONES3 @ (GT * GT)
        norms = np.sqrt(n2)
        # Turned so that the fan frame's q . g_l >= 0 (the vertex enumeration is simpler then, _half).
        flip = np.copysign(1.0, column_dots(FAN_Q, GT))
        UT = GT * (flip / norms)
        XT, sin2 = pair_crosses(UT)
        if sin2.size and float(REDUCE_MIN(sin2)) <= tol2:  # parallel generators: merged
            rep, kept, pairs_kept = merge_plan(len(norms), (sin2 <= tol2).nonzero()[0].tobytes())
            norms = np.bincount(rep, weights=norms, minlength=len(rep))[kept]  # summed over each group
            UT, flip = UT.take(kept, axis=1), flip[kept]  # the kept generators' directions do not change, ...
            XT, sin2 = XT.take(pairs_kept, axis=1), sin2[pairs_kept]  # ... nor the kept pairs' crosses
        return _Clean(UT * norms, norms, UT, flip, XT, np.sqrt(sin2))

    @cached_property
    def _facets(self) -> _Facets:
        tol = self.tolerance
        GT, norms, UT, _, XT, sine = self._clean
        m = len(norms)
        if m > MAX_FACET_GENERATORS:
            raise SetTooLargeError(
                f"the zonotope has {m} generators (after cleaning): its facets (normals, offsets, contains, "
                f"vertices, triangles, level_cut, s_in, s_out) take O(m^3) memory, about "
                f"{2.5 * 8 * m * m * (m - 1) / 2 / 2 ** 30:.1f} GiB here, and are computed for at most "
                f"{MAX_FACET_GENERATORS} (MAX_FACET_GENERATORS); rank, volume, support and the horizontal "
                f"projection are computed at any size")
        pairs = pair_indices(m)
        i, j = pairs.i, pairs.j
        if m < 2:
            empty = np.zeros((3, 0))
            return _Facets(GT.T, norms, UT, i, j, sine, empty.T, np.zeros(0), np.zeros((0, m)), empty.T,
                           None, None, empty, empty)
        if _kernel is not None and m >= 3:
            facets = self._compiled_facets()
            if facets is not None:
                return facets
        NT = XT / sine
        DT = UT.T @ NT  # DT[l, p] = u_l . N_p: the sine of g_l's angle to the plane of pair p
        absD = np.abs(DT)
        width = norms @ absD
        absD.reshape(-1)[pairs.own_columns] = math.inf  # g_i and g_j themselves are in the plane
        if float(REDUCE_MIN(absD, None)) > tol:  # general position: no other generator in any pair's plane
            # sign(D), and 0 for g_i and g_j (|D| is inf there); a quotient costs less than np.sign.
            ST = DT / absD
            S, in_plane, keep = ST.T, None, None
        else:
            D, absD = DT.T.copy(), absD.T.copy()  # rows per pair, for the rarer paths
            S = np.sign(D)
            in_plane = absD <= tol
            in_plane.reshape(-1)[pairs.own] = True
            S[in_plane] = 0.0
            keep = np.count_nonzero(in_plane & (np.arange(m) < j[:, None]), axis=1) == 1  # in plane, l < j
            ST = S.T
        BT = GT @ ST
        return _Facets(GT.T, norms, UT, i, j, sine, NT.T, width, S, BT.T, in_plane, keep, NT, BT)

    def _compiled_facets(self) -> Optional[_Facets]:
        """:attr:`_facets` in general position from the kernel, and with them the half-spaces, the
        volume, the fan and (unless the fan frame is too close to some normal) the vertices; None when
        some generator lies in some pair's plane (the numpy code takes it)."""
        assert _kernel is not None  # (called only with the kernel)
        GT, norms, UT, _, XT, sine = self._clean
        m, P = len(norms), len(sine)
        pairs = pair_indices(m)
        NT, width, ST, BT = np.empty((3, P)), np.empty(P), np.empty((m, P)), np.empty((3, P))
        H, up, half, V = np.empty((4, 2 * P)), np.empty(P), np.empty((3, P + 1)), np.empty((3, 2 * P + 2))
        status, volume = _kernel.facets(GT, norms, UT, XT, sine, m, self.center, self.tolerance, FAN_W, FAN_Q,
                                        FAN_MARGIN, NT, width, ST, BT, H, up, half, V)
        if status == _FALLBACK:
            return None
        self.rank, self._halfspaces, self.volume = 3, H, volume
        if status == 0:
            self._fan, self._half, self.vertices = (up, ones_vector(m)), half, V.T
        else:
            self._fan = None
        return _Facets(GT.T, norms, UT, pairs.i, pairs.j, sine, NT.T, width, ST.T, BT.T, None, None, NT, BT)

    @cached_property
    def _facets_if_any(self) -> Optional[_Facets]:
        """:attr:`_facets`, or None beyond :data:`MAX_FACET_GENERATORS` (then ``rank`` and ``volume`` are
        computed without them)."""
        return self._facets if len(self._clean.norms) <= MAX_FACET_GENERATORS else None

    @filled_by("_facets_if_any")
    def rank(self) -> int:
        facets = self._facets_if_any
        if facets is None:
            return self._rank_from_generators()
        m = len(facets.G)
        if m < 2:
            return m
        if facets.in_plane is None:  # general position: each plane holds two generators
            return 2 if m == 2 else 3
        return 2 if facets.in_plane.all() else 3

    def _rank_from_generators(self) -> int:
        """The rank without the facets (many generators): 3 unless every cleaned generator lies in the
        plane of the first one and the one most across it (the sine of its angle to that plane at most
        ``tolerance``, the facets' test of a generator in a pair's plane)."""
        clean = self._clean
        m = len(clean.norms)
        if m < 3:
            return m  # (cleaned: no two parallel)
        # The pairs (0, j) come first among the pairs i < j: their sines are sine[:m - 1].
        j = int(np.argmax(clean.sine[:m - 1]))
        normal = clean.XT[:, j] / clean.sine[j]
        return 2 if float(REDUCE_MAX(np.abs(normal @ clean.UT))) <= self.tolerance else 3

    # ------------------------------------------------------------------ H-representation
    @filled_by("_facets")
    def _halfspaces(self) -> np.ndarray:
        """``[normals^T; offsets]``: (4, F), a facet per column."""
        facets, c, rank = self._facets, self.center, self.rank
        G = facets.G
        if rank == 3:
            NT, width = (facets.NT, facets.width) if facets.keep is None else (facets.NT[:, facets.keep],
                                                                               facets.width[facets.keep])
            P = len(width)
            H = np.empty((4, 2 * P))
            H[:3, :P] = NT
            np.negative(NT, out=H[:3, P:])
            nc = c @ NT
            np.add(width, nc, out=H[3, :P])
            np.subtract(width, nc, out=H[3, P:])
            return H
        if rank == 2:
            n0 = facets.N[0]
            W = cross_rows(n0, G)  # in-plane normals of the flat zonogon's edges
            W /= np.sqrt((W * W) @ ONES3)[:, None]
            width = np.abs(W @ G.T).sum(axis=1)
            wc, n0c = W @ c, float(n0 @ c)
            normals = np.concatenate((n0[None], -n0[None], W, -W))
            offsets = np.concatenate(((n0c, -n0c), wc + width, width - wc))
        elif rank == 1:
            length = float(facets.norms[0])
            u = G[0] / length
            e1, e2 = orthonormal_complement(u)
            E = np.stack((u, e1, e2))
            Ec = E @ c
            half = np.array((length, 0.0, 0.0))
            normals, offsets = np.concatenate((E, -E)), np.concatenate((Ec + half, half - Ec))
        else:
            eye = np.eye(3)
            normals, offsets = np.concatenate((eye, -eye)), np.concatenate((c, -c))
        return np.concatenate((normals.T, offsets[None]))

    @property
    def normals(self) -> np.ndarray:
        return self._halfspaces[:3].T

    @property
    def offsets(self) -> np.ndarray:
        return self._halfspaces[3]

    # ------------------------------------------------------------------ vertices and boundary
    @filled_by("_facets")
    def _fan(self) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """For the vertex enumeration (:meth:`_fan_vertices`): ``up = sign(w . N_p)`` per pair and
        ``rising = sign(q . g_l)`` per generator (all +1: the generators are turned so, :attr:`_clean`);
        None below rank 3 or when some ``w . N_p`` or ``q . g_l`` is too close to zero for its sign to
        be trusted."""
        if self.rank < 3:
            return None
        facets = self._facets
        side = column_dots(FAN_W, facets.NT)
        if float(REDUCE_MIN(np.abs(side))) <= FAN_MARGIN or \
                float(REDUCE_MIN(column_dots(FAN_Q, facets.UT))) <= FAN_MARGIN:
            return None
        return np.sign(side), ones_vector(len(facets.norms))

    @filled_by("_facets")
    def _half(self) -> Optional[np.ndarray]:
        """``v - c`` for half the vertices, as columns (3 x n; each vertex's mirror ``2 c - v`` is the other
        half), from the normal fan (:meth:`_fan_vertices`); None when the fan does not apply."""
        if self._fan is None:
            return None
        facets = self._facets
        if facets.keep is not None:
            return (self.vertex_signs @ facets.G).T
        # General position, the generators turned so that rising = +1: the wedge of corner n = up N
        # between the upward rays of g_i and g_j has the signs of n for the others, -up for g_i and up
        # for g_j (_fan_vertices): up (B + g_j - g_i). The last vertex is q's, all signs +1.
        up = self._fan[0]
        P = len(up)
        half = self._clean.GT @ pair_differences(len(facets.norms))  # g_j - g_i per pair, then sum g
        half[:, :P] += facets.BT
        half[:, :P] *= up
        return half

    @filled_by("_facets")
    def vertices(self) -> np.ndarray:
        half = self._half
        if half is None:
            return self.corner_vertices[0]
        n, c = half.shape[1], self.center[:, None]
        V = np.empty((3, 2 * n))
        np.add(c, half, out=V[:, :n])
        np.subtract(c, half, out=V[:, n:])
        return V.T

    # ------------------------------------------------------------------ measures
    @filled_by("_facets_if_any")
    def volume(self) -> float:
        if self._facets_if_any is None:
            return self._blocked_volume() if self.rank == 3 else 0.0
        if self.rank < 3:
            return 0.0
        # sum_p |g_i x g_j| sum_l |n_p . g_l| = sum_{p, l} |det(g_i, g_j, g_l)| counts each triple 3 times.
        facets = self._facets
        norms = facets.norms
        area = facets.sine * norms[facets.i] * norms[facets.j]  # |g_i x g_j|
        return 8.0 / 3.0 * float(area @ facets.width)

    def _blocked_volume(self) -> float:
        """The volume without the facets, in O(m^2 log m) time and O(m^2) memory (many generators).

        ``det(g_i, g_j, g_l) = |g_i| (p_j x p_l)`` with ``p`` the generators projected onto the plane normal
        to ``g_i`` (2-D, in an orthonormal basis of it), so the triples' sum ``sum_{i<j<l} |det|`` is
        ``1/3 sum_i |g_i| sum_{j<l} |p_j x p_l|``: each inner sum is a quarter of the area of the zonogon of
        the ``p`` (the zonotope's shadow along ``g_i``). Turned into the upper half plane and sorted by
        angle, every ``p_j x p_l`` with ``j < l`` is ``>= 0``, and the inner sum is ``sum_l (p_1 + ... +
        p_{l-1}) x p_l``: a sort and a cumulative sum instead of the ``m^2`` pairs. The shadows of
        ``_VOLUME_BLOCK / (8 m)`` generators at a time."""
        GT = self._clean.GT  # (3, m)
        norms, UT = self._clean.norms, self._clean.UT
        m = GT.shape[1]
        rows = max(1, _VOLUME_BLOCK // (8 * m))  # (about ten arrays of rows x m below)
        total = 0.0
        for start in range(0, m, rows):
            U = UT[:, start:start + rows].T  # (b, 3) unit generators
            # An orthonormal basis (e1, e2) of each plane normal to u: e1 = u x (the axis least along u).
            helper = np.eye(3)[np.argmin(np.abs(U), axis=1)]
            E1 = np.cross(U, helper)
            E1 /= np.sqrt((E1 * E1) @ ONES3)[:, None]
            E2 = np.cross(U, E1)
            X, Y = E1 @ GT, E2 @ GT  # (b, m): the shadows' generators
            X[np.arange(len(U)), np.arange(start, start + len(U))] = 0.0  # g_i's own shadow is a point
            Y[np.arange(len(U)), np.arange(start, start + len(U))] = 0.0
            flip = np.where((Y < 0.0) | ((Y == 0.0) & (X < 0.0)), -1.0, 1.0)  # into the upper half plane
            X *= flip
            Y *= flip
            order = np.argsort(np.arctan2(Y, X), axis=1)
            X, Y = np.take_along_axis(X, order, axis=1), np.take_along_axis(Y, order, axis=1)
            CX, CY = np.cumsum(X, axis=1), np.cumsum(Y, axis=1)  # p_1 + ... + p_l
            # sum_l (p_1 + ... + p_{l-1}) x p_l = sum_l (C_l - p_l) x p_l = sum_l C_l x p_l.
            inner = (CX[:, :-1] * Y[:, 1:] - CY[:, :-1] * X[:, 1:]) @ ones_vector(m - 1) if m > 1 else np.zeros(len(U))
            total += float(norms[start:start + len(U)] @ inner)
        return 8.0 / 3.0 * total

    @cached_property
    def horizontal(self) -> Zonogon:
        clean = self._clean  # not the facets
        scale = float(REDUCE_MAX(clean.norms)) if len(clean.norms) else 0.0
        A = None if self.matrix is None else self.matrix[:2, :2]
        return Zonogon._from_columns(clean.GT[:2], self.center[:2], A, self.tolerance, scale)

    @property
    def horizontal_area(self) -> float:
        return self.horizontal.area

    @cached_property
    def level_cut(self) -> ConvexPolygon:
        c, tol = self.center, self._length_tolerance
        if _kernel is not None and self.rank == 3 and self._facets.keep is None:
            facets = self._facets
            P = len(facets.width)
            out = np.empty((2, 2 * P))
            n, area, guaranteed = _kernel.level_cut(self._halfspaces, facets.BT, self._clean.GT[2], len(facets.G),
                                                    float(c[2]), tol, _TRACE_SINE, out)
            if n == _EMPTY:
                return ConvexPolygon(np.zeros((0, 2)))
            if n >= 0:
                return ConvexPolygon.from_checked(out[:, :n].T, area, guaranteed)
        gz = np.abs(self._clean.GT[2])
        reach = float(REDUCE_SUM(gz))
        if c[2] - reach > tol or c[2] + reach < -tol:
            return ConvexPolygon(np.zeros((0, 2)))
        if self.rank == 3:
            cut = self._cut_by_facet_lines(gz)
            if cut is not None:
                return cut
        # The plane touches an edge or a vertex, or the set is flat: from the facets' corners.
        points = np.concatenate([cut_ring(P, tol) for P, _ in self.rings])
        return convex_polygon(points, tol, self.tolerance)

    def _cut_by_facet_lines(self, gz: Optional[np.ndarray] = None) -> Optional[ConvexPolygon]:
        """The level cut as the intersection of the traces ``n_xy . x <= b`` of the facets the plane
        crosses: each gives one edge, and sorted by the angle of ``n_xy`` consecutive ones meet at the
        vertices. None when the plane passes (within the tolerance) through a vertex or along an edge
        of ``Z``, or two consecutive traces are nearly parallel, or some facet is not a parallelogram:
        :attr:`level_cut` then takes the facets' corners. ``gz``: the generators' ``|g_z|``."""
        facets, cz, tol = self._facets, float(self.center[2]), self._length_tolerance
        if facets.keep is not None:
            return None
        if gz is None:
            gz = np.abs(self._clean.GT[2])
        # Heights of the facets' centres c +- B above the plane (the +N facets, then the -N ones), less
        # the parallelograms' half-heights |g_iz| + |g_jz|: < 0 crosses the plane.
        clearance = _PLUS_MINUS * facets.BT[2]
        clearance += cz
        np.abs(clearance, out=clearance)
        clearance -= (gz[:, None] + gz).take(pair_indices(len(gz)).flat)
        if float(REDUCE_MIN(np.abs(clearance), None)) <= tol:
            return None  # a facet only touches the plane
        # Columns n_x, n_y, n_z, b of the crossing facets, by the angle of n_xy.
        lines = self._halfspaces.take((clearance < 0.0).reshape(-1).nonzero()[0], axis=1)
        lines = lines.take(np.arctan2(lines[1] + 0.0, lines[0]).argsort(), axis=1)  # (-0.0 sorts as +0.0)
        lines /= np.hypot(lines[0], lines[1])  # unit n_xy; b becomes the origin's distance to the trace
        following = lines.take(next_corner(lines.shape[1]), axis=1)
        b, b2 = lines[3], following[3]
        sine = lines[0] * following[1] - lines[1] * following[0]  # of the angle from one trace to the next
        if len(b) < 3 or float(REDUCE_MIN(sine)) <= _TRACE_SINE:
            return None
        # Where n . x = b and n2 . x = b2 meet (Cramer's rule): with Q = b n2 - b2 n, x = (Q_y, -Q_x) / sine.
        vertices = b * following[1::-1] - b2 * lines[1::-1]  # rows Q_y, Q_x
        vertices /= sine
        vertices[1] *= -1.0
        shifted = vertices.take(next_corner(len(b)), axis=1)
        area = 0.5 * (float(vertices[0] @ shifted[1]) - float(vertices[1] @ shifted[0]))  # the shoelace formula
        return ConvexPolygon.from_checked(vertices.T, area, float(REDUCE_MIN(b)))

    @cached_property
    def _inverse(self) -> Optional[np.ndarray]:
        """``A^-1`` when ``A`` is safely positive definite (smallest eigenvalue above
        ``ZERO_EIGENVALUE_RTOL`` times the trace, which bounds the largest), else None. From the
        cofactors, in Python floats: cheaper than an eigen-solver at 3 x 3."""
        return spd_inverse3(require_matrix(self.matrix, "s_in and s_out"))

    @cached_property
    def s_in(self) -> float:
        A = require_matrix(self.matrix, "s_in")
        if self.rank == 3:  # +-n give the same ratio
            facets = self._facets
            NT, width = (facets.NT, facets.width) if facets.keep is None else (facets.NT[:, facets.keep],
                                                                               facets.width[facets.keep])
            if self._inverse is None:
                return inner_scale(NT, width, None, A)
            # n^T A n >= the smallest eigenvalue > 0 for a unit n: every facet bounds the ellipsoid.
            if _kernel is not None and NT.flags.c_contiguous:  # (NT[:, keep] comes in Fortran order)
                return _kernel.inner_scale(NT, width, len(width), A)
            return math.sqrt(float(REDUCE_MIN(width * width / (ONES3 @ ((A @ NT) * NT)))))
        return inner_scale(self.normals.T, self.offsets, self.center, A)

    @cached_property
    def s_out(self) -> float:
        A = require_matrix(self.matrix, "s_out")
        half = self._half
        if half is None:
            half = (self.vertices - self.center).T
        # (the mirrored half of the vertices gives the same values)
        inverse = self._inverse
        if inverse is None:
            return outer_scale(half, A, self.tolerance)
        if _kernel is not None and half.flags.c_contiguous:
            return _kernel.outer_scale(half, half.shape[1], _ZERO3, inverse)
        return math.sqrt(float(REDUCE_MAX(ONES3 @ ((inverse @ half) * half))))


