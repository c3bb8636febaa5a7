"""The friction set's shapes, refined by LPs: the horizontal projection and the level cut by iterative
projection (:class:`FrictionPolygon`), the 3-D set by the iterative convex hull (:class:`FrictionPolytope`).

Both ask a :class:`~comanip_ros.feasible.friction.FrictionSet`'s LP programme
(:class:`.lp.LinearProgram`) for support points in chosen directions and stop at the tolerance or at
the LP budget (see that module's docstring for the methods and their references).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Optional

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from .lp import LENGTH_TOLERANCE
from .polygon import ConvexPolygon, origin_distance

if TYPE_CHECKING:  # (lp.py imports neither this module nor friction.py)
    from .lp import LinearProgram

#: Tolerance of the 3-D polytope when none is given, relative to the set's largest width along an axis:
#: every facet is within ``tolerance * width`` (m/s^2) of the set's support.
POLYTOPE_TOLERANCE = 1e-3

# ---------------------------------------------------------------------------------------------- results


class FrictionPolygon(ConvexPolygon):
    """A convex polygon of horizontal CoM accelerations (world x, y; m/s^2) computed by iterative
    projection: the horizontal projection of a :class:`FrictionSet` or its level cut ``cddot_z = 0``.

    The inner approximation: every vertex is reached by a torque in the box that keeps every contact
    row, so the polygon lies in the true set; ``outer_area`` bounds the true area from above.

    - ``vertices`` (n x 2, counter-clockwise), ``area`` ((m/s^2)^2) and ``guaranteed_acceleration``
      (m/s^2; a lower bound of the true set's, as the polygon is inside it) as for :class:`ConvexPolygon`;
      empty: no vertex, area 0, guaranteed acceleration ``-inf``. A point or a segment through the
      origin (to the LPs' accuracy, e.g. the set with no contact: gravity alone) has 0.
    - ``outer_area``: area of the polygon of the support lines found ((m/s^2)^2), ``>= area``; the
      true area lies between the two.
    - ``outer_guaranteed_acceleration`` (m/s^2): the least support value ``h(n)`` over the LPs'
      directions, an upper bound of the true set's guaranteed acceleration when the origin is inside
      it (``>= 0``); when converged, within ``tolerance`` (relative) of ``guaranteed_acceleration``.
    - ``accelerations`` (n x 3, m/s^2): the CoM acceleration of each vertex (its x, y are the vertex).
    - ``torques`` (n x k, N m): a torque in the box reaching each vertex.
    - ``wrenches`` (n x l, N and N m): the contact wrenches of that torque, in the rows of ``Lambda``.
    - ``exact``: every edge was confirmed by an LP (the polygon is the set, to LP accuracy).
    - ``converged``: ``exact``, or ``outer_area - area <= tolerance * outer_area`` and
      ``outer_guaranteed_acceleration - guaranteed_acceleration <= tolerance * |guaranteed_acceleration|``
      (the latter not asked when the origin is known to be outside: ``outer_guaranteed_acceleration < 0``).
    - ``lp_count``: LPs solved for it.
    """

    def __init__(self, vertices, area: float, outer_area: float, accelerations, torques, wrenches,
                 exact: bool, converged: bool, lp_count: int, guaranteed_acceleration: Optional[float] = None,
                 outer_guaranteed_acceleration: Optional[float] = None):
        super().__init__(vertices, area, guaranteed_acceleration)
        self.outer_guaranteed_acceleration = (self.guaranteed_acceleration if outer_guaranteed_acceleration is None
                                              else float(outer_guaranteed_acceleration))
        self.outer_area = float(outer_area)
        self.accelerations = np.asarray(accelerations, dtype=float).reshape(-1, 3)
        self.torques = np.asarray(torques, dtype=float)
        self.wrenches = np.asarray(wrenches, dtype=float)
        self.exact = bool(exact)
        self.converged = bool(converged)
        self.lp_count = int(lp_count)

    def __repr__(self) -> str:
        return (f"FrictionPolygon({len(self.vertices)} vertices, area {self.area:.6g}, outer {self.outer_area:.6g}, "
                f"{self.lp_count} LPs)")


class FrictionPolytope:
    """The 3-D friction set to a stated tolerance (world frame, m/s^2): the convex hull of support points.

    - ``vertices`` (V x 3, m/s^2): points of the set (each reached by ``torques[i]``).
    - ``triangles`` (T x 3): the boundary, indices into ``vertices``, counter-clockwise seen from outside.
    - ``normals`` (F x 3, unit), ``offsets`` (F, m/s^2): the facets ``normals @ cddot <= offsets``
      (coplanar triangles merged).
    - ``volume`` ((m/s^2)^3): the hull's volume, a lower bound of the set's.
    - ``tolerance`` (m/s^2): the hull lies in the set, and the set in the hull with every facet moved out
      by ``tolerance`` (when ``converged``).
    - ``torques`` (V x k, N m), ``wrenches`` (V x l): what reaches each vertex.
    - ``rank``: 3, or less when the set is flat (then no triangles and volume 0); -1 when empty.
    - ``converged``, ``lp_count``: as for :class:`FrictionPolygon`.
    """

    def __init__(self, vertices, triangles, normals, offsets, volume: float, tolerance: float, torques, wrenches,
                 rank: int, converged: bool, lp_count: int):
        self.vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
        self.triangles = np.asarray(triangles, dtype=np.intp).reshape(-1, 3)
        self.normals = np.asarray(normals, dtype=float).reshape(-1, 3)
        self.offsets = np.asarray(offsets, dtype=float).reshape(-1)
        self.volume = float(volume)
        self.tolerance = float(tolerance)
        self.torques = np.asarray(torques, dtype=float)
        self.wrenches = np.asarray(wrenches, dtype=float)
        self.rank = int(rank)
        self.converged = bool(converged)
        self.lp_count = int(lp_count)

    def __repr__(self) -> str:
        return (f"FrictionPolytope({len(self.vertices)} vertices, {len(self.normals)} facets, "
                f"volume {self.volume:.6g}, "
                f"{self.lp_count} LPs)")

    @property
    def is_empty(self) -> bool:
        return not len(self.vertices)


# ---------------------------------------------------------------------------------------------- 2-D


def _outer_triangle(a: tuple, b: tuple, da: tuple, db: tuple) -> float:
    """Area of the triangle between the edge ``a -> b`` of the inner polygon and the support lines
    ``da . x = da . a`` and ``db . x = db . b`` (unit directions, ``db`` counter-clockwise of ``da``);
    0 when they are one line (the edge is on the boundary). Plain floats: 2-vectors as numpy arrays cost
    more than the arithmetic."""
    det = da[0] * db[1] - da[1] * db[0]
    if det <= 1e-12:
        return 0.0
    ha, hb = da[0] * a[0] + da[1] * a[1], db[0] * b[0] + db[1] * b[1]
    x, y = (ha * db[1] - hb * da[1]) / det, (hb * da[0] - ha * db[0]) / det  # where the lines meet
    return 0.5 * abs((b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]))


def iterative_projection(owner, program: LinearProgram, tolerance: float, max_lps: int
                          ) -> Optional[FrictionPolygon]:
    """Bretl and Lall's iterative projection of the LP's set onto the (x, y) of the CoM acceleration;
    None when the LP is infeasible (an empty set, or an empty level cut).

    Each vertex keeps its LP solution and basis and the first and last support directions it was found
    in (counter-clockwise); the edge from vertex ``i`` to ``i + 1`` has the outer triangle between its
    ends' support lines (0 once an LP confirmed the edge) and the origin's signed distance to its line.

    Two criteria, each to ``tolerance`` (relative):

    - the area: ``outer - inner <= tolerance * outer``, refining the edge of the largest outer triangle;
    - the guaranteed acceleration ``a = min_u h(u)`` over unit directions ``u`` (``h`` the projection's
      support function; with the origin inside, the minimum over the edges of the origin's distance to
      their lines). The inner polygon's ``a_in`` is a lower bound of it, and every LP's support value
      ``h(n)`` an upper bound, so ``a_out = min h(n)`` over the LPs solved. The area criterion leaves
      ``a_in`` about ``tolerance`` of the polygon's size low (0.5 % for Talos standing), which is too
      much for the number a controller reads: the edge nearest the origin is refined until
      ``a_out - a_in <= tolerance * max(|a_in|, |a_out|)`` (or ``<=`` the length tolerance, for an
      origin on the boundary), which it reaches when that edge is confirmed (``a_out <= a_in``). When
      ``a_out < 0`` the origin is outside the set (the CoM cannot be held still): the sign is all that
      is decided, and the edge nearest the origin is not refined further."""
    lps0 = owner.lp_count
    P2 = program.P[:2]
    px, py = P2
    cx, cy = owner.center[:2].tolist()

    def lp(direction: tuple, basis=None):
        x = program.solve(direction[0] * px + direction[1] * py, basis)
        if x is None:
            return None
        u, w = (P2 @ x).tolist()
        return (u + cx, w + cy), (x, program.basis)

    # The first three LPs start from where the last set of this shape found the same support points.
    prefix = "cut" if program.level else "shadow"
    found = []
    a_out = math.inf  # min over the LPs' directions of h(n): an upper bound of the guaranteed acceleration
    for index, angle in enumerate((0.5 * math.pi, 7.0 / 6.0 * math.pi, 11.0 / 6.0 * math.pi)):
        direction = (math.cos(angle), math.sin(angle))
        result = lp(direction, program.start_basis(f"{prefix}{index}"))
        if result is None:
            return None
        program.keep_start_basis(f"{prefix}{index}")
        found.append((result[0], result[1], direction))
        a_out = min(a_out, direction[0] * result[0][0] + direction[1] * result[0][1])
    size = max(max(abs(p[0] - found[0][0][0]), abs(p[1] - found[0][0][1])) for p, _, _ in found)
    size = max(size, float(np.abs(owner.center).max()), 1e-300)
    length_tol = LENGTH_TOLERANCE * size

    def same(p: tuple, q: tuple) -> bool:
        return abs(p[0] - q[0]) <= length_tol and abs(p[1] - q[1]) <= length_tol

    def distance(a: tuple, b: tuple) -> float:
        """The origin's signed distance to the line of the edge ``a -> b`` (> 0 on its inner side)."""
        ex, ey = b[0] - a[0], b[1] - a[1]
        return (a[0] * ey - a[1] * ex) / math.hypot(ex, ey)

    # One vertex may support several directions: merge repeats (consecutive, and the last with the first).
    points: list = []
    xs: list = []
    first: list = []
    last: list = []
    for p, x, direction in found:
        if points and same(p, points[-1]):
            last[-1] = direction
        else:
            points.append(p)
            xs.append(x)
            first.append(direction)
            last.append(direction)
    if len(points) > 1 and same(points[-1], points[0]):
        first[0] = first[-1]
        del points[-1], xs[-1], first[-1], last[-1]
    n = len(points)
    gaps = [_outer_triangle(points[i], points[(i + 1) % n], last[i], first[(i + 1) % n]) for i in range(n)] \
        if n > 1 else []
    confirmed = [g == 0.0 for g in gaps]  # the same support line through both ends
    distances = [distance(points[i], points[(i + 1) % n]) for i in range(n)] if n > 2 else []
    inner = 0.0
    if n > 2:
        for i in range(n):
            (ax, ay), (bx, by) = points[i], points[(i + 1) % n]
            inner += 0.5 * (ax * by - ay * bx)
    while n > 1:
        if owner.lp_count - lps0 >= max_lps or all(confirmed):
            break
        gap = sum(gaps)
        if gap > tolerance * (inner + gap):
            i = max(range(n), key=gaps.__getitem__)  # the area first: the largest outer triangle
        elif n > 2 and a_out >= 0.0:
            i = min(range(n), key=distances.__getitem__)  # then the edge nearest the origin
            a_in = distances[i]
            if confirmed[i] or a_out - a_in <= max(tolerance * max(abs(a_in), abs(a_out)), length_tol):
                break
        else:
            break
        j = (i + 1) % n
        a, b = points[i], points[j]
        ex, ey = b[0] - a[0], b[1] - a[1]
        length = math.hypot(ex, ey)
        normal = (ey / length, -ex / length)  # outward: the polygon turns left
        # From the basis of the end whose support direction is nearer the normal: a few pivots away.
        near_a = normal[0] * last[i][0] + normal[1] * last[i][1] >= normal[0] * first[j][0] + normal[1] * first[j][1]
        result = lp(normal, (xs[i] if near_a else xs[j])[1])
        if result is not None:
            a_out = min(a_out, normal[0] * result[0][0] + normal[1] * result[0][1])
        if result is None or normal[0] * (result[0][0] - a[0]) + normal[1] * (result[0][1] - a[1]) <= length_tol:
            gaps[i], confirmed[i] = 0.0, True  # the edge is on the boundary
            if n > 2:  # (its line is a support line: the distance to it bounds a from above)
                a_out = min(a_out, distances[i])
            continue
        p, x = result
        inner += 0.5 * abs(ex * (p[1] - a[1]) - ey * (p[0] - a[0]))
        points.insert(i + 1, p)
        xs.insert(i + 1, x)
        first.insert(i + 1, normal)
        last.insert(i + 1, normal)
        n += 1
        gaps[i] = _outer_triangle(a, p, last[i], normal)
        gaps.insert(i + 1, _outer_triangle(p, b, normal, first[(i + 2) % n]))
        confirmed[i] = gaps[i] == 0.0
        confirmed.insert(i + 1, gaps[i + 1] == 0.0)
        if n == 3:  # (a segment became a triangle: every edge's distance is new)
            distances = [distance(points[e], points[(e + 1) % n]) for e in range(n)]
        else:
            distances[i] = distance(a, p)
            distances.insert(i + 1, distance(p, b))
    gap = sum(gaps)
    exact = n <= 1 or all(confirmed)
    if n > 2:
        a_in = min(distances)
        guaranteed_converged = exact or a_out < 0.0 or \
            a_out - a_in <= max(tolerance * max(abs(a_in), abs(a_out)), length_tol)
    else:  # a point or a segment: minus the origin's distance to it, 0 within the LPs' accuracy
        a_in = -origin_distance(np.array(points)) if n else -math.inf
        if a_in >= -length_tol:
            a_in = 0.0
        guaranteed_converged = True
    triples = [owner.point(x) for x, _ in xs]
    return FrictionPolygon(
        np.array(points), max(inner, 0.0), max(inner, 0.0) + gap,
        np.array([t[0] for t in triples]), np.array([t[1] for t in triples]), np.array([t[2] for t in triples]),
        exact, exact or (gap <= tolerance * (inner + gap) and guaranteed_converged), owner.lp_count - lps0,
        a_in, a_in if exact else max(a_out, a_in))  # (max: a_out >= a_in but for round-off)


# ---------------------------------------------------------------------------------------------- 3-D


_AXES6 = np.vstack((np.eye(3), -np.eye(3)))
_KEY_BASE = 1 << 20  # more than the hull's points (at most MAX_LPS + 14): three indices in one int64
_DIAGONALS = np.array([[sx, sy, sz] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sz in (-1.0, 1.0)]) / math.sqrt(3.0)


def iterative_hull(owner, tolerance: Optional[float], max_lps: int) -> FrictionPolytope:
    """The iterative convex hull of the LP's set in CoM-acceleration space (see the module docstring)."""
    k, n_forces = len(owner.tau_max), len(owner.lambda_0)
    lps0 = owner.lp_count
    if owner.empty:
        return FrictionPolytope(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), 0.0,
                                0.0 if tolerance is None else tolerance, np.zeros((0, k)), np.zeros((0, n_forces)), -1,
                                True, 0)
    program = owner.program
    P, c = program.P, owner.center

    def lp(direction: np.ndarray, basis=None) -> tuple:
        x = program.solve(direction @ P, basis)
        if x is None:
            raise RuntimeError("a friction-set LP became infeasible on a feasible set")
        return x, program.basis, direction

    xs = []  # (x, basis, direction) of every support point, in the order of the hull's points
    for index, direction in enumerate(_AXES6):
        xs.append(lp(direction, program.start_basis(f"axis{index}")))
        program.keep_start_basis(f"axis{index}")
    points = [P @ x[0] + c for x in xs]
    width = max(float((points[i] - points[i + 3]) @ _AXES6[i]) for i in range(3))
    size = max(width, float(np.abs(c).max()), 1e-300)
    tol = POLYTOPE_TOLERANCE * width if tolerance is None else float(tolerance)
    tol = max(tol, LENGTH_TOLERANCE * size)
    rank = _affine_rank(np.array(points), LENGTH_TOLERANCE * size)
    if rank < 3:  # flat so far: try the diagonals before deciding
        for direction in _DIAGONALS:
            xs.append(lp(direction))
            points.append(P @ xs[-1][0] + c)
        rank = _affine_rank(np.array(points), LENGTH_TOLERANCE * size)
    if rank < 3:
        keep = _distinct(np.array(points), LENGTH_TOLERANCE * size)
        V = np.array(points)[keep]
        triples = [owner.point(xs[i][0]) for i in keep]
        return FrictionPolytope(V, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), 0.0, tol,
                                np.array([t[1] for t in triples]), np.array([t[2] for t in triples]), rank, True,
                                owner.lp_count - lps0)
    # Every LP's support plane n . x <= h_F(n): their intersection is an outer polytope. A facet n . x <= b
    # of the hull with h_outer(n) - b <= tol needs no LP: h_F(n) <= h_outer(n).
    planes = [np.append(direction, -float(direction @ p)) for direction, p in zip(_AXES6, points)]
    # As planes are only added, the outer polytope only shrinks: a facet found within the tolerance stays
    # so while it is on the hull (kept by its corners' indices, one integer each).
    closed = np.zeros(0, dtype=np.int64)
    hull = ConvexHull(np.array(points), incremental=True)
    converged = False
    while True:
        equations = hull.equations
        corners = np.sort(hull.simplices, axis=1).astype(np.int64)
        keys = (corners[:, 0] * _KEY_BASE + corners[:, 1]) * _KEY_BASE + corners[:, 2]
        todo = np.flatnonzero(~np.isin(keys, closed))
        outer = _polytope_vertices(np.array(planes), hull.points[hull.vertices].mean(axis=0))
        if outer is None:  # (qhull could not intersect them: test every facet)
            bounds = np.full(len(todo), math.inf)
        else:
            bounds = _largest_products(equations[todo, :3], outer) + equations[todo, 3]
        closed = np.concatenate((closed, keys[todo[bounds <= tol]]))
        open_facets, bounds = todo[bounds > tol], bounds[bounds > tol]
        if not len(open_facets):
            converged = True
            break
        if owner.lp_count - lps0 >= max_lps:
            break
        # The most open facets first, coplanar triangles once; each LP from the basis of the facet's corner
        # whose support direction is nearest its normal (a few pivots away).
        open_facets = open_facets[np.argsort(-bounds)]
        _, first = np.unique(np.round(equations[open_facets] / tol, 3), axis=0, return_index=True)
        open_facets = open_facets[np.sort(first)]
        normals, offsets = equations[open_facets, :3], equations[open_facets, 3]
        corners = hull.simplices[open_facets]  # (m, 3)
        directions = np.array([x[2] for x in xs])
        best = np.einsum("mij,mj->mi", directions[corners], normals).argmax(axis=1)
        starts = corners[np.arange(len(corners)), best].tolist()
        found_points = np.empty((len(open_facets), 3))
        new_x, count = [], 0
        for f in range(len(open_facets)):
            if owner.lp_count - lps0 >= max_lps:
                break
            normal, offset = normals[f], float(offsets[f])
            # A facet that a point found in this pass sees is gone from the next hull: no LP for it now.
            if count and float((found_points[:count] @ normal).max()) + offset > tol:
                continue
            found = lp(normal, xs[starts[f]][1])
            p = P @ found[0] + c
            h = float(normal @ p)
            planes.append(np.append(normal, -h))
            if h + offset > tol:
                new_x.append(found)
                found_points[count] = p
                count += 1
        if count:
            xs.extend(new_x)
            try:
                hull.add_points(found_points[:count])
            except QhullError:  # precision trouble with nearly coplanar points: the hull afresh
                hull.close()
                hull = ConvexHull(np.array([P @ x[0] + c for x in xs]), incremental=True)
    result = _polytope_from_hull(owner, hull, xs, tol, converged, owner.lp_count - lps0)
    hull.close()
    return result


