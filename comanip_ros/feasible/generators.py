"""A zonotope's generators: the checks of what a caller gives (finite arrays of the right shapes, a
tolerance) and the cleaning every set starts from: generators negligible against the longest dropped,
parallel ones merged into one (the zonotope is the same set); a zonogon's generators as its edges.
"""

from __future__ import annotations

import functools
from typing import NamedTuple, Optional

import numpy as np

from .zonotope_math import CACHED_PAIRS, PAIR_BLOCK, ones_vector, pair_indices, pair_sin2

#: Relative tolerance: generators shorter than this times the longest are dropped; two generators whose
#: angle has a sine below it are parallel; a generator is in a plane when the sine of its angle to the
#: plane is below it. Lengths (points on the cut plane, duplicate points) use it times the set's size.
TOLERANCE = 1e-9


def checked_tolerance(tolerance) -> float:
    tolerance = float(tolerance)
    if not 0.0 <= tolerance < 1.0:
        raise ValueError(f"tolerance must be in [0, 1), got {tolerance}")
    return tolerance


def checked_inputs(generators, center, matrix, tolerance,
                    dim: int) -> tuple[np.ndarray, np.ndarray, Optional[np.ndarray], float]:
    """The constructors' inputs as the attributes hold them: the generators as contiguous columns
    (dim x k), the centre, the matrix; each finite (:raises ValueError: naming the one that is not),
    the tolerance in [0, 1)."""
    GT = np.ascontiguousarray(np.asarray(generators, dtype=float).reshape(-1, dim).T)
    c = np.ascontiguousarray(np.asarray(center, dtype=float).reshape(dim))
    A = None if matrix is None else np.ascontiguousarray(np.asarray(matrix, dtype=float).reshape(dim, dim))
    require_finite(("generators", GT), ("center", c), ("matrix", A))
    return GT, c, A, checked_tolerance(tolerance)


def require_finite(*named) -> None:
    """:raises ValueError: naming the first ``(name, array)`` (None: absent) with a non-finite value."""
    for name, value in named:
        if value is not None and not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be finite")


def clean_generators(generators, tolerance: float = TOLERANCE, scale: Optional[float] = None) -> np.ndarray:
    """Generators (rows of 2 or 3, m/s^2) without the negligible ones and with parallel ones merged.

    A generator no longer than ``tolerance * scale`` (``scale``: the longest generator, by default) is
    dropped: it changes the set by less than that. Generators whose angle has a sine at most
    ``tolerance`` (same or opposite direction) are replaced by one along the first of them, of the summed
    length: ``[-1, 1] a + [-1, 1] b = [-1, 1] (|a| + |b|) a / |a|`` when ``b`` is parallel to ``a``.
    The result keeps the order of first appearance; no two of its rows are parallel.
    """
    G = np.asarray(generators, dtype=float)
    norms = np.sqrt((G * G).sum(axis=1))
    if scale is None:
        scale = float(norms.max()) if norms.size else 0.0
    keep = norms > tolerance * scale
    G, norms = G[keep], norms[keep]  # a copy: the caller's array is never returned
    m = len(G)
    if m < 2:
        return G
    pairs = pair_indices(m)
    parallel = np.flatnonzero(pair_sin2(G / norms[:, None]) <= tolerance * tolerance)
    if not len(parallel):
        return G
    lengths, stays = merged_lengths(norms, pairs.i.take(parallel), pairs.j.take(parallel))
    return G[stays] * (lengths / norms[stays])[:, None]


