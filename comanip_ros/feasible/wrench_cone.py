"""What a unilateral contact with friction allows of its contact wrench: linear inequalities ``C lambda <= d``.

``lambda`` is the wrench the ground exerts on the robot through one contact, in the rows' frames of the
constrained dynamics (``docs: feasible-sets.md``, section 2):

- a **point** contact: the force ``f`` (3, N) at the frame origin in world-aligned axes;
- a **surface** contact: ``(f, tau)`` (6: N, N m), force and moment about the frame origin in the
  frame's own axes (Pinocchio's LOCAL). The sole is a rectangle in the plane through its centre ``p``
  (``sole_offset``, m, in the frame) normal to the frame's z, half-length ``X`` along the frame's x and
  half-width ``Y`` along its y.

**Point contacts**: with the unit normal ``n`` and tangents ``t1, t2`` (a right-handed frame
``(t1, t2, n)``), the force must satisfy ``f . n >= f_min`` and lie in the friction pyramid inscribed in
the Coulomb cone ``|f_t| <= mu f . n``: with ``N`` faces (``faces``), the rows
``cos(a_k) f . t1 + sin(a_k) f . t2 <= mu cos(pi / N) f . n``, ``a_k = 2 pi k / N``. ``N = 4`` (the default) is
the inner linearised pyramid ``|f . t1| <= mu / sqrt 2 f . n``, ``|f . t2| <= mu / sqrt 2 f . n``; larger
``N`` approach the cone from inside (every force the rows allow is in the Coulomb cone).

**Surface contacts**: the contact wrench cone of a rectangular sole in closed form (S. Caron, Q.-C. Pham,
Y. Nakamura, "Stability of surface contacts for humanoid robots: closed-form formulae of the contact
wrench cone for rectangular support areas", ICRA 2015). A wrench ``(f, tau)`` at the sole centre, in sole
axes, is the resultant of four forces at the corners ``(+-X, +-Y)``, each in the pyramid
``|f_x| <= m f_z``, ``|f_y| <= m f_z``, if and only if (16 rows)

- ``|f_x| <= m f_z``, ``|f_y| <= m f_z`` (friction on the resultant);
- ``|tau_x| <= Y f_z``, ``|tau_y| <= X f_z`` (centre of pressure in the rectangle);
- ``tau_min <= tau_z <= tau_max`` (yaw), with
  ``tau_min = -m (X + Y) f_z + |Y f_x - m tau_x| + |X f_y - m tau_y|`` and
  ``tau_max = +m (X + Y) f_z - |Y f_x + m tau_x| - |X f_y + m tau_y|``, each absolute value split into
  its two signs (4 rows for each bound).

The corners' pyramid coefficient is ``m = mu / sqrt 2``: the same inner pyramid as a point contact with
four faces, so every wrench of the cone is the resultant of corner forces inside their Coulomb cones of
coefficient ``mu``. A 17th row is ``f_z >= f_min`` (the total normal force; ``f_z >= 0`` is implied by
the centre-of-pressure rows). The wrench at the frame origin maps to the centre as
``(f, tau - p x f)``, so the rows on the contact's ``lambda`` are the closed-form ones times that map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..exceptions import ContactError

#: The fewest and most faces of a friction pyramid (the node's ``pyramid_faces`` takes the same): 64 faces
#: are within 0.12 % of the Coulomb cone (``cos(pi / 64)``), and each face is a row of every LP of the
#: friction set (10**9 faces would fill the memory before the first one is solved).
MIN_FACES, MAX_FACES = 3, 64

AXES = {"x": (0, 1.0), "y": (1, 1.0), "z": (2, 1.0), "-x": (0, -1.0), "-y": (1, -1.0), "-z": (2, -1.0)}
NORMAL_FRAMES = ("world", "contact")

#: Rows of a surface contact's cone: the 16 closed-form rows and ``f_z >= f_min``.
SURFACE_ROWS = 17


@dataclass(frozen=True)
class ContactFriction:
    """Friction description of one contact (units: N, m; ``mu`` dimensionless).

    The fields' defaults are the only place the friction defaults are written: the node's
    ``contact.<frame>.*`` parameters and the study files take theirs from here (``pipeline/config.py``
    ``FRICTION_FIELDS``).

    - ``mu``: Coulomb friction coefficient, ``> 0`` and finite (default: rubber soles on common floors).
    - ``f_min``: minimum normal force (N, ``>= 0``, default none): the contact must push at least this hard.
    - ``normal_frame``, ``normal_axis`` (point contacts): the contact normal, pointing from the ground
      into the robot, is the axis ``normal_axis`` (``"x"``, ``"y"``, ``"z"`` or ``"-x"``, ``"-y"``,
      ``"-z"``) of the world (``normal_frame="world"``, the default: world z, a level floor) or of the
      contact frame (``"contact"``). Surface contacts always use their frame's z.
    - ``faces`` (point contacts): faces of the inscribed friction pyramid, from :data:`MIN_FACES` (3) to
      :data:`MAX_FACES` (64) (default: the inner linearised pyramid ``|f . t_i| <= mu / sqrt 2 f . n``).
    - ``half_length``, ``half_width`` (surface contacts): the sole's half-extent ``X`` along the frame's x
      and ``Y`` along its y (m, ``> 0``; default: a Talos-like 0.2 x 0.1 m sole).
    - ``sole_offset`` (surface contacts): the sole centre in the contact frame (3 values, m, default the
      frame origin); the sole lies in the plane through it normal to the frame's z.
    """

    mu: float = 0.7  # rubber soles on common floors
    f_min: float = 0.0
    normal_frame: str = "world"  # with normal_axis: world z, a level floor
    normal_axis: str = "z"
    faces: int = 4  # the inner linearised pyramid
    half_length: float = 0.1  # with half_width: a Talos-like 0.2 x 0.1 m sole
    half_width: float = 0.05
    sole_offset: tuple = (0.0, 0.0, 0.0)  # the frame origin

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", _number(self.mu, "mu", positive=True))
        object.__setattr__(self, "f_min", _number(self.f_min, "f_min"))
        object.__setattr__(self, "half_length", _number(self.half_length, "half_length", positive=True))
        object.__setattr__(self, "half_width", _number(self.half_width, "half_width", positive=True))
        if self.normal_frame not in NORMAL_FRAMES:
            raise ContactError(f"normal_frame must be one of {NORMAL_FRAMES}, got {self.normal_frame!r}")
        if self.normal_axis not in AXES:
            raise ContactError(f"normal_axis must be one of {tuple(AXES)}, got {self.normal_axis!r}")
        if (isinstance(self.faces, bool) or not isinstance(self.faces, (int, np.integer))
                or not MIN_FACES <= self.faces <= MAX_FACES):
            big = isinstance(self.faces, int) and abs(self.faces) >= 10**20  # (no repr beyond 4,300 digits)
            shown = "an integer of over 20 digits" if big else repr(self.faces)
            raise ContactError(f"faces must be a whole number from {MIN_FACES} to {MAX_FACES}, got {shown}")
        object.__setattr__(self, "faces", int(self.faces))
        offset = tuple(_number(x, "sole_offset", signed=True) for x in np.asarray(self.sole_offset, float).reshape(-1))
        if len(offset) != 3:
            raise ContactError(f"sole_offset must have 3 values (m, in the contact frame), got {len(offset)}")
        object.__setattr__(self, "sole_offset", offset)
        # Every finite value is taken: the contact rows are scaled row by row before the LPs, so a huge
        # mu or sole answers the limit it tends to (pyramid rows -> a unilateral contact, a sole's moment
        # rows -> no centre-of-pressure bound). Unless the rows themselves overflow (a pyramid's entries are
        # at most mu: only a sole's products can).
        with np.errstate(over="ignore", invalid="ignore"):
            finite = bool(np.all(np.isfinite(surface_cone(self)[0])))
        if not finite:
            raise ContactError(
                f"mu ({self.mu!r}), half_length ({self.half_length!r}), half_width ({self.half_width!r}) and "
                f"sole_offset ({self.sole_offset!r}) give contact rows beyond floating point (about 1.8e308): "
                f"products such as mu (half_length + half_width) and mu |sole_offset| overflow")


def _number(value, name: str, positive: bool = False, signed: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ContactError(f"{name} must be a real number, got {value!r}")
    x = float(value)
    if not math.isfinite(x) or (positive and x <= 0.0) or (not signed and x < 0.0):
        need = "finite and > 0" if positive else ("finite" if signed else "finite and >= 0")
        raise ContactError(f"{name} must be {need}, got {value!r}")
    return x


def pyramid_rows(mu: float, faces: int) -> np.ndarray:
    """The inscribed friction pyramid on ``(f . t1, f . t2, f . n)``: ``faces`` x 3 rows ``R`` with
    ``R @ (f . t1, f . t2, f . n) <= 0``, the ``k``-th ``(cos a_k, sin a_k, -mu cos(pi / faces))``,
    ``a_k = 2 pi k / faces``."""
    a = 2.0 * math.pi * np.arange(faces) / faces
    return np.column_stack((np.cos(a), np.sin(a), np.full(faces, -mu * math.cos(math.pi / faces))))


def surface_wrench_cone(half_length: float, half_width: float, mu: float) -> np.ndarray:
    """Caron, Pham and Nakamura's 16 x 6 rows ``W`` with ``W @ (f, tau) <= 0`` for a wrench at the centre
    of the sole ``[-X, X] x [-Y, Y]`` in sole axes (z the normal), ``mu`` the corners' pyramid coefficient
    (``|f_x| <= mu f_z``, ``|f_y| <= mu f_z`` at each corner). Columns: ``f_x, f_y, f_z, tau_x, tau_y, tau_z``."""
    X, Y, m = half_length, half_width, mu
    s = -m * (X + Y)
    return np.array([
        [-1.0, 0.0, -m, 0.0, 0.0, 0.0],  # |f_x| <= mu f_z
        [1.0, 0.0, -m, 0.0, 0.0, 0.0],
        [0.0, -1.0, -m, 0.0, 0.0, 0.0],  # |f_y| <= mu f_z
        [0.0, 1.0, -m, 0.0, 0.0, 0.0],
        [0.0, 0.0, -Y, -1.0, 0.0, 0.0],  # |tau_x| <= Y f_z
        [0.0, 0.0, -Y, 1.0, 0.0, 0.0],
        [0.0, 0.0, -X, 0.0, -1.0, 0.0],  # |tau_y| <= X f_z
        [0.0, 0.0, -X, 0.0, 1.0, 0.0],
        # tau_min <= tau_z: -mu (X + Y) f_z + |Y f_x - mu tau_x| + |X f_y - mu tau_y| - tau_z <= 0
        [-Y, -X, s, m, m, -1.0],
        [-Y, X, s, m, -m, -1.0],
        [Y, -X, s, -m, m, -1.0],
        [Y, X, s, -m, -m, -1.0],
        # tau_z <= tau_max: -mu (X + Y) f_z + |Y f_x + mu tau_x| + |X f_y + mu tau_y| + tau_z <= 0
        [Y, X, s, m, m, 1.0],
        [Y, -X, s, m, -m, 1.0],
        [-Y, X, s, -m, m, 1.0],
        [-Y, -X, s, -m, -m, 1.0],
    ])


def point_cone(friction: ContactFriction, rotation: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """``(C, d)`` with ``C @ f <= d`` for a point contact's world-aligned force ``f`` (N): the pyramid's
    ``faces`` rows, then ``-f . n <= -f_min``. ``rotation`` (world-from-frame, 3 x 3) is needed when the
    normal is an axis of the contact frame."""
    basis = normal_basis(friction, rotation)  # columns t1, t2, n in world axes
    rows = pyramid_rows(friction.mu, friction.faces) @ basis.T
    C = np.vstack((rows, -basis[:, 2][None]))
    d = np.zeros(len(C))
    d[-1] = -friction.f_min
    return C, d


def normal_basis(friction: ContactFriction, rotation: Optional[np.ndarray] = None) -> np.ndarray:
    """A point contact's right-handed frame as columns ``(t1, t2, n)`` in world axes: the chosen axis of
    the world or contact frame is ``n``, the next two axes in cyclic order (``x -> y -> z``) give ``t1``
    and ``t2`` (for world z: world x and y). A negated axis negates ``n`` and ``t2``."""
    index, sign = AXES[friction.normal_axis]
    if friction.normal_frame == "world":
        R = np.eye(3)
    elif rotation is None:
        raise ContactError("a normal along an axis of the contact frame needs the frame's rotation")
    else:
        R = np.asarray(rotation, dtype=float)
    n = sign * R[:, index]
    t1 = R[:, (index + 1) % 3]
    t2 = sign * R[:, (index + 2) % 3]
    return np.column_stack((t1, t2, n))


def surface_cone(friction: ContactFriction) -> tuple[np.ndarray, np.ndarray]:
    """``(C, d)`` (17 x 6 and 17) with ``C @ (f, tau) <= d`` for a surface contact's wrench at the frame
    origin in frame axes (N, N m): Caron's rows with the corners' coefficient ``mu / sqrt 2``, moved from
    the sole centre ``p`` to the frame origin (``tau_centre = tau - p x f``), then ``-f_z <= -f_min``."""
    W = surface_wrench_cone(friction.half_length, friction.half_width, friction.mu / math.sqrt(2.0))
    px, py, pz = friction.sole_offset
    to_centre = np.eye(6)
    to_centre[3:, :3] = -np.array([[0.0, -pz, py], [pz, 0.0, -px], [-py, px, 0.0]])  # -[p]x
    C = np.vstack((W @ to_centre, [[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]]))
    d = np.zeros(SURFACE_ROWS)
    d[-1] = -friction.f_min
    return C, d


def contact_cone(kind: str, friction: ContactFriction, rotation: Optional[np.ndarray] = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The rows ``(C, d)`` on one contact's ``lambda``: :func:`point_cone` for ``"point"`` (3 columns),
    :func:`surface_cone` for ``"surface"`` (6 columns)."""
    if kind == "point":
        return point_cone(friction, rotation)
    if kind == "surface":
        return surface_cone(friction)
    raise ContactError(f"unknown contact kind {kind!r}")
