"""The exact torque-limit set of CoM accelerations (a zonotope) against truth from outside.

Every test runs twice: on the compiled kernel (``feasible/_zonotope_kernel.c``) and on the numpy code
(``test_zonotope_kernel.py`` compares the two directly).

Brute force over the 2^k corners of the torque box (Go2, Solo12: k = 12; Panda; the paper's planar
chains), scipy (``linprog`` support values, ``ConvexHull`` volumes, areas and facets, ``HalfspaceIntersection``
for the level cut) and pycapacity's hyper-plane shifting method for the facets. The robots and states
are real ones: the session's ``robots`` and ``analyzer.compute``'s ``Jtau``, ``center`` and ``matrix``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection

from comanip_ros import Contact, ManipulabilityAnalyzer, RobotModel
from comanip_ros.feasible import zonotope as zonotope_module
from comanip_ros.core.robots import PRESETS
from comanip_ros.feasible.zonotope import ConvexPolygon, TorqueZonotope, Zonogon, clean_generators, torque_zonotope
from conftest import require_zonotope_kernel
from oracle import consistent_velocity
from planar import planar_chain_urdf
from states import perturbed, planar_robot, robot_states

try:  # (not pytest.importorskip: a module-level skip makes colcon test's launch_testing plugin drop the folder)
    import pycapacity.algorithms as pycapacity
except ImportError:
    pycapacity = None
needs_pycapacity = pytest.mark.skipif(pycapacity is None, reason="pycapacity (the test extra: python3 -m pip "
                                      "install -e '.[test]') is the independent truth of these checks")


@pytest.fixture(autouse=True, params=["compiled", "numpy"])
def zonotope_code(request, monkeypatch) -> str:
    """Which code of feasible/zonotope.py the test runs on: the compiled kernel or the numpy code."""
    if request.param == "numpy":
        monkeypatch.setattr(zonotope_module, "_kernel", None)
    else:
        require_zonotope_kernel()
    return request.param


# ---------------------------------------------------------------------------------------------- truth


def box_corners(Jtau: np.ndarray, tau_max: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Every corner of the torque box mapped to a CoM acceleration (2^k x dim)."""
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=Jtau.shape[1])))
    return center + (signs * tau_max) @ Jtau.T


def lp_support(Jtau: np.ndarray, tau_max: np.ndarray, center: np.ndarray, d: np.ndarray) -> float:
    """``max d . (center + Jtau tau)`` over the box, by linear programming."""
    # In units of the limits (s = tau / tau_max in [-1, 1]) and with tight tolerances: the default
    # ones leave 1e-6 relative errors on robots with small generators.
    res = linprog(-(d @ (Jtau * tau_max)), bounds=(-1.0, 1.0), method="highs",
                  options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
    assert res.status == 0
    return float(d @ center - res.fun)


def assert_same_points(a: np.ndarray, b: np.ndarray, tol: float) -> None:
    """The same set of points (each within ``tol`` of one of the other set, same count)."""
    assert a.shape == b.shape, (a.shape, b.shape)
    gap = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2))
    assert gap.min(axis=1).max() <= tol
    assert gap.min(axis=0).max() <= tol


def distinct_rows(X: np.ndarray, tol: float) -> np.ndarray:
    """The rows of ``X`` without near-repeats (first occurrence kept)."""
    kept: list[np.ndarray] = []
    for row in X:
        if not any(np.abs(row - k).max() <= tol for k in kept):
            kept.append(row)
    return np.array(kept)


def assert_same_halfspaces(n1, b1, n2, b2, tol: float) -> None:
    """Two lists of half-spaces ``n . x <= b`` (unit n) are the same set, repeats aside."""
    h1 = distinct_rows(np.column_stack((n1, b1)), tol)
    h2 = distinct_rows(np.column_stack((n2, b2)), tol)
    assert len(h1) == len(h2)
    gap = np.abs(h1[:, None, :] - h2[None, :, :]).max(axis=2)
    assert gap.min(axis=1).max() <= tol and gap.min(axis=0).max() <= tol


def parallel_pair_normal(G: np.ndarray, n: np.ndarray) -> bool:
    """Whether ``n`` is orthogonal to exactly two generators (columns of ``G``) and they are parallel."""
    lengths = np.linalg.norm(G, axis=0)
    zero = np.flatnonzero(np.abs(n @ G) <= 1e-9 * lengths)
    return len(zero) == 2 and np.linalg.norm(np.cross(G[:, zero[0]], G[:, zero[1]])) <= 1e-9 * lengths[zero].prod()


def hull_section(corners: np.ndarray) -> np.ndarray:
    """Vertices (2-D, counter-clockwise) of the convex hull of ``corners`` cut by the plane z = 0
    (empty when the plane misses it), from qhull's facets and scipy's half-space intersection."""
    eq = ConvexHull(corners).equations  # A x + b <= 0 inside
    A2, b = eq[:, :2], eq[:, 3]
    norms = np.linalg.norm(A2, axis=1)
    # Chebyshev centre of {A2 y + b <= 0}: max r such that A2 y + r |A2| <= -b.
    res = linprog([0.0, 0.0, -1.0], A_ub=np.column_stack((A2, norms)), b_ub=-b,
                  bounds=[(None, None), (None, None), (0.0, None)], method="highs")
    if res.status != 0 or res.x[2] <= 1e-9:
        return np.zeros((0, 2))
    points = HalfspaceIntersection(np.column_stack((A2, b)), res.x[:2]).intersections
    return points[ConvexHull(points).vertices]


def polygon_guaranteed(vertices: np.ndarray) -> float:
    """Minimum over the edges of a 2-D convex polygon of the origin's signed distance to the edge's line."""
    eq = ConvexHull(vertices).equations  # unit normal n, offset b: n . x + b <= 0 inside
    return float((-eq[:, 2]).min())


def ellipsoid_quadratic(A: np.ndarray, d: np.ndarray) -> np.ndarray:
    return np.einsum("ij,jk,ik->i", d, np.linalg.inv(A), d)


