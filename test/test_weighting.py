"""Weightings: each against its definition, and bad parameters refused with a reason."""

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import ManipulabilityAnalyzer, Weighting, WeightingError
from comanip_ros.core.robots import PRESETS
from oracle import constrained_jtau, constraint_jacobian

FEET = PRESETS["talos"].contacts


def _reference_Jq(robot, contacts, q):
    """Jq = P M^-1 B with explicit inverses (eqs. 6-8)."""
    model = robot.model
    M = pin.crba(model, model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    Minv = np.linalg.inv(M)
    Jc = constraint_jacobian(robot, contacts, q)
    P = np.eye(robot.nv) - Minv @ Jc.T @ np.linalg.pinv(Jc @ Minv @ Jc.T) @ Jc
    return (P @ Minv)[:, robot.actuated_dofs]


def test_identity_and_diagonal_against_definition(robots, rng):
    """A = Jtau W^-1 Jtau^T with Jtau from the oracle (constrained forward dynamics), not the result's."""
    robot = robots["go2"]
    contacts = PRESETS["go2"].contacts
    q = robot.random_configuration(rng)
    Jtau = constrained_jtau(robot, contacts, q)

    def assert_matrix(e, winv):
        A = (Jtau * winv) @ Jtau.T
        np.testing.assert_allclose(e.matrix, A, rtol=1e-8, atol=1e-10 * np.abs(A).max())

    ident = ManipulabilityAnalyzer(robot, contacts, "identity").compute(q)
    assert_matrix(ident, np.ones(robot.num_actuated))
    w = rng.uniform(0.5, 3.0, robot.num_actuated)
    diag = ManipulabilityAnalyzer(robot, contacts, Weighting("diagonal", weights=w)).compute(q)
    assert_matrix(diag, 1 / w)
    by_name = dict(zip(robot.actuated_names, w))
    named = ManipulabilityAnalyzer(robot, contacts, Weighting("diagonal", weights=by_name)).compute(q)
    np.testing.assert_allclose(named.matrix, diag.matrix, rtol=1e-14)
    k = robot.num_actuated
    assert_matrix(ManipulabilityAnalyzer(robot, contacts, "torque_limits").compute(q), k * robot.effort_limits**2)
    assert_matrix(ManipulabilityAnalyzer(robot, contacts, "torque_limits_unscaled").compute(q), robot.effort_limits**2)


@pytest.mark.parametrize("form", ["scalar", "diagonal", "full"])
def test_joint_accelerations_singular_W_uses_pseudo_inverse(form, robots, rng):
    """Double support: W = Jq^T Wq Jq is singular (internal forces); A = Jtau W^+ Jtau^T."""
    robot = robots["talos"]
    q = robot.random_configuration(rng)
    nv = robot.nv
    if form == "scalar":
        Wq = 2.5
        Wq_mat = 2.5 * np.eye(nv)
    elif form == "diagonal":
        Wq = rng.uniform(0.5, 2.0, nv)
        Wq_mat = np.diag(Wq)
    else:
        X = rng.normal(size=(nv, nv))
        Wq = Wq_mat = X @ X.T + nv * np.eye(nv)
    e = ManipulabilityAnalyzer(robot, FEET, Weighting("joint_accelerations", joint_weights=Wq)).compute(q)
    Jq = _reference_Jq(robot, FEET, q)
    W = Jq.T @ Wq_mat @ Jq
    assert np.linalg.matrix_rank(W, tol=1e-9 * np.abs(W).max()) < robot.num_actuated  # really singular
    A_ref = e.Jtau @ np.linalg.pinv(W, rcond=1e-10, hermitian=True) @ e.Jtau.T
    np.testing.assert_allclose(e.matrix, A_ref, rtol=1e-6, atol=1e-8 * np.abs(A_ref).max())
    assert np.all(np.isfinite(e.radii)) and e.radii[0] > 0


def test_joint_accelerations_identity_is_image_of_unit_accelerations(robots, rng):
    """With Wq = I, A = J U U^T J^T: the CoM image of achievable joint accelerations of unit norm."""
    robot = robots["go2"]
    contacts = PRESETS["go2"].contacts
    q = robot.random_configuration(rng)
    e = ManipulabilityAnalyzer(robot, contacts, "joint_accelerations").compute(q)
    Jq = _reference_Jq(robot, contacts, q)
    U, s, _ = np.linalg.svd(Jq, full_matrices=False)
    U = U[:, s > 1e-9 * s[0]]
    J = pin.jacobianCenterOfMass(robot.model, robot.model.createData(), q)
    np.testing.assert_allclose(e.matrix, J @ U @ U.T @ J.T, rtol=1e-8, atol=1e-12)


def test_bad_weightings_are_refused(robots):
    robot = robots["go2"]
    contacts = PRESETS["go2"].contacts
    with pytest.raises(WeightingError, match="unknown weighting 'torque'"):
        ManipulabilityAnalyzer(robot, contacts, "torque")
    with pytest.raises(WeightingError, match="needs weights"):
        Weighting("diagonal")
    with pytest.raises(WeightingError, match="12 values"):
        ManipulabilityAnalyzer(robot, contacts, Weighting("diagonal", weights=[1.0, 2.0]))
    with pytest.raises(WeightingError, match="positive"):
        ManipulabilityAnalyzer(robot, contacts, Weighting("diagonal", weights=-np.ones(12)))
    with pytest.raises(WeightingError, match="missing for joints"):
        ManipulabilityAnalyzer(robot, contacts, Weighting("diagonal", weights={"FL_hip_joint": 1.0}))
    with pytest.raises(WeightingError, match="unknown or passive"):
        ManipulabilityAnalyzer(robot, contacts, Weighting("diagonal", weights={"nope": 1.0}))
    with pytest.raises(WeightingError, match="positive definite"):
        ManipulabilityAnalyzer(robot, contacts, Weighting("joint_accelerations", joint_weights=-1.0))
    with pytest.raises(WeightingError, match="symmetric"):
        ManipulabilityAnalyzer(robot, contacts, Weighting("joint_accelerations", joint_weights=np.triu(np.ones((18, 18)))))
    with pytest.raises(WeightingError, match="scalar, 18 values"):
        ManipulabilityAnalyzer(robot, contacts, Weighting("joint_accelerations", joint_weights=np.ones(5)))


def test_refused_weighting_keeps_the_previous_one(robots, rng):
    robot = robots["go2"]
    analyzer = ManipulabilityAnalyzer(robot, PRESETS["go2"].contacts, "identity")
    q = robot.random_configuration(rng)
    before = analyzer.compute(q).matrix
    with pytest.raises(WeightingError):
        analyzer.weighting = Weighting("diagonal", weights=[0.0] * 12)
    assert analyzer.weighting.name == "identity"
    np.testing.assert_array_equal(analyzer.compute(q).matrix, before)
    analyzer.weighting = "torque_limits"
    assert not np.allclose(analyzer.compute(q).matrix, before)


def test_switching_weightings_on_one_analyzer_equals_fresh_ones(robots, rng):
    """The analyzer reuses buffers across weightings (general and centroidal forms): no leftovers."""
    robot = robots["talos"]
    q = robot.random_configuration(rng)
    analyzer = ManipulabilityAnalyzer(robot, FEET, "torque_limits")
    for name in ("joint_accelerations", "torque_limits", "identity", "joint_accelerations", "torque_limits"):
        analyzer.weighting = name
        mine, fresh = analyzer.compute(q), ManipulabilityAnalyzer(robot, FEET, name).compute(q)
        np.testing.assert_allclose(mine.matrix, fresh.matrix, rtol=1e-12, atol=1e-12 * np.abs(fresh.matrix).max())
        np.testing.assert_allclose(mine.center, fresh.center, rtol=1e-12, atol=1e-12)
