"""The friction feasible set of CoM accelerations: torque limits, unilateral contacts and friction.

Notation of ``docs: com-manipulability.md`` and ``docs: feasible-sets.md`` (section 2): ``M`` inertia,
``h + g`` Pinocchio's ``nonLinearEffects``, ``B`` the actuated selection (``k`` torques, limits
``tau_max``), ``Jc`` the stacked contact rows (points: the frame origin's linear velocity in world-aligned
axes; surfaces: the frame's twist in its own axes, Pinocchio's LOCAL), ``S = Jc M^-1 Jc^T``.

**Contact wrenches.** With the contacts kept (``Jc a + Jcdot v = 0``) and ``M a + h + g = B tau + Jc^T lambda``,
the wrench ``lambda`` the ground exerts on the robot is an affine function of the torques, from (3):

    lambda(tau) = Lambda tau + lambda_0,   Lambda = -S^-1 Jc M^-1 B,   lambda_0 = S^-1 (Jc M^-1 (h + g) - Jcdot v).

Rows of ``lambda``: a point contact's force (N) in world-aligned axes; a surface contact's force and
moment about the frame origin (N, N m) in the frame's axes. When ``S`` is singular (redundant contacts:
two flat feet and a point of one sole, the same contact twice) the torques do not determine the
wrenches: ``lambda = Lambda tau + lambda_0 + N mu`` with ``S^+`` in place of ``S^-1``, ``N`` an orthonormal
basis of the null space of ``S`` (that of ``Jc^T``) and ``mu`` extra LP variables. The CoM acceleration
``cddot = Jtau tau + cddot_vg`` does not depend on ``mu`` (``Jc^T N = 0``).

**The set.** ``F = { cddot_vg + Jtau tau : |tau_i| <= tau_max_i, C lambda <= d }`` with the contact rows
``C lambda <= d`` of :mod:`.wrench_cone` (friction pyramids, the rectangular soles' wrench cones, minimum
normal forces): a polytope of torques (and ``mu``) mapped to 3-D. ``F`` lies in the torque zonotope ``Z``
of :mod:`.zonotope`; it is empty when no torque in the box keeps every contact. Every quantity is a
linear programme in the scaled torques ``s = tau / tau_max`` (and ``mu``), solved with HiGHS
(``highspy``): one model per set, whose objective alone changes between the LPs, so that each LP starts
from the last basis (primal simplex, warm start).

- **Horizontal projection** (the balance view), by iterative projection (T. Bretl, S. Lall, "Testing
  static equilibrium for legged robots", IEEE T-RO 2008): support points in three directions give an
  inner polygon, their support lines an outer one; an LP in the outward normal of an edge either
  confirms the edge (it is on the boundary of the projection) or adds a vertex. The edge whose outer
  triangle is largest is refined first, until the outer and inner areas agree to ``tolerance``
  (relative) or every edge is confirmed (then the polygon is exact); then the edge nearest the origin,
  until the guaranteed acceleration (the inner polygon's, a lower bound) and the least support value of
  the LPs (an upper bound) agree to ``tolerance`` (relative): the area criterion alone left it up to
  1.5e-3 low, and it is the number a controller reads.
- **Level cut** ``cddot_z = 0``: the same with the equality row ``cddot_z = 0`` in the LP; empty is valid.
- **3-D polytope**: the iterative convex hull (A. Skuric, V. Padois, N. Rezzoug, D. Daney, "On-line
  feasible wrench polytope evaluation based on human musculoskeletal models: an iterative convex hull
  method", RA-L 2022; pycapacity's ``iterative_convex_hull_method``): the hull of support points in
  the six axis directions, then passes of LPs in the normals of its facets, until every facet is within
  the tolerance of the set's support. Every LP's support plane is kept: a facet whose distance to the
  outer polytope they bound is within the tolerance needs no LP of its own, and a facet that a point
  found in the same pass sees is left to the next pass (it will be gone).

Each LP costs about 50-100 us in HiGHS whatever its size here (the model checks of every ``run``):
the LP counts above are what the time is. ``highspy`` runs single-threaded (``threads = 1``, HiGHS's
global option). Without ``highspy`` the LPs go to ``scipy.optimize.linprog`` (HiGHS, a new model each LP,
about twenty times slower): the same answers.

:class:`FrictionSetSolver` computes a :class:`FrictionSet` from ``(q, v)``; :func:`friction_set` is the
one-call form. Every attribute of a :class:`FrictionSet` is computed on first access (LPs are paid
only for what is read).
"""

from __future__ import annotations

import math
from typing import Iterable, Mapping, Optional, Sequence, Union

import numpy as np
import pinocchio as pin
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

try:  # HiGHS's own bindings: one model kept between LPs (see the module docstring)
    import highspy
except ImportError:  # scipy's HiGHS, a new model each LP: the same answers, about 20 times slower
    highspy = None

from ..exceptions import ConfigurationError, ContactError, ModelError
from .analyzer import RANK_TOLERANCE
from .contacts import ContactLayout, as_contacts
from .model import MAX_EFFORT_LIMIT, RobotModel
from .wrench_cone import ContactFriction, contact_cone
from .zonotope import ConvexPolygon, _origin_distance, cached_property

