"""The zonotope's numpy building blocks: products, pair and sign tables, rings of corners, the
ellipsoid's scales (:mod:`~comanip_ros.feasible.zonotope` is made of them; the compiled kernel does the
same in C)."""

from __future__ import annotations

import functools
import math
from typing import NamedTuple, Optional

import eigenpy
import numpy as np

#: Eigenvalues of ``A`` below this fraction of the largest count as zero (as for the ellipsoid's radii).
ZERO_EIGENVALUE_RTOL = 1e-12

ONES3 = np.ones(3)

# Cross products of unit rows: u x v = K(u) v with K(u) = (u @ _SKEW).reshape(3, 3), since
# (u x v)_a = eps_abc u_b v_c, so _SKEW[b, 3 a + c] = eps_abc.
_SKEW = np.zeros((3, 9))
for _a, _b, _c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _SKEW[_b, 3 * _a + _c], _SKEW[_c, 3 * _a + _b] = 1.0, -1.0

# The corners of the parallelogram +-g_i +-g_j counter-clockwise about g_i x g_j: (-,-), (+,-), (+,+), (-,+).
CORNER_I = np.array([-1.0, 1.0, 1.0, -1.0])
CORNER_J = np.array([-1.0, -1.0, 1.0, 1.0])

# The frame of the vertex enumeration (_fan_vertices): any fixed directions in general position with
# respect to the generators will do; these have no zero component and no simple ratio.
FAN_W = np.array([0.2940, 0.4611, 0.8372]) / np.linalg.norm([0.2940, 0.4611, 0.8372])
FAN_U = np.cross(FAN_W, [0.7731, -0.6129, 0.1637])
FAN_U /= np.linalg.norm(FAN_U)
FAN_Q = np.cross(FAN_U, FAN_W)
#: Below this (relative), a generator or a facet normal is too close to the fan frame's special
#: directions for its signs to be trusted: the vertices are then found from the facets' corners.
FAN_MARGIN = 1e-10

# Reductions called as ufunc methods: ``a.min()`` and ``a.sum()`` go through a Python function first,
# which costs about as much as the reduction itself on these small arrays.
REDUCE_MIN, REDUCE_MAX, REDUCE_SUM = np.minimum.reduce, np.maximum.reduce, np.add.reduce

#: Bits of a sign pattern per float64 key column (sums of distinct powers of two below 2^53 are exact).
_KEY_BITS = 52



