"""The friction set's linear programme: HiGHS (``highspy``) with one model kept between LPs, or
``scipy.optimize.linprog`` without it (the same answers, about twenty times slower).

:class:`LinearProgram` is ``max c . x`` over the scaled torques and the free wrench coordinates
(``x = (s, mu)``), with the contact rows ``A x <= b`` and, for the level cut, one equality row; its owner
(a :class:`~comanip_ros.feasible.friction.FrictionSet`: ``lp_count``, ``center`` and its
:class:`Workspace`) counts the LPs. :mod:`.friction` makes it, :mod:`.refinement` asks it for support
points: both import this module, which imports neither.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from scipy.optimize import linprog

try:  # HiGHS's own bindings: one model kept between LPs (see the module docstring)
    import highspy
except ImportError:  # scipy's HiGHS, a new model each LP: the same answers, about 20 times slower
    highspy = None  # type: ignore[assignment]  # (the module or None: mypy types the name as the module)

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


class Workspace:
    """A HiGHS instance shared by the friction sets of one solver (one thread), and the basis the last of
    them started from: consecutive sets of the same shape (the same contacts, a nearby state) start
    their first LPs from it instead of from scratch."""

    def __init__(self) -> None:
        self._highs = None
        self.owner = None  # the LinearProgram whose model is loaded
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


class LinearProgram:
    """``max c . x`` over ``x = (s, mu)``: ``s`` in ``[-1, 1]^k``, ``mu`` free, ``A x <= b``, and, for the level
    cut, ``P_z x = -center_z`` (the last row, free until switched on). Its HiGHS model is kept between
    solves; only the objective (and the level row's bounds) change."""

    def __init__(self, A, b, keep, weights, constant, constant_violation, P, k, r, owner):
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

    @property
    def level(self) -> bool:
        """Whether the level row ``cddot_z = 0`` is switched on (:meth:`set_level`)."""
        return self._level

    def _model(self):
        """The workspace's HiGHS instance with this programme loaded (again, if another one was since)."""
        workspace = self.owner.workspace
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
        workspace = self.owner.workspace
        return workspace.start_bases.get(name) if workspace.shape == self._shape else None

    def keep_start_basis(self, name: str) -> None:
        if not self._highspy:
            return
        workspace = self.owner.workspace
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
        free = np.array(None, dtype=object)  # linprog's "no bound" (None, as numpy 1.x's stubs take it)
        bounds = np.column_stack((np.where(np.isinf(self._lower), free, self._lower),
                                  np.where(np.isinf(self._upper), free, self._upper)))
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
        workspace = self.owner.workspace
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