@functools.lru_cache(maxsize=64)
def merge_plan(m: int, parallel: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How :func:`merged_lengths` merges m generators whose parallel pairs are the pairs numbered
    ``parallel`` (``np.intp`` bytes, in the order of :func:`pair_indices`): ``(rep, kept, pairs_kept)``
    with ``rep`` each generator's group (its first member), ``kept`` the first members and
    ``pairs_kept`` the pairs of two kept generators, in the order of the kept generators' own pairs.
    Cached (read-only arrays): a robot's parallel joints are the same from one cycle to the next."""
    pairs = pair_indices(m)
    index = np.frombuffer(parallel, dtype=np.intp)
    rep = _group_representatives(m, pairs.i[index], pairs.j[index])
    stays = rep == np.arange(m)
    kept, pairs_kept = stays.nonzero()[0], (stays[pairs.i] & stays[pairs.j]).nonzero()[0]
    for a in (rep, kept, pairs_kept):
        a.flags.writeable = False
    return rep, kept, pairs_kept


def _group_representatives(m: int, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """For m generators linked by the pairs ``first[k] < second[k]``, each one's group, named by the
    group's first member."""
    rep = np.arange(m)
    rep[second] = first  # each generator joins one before it that it is parallel to ...
    deeper = rep.take(rep)
    while (deeper != rep).any():  # ... and that one's group, down to the group's first member
        rep, deeper = deeper, deeper.take(deeper)
    return rep


def merged_lengths(norms: np.ndarray, first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merging parallel generators (lengths ``norms``; groups linked by the pairs ``first[k] < second[k]``)
    into one along each group's first member whose length is the sum of theirs: ``(the lengths of the
    kept ones, the mask of the kept ones)``. The kept generators keep their directions exactly."""
    rep = _group_representatives(len(norms), first, second)
    stays = rep == np.arange(len(norms))
    return np.bincount(rep, weights=norms, minlength=len(norms))[stays], stays


class Edges(NamedTuple):
    """A zonogon's generators as its edges, as columns."""

    OT: np.ndarray  # (2, m): the generators in the upper half plane, sorted by angle
    lengths: np.ndarray  # (m,)
    nT: np.ndarray  # (2, m): outward unit normal of the edge along +o (the -o edge has -n)
    width: np.ndarray  # (m,): sum_j |n . o_j|, the distance from the centre to that edge's line
    nc: np.ndarray  # (m,): n . c


def zonogon_edges(PT: np.ndarray, lengths: np.ndarray, c: np.ndarray,
                   tol: float) -> tuple[Optional[Edges], Optional[tuple]]:
    """``(edges, None)``: the :class:`Edges` of the generators ``PT`` (2 x m, none negligible; their
    lengths); or, when some are parallel, ``(None, (generators, lengths, first, second))``: what
    :func:`merged_lengths` merges."""
    if not len(lengths):
        empty = np.zeros((2, 0))
        return Edges(empty, np.zeros(0), empty, np.zeros(0), np.zeros(0)), None
    # Into the closed upper half plane (angles in [0, pi]; two horizontal ones would be parallel).
    OT = PT * np.copysign(1.0, PT[1])
    order = np.arctan2(OT[1], OT[0]).argsort()
    OT, lengths = OT.take(order, axis=1), lengths[order]
    nT = OT[::-1] / lengths  # (o_y, o_x) / |o| ...
    nT[1] *= -1.0  # ... and n = (o_y, -o_x) / |o|, to the right of o
    m = len(lengths)
    if m > CACHED_PAIRS:  # many: in blocks of rows l (the m x m arrays would take O(m^2) memory)
        return _blocked_zonogon_edges(OT, lengths, nT, c, tol)
    M = np.abs(nT.T @ OT)  # |n_l . o_j| = |o_l x o_j| / |o_l|
    parallel = M <= tol * lengths  # the sine of their angle at most tol (and the diagonal)
    if np.count_nonzero(parallel) > m:
        first, second = np.nonzero(np.triu(parallel, 1))
        return None, (OT, lengths, first, second)
    return Edges(OT, lengths, nT, M @ ones_vector(m), c @ nT), None


def _blocked_zonogon_edges(OT: np.ndarray, lengths: np.ndarray, nT: np.ndarray, c: np.ndarray,
                           tol: float) -> tuple[Optional[Edges], Optional[tuple]]:
    """The end of :func:`zonogon_edges` (``OT`` sorted, ``nT`` its normals) for many generators: the
    rows ``l`` of ``|n_l . o_j|`` :data:`PAIR_BLOCK` bytes at a time, the same values and pairs."""
    m = len(lengths)
    rows = max(1, PAIR_BLOCK // (8 * m))
    width, columns = np.empty(m), np.arange(m)
    firsts, seconds = [], []
    for a in range(0, m, rows):
        M = np.abs(nT[:, a:a + rows].T @ OT)
        width[a:a + len(M)] = M @ ones_vector(m)
        # the sine of their angle at most tol, j > i
        i, j = np.nonzero((M <= tol * lengths) & (columns > np.arange(a, a + len(M))[:, None]))
        firsts.append(i + a)
        seconds.append(j)
    first, second = np.concatenate(firsts), np.concatenate(seconds)
    if len(first):
        return None, (OT, lengths, first, second)
    return Edges(OT, lengths, nT, width, c @ nT), None
