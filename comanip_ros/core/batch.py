"""Batched evaluation: the ellipsoids of N samples of one robot, as arrays.

:class:`BatchEvaluator` evaluates configurations and velocities given as ``(N, nq)`` and ``(N, nv)``
arrays with the same equations as :meth:`ManipulabilityAnalyzer.compute
<comanip_ros.core.ManipulabilityAnalyzer.compute>`, in the centroidal form of :mod:`.analyzer` (a
free base in contact, a diagonal weighting): Pinocchio per sample (``computeMinverse``, the contact
frames' Jacobians and the CoM, then ``nonLinearEffects`` at the projected velocity, whose joint
accelerations give the contact drift, with the joints' placements), and the linear algebra stacked over
the block:

- ``S_cc = Jc M^-1 Jc^T`` (N x l x l) and its inverse; ``K = E S_cc^-1 / m``;
- ``v <- P v = v - (Jc M^-1)^T S_cc^-1 Jc v``;
- ``J P M^-1 = -K Jc M^-1``, ``A = (J P M^-1) W^-1 (J P M^-1)^T`` (eq. 13);
- ``cddot_vg = g - (J P M^-1 (h + g) + K Jcdot v)``;
- the 3 x 3 eigen-decompositions (radii, canonical axes: :func:`.ellipsoid.canonical_axes`) and the
  horizontal areas.

Where the cycle's compiled kernel is built, each row's linear algebra is its call instead (the analyzer's
own products, factorisation and rank decision, :meth:`BatchEvaluator._compiled`): one call per row costs
less than numpy's stacked calls per row, and it factorises the mass matrix itself, so a row's mass-matrix
pass is ``crba`` instead of ``computeMinverse``. The results equal the per-sample evaluation's to round-off (the
tests check 1e-12 relative). Rows the
stacked form does not serve are evaluated one by one with the analyzer, the same numbers: a robot
without a free base, the ``joint_accelerations`` weighting, no contacts (flight), and contact rows
close to redundant (a bound of the condition of ``S_cc`` above ``1e6``: the analyzer's pivoted
factorisation then decides the rank). A row with NaN or inf, or a quaternion that cannot be
normalised, is not evaluated: :attr:`BatchResult.valid` is False there and
:attr:`BatchResult.errors` gives the reason; the others are evaluated.

:meth:`BatchEvaluator.evaluate_grouped` takes one contact set per row: the rows are grouped by
contact set, each group evaluated as a block, and the results put back in the rows' order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import ComanipError, ConfigurationError
from .analyzer import (
    WORLD_CONVENTION,
    ManipulabilityAnalyzer,
    crba_fills_kinematics,
    dof_parents,
    minverse_fills_jacobians,
)
from .contacts import ContactLayout, as_contacts
from .ellipsoid import ZERO_EIGENVALUE_RTOL, canonical_axes
from .kernel import kernel as _kernel
from .kernel import takes as kernel_takes

#: A bound of ``cond(S_cc)`` above which a row goes to the analyzer's own pivoted factorisation
#: (whose rank tolerance is ``1e9`` by default): far from it, the stacked inverse is as exact.
CONDITION_BOUND = 1e6

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_POSITION = pin.KinematicLevel.POSITION


@dataclass(eq=False)
class BatchResult:
    """The evaluations of N rows, world frame, in the rows' order (the arrays' first axis).

    - ``matrix`` (N x 3 x 3, (m/s^2)^2): ``A``; ``center`` (N x 3, m/s^2): ``cddot_vg``;
    - ``radii`` (N x 3, m/s^2, descending); ``axes`` (N x 3 x 3, unit columns, right-handed, canonical
      signs); ``volume`` (N, (m/s^2)^3); ``horizontal_area`` (N, (m/s^2)^2);
    - ``com`` (N x 3, m, with the base's position); ``Jtau`` (N x 3 x k, (m/s^2)/(N m));
    - ``constraint_rows``, ``constraint_rank`` (N, ints); ``contact_velocity_residual`` (N, ``|Jc v|``
      of the given velocity);
    - ``valid`` (N, bool): evaluated; ``errors``: ``{row: reason}`` of the rows that were not (their
      numbers are NaN).
    """

    matrix: np.ndarray
    center: np.ndarray
    radii: np.ndarray
    axes: np.ndarray
    volume: np.ndarray
    horizontal_area: np.ndarray
    com: np.ndarray
    Jtau: np.ndarray
    constraint_rows: np.ndarray
    constraint_rank: np.ndarray
    contact_velocity_residual: np.ndarray
    valid: np.ndarray
    errors: dict = field(default_factory=dict)

    @classmethod
    def empty(cls, n: int, k: int) -> "BatchResult":
        """N rows of NaN, none valid (yet)."""
        nan = math.nan
        return cls(np.full((n, 3, 3), nan), np.full((n, 3), nan), np.full((n, 3), nan), np.full((n, 3, 3), nan),
                   np.full(n, nan), np.full(n, nan), np.full((n, 3), nan), np.full((n, 3, k), nan),
                   np.zeros(n, dtype=int), np.zeros(n, dtype=int), np.full(n, nan), np.zeros(n, dtype=bool))

    def __len__(self) -> int:
        return len(self.valid)

    def put(self, rows, other: "BatchResult") -> None:
        """Put ``other``'s rows at ``rows`` (indices into this one), with their errors."""
        for name in _ARRAYS:
            getattr(self, name)[rows] = getattr(other, name)
        index = np.arange(len(self.valid))[rows]
        self.errors.update({int(index[k]): reason for k, reason in other.errors.items()})

    def refuse(self, row: int, reason: str) -> None:
        """Row ``row`` not evaluated, for ``reason``: its numbers NaN."""
        for name in _NUMBERS:
            getattr(self, name)[row] = math.nan
        self.constraint_rows[row] = self.constraint_rank[row] = 0
        self.valid[row] = False
        self.errors[row] = reason

    def put_ellipsoid(self, row: int, e) -> None:
        """Row ``row`` from one :class:`~comanip_ros.core.Ellipsoid` (world frame)."""
        self.matrix[row], self.center[row], self.radii[row], self.axes[row] = e.matrix, e.center, e.radii, e.axes
        self.volume[row], self.horizontal_area[row], self.com[row], self.Jtau[row] = \
            e.volume, e.horizontal_area, e.com, e.Jtau
        self.constraint_rows[row], self.constraint_rank[row] = e.constraint_rows, e.constraint_rank
        self.contact_velocity_residual[row] = e.contact_velocity_residual
        self.valid[row] = True


#: The result's float arrays (NaN where a row is not evaluated), and all its arrays.
_NUMBERS = ("matrix", "center", "radii", "axes", "volume", "horizontal_area", "com", "Jtau",
            "contact_velocity_residual")
_ARRAYS = _NUMBERS + ("constraint_rows", "constraint_rank", "valid")


@dataclass(eq=False)
class _Layout:
    """One contact set's rows, made once: (point?, frame id, rows of Jc) per contact, ``E^T`` and the
    number of ``Jc``'s first columns outside which it is zero."""

    layout: ContactLayout
    rows: tuple
    Et: np.ndarray  # l x 3: E^T, E summing the world-aligned linear force rows
    columns: int  # Jc's columns beyond these are zero: no contact frame is moved by their joints


class BatchEvaluator:
    """Evaluates blocks of samples with ``analyzer``'s robot, contacts and weighting (read at each call).

    It owns a ``pinocchio.Data`` of its own: one evaluator per thread. The rows the stacked form does
    not serve go to ``analyzer.compute`` (see the module's docstring)."""

    def __init__(self, analyzer: ManipulabilityAnalyzer) -> None:
        self.analyzer = analyzer
        robot = analyzer.robot
        self.robot, self.model = robot, robot.model
        self.data = robot.model.createData()
        self._fills_jacobians = minverse_fills_jacobians(robot.model)
        self._crba_fills = crba_fills_kinematics(robot.model)
        self._parent = dof_parents(robot.model)  # (None: not a tree of DoF, the kernel not used)
        self._a_gf = self.data.a_gf  # (a reference into the Data: nonLinearEffects fills it)
        self._layouts: dict[tuple, _Layout] = {}
        self._unit_blocks = _unit_blocks(robot.model)  # None: a joint normalised another way

    # ------------------------------------------------------------------ public
    def evaluate(self, q, v=None, contacts=None) -> BatchResult:
        """Evaluate the rows of ``q`` (N x nq) and ``v`` (N x nv, default zero) with ``contacts`` (default
        the analyzer's): a :class:`BatchResult`.

        :raises ConfigurationError: ``q`` or ``v`` not 2-D with the model's sizes and the same N.
        :raises ContactError: an unknown contact frame.
        """
        q, v = self._arrays(q, v)
        contacts = self.analyzer.contacts if contacts is None else as_contacts(contacts)
        return self._block(q, v, contacts)

    def evaluate_grouped(self, q, v, contacts: Sequence) -> BatchResult:
        """Rows with a contact set each (``contacts[i]`` for row ``i``, any form ``compute`` takes): the
        rows grouped by contact set, each group evaluated as one block, the results in the rows' order."""
        q, v = self._arrays(q, v)
        if len(contacts) != len(q):
            raise ConfigurationError(f"contacts: one contact set per row, got {len(contacts)} for {len(q)} rows")
        groups: dict[tuple, list] = {}
        by_object: dict[int, tuple] = {}
        for i, c in enumerate(contacts):
            key = by_object.get(id(c))
            if key is None:
                key = by_object[id(c)] = as_contacts(c)
            groups.setdefault(key, []).append(i)
        if len(groups) == 1:
            return self._block(q, v, next(iter(groups)))
        result = BatchResult.empty(len(q), self.robot.num_actuated)
        for key, rows in groups.items():
            index = np.array(rows)
            result.put(index, self._block(q[index], v[index], key))
        return result

    # ------------------------------------------------------------------ the stacked form
    def _block(self, q: np.ndarray, v: np.ndarray, contacts: tuple) -> BatchResult:
        analyzer, robot = self.analyzer, self.robot
        n = len(q)
        result = BatchResult.empty(n, robot.num_actuated)
        if not n:
            return result
        layout = self._layout(contacts)
        q, ok = self._checked(q, v, result)
        stacked = robot.floating_base and layout.layout.num_rows > 0 and analyzer.weighting.is_diagonal
        if not stacked:
            for i in np.flatnonzero(ok).tolist():
                self._one(result, i, q[i], v[i], contacts)
            return result
        rows = np.flatnonzero(ok)
        if len(rows) < n:
            q, v = q[rows], v[rows]
        stack = self._compiled if kernel_takes(layout.layout.num_rows, robot.nv) and self._parent is not None \
            else self._stacked
        done, slow = stack(q, v, layout)
        done.valid[slow] = False  # (until the analyzer evaluates them)
        result.put(rows, done)
        for j in slow:
            self._one(result, int(rows[j]), q[j], v[j], contacts)
        return result

    def _stacked(self, q: np.ndarray, v: np.ndarray, layout: _Layout) -> tuple[BatchResult, list]:
        """The centroidal form over the block (all rows valid): the result, and the rows left to the analyzer."""
        robot, model, data = self.robot, self.model, self.data
        n, nv, lc = len(q), robot.nv, layout.layout.num_rows
        winv, base, qe = self._at_origin(q)
        m = layout.columns  # Jc is zero beyond its first m columns (the contacts' supporting joints)
        MinvRows, Jc, com = np.empty((n, m, nv)), np.zeros((n, lc, m)), np.empty((n, 3))
        computeMinverse, computeJointJacobians = pin.computeMinverse, pin.computeJointJacobians
        getFrameJacobian, centerOfMass = pin.getFrameJacobian, pin.centerOfMass
        fills = self._fills_jacobians
        for i in range(n):
            qi = qe[i]
            if not fills:
                computeJointJacobians(model, data, qi)
            MinvRows[i] = computeMinverse(model, data, qi)[:m]
            Ji = Jc[i]
            for point, fid, r in layout.rows:
                J = getFrameJacobian(model, data, fid, _LWA)
                Ji[r] = J[:3, :m] if point else J[:, :m]
            com[i] = centerOfMass(model, data, _POSITION, False)
        mass = data.mass[0]  # (kg, as the analyzer reads it: the model's now)
        JcM = Jc @ MinvRows  # (n, l, nv): Jc M^-1
        S = JcM[:, :, :m] @ Jc.transpose(0, 2, 1)
        Sinv, slow = _inverses(S)
        Jcv = np.einsum("nlv,nv->nl", Jc, v[:, :m])
        Pv = v - np.einsum("nlv,nl->nv", JcM, np.einsum("nij,nj->ni", Sinv, Jcv))
        K = (Sinv @ (layout.Et * (1.0 / mass))).transpose(0, 2, 1)  # (n, 3, l): E S_cc^-1 / m (S_cc^-1 symmetric)
        JPM = -(K @ JcM)  # (n, 3, nv)
        A = (JPM * winv) @ JPM.transpose(0, 2, 1)
        if slow:  # (their numbers are the analyzer's; a singular M's, a DoF moving no mass, are not even finite)
            A[slow] = 0.0
        gravity, nle, gamma = self._drifts(qe, Pv, layout)
        center = gravity - (np.einsum("nij,nj->ni", JPM, nle) + np.einsum("nij,nj->ni", K, gamma))
        radii, axes, volume = principal_axes_stacked(A)
        result = BatchResult(
            matrix=A, center=center, radii=radii, axes=axes, volume=volume, horizontal_area=horizontal_areas(A),
            com=com + base, Jtau=JPM[:, :, robot.actuated_dofs], constraint_rows=np.full(n, lc),
            constraint_rank=np.full(n, lc), contact_velocity_residual=np.sqrt(np.einsum("nl,nl->n", Jcv, Jcv)),
            valid=np.ones(n, dtype=bool))
        return result, slow

    def _compiled(self, q: np.ndarray, v: np.ndarray, layout: _Layout) -> tuple[BatchResult, list]:
        """:meth:`_stacked` with the cycle's compiled kernel per row (the analyzer's products, pivoted
        factorisation and rank decision, A and its shape, in one call) instead of numpy's stacked linear
        algebra: the rows it finds redundant are left to the analyzer."""
        assert _kernel is not None
        analyzer, robot, model, data = self.analyzer, self.robot, self.model, self.data
        n, nv, lc = len(q), robot.nv, layout.layout.num_rows
        winv, base, qe = self._at_origin(q)
        v = np.ascontiguousarray(v)
        G, GM = np.zeros((4 + lc, nv)), np.empty((4 + lc, nv))  # G's rows 1..3 stay zero: the centroidal form
        SGc, X, vJPM = np.empty((n, 4 + lc, lc)), np.empty((n, lc, 4)), np.empty((n, 4, nv))
        A, shape, com = np.empty((n, 3, 3)), np.empty((n, 14)), np.empty((n, 3))
        crba, computeJointJacobians, world = pin.crba, pin.computeJointJacobians, WORLD_CONVENTION
        getFrameJacobian, centerOfMass, project = pin.getFrameJacobian, pin.centerOfMass, _kernel.project
        fills, tolerance, parent, F = self._crba_fills, analyzer.rank_tolerance, self._parent, np.empty((nv, nv))
        rows = tuple((point, fid, slice(4 + r.start, 4 + r.stop)) for point, fid, r in layout.rows)
        Sjc: Optional[np.ndarray] = None
        nle, gamma = np.zeros((n, nv)), np.zeros((n, lc))
        drift_row = self._drift_row
        slow = []
        for i in range(n):  # each row's passes back to back, as the analyzer's (its placements stay the row's)
            qi = qe[i]
            if fills:  # (crba in the world convention leaves the joint Jacobians, the mass and the CoM)
                M = crba(model, data, qi, world)
                com[i] = data.com[0]
            else:
                computeJointJacobians(model, data, qi)
                M = crba(model, data, qi)
                com[i] = centerOfMass(model, data, _POSITION, False)
            for point, fid, r in rows:
                J = getFrameJacobian(model, data, fid, _LWA)
                G[r] = J[:3] if point else J
            if Sjc is None:  # E / m, the mass read as the analyzer reads it (the model's now)
                Sjc = np.ascontiguousarray(layout.Et.T) * (1.0 / data.mass[0])
            if project(lc, nv, 1, G, M, parent, v[i], Sjc, winv, tolerance, ZERO_EIGENVALUE_RTOL, F, GM, SGc[i],
                       X[i], vJPM[i], A[i], shape[i]) != lc:
                slow.append(i)  # redundant rows or a singular M: the analyzer's numbers
            else:
                nle[i] = drift_row(qi, vJPM[i, 0], gamma[i], layout.rows)
        gravity = self._gravity_added(gamma, layout)
        JPM = vJPM[:, 1:]
        center = gravity - (np.einsum("nij,nj->ni", JPM, nle) + np.einsum("nli,nl->ni", X[:, :, 1:], gamma))
        Jcv = SGc[:, 0]
        result = BatchResult(
            matrix=A, center=center, radii=shape[:, :3], axes=shape[:, 3:12].reshape(n, 3, 3), volume=shape[:, 12],
            horizontal_area=shape[:, 13], com=com + base, Jtau=JPM[:, :, robot.actuated_dofs],
            constraint_rows=np.full(n, lc), constraint_rank=np.full(n, lc),
            contact_velocity_residual=np.sqrt(np.einsum("nl,nl->n", Jcv, Jcv)), valid=np.ones(n, dtype=bool))
        return result, slow

    def _at_origin(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(W^-1, base, qe)``: the analyzer's weighting as compute() takes it (its W^-1 on the actuated DoF,
        zero elsewhere; nv), the rows' base positions (N x 3) and the rows with the base at the origin, as
        compute() evaluates them."""
        robot = self.robot
        winv = np.zeros(robot.nv)
        winv[robot.actuated_dofs] = self.analyzer.weighting.inverse_diagonal(robot)
        qe = q.copy()
        qe[:, :3] = 0.0
        return winv, q[:, :3].copy(), qe

    def _drifts(self, qe: np.ndarray, Pv: np.ndarray, layout: _Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(g, h + g, Jcdot v)`` of every row at its projected velocity (:meth:`_drift_row` per row)."""
        n = len(qe)
        nle, gamma = np.empty((n, self.robot.nv)), np.empty((n, layout.layout.num_rows))
        model, data, placements, drift_row = self.model, self.data, pin.forwardKinematics, self._drift_row
        for i in range(n):
            qi = qe[i]
            # the joints' placements again (this sample's: the first loop's were of the block's last): a
            # zero-order pass, a third of the other's
            placements(model, data, qi)
            nle[i] = drift_row(qi, Pv[i], gamma[i], layout.rows)
        return self._gravity_added(gamma, layout), nle, gamma

    def _drift_row(self, qi: np.ndarray, vi: np.ndarray, gi: np.ndarray, rows: tuple) -> np.ndarray:
        """``h + g`` at ``(qi, vi)`` (``nonLinearEffects``), and into ``gi`` the contact drifts less gravity
        (:meth:`_gravity_added` adds it back), read from its joint accelerations as the analyzer reads them:
        no second-order pass over the tree at ``v``. The Data's placements must be those of ``qi``."""
        model, data = self.model, self.data
        nle = pin.nonLinearEffects(model, data, qi, vi)
        data.a = self._a_gf  # the accelerations at zero qddot less gravity's share
        for point, fid, r in rows:
            a = pin.getFrameClassicalAcceleration(model, data, fid, _LWA)
            gi[r] = a.linear if point else a.vector
        return nle

    def _gravity_added(self, gamma: np.ndarray, layout: _Layout) -> np.ndarray:
        """``g``, added back to the drifts ``gamma`` (N x l) in place: ``E^T g`` on each contact's linear rows."""
        gravity = np.asarray(self.model.gravity.linear, dtype=float)
        gamma += layout.Et.dot(gravity)
        return gravity

    # ------------------------------------------------------------------ helpers
    def _one(self, result: BatchResult, row: int, q: np.ndarray, v: np.ndarray, contacts: tuple) -> None:
        try:
            result.put_ellipsoid(row, self.analyzer.compute(q, v, contacts))
        except ComanipError as exc:
            result.refuse(row, str(exc))

    def _layout(self, contacts: tuple) -> _Layout:
        found = self._layouts.get(contacts)
        if found is None:
            layout = ContactLayout.resolve(self.robot, contacts)
            rows = tuple((c.kind == "point", fid, slice(off, off + c.rows))
                         for c, fid, off in zip(layout.contacts, layout.frame_ids, layout.offsets))
            Et = np.zeros((layout.num_rows, 3))
            for off in layout.offsets:
                Et[off:off + 3] = np.eye(3)
            if len(self._layouts) > 256:  # bounded: contact sets come from a small configured list
                self._layouts.clear()
            found = self._layouts[contacts] = _Layout(layout, rows, Et,
                                                      _support_columns(self.model, layout.frame_ids))
        return found

    def _arrays(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        robot = self.robot
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != robot.nq:
            raise ConfigurationError(f"q must be an (N, {robot.nq}) array, got shape {q.shape}")
        v = np.zeros((len(q), robot.nv)) if v is None else np.asarray(v, dtype=float)
        if v.shape != (len(q), robot.nv):
            raise ConfigurationError(f"v must be an ({len(q)}, {robot.nv}) array, got shape {v.shape}")
        return q, v

    def _checked(self, q: np.ndarray, v: np.ndarray, result: BatchResult) -> tuple[np.ndarray, np.ndarray]:
        """``q`` with its unit quaternions and (cos, sin) pairs normalised (a copy where one was not), and
        the rows that are valid; the others' reasons in ``result.errors`` (``check_configuration``'s)."""
        robot = self.robot
        ok = np.isfinite(q).all(axis=1) & np.isfinite(v).all(axis=1)
        if robot.needs_normalization:
            blocks = self._unit_blocks
            if blocks is None:
                unit = np.zeros(len(q), dtype=bool)
            else:  # strictly normalised already (|norm^2 - 1| <= 1e-12), as check_configuration would leave it
                unit = np.ones(len(q), dtype=bool)
                for start, size in blocks:
                    norm2 = np.einsum("ij,ij->i", q[:, start:start + size], q[:, start:start + size])
                    unit &= np.abs(norm2 - 1.0) <= 1e-12
            redo = np.flatnonzero(ok & ~unit).tolist()
        else:
            redo = []
        bad = np.flatnonzero(~ok).tolist()
        if redo:
            q = q.copy()
        for i in redo + bad:
            try:
                q[i] = robot.check_configuration(q[i], v[i])[0]
                ok[i] = True
            except ConfigurationError as exc:
                ok[i] = False
                result.errors[i] = str(exc)
        return q, ok


def _support_columns(model: Any, frame_ids: Sequence[int]) -> int:
    """The number of first columns of the frames' Jacobians outside which they are zero: one past the last
    velocity index of the joints supporting any of the frames (their kinematic chains to the root)."""
    last = 0
    for fid in frame_ids:
        for jid in model.supports[model.frames[fid].parentJoint]:
            joint = model.joints[jid]
            if joint.nv:
                last = max(last, joint.idx_v + joint.nv)
    return last


def _unit_blocks(model: Any) -> Optional[list]:
    """The ``(start, size)`` of every unit-norm block of ``q`` (quaternions, (cos, sin) pairs), or None when
    a joint keeps its configuration another way (the rows are then checked one by one)."""
    blocks = []
    for joint in list(model.joints)[1:]:
        kind, start = joint.shortname(), joint.idx_q
        if kind == "JointModelFreeFlyer":
            blocks.append((start + 3, 4))
        elif kind == "JointModelSpherical":
            blocks.append((start, 4))
        elif kind.startswith("JointModelRUB"):  # revolute unbounded: (cos, sin)
            blocks.append((start, 2))
        elif kind == "JointModelPlanar":
            blocks.append((start + 2, 2))
        elif joint.nq != joint.nv:
            return None
    return blocks


def _inverses(S: np.ndarray) -> tuple[np.ndarray, list]:
    """``S^-1`` of a stack of symmetric positive (semi)definite matrices, and the rows whose condition is
    not bounded by :data:`CONDITION_BOUND` (``|S|_F |S^-1|_F``, at least ``cond_2``): left to the analyzer."""
    try:
        Sinv = np.linalg.inv(S)
    except np.linalg.LinAlgError:  # an exactly singular row: one by one
        Sinv = np.zeros_like(S)
        for i, Si in enumerate(S):
            try:
                Sinv[i] = np.linalg.inv(Si)
            except np.linalg.LinAlgError:
                Sinv[i] = math.inf
    with np.errstate(invalid="ignore", over="ignore"):
        bound = np.sqrt(np.einsum("nij,nij->n", S, S) * np.einsum("nij,nij->n", Sinv, Sinv))
    slow = np.flatnonzero(~(bound <= CONDITION_BOUND)).tolist()
    if slow:
        Sinv[slow] = 0.0  # (their numbers are the analyzer's)
    return Sinv, slow


def principal_axes_stacked(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`~.ellipsoid.principal_axes` of a stack of 3 x 3 PSD matrices (N x 3 x 3): radii (N x 3,
    descending), canonical axes (N x 3 x 3) and volumes (N)."""
    w, V = np.linalg.eigh(A)  # ascending
    floor = np.maximum(ZERO_EIGENVALUE_RTOL * w[:, 2], 0.0)[:, None]
    radii = np.where(w > floor, np.sqrt(np.maximum(w, 0.0)), 0.0)[:, ::-1]
    axes = canonical_axes(V[:, :, ::-1])
    return np.ascontiguousarray(radii), axes, 4.0 / 3.0 * math.pi * radii.prod(axis=1)


def horizontal_areas(A: np.ndarray) -> np.ndarray:
    """:func:`~.ellipsoid.horizontal_area` of a stack of world-frame matrices (N x 3 x 3): ``pi sqrt(det A_xy)``,
    zero where the minor eigenvalue of ``A_xy`` is round-off of the major one."""
    a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 1, 1]
    mean, spread = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    major, minor = np.maximum(mean + spread, 0.0), np.maximum(mean - spread, 0.0)
    area = math.pi * np.sqrt(np.maximum(a * c - b * b, 0.0))
    return np.where(minor <= ZERO_EIGENVALUE_RTOL * major, 0.0, area)


__all__ = ["BatchEvaluator", "BatchResult", "CONDITION_BOUND", "horizontal_areas", "principal_axes_stacked"]
