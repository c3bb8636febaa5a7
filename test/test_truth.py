"""The numbers the node publishes, against truth that does not come from the code under test.

``e.horizontal_area`` (the node's ``~/horizontal_area``, the CSV's column) and the ellipsoid behind it,
on every robot, against ``pi sqrt(det A_xy)`` of the torque-limit matrix (17) built from the oracle's
``Jtau`` (a dense KKT solve of the constrained forward dynamics, ``test/oracle.py``), not from the
analyzer's formulas or the ellipsoid module's closed forms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip_ros import Contact, ManipulabilityAnalyzer
from comanip_ros.core.robots import PRESETS
from oracle import consistent_velocity, torque_limit_matrix
from states import planar_robot

RTOL = 1e-8


def _check_against_truth(e, A):
    """``e`` (an evaluation) against the truth ``A`` (3 x 3, world frame)."""
    scale = float(np.abs(A).max())
    np.testing.assert_allclose(e.matrix, A, rtol=RTOL, atol=RTOL * scale)
    Axy = A[:2, :2]
    area = math.pi * math.sqrt(max(np.linalg.det(Axy), 0.0))
    assert area > 0.0
    assert e.horizontal_area == pytest.approx(area, rel=RTOL)
    assert e.horizontal.area == pytest.approx(area, rel=RTOL)
    assert e.in_frame(e.base_rotation).horizontal_area == pytest.approx(area, rel=RTOL)  # a world-frame notion
    np.testing.assert_allclose(e.horizontal.semi_axes, np.sqrt(np.linalg.eigvalsh(Axy))[::-1], rtol=1e-7)
    radii = np.sqrt(np.clip(np.linalg.eigvalsh(A), 0.0, None))[::-1]
    np.testing.assert_allclose(e.radii, radii, rtol=1e-7, atol=1e-6 * radii[0])
    assert e.volume == pytest.approx(4.0 / 3.0 * math.pi * np.prod(radii), rel=1e-6, abs=1e-9 * radii[0] ** 3)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_horizontal_area_is_that_of_the_constrained_dynamics(name, robots, rng):
    """The standing configuration and random ones (tilted bases: the tilt changes the area), with
    velocities (which must not change it)."""
    preset, robot = PRESETS[name], robots[name]
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts)
    for i in range(4):
        q = preset.standing_configuration(robot) if i == 0 else robot.random_configuration(rng)
        v = consistent_velocity(robot, preset.contacts, q, rng)
        _check_against_truth(analyzer.compute(q, v), torque_limit_matrix(robot, preset.contacts, q))


@pytest.mark.parametrize("end_fixed", [False, True])
def test_horizontal_area_of_the_papers_planar_chain(end_fixed, rng):
    """The five-link chain of the paper (in the horizontal plane: its whole ellipse is the shadow)."""
    robot = planar_robot(5)
    contacts = (Contact("tip", "point"),) if end_fixed else ()
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    for _ in range(3):
        q = robot.random_configuration(rng)
        e = analyzer.compute(q, consistent_velocity(robot, contacts, q, rng))
        A = torque_limit_matrix(robot, contacts, q)
        assert e.radii[2] == 0.0
        _check_against_truth(e, A)
