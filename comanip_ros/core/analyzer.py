"""The per-cycle computation: from ``(q, v)`` and contacts to the :class:`Ellipsoid`.

Notation of the specification (``M`` inertia, ``J`` CoM Jacobian, ``Jc`` stacked contact rows,
``B`` actuated selection). With ``G = [J; Jc]`` and ``S = G M^-1 G^T`` partitioned into the CoM
block ``j`` and the contact block ``c``:

- ``K = S_jc S_cc^+ = J Jc#`` (3 x l), so ``J P M^-1 = J M^-1 - K Jc M^-1`` and
  ``Jtau = J P M^-1 B`` (eq. 10) without forming ``P`` (nv x nv).
- ``A = Jtau W^-1 Jtau^T`` (eq. 13).
- ``v <- P v = v - M^-1 Jc^T S_cc^+ Jc v``: a measured velocity is projected onto the contacts.
- ``cddot_vg = Jdot v - J P M^-1 (h + g) - K Jcdot v`` (eq. 11 expanded), with the drift terms
  ``Jdot v`` and ``Jcdot v`` read from ``nonLinearEffects``' joint accelerations (those at zero
  ``qddot`` plus gravity's share, which is added back): no second pass over the tree at ``v``.

Floating base in contact (legged robots, diagonal weightings): the only external forces are gravity
and the contact forces, so ``m (cddot - g) = E fc`` with ``E`` (3 x l) summing the contacts' linear
force rows (every contact row is world-aligned, so its dual is the force in world axes). Eliminating
``fc`` with eq. 3 gives the same ``Jtau`` and ``cddot_vg`` with ``K = E S_cc^+ / m``:
``Jtau = -K Jc M^-1 B`` and ``cddot_vg = g - K Jcdot v + K Jc M^-1 (h + g)``. It needs neither the
CoM Jacobian nor its drift (its ``J P M^-1`` rows are right on the actuated columns only, all the
diagonal weightings use); the tests check both forms against constrained forward dynamics.

``S_cc = Jc M^-1 Jc^T`` is singular for redundant contacts. It is factorised by Eigen's pivoted
LDLT; when a pivot falls below ``rank_tolerance`` times the largest, the redundant rows are handled
by the eigenvalue pseudo-inverse with the same relative tolerance. ``Jc#`` is then the same for any
generalised inverse, so the result equals that of a non-redundant subset of the contacts.

Where the compiled kernel is built (:mod:`.kernel`, ``_cycle_kernel.c``), a cycle with contact rows and a
diagonal weighting does its linear algebra there, in two calls: in one, the mass matrix ``M`` (``crba``,
half the cost of ``computeMinverse``) factorised as ``L^T D L`` along the tree (each DoF's parent DoF:
:func:`dof_parents`), the products through it (``S = Y^T D^-1 Y`` with ``Y = L^-T G^T``, zero but on a
contact's limb), the same pivoted LDLT of ``S_cc`` (Eigen's, its pivots in the same order, so the same
rank decision), ``A`` and its principal axes and horizontal area; the centre in the other. With
redundant rows the kernel hands over to the numpy code below, which stays the reference: the tests
compare the two to round-off.
"""

from __future__ import annotations

import math
from typing import Iterable, Optional

import numpy as np
import pinocchio as pin

from ..exceptions import ContactError, ModelError
from .contacts import Contact, ContactLayout, as_contacts
from .dynamics import ContactDynamics, ContactFactor
from .ellipsoid import ZERO_EIGENVALUE_RTOL, Ellipsoid, horizontal_area, principal_axes
from .kernel import kernel as _kernel
from .kernel import takes as kernel_takes
from .model import RobotModel
from .weighting import Weighting, as_weighting

#: Relative tolerance on the pivots / eigenvalues of ``Jc M^-1 Jc^T`` below which rows are redundant.
RANK_TOLERANCE = 1e-9

