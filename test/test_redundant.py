"""Redundant contact rows give finite results equal to those of a non-redundant subset."""

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import Contact, ManipulabilityAnalyzer
from comanip_ros.core.robots import PRESETS
from oracle import consistent_velocity, kkt_com_acceleration

FEET = PRESETS["talos"].contacts


@pytest.fixture(scope="module")
def talos_with_sole_points():
    """A fresh Talos with points at four corners and the middle of the left sole's front edge."""
    robot = PRESETS["talos"].load()
    model = robot.model
    sole = model.frames[model.getFrameId("left_sole_link")]
    corners = {"toe_left": (0.1, 0.05), "toe_right": (0.1, -0.05), "heel_left": (-0.1, 0.05),
               "heel_right": (-0.1, -0.05), "toe_middle": (0.1, 0.0)}
    for name, (x, y) in corners.items():
        placement = sole.placement * pin.SE3(np.eye(3), np.array([x, y, 0.0]))
        model.addFrame(pin.Frame(f"left_{name}", sole.parentJoint, placement, pin.FrameType.OP_FRAME))
    return robot


def _same(a, b, scale):
    np.testing.assert_allclose(a.matrix, b.matrix, rtol=1e-8, atol=1e-8 * scale**2)
    np.testing.assert_allclose(a.center, b.center, rtol=1e-8, atol=1e-8 * scale)
    np.testing.assert_allclose(a.Jtau, b.Jtau, rtol=1e-8, atol=1e-8 * scale / 100)


def _compare(robot, redundant, subset, rng, expect_rank):
    ra = ManipulabilityAnalyzer(robot, redundant)
    sa = ManipulabilityAnalyzer(robot, subset)
    for _ in range(4):
        q = robot.random_configuration(rng)
        v = consistent_velocity(robot, subset, q, rng)
        r, s = ra.compute(q, v), sa.compute(q, v)
        assert np.all(np.isfinite(r.matrix)) and np.all(np.isfinite(r.center))
        assert r.constraint_rank == expect_rank < r.constraint_rows
        _same(r, s, s.radii[0])
        tau = rng.uniform(-1, 1, robot.num_actuated) * robot.effort_limits
        truth = kkt_com_acceleration(robot, redundant, q, v, tau)
        np.testing.assert_allclose(r.Jtau @ tau + r.center, truth, rtol=1e-8, atol=1e-8 * np.linalg.norm(truth))


def test_surface_plus_point_on_the_same_foot(talos_with_sole_points, rng):
    robot = talos_with_sole_points
    _compare(robot, FEET + (Contact("left_sole_link", "point"),), FEET, rng, expect_rank=12)


def test_three_points_of_a_sole_equal_a_flat_foot(talos_with_sole_points, rng):
    robot = talos_with_sole_points
    points = tuple(Contact(f"left_{n}", "point") for n in ("toe_left", "toe_right", "heel_left", "heel_right"))
    _compare(robot, points + FEET[1:], FEET, rng, expect_rank=12)


def test_three_collinear_points_equal_two(talos_with_sole_points, rng):
    robot = talos_with_sole_points
    line = tuple(Contact(f"left_{n}", "point") for n in ("toe_left", "toe_middle", "toe_right"))
    # Two points already leave the rotation about their line free: rank 5 of 6.
    _compare(robot, line + FEET[1:], (line[0], line[2]) + FEET[1:], rng, expect_rank=11)


def test_the_same_contact_twice(robots, rng):
    robot = robots["go2"]
    feet = PRESETS["go2"].contacts
    _compare(robot, feet + feet[:1], feet, rng, expect_rank=12)


def test_two_feet_and_a_hand_is_finite_and_right(robots, rng):
    robot = robots["talos"]
    contacts = FEET + (Contact("gripper_left_base_link", "surface"),)
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    for _ in range(4):
        q = robot.random_configuration(rng)
        v = consistent_velocity(robot, contacts, q, rng)
        e = analyzer.compute(q, v)
        assert np.all(np.isfinite(e.matrix))
        tau = rng.uniform(-1, 1, robot.num_actuated) * robot.effort_limits
        truth = kkt_com_acceleration(robot, contacts, q, v, tau)
        np.testing.assert_allclose(e.Jtau @ tau + e.center, truth, rtol=1e-8, atol=1e-8 * np.linalg.norm(truth))
