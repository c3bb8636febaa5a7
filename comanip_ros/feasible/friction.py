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

Each LP (:class:`.lp.LinearProgram`) costs about 50-100 us in HiGHS whatever its size here (the
model checks of every ``run``): the LP counts above are what the time is. ``highspy`` runs
single-threaded (``threads = 1``, HiGHS's global option). Without ``highspy`` the LPs go to
``scipy.optimize.linprog`` (HiGHS, a new model each LP, about twenty times slower): the same answers.

:class:`FrictionSetSolver` computes a :class:`FrictionSet` from ``(q, v)``; :func:`friction_set` is the
one-call form. Every attribute of a :class:`FrictionSet` is computed on first access (LPs are paid
only for what is read).
"""

from __future__ import annotations

import math
from typing import Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from ..core.analyzer import RANK_TOLERANCE, ManipulabilityAnalyzer
from ..core.contacts import ContactLayout, as_contacts
from ..core.model import MAX_EFFORT_LIMIT, RobotModel
from ..exceptions import ConfigurationError, ContactError, ModelError
from .cache import cached_property
from .lp import LENGTH_TOLERANCE, LinearProgram, Workspace
from .refinement import (
    POLYTOPE_TOLERANCE,  # noqa: F401 - part of this module's interface
    FrictionPolygon,
    FrictionPolytope,
    iterative_hull,
    iterative_projection,
)
from .wrench_cone import ContactFriction, contact_cone

#: Relative tolerance of the horizontal projection and the level cut: refined until
#: ``outer_area - area <= tolerance * outer_area`` and the guaranteed acceleration is within
#: ``tolerance`` of its upper bound (``FrictionPolygon.outer_guaranteed_acceleration``).
AREA_TOLERANCE = 1e-3
#: LPs at most per polygon or polytope (the result says whether it converged before).
MAX_LPS = 5000

FrictionSpec = Union[None, ContactFriction, Mapping[str, ContactFriction], Sequence[ContactFriction]]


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
        n_forces = self.Lambda.shape[0]  # l, the contact forces' components
        self.lambda_0 = np.asarray(lambda_0, dtype=float).reshape(n_forces)
        self.C = _matrix(C, "C", columns=n_forces)  # no contact (l = 0): no row, F = Z
        self.d = np.asarray(d, dtype=float).reshape(len(self.C))
        self.null = np.zeros((n_forces, 0)) if null is None else _matrix(null, "null", rows=n_forces)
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
        self.workspace = Workspace()  # a solver gives its own, shared by the sets it makes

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
    def program(self) -> LinearProgram:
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
        return LinearProgram(A, b, keep, weights, constant, constant_violation, P, k, r, self)

    def point(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
        program = self.program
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
        program = self.program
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
            program = self.program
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
            program = self.program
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
        k, n_forces = len(self.tau_max), len(self.lambda_0)
        return FrictionPolygon(np.zeros((0, 2)), 0.0, 0.0, np.zeros((0, 3)), np.zeros((0, k)), np.zeros((0, n_forces)),
                               True, True, lps)

    def _polygon(self, level: bool) -> FrictionPolygon:
        # The projection's first LP answers ``empty`` too (no LP of its own); the level cut's cannot: an
        # infeasible cut may be a non-empty set that cannot hold the CoM height.
        known = "empty" in self.__dict__
        if (known or level) and self.empty:
            return self._empty_polygon()
        program = self.program
        if not known and len(program.constant) and float(program.constant_violation.max()) > self._force_tolerance:
            self.__dict__["empty"] = True
            return self._empty_polygon()
        if level and not program.set_level(True):
            return self._empty_polygon()
        try:
            polygon = iterative_projection(self, program, self.tolerance, self.max_lps)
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
                raise ConfigurationError(
                    f"tolerance must be a number > 0 and finite (m/s^2) or None, got {tolerance!r}")
            tolerance = float(tolerance)
        cache = self.__dict__.setdefault("_polytopes", {})
        if tolerance not in cache:
            cache[tolerance] = iterative_hull(self, tolerance, self.max_lps)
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
        self.rank_tolerance = float(rank_tolerance)
        self.tau_max = robot.torque_limits() if tau_max is None else np.asarray(tau_max, dtype=float).reshape(-1)
        if self.tau_max.shape != (robot.num_actuated,):
            raise ConfigurationError(f"tau_max must have {robot.num_actuated} values, got {self.tau_max.size}")
        if self.tau_max.size and \
                not (0.0 <= float(self.tau_max.min()) and float(self.tau_max.max()) <= MAX_EFFORT_LIMIT):
            raise ConfigurationError(f"tau_max must be non-negative and at most {MAX_EFFORT_LIMIT:g} (N m or N; "
                                     f"finite), got {self.tau_max.min()!r} .. {self.tau_max.max()!r}")
        self._layout = ContactLayout.resolve(robot, as_contacts(contacts))
        self._analyzer: Optional[ManipulabilityAnalyzer] = None  # made by the first compute(q, v)
        self.frictions = _frictions_for(self._layout.contacts, frictions)
        self.workspace = Workspace()
        # The contact rows on lambda, made once where they do not depend on the configuration (surfaces,
        # points with a world normal); None where they follow the contact frame.
        self._cones = []
        for contact, friction in zip(self._layout.contacts, self.frictions):
            moving = contact.kind == "point" and friction.normal_frame == "contact"
            self._cones.append(None if moving else contact_cone(contact.kind, friction))
        n_forces = self._layout.num_rows
        self._row_contact = np.concatenate([np.full(len(contact_cone(c.kind, f, np.eye(3))[0]), i)
                                            for i, (c, f) in enumerate(zip(self._layout.contacts, self.frictions))]) \
            if n_forces else np.zeros(0, dtype=np.intp)
        self._names = tuple(c.frame for c in self._layout.contacts)
        self._slices = tuple(slice(off, off + c.rows) for c, off in zip(self._layout.contacts, self._layout.offsets))

    @property
    def contacts(self) -> tuple:
        return self._layout.contacts

    def compute(self, q, v=None, *, tolerance: float = AREA_TOLERANCE, max_lps: int = MAX_LPS) -> FrictionSet:
        """The friction set at configuration ``q`` and velocity ``v`` (default zero; projected onto the
        contacts first, ``v <- P v``, as the analyzer does). ``tolerance``: see :class:`FrictionSet`.
        The dynamics come from an analyzer of this solver's own (:meth:`evaluate` of its result)."""
        if self._analyzer is None:
            # The weighting plays no part in the dynamics; "identity" needs no torque limit.
            self._analyzer = ManipulabilityAnalyzer(self.robot, self._layout.contacts, "identity",
                                                    rank_tolerance=self.rank_tolerance)
        return self.evaluate(self._analyzer.compute(q, v), tolerance=tolerance, max_lps=max_lps)

    def evaluate(self, result, *, tolerance: float = AREA_TOLERANCE, max_lps: int = MAX_LPS) -> FrictionSet:
        """The friction set of an analyzer's ``result`` (an :class:`~comanip_ros.core.Ellipsoid` with this
        solver's contacts), from the :class:`~comanip_ros.core.dynamics.ContactDynamics` it was computed
        from: no dynamics computed again. Its ``Jtau`` and centre are the ellipsoid's (world frame).

        The wrenches are on the dynamics' world-aligned rows (a surface's force and moment about the frame
        origin in world axes); each surface's cone rows, written in the contact frame, are rotated onto
        them: ``C_world = C_local diag(R^T, R^T)``, the same half-spaces of the same wrench.

        :raises ContactError: the result's contacts are not this solver's, or it carries no dynamics.
        """
        world = result.world
        dynamics = world.dynamics
        if dynamics is None:
            raise ContactError("this result carries no contact dynamics (it was not made by an analyzer)")
        if dynamics.contacts != self._layout.contacts:
            raise ContactError(f"the result's contacts {[c.frame for c in dynamics.contacts]} are not this "
                               f"solver's {list(self._names)}")
        Lambda, lambda_0, null = dynamics.contact_wrench_map()
        C = np.zeros((len(self._row_contact), dynamics.num_rows))
        d = np.zeros(len(self._row_contact))
        row = 0
        for contact, off, friction, cone, R in zip(dynamics.contacts, dynamics.offsets, self.frictions, self._cones,
                                                   dynamics.rotations):
            Ci, di = cone if cone is not None else contact_cone(contact.kind, friction, R)
            n = len(Ci)
            if contact.kind == "point":  # (a point's rows are world-aligned already)
                C[row:row + n, off:off + 3] = Ci
            else:  # contact-frame rows onto world-aligned wrenches: C_local diag(R^T, R^T)
                C[row:row + n, off:off + 3] = Ci[:, :3] @ R.T
                C[row:row + n, off + 3:off + 6] = Ci[:, 3:] @ R.T
            d[row:row + n] = di
            row += n
        out = FrictionSet(world.Jtau, world.center, self.tau_max, Lambda, lambda_0, C, d, null=null,
                          row_contact=self._row_contact, contact_names=self._names, contact_rows=self._slices,
                          tolerance=tolerance, max_lps=max_lps)
        out.workspace = self.workspace  # one HiGHS instance; the next set starts from this one's bases
        return out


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


def _frictions_of(frictions, contacts: tuple):
    """The frictions of the contacts in force: a mapping keeps its frames that are in contact (the
    others are not contacts now); one for all, or None, as given."""
    if isinstance(frictions, Mapping):
        frames = {c.frame for c in contacts}
        return {frame: f for frame, f in frictions.items() if frame in frames}
    return frictions


def analyzer_friction_set(analyzer, result, effort_limits: Optional[np.ndarray] = None) -> "FrictionSet":
    """The friction set of an analyzer's evaluation ``result`` (what :attr:`Ellipsoid.friction` reads), from
    its dynamics, with the effort limits it captured (default the model's now): one
    :class:`FrictionSetSolver` per contact set and effort limits, kept in the analyzer's ``friction_cache``
    (its LP model warm-starts the next evaluation)."""
    if effort_limits is None:
        effort_limits = analyzer.robot.effort_limits
    contacts = result.contacts
    key = (contacts, effort_limits.tobytes())
    cache = analyzer.friction_cache
    solver = cache.get(key)
    if solver is None:
        if len(cache) > 64:
            cache.clear()
        solver = cache[key] = FrictionSetSolver(analyzer.robot, contacts, _frictions_of(analyzer.frictions, contacts),
                                                analyzer.torque_limits(effort_limits),
                                                rank_tolerance=analyzer.rank_tolerance)
    return solver.evaluate(result)