# Bound once: module attribute look-ups add up on a path of fifty calls. (On the path, products are
# ndarray.dot: on these small arrays numpy's @ costs about 0.8 us more a call, its ufunc machinery.)
_computeMinverse = pin.computeMinverse
_crba = pin.crba
_computeJointJacobians = pin.computeJointJacobians
_jacobianCenterOfMass = pin.jacobianCenterOfMass
_getFrameJacobian = pin.getFrameJacobian
_nonLinearEffects = pin.nonLinearEffects
_centerOfMass = pin.centerOfMass
_getFrameClassicalAcceleration = pin.getFrameClassicalAcceleration

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_ACCELERATION = pin.KinematicLevel.ACCELERATION
_POSITION = pin.KinematicLevel.POSITION
#: crba's world convention (Pinocchio 3's; None where a version lacks it: crba_fills_kinematics is then False)
WORLD_CONVENTION = getattr(getattr(pin, "Convention", None), "WORLD", None)
_NO_ROWS = np.zeros(0)
_NO_ROWS.flags.writeable = False
_NO_FACTOR = ContactFactor(np.zeros((0, 0)), RANK_TOLERANCE)  # no contact rows
_empty = np.empty
# The compiled kernel's two calls (None without it).
_project = _kernel.project if _kernel is not None else None
_center = _kernel.center if _kernel is not None else None
_FALLBACK = _kernel.FALLBACK if _kernel is not None else None
_SINGULAR = _kernel.SINGULAR if _kernel is not None else None


