"""Property checks on the paper's planar robots (4, 5, 7 and 10 links), free and with the end
point fixed: the ellipsoid is an ellipse in the plane, and it contains every sampled feasible CoM
acceleration of the torque box (computed by the independent KKT oracle)."""

import itertools

import numpy as np
import pytest

from comanip_ros import Contact, ManipulabilityAnalyzer, RobotModel
from oracle import consistent_velocity, constrained_jtau, kkt_com_acceleration
from planar import planar_chain_urdf


def _planar(links):
    return RobotModel.from_urdf(planar_chain_urdf(links), floating_base=False, passive_joints=("joint1",),
                                gravity=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("links", [4, 5, 7, 10])
@pytest.mark.parametrize("end_fixed", [False, True])
def test_feasible_accelerations_lie_in_the_ellipse(links, end_fixed, rng):
    robot = _planar(links)
    assert robot.num_actuated == links - 1
    contacts = (Contact("tip", "point"),) if end_fixed else ()
    analyzer = ManipulabilityAnalyzer(robot, contacts, "torque_limits")
    for _ in range(4):
        q = robot.random_configuration(rng)
        v = consistent_velocity(robot, contacts, q, rng, scale=0.5)
        e = analyzer.compute(q, v)
        # An ellipse: the CoM cannot leave the plane, so the z radius is zero.
        assert e.radii[2] == 0.0 and e.radii[1] > 0.0
        assert abs(e.axes[2, 2]) == pytest.approx(1.0, abs=1e-9)
        if end_fixed:
            assert e.constraint_rows == 3 and e.constraint_rank == 2  # the z row is redundant
        Axy_inv = np.linalg.inv(e.matrix[:2, :2])
        taus = rng.uniform(-1.0, 1.0, (40, robot.num_actuated))
        taus[:20] = np.sign(taus[:20])  # vertices of the box
        worst = 0.0
        for tau in taus:
            d = kkt_com_acceleration(robot, contacts, q, v, tau) - e.center
            assert abs(d[2]) < 1e-9
            worst = max(worst, d[:2] @ Axy_inv @ d[:2])
        assert worst <= 1.0 + 1e-9
        # And not too loose (a theorem of (17)): with s = tau / tau_max the ellipse's quadratic form is
        # s^T P s / k, P the orthogonal projector onto the row space of Jtau diag(tau_max) (rank 2 here);
        # over all 2^k vertices of the box (sign vectors s, mean of s s^T = I) its mean is trace(P) / k =
        # 2 / k exactly, so the largest is >= 2 / k. Jtau from the oracle (constrained dynamics).
        k = robot.num_actuated
        signs = np.array(list(itertools.product((-1.0, 1.0), repeat=k)))
        corners = (signs * robot.effort_limits) @ constrained_jtau(robot, contacts, q)[:2].T
        forms = np.einsum("ij,jk,ik->i", corners, Axy_inv, corners)
        assert forms.mean() == pytest.approx(2.0 / k, rel=1e-8)
        assert 2.0 / k <= forms.max() <= 1.0 + 1e-9


def test_velocity_moves_the_ellipse_not_its_shape(rng):
    """Fig. 2/3 of the paper: velocity shifts the centre only."""
    robot = _planar(5)
    analyzer = ManipulabilityAnalyzer(robot, [Contact("tip", "point")])
    q = robot.random_configuration(rng)
    rest = analyzer.compute(q)
    moving = analyzer.compute(q, consistent_velocity(robot, [Contact("tip", "point")], q, rng, scale=2.0))
    np.testing.assert_allclose(moving.matrix, rest.matrix, rtol=1e-10, atol=1e-12)
    assert np.linalg.norm(moving.center - rest.center) > 1e-3
    assert np.allclose(rest.center, 0.0, atol=1e-12)  # no gravity, no velocity: no drift


def test_joint_acceleration_weighting_fig4(rng):
    """Fig. 4: Wq = I/9 gives radii three times those of Wq = I."""
    robot = _planar(4)
    contacts = [Contact("tip", "point")]
    q = robot.random_configuration(rng)
    from comanip_ros import Weighting

    a = ManipulabilityAnalyzer(robot, contacts, Weighting("joint_accelerations", joint_weights=1.0)).compute(q)
    b = ManipulabilityAnalyzer(robot, contacts, Weighting("joint_accelerations", joint_weights=1 / 9)).compute(q)
    np.testing.assert_allclose(b.radii, 3.0 * a.radii, rtol=1e-10, atol=1e-12)