#: Relative tolerance of the horizontal projection and the level cut: refined until
#: ``outer_area - area <= tolerance * outer_area`` and the guaranteed acceleration is within
#: ``tolerance`` of its upper bound (``FrictionPolygon.outer_guaranteed_acceleration``).
AREA_TOLERANCE = 1e-3
#: Tolerance of the 3-D polytope when none is given, relative to the set's largest width along an axis:
#: every facet is within ``tolerance * width`` (m/s^2) of the set's support.
POLYTOPE_TOLERANCE = 1e-3
#: LPs at most per polygon or polytope (the result says whether it converged before).
MAX_LPS = 5000
#: Lengths (m/s^2) below this times the set's size are zero: an LP that moves a support line by less
#: confirms the edge. Above HiGHS's relative feasibility and optimality tolerances (1e-7).
LENGTH_TOLERANCE = 1e-7

_HIGHS_OPTIONS = (
    ("output_flag", False),
    ("presolve", "off"),  # small dense LPs, solved many times: presolve only costs
    ("solver", "simplex"),
    ("simplex_strategy", 4),  # primal simplex: a new objective keeps the last basis primal feasible
    ("threads", 1),  # HiGHS's thread pool costs more than it gives on LPs of this size
)
#: Whether the LPs go to ``highspy`` (True when it is installed) or to ``scipy.optimize.linprog``.
USE_HIGHSPY = highspy is not None
_LINPROG_OPTIONS = {"presolve": False}
if highspy is not None:
    _INF = highspy.kHighsInf
    _OPTIMAL = highspy.HighsModelStatus.kOptimal
    _INFEASIBLE = (highspy.HighsModelStatus.kInfeasible, highspy.HighsModelStatus.kUnboundedOrInfeasible)
else:
    _INF = math.inf

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL

FrictionSpec = Union[None, ContactFriction, Mapping[str, ContactFriction], Sequence[ContactFriction]]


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