class ManipulabilityAnalyzer:
    """Evaluates the CoM dynamic manipulability ellipsoid of ``robot`` for given contacts.

    :param robot: the :class:`RobotModel`.
    :param contacts: active contacts (:class:`Contact`, ``(frame, kind)`` pairs or frame names for
        point contacts); changeable with :attr:`contacts`.
    :param weighting: a :class:`Weighting` or its name (``"torque_limits"``, ...).
    :param rank_tolerance: relative tolerance that decides redundant contact rows, in (0, 1).
    :param frictions: the contacts' :class:`~comanip_ros.feasible.ContactFriction` for the friction
        set of its results (None: the defaults; one for all; one per contact; or ``{frame: ...}``).

    An unknown frame, a missing torque limit or a bad weighting fail here, with a message naming it.
    The base position in ``q`` changes nothing in the ellipsoid (the dynamics are invariant under a
    translation of the whole robot): it is evaluated with the base at the origin, and only
    :attr:`Ellipsoid.com` is moved back by it.
    One analyzer owns one ``pinocchio.Data``: use one analyzer per thread.
    Its results are :class:`Ellipsoid`; ``comanip_ros.ManipulabilityAnalyzer`` (this, with the exact sets:
    :mod:`comanip_ros.feasible.evaluation`) returns them with ``feasible`` and ``friction``.
    """

    #: The type of :meth:`compute`'s results (a subclass of :class:`Ellipsoid` in the layer above).
    _result_type = Ellipsoid

    def __init__(
        self,
        robot: RobotModel,
        contacts: Iterable = (),
        weighting="torque_limits",
        *,
        rank_tolerance: float = RANK_TOLERANCE,
        frictions=None,
    ):
        if not isinstance(robot, RobotModel):
            raise ModelError(f"robot must be a RobotModel (RobotModel.from_urdf(...)), not {type(robot).__name__}")
        if isinstance(rank_tolerance, bool) or not isinstance(rank_tolerance, (int, float, np.floating, np.integer)) \
                or not 0.0 < float(rank_tolerance) < 1.0:
            raise ContactError(f"rank_tolerance (relative tolerance on the contact constraints' pivots) must be a "
                               f"number in (0, 1), got {rank_tolerance!r}")
        self.robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        self.rank_tolerance = float(rank_tolerance)
        self._floating = robot.floating_base
        self._minverse_fills_jacobians = minverse_fills_jacobians(robot.model)
        self._crba_fills_kinematics = crba_fills_kinematics(robot.model)
        #: each DoF's parent DoF (the kernel's factor of M follows the tree), None where it is not a tree of DoF
        self._parent = dof_parents(robot.model)
        self._factor = np.empty((robot.nv, robot.nv))  # the kernel's L^T D L of M (nothing returned refers to it)
        self._layouts: dict[tuple, ContactLayout] = {}
        self._buffers: dict[ContactLayout, _LayoutBuffers] = {}
        # The last contacts passed as a tuple and their layout: none yet (nothing a caller passes is
        # this object; the layout is set with the tuple).
        self._last_contacts: object = object()
        self._last_layout: ContactLayout
        act = robot.actuated_dofs
        contiguous = act.size and np.array_equal(act, np.arange(act[0], act[0] + act.size))
        self._actuated = slice(int(act[0]), int(act[0]) + act.size) if contiguous else act
        self.weighting = weighting
        self.contacts = contacts
        self._a_gf = self._data.a_gf  # (a reference into the Data: nonLinearEffects fills it)
        # torque_limits' last: the key (None: none yet) and its tau_max (empty until the first)
        self._limits: np.ndarray = np.empty(0)
        self._limits_key: Optional[bytes] = None
        self.frictions = frictions

    # ------------------------------------------------------------------ configuration
    @property
    def contacts(self) -> tuple[Contact, ...]:
        return self._layout.contacts

    @contacts.setter
    def contacts(self, contacts: Iterable) -> None:
        self._layout = self._resolve(contacts)

    def _resolve(self, contacts: Iterable) -> ContactLayout:
        if contacts is self._last_contacts:  # a tuple (immutable): the pipelines pass the same one on
            return self._last_layout
        key = as_contacts(contacts)
        layout = self._layouts.get(key)
        if layout is None:
            layout = ContactLayout.resolve(self.robot, key)
            if len(self._layouts) > 256:  # bounded: contact sets come from a small configured list
                self._layouts.clear()
                self._buffers.clear()
            self._layouts[key] = layout
            self._buffers[layout] = _LayoutBuffers(layout, self.robot.nv, self._parent)
        if type(contacts) is tuple:
            self._last_contacts, self._last_layout = contacts, layout
        return layout

    @property
    def weighting(self) -> Weighting:
        return self._weighting

    @weighting.setter
    def weighting(self, spec) -> None:
        weighting = as_weighting(spec)
        winv = np.zeros(self.robot.nv)
        wq = None
        if weighting.is_diagonal:
            winv[self.robot.actuated_dofs] = weighting.inverse_diagonal(self.robot)
        else:
            wq = weighting.joint_weight_matrix(self.robot)
        # Assign together only once everything validated: a refused weighting leaves the old one.
        self._weighting, self._winv, self._wq = weighting, winv, wq
        # The limits W^-1 was made from: set_effort_limits() assigns a new array, and compute() then
        # makes W^-1 again (an identity test: nothing on the hot path).
        self._weighted_limits = self.robot.effort_limits
        # The centroidal form (module docstring): a free base and a diagonal weighting. Its rows
        # G[1:4] must be zero; the general form fills them with J, so reset them on a switch.
        self._centroidal = self.robot.floating_base and wq is None
        if self._centroidal:
            for buffers in getattr(self, "_buffers", {}).values():
                buffers.G[1:4] = buffers.GM[1:4] = 0.0

    # ------------------------------------------------------------------ evaluation
    def compute(self, q, v=None, contacts: Optional[Iterable] = None) -> Ellipsoid:
        """Evaluate the ellipsoid at configuration ``q`` (nq) and velocity ``v`` (nv, default zero).

        ``q`` and ``v`` are Pinocchio-ordered; the base orientation is the free-flyer quaternion in
        ``q``, so every output is in the world frame. ``contacts`` overrides the active contacts for
        this call only. The velocity is first projected onto the contacts (``v <- P v``).

        One pass of each Pinocchio algorithm: the mass matrix's (``crba`` in the world convention where
        the compiled kernel factorises ``M``, else ``computeMinverse``; both leave the joint Jacobians),
        the CoM (position, or its Jacobian), the frame Jacobians, ``nonLinearEffects`` and the drifts
        read from its accelerations (no second-order kinematics: :meth:`_drift`).

        :raises ConfigurationError: wrong sizes, NaN or inf in ``q`` or ``v``.
        """
        q, v = self.robot.check_configuration(q, v)  # q is a copy
        limits = self.robot.effort_limits  # (read-only: the exact sets take these, however they change later)
        if limits is not self._weighted_limits:  # overridden since: W^-1 follows
            self.weighting = self._weighting
        v_given = v.copy()  # for the friction set, which projects it itself (the caller may reuse its buffer)
        qe = q  # the configuration evaluated: with the base at the origin (the same, without round-off)
        if self._floating:
            x, y, z = q[:3].tolist()
            if x or y or z:  # (the pipelines place the base at the origin already)
                qe = q.copy()  # its own: the dynamics keep it
                qe[0] = qe[1] = qe[2] = 0.0
        layout = self._layout if contacts is None else self._resolve(contacts)
        model, data = self._model, self._data
        constraint_rows = layout.num_rows  # l, the paper's number of contact constraint rows
        centroidal = constraint_rows and self._centroidal
        # G = [0; J or 0; Jc] and GM = [v; J M^-1 or 0; Jc M^-1]: the v row rides along so that the
        # same products give Jc v, and the same solve both K and S_cc^+ Jc v. Reused buffers:
        # nothing returned refers to them.
        b = self._buffers[layout]
        G, GM, rows, Jc, JcT, GM4, JcM = b.G, b.GM, b.rows, b.Jc, b.JcT, b.GM4, b.JcM

        # --- configuration-dependent part: G, M^-1 (or M, factorised by the kernel), K, J P M^-1
        compiled = constraint_rows and self._wq is None and b.kernel
        Minv: Optional[np.ndarray] = None
        M: Optional[np.ndarray] = None
        if compiled and self._crba_fills_kinematics:  # crba(WORLD) leaves the joint Jacobians, mass and CoM
            M = _crba(model, data, qe, WORLD_CONVENTION)
        elif compiled:
            _computeJointJacobians(model, data, qe)
            M = _crba(model, data, qe)
        elif self._minverse_fills_jacobians:
            Minv = _computeMinverse(model, data, qe)
        else:
            _computeJointJacobians(model, data, qe)
        if centroidal and compiled and self._crba_fills_kinematics:
            com = data.com[0].copy()
        elif centroidal:
            com = _centerOfMass(model, data, _POSITION, False).copy()
        else:
            G[1:4] = _jacobianCenterOfMass(model, data, False)
            com = data.com[0].copy()
        for point, fid, g_rows, _ in rows:
            if point:
                G[g_rows] = _getFrameJacobian(model, data, fid, _LWA)[:3]
            else:
                G[g_rows] = _getFrameJacobian(model, data, fid, _LWA)
        mass = data.mass[0]  # (total, kg; read once: each read of Data's vector costs a microsecond's part)
        if not compiled and not self._minverse_fills_jacobians:
            Minv = _computeMinverse(model, data, qe)
        kernel = False  # whether the compiled kernel made K's solve, J P M^-1, A and its shape
        SGc: Optional[np.ndarray] = None
        if compiled:
            # the same products, factorisation and A as the numpy code below, from M's sparse factor
            nv = self.robot.nv
            SGc, vJPM, A, shape, X = _empty((4 + constraint_rows, constraint_rows)), _empty((4, nv)), \
                _empty((3, 3)), _empty(14), b.X
            assert _project is not None and self._parent is not None  # (b.kernel says so)
            status = _project(constraint_rows, nv, 1 if centroidal else 0, G, M, self._parent, v,
                              b.force_sum(mass) if centroidal else _NO_ROWS, self._winv, self.rank_tolerance,
                              ZERO_EIGENVALUE_RTOL, self._factor, GM, SGc, X, vJPM, A, shape)
            kernel = status == constraint_rows
            if kernel:
                factor, rank = ContactFactor.of_full_rank(SGc[4:], self.rank_tolerance), constraint_rows
                v, JPM, Jcv, K = vJPM[0], vJPM[1:], SGc[0], None
            elif status == _SINGULAR:  # M not positive definite: the numpy code alone, from M^-1
                SGc, Minv = None, _computeMinverse(model, data, qe)
            # (else redundant contact rows: GM and SGc are made, the numpy code goes on from them)

        if not kernel:
            if SGc is None:  # not made by the kernel
                assert Minv is not None  # (computed wherever the kernel did not make the products)
                if centroidal:  # the J M^-1 rows stay zero (the weighting's setter keeps them so)
                    Jc.dot(Minv, out=JcM)
                else:
                    G.dot(Minv, out=GM)
                GM[0] = v
            if constraint_rows:
                if SGc is None:
                    SGc = GM.dot(JcT)  # rows [(Jc v)^T; S_jc or 0; S_cc], S_cc contiguous for Eigen
                    if centroidal:
                        SGc[1:4] = b.force_sum(mass)  # E / m
                factor = ContactFactor(SGc[4:], self.rank_tolerance)  # (a copy: SGc is this call's)
                X, rank = factor.solve(SGc[:4].T), factor.rank
                vJPM = GM4 - X.T.dot(JcM)  # rows [(P v)^T; J P M^-1]
                v, JPM, K, Jcv = vJPM[0], vJPM[1:], X[:, 1:].T, SGc[0]
            else:
                JPM, K, rank, Jcv = GM[1:4].copy(), None, 0, _NO_ROWS  # GM is reused: results must not share it
                factor = _NO_FACTOR
            if self._wq is None:
                A = (JPM * self._winv).dot(JPM.T)
            else:
                A = self._joint_acceleration_matrix(Minv, GM[1:], K, G[1:])

        # --- velocity and gravity part: cddot_vg = Jdot v - J P M^-1 (h + g) - K Jcdot v
        nle = _nonLinearEffects(model, data, qe, v)
        data.a = self._a_gf  # the accelerations at zero qddot, less gravity's share (see _drift)
        if centroidal:
            base = model.gravity.linear
            gravity = base
        else:
            gravity = model.gravity.linear
            _centerOfMass(model, data, _ACCELERATION, False)  # returns the position; acom is in data
            base = data.acom[0] + gravity
        if kernel:
            assert _center is not None
            gamma = self._drift(b, gravity)
            center = _empty(3)
            _center(constraint_rows, nv, JPM, nle, X, gamma, base, center)
        elif constraint_rows:
            assert K is not None  # (made with the contact rows above)
            gamma = self._drift(b, gravity)
            center = base - (JPM.dot(nle) + K.dot(gamma))
        else:
            gamma = _NO_ROWS
            center = base - JPM.dot(nle)
            if self._floating:
                # A free body in flight: the torques cannot move its CoM (momentum), which falls at g;
                # exactly zero rather than round-off (J M^-1 B is zero only to about 1e-16).
                JPM, A, center = np.zeros_like(JPM), np.zeros((3, 3)), np.array(gravity, dtype=float)

        # The cycle's dynamics, for the sets built on it (the friction set): Jc copied from the reused
        # buffer; the rest is this call's own (com too: the result's is moved by the base position, a
        # new array, when it moves).
        dynamics = ContactDynamics(qe, v if constraint_rows else v_given, Jc.copy(), None if kernel else JcM.copy(),
                                   M if kernel else None, gamma, factor, nle, float(mass), com, layout.contacts,
                                   layout.offsets, self._actuated, layout.frame_ids, model)
        if kernel:  # shape = (radii, axes, volume, horizontal area), as principal_axes and horizontal_area
            radii, axes, volume, area = shape[:3], shape[3:12].reshape(3, 3), shape.item(12), shape.item(13)
        else:
            radii, axes, volume = principal_axes(A)
            area = horizontal_area(A)
        if qe is not q:
            com = com + q[:3]
        return self._result_type(
            matrix=A,
            center=center,
            radii=radii,
            axes=axes,
            volume=volume,
            Jtau=JPM[:, self._actuated],  # a view when the actuated DoF are contiguous
            horizontal_area=area,
            com=com,
            q=q,
            floating_base=self._floating,
            contacts=layout.contacts,
            weighting=self._weighting.name,
            constraint_rows=constraint_rows,
            constraint_rank=rank,
            contact_velocity=Jcv,
            world_matrix=A,
            effort_limits=limits,
            v=v_given,
            dynamics=dynamics,
        )

    def _drift(self, b: "_LayoutBuffers", gravity: np.ndarray) -> np.ndarray:
        """``Jcdot v`` (l; m/s^2, rad/s^2): the contact frames' classical accelerations at zero ``qddot``.

        Read from ``nonLinearEffects``' joint accelerations (``data.a_gf``, copied into ``data.a``), which
        are those of ``forwardKinematics(q, v, 0)`` plus gravity's, ``-g`` as a spatial acceleration: a
        frame's classical acceleration (world-aligned) is then less ``g`` in its linear part, its angular
        part the same. Adding ``g`` back (``E^T g``) saves the second-order forward kinematics (a pass
        over the tree) to round-off.
        """
        model, data, gamma = self._model, self._data, b.gamma
        for point, fid, _, c_rows in b.rows:
            if point:
                gamma[c_rows] = _getFrameClassicalAcceleration(model, data, fid, _LWA).linear
            else:
                gamma[c_rows] = _getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        return b.gravity_rows(gravity) + gamma  # a new array: the dynamics keep it

    @property
    def frictions(self):
        """The contacts' friction descriptions for its results' friction sets (see the constructor)."""
        return self._frictions

    @frictions.setter
    def frictions(self, frictions) -> None:
        self._frictions = frictions
        #: What the friction set's maker keeps between evaluations (its LP solvers, warm-started).
        self.friction_cache: dict = {}

    def torque_limits(self, effort_limits: Optional[np.ndarray] = None) -> np.ndarray:
        """``tau_max`` of the actuated DoF for :attr:`Ellipsoid.feasible`, from ``effort_limits`` (those an
        evaluation captured; default the model's now), checked once for each set of effort limits
        (:meth:`RobotModel.torque_limits`: it raises or warns naming the joints)."""
        if effort_limits is None:
            effort_limits = self.robot.effort_limits
        key = effort_limits.tobytes()
        if self._limits_key != key:
            self._limits, self._limits_key = self.robot.torque_limits(effort_limits), key
        return self._limits

    def _joint_acceleration_matrix(self, Minv, GM, K, G) -> np.ndarray:
        """``A = J U (U^T Wq U)^-1 U^T J^T``, ``U`` an orthonormal basis of range(``Jq``) (eq. 21)."""
        act = self.robot.actuated_dofs
        if K is None:
            PMinv = Minv
        else:
            # P M^-1 = M^-1 - M^-1 Jc^T S_cc^+ Jc M^-1; K_c = S_cc^+ Jc M^-1 from the same factorisation.
            JcM = GM[3:]
            Scc = JcM @ G[3:].T
            w, V = np.linalg.eigh(Scc)
            keep = w > self.rank_tolerance * max(w[-1], 0.0)
            Vk = V[:, keep]
            PMinv = Minv - JcM.T @ ((Vk / w[keep]) @ (Vk.T @ JcM))
        Jq = PMinv[:, act]
        U, s, _ = np.linalg.svd(Jq, full_matrices=False)
        if s.size == 0 or s[0] == 0.0:
            return np.zeros((3, 3))
        U = U[:, s > self.rank_tolerance * s[0]]
        JU = G[:3] @ U
        A = JU @ np.linalg.solve(U.T @ self._wq @ U, JU.T)
        return 0.5 * (A + A.T)


