"""The CoM dynamic manipulability ellipsoid and its horizontal projection (eqs. 12-16).

The set of CoM accelerations reachable with ``tau^T W tau <= 1`` is
``(cddot - c)^T A^-1 (cddot - c) <= 1`` with ``A = Jtau W^-1 Jtau^T`` (3x3, (m/s^2)^2) and centre
``c = cddot_vg`` (m/s^2). Radii (m/s^2) are the square roots of the eigenvalues of ``A``, axes its
unit eigenvectors. The balance measure is the shadow on the horizontal plane: the ellipse of matrix
``A_xy`` (top-left 2x2 block of ``A`` in the world frame), area ``pi sqrt(det A_xy)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, TypeVar, cast

import eigenpy
import numpy as np

from ..exceptions import ConfigurationError

#: Eigenvalues of A below this fraction of the largest are round-off: reported as zero radii.
ZERO_EIGENVALUE_RTOL = 1e-12


@dataclass(eq=False, slots=True)
class HorizontalProjection:
    """The ellipse the ellipsoid casts on the world's horizontal plane.

    - ``matrix``: ``A_xy`` (2x2, (m/s^2)^2), world x and y.
    - ``semi_axes``: its semi-axes ``(semi_major, semi_minor)``, descending (m/s^2).
    - ``angle``: direction of the major semi-axis from world x towards y (rad, in (-pi/2, pi/2]).
    - ``area``: ``pi sqrt(det A_xy)`` ((m/s^2)^2); zero when the ellipse is degenerate.
    """

    xx: float
    xy: float
    yy: float
    semi_major: float
    semi_minor: float
    angle: float
    area: float

    @classmethod
    def from_matrix(cls, A) -> "HorizontalProjection":
        """Closed-form 2x2 symmetric eigen-decomposition of the top-left block of ``A``."""
        (a, b, _), (_, c, _) = A[:2].tolist()
        major, minor, area = _xy_eigenvalues_and_area(a, b, c)
        angle = 0.5 * math.atan2(2.0 * b, a - c)
        if angle <= -0.5 * math.pi:
            angle += math.pi
        return cls(a, b, c, math.sqrt(major), math.sqrt(minor), angle, area)

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.xx, self.xy], [self.xy, self.yy]])

    @property
    def semi_axes(self) -> np.ndarray:
        return np.array([self.semi_major, self.semi_minor])


def _xy_eigenvalues_and_area(a: float, b: float, c: float) -> tuple[float, float, float]:
    """Eigenvalues (major, minor) of ``[[a, b], [b, c]]`` and the area ``pi sqrt(det)``; a minor
    eigenvalue at round-off level of the major one counts as zero (a degenerate ellipse, area 0)."""
    mean, spread = 0.5 * (a + c), math.hypot(0.5 * (a - c), b)
    major = max(mean + spread, 0.0)
    minor = max(mean - spread, 0.0)
    if minor <= ZERO_EIGENVALUE_RTOL * major:
        return major, 0.0, 0.0
    return major, minor, math.pi * math.sqrt(max(a * c - b * b, 0.0))


def horizontal_area(A) -> float:
    """Area of the horizontal projection of the ellipsoid of world-frame matrix ``A``, (m/s^2)^2."""
    return _xy_eigenvalues_and_area(A.item(0, 0), A.item(0, 1), A.item(1, 1))[2]


#: An :class:`Ellipsoid` or a subclass's result (``feasible.Evaluation``): what ``in_frame`` and ``world`` keep.
_Result = TypeVar("_Result", bound="Ellipsoid")


@dataclass(eq=False, slots=True)
class Ellipsoid:
    """One evaluation of the CoM dynamic manipulability ellipsoid, world frame.

    - ``matrix``: ``A = Jtau W^-1 Jtau^T`` (3x3, (m/s^2)^2).
    - ``center``: ``cddot_vg`` (m/s^2), the CoM acceleration at zero torque (gravity, velocity).
    - ``radii``: descending (m/s^2); zero along directions the torques cannot accelerate.
    - ``axes``: unit principal axes as columns matching ``radii``, right-handed (det = +1).
    - ``volume``: ``4/3 pi r1 r2 r3`` ((m/s^2)^3).
    - ``Jtau``: the 3 x k map from actuated torques to CoM acceleration, (m/s^2)/(N m).
    - ``horizontal_area``: area of the horizontal projection, (m/s^2)^2: the balance measure;
      :attr:`horizontal` gives the whole :class:`HorizontalProjection` (built on first access).
    - ``com``: CoM position (m); ``q``: the (normalised) configuration it was evaluated at, whose
      free-flyer quaternion gives :attr:`base_rotation`.
    - ``constraint_rank``: rank of the stacked contact rows used (``Jc M^-1 Jc^T``); fewer than
      ``constraint_rows`` means redundant contacts.
    - ``contact_velocity``: ``Jc v`` of the given velocity before it was projected (m/s, rad/s);
      :attr:`contact_velocity_residual` is its norm.
    - ``effort_limits``: the model's effort limits at the evaluation (read-only), for the exact sets.
    - ``dynamics``: the :class:`~comanip_ros.core.dynamics.ContactDynamics` it was computed from.

    The exact sets (the torque-limit zonotope, the friction set) are built on it above the core, in
    :mod:`comanip_ros.feasible`: a caller asks for the one it wants there, and the package's top-level
    analyzer returns a :class:`~comanip_ros.feasible.evaluation.Evaluation`, this with ``feasible`` and
    ``friction``.
    """

    matrix: np.ndarray
    center: np.ndarray
    radii: np.ndarray
    axes: np.ndarray
    volume: float
    Jtau: np.ndarray
    horizontal_area: float
    com: np.ndarray
    q: np.ndarray
    floating_base: bool
    contacts: tuple
    weighting: str
    constraint_rows: int
    constraint_rank: int
    contact_velocity: np.ndarray
    world_matrix: np.ndarray  # A in the world frame, where the horizontal plane is defined
    _horizontal: Optional[HorizontalProjection] = None
    effort_limits: Optional[np.ndarray] = None  # the model's effort limits at compute() (read-only)
    v: Optional[np.ndarray] = None  # the velocity given, before its projection onto the contacts (a copy)
    dynamics: object = None  # the ContactDynamics it was computed from (core.dynamics), world frame
    _world: Optional["Ellipsoid"] = None  # the world-frame result this one was expressed from (in_frame)

    @property
    def world(self: _Result) -> _Result:
        """The world-frame result this one was expressed from (:meth:`in_frame`), or this one."""
        return cast(_Result, self._world or self)  # in_frame keeps the type: the world result is one too

    @property
    def contact_velocity_residual(self) -> float:
        """``|Jc v|`` of the measured velocity: how far it violated the contacts before projection."""
        return float(math.sqrt(self.contact_velocity @ self.contact_velocity))

    @property
    def horizontal(self) -> HorizontalProjection:
        """The horizontal projection: matrix, semi-axes, orientation and area (world frame)."""
        if self._horizontal is None:
            self._horizontal = HorizontalProjection.from_matrix(self.world_matrix)
        return self._horizontal

    @property
    def base_rotation(self) -> np.ndarray:
        """World-from-base rotation (3x3) of the evaluated configuration; identity for a fixed base."""
        if not self.floating_base:
            return np.eye(3)
        x, y, z, w = self.q[3:7].tolist()
        return eigenpy.Quaternion(w, x, y, z).toRotationMatrix()

    def contains(self, cddot: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether the CoM acceleration ``cddot`` lies in the ellipsoid (pseudo-inverse on a
        degenerate one; a point off its span is outside)."""
        d = _real_vector(cddot, "cddot", len(self.center)) - self.center
        return ellipsoid_norm(self.matrix, d) <= 1.0 + tol

    def in_frame(self: _Result, rotation: np.ndarray) -> _Result:
        """The same ellipsoid with its vectors expressed in another frame.

        ``rotation`` is world-from-frame (for the base frame, ``base_rotation``): the matrix becomes
        ``R^T A R``; radii, volume and the horizontal projection (a world-frame notion) are unchanged.
        """
        R = _rotation(rotation)
        Rt = R.T
        return type(self)(
            matrix=Rt @ self.matrix @ R,
            center=Rt @ self.center,
            radii=self.radii,
            axes=Rt @ self.axes,
            volume=self.volume,
            Jtau=Rt @ self.Jtau,
            horizontal_area=self.horizontal_area,
            com=Rt @ self.com,
            q=self.q,
            floating_base=self.floating_base,
            contacts=self.contacts,
            weighting=self.weighting,
            constraint_rows=self.constraint_rows,
            constraint_rank=self.constraint_rank,
            contact_velocity=self.contact_velocity,
            world_matrix=self.world_matrix,
            _horizontal=self._horizontal,
            effort_limits=self.effort_limits,
            v=self.v,
            dynamics=self.dynamics,
            _world=self._world or self,
        )