class FrictionSet:
    """The friction feasible set ``F`` of CoM accelerations (world frame), from the arrays that define it.

    :param Jtau: 3 x k, CoM acceleration per unit actuated torque ((m/s^2) / (N m)).
    :param center: ``cddot_vg`` (3, m/s^2), the CoM acceleration at zero torque.
    :param tau_max: the k torque limits (N m, ``>= 0``).
    :param Lambda: l x k, contact wrenches per unit torque; ``lambda_0`` (l): the wrenches at zero torque.
    :param C: rows x l and ``d`` (rows): the contact rows ``C lambda <= d``; none (0 x l): ``F = Z``.
    :param null: l x r, an orthonormal basis of the wrenches the torques do not determine (redundant
        contacts), or None (r = 0).
    :param row_contact: for each row of ``C``, the index of its contact in ``contact_names``.
    :param contact_names: the contacts' frame names; ``contact_rows``: each contact's slice of ``lambda``.
    :param tolerance: relative area tolerance of :attr:`horizontal` and :attr:`level_cut` (0: exact).
    :param max_lps: LPs at most per polygon or polytope.

    Attributes (each computed on first access):

    - ``Jtau``, ``center``, ``tau_max``, ``Lambda``, ``lambda_0``, ``null``, ``C``, ``d``: as given.
    - ``redundant``: the wrenches are not determined by the torques (``null`` has columns).
    - ``empty``: no torque in the box keeps every contact row. Then (all None when not empty), each row's
      violation measured as ``(C_r lambda - d_r) / |C_r|`` (N for a force row):
      ``violation``: the least, over the torques in the box, of the largest violation of any row (N, > 0);
      ``contact_violations``: the same for each contact's rows alone, the others ignored (N; > 0 for a
      contact that no torque can keep even on its own);
      ``most_violated``: the frame name of the contact with the largest ``contact_violations``; when every
      contact can be kept on its own but not all together, the one violated most at the torque of
      ``violation``.
    - ``horizontal``: the horizontal projection, a :class:`FrictionPolygon`.
    - ``level_cut``: ``F`` cut by ``cddot_z = 0``, a :class:`FrictionPolygon` (possibly empty).
    - :meth:`polytope`: the 3-D set to a tolerance, a :class:`FrictionPolytope`.
    - :meth:`support`: ``h_F(d) = max d . cddot`` over the set (one LP per direction).
    - ``lp_count``: LPs solved so far for this set.
    """

    def __init__(self, Jtau, center, tau_max, Lambda, lambda_0, C, d, *, null=None, row_contact=None,
                 contact_names: Sequence[str] = (), contact_rows: Sequence[slice] = (),
                 tolerance: float = AREA_TOLERANCE, max_lps: int = MAX_LPS):
        self.Jtau = np.asarray(Jtau, dtype=float).reshape(3, -1)
        k = self.Jtau.shape[1]
        self.center = np.asarray(center, dtype=float).reshape(3)
        self.tau_max = np.asarray(tau_max, dtype=float).reshape(k)
        self.Lambda = _matrix(Lambda, "Lambda", columns=k)
        l = self.Lambda.shape[0]
        self.lambda_0 = np.asarray(lambda_0, dtype=float).reshape(l)
        self.C = _matrix(C, "C", columns=l)  # no contact (l = 0): no row, F = Z
        self.d = np.asarray(d, dtype=float).reshape(len(self.C))
        self.null = np.zeros((l, 0)) if null is None else _matrix(null, "null", rows=l)
        self.row_contact = (np.zeros(len(self.C), dtype=np.intp) if row_contact is None
                            else np.asarray(row_contact, dtype=np.intp).reshape(len(self.C)))
        self.contact_names = tuple(contact_names)
        self.contact_rows = tuple(contact_rows)
        if not _is_real(tolerance) or not 0.0 <= tolerance < math.inf:
            raise ConfigurationError(f"tolerance must be a finite number >= 0 (relative), got {tolerance!r}")
        self.tolerance = float(tolerance)
        if isinstance(max_lps, bool) or not isinstance(max_lps, (int, np.integer)) or max_lps < 0:
            raise ConfigurationError(f"max_lps must be an integer >= 0, got {max_lps!r}")
        self.max_lps = int(max_lps)
        # One sum is the cheap finiteness test (huge but finite values whose sum overflows are looked at).
        with np.errstate(over="ignore", invalid="ignore"):
            total = float(self.Jtau.sum() + self.center.sum() + self.Lambda.sum() + self.lambda_0.sum()
                          + self.C.sum() + self.d.sum() + self.null.sum() + self.tau_max.sum())
        if not math.isfinite(total):
            for name in ("Jtau", "center", "tau_max", "Lambda", "lambda_0", "C", "d", "null"):
                if not np.all(np.isfinite(getattr(self, name))):
                    raise ConfigurationError(f"the friction set's {name} must be finite")
        if k and float(self.tau_max.min()) < 0.0:
            raise ConfigurationError("tau_max must be non-negative")
        self.lp_count = 0
        self._workspace = _Workspace()  # a solver gives its own, shared by the sets it makes

    def __repr__(self) -> str:
        empty = self.__dict__.get("empty", "not computed")  # no LP for a repr
        return f"FrictionSet({len(self.tau_max)} torques, {len(self.C)} contact rows, empty={empty})"

    @property
    def redundant(self) -> bool:
        return self.null.shape[1] > 0

    def wrenches(self, tau, mu=None) -> np.ndarray:
        """The contact wrenches ``Lambda tau + lambda_0 (+ null mu)`` of a torque (k,) or torques (n x k)."""
        out = np.asarray(tau, dtype=float) @ self.Lambda.T + self.lambda_0
        if mu is not None and self.redundant:
            out = out + np.asarray(mu, dtype=float) @ self.null.T
        return out

    # ------------------------------------------------------------------ the LP
    @cached_property
    def _program(self) -> "_Program":
        """The rows of the LP in ``x = (s, mu)``, ``s = tau / tau_max``: ``A x <= b``, each row scaled to
        unit norm. Rows that no torque changes are kept apart (``constant``, with their violation)."""
        k, r = len(self.tau_max), self.null.shape[1]
        # The rows of C at unit norm first (a row and its bound scaled together: the same half-space).
        # Rows of very different sizes are the rule at extreme values (mu = 1e11 gives a pyramid face of
        # norm 1e11 beside the unilateral row's 1; a sole of 1e12 m, centre-of-pressure rows of 1e12
        # beside the friction ones): measured against the largest row, the small ones would pass for
        # rows no torque changes and be lost. Scaled, every row's round-off is relative to itself.
        # (By the largest entry first: the squares of entries beyond 1e154 overflow.)
        c_max = np.abs(self.C).max(axis=1, initial=0.0)
        live = c_max > 0.0
        c_max[~live] = 1.0
        Cn, dn = self.C / c_max[:, None], self.d / c_max
        c_norms = np.where(live, np.sqrt((Cn * Cn).sum(axis=1)), 1.0)  # in [1, sqrt(l)] on live rows
        Cn /= c_norms[:, None]
        dn /= c_norms
        L = np.hstack((self.Lambda * self.tau_max, self.null))  # wrenches per unit x = (s, mu): l x (k + r)
        A = Cn @ L  # rows x (k + r)
        b = dn - Cn @ self.lambda_0
        row_norms = np.sqrt((A * A).sum(axis=1))
        # A unit row's product with L is exact to about 1e-16 |L|: rows within 1e4 times that of zero are
        # rows no torque changes (their force along the row is constant). So are rows whose bound is more
        # than 1e12 times what the torques change of them (a huge f_min: the LP would read a bound beyond
        # HiGHS's 1e20 as no bound, and a violated row as satisfied); their violation decides alone.
        scale = max(float(np.sqrt((L * L).sum())), 1e-300)
        varying = live & (row_norms > 1e-12 * np.maximum(scale, np.abs(b)))
        # Rows no torque changes: violated (constant) by -b (in lambda units: N for a force row).
        constant = np.flatnonzero(~varying & live)
        constant_violation = -b[constant]
        A, b, keep = A[varying], b[varying], np.flatnonzero(varying)
        A = A / row_norms[varying, None]
        weights = 1.0 / row_norms[varying]  # (A x - b) / weight is the violation in lambda units
        b = b / row_norms[varying]
        P = np.hstack((self.Jtau * self.tau_max, np.zeros((3, r))))  # cddot - center = P x
        return _Program(A, b, keep, weights, constant, constant_violation, P, k, r, self)

    def _point(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The CoM acceleration, torque and wrenches of an LP solution ``x = (s, mu)``."""
        k = len(self.tau_max)
        tau = x[:k] * self.tau_max
        lam = self.Lambda @ tau + self.lambda_0
        if self.redundant:
            lam = lam + self.null @ x[k:]
        return self.Jtau @ tau + self.center, tau, lam

    # ------------------------------------------------------------------ emptiness
    @cached_property
    def empty(self) -> bool:
        program = self._program
        if len(program.constant) and float(program.constant_violation.max()) > self._force_tolerance:
            return True
        feasible = program.solve(np.zeros(program.n), program.start_basis("feasible")) is not None
        if feasible:
            program.keep_start_basis("feasible")
        return not feasible

    @cached_property
    def _force_tolerance(self) -> float:
        """Wrench rows violated by less than this (N) are kept: LP round-off."""
        size = max(float(np.abs(self.d).max(initial=0.0)), float(np.abs(self.lambda_0).max(initial=0.0)),
                   float(np.abs(self.Lambda).max(initial=0.0) * self.tau_max.max(initial=0.0)), 1e-300)
        return LENGTH_TOLERANCE * size

    @cached_property
    def _violation(self) -> Optional[tuple[float, int, tuple[float, ...]]]:
        """``(violation, most violated contact, per-contact violations)`` when empty, else None."""
        if not self.empty:
            return None
        program = self._program
        contacts = max(int(self.row_contact.max(initial=-1)) + 1, len(self.contact_names))
        varying, constant = self.row_contact[program.keep], self.row_contact[program.constant]

        def least(contact: Optional[int] = None) -> tuple[float, Optional[np.ndarray]]:
            rows = np.ones(len(varying), bool) if contact is None else varying == contact
            fixed = np.ones(len(constant), bool) if contact is None else constant == contact
            floor = max(0.0, float(program.constant_violation[fixed].max(initial=0.0)))
            return program.least_violation(rows, floor)

        t, x = least()
        alone = tuple(least(c)[0] for c in range(contacts))
        if max(alone, default=0.0) > self._force_tolerance:
            return t, int(np.argmax(alone)), alone
        # Every contact can be kept alone, not all together: the one violated most at the torque of t
        # (ties, as the minimax solution often balances several, to the larger sum of violations).
        per_row = np.full(len(self.C), -math.inf)
        per_row[program.constant] = program.constant_violation
        if x is not None:
            per_row[program.keep] = (program.A @ x - program.b) / program.weights
        worst = [float(per_row[self.row_contact == c].max(initial=-math.inf)) for c in range(contacts)]
        sums = [float(np.maximum(per_row[self.row_contact == c], 0.0).sum()) for c in range(contacts)]
        top = max(worst)
        near = [c for c in range(contacts) if worst[c] >= top - 1e-9 * max(abs(top), 1.0)]
        return t, max(near, key=sums.__getitem__), alone

    @property
    def violation(self) -> Optional[float]:
        v = self._violation
        return None if v is None else v[0]

    @property
    def most_violated(self) -> Optional[str]:
        v = self._violation
        if v is None:
            return None
        return self.contact_names[v[1]] if v[1] < len(self.contact_names) else str(v[1])

    @property
    def contact_violations(self) -> Optional[tuple[float, ...]]:
        v = self._violation
        return None if v is None else v[2]

    # ------------------------------------------------------------------ support
    def support(self, d) -> Union[float, np.ndarray]:
        """``h_F(d) = max d . cddot`` over the set for a direction (3,) or directions (n x 3) (m/s^2 for a
        unit ``d``); ``-inf`` when the set is empty."""
        D = np.asarray(d, dtype=float)
        rows = D.reshape(-1, 3)
        out = np.full(len(rows), -math.inf)
        if not self.empty:
            program = self._program
            for i, direction in enumerate(rows):
                x = program.solve(direction @ program.P)
                if x is not None:
                    out[i] = float(direction @ (program.P @ x) + direction @ self.center)
        return float(out[0]) if D.ndim == 1 else out

    def support_points(self, directions) -> np.ndarray:
        """A point of the set that reaches ``h_F(d)`` for each direction (rows of ``directions``, n x 3):
        (n, 3) CoM accelerations (m/s^2); NaN rows when the set is empty. For sets in another plane than
        the horizontal one (the paper's chains standing in a vertical plane) or other views."""
        rows = np.asarray(directions, dtype=float).reshape(-1, 3)
        out = np.full((len(rows), 3), math.nan)
        if not self.empty:
            program = self._program
            for i, direction in enumerate(rows):
                x = program.solve(direction @ program.P)
                if x is not None:
                    out[i] = program.P @ x + self.center
        return out

    # ------------------------------------------------------------------ polygons
    @cached_property
    def horizontal(self) -> FrictionPolygon:
        return self._polygon(level=False)

    @cached_property
    def level_cut(self) -> FrictionPolygon:
        return self._polygon(level=True)

    def _empty_polygon(self, lps: int = 0) -> FrictionPolygon:
        k, l = len(self.tau_max), len(self.lambda_0)
        return FrictionPolygon(np.zeros((0, 2)), 0.0, 0.0, np.zeros((0, 3)), np.zeros((0, k)), np.zeros((0, l)),
                               True, True, lps)

    def _polygon(self, level: bool) -> FrictionPolygon:
        # The projection's first LP answers ``empty`` too (no LP of its own); the level cut's cannot: an
        # infeasible cut may be a non-empty set that cannot hold the CoM height.
        known = "empty" in self.__dict__
        if (known or level) and self.empty:
            return self._empty_polygon()
        program = self._program
        if not known and len(program.constant) and float(program.constant_violation.max()) > self._force_tolerance:
            self.__dict__["empty"] = True
            return self._empty_polygon()
        if level and not program.set_level(True):
            return self._empty_polygon()
        try:
            polygon = _iterative_projection(self, program, self.tolerance, self.max_lps)
        finally:
            program.set_level(False)
        if not level:
            self.__dict__["empty"] = polygon is None
        return self._empty_polygon() if polygon is None else polygon

    # ------------------------------------------------------------------ 3-D
    def polytope(self, tolerance: Optional[float] = None) -> FrictionPolytope:
        """The 3-D set by the iterative convex hull: every facet within ``tolerance`` (m/s^2) of the set's
        support; by default :data:`POLYTOPE_TOLERANCE` times the set's largest width along an axis.
        Kept per tolerance (a second call with the same one costs nothing)."""
        if tolerance is not None:
            if not _is_real(tolerance) or not 0.0 < tolerance < math.inf:
                raise ConfigurationError(f"tolerance must be a number > 0 and finite (m/s^2) or None, got {tolerance!r}")
            tolerance = float(tolerance)
        cache = self.__dict__.setdefault("_polytopes", {})
        if tolerance not in cache:
            cache[tolerance] = _iterative_hull(self, tolerance, self.max_lps)
        return cache[tolerance]


def _is_real(value) -> bool:
    """A real number (not a bool, a string or an array): what a tolerance may be."""
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def _matrix(value, name: str, *, rows: Optional[int] = None, columns: Optional[int] = None) -> np.ndarray:
    """``value`` as a float matrix of ``rows`` rows or ``columns`` columns, the other dimension inferred.
    numpy cannot infer a dimension beside a zero one (``reshape(-1, 0)`` is ambiguous), the case with no
    contact (``l = 0``) or no actuated joint (``k = 0``): then it is read from the array's own shape."""
    a = np.asarray(value, dtype=float)
    axis, known = (0, rows) if rows is not None else (1, columns)
    if known:
        return a.reshape(known, -1) if axis == 0 else a.reshape(-1, known)
    if a.size:
        raise ConfigurationError(f"the friction set's {name} must be empty (a zero dimension), got shape {a.shape}")
    other = a.shape[1 - axis] if a.ndim == 2 else 0
    return np.zeros((0, other) if axis == 0 else (other, 0))


# ---------------------------------------------------------------------------------------------- the LP


class _Workspace:
    """A HiGHS instance shared by the friction sets of one solver (one thread), and the basis the last of
    them started from: consecutive sets of the same shape (the same contacts, a nearby state) start
    their first LPs from it instead of from scratch."""

    def __init__(self) -> None:
        self._highs = None
        self.owner = None  # the _Program whose model is loaded
        self.shape: Optional[tuple[int, int]] = None
        self.start_bases: dict = {}  # LP name -> its basis in the last programme of ``shape``

    @property
    def highs(self):
        if self._highs is None:
            h = _quiet_highs()
            for name, value in _HIGHS_OPTIONS:
                h.setOptionValue(name, value)
            self._highs = h
        return self._highs


def _quiet_highs():
    """A ``highspy.Highs``. Its first construction in a process prints a copyright banner on the C
    stdout, whatever the options (HiGHS issue 2749): that would end up in a command's output or a
    CSV on stdout, so the descriptor is pointed at /dev/null for that moment."""
    import os
    import sys

    try:
        fd = sys.__stdout__.fileno()
    except (AttributeError, OSError, ValueError):  # no real stdout (embedded, captured): nothing to keep clean
        return highspy.Highs()
    sys.__stdout__.flush()
    saved, devnull = os.dup(fd), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        return highspy.Highs()
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def _new_model(h, lower: np.ndarray, upper: np.ndarray, A: np.ndarray, row_upper: np.ndarray) -> None:
    """Load the variables' bounds and the rows ``A x <= row_upper`` into ``h`` (zero objective).
    (``addVars`` and ``addRows`` with arrays: building a ``HighsLp`` from Python costs several times more.)"""
    n, rows = A.shape[1], len(A)
    h.clearModel()
    h.addVars(n, lower, upper)
    if rows:
        h.addRows(rows, np.full(rows, -_INF), row_upper, rows * n, np.arange(rows, dtype=np.int32) * n,
                  np.tile(np.arange(n, dtype=np.int32), rows), np.ascontiguousarray(A).reshape(-1))


#: The least-violation LP's floor at most (N): HiGHS reads bounds beyond 1e20 as infinite.
_FLOOR_CAP = 1e15


class _Program:
    """``max c . x`` over ``x = (s, mu)``: ``s`` in ``[-1, 1]^k``, ``mu`` free, ``A x <= b``, and, for the level
    cut, ``P_z x = -center_z`` (the last row, free until switched on). Its HiGHS model is kept between
    solves; only the objective (and the level row's bounds) change."""

    def __init__(self, A, b, keep, weights, constant, constant_violation, P, k, r, owner: FrictionSet):
        self.A, self.b, self.keep, self.weights = A, b, keep, weights
        self.constant, self.constant_violation = constant, constant_violation
        self.P, self.k, self.r, self.n = P, k, r, k + r
        self.owner = owner
        self.basis = None
        self._level = False
        self._index = np.arange(self.n, dtype=np.int32)
        # The level row: cddot_z = 0. Negligible coefficients: the whole set is at the height of the centre.
        pz = P[2]
        size = max(float(np.abs(pz).sum()), abs(float(owner.center[2])), 1e-300)
        self._level_trivial = float(np.abs(pz).max(initial=0.0)) <= 1e-12 * size
        self._level_ok = abs(float(owner.center[2])) <= LENGTH_TOLERANCE * size
        norm = math.sqrt(float(pz @ pz))
        self._level_row = pz / norm if not self._level_trivial else pz
        self._level_value = -float(owner.center[2]) / norm if not self._level_trivial else 0.0
        self._shape = (self.n, len(b) + 1)
        self._lower = np.concatenate((-np.ones(k), np.full(r, -_INF)))
        self._upper = np.concatenate((np.ones(k), np.full(r, _INF)))
        self._highspy = USE_HIGHSPY  # read once: a set keeps the solver it started with

    def _model(self):
        """The workspace's HiGHS instance with this programme loaded (again, if another one was since)."""
        workspace = self.owner._workspace
        h = workspace.highs
        if workspace.owner is not self:
            _new_model(h, self._lower, self._upper, np.vstack((self.A, self._level_row[None])),
                       np.concatenate((self.b, [_INF])))
            self._level = False
            workspace.owner = self
            if self.basis is not None:  # back to where this programme was
                h.setBasis(self.basis)
        return h

    def start_basis(self, name: str):
        """The basis the last programme of this shape had after its LP ``name``, or None."""
        if not self._highspy:
            return None
        workspace = self.owner._workspace
        return workspace.start_bases.get(name) if workspace.shape == self._shape else None

    def keep_start_basis(self, name: str) -> None:
        if not self._highspy:
            return
        workspace = self.owner._workspace
        if workspace.shape != self._shape:
            workspace.shape, workspace.start_bases = self._shape, {}
        workspace.start_bases[name] = self.basis

    def set_level(self, on: bool) -> bool:
        """Switch the row ``cddot_z = 0`` on or off; False when it cannot hold at all (switched off)."""
        if on and self._level_trivial:
            return self._level_ok
        if not self._highspy:
            self._level = on
            return True
        h = self._model()
        if on != self._level:
            value = self._level_value
            if on:
                h.changeRowBounds(len(self.b), value, value)
            else:
                h.changeRowBounds(len(self.b), -_INF, _INF)
            self._level = on
        return True

    def solve(self, cost: np.ndarray, basis=None) -> Optional[np.ndarray]:
        """A maximiser ``x`` of ``cost . x``, or None when infeasible. ``basis``: a basis to start from
        (:attr:`basis` after an earlier solve: that of a nearby support point, a few pivots away);
        otherwise the last one. :attr:`basis` is then this solution's."""
        if not self.n:  # no torque (no actuated joint): every row is constant, checked apart; HiGHS says "Empty"
            return np.zeros(0)
        if not self._highspy:
            return self._linprog(cost)
        h = self._model()
        h.changeColsCost(self.n, self._index, -np.asarray(cost, dtype=float))
        if basis is not None and basis is not self.basis:  # the last one is in place, factorised
            h.setBasis(basis)
        self.owner.lp_count += 1
        h.run()
        status = h.getModelStatus()
        if status != _OPTIMAL and status not in _INFEASIBLE:
            h.clearSolver()  # start afresh once (numerical trouble from a stale basis)
            h.run()
            status = h.getModelStatus()
        if status == _OPTIMAL:
            self.basis = h.getBasis()
            return np.array(h.getSolution().col_value)
        if status in _INFEASIBLE:
            return None
        raise RuntimeError(f"HiGHS could not solve a friction-set LP: {h.modelStatusToString(status)}")

    def _linprog(self, cost: np.ndarray) -> Optional[np.ndarray]:
        """:meth:`solve` by ``scipy.optimize.linprog`` (HiGHS, a new model each time)."""
        level = self._level and not self._level_trivial
        bounds = np.column_stack((np.where(np.isinf(self._lower), None, self._lower),
                                  np.where(np.isinf(self._upper), None, self._upper)))
        self.owner.lp_count += 1
        res = linprog(-np.asarray(cost, dtype=float), A_ub=self.A if len(self.b) else None,
                      b_ub=self.b if len(self.b) else None, A_eq=self._level_row[None] if level else None,
                      b_eq=[self._level_value] if level else None, bounds=bounds, method="highs",
                      options=_LINPROG_OPTIONS)
        if res.status == 0:
            return res.x
        if res.status == 2:
            return None
        raise RuntimeError(f"HiGHS (scipy) could not solve a friction-set LP: {res.message}")

    def least_violation(self, rows: np.ndarray, floor: float) -> tuple[float, Optional[np.ndarray]]:
        """``min t`` over the box with ``(A x - b) / weight <= t`` on the chosen ``rows`` (a mask of this
        programme's rows) and ``t >= floor``: ``(t, x)``; ``(floor, None)`` without rows. A model of its
        own, in the workspace's HiGHS instance."""
        if not rows.any():
            return floor, None
        if floor > _FLOOR_CAP:
            # HiGHS reads bounds beyond 1e20 as none. The answer is max(floor, the unfloored minimum), so a
            # floor above the cap is the cap's answer, floored again.
            t, x = self.least_violation(rows, _FLOOR_CAP)
            return max(t, floor), x
        if not self._highspy:
            bounds = [(-1.0, 1.0)] * self.k + [(None, None)] * self.r + [(floor, None)]
            self.owner.lp_count += 1
            res = linprog(np.concatenate((np.zeros(self.n), [1.0])),
                          A_ub=np.hstack((self.A[rows], -self.weights[rows, None])), b_ub=self.b[rows],
                          bounds=bounds, method="highs", options=_LINPROG_OPTIONS)
            if res.status != 0:
                raise RuntimeError(f"HiGHS (scipy) could not solve the violation LP: {res.message}")
            return float(res.x[-1]), res.x[:-1]
        workspace = self.owner._workspace
        h = workspace.highs
        workspace.owner = None  # this programme's model is replaced
        # The last column is t, in [floor, inf), minimised.
        _new_model(h, np.concatenate((self._lower, [floor])), np.concatenate((self._upper, [_INF])),
                   np.hstack((self.A[rows], -self.weights[rows, None])), self.b[rows])
        h.changeColCost(self.n, 1.0)
        self.owner.lp_count += 1
        h.run()
        if h.getModelStatus() != _OPTIMAL:
            raise RuntimeError(f"HiGHS could not solve the violation LP: {h.modelStatusToString(h.getModelStatus())}")
        x = np.array(h.getSolution().col_value)
        return float(x[-1]), x[:-1]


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


def _iterative_projection(owner: FrictionSet, program: _Program, tolerance: float, max_lps: int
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
    prefix = "cut" if program._level else "shadow"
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
    points, xs, first, last = [], [], [], []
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
        a_in = -_origin_distance(np.array(points)) if n else -math.inf
        if a_in >= -length_tol:
            a_in = 0.0
        guaranteed_converged = True
    triples = [owner._point(x) for x, _ in xs]
    return FrictionPolygon(
        np.array(points), max(inner, 0.0), max(inner, 0.0) + gap,
        np.array([t[0] for t in triples]), np.array([t[1] for t in triples]), np.array([t[2] for t in triples]),
        exact, exact or (gap <= tolerance * (inner + gap) and guaranteed_converged), owner.lp_count - lps0,
        a_in, a_in if exact else max(a_out, a_in))  # (max: a_out >= a_in but for round-off)


# ---------------------------------------------------------------------------------------------- 3-D


_AXES6 = np.vstack((np.eye(3), -np.eye(3)))
_KEY_BASE = 1 << 20  # more than the hull's points (at most MAX_LPS + 14): three indices in one int64
_DIAGONALS = np.array([[sx, sy, sz] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sz in (-1.0, 1.0)]) / math.sqrt(3.0)


def _iterative_hull(owner: FrictionSet, tolerance: Optional[float], max_lps: int) -> FrictionPolytope:
    """The iterative convex hull of the LP's set in CoM-acceleration space (see the module docstring)."""
    k, l = len(owner.tau_max), len(owner.lambda_0)
    lps0 = owner.lp_count
    if owner.empty:
        return FrictionPolytope(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), 0.0,
                                0.0 if tolerance is None else tolerance, np.zeros((0, k)), np.zeros((0, l)), -1,
                                True, 0)
    program = owner._program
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
        triples = [owner._point(xs[i][0]) for i in keep]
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


def _polytope_from_hull(owner: FrictionSet, hull: ConvexHull, xs: list, tol: float, converged: bool,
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
    triples = [owner._point(xs[i][0]) for i in used]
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


# ---------------------------------------------------------------------------------------------- from a robot


class FrictionSetSolver:
    """Builds the :class:`FrictionSet` of a robot at ``(q, v)``: the contact wrench map from the dynamics,
    the contact rows from each contact's :class:`ContactFriction`.

    :param robot: the :class:`RobotModel`.
    :param contacts: the contacts (as for ``ManipulabilityAnalyzer``): :class:`Contact`, ``(frame, kind)``
        pairs or frame names (point contacts).
    :param frictions: None (the :class:`ContactFriction` defaults for every contact), one
        :class:`ContactFriction` for all, a sequence of one per contact, or a mapping from frame names to
        :class:`ContactFriction` (frames it lacks get the defaults).
    :param tau_max: the k torque limits (N m); default ``robot.torque_limits()``.
    :param rank_tolerance: relative tolerance on the eigenvalues of ``S = Jc M^-1 Jc^T`` below which
        contact rows are redundant (as the analyzer's).

    One solver owns one ``pinocchio.Data``: use one per thread.
    """

    def __init__(self, robot: RobotModel, contacts: Iterable = (), frictions: FrictionSpec = None, tau_max=None,
                 *, rank_tolerance: float = RANK_TOLERANCE):
        if not isinstance(robot, RobotModel):
            raise ModelError(f"robot must be a RobotModel, not {type(robot).__name__}")
        self.robot = robot
        self._data = robot.model.createData()
        self.rank_tolerance = float(rank_tolerance)
        self.tau_max = robot.torque_limits() if tau_max is None else np.asarray(tau_max, dtype=float).reshape(-1)
        if self.tau_max.shape != (robot.num_actuated,):
            raise ConfigurationError(f"tau_max must have {robot.num_actuated} values, got {self.tau_max.size}")
        if self.tau_max.size and not (0.0 <= float(self.tau_max.min()) and float(self.tau_max.max()) <= MAX_EFFORT_LIMIT):
            raise ConfigurationError(f"tau_max must be non-negative and at most {MAX_EFFORT_LIMIT:g} (N m or N; "
                                     f"finite), got {self.tau_max.min()!r} .. {self.tau_max.max()!r}")
        self._layout = ContactLayout.resolve(robot, as_contacts(contacts))
        self.frictions = _frictions_for(self._layout.contacts, frictions)
        self._workspace = _Workspace()
        # The contact rows on lambda, made once where they do not depend on the configuration (surfaces,
        # points with a world normal); None where they follow the contact frame.
        self._cones = []
        for contact, friction in zip(self._layout.contacts, self.frictions):
            moving = contact.kind == "point" and friction.normal_frame == "contact"
            self._cones.append(None if moving else contact_cone(contact.kind, friction))
        l = self._layout.num_rows
        self._row_contact = np.concatenate([np.full(len(contact_cone(c.kind, f, np.eye(3))[0]), i)
                                            for i, (c, f) in enumerate(zip(self._layout.contacts, self.frictions))]) \
            if l else np.zeros(0, dtype=np.intp)
        self._names = tuple(c.frame for c in self._layout.contacts)
        self._slices = tuple(slice(off, off + c.rows) for c, off in zip(self._layout.contacts, self._layout.offsets))

    @property
    def contacts(self) -> tuple:
        return self._layout.contacts

    def compute(self, q, v=None, *, tolerance: float = AREA_TOLERANCE, max_lps: int = MAX_LPS) -> FrictionSet:
        """The friction set at configuration ``q`` and velocity ``v`` (default zero; projected onto the
        contacts first, ``v <- P v``, as the analyzer does). ``tolerance``: see :class:`FrictionSet`."""
        robot, model, data, layout = self.robot, self.robot.model, self._data, self._layout
        q, v = robot.check_configuration(q, v)
        act = robot.actuated_dofs
        Minv = pin.computeMinverse(model, data, q)  # symmetric in Pinocchio 3.7 and 4 (the analyzer's too)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.jacobianCenterOfMass(model, data, False).copy()
        blocks = []
        for contact, fid in zip(layout.contacts, layout.frame_ids):
            if contact.kind == "point":
                blocks.append(pin.getFrameJacobian(model, data, fid, _LWA)[:3])
            else:
                blocks.append(pin.getFrameJacobian(model, data, fid, _LOCAL))
        l = layout.num_rows
        Jc = np.vstack(blocks) if blocks else np.zeros((0, model.nv))
        JcM = Jc @ Minv
        S = JcM @ Jc.T
        Splus, null = _pseudo_inverse(S, self.rank_tolerance)
        if l:
            v = v - Minv @ (Jc.T @ (Splus @ (Jc @ v)))  # onto the contacts
        nle = pin.nonLinearEffects(model, data, q, v)
        zero = np.zeros(model.nv)
        pin.forwardKinematics(model, data, q, v, zero)
        gamma = np.zeros(l)
        for contact, fid, off in zip(layout.contacts, layout.frame_ids, layout.offsets):
            if contact.kind == "point":
                gamma[off:off + 3] = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).linear
            else:
                gamma[off:off + 6] = pin.getFrameAcceleration(model, data, fid, _LOCAL).vector
        pin.centerOfMass(model, data, q, v, zero)
        Jdot_v = data.acom[0].copy()
        Lambda = -Splus @ JcM[:, act]
        lambda_0 = Splus @ (JcM @ nle - gamma)
        JM = J @ Minv
        JMJcT = JM @ Jc.T
        Jtau = JM[:, act] + JMJcT @ Lambda
        center = JM @ (Jc.T @ lambda_0 - nle) + Jdot_v
        C = np.zeros((len(self._row_contact), l))
        d = np.zeros(len(self._row_contact))
        row = 0
        for contact, fid, off, friction, cone in zip(layout.contacts, layout.frame_ids, layout.offsets,
                                                     self.frictions, self._cones):
            Ci, di = cone if cone is not None else contact_cone(contact.kind, friction, data.oMf[fid].rotation)
            C[row:row + len(Ci), off:off + contact.rows] = Ci
            d[row:row + len(Ci)] = di
            row += len(Ci)
        result = FrictionSet(Jtau, center, self.tau_max, Lambda, lambda_0, C, d, null=null if null.shape[1] else None,
                             row_contact=self._row_contact, contact_names=self._names, contact_rows=self._slices,
                             tolerance=tolerance, max_lps=max_lps)
        result._workspace = self._workspace  # one HiGHS instance; the next set starts from this one's bases
        return result


def friction_set(robot: RobotModel, q, v=None, contacts: Iterable = (), frictions: FrictionSpec = None,
                 tau_max=None, *, tolerance: float = AREA_TOLERANCE, max_lps: int = MAX_LPS,
                 rank_tolerance: float = RANK_TOLERANCE) -> FrictionSet:
    """The friction set of ``robot`` at ``(q, v)`` with ``contacts`` and their ``frictions`` (one call:
    :class:`FrictionSetSolver` keeps its Pinocchio data between calls)."""
    solver = FrictionSetSolver(robot, contacts, frictions, tau_max, rank_tolerance=rank_tolerance)
    return solver.compute(q, v, tolerance=tolerance, max_lps=max_lps)


def _frictions_for(contacts: tuple, frictions: FrictionSpec) -> tuple[ContactFriction, ...]:
    if frictions is None:
        return tuple(ContactFriction() for _ in contacts)
    if isinstance(frictions, ContactFriction):
        return tuple(frictions for _ in contacts)
    if isinstance(frictions, Mapping):
        unknown = set(frictions) - {c.frame for c in contacts}
        if unknown:
            raise ContactError(f"frictions given for frames that are not contacts: {sorted(unknown)}")
        out = tuple(frictions.get(c.frame, ContactFriction()) for c in contacts)
    else:
        out = tuple(frictions)
        if len(out) != len(contacts):
            raise ContactError(f"frictions: {len(out)} given for {len(contacts)} contacts")
    for f in out:
        if not isinstance(f, ContactFriction):
            raise ContactError(f"frictions must be ContactFriction, got {type(f).__name__}")
    return out


def _pseudo_inverse(S: np.ndarray, rank_tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """``S^+`` of the symmetric PSD ``S`` (l x l) and an orthonormal basis of its null space (l x r):
    eigenvalues below ``rank_tolerance`` times the largest count as zero."""
    if not len(S):
        return np.zeros((0, 0)), np.zeros((0, 0))
    try:  # the common case: S positive definite, its Cholesky pivots well above the tolerance
        L = np.linalg.cholesky(S)
        pivots = np.diag(L) ** 2
        if float(pivots.min()) > rank_tolerance * float(pivots.max()):
            Linv = np.linalg.inv(L)
            return Linv.T @ Linv, np.zeros((len(S), 0))
    except np.linalg.LinAlgError:
        pass
    w, V = np.linalg.eigh(S)
    keep = w > rank_tolerance * max(float(w[-1]), 0.0)
    Vk = V[:, keep]
    return (Vk / w[keep]) @ Vk.T, V[:, ~keep]