class _LayoutBuffers:
    """One contact layout's buffers, made once and reused by every evaluation (nothing returned refers
    to them): ``G = [0; J or 0; Jc]`` and ``GM = [v; J M^-1 or 0; Jc M^-1]`` (4 + l rows, nv columns),
    the views of them the evaluation takes (``Jc``, ``Jc^T``, ``GM[:4]``, ``Jc M^-1``), the contacts'
    rows, the drift's buffer and ``E`` (3 x l), which sums the world-aligned linear force rows."""

    __slots__ = ("G", "GM", "gamma", "rows", "Jc", "JcT", "GM4", "JcM", "E", "X", "kernel", "_mass", "_force_sum",
                 "_gravity", "_gravity_rows")

    def __init__(self, layout: ContactLayout, nv: int, parent: Optional[np.ndarray]):
        n = 4 + layout.num_rows
        #: per contact: (a point contact?, its frame id, its rows in G, its rows in Jc)
        self.rows = tuple((c.kind == "point", fid, slice(4 + off, 4 + off + c.rows), slice(off, off + c.rows))
                          for c, fid, off in zip(layout.contacts, layout.frame_ids, layout.offsets))
        self.G, self.GM = np.zeros((n, nv)), np.zeros((n, nv))
        self.gamma = np.empty(layout.num_rows)
        self.E = np.zeros((3, layout.num_rows))
        for off in layout.offsets:
            self.E[:, off:off + 3] = np.eye(3)
        self.Jc, self.JcT, self.GM4, self.JcM = self.G[4:], self.G[4:].T, self.GM[:4], self.GM[4:]
        #: whether the compiled kernel takes this layout (with contact rows, in its sizes); its X (l x 4)
        self.kernel = _project is not None and kernel_takes(layout.num_rows, nv) and parent is not None
        self.X = np.zeros((layout.num_rows, 4))
        self._mass, self._force_sum = math.nan, self.E
        self._gravity, self._gravity_rows = None, self.gamma

    def force_sum(self, mass: float) -> np.ndarray:
        """``E / m`` (3 x l, 1/kg), made again only when the mass changes."""
        if mass != self._mass:
            self._mass, self._force_sum = mass, self.E * (1.0 / mass)
        return self._force_sum

    def gravity_rows(self, gravity: np.ndarray) -> np.ndarray:
        """``E^T g`` (l, m/s^2): ``g`` on each contact's linear rows, made again only when ``g`` changes."""
        key = gravity.tolist()
        if key != self._gravity:
            self._gravity, self._gravity_rows = key, self.E.T.dot(gravity)
        return self._gravity_rows


