"""The paper's properties 2-6: containment of the torque box, what moves the ellipsoid, rotations."""

import itertools
import math

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import Contact, ManipulabilityAnalyzer
from comanip_ros.core.ellipsoid import ellipsoid_norm
from comanip_ros.core.robots import PRESETS
from oracle import consistent_velocity, kkt_com_acceleration


def _box_vertices(k: int) -> np.ndarray:
    return np.array(list(itertools.product((-1.0, 1.0), repeat=k)))


def test_every_torque_box_vertex_maps_inside_torque_limit_ellipsoid(robots, rng):
    """Property 2 and 6 (Go2, k = 12: all 4096 vertices of the box, i.e. of the zonotope)."""
    robot = robots["go2"]
    contacts = PRESETS["go2"].contacts
    scaled = ManipulabilityAnalyzer(robot, contacts, "torque_limits")
    unscaled = ManipulabilityAnalyzer(robot, contacts, "torque_limits_unscaled")
    vertices = _box_vertices(robot.num_actuated) * robot.effort_limits
    outside_unscaled = 0
    for _ in range(5):
        q = robot.random_configuration(rng)
        v = consistent_velocity(robot, contacts, q, rng)
        e = scaled.compute(q, v)
        offsets = vertices @ e.Jtau.T  # cddot - cddot_vg for every vertex
        norms = np.einsum("ij,jk,ik->i", offsets, np.linalg.inv(e.matrix), offsets)
        assert norms.max() <= 1.0 + 1e-9
        # The ellipsoid is not needlessly large. With s = tau / tau_max, the quadratic form is
        # s^T P s / k with P the orthogonal projector onto the row space of Jtau diag(tau_max) (rank 3);
        # the box's vertices are the sign vectors, whose mean of s s^T is I: the mean of the forms over
        # all 2^k vertices is exactly trace(P) / k = 3 / k (a theorem of (17)), so their largest is >= 3 / k.
        assert norms.mean() == pytest.approx(3.0 / robot.num_actuated, rel=1e-9)
        assert norms.max() >= 3.0 / robot.num_actuated
        # A few vertices checked through the true dynamics, not through Jtau.
        for tau in vertices[rng.choice(len(vertices), 4, replace=False)]:
            assert e.contains(kkt_com_acceleration(robot, contacts, q, v, tau))
        u = unscaled.compute(q, v)
        norms_u = np.einsum("ij,jk,ik->i", offsets, np.linalg.inv(u.matrix), offsets)
        outside_unscaled += int(np.sum(norms_u > 1.0 + 1e-9))
        np.testing.assert_allclose(u.matrix * robot.num_actuated, e.matrix, rtol=1e-12)
    assert outside_unscaled > 0


def test_torque_box_inside_on_a_humanoid(robots, rng):
    """Talos (k = 32): random vertices plus, per axis, the vertex the ellipsoid finds hardest."""
    robot = robots["talos"]
    contacts = PRESETS["talos"].contacts
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    q = PRESETS["talos"].standing_configuration(robot)
    e = analyzer.compute(q)
    Ainv = np.linalg.inv(e.matrix)
    signs = rng.choice((-1.0, 1.0), size=(3000, robot.num_actuated))
    worst = [np.sign(e.Jtau.T @ axis) for axis in e.axes.T]  # maximises axis^T Jtau tau
    taus = np.vstack([signs, worst]) * robot.effort_limits
    offsets = taus @ e.Jtau.T
    assert np.einsum("ij,jk,ik->i", offsets, Ainv, offsets).max() <= 1.0 + 1e-9
    # From below (theorems of (17), k = 32): the box holds the W-ball of radius 1 / sqrt(k), so the
    # ellipsoid scaled by 1 / sqrt(k) lies in the set, s_in >= 1 / sqrt(k); per direction d, the set
    # reaches sum_i |d . g_i| >= sqrt(d^T A d / k) (Cauchy-Schwarz); the vertex of largest d . cddot
    # along each axis has an ellipsoid norm >= that reach / sqrt(d^T A d).
    k = robot.num_actuated
    assert e.feasible.s_in >= (1.0 - 1e-9) / math.sqrt(k)
    d = np.vstack((rng.normal(size=(500, 3)), e.axes.T))
    reach = np.abs(d @ (e.Jtau * robot.effort_limits)).sum(axis=1)
    width = np.sqrt(np.einsum("ij,jk,ik->i", d, e.matrix, d))
    assert np.all(reach >= width / math.sqrt(k) * (1 - 1e-9))
    worst_norms = np.einsum("ij,jk,ik->i", offsets[-3:], Ainv, offsets[-3:])
    assert np.all(worst_norms >= (reach[-3:] / width[-3:]) ** 2 * (1 - 1e-9))