def _real_vector(value, name: str, size: int) -> np.ndarray:
    x = np.asarray(value)
    if x.dtype.kind not in "fiu" or x.shape != (size,) or not np.isfinite(x).all():
        raise ConfigurationError(f"{name} must be {size} finite real numbers, got {value!r}")
    return x.astype(float)


def _rotation(value) -> np.ndarray:
    """A rotation matrix: real, finite, 3 x 3, orthonormal with determinant +1 (to 1e-6)."""
    R = np.asarray(value)
    if R.dtype.kind not in "fiu" or R.shape != (3, 3) or not np.isfinite(R).all():
        raise ConfigurationError(f"rotation must be a real 3 x 3 matrix, got {value!r}")
    R = R.astype(float)
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise ConfigurationError("rotation must be orthonormal with determinant +1 (a rotation matrix)")
    return R


def ellipsoid_norm(A: np.ndarray, d: np.ndarray, rtol: float = 1e-10) -> float:
    """``sqrt(d^T A^+ d)``: the ellipsoid's norm of an offset ``d``; inf if ``d`` leaves its span."""
    w, V = np.linalg.eigh(A)
    keep = w > rtol * max(float(w[-1]), 0.0)
    coords = V.T @ d
    off_span = coords[~keep]
    if off_span.size and np.linalg.norm(off_span) > 1e-9 * max(float(np.linalg.norm(d)), 1e-300):
        return math.inf
    return float(math.sqrt(np.sum(coords[keep] ** 2 / w[keep])))


