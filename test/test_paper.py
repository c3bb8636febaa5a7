"""The paper's figures (comanip figures): every panel's sets against brute force over the torque
box, and the command end to end."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from comanip_ros import Contact, ManipulabilityAnalyzer
from comanip_ros.cli.main import main as cli
from comanip_ros.paper.figures import (
    FIGURE_4_CONFIGURATIONS,
    acceleration_limited_support,
    figure_1_panels,
    figure_4_panels,
    joint_acceleration_map,
)
from oracle import constrained_jtau
from planar import planar_chain


@pytest.fixture(scope="module")
def fig1():
    return figure_1_panels()


@pytest.fixture(scope="module")
def fig4():
    return figure_4_panels()


def _figure_1_cases(fig1):
    """``(robot, tau_max, q, end_fixed, panel)`` of every Fig. 1 panel, its draws made again as the
    figure makes them."""
    rng = np.random.default_rng(2017)
    for links in (4, 5, 7, 10):
        tau_max = rng.uniform(0.5, 2.0, links - 1)
        robot = planar_chain(links, tau_max)
        q = robot.random_configuration(rng, joint_range=0.5 * math.pi)
        for end_fixed in (False, True):
            yield robot, tau_max, q, end_fixed, next(p for p in fig1 if p.links == links and p.end_fixed == end_fixed)


def test_figure_1_polygons_are_the_hulls_of_the_torque_box_corners(fig1):
    for robot, tau_max, q, end_fixed, panel in _figure_1_cases(fig1):
        links = robot.num_actuated + 1
        np.testing.assert_array_equal(panel.q, q)
        e = ManipulabilityAnalyzer(robot, (Contact("tip", "point"),) if end_fixed else ()).compute(q)
        corners = np.array(list(itertools.product((-1.0, 1.0), repeat=links - 1))) * tau_max
        accelerations = corners @ e.Jtau[:2].T  # relative to cddot_vg
        hull = ConvexHull(accelerations)
        assert panel.numbers["polygon area"] == pytest.approx(hull.volume, rel=1e-9)
        vertices = panel.polygons[0][0]
        assert len(vertices) == len(hull.vertices)
        # the polygon lies in the ellipse (17), which is not absurdly loose
        Ainv = np.linalg.inv(panel.ellipses[0][0])
        norms = np.sqrt(np.einsum("ij,jk,ik->i", accelerations, Ainv, accelerations))
        assert panel.numbers["s_out"] == pytest.approx(norms.max(), rel=1e-9)
        assert 0.5 < norms.max() <= 1.0 + 1e-12
        assert 0.0 < panel.numbers["s_in"] < panel.numbers["s_out"]
        assert panel.numbers["ellipse area"] > panel.numbers["polygon area"]


def _truth_numbers(robot, contacts, q, tau_max):
    """A panel's polygon area, ellipse area and s_out from outside the code under test: ``Jtau`` from the
    oracle's constrained dynamics, the polygon as scipy's hull of the 2^k torque-box corners, the ellipse
    (17) of area ``pi sqrt(det A)``."""
    Jtau = constrained_jtau(robot, contacts, q)[:2]
    k = len(tau_max)
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=k))) * tau_max @ Jtau.T
    A = (Jtau * (k * tau_max**2)) @ Jtau.T
    norms = np.sqrt(np.einsum("ij,jk,ik->i", corners, np.linalg.inv(A), corners))
    return ConvexHull(corners).volume, math.pi * math.sqrt(np.linalg.det(A)), norms.max()


def test_figure_1_and_4_numbers_against_an_independent_computation(fig1, fig4):
    """Every Fig. 1 panel and Fig. 4's torque panels: the printed areas and s_out are the truth's (a scale
    error common to the polygon and the ellipse would pass the comparisons between them)."""
    for robot, tau_max, q, end_fixed, panel in _figure_1_cases(fig1):
        polygon, ellipse, s_out = _truth_numbers(robot, (Contact("tip", "point"),) if end_fixed else (), q, tau_max)
        assert panel.numbers["polygon area"] == pytest.approx(polygon, rel=1e-8)
        assert panel.numbers["ellipse area"] == pytest.approx(ellipse, rel=1e-8)
        assert panel.numbers["s_out"] == pytest.approx(s_out, rel=1e-8)
    robot = planar_chain(5)
    for q, panel in zip(FIGURE_4_CONFIGURATIONS, fig4[::2]):
        polygon, ellipse, s_out = _truth_numbers(robot, (), q, np.ones(4))
        assert panel.numbers["polygon area"] == pytest.approx(polygon, rel=1e-8)
        assert panel.numbers["ellipse area"] == pytest.approx(ellipse, rel=1e-8)
        assert panel.numbers["s_out"] == pytest.approx(s_out, rel=1e-8)


def test_figure_4_sets_are_what_the_box_and_the_acceleration_ball_allow(rng):
    robot = planar_chain(5)
    angles = np.linspace(0.0, 2 * math.pi, 72, endpoint=False)
    directions = np.column_stack((np.cos(angles), np.sin(angles)))
    for q in FIGURE_4_CONFIGURATIONS:
        e = ManipulabilityAnalyzer(robot, ()).compute(q)
        Jtau, Jq = e.Jtau[:2], joint_acceleration_map(robot, q)
        # Jq against the analyzer: its CoM rows are Jtau's
        J = robot.model.createData()
        import pinocchio as pin

        Jcom = pin.jacobianCenterOfMass(robot.model, J, q)
        np.testing.assert_allclose(Jcom[:2] @ Jq, Jtau, atol=1e-12)
        taus = rng.uniform(-1.0, 1.0, (40000, 4))
        taus[:4000] = np.sign(taus[:4000])
        taus[20000:] *= rng.uniform(0.0, 1.0, (20000, 1)) ** 2  # small torques too: the ball may be small
        for limit in (1.0, 3.0):
            h, points, support_taus = acceleration_limited_support(Jtau, Jq, np.ones(4), limit, directions)
            # each support point comes from an admissible torque ...
            assert np.abs(support_taus).max() <= 1.0 + 1e-9
            assert np.linalg.norm(support_taus @ Jq.T, axis=1).max() <= limit * (1 + 1e-6)
            # ... and no admissible torque goes further in its direction
            admissible = taus[np.linalg.norm(taus @ Jq.T, axis=1) <= limit]
            assert len(admissible) > 100
            reach = (admissible @ Jtau.T) @ directions.T  # (samples, directions)
            assert (reach <= h + 1e-7).all()
            # the support value is reached by its torque, and another solver finds the same optimum
            np.testing.assert_allclose(np.einsum("ij,ij->i", support_taus @ Jtau.T, directions), h, atol=1e-12)
            from scipy.optimize import NonlinearConstraint, minimize

            G = Jq.T @ Jq
            ball = NonlinearConstraint(lambda t: t @ G @ t, -np.inf, limit * limit, jac=lambda t: 2 * G @ t,
                                       hess=lambda t, w: 2 * w[0] * G)
            for k in range(0, 72, 9):
                c = Jtau.T @ directions[k]
                other = minimize(lambda t: -c @ t, np.full(4, 0.01), jac=lambda t: -c, hess=lambda t: np.zeros((4, 4)),
                                 bounds=[(-1, 1)] * 4, constraints=[ball], method="trust-constr",
                                 options={"gtol": 1e-10, "xtol": 1e-12})
                # (an interior-point method stops a little inside: it may only come near from below)
                assert h[k] * (1 - 1e-3) <= -other.fun <= h[k] * (1 + 1e-6) + 1e-12


def test_figure_4_numbers_hold_the_papers_properties(fig4):
    panels = fig4
    assert len(panels) == 4
    for torque, accel in zip(panels[::2], panels[1::2]):
        assert torque.numbers["s_out"] <= 1.0 + 1e-12  # (17) contains the box's set
        for limit in (1, 3):
            assert accel.numbers[f"s_out({limit})"] <= 1.0 + 1e-6  # the ball's ellipse contains the set
            assert accel.numbers[f"|qddot|<={limit} area"] <= torque.numbers["polygon area"] * (1 + 1e-6)
        assert accel.numbers["|qddot|<=1 area"] < accel.numbers["|qddot|<=3 area"]
        # Wq = I/9 is the Wq = I ellipse three times larger: nine times the area
        assert accel.numbers["Wq=I/9 ellipse area"] == pytest.approx(9 * accel.numbers["Wq=I ellipse area"], rel=1e-9)


def test_the_figures_command_draws_and_prints(tmp_path, capsys):
    assert cli(["figures", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "4 links, end point fixed: polygon area" in out and "configuration 2: joint accelerations" in out
    for name in ("fig1.png", "fig2.png", "fig3.png", "fig4.png", "figures.txt"):
        assert (tmp_path / name).stat().st_size > 1000
    assert "double support, moving twice as fast: ellipse area" in out
    assert cli(["figures", "--figure", "5"]) == 2


@pytest.mark.parametrize("figure", [2, 3])
def test_figures_2_and_3_the_friction_sets_lie_in_the_torque_set_and_the_cone(figure):
    """The standing chains: the friction set lies in the torque-limit set and, the contact forces
    being the only external ones beside gravity (m cddot = sum f + m g), in the friction cone drawn
    from g; velocity moves the ellipse without changing its shape, and changes the friction set's."""
    from comanip_ros.paper.figures import figure_2_panels, figure_3_panels

    panels = figure_2_panels() if figure == 2 else figure_3_panels()
    assert len(panels) == 3
    for panel in panels:
        (gx, gz), mu = panel.cone
        torque, friction = panel.polygons[0][0], panel.polygons[1][0]
        # inside the cone (both contacts have the same normal: the total force's cone is the same)
        assert np.all(np.abs(friction[:, 0] - gx) <= mu * (friction[:, 1] - gz) + 1e-6)
        # inside the torque-limit polygon: every friction point within its hull
        hull = ConvexHull(torque)
        assert np.all(hull.equations[:, :2] @ friction.T + hull.equations[:, 2:] <= 1e-6)
    areas = [p.numbers["ellipse area"] for p in panels]
    assert max(areas) - min(areas) < 1e-9 * max(areas)
    centres = np.array([[p.numbers["centre x"], p.numbers["centre z"]] for p in panels])
    assert np.linalg.norm(centres[2] - centres[0]) > 1.0
    friction = [p.numbers["friction set area"] for p in panels]
    assert friction[0] > friction[1] > friction[2] > 0  # faster: less is left to the torques