def test_velocity_and_gravity_move_only_the_centre(robots, rng):
    """Property 3."""
    robot = robots["talos"]
    contacts = PRESETS["talos"].contacts
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    q = robot.random_configuration(rng)
    still = analyzer.compute(q)
    moving = analyzer.compute(q, consistent_velocity(robot, contacts, q, rng, scale=3.0))
    gravity = robot.model.gravity.linear.copy()
    try:
        robot.model.gravity.linear = np.array([1.0, -2.0, -3.7])  # Mars, pushed sideways
        analyzer_g = ManipulabilityAnalyzer(robot, contacts)
        other_gravity = analyzer_g.compute(q)
    finally:
        robot.model.gravity.linear = gravity
    for e in (moving, other_gravity):
        np.testing.assert_allclose(e.matrix, still.matrix, rtol=1e-10, atol=1e-10 * still.radii[0] ** 2)
        np.testing.assert_allclose(e.radii, still.radii, rtol=1e-10)
        assert e.horizontal_area == pytest.approx(still.horizontal_area, rel=1e-10)
        assert np.linalg.norm(e.center - still.center) > 1e-3


def _rotated(q, R):
    """The same robot posture with its base rotated by R about the world origin."""
    q = q.copy()
    base = pin.XYZQUATToSE3(q[:7])
    moved = pin.SE3(R, np.zeros(3)) * base
    q[:7] = pin.SE3ToXYZQUAT(moved)
    return q


def test_rotating_the_robot_keeps_radii_and_rotates_axes(robots, rng):
    """Property 4: A' = R A R^T, radii equal, axes rotated (up to sign)."""
    robot = robots["g1"]
    contacts = PRESETS["g1"].contacts
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    q = robot.random_configuration(rng)
    e = analyzer.compute(q)
    R = pin.Quaternion(rng.normal(size=4)).normalized().matrix()
    r = analyzer.compute(_rotated(q, R))
    np.testing.assert_allclose(r.radii, e.radii, rtol=1e-10)
    np.testing.assert_allclose(r.matrix, R @ e.matrix @ R.T, rtol=1e-9, atol=1e-9 * e.radii[0] ** 2)
    for i in range(3):
        assert abs(abs(r.axes[:, i] @ (R @ e.axes[:, i])) - 1.0) < 1e-8
    # Expressed back in the base frame, nothing changed at all.
    np.testing.assert_allclose(r.in_frame(r.base_rotation).matrix, e.in_frame(e.base_rotation).matrix,
                               rtol=1e-9, atol=1e-9 * e.radii[0] ** 2)


def test_yaw_keeps_horizontal_area_and_tilt_changes_it(robots, rng):
    robot = robots["talos"]
    contacts = PRESETS["talos"].contacts
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    q = PRESETS["talos"].standing_configuration(robot)
    e = analyzer.compute(q)
    for yaw in (0.3, 1.7, -2.9):
        y = analyzer.compute(_rotated(q, pin.rpy.rpyToMatrix(0.0, 0.0, yaw)))
        assert y.horizontal_area == pytest.approx(e.horizontal_area, rel=1e-10)
        assert y.horizontal.angle != pytest.approx(e.horizontal.angle, abs=1e-3)
    tilted = analyzer.compute(_rotated(q, pin.rpy.rpyToMatrix(0.4, 0.0, 0.0)))
    assert abs(tilted.horizontal_area - e.horizontal_area) > 1e-3 * e.horizontal_area
    np.testing.assert_allclose(tilted.radii, e.radii, rtol=1e-10)


