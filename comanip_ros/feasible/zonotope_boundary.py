"""The torque-limit zonotope's boundary: its vertices (enumerated by a fan of its facets' planes, or
from the facets' corners where the fan's directions are too close to a generator or a normal), each
facet's ring of vertices, and the triangles that draw it.

:class:`ZonotopeBoundary` is a part of :class:`~comanip_ros.feasible.zonotope.TorqueZonotope` (its base
class): it reads the cleaned generators (``_clean``) and the facets (``_facets``) the zonotope computes,
by the compiled kernel or its numpy code, and computes no kernel call of its own.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from .cache import cached_property
from .zonotope_math import (
    CORNER_I,
    CORNER_J,
    FAN_U,
    FAN_W,
    ONES3,
    cross_rows,
    key_weights,
    mirrored_rings,
    ring_signs,
    unique_rows,
)


class ZonotopeBoundary:
    """Vertices, rings and triangles of a zonotope (see the module docstring)."""

    # What the zonotope (the subclass) computes and this part reads: declared for the type checker only.
    center: np.ndarray  # (3,), m/s^2
    _facets: Any  # zonotope._Facets (that module imports this one, so its type is not named here)
    _fan: Optional[tuple[np.ndarray, np.ndarray]]

    @property
    def rank(self) -> int:
        """The zonotope's dimension, 0 to 3 (the subclass computes it)."""
        raise NotImplementedError

    @cached_property
    def vertex_signs(self) -> Optional[np.ndarray]:
        """Sign patterns ``s`` of the vertices ``c + s @ G`` of :attr:`_half`; None without the fan."""
        return self._fan_vertices() if self._fan is not None else None

    def _fan_vertices(self) -> np.ndarray:
        """The vertices' sign patterns from the normal fan, one for each vertex and its mirror.

        A vertex ``v`` of ``Z`` is the maximiser of ``d . x`` for the directions ``d`` of an open cell of
        the arrangement of the great circles ``d . g_l = 0`` on the sphere; the facet normals are the
        cells' corners. Seen through the central projection of the hemisphere ``w . d > 0`` onto the
        plane ``w . d = 1`` the circles are lines, and with a height ``u`` in that plane each corner
        (facet normal ``n``, oriented ``w . n > 0``) is the lowest point of exactly ``r - 1`` cells: the
        wedges between its ``r`` upward rays (``r`` generators in the facet's plane: one parallelogram
        corner in general position). No cell has two lowest points, and a cell and its mirror are
        never both bounded below, except the pair of cells that contain ``+-q``, ``q = u x w``, which
        are not bounded below at all. So the vertices are: for each facet its wedges' vertices, the
        vertex of ``q``, and the mirrors of all those, each once. Needs every ``w . n`` and every
        ``q . g_l`` away from zero (:attr:`_fan`).
        """
        facets = self._facets
        G, S, i, j = facets.G, facets.S, facets.i, facets.j
        fan = self._fan
        assert fan is not None  # (vertex_signs calls this only with the fan)
        up, rising = fan
        if facets.keep is None:
            # The wedge between the upward rays a_i = rising_i (w x g_i) and a_j of the corner n = up N:
            # sign(g_i . a_j) = -up rising_j and sign(g_j . a_i) = up rising_i; the others' signs are n's.
            signs = S * up[:, None]
            rows = np.arange(len(up))
            signs[rows, i] = -up * rising.take(j)
            signs[rows, j] = up * rising.take(i)
            return np.concatenate((signs, rising[None]))
        blocks = []
        quads = self._quads
        signs = S[quads] * up[quads, None]
        signs[np.arange(len(quads)), i[quads]] = -up[quads] * rising[j[quads]]
        signs[np.arange(len(quads)), j[quads]] = up[quads] * rising[i[quads]]
        blocks.append(signs)
        for p in self._coplanar:
            L = np.flatnonzero(facets.in_plane[p])
            rays = rising[L, None] * cross_rows(FAN_W, G[L])  # w x g_l, turned upward
            rays /= np.sqrt((rays * rays) @ ONES3)[:, None]
            rays = rays[np.argsort((rays @ np.cross(FAN_W, FAN_U)) / (rays @ FAN_U))]
            wedges = rays[:-1] + rays[1:]  # r - 1 directions, one inside each wedge
            patterns = np.repeat((S[p] * up[p])[None], len(wedges), axis=0)
            patterns[:, L] = np.sign(wedges @ G[L].T)
            blocks.append(patterns)
        blocks.append(rising[None])
        return np.concatenate(blocks)

    @cached_property
    def _vertex_keys(self) -> np.ndarray:
        bits, full = key_weights(len(self._facets.G))
        signs = self.vertex_signs
        if signs is None:
            return self.corner_vertices[1]
        half = np.maximum(signs, 0.0) @ bits
        return np.concatenate((half, full - half))

    @cached_property
    def rings(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The facets as rings of corners, counter-clockwise seen from outside, in groups of equal
        size: ``(positions (n, r, 3), keys (n, r, w))``. A corner's key encodes its sign pattern
        ``s`` (``c + s @ G``), the same for every facet that shares the vertex. Rank 1 gives the
        segment as one ring of two corners, rank 0 the point as a ring of one."""
        facets, c, rank = self._facets, self.center, self.rank
        G, m = facets.G, len(facets.G)
        bits, full = key_weights(m)
        if rank == 0:
            return [(c.reshape(1, 1, 3), np.zeros((1, 1, bits.shape[1])))]
        if rank == 1:
            corners = np.stack((c - G[0], c + G[0]))[None]
            return [(corners, np.stack((np.zeros_like(full), bits[0]))[None])]
        if rank == 2:
            return mirrored_rings(*self._zonogon_ring(facets.N[0], np.arange(m), np.zeros(m)), c, full)
        rings = []
        quads = self._quads
        if len(quads):
            S = facets.S[quads]
            base = c + facets.B[quads]
            base_key = np.maximum(S, 0.0) @ bits
            i, j = facets.i[quads], facets.j[quads]
            corners = base[:, None] + CORNER_I[:, None] * G[i][:, None] + CORNER_J[:, None] * G[j][:, None]
            ki, kj = bits[i], bits[j]
            keys = np.stack((base_key, base_key + ki, base_key + ki + kj, base_key + kj), axis=1)
            rings += mirrored_rings(corners, keys, c, full)
        return rings + self._coplanar_rings

    @cached_property
    def _coplanar_rings(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The rings of the facets with three or more generators in their plane (rank 3)."""
        facets, rings = self._facets, []
        _, full = key_weights(len(facets.G))
        for p in self._coplanar:
            L = np.flatnonzero(facets.in_plane[p])
            rings += mirrored_rings(*self._zonogon_ring(facets.N[p], L, facets.S[p]), self.center, full)
        return rings

    @cached_property
    def _quads(self) -> np.ndarray:
        """The pairs whose facets are parallelograms (exactly two generators in the plane)."""
        facets = self._facets
        if facets.keep is None:
            return np.arange(len(facets.i))
        return np.flatnonzero(facets.keep & (np.count_nonzero(facets.in_plane, axis=1) == 2))

    @cached_property
    def _coplanar(self) -> np.ndarray:
        """The pairs whose facets are larger zonogons (three or more generators in the plane)."""
        facets = self._facets
        if facets.keep is None:
            return np.zeros(0, dtype=np.intp)
        return np.flatnonzero(facets.keep & (np.count_nonzero(facets.in_plane, axis=1) > 2))

    def _zonogon_ring(self, n: np.ndarray, L: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The facet of normal ``n`` spanned by the generators ``L`` (a zonogon) around
        ``c + S @ G``: its corners counter-clockwise about ``n`` and their keys, as one ring."""
        facets = self._facets
        G = facets.G
        e1 = G[L[0]] / facets.norms[L[0]]
        e2 = cross_rows(n, e1[None])[0]  # (e1, e2, n) right-handed: counter-clockwise about n
        in_plane = G[L] @ np.stack((e1, e2)).T
        in_plane[0, 1] = 0.0  # g_L0 lies along e1: its round-off across would decide where the ring starts
        signs = ring_signs(in_plane)  # (2r, r)
        bits, _ = key_weights(len(G))
        corners = self.center + S @ G + signs @ G[L]
        keys = np.maximum(S, 0.0) @ bits + np.maximum(signs, 0.0) @ bits[L]
        return corners[None], keys[None]

    @cached_property
    def corner_vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """The distinct facet corners (by sign pattern) and their keys: the vertices found the slow
        way, for the cases the fan enumeration does not take."""
        positions = np.concatenate([P.reshape(-1, 3) for P, _ in self.rings])
        keys = np.concatenate([K.reshape(-1, K.shape[-1]) for _, K in self.rings])
        first, _ = unique_rows(keys)
        return positions[first], keys[first]

    @cached_property
    def triangles(self) -> np.ndarray:
        rings = [(P, K) for P, K in self.rings if P.shape[1] >= 3]
        if not rings:
            return np.zeros((0, 3), dtype=np.intp)
        vertex_keys = self._vertex_keys
        corner_keys = np.concatenate([K.reshape(-1, K.shape[-1]) for _, K in rings])
        if vertex_keys.shape[1] == 1:  # one key column: look the corners up among the sorted vertices
            order = np.argsort(vertex_keys[:, 0])
            index = order.take(np.searchsorted(vertex_keys[:, 0].take(order), corner_keys[:, 0]))
        else:
            _, inverse = unique_rows(np.concatenate((vertex_keys, corner_keys)))
            vertex_of = np.empty(len(vertex_keys) + len(corner_keys), dtype=np.intp)
            vertex_of[inverse[:len(vertex_keys)]] = np.arange(len(vertex_keys))
            index = vertex_of[inverse[len(vertex_keys):]]
        fans, start = [], 0
        for P, _ in rings:
            n, r = P.shape[:2]
            idx = index[start:start + n * r].reshape(n, r)
            start += n * r
            apex = np.broadcast_to(idx[:, :1], (n, r - 2))
            fans.append(np.stack((apex, idx[:, 1:-1], idx[:, 2:]), axis=-1).reshape(-1, 3))
        return np.concatenate(fans)


__all__ = ["ZonotopeBoundary"]