def _largest_products(N: np.ndarray, V: np.ndarray) -> np.ndarray:
    """``max_j N[i] . V[j]`` for every row of ``N`` (m x 3) over the rows of ``V`` (p x 3), as matrix
    products of ``_PRODUCT_ROWS`` rows of ``N`` at a time: one product ``N @ V.T`` of this size is one
    OpenBLAS spreads over threads, whose spinning costs more CPU than the product on a machine of two
    cores; blocks of this size stay on one thread (about ten times less CPU than three outer products)."""
    out = np.empty(len(N))
    VT = np.ascontiguousarray(V.T)
    for start in range(0, len(N), _PRODUCT_ROWS):
        block = N[start:start + _PRODUCT_ROWS] @ VT
        block.max(axis=1, out=out[start:start + _PRODUCT_ROWS])
    return out


_PRODUCT_ROWS = 64


def _polytope_vertices(halfspaces: np.ndarray, interior: np.ndarray) -> Optional[np.ndarray]:
    """The vertices of ``{x : halfspaces[:, :3] @ x + halfspaces[:, 3] <= 0}`` (a bounded polytope with
    ``interior`` strictly inside), or None when qhull cannot intersect them."""
    try:
        return HalfspaceIntersection(halfspaces, interior).intersections
    except (QhullError, ValueError):
        return None