def test_radii_axes_and_projection_are_consistent(robots, rng):
    robot = robots["go2"]
    analyzer = ManipulabilityAnalyzer(robot, PRESETS["go2"].contacts)
    e = analyzer.compute(robot.random_configuration(rng))
    assert np.all(np.diff(e.radii) <= 0)
    np.testing.assert_allclose(e.axes.T @ e.axes, np.eye(3), atol=1e-12)
    assert np.linalg.det(e.axes) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(e.axes @ np.diag(e.radii**2) @ e.axes.T, e.matrix, rtol=1e-10,
                               atol=1e-12 * e.radii[0] ** 2)
    assert e.volume == pytest.approx(4 / 3 * math.pi * np.prod(e.radii), rel=1e-12)
    h = e.horizontal
    Axy = e.matrix[:2, :2]
    np.testing.assert_allclose(h.matrix, Axy)
    np.testing.assert_allclose(np.sort(h.semi_axes**2), np.linalg.eigvalsh(Axy), rtol=1e-10)
    assert h.area == pytest.approx(math.pi * math.sqrt(np.linalg.det(Axy)), rel=1e-10)
    major = np.array([math.cos(h.angle), math.sin(h.angle)])
    assert major @ Axy @ major == pytest.approx(h.semi_major**2, rel=1e-10)
    # The shadow contains the shadow of every point of the ellipsoid, and touches it.
    points = e.axes @ (e.radii[:, None] * _unit_sphere(rng, 2000))
    shadow = np.einsum("ij,jk,ik->i", points[:2].T, np.linalg.inv(Axy), points[:2].T)
    assert shadow.max() <= 1.0 + 1e-9 and shadow.max() > 0.95


def test_largest_ellipsoid_need_not_cast_largest_shadow(robots):
    """The projection is not a cut: a tall ellipsoid can cast a smaller shadow than a small flat one."""
    from comanip_ros.core.ellipsoid import HorizontalProjection

    tall = np.diag([1.0, 1.0, 100.0])
    flat = np.diag([2.0, 2.0, 0.1])
    assert np.prod(np.sqrt(np.diag(tall))) > np.prod(np.sqrt(np.diag(flat)))
    assert HorizontalProjection.from_matrix(tall).area < HorizontalProjection.from_matrix(flat).area


def test_adding_a_constraint_does_not_always_shrink(robots, rng):
    """Property 5: an extra contact limits some directions and, through forces, can extend others."""
    robot = robots["talos"]
    feet = PRESETS["talos"].contacts
    one = ManipulabilityAnalyzer(robot, feet[:1])
    two = ManipulabilityAnalyzer(robot, feet)
    grew = shrank = 0
    for _ in range(10):
        q = robot.random_configuration(rng)
        a, b = one.compute(q), two.compute(q)
        directions = _unit_sphere(rng, 200)
        ra = np.sqrt(np.einsum("ij,jk,ki->i", directions.T, a.matrix, directions))
        rb = np.sqrt(np.einsum("ij,jk,ki->i", directions.T, b.matrix, directions))
        grew += int(np.any(rb > ra * (1 + 1e-6)))
        shrank += int(np.any(rb < ra * (1 - 1e-6)))
    assert grew > 0 and shrank > 0


def _unit_sphere(rng, n):
    x = rng.normal(size=(3, n))
    return x / np.linalg.norm(x, axis=0)


def test_ellipsoid_norm_helper():
    A = np.diag([4.0, 1.0, 0.0])
    assert ellipsoid_norm(A, np.array([2.0, 0.0, 0.0])) == pytest.approx(1.0)
    assert ellipsoid_norm(A, np.array([0.0, 0.0, 1e-3])) == math.inf
    assert Contact("x").rows == 3


@pytest.mark.parametrize("name", ["go2", "panda"])  # with contacts, and a fixed base without
def test_results_own_their_memory(name, robots, rng):
    """eigenpy hands out views into solver storage and the analyzer reuses its buffers: a result
    must not change when later evaluations run."""
    import gc

    robot = robots[name]
    analyzer = ManipulabilityAnalyzer(robot, PRESETS[name].contacts)
    e = analyzer.compute(robot.random_configuration(rng), rng.normal(size=robot.nv))
    fields = ("axes", "radii", "matrix", "center", "Jtau", "com", "q")
    before = {f: getattr(e, f).copy() for f in fields}
    for _ in range(20):
        analyzer.compute(robot.random_configuration(rng), rng.normal(size=robot.nv))
    gc.collect()
    for f in fields:
        np.testing.assert_array_equal(getattr(e, f), before[f], err_msg=f)