def principal_axes(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Radii (descending, m/s^2), right-handed unit axes (columns) and volume of a 3x3 PSD ``A``.

    An eigenvector's sign is arbitrary, and solvers differ in it. The axes are made canonical, so
    that the same ``A`` gives the same axes from any solver (the batch evaluation's LAPACK and this
    one's Eigen) and a slowly changing ``A`` gives axes that do not flip between cycles: each axis has
    its largest-magnitude component positive (the first of equal ones), except the last (smallest
    radius), which then takes the sign that makes the frame right-handed (:func:`canonical_axes`).
    """
    solver = eigenpy.SelfAdjointEigenSolver(A)
    w3, w2, w1 = solver.eigenvalues().tolist()  # ascending
    floor = max(ZERO_EIGENVALUE_RTOL * w1, 0.0)
    r1 = math.sqrt(w1) if w1 > floor else 0.0
    r2 = math.sqrt(w2) if w2 > floor else 0.0
    r3 = math.sqrt(w3) if w3 > floor else 0.0
    # (a view into the solver's storage, read while the solver lives; columns ascending)
    (a3, a2, a1), (b3, b2, b1), (c3, c2, c1) = solver.eigenvectors().tolist()
    # canonical_axes for one frame, in scalars (numpy's calls on 3-vectors cost more than the rest)
    if _largest_negative(a1, b1, c1):
        a1, b1, c1 = -a1, -b1, -c1
    if _largest_negative(a2, b2, c2):
        a2, b2, c2 = -a2, -b2, -c2
    if (b1 * c2 - c1 * b2) * a3 + (c1 * a2 - a1 * c2) * b3 + (a1 * b2 - b1 * a2) * c3 < 0.0:
        a3, b3, c3 = -a3, -b3, -c3
    axes = np.array((a1, a2, a3, b1, b2, b3, c1, c2, c3)).reshape(3, 3)  # (flat: faster than nested)
    return np.array((r1, r2, r3)), axes, 4.0 / 3.0 * math.pi * r1 * r2 * r3


def _largest_negative(a: float, b: float, c: float) -> bool:
    """Whether the largest-magnitude of ``(a, b, c)`` (the first of equal ones) is negative."""
    if abs(a) >= abs(b):
        return a < 0.0 if abs(a) >= abs(c) else c < 0.0
    return b < 0.0 if abs(b) >= abs(c) else c < 0.0


def canonical_axes(V: np.ndarray) -> np.ndarray:
    """Orthonormal frames ``V`` (n x 3 x 3, axes as columns) with canonical signs, a new array: the
    first two axes' largest-magnitude component positive (the first of equal ones), the third axis
    ``V1 x V2`` (det = +1). Equal for any two solvers' eigenvectors of distinct eigenvalues."""
    V = np.array(V, dtype=float)  # (a copy: the caller's may be a solver's storage)
    n = V.shape[0]
    rows = np.arange(n)
    for j in (0, 1):
        column = V[:, :, j]
        top = np.abs(column).argmax(axis=1)
        column *= np.where(column[rows, top] < 0.0, -1.0, 1.0)[:, None]
    third = np.cross(V[:, :, 0], V[:, :, 1])
    V[:, :, 2] *= np.where(np.einsum("ij,ij->i", third, V[:, :, 2]) < 0.0, -1.0, 1.0)[:, None]
    return V