def pair_crosses(UT: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``u_i x u_j`` for the pairs ``i < j`` of unit columns (3 x m) as columns (3 x P), all from one
    matrix product of the stacked skew matrices ``K(u_i)`` (3m x 3) with ``UT``, and their squared
    norms: the squared sines of the angles, exact for small angles (unlike ``1 - cos^2``). Beyond
    :data:`CACHED_PAIRS` generators the product is made for blocks of ``i`` (:func:`_blocked_pair_crosses`)."""
    m = UT.shape[1]
    if m > CACHED_PAIRS:
        return _blocked_pair_crosses(UT)
    XT = ((UT.T @ _SKEW).reshape(3 * m, 3) @ UT).take(pair_indices(m).cross_index)
    return XT, ONES3 @ (XT * XT)


def _blocked_pair_crosses(UT: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pair_crosses` for many generators in O(m^2) memory, the output's own (3 + 1 values per
    pair, as the compiled kernel's): the product ``K(u_i) UT`` for :data:`PAIR_BLOCK` bytes' worth of
    ``i`` at a time (the whole 3m x m product is twice the output), the pairs of each block gathered
    from it in the order of :func:`pair_indices` (``i`` first)."""
    m = UT.shape[1]
    P = m * (m - 1) // 2
    XT, sin2 = np.empty((3, P)), np.empty(P)
    rows = max(1, PAIR_BLOCK // (24 * m))
    columns = np.arange(m)
    start = 0  # the first pair of the block
    for a in range(0, m - 1, rows):
        b = min(a + rows, m - 1)
        r, j = (columns > np.arange(a, b)[:, None]).nonzero()  # the pairs (a + r, j), j > a + r, in order
        block = (UT[:, a:b].T @ _SKEW).reshape(3 * (b - a), 3) @ UT  # rows 3 r + c: component c of u_(a+r) x u_j
        stop = start + len(r)
        out = XT[:, start:stop]
        block.take((3 * r + np.arange(3)[:, None]) * m + j, out=out)
        sin2[start:stop] = ONES3 @ (out * out)
        start = stop
    return XT, sin2


def pair_sin2(U: np.ndarray) -> np.ndarray:
    """The squared sines of the angles of the pairs ``i < j`` of unit rows (2 or 3 columns)."""
    if U.shape[1] == 3:
        return pair_crosses(np.ascontiguousarray(U.T))[1]
    x, y = U.T
    return (np.multiply.outer(x, y) - np.multiply.outer(y, x)).take(pair_indices(len(U)).flat) ** 2


def column_dots(v: np.ndarray, XT: np.ndarray) -> np.ndarray:
    """``v . x`` for every column ``x`` of ``XT`` (3 x n), element-wise in the kernel's order (not BLAS's,
    which may fuse or reorder): the signs of values within round-off of zero, which decide the fan frame's
    turns and its margin, come out the same in both codes."""
    v0, v1, v2 = v.tolist()
    return v0 * XT[0] + v1 * XT[1] + v2 * XT[2]


def cross_rows(n: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``n x g`` for every row ``g`` of ``G`` (m x 3)."""
    out = np.empty_like(G)
    out[:, 0] = n[1] * G[:, 2] - n[2] * G[:, 1]
    out[:, 1] = n[2] * G[:, 0] - n[0] * G[:, 2]
    out[:, 2] = n[0] * G[:, 1] - n[1] * G[:, 0]
    return out


def orthonormal_complement(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``u`` to a right-handed orthonormal frame."""
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = cross_rows(u, helper[None])[0]
    e1 /= np.sqrt(e1 @ e1)
    return e1, cross_rows(u, e1[None])[0]


def _sorted_upper(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """2-D generators turned into the upper half plane (angle in [0, pi)) and sorted by angle:
    ``(order, flip, sorted)`` with ``flip`` the +-1 applied to each input row."""
    flip = np.where((P[:, 1] < 0.0) | ((P[:, 1] == 0.0) & (P[:, 0] < 0.0)), -1.0, 1.0)
    upper = P * flip[:, None]
    order = np.argsort(np.arctan2(upper[:, 1], upper[:, 0]))
    return order, flip, upper.take(order, axis=0)


def ring_signs(P: np.ndarray) -> np.ndarray:
    """Sign patterns (2r x r, columns in the order of ``P``'s rows) of the zonogon's vertices
    counter-clockwise, the vertex ``-sum`` of the upper-half-plane generators first: vertex ``t``
    has the sorted generators ``t - r .. t - 1`` (cyclically) added, the others subtracted."""
    r = len(P)
    order, flip, _ = _sorted_upper(P)
    position = np.empty(r, dtype=np.intp)
    position[order] = np.arange(r)
    t = np.arange(2 * r)[:, None]
    added = (position < t) & (t <= position + r)
    return np.where(added, 1.0, -1.0) * flip


def mirrored_rings(corners: np.ndarray, keys: np.ndarray, c: np.ndarray, full: np.ndarray) -> list:
    """The rings and their mirror images through ``c`` (the opposite facets: ``Z`` is symmetric
    about its centre), reversed so that they too turn counter-clockwise seen from outside; the
    mirror of a sign pattern is its negation, ``full - key``."""
    return [(corners, keys), ((2.0 * c - corners)[:, ::-1], (full - keys)[:, ::-1])]


class _Pairs(NamedTuple):
    """Index arrays for the ``P = m (m - 1) / 2`` pairs ``i < j`` of m generators (read-only, cached)."""

    i: np.ndarray  # (P,)
    j: np.ndarray  # (P,)
    cross_index: np.ndarray  # (3, P): where component a of u_i x u_j sits in the product (3m x m) of pair_crosses
    flat: np.ndarray  # (P,): i m + j, the flat index of (i, j) in an m x m array
    own: np.ndarray  # (2P,): the flat indices of (p, i[p]), then of (p, j[p]), in a P x m array
    own_columns: np.ndarray  # (2P,): the flat indices of (i[p], p), then of (j[p], p), in an m x P array


#: The most generators whose :class:`_Pairs` are cached (a robot's set, every cycle, and every set whose
#: facets are computed); more (only the rank, volume and projection are computed there) are made when
#: needed and freed: they take 10 values per pair (40 MB at 1,000 generators). The pairs' cross products
#: are made in blocks beyond it (:func:`_blocked_pair_crosses`).
CACHED_PAIRS = 400

#: Bytes of a block of :func:`_blocked_pair_crosses`' products (4 MB).
PAIR_BLOCK = 1 << 22


def pair_indices(m: int) -> _Pairs:
    """The :class:`_Pairs` of m generators."""
    return _cached_pairs(m) if m <= CACHED_PAIRS else _made_pairs(m)


@functools.lru_cache(maxsize=64)
def _cached_pairs(m: int) -> _Pairs:
    return _made_pairs(m)


def _made_pairs(m: int) -> _Pairs:
    i, j = np.triu_indices(m, 1)
    P = len(i)
    cross_index = (3 * i + np.arange(3)[:, None]) * m + j
    rows = np.arange(P) * m
    columns = np.arange(P)
    pairs = _Pairs(i, j, cross_index, i * m + j, np.concatenate((rows + i, rows + j)),
                   np.concatenate((i * P + columns, j * P + columns)))
    for a in pairs:
        a.flags.writeable = False
    return pairs


@functools.lru_cache(maxsize=16)
def pair_differences(m: int) -> np.ndarray:
    """``E`` (m x (P + 1), read-only, cached): column p is ``e_j - e_i`` for pair p and the last one is
    all ones, so that ``GT @ E`` has the columns ``g_j - g_i`` of the pairs and then ``sum_l g_l`` (one
    product instead of two gathers, a difference and a sum)."""
    pairs = pair_indices(m)
    columns = np.arange(len(pairs.i))
    E = np.zeros((m, len(columns) + 1))
    E[pairs.j, columns] = 1.0
    E[pairs.i, columns] = -1.0
    E[:, -1] = 1.0
    E.flags.writeable = False
    return E


@functools.lru_cache(maxsize=64)
def zonogon_signs(m: int) -> np.ndarray:
    """The sign patterns (m x 2m, read-only, cached) of the vertices of a zonogon whose m generators are
    in the upper half plane and sorted by angle, counter-clockwise from the lowest vertex: vertex t has
    the generators ``t - m .. t - 1`` (cyclically) added and the others subtracted."""
    t, i = np.arange(2 * m), np.arange(m)[:, None]
    signs = np.where((i < t) & (t <= i + m), 1.0, -1.0)
    signs.flags.writeable = False
    return signs


@functools.lru_cache(maxsize=64)
def ones_vector(m: int) -> np.ndarray:
    """``m`` ones (read-only, cached): ``M @ ones_vector(m)`` sums the rows of M faster than ``M.sum(axis=1)``."""
    ones = np.ones(m)
    ones.flags.writeable = False
    return ones


@functools.lru_cache(maxsize=64)
def key_weights(m: int) -> tuple[np.ndarray, np.ndarray]:
    """``bits`` (m x w): generator l's weight in the key of a sign pattern (``2^(l mod 52)`` in column
    ``l // 52``), and ``full`` (w,): the key of all plus signs. ``max(s, 0) @ bits`` is the key of ``s``."""
    w = max(1, -(-m // _KEY_BITS))
    bits = np.zeros((m, w))
    i = np.arange(m)
    bits[i, i // _KEY_BITS] = 2.0 ** (i % _KEY_BITS)
    full = bits.sum(axis=0)
    bits.flags.writeable = False
    full.flags.writeable = False
    return bits, full


@functools.lru_cache(maxsize=64)
def next_corner(r: int) -> np.ndarray:
    """``1, 2, ..., r - 1, 0``: the next corner of each in a ring of r."""
    following = np.concatenate((np.arange(1, r), [0]))
    following.flags.writeable = False
    return following


def unique_rows(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One row index per distinct key row, and for every row the index of its distinct key."""
    if keys.shape[1] == 1:
        k = keys[:, 0]
        order = np.argsort(k)  # not stable: any row of a key will do
        sorted_keys = k[order]
        new = np.empty(len(k), dtype=bool)
        new[0] = True
        np.not_equal(sorted_keys[1:], sorted_keys[:-1], out=new[1:])
        inverse = np.empty(len(k), dtype=np.intp)
        inverse[order] = np.cumsum(new) - 1
        return order[new], inverse
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return first, inverse.reshape(-1)


def cut_ring(P: np.ndarray, tol: float) -> np.ndarray:
    """Where the plane ``z = 0`` meets the closed rings of corners ``P`` (n, r, 3), as (x, y) points:
    the corners within ``tol`` of it and the crossings of the edges that go up through it. A closed
    surface walks every edge both ways, once in each of the two facets that share it: counting the
    upward walks finds each crossing once."""
    z = P[..., 2]
    following = next_corner(P.shape[1])
    zn = z.take(following, axis=1)
    up = (z < -tol) & (zn > tol)
    rows, k = np.nonzero(up)
    a, b = P[rows, k], P[rows, following.take(k)]
    za = z[rows, k]
    t = (za / (za - zn[rows, k]))[:, None]
    return np.concatenate((P[np.abs(z) <= tol][:, :2], a[:, :2] + t * (b[:, :2] - a[:, :2])))


def contains_points(normals: np.ndarray, offsets: np.ndarray, x, tol: float):
    x = np.asarray(x, dtype=float)
    slack = (offsets + tol).reshape((-1,) + (1,) * (x.ndim - 1))
    inside = np.all(normals @ x.T <= slack, axis=0)
    return bool(inside) if x.ndim == 1 else inside


def require_matrix(matrix: Optional[np.ndarray], name: str) -> np.ndarray:
    if matrix is None:
        raise ValueError(f"{name} needs the ellipsoid matrix: pass A to torque_zonotope")
    return matrix


def spd_inverse3(A: np.ndarray) -> Optional[np.ndarray]:
    """The inverse of the symmetric 3 x 3 ``A`` (its lower triangle, as the eigen-solver reads it) when
    it is positive definite (Sylvester's criterion) with ``lambda_min > ZERO_EIGENVALUE_RTOL trace(A)``,
    guaranteed by ``4 det / trace^2 > ZERO_EIGENVALUE_RTOL trace`` (for positive eigenvalues,
    ``lambda_mid lambda_max <= trace^2 / 4``, so ``lambda_min >= 4 det / trace^2``); else None."""
    (a00, _, _), (a01, a11, _), (a02, a12, a22) = A.tolist()
    c00, c01, c02 = a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    trace = a00 + a11 + a22
    if not (a00 > 0.0 and a00 * a11 - a01 * a01 > 0.0 and det > 0.0
            and 4.0 * det > ZERO_EIGENVALUE_RTOL * trace * trace * trace):
        return None
    c11, c12, c22 = a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01
    r = 1.0 / det
    return np.array((c00 * r, c01 * r, c02 * r, c01 * r, c11 * r, c12 * r, c02 * r, c12 * r, c22 * r)).reshape(3, 3)


def inner_scale(normalsT: np.ndarray, offsets: np.ndarray, center: Optional[np.ndarray], A: np.ndarray) -> float:
    """``min_f (b_f - n_f . c) / sqrt(n_f^T A n_f)`` over the facets (unit normals as columns,
    ``normalsT``) the ellipsoid is not flat along (``offsets`` are already ``b_f - n_f . c`` when
    ``center`` is None)."""
    width = offsets if center is None else np.maximum(offsets - center @ normalsT, 0.0)
    extent2 = ((A @ normalsT) * normalsT).sum(axis=0)  # n^T A n
    floor = ZERO_EIGENVALUE_RTOL * max(float(np.trace(A)), 0.0)
    if float(extent2.min()) <= floor:
        bounding = extent2 > floor
        if not bounding.any():
            return math.inf
        width, extent2 = width[bounding], extent2[bounding]
    return float((width / np.sqrt(extent2)).min())


def outer_scale(dT: np.ndarray, A: np.ndarray, tolerance: float) -> float:
    """``max sqrt(d^T A^+ d)`` over the columns of ``dT``; ``inf`` if some ``d`` leaves ``A``'s span."""
    solver = eigenpy.SelfAdjointEigenSolver(A)
    w, V = solver.eigenvalues().copy(), solver.eigenvectors().copy()  # views into the solver: copy
    if float(w[0]) > ZERO_EIGENVALUE_RTOL * float(w[-1]):  # A is positive definite
        coords = (V / np.sqrt(w)).T @ dT
        return float(np.sqrt((coords * coords).sum(axis=0).max()))
    size = float(np.abs(dT).max()) if dT.size else 0.0
    if size == 0.0:
        return 0.0
    coords = V.T @ dT
    span = w > ZERO_EIGENVALUE_RTOL * max(float(w[-1]), 0.0)
    if float(np.abs(coords[~span]).max()) > tolerance * size:
        return math.inf
    coords, w = coords[span], w[span]
    return float(np.sqrt(((1.0 / w) @ (coords * coords)).max()))