def minverse_fills_jacobians(model: pin.Model) -> bool:
    """Whether ``computeMinverse(q)`` leaves the world joint Jacobians in ``data.J``.

    Pinocchio's world-frame ABA-based ``computeMinverse`` fills them on its way (checked here, once,
    at a random configuration, against ``computeJointJacobians``), which saves one kinematic pass a
    cycle. Where a version does not, the analyzer calls ``computeJointJacobians`` itself.
    """
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    reference, probe = model.createData(), model.createData()
    J = pin.computeJointJacobians(model, reference, q).copy()
    pin.computeMinverse(model, probe, q)
    Jcom = pin.jacobianCenterOfMass(model, reference, False).copy()
    return bool(np.array_equal(probe.J, J) and np.array_equal(pin.jacobianCenterOfMass(model, probe, False), Jcom))


def crba_fills_kinematics(model: pin.Model) -> bool:
    """Whether ``crba(q, WORLD)`` leaves the world joint Jacobians in ``data.J`` and the mass and CoM in
    ``data.mass[0]`` and ``data.com[0]``, as ``computeJointJacobians`` and ``centerOfMass`` give them.

    Pinocchio's world-convention CRBA computes them on its way (checked here, once, at a random
    configuration), which saves a kinematic pass a cycle where the kernel factorises ``M``. Where a
    version does not, the analyzer calls ``computeJointJacobians`` and ``centerOfMass`` itself.
    """
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    reference, probe = model.createData(), model.createData()
    J = pin.computeJointJacobians(model, reference, q).copy()
    com = pin.centerOfMass(model, reference, q, False).copy()
    if WORLD_CONVENTION is None:
        return False
    try:
        pin.crba(model, probe, q, WORLD_CONVENTION)
    except TypeError:  # a version whose crba takes no convention
        return False
    return bool(np.array_equal(probe.J, J) and np.allclose(probe.com[0], com, rtol=1e-12, atol=1e-12)
                and probe.mass[0] == reference.mass[0])


def dof_parents(model: pin.Model) -> Optional[np.ndarray]:
    """Each DoF's parent DoF (nv, int64; -1 at the root): Pinocchio's ``Data.parents_fromRow``, the joint's
    previous DoF, or for its first the last DoF of its parent joint. ``M[i, j]`` is zero unless one of
    ``i``, ``j`` supports the other, the sparsity the kernel's factorisation of ``M`` keeps. None where it
    is not a tree of the nv DoF, each parent before its child (a model with mimic joints, whose rows
    outnumber the DoF): the kernel is not used."""
    parent = np.array(model.createData().parents_fromRow, dtype=np.int64)
    if parent.shape != (model.nv,) or np.any(parent < -1) or np.any(parent >= np.arange(model.nv)):
        return None
    return parent