def _polytope_from_hull(owner, hull: ConvexHull, xs: list, tol: float, converged: bool,
                        lps: int) -> FrictionPolytope:
    used = hull.vertices
    index = np.full(len(hull.points), -1, dtype=np.intp)
    index[used] = np.arange(len(used))
    V = hull.points[used]
    T = index[hull.simplices]
    normals, offsets = hull.equations[:, :3], -hull.equations[:, 3]
    # Counter-clockwise seen from outside: the triangle's normal along the facet's.
    a, b, cc = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    flip = (np.cross(b - a, cc - a) * normals).sum(axis=1) < 0.0
    T[flip] = T[flip][:, [0, 2, 1]]
    # Facets: coplanar triangles merged (planes equal to a small fraction of the tolerance).
    key = np.round(np.column_stack((normals, offsets / max(tol, 1e-300))) * 1e6)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    triples = [owner.point(xs[i][0]) for i in used]
    return FrictionPolytope(V, T, normals[first], offsets[first], float(hull.volume), tol,
                            np.array([t[1] for t in triples]), np.array([t[2] for t in triples]), 3, converged, lps)


def _affine_rank(points: np.ndarray, tol: float) -> int:
    if len(points) < 2:
        return 0
    s = np.linalg.svd(points[1:] - points[0], compute_uv=False)
    return int(np.sum(s > tol))


def _distinct(points: np.ndarray, tol: float) -> list:
    kept: list = []
    for i, p in enumerate(points):
        if not any(float(np.abs(p - points[j]).max()) <= tol for j in kept):
            kept.append(i)
    return kept


