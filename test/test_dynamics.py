"""Property 1: ``Jtau tau + cddot_vg`` equals constrained forward dynamics on real robots.

The truth is computed without comanip_ros's formulas: a dense KKT solve built from Pinocchio
primitives, and Pinocchio's own ``constraintDynamics``.
"""

import numpy as np
import pytest

from comanip_ros import Contact, ManipulabilityAnalyzer
from comanip_ros.core.robots import PRESETS
from oracle import (
    constraint_dynamics_com_acceleration,
    constraint_jacobian,
    consistent_velocity,
    kkt_com_acceleration,
)

CASES = {
    "talos_double_support": ("talos", PRESETS["talos"].contacts),
    "talos_single_support": ("talos", PRESETS["talos"].contacts[:1]),
    "go2_four_points": ("go2", PRESETS["go2"].contacts),
    "go2_trot_pair": ("go2", (Contact("FL_foot"), Contact("RR_foot"))),
    "g1_double_support": ("g1", PRESETS["g1"].contacts),
    "solo12_four_points": ("solo12", PRESETS["solo12"].contacts),
    "panda_fixed_no_contact": ("panda", ()),
    "talos_feet_and_hand_point": ("talos", PRESETS["talos"].contacts + (Contact("gripper_left_base_link", "point"),)),
    "talos_airborne": ("talos", ()),
}

RTOL = 1e-8


def _relative_error(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12)


@pytest.mark.parametrize("case", sorted(CASES))
def test_matches_kkt_forward_dynamics(case, robots, rng):
    name, contacts = CASES[case]
    robot = robots[name]
    analyzer = ManipulabilityAnalyzer(robot, contacts, "torque_limits")
    for _ in range(8):
        q = robot.random_configuration(rng)
        v = consistent_velocity(robot, contacts, q, rng)
        e = analyzer.compute(q, v)
        assert e.Jtau.shape == (3, robot.num_actuated)
        for _ in range(3):
            tau = rng.uniform(-1.0, 1.0, robot.num_actuated) * robot.effort_limits
            truth = kkt_com_acceleration(robot, contacts, q, v, tau)
            assert _relative_error(e.Jtau @ tau + e.center, truth) <= RTOL, case


@pytest.mark.parametrize("case", ["talos_double_support", "go2_four_points", "g1_double_support"])
def test_matches_pinocchio_constraint_dynamics(case, robots, rng):
    name, contacts = CASES[case]
    robot = robots[name]
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    for _ in range(5):
        q = robot.random_configuration(rng)
        v = consistent_velocity(robot, contacts, q, rng)
        tau = rng.uniform(-1.0, 1.0, robot.num_actuated) * robot.effort_limits
        e = analyzer.compute(q, v)
        truth = constraint_dynamics_com_acceleration(robot, contacts, q, v, tau)
        assert _relative_error(e.Jtau @ tau + e.center, truth) <= RTOL


def test_centre_is_zero_torque_acceleration(robots, rng):
    """cddot_vg alone is the CoM acceleration at tau = 0 (gravity, velocity, base twist)."""
    robot = robots["go2"]
    contacts = PRESETS["go2"].contacts
    q = robot.random_configuration(rng)
    v = consistent_velocity(robot, contacts, q, rng, scale=2.0)
    e = ManipulabilityAnalyzer(robot, contacts).compute(q, v)
    truth = kkt_com_acceleration(robot, contacts, q, v, np.zeros(robot.num_actuated))
    assert _relative_error(e.center, truth) <= RTOL


def test_velocity_violating_contacts_is_projected(robots, rng):
    """A noisy v is replaced by P v (inertia-weighted projection), computed here independently."""
    robot = robots["talos"]
    contacts = PRESETS["talos"].contacts
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    q = robot.random_configuration(rng)
    v_noisy = rng.normal(size=robot.nv)
    model = robot.model
    import pinocchio as pin

    M = pin.crba(model, model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    Minv = np.linalg.inv(M)
    Jc = constraint_jacobian(robot, contacts, q)
    v_proj = v_noisy - Minv @ Jc.T @ np.linalg.solve(Jc @ Minv @ Jc.T, Jc @ v_noisy)
    assert np.linalg.norm(Jc @ v_proj) < 1e-9 * np.linalg.norm(v_noisy)

    e_noisy = analyzer.compute(q, v_noisy)
    e_proj = analyzer.compute(q, v_proj)
    np.testing.assert_allclose(e_noisy.center, e_proj.center, rtol=1e-9, atol=1e-9)
    assert e_noisy.contact_velocity_residual == pytest.approx(np.linalg.norm(Jc @ v_noisy), rel=1e-9)
    assert e_proj.contact_velocity_residual < 1e-8
    tau = rng.uniform(-1, 1, robot.num_actuated) * robot.effort_limits
    truth = kkt_com_acceleration(robot, contacts, q, v_proj, tau)
    assert _relative_error(e_noisy.Jtau @ tau + e_noisy.center, truth) <= RTOL


def test_contacts_override_per_call_matches_configured(robots, rng):
    robot = robots["go2"]
    contacts = PRESETS["go2"].contacts
    configured = ManipulabilityAnalyzer(robot, contacts[:2])
    switching = ManipulabilityAnalyzer(robot, contacts)
    q = robot.random_configuration(rng)
    a = configured.compute(q)
    b = switching.compute(q, contacts=contacts[:2])
    np.testing.assert_allclose(a.matrix, b.matrix, rtol=1e-12, atol=1e-12)
    assert switching.contacts == contacts  # the per-call override does not stick
