"""The contact dynamics of one evaluation: computed once, in one frame convention, for every set built on it.

:class:`ContactDynamics` is what
:meth:`ManipulabilityAnalyzer.compute <comanip_ros.core.ManipulabilityAnalyzer.compute>` computed of the robot
at ``(q, v)`` with its contacts: the ellipsoid is made from it, and the friction set
(:mod:`comanip_ros.feasible.friction`) takes it instead of computing the dynamics again. One convention for
every row: each contact row is world-aligned (Pinocchio's ``LOCAL_WORLD_ALIGNED``, about the contact frame's
origin), its drift the classical acceleration; a surface contact's wrench on these rows is the force and the
moment about the frame origin in world axes.

:class:`ContactFactor` is the factorisation of ``S_cc = Jc M^-1 Jc^T``: Eigen's pivoted LDLT, or, when a
pivot falls below ``rank_tolerance`` times the largest (redundant contacts), the eigenvalue pseudo-inverse
with the same relative tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import eigenpy
import numpy as np
import pinocchio as pin


class ContactFactor:
    """``S_cc`` (l x l, symmetric PSD) factorised: :meth:`solve` gives ``S_cc^+ R``, :attr:`rank` its rank,
    :meth:`null_space` an orthonormal basis of its null space (l x (l - rank), that of ``Jc^T``).

    Pickled as ``S_cc`` and the tolerance (the LDLT object is Eigen's), factorised again when unpickled.
    """

    __slots__ = ("Scc", "rank_tolerance", "rank", "_ldlt", "_kept", "_inverse_eigenvalues", "_null")
    _kept: Optional[np.ndarray]  # with redundant rows: the kept eigenvectors (l x rank) ...
    _inverse_eigenvalues: Optional[np.ndarray]  # ... and their eigenvalues' inverses (rank)
    _null: Optional[np.ndarray]  # the null space's basis (l x (l - rank)), made when first asked for

    def __init__(self, Scc: np.ndarray, rank_tolerance: float):
        self.Scc, self.rank_tolerance = Scc, rank_tolerance
        self._kept = self._inverse_eigenvalues = self._null = None
        n = Scc.shape[0]
        if not n:
            self._ldlt, self.rank, self._null = None, 0, np.zeros((0, 0))
            return
        ldlt = eigenpy.LDLT(Scc)
        pivots = ldlt.vectorD().tolist()
        if min(pivots) > rank_tolerance * max(pivots):  # the common case: on the per-cycle path, kept short
            self._ldlt, self.rank = ldlt, n
            return
        # Redundant rows: eigenvalue pseudo-inverse with the same relative tolerance.
        solver = eigenpy.SelfAdjointEigenSolver(Scc)
        w, V = solver.eigenvalues().copy(), solver.eigenvectors().copy()  # views into the solver: copy
        keep = w > rank_tolerance * max(w[-1], 0.0)
        self._ldlt, self.rank = None, int(keep.sum())
        self._kept, self._inverse_eigenvalues, self._null = V[:, keep], 1.0 / w[keep], V[:, ~keep]

    @classmethod
    def of_full_rank(cls, Scc: np.ndarray, rank_tolerance: float) -> "ContactFactor":
        """The factor of an ``S_cc`` already found of full rank with this tolerance (the cycle kernel's LDLT
        took the same pivots): Eigen's LDLT is made on the first :meth:`solve`, which only the friction
        set calls, instead of on every cycle."""
        factor = cls.__new__(cls)
        factor.Scc, factor.rank_tolerance, factor.rank = Scc, rank_tolerance, Scc.shape[0]
        factor._ldlt = factor._kept = factor._inverse_eigenvalues = factor._null = None
        return factor

    def __reduce__(self):
        return (ContactFactor, (self.Scc, self.rank_tolerance))

    @property
    def redundant(self) -> bool:
        """Whether some rows are redundant (rank below the number of rows)."""
        return self.rank < len(self.Scc)

    def solve(self, R: np.ndarray) -> np.ndarray:
        """``S_cc^+ R`` for ``R`` (l x n or l); with full rank ``S_cc^-1 R``."""
        if self._ldlt is not None:
            return self._ldlt.solve(R)
        if self._kept is None and self.rank:  # of_full_rank's: factorised now
            self._ldlt = eigenpy.LDLT(self.Scc)
            return self._ldlt.solve(R)
        Vk, inverse = self._kept, self._inverse_eigenvalues
        if Vk is None or inverse is None:  # no rows (the two are set together)
            return np.zeros(np.shape(R))
        if np.ndim(R) == 1:
            return Vk @ (inverse * (Vk.T @ R))
        return Vk @ (inverse[:, None] * (Vk.T @ R))

    def null_space(self) -> np.ndarray:
        """An orthonormal basis (l x r) of the null space of ``S_cc``; r = 0 with full rank."""
        if self._null is None:
            self._null = np.zeros((len(self.Scc), 0))
        return self._null


@dataclass(eq=False, slots=True)
class ContactDynamics:
    """The robot's dynamics at one evaluation with its contacts (world frame, base at the origin).

    - ``q``: the configuration evaluated (nq, the base position zero); ``v``: the velocity projected
      onto the contacts (nv, ``v <- P v``); Pinocchio's order.
    - ``Jc``: the stacked contact rows (l x nv), every row world-aligned (``LOCAL_WORLD_ALIGNED``);
      ``gamma``: their drift ``Jcdot v`` (l), the classical acceleration (m/s^2, rad/s^2) at ``v``.
    - :attr:`JcM`: ``Jc M^-1`` (l x nv). The numpy code passes the one it made (``_JcM``); where the
      compiled kernel evaluated (it factorises ``M`` and never forms ``Jc M^-1`` whole) the evaluation
      passes the mass matrix ``_M`` (nv x nv, crba's, symmetric) and it is solved for on first access.
    - ``factor``: ``S_cc = Jc M^-1 Jc^T`` factorised (:class:`ContactFactor`).
    - ``nle``: the bias ``h + g`` at ``(q, v)`` (nv; N, N m); ``mass`` (kg); ``com`` (3, m).
    - ``contacts``: the contacts (:class:`~comanip_ros.core.Contact`), ``offsets`` their first rows.
    - ``actuated``: the actuated DoF (an index array or a slice of the nv columns).
    - ``frame_ids``: the contact frames' ids in ``model`` (the ``pinocchio.Model`` evaluated), from which
      :attr:`placements` (each contact frame's world-from-frame ``pinocchio.SE3``, in the contacts' order)
      and :attr:`rotations` (3 x 3) are computed at ``q`` on first access: only the friction set reads
      them, so the per-cycle evaluation does not pay for them (issue 27: copying them in every
      evaluation made Go2's 10 % slower than before the dynamics were kept).

    Arrays of its own (nothing that computed them refers to them), not to be changed. Pickled with its
    placements computed and without the model.
    """

    q: np.ndarray
    v: np.ndarray
    Jc: np.ndarray
    _JcM: Optional[np.ndarray]
    _M: Optional[np.ndarray]
    gamma: np.ndarray
    factor: ContactFactor
    nle: np.ndarray
    mass: float
    com: np.ndarray
    contacts: tuple
    offsets: tuple
    actuated: object
    frame_ids: tuple = ()
    model: Any = None  # the pinocchio.Model (an untyped library)
    _placements: Optional[tuple] = None

    @property
    def JcM(self) -> np.ndarray:
        """``Jc M^-1`` (l x nv), ``M`` the mass matrix at :attr:`q`."""
        if self._JcM is None:
            assert self._M is not None  # (one of the two is given)
            self._JcM = np.linalg.solve(self._M, self.Jc.T).T.copy()
        return self._JcM

    @property
    def placements(self) -> tuple:
        """Each contact frame's world-from-frame placement (``pinocchio.SE3``), in the contacts' order."""
        if self._placements is None:
            model = self.model
            data = model.createData()  # its own: the analyzer's Data has moved on since
            pin.forwardKinematics(model, data, self.q)
            self._placements = tuple(pin.updateFramePlacement(model, data, fid) for fid in self.frame_ids)
        return self._placements

    @property
    def rotations(self) -> tuple:
        """Each contact frame's world-from-frame rotation (3 x 3), in the contacts' order."""
        return tuple(p.rotation for p in self.placements)

    def __reduce__(self):
        # The placements computed here, the model left behind (what reads it in another process has its own).
        fields = [getattr(self, name) for name in self.__dataclass_fields__]
        fields[-2:] = None, self.placements
        fields[3:5] = self.JcM, None  # Jc M^-1 rather than M: l x nv, not nv x nv
        return (ContactDynamics, tuple(fields))

    @property
    def num_rows(self) -> int:
        """``l``, the number of contact rows."""
        return len(self.gamma)

    def contact_wrench_map(self) -> tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
        """``(Lambda, lambda_0, null)`` of the contact wrenches ``lambda = Lambda tau + lambda_0 (+ null mu)``
        on these rows (``docs: feasible-sets.md``, section 2): ``Lambda = -S_cc^+ Jc M^-1 B`` (l x k),
        ``lambda_0 = S_cc^+ (Jc M^-1 (h + g) - Jcdot v)`` (l; N, N m) and the null space of ``S_cc`` (l x r,
        None when r = 0)."""
        JcM, actuated = self.JcM, self.actuated
        assert isinstance(actuated, (slice, np.ndarray))  # (an index array or a slice)
        Lambda = -self.factor.solve(np.ascontiguousarray(JcM[:, actuated]))
        lambda_0 = self.factor.solve(JcM @ self.nle - self.gamma)
        null = self.factor.null_space()
        return Lambda, lambda_0, (null if null.shape[1] else None)