# ---------------------------------------------------------------------------------------------- states


def evaluate(robot, contacts, q, v, weighting="torque_limits", tau_scale: float = 1.0):
    e = ManipulabilityAnalyzer(robot, contacts, weighting).compute(q, v)
    tau_max = tau_scale * robot.torque_limits()
    return e, tau_max, torque_zonotope(e.Jtau, tau_max, e.center, e.matrix)


# ---------------------------------------------------------------------------------------------- 3-D: brute force


@pytest.mark.parametrize("name", ["go2", "solo12", "panda"])
def test_support_facets_and_vertices_equal_the_box_corners(robots, rng, name):
    for robot, contacts, q, v in robot_states(robots, name, rng, 3):
        e, tau_max, z = evaluate(robot, contacts, q, v)
        corners = box_corners(e.Jtau, tau_max, e.center)
        scale = float(np.abs(corners - e.center).max())
        d = rng.normal(size=(60, 3))
        np.testing.assert_allclose(z.support(d), (d @ corners.T).max(axis=1), rtol=0, atol=1e-9 * scale)
        # Every facet touches the set and bounds it.
        reach = (z.normals @ corners.T).max(axis=1)
        np.testing.assert_allclose(z.offsets, reach, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(np.linalg.norm(z.normals, axis=1), 1.0, atol=1e-12)
        assert z.rank == 3
        m = len(z.generators)
        assert len(z.normals) == m * (m - 1) and len(z.vertices) == m * (m - 1) + 2  # general position
        hull = ConvexHull(corners)
        assert_same_points(z.vertices, corners[hull.vertices], 1e-9 * scale)
        assert np.all(z.contains(corners, tol=1e-9 * scale))


@pytest.mark.parametrize("name", ["go2", "solo12", "panda"])
def test_volume_projection_and_boundary_equal_the_hull(robots, rng, name):
    for robot, contacts, q, v in robot_states(robots, name, rng, 3):
        e, tau_max, z = evaluate(robot, contacts, q, v)
        corners = box_corners(e.Jtau, tau_max, e.center)
        hull = ConvexHull(corners)
        assert z.volume == pytest.approx(hull.volume, rel=1e-9)
        flat = ConvexHull(corners[:, :2])
        assert z.horizontal_area == pytest.approx(flat.volume, rel=1e-9)
        scale = float(np.abs(corners - e.center).max())
        assert_same_points(z.horizontal.vertices, corners[flat.vertices, :2], 1e-9 * scale)
        assert ConvexPolygon(z.horizontal.vertices).area == pytest.approx(flat.volume, rel=1e-9)  # CCW
        assert z.horizontal.guaranteed_acceleration == pytest.approx(
            polygon_guaranteed(corners[flat.vertices, :2]), rel=1e-9, abs=1e-9 * scale)
        # The triangles close the surface, face outwards and enclose the volume.
        V, T = z.vertices, z.triangles
        a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
        area_vectors = np.cross(b - a, c - a) / 2
        assert np.abs(area_vectors.sum(axis=0)).max() <= 1e-9 * scale**2
        assert np.all(np.einsum("ij,ij->i", area_vectors, (a + b + c) / 3 - e.center) > 0)
        assert np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6 == pytest.approx(hull.volume, rel=1e-9)
        assert len(T) == 2 * len(z.normals)  # two per parallelogram
        # Each triangle lies in one facet plane.
        unit = area_vectors / np.linalg.norm(area_vectors, axis=1)[:, None]
        best = np.argmax(unit @ z.normals.T, axis=1)
        np.testing.assert_allclose(np.einsum("ij,ij->i", unit, z.normals[best]), 1.0, atol=1e-9)
        np.testing.assert_allclose(np.einsum("ij,ij->i", a, z.normals[best]), z.offsets[best], atol=1e-9 * scale)


@pytest.mark.parametrize("name", ["go2", "solo12"])
def test_level_cut_equals_the_hull_section(robots, rng, name):
    for robot, contacts, q, v in robot_states(robots, name, rng, 4):
        e, tau_max, z = evaluate(robot, contacts, q, v)
        corners = box_corners(e.Jtau, tau_max, e.center)
        truth = hull_section(corners)
        assert len(truth) >= 3  # standing robots can hold their CoM height
        scale = float(np.abs(corners - e.center).max())
        cut = z.level_cut
        assert not cut.is_empty
        assert_same_points(cut.vertices, truth, 1e-8 * scale)
        assert cut.area == pytest.approx(ConvexHull(truth).volume, rel=1e-9)
        assert cut.area > 0
        assert cut.guaranteed_acceleration == pytest.approx(polygon_guaranteed(truth), rel=1e-9, abs=1e-9 * scale)
        on_plane = np.column_stack((cut.vertices, np.zeros(len(cut.vertices))))
        assert np.all(z.contains(on_plane, tol=1e-9 * scale))


@pytest.mark.parametrize("along_an_edge", [False, True])
def test_level_cut_through_a_vertex_or_along_an_edge(robots, rng, along_an_edge):
    """The plane through a vertex of the set, or along one of its edges (a horizontal generator), is
    where the cut's vertices are not plain edge crossings; the result still equals the hull's section."""
    robot, contacts, q, v = robot_states(robots, "go2", rng, 2)[1]
    e = ManipulabilityAnalyzer(robot, contacts).compute(q, v)
    tau_max = robot.torque_limits()
    J = e.Jtau.copy()
    d = np.array([0.6, 0.8, 0.0])  # a horizontal direction: its support point is halfway up
    if along_an_edge:
        J[2, 4] = 0.0  # generator 4 horizontal ...
        d = np.cross(J[:, 4], [0.0, 0.0, 1.0])  # ... and orthogonal to d: d's support is an edge along it
    signs = np.sign(d @ J)
    if along_an_edge:
        signs[4] = 0.0  # d . g_4 = 0 (up to round-off): the middle of the edge
    support = e.center + J @ (signs * tau_max)  # a vertex, or the middle of that edge
    center = e.center - [0.0, 0.0, support[2]]  # lifted or lowered onto the plane
    z = torque_zonotope(J, tau_max, center, e.matrix)
    corners = box_corners(J, tau_max, center)
    truth = hull_section(corners)
    scale = float(np.abs(corners - center).max())
    assert z._cut_by_facet_lines() is None  # the facets' corners are used here
    assert_same_points(z.level_cut.vertices, truth, 1e-8 * scale)
    assert z.level_cut.area == pytest.approx(ConvexHull(truth).volume, rel=1e-9)
    assert z.level_cut.guaranteed_acceleration == pytest.approx(polygon_guaranteed(truth), rel=1e-9)

    def is_cut_vertex(point):
        return np.abs(z.level_cut.vertices - point).max(axis=1).min() <= 1e-8 * scale

    if along_an_edge:  # both ends of the edge
        half_edge = J[:2, 4] * tau_max[4]
        assert is_cut_vertex(support[:2] + half_edge) and is_cut_vertex(support[:2] - half_edge)
    else:
        assert is_cut_vertex(support[:2])


def test_level_cut_is_empty_when_the_torques_cannot_hold_the_height(robots, rng):
    robot, contacts, q, v = robot_states(robots, "go2", rng, 1)[0]
    e, tau_max, z = evaluate(robot, contacts, q, v, tau_scale=0.02)
    corners = box_corners(e.Jtau, tau_max, e.center)
    assert corners[:, 2].max() < 0.0  # brute force: every torque of the box lets the CoM fall
    assert len(hull_section(corners)) == 0
    cut = z.level_cut
    assert cut.is_empty and cut.area == 0.0 and cut.guaranteed_acceleration == -math.inf
    assert z.horizontal_area > 0.0 and z.volume > 0.0  # the set itself is still there


def test_guaranteed_acceleration_is_negative_when_the_origin_is_outside(robots, rng):
    robot, contacts, q, v = robot_states(robots, "go2", rng, 1)[0]
    e, tau_max, _ = evaluate(robot, contacts, q, v)
    shifted = e.center + np.array([40.0, -25.0, 0.0])  # far beyond any torque's reach sideways
    z = torque_zonotope(e.Jtau, tau_max, shifted, e.matrix)
    corners = box_corners(e.Jtau, tau_max, shifted)
    flat = ConvexHull(corners[:, :2])
    expected = polygon_guaranteed(corners[flat.vertices, :2])
    assert expected < 0.0
    assert z.horizontal.guaranteed_acceleration == pytest.approx(expected, rel=1e-9)
    truth = hull_section(corners)
    assert z.level_cut.guaranteed_acceleration == pytest.approx(polygon_guaranteed(truth), rel=1e-9)
    assert not z.horizontal.contains(np.zeros(2))


# ---------------------------------------------------------------------------------------------- 3-D: humanoids


@pytest.mark.parametrize("name", ["talos", "g1"])
def test_support_equals_linear_programming_on_humanoids(robots, rng, name):
    for robot, contacts, q, v in robot_states(robots, name, rng, 2, scale=0.05):
        e, tau_max, z = evaluate(robot, contacts, q, v)
        for d in rng.normal(size=(6, 3)):
            assert z.support(d) == pytest.approx(lp_support(e.Jtau, tau_max, e.center, d), rel=1e-9, abs=1e-9)
        # Facet offsets are support values; horizontal projection by LP in horizontal directions.
        for f in rng.choice(len(z.normals), 4, replace=False):
            assert z.offsets[f] == pytest.approx(lp_support(e.Jtau, tau_max, e.center, z.normals[f]), rel=1e-9)
        for angle in rng.uniform(0, 2 * math.pi, 4):
            d = np.array([math.cos(angle), math.sin(angle)])
            expected = lp_support(e.Jtau, tau_max, e.center, np.append(d, 0.0))
            assert (z.horizontal.vertices @ d).max() == pytest.approx(expected, rel=1e-9)
        # Vertices are points of the set on its boundary (each supports some facet it lies on).
        scale = float(np.abs(z.vertices - e.center).max())
        assert np.all(z.contains(z.vertices, tol=1e-9 * scale))
        on_facet = np.abs(z.vertices @ z.normals.T - z.offsets) <= 1e-9 * scale
        assert np.all(on_facet.sum(axis=1) >= 3)  # a vertex is a corner of at least three facets


@needs_pycapacity
@pytest.mark.parametrize("name", ["go2", "talos", "g1"])
def test_facets_equal_pycapacity_hyper_plane_shifting(robots, rng, name):
    """The standing state (Talos's and G1's have exactly parallel generators: left and right leg
    joints) and a perturbed one."""
    for robot, contacts, q, v in robot_states(robots, name, rng, 2, scale=0.05):
        e, tau_max, z = evaluate(robot, contacts, q, v)
        H, d = pycapacity.hyper_plane_shift_method(e.Jtau, -tau_max, tau_max)
        H, d = np.asarray(H), np.asarray(d).reshape(-1)
        # pycapacity may take two exactly parallel generators for a plane (its rank test sees 2), and
        # then an arbitrary normal to both: a supporting plane, not a facet. Check and drop those.
        spurious = np.array([parallel_pair_normal(e.Jtau * tau_max, n) for n in H], dtype=bool)
        np.testing.assert_allclose(d[spurious], z.support(H[spurious]) - H[spurious] @ e.center, rtol=1e-9)
        H, d = H[~spurious], d[~spurious]
        scale = float(np.abs(z.offsets - z.normals @ e.center).max())
        # Ours are around cddot_vg, pycapacity's around 0: compare n . x <= b - n . c.
        assert_same_halfspaces(z.normals, (z.offsets - z.normals @ e.center) / scale, H, d / scale, 1e-9)


# ---------------------------------------------------------------------------------------------- properties


@pytest.mark.parametrize("name", ["talos", "go2", "g1", "solo12", "panda"])
def test_the_torque_limit_ellipsoid_contains_the_zonotope_and_is_not_absurdly_loose(robots, rng, name):
    for robot, contacts, q, v in robot_states(robots, name, rng, 2, scale=0.05):
        e, tau_max, z = evaluate(robot, contacts, q, v)
        d = z.vertices - e.center
        quadratic = ellipsoid_quadratic(e.matrix, d)
        assert z.s_out == pytest.approx(math.sqrt(quadratic.max()), rel=1e-9)
        assert z.s_out <= 1.0 + 1e-9
        assert all(e.contains(x) for x in z.vertices[:: max(1, len(z.vertices) // 50)])
        assert z.rank == 3 and z.s_in > 0.0
        assert z.s_in <= z.s_out
        # ... and not too large: the box holds every torque of normalised norm sum (tau_i / tau_max_i)^2 <= 1,
        # which is the W-ball of radius 1 / sqrt(k) of (17), so c + E / sqrt(k) lies in Z (a theorem).
        k = robot.num_actuated
        assert z.s_in >= (1.0 - 1e-9) / math.sqrt(k)
        # The same per direction, from the generators alone: sum_i |d . g_i| >= sqrt(d^T A d / k) (Cauchy-Schwarz).
        d = rng.normal(size=(200, 3))
        reach = np.abs(d @ (e.Jtau * tau_max)).sum(axis=1)
        assert np.all(reach >= np.sqrt(np.einsum("ij,jk,ik->i", d, e.matrix, d) / k) * (1 - 1e-9))
        # c + s_in E is inside Z and touches it: its extreme point along the binding facet is on it.
        ratios = (z.offsets - z.normals @ e.center) / np.sqrt(np.einsum("ij,jk,ik->i", z.normals, e.matrix, z.normals))
        f = int(np.argmin(ratios))
        n = z.normals[f]
        extreme = e.matrix @ n / math.sqrt(n @ e.matrix @ n)
        assert z.contains(e.center + z.s_in * (1 - 1e-9) * extreme)
        assert not z.contains(e.center + z.s_in * (1 + 1e-6) * extreme)
        directions = rng.normal(size=(200, 3))
        widths = z.support(directions) - directions @ e.center
        ellipse = np.sqrt(np.einsum("ij,jk,ik->i", directions, e.matrix, directions))
        assert np.all(z.s_in * ellipse <= widths * (1 + 1e-9))
        assert np.all(widths <= z.s_out * ellipse * (1 + 1e-9))


def test_s_in_and_s_out_equal_the_brute_force_ones(robots, rng):
    for robot, contacts, q, v in robot_states(robots, "go2", rng, 3):
        e, tau_max, z = evaluate(robot, contacts, q, v)
        corners = box_corners(e.Jtau, tau_max, e.center)
        assert z.s_out == pytest.approx(math.sqrt(ellipsoid_quadratic(e.matrix, corners - e.center).max()), rel=1e-9)
        eq = ConvexHull(corners).equations
        n, b = eq[:, :3], -eq[:, 3]
        s_in = ((b - n @ e.center) / np.sqrt(np.einsum("ij,jk,ik->i", n, e.matrix, n))).min()
        assert z.s_in == pytest.approx(s_in, rel=1e-9)


def test_the_unscaled_weighting_ellipsoid_leaves_part_of_the_zonotope_out(robots, rng):
    """Without the factor k of (17) the ellipsoid does not contain the set: s_out > 1."""
    outside = 0
    for robot, contacts, q, v in robot_states(robots, "go2", rng, 3):
        _, _, z = evaluate(robot, contacts, q, v, weighting="torque_limits_unscaled")
        outside += z.s_out > 1.0 + 1e-6
        assert z.s_out <= math.sqrt(robot.num_actuated) * (1 + 1e-9)  # that factor is the most it can miss by
    assert outside > 0


@pytest.mark.parametrize("name", ["go2", "talos"])
def test_velocity_and_gravity_translate_the_set_and_change_nothing_else(robots, rng, name):
    preset, robot = PRESETS[name], robots[name]
    weightless = preset.load()
    weightless.model.gravity.linear = np.zeros(3)
    q = perturbed(robot, preset.standing_configuration(robot), rng, 0.05)
    runs = []
    for model, v in ((robot, np.zeros(robot.nv)), (robot, consistent_velocity(robot, preset.contacts, q, rng, 1.0)),
                     (weightless, consistent_velocity(robot, preset.contacts, q, rng, 1.0))):
        e = ManipulabilityAnalyzer(model, preset.contacts).compute(q, v)
        runs.append((e, torque_zonotope(e.Jtau, model.torque_limits(), e.center, e.matrix)))
    (e0, z0) = runs[0]
    for e, z in runs[1:]:
        assert np.linalg.norm(e.center - e0.center) > 1e-3  # it did move
        np.testing.assert_allclose(z.generators, z0.generators, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(z.normals, z0.normals, atol=1e-10)
        np.testing.assert_allclose(z.offsets - z.normals @ e.center, z0.offsets - z0.normals @ e0.center,
                                   rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(z.vertices - e.center, z0.vertices - e0.center, rtol=1e-10, atol=1e-9)
        assert z.volume == pytest.approx(z0.volume, rel=1e-10)
        assert z.horizontal_area == pytest.approx(z0.horizontal_area, rel=1e-10)
        assert z.s_in == pytest.approx(z0.s_in, rel=1e-9) and z.s_out == pytest.approx(z0.s_out, rel=1e-9)
        np.testing.assert_allclose(z.horizontal.vertices - e.center[:2], z0.horizontal.vertices - e0.center[:2],
                                   atol=1e-9)


@pytest.mark.parametrize("name", ["talos", "go2", "g1", "solo12"])
def test_the_level_cut_lies_in_the_projection(robots, rng, name):
    for robot, contacts, q, v in robot_states(robots, name, rng, 3, scale=0.05):
        _, _, z = evaluate(robot, contacts, q, v)
        cut, shadow = z.level_cut, z.horizontal
        assert not cut.is_empty and cut.area > 0.0
        assert cut.area <= shadow.area * (1 + 1e-12)
        assert cut.guaranteed_acceleration <= shadow.guaranteed_acceleration + 1e-9
        scale = float(np.abs(shadow.vertices - shadow.center).max())
        assert np.all(shadow.contains(cut.vertices, tol=1e-9 * scale))
        # The cut's vertices are on the zonotope's boundary, in the plane.
        points = np.column_stack((cut.vertices, np.zeros(len(cut.vertices))))
        slack = (z.offsets[:, None] - z.normals @ points.T).min(axis=0)
        np.testing.assert_allclose(slack, 0.0, atol=1e-9 * scale)


# ---------------------------------------------------------------------------------------------- planar robots


@pytest.mark.parametrize("links", [4, 5, 7, 10])
@pytest.mark.parametrize("end_fixed", [False, True])
def test_planar_chains_get_their_zonogon(links, end_fixed, rng):
    robot = planar_robot(links)
    contacts = (Contact("tip", "point"),) if end_fixed else ()
    analyzer = ManipulabilityAnalyzer(robot, contacts, "torque_limits")
    tau_max = rng.uniform(0.5, 2.0, robot.num_actuated)  # arbitrary limits, as in Fig. 1
    for _ in range(2):
        q = robot.random_configuration(rng)
        v = consistent_velocity(robot, contacts, q, rng, scale=0.5)
        e = analyzer.compute(q, v)
        A = (e.Jtau * (robot.num_actuated * tau_max**2)) @ e.Jtau.T  # (17) for these limits
        z = torque_zonotope(e.Jtau[:2], tau_max, e.center[:2], A[:2, :2])
        assert isinstance(z, Zonogon) and z.rank == 2
        corners = box_corners(e.Jtau[:2], tau_max, e.center[:2])
        hull = ConvexHull(corners)
        scale = float(np.abs(corners - e.center[:2]).max())
        d = rng.normal(size=(40, 2))
        np.testing.assert_allclose(z.support(d), (d @ corners.T).max(axis=1), atol=1e-10 * scale)
        assert z.area == pytest.approx(hull.volume, rel=1e-9)
        assert_same_points(z.vertices, corners[hull.vertices], 1e-9 * scale)
        assert ConvexPolygon(z.vertices).area == pytest.approx(hull.volume, rel=1e-9)  # counter-clockwise
        np.testing.assert_allclose(z.offsets, (z.normals @ corners.T).max(axis=1), atol=1e-9 * scale)
        assert z.guaranteed_acceleration == pytest.approx(polygon_guaranteed(corners[hull.vertices]), abs=1e-9 * scale)
        assert 0.0 < z.s_in <= z.s_out <= 1.0 + 1e-9
        assert z.s_out == pytest.approx(math.sqrt(ellipsoid_quadratic(A[:2, :2], corners - e.center[:2]).max()),
                                        rel=1e-9)
        # The same chain given in 3-D: a flat zonotope in the plane z = 0, which is its own level cut.
        flat = torque_zonotope(e.Jtau, tau_max, e.center, A)
        assert flat.rank == 2 and flat.volume == 0.0
        assert_same_points(flat.vertices[:, :2], z.vertices, 1e-9 * scale)
        np.testing.assert_allclose(flat.vertices[:, 2], 0.0, atol=1e-12)
        assert flat.horizontal_area == pytest.approx(z.area, rel=1e-9)
        assert flat.level_cut.area == pytest.approx(z.area, rel=1e-9)
        assert_same_points(flat.level_cut.vertices, z.vertices, 1e-9 * scale)
        assert flat.level_cut.guaranteed_acceleration == pytest.approx(z.guaranteed_acceleration, abs=1e-9 * scale)
        assert np.all(flat.contains(np.column_stack((corners, np.zeros(len(corners)))), tol=1e-9 * scale))
        assert not flat.contains(np.array([*e.center[:2], 1e-3 * scale]))
        assert flat.s_out == pytest.approx(z.s_out, rel=1e-9) and flat.s_in == pytest.approx(z.s_in, rel=1e-9)
        assert len(flat.triangles) == 2 * (len(flat.vertices) - 2)  # a fan on each side
        # Lifted off the plane z = 0, it has no level cut at all.
        lifted = torque_zonotope(e.Jtau, tau_max, e.center + [0.0, 0.0, 0.5], A)
        assert lifted.level_cut.is_empty and lifted.horizontal_area == pytest.approx(z.area, rel=1e-9)


# ---------------------------------------------------------------------------------------------- degenerate cases


@pytest.fixture
def go2_state(robots, rng):
    robot, contacts, q, v = robot_states(robots, "go2", rng, 2)[1]
    e = ManipulabilityAnalyzer(robot, contacts).compute(q, v)
    return e, robot.torque_limits()


def same_set(z1: TorqueZonotope, z2: TorqueZonotope, scale: float) -> None:
    assert z1.rank == z2.rank and len(z1.generators) == len(z2.generators)
    assert_same_points(z1.vertices, z2.vertices, 1e-9 * scale)
    assert z1.volume == pytest.approx(z2.volume, rel=1e-9)
    assert_same_halfspaces(z1.normals, z1.offsets / scale, z2.normals, z2.offsets / scale, 1e-9)
    assert z1.level_cut.area == pytest.approx(z2.level_cut.area, rel=1e-9)
    assert z1.horizontal_area == pytest.approx(z2.horizontal_area, rel=1e-9)


def test_zero_and_negligible_generators_are_dropped(go2_state):
    e, tau_max = go2_state
    J = np.column_stack((e.Jtau[:, :5], np.zeros(3), e.Jtau[:, 5:], 1e-13 * e.Jtau[:, :1]))
    limits = np.concatenate((tau_max[:5], [7.0], tau_max[5:], [1.0]))
    z = torque_zonotope(J, limits, e.center, e.matrix)
    reference = torque_zonotope(e.Jtau, tau_max, e.center, e.matrix)
    assert len(z.generators) == len(tau_max)
    same_set(z, reference, float(np.abs(reference.vertices - e.center).max()))
    zero_limits = torque_zonotope(e.Jtau, np.where(np.arange(len(tau_max)) < 3, 0.0, tau_max), e.center)
    assert len(zero_limits.generators) == len(tau_max) - 3
    np.testing.assert_array_equal(clean_generators((J * limits).T), (e.Jtau * tau_max).T)


def test_parallel_generators_merge_into_one(go2_state):
    e, tau_max = go2_state
    # Joint 0's column again (same direction) and negated (opposite): as one joint of the summed limit.
    J = np.column_stack((e.Jtau, 2.0 * e.Jtau[:, 0], -e.Jtau[:, 0]))
    limits = np.concatenate((tau_max, [0.5 * tau_max[0], 0.25 * tau_max[0]]))
    z = torque_zonotope(J, limits, e.center, e.matrix)
    merged = tau_max.copy()
    merged[0] *= 1.0 + 1.0 + 0.25
    reference = torque_zonotope(e.Jtau, merged, e.center, e.matrix)
    same_set(z, reference, float(np.abs(reference.vertices - e.center).max()))
    np.testing.assert_allclose(z.generators, clean_generators((J * limits).T), rtol=1e-12)
    np.testing.assert_allclose(z.generators[0], merged[0] * e.Jtau[:, 0], rtol=1e-12)  # along the first
    corners = box_corners(J, limits, e.center)  # 2^14: still brute force
    assert z.volume == pytest.approx(ConvexHull(corners).volume, rel=1e-9)
    assert_same_points(z.vertices, corners[ConvexHull(corners).vertices], 1e-9 * float(np.abs(corners).max()))


def test_merging_the_same_parallel_pairs_again_takes_each_sets_own_lengths(go2_state):
    """How parallel generators merge is worked out once per pattern of parallel pairs (and reused); the
    merged lengths are each set's own."""
    e, tau_max = go2_state
    for scale in (1.0, 0.3, -2.0, 1.0):
        J = np.column_stack((e.Jtau, scale * e.Jtau[:, 2]))
        limits = np.concatenate((tau_max, [tau_max[2]]))
        z = torque_zonotope(J, limits, e.center, e.matrix)
        merged = tau_max.copy()
        merged[2] *= 1.0 + abs(scale)
        reference = torque_zonotope(e.Jtau, merged, e.center, e.matrix)
        same_set(z, reference, float(np.abs(reference.vertices - e.center).max()))
        np.testing.assert_allclose(z.generators, clean_generators((J * limits).T), rtol=1e-12)
        assert z.s_in == pytest.approx(reference.s_in, rel=1e-9) and z.s_out == pytest.approx(reference.s_out, rel=1e-9)


def test_s_in_and_s_out_of_a_flat_or_nearly_flat_ellipsoid(go2_state):
    """An ellipsoid flat along u (A u = 0) or within ZERO_EIGENVALUE_RTOL of it: facets it is flat along
    would not bound s_in, and s_out is inf (the set leaves its span). Slightly thicker it is a thin full
    ellipsoid (the positive definite path). Against the brute-force values."""
    e, tau_max = go2_state
    corners = box_corners(e.Jtau, tau_max, e.center)
    eq = ConvexHull(corners).equations
    n, b = eq[:, :3], -eq[:, 3]
    u = np.array([0.6, 0.0, 0.8])
    P = np.eye(3) - np.outer(u, u)
    flat = P @ e.matrix @ P
    for eps, thin in ((0.0, False), (1e-14, False), (1e-9, True)):
        A = flat + eps * np.trace(flat) * np.outer(u, u)
        z = torque_zonotope(e.Jtau, tau_max, e.center, A)
        extent2 = np.einsum("ij,jk,ik->i", n, A, n)
        bounding = extent2 > zonotope_module.ZERO_EIGENVALUE_RTOL * np.trace(A)
        assert z.s_in == pytest.approx(((b - n @ e.center)[bounding] / np.sqrt(extent2[bounding])).min(), rel=1e-9)
        if thin:
            # About 1e9 between the largest and the smallest eigenvalue: round-off of that order times eps.
            assert z.s_out == pytest.approx(math.sqrt(ellipsoid_quadratic(A, corners - e.center).max()), rel=1e-6)
        else:
            assert z.s_out == math.inf


def test_generators_parallel_only_in_the_horizontal_projection(go2_state):
    e, tau_max = go2_state
    J = e.Jtau.copy()
    J[:2, 1] = -0.7 * J[:2, 0]  # same horizontal direction, another vertical part
    J[2, 1] = J[2, 0] + 0.3 * np.abs(J).max()
    z = torque_zonotope(J, tau_max, e.center, e.matrix)
    corners = box_corners(J, tau_max, e.center)
    flat = ConvexHull(corners[:, :2])
    scale = float(np.abs(corners - e.center).max())
    assert len(z.generators) == len(tau_max) and len(z.horizontal.generators) == len(tau_max) - 1
    assert z.horizontal_area == pytest.approx(flat.volume, rel=1e-9)
    assert_same_points(z.horizontal.vertices, corners[flat.vertices, :2], 1e-9 * scale)
    assert z.horizontal.guaranteed_acceleration == pytest.approx(
        polygon_guaranteed(corners[flat.vertices, :2]), rel=1e-9)


@needs_pycapacity
def test_three_generators_in_one_plane_make_a_zonogon_facet(go2_state, rng):
    e, tau_max = go2_state
    J = e.Jtau[:, :7].copy()
    J[:, 2] = 0.6 * J[:, 0] - 1.3 * J[:, 1]  # g_0, g_1, g_2 coplanar (and g_3 + g_4, g_5 too)
    J[:, 5] = 0.2 * J[:, 3] + 0.9 * J[:, 4]
    limits = tau_max[:7]
    z = torque_zonotope(J, limits, e.center, None)
    corners = box_corners(J, limits, e.center)
    hull = ConvexHull(corners)
    scale = float(np.abs(corners - e.center).max())
    assert_same_points(z.vertices, corners[hull.vertices], 1e-9 * scale)
    assert z.volume == pytest.approx(hull.volume, rel=1e-9)
    m = len(z.generators)
    assert len(z.normals) == m * (m - 1) - 2 * 2 * (3 - 1)  # each coplanar triple's 3 pairs are one plane
    np.testing.assert_allclose(z.offsets, (z.normals @ corners.T).max(axis=1), atol=1e-9 * scale)
    H, d = pycapacity.hyper_plane_shift_method(J, -limits, limits)
    assert_same_halfspaces(z.normals, (z.offsets - z.normals @ e.center) / scale, np.asarray(H),
                           np.asarray(d).reshape(-1) / scale, 1e-7)
    truth = hull_section(corners)
    if len(truth):
        assert_same_points(z.level_cut.vertices, truth, 1e-8 * scale)
    else:
        assert z.level_cut.is_empty
    V, T = z.vertices, z.triangles
    a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    assert np.abs(np.cross(b - a, c - a).sum(axis=0)).max() <= 1e-9 * scale**2
    assert np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6 == pytest.approx(hull.volume, rel=1e-9)


def test_vertices_without_the_fan_frame(go2_state):
    """A generator orthogonal to the fan frame's direction q makes the vertex enumeration take the
    facets' corners instead: same answer."""
    e, tau_max = go2_state
    J = e.Jtau.copy()
    q = zonotope_module.FAN_Q
    J[:, 3] -= (q @ J[:, 3]) * q  # now q . g_3 = 0
    z = torque_zonotope(J, tau_max, e.center, e.matrix)
    assert z.vertex_signs is None
    corners = box_corners(J, tau_max, e.center)
    hull = ConvexHull(corners)
    scale = float(np.abs(corners - e.center).max())
    assert_same_points(z.vertices, corners[hull.vertices], 1e-9 * scale)
    V, T = z.vertices, z.triangles
    assert np.einsum("ij,ij->i", V[T[:, 0]], np.cross(V[T[:, 1]], V[T[:, 2]])).sum() / 6 == pytest.approx(
        hull.volume, rel=1e-9)
    assert z.s_out == pytest.approx(math.sqrt(ellipsoid_quadratic(e.matrix, corners - e.center).max()), rel=1e-9)


def test_rank_two_tilted_plane_cuts_in_a_segment(rng):
    robot = planar_robot(5)
    e = ManipulabilityAnalyzer(robot, ()).compute(robot.random_configuration(rng))
    tau_max = robot.torque_limits()
    R = pin.rpy.rpyToMatrix(0.3, -0.5, 0.2)  # the chain's plane, tilted
    J, c = R @ e.Jtau, np.array([0.1, -0.2, 0.05])
    z = torque_zonotope(J, tau_max, c, R @ e.matrix @ R.T)
    corners = box_corners(J, tau_max, c)
    assert z.rank == 2 and z.volume == 0.0
    in_plane = box_corners(e.Jtau[:2], tau_max, np.zeros(2))
    assert_same_points((z.vertices - c) @ R[:, :2], in_plane[ConvexHull(in_plane).vertices], 1e-9)
    assert z.horizontal_area == pytest.approx(ConvexHull(corners[:, :2]).volume, rel=1e-9)
    cut = z.level_cut
    assert len(cut.vertices) == 2 and cut.area == 0.0
    ends = np.column_stack((cut.vertices, np.zeros(2)))
    assert np.all(z.contains(ends, tol=1e-9))
    assert cut.guaranteed_acceleration <= 0.0
    assert len(z.triangles) == 2 * (len(z.vertices) - 2)
    # The ellipse lies in the same plane: the tightness is the planar one. A round ellipsoid sticks out.
    planar = torque_zonotope(e.Jtau[:2], tau_max, np.zeros(2), e.matrix[:2, :2])
    assert z.s_in == pytest.approx(planar.s_in, rel=1e-9) and z.s_out == pytest.approx(planar.s_out, rel=1e-9)
    assert 0.0 < z.s_in and z.s_out <= 1.0 + 1e-9
    round_ = torque_zonotope(J, tau_max, c, np.eye(3))
    assert round_.s_in == 0.0 and round_.s_out == pytest.approx(np.linalg.norm(z.vertices - c, axis=1).max())


def test_rank_one_is_a_segment(go2_state):
    e, tau_max = go2_state
    g = e.Jtau[:, 0]
    J = np.column_stack((g, -3.0 * g, 0.5 * g))
    z = torque_zonotope(J, tau_max[:3], e.center, e.matrix)
    half = np.abs(np.array([1.0, 3.0, 0.5]) * tau_max[:3]).sum() * g
    assert z.rank == 1 and len(z.generators) == 1 and z.volume == 0.0
    assert_same_points(z.vertices, np.stack((e.center - half, e.center + half)), 1e-12)
    assert len(z.triangles) == 0
    assert z.horizontal_area == pytest.approx(0.0, abs=1e-12)
    assert z.horizontal.rank == 1
    assert np.all(z.contains(box_corners(J, tau_max[:3], e.center), tol=1e-9))
    assert not z.contains(e.center + 1e-3 * np.cross(g, [0.3, 0.4, 0.5]))
    assert z.s_in == 0.0
    assert z.s_out == pytest.approx(math.sqrt(ellipsoid_quadratic(e.matrix, half[None]).max()), rel=1e-9)


def test_no_actuated_joint_leaves_a_single_point():
    robot = RobotModel.from_urdf(planar_chain_urdf(2), floating_base=False, passive_joints=("joint1", "joint2"),
                                 gravity=(0.0, 0.0, 0.0))
    e = ManipulabilityAnalyzer(robot, ()).compute(robot.neutral())
    assert e.Jtau.shape == (3, 0)
    z = torque_zonotope(e.Jtau, robot.torque_limits(), e.center, e.matrix)
    assert z.rank == 0 and len(z.generators) == 0
    np.testing.assert_array_equal(z.vertices, e.center[None])
    assert z.volume == 0.0 and z.horizontal_area == 0.0 and len(z.triangles) == 0
    assert z.contains(e.center) and not z.contains(e.center + [0.0, 0.0, 1e-6])
    cut = z.level_cut  # the centre is at z = 0 here: the cut is that point
    assert len(cut.vertices) == 1 and cut.guaranteed_acceleration == pytest.approx(-np.linalg.norm(e.center[:2]))
    assert z.s_out == 0.0 and z.s_in == math.inf
    lifted = torque_zonotope(e.Jtau, [], e.center + [0.0, 0.0, 1.0])
    assert lifted.level_cut.is_empty and lifted.level_cut.guaranteed_acceleration == -math.inf
    planar = torque_zonotope(e.Jtau[:2], [], e.center[:2], e.matrix[:2, :2])
    assert planar.rank == 0 and planar.area == 0.0 and len(planar.vertices) == 1


def test_bad_inputs_are_refused_with_the_culprit_named():
    J = np.ones((3, 2))
    with pytest.raises(ValueError, match="Jtau"):
        torque_zonotope(np.ones((4, 2)), [1, 1], np.zeros(4))
    with pytest.raises(ValueError, match="tau_max"):
        torque_zonotope(J, [1, 1, 1], np.zeros(3))
    with pytest.raises(ValueError, match="non-negative"):
        torque_zonotope(J, [1, -1], np.zeros(3))
    with pytest.raises(ValueError, match="center"):
        torque_zonotope(J, [1, 1], np.zeros(2))
    with pytest.raises(ValueError, match="tau_max must be finite"):
        torque_zonotope(J, [1, np.nan], np.zeros(3))
    with pytest.raises(ValueError, match="A"):
        torque_zonotope(J, [1, 1], np.zeros(3), np.eye(2))
    with pytest.raises(ValueError, match="needs the ellipsoid matrix"):
        torque_zonotope(J, [1, 1], np.zeros(3)).s_out
    for tolerance in (np.nan, -1e-9, 1.0):
        with pytest.raises(ValueError, match="tolerance must be in"):
            torque_zonotope(J, [1, 1], np.zeros(3), tolerance=tolerance)


@pytest.mark.parametrize("cls, dim", [(TorqueZonotope, 3), (Zonogon, 2)])
def test_the_constructors_refuse_what_torque_zonotope_refuses(cls, dim):
    """Non-finite generators, centre or matrix, and a tolerance outside [0, 1): an error naming it,
    not a set quietly without the generator (nan compares false) or a guaranteed acceleration of inf."""
    G, c, A = np.eye(dim), np.zeros(dim), np.eye(dim)
    assert cls(G, c, A).rank == dim
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="generators must be finite"):
            cls(np.vstack((G, np.full(dim, bad))), c, A)
        with pytest.raises(ValueError, match="center must be finite"):
            cls(G, np.full(dim, bad), A)
        with pytest.raises(ValueError, match="matrix must be finite"):
            cls(G, c, np.full((dim, dim), bad))
    with pytest.raises(ValueError, match="tolerance must be in"):
        cls(G, c, A, tolerance=np.nan)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # (numpy's, before the error)
def test_generators_whose_squared_lengths_overflow_are_refused():
    """Lengths beyond about 1e154 m/s^2 overflow when squared: every generator would then count as
    negligible and the set would be its centre alone, silently."""
    z = torque_zonotope(np.diag([1e200, 1.0, 1.0]), np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match="overflows"):
        z.vertices
    assert torque_zonotope(np.diag([1e150, 3e149, 2e149]), np.ones(3), np.zeros(3)).rank == 3  # squares fit


# ---------------------------------------------------------------------------- the result's e.feasible
def test_an_evaluation_gives_its_zonotope_on_request_in_the_world_frame(robots, rng):
    preset = PRESETS["talos"]
    robot = robots["talos"]
    q = preset.standing_configuration(robot)
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.1, -0.2, 0.7)).coeffs()
    e = ManipulabilityAnalyzer(robot, preset.contacts).compute(q, consistent_velocity(robot, preset.contacts, q, rng))
    assert e._feasible is None  # the evaluation did not pay for it
    z = e.feasible
    direct = torque_zonotope(e.Jtau, robot.torque_limits(), e.center, e.matrix)
    assert z.horizontal.area == pytest.approx(direct.horizontal.area, rel=1e-12)
    assert z.level_cut.area == pytest.approx(direct.level_cut.area, rel=1e-12)
    assert z.s_out == pytest.approx(direct.s_out, rel=1e-12) and z.s_out <= 1.0 + 1e-12
    assert e.feasible is z  # computed once
    base = e.in_frame(e.base_rotation)
    assert base.feasible is z  # a world-frame notion, like the horizontal area
    np.testing.assert_allclose(base.Jtau, e.base_rotation.T @ e.Jtau)


def test_the_zonotope_of_a_model_without_torque_limits_names_the_joints():
    from comanip_ros import TorqueLimitError
    from test_model import mixed

    robot = mixed(wheel_limit="", floating_base=False)
    e = ManipulabilityAnalyzer(robot, (), "identity").compute(robot.neutral())  # the ellipsoid needs no limit
    with pytest.raises(TorqueLimitError, match="wheel_joint"):
        e.feasible


def test_the_zonotope_follows_effort_limit_overrides(robots):
    preset = PRESETS["go2"]
    robot = RobotModel.from_urdf(preset.urdf_path(), floating_base=True)
    q = preset.standing_configuration(robot)
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts)
    first = analyzer.compute(q).feasible.horizontal.area
    robot.set_effort_limits({name: 2 * limit for name, limit in zip(robot.actuated_names, robot.torque_limits())})
    assert analyzer.compute(q).feasible.horizontal.area == pytest.approx(4 * first, rel=1e-9)
