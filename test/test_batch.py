"""The batch evaluation (core/batch.py): equal to the per-sample evaluation to 1e-12 relative, row by row,
and against the constrained dynamics' truth (test/oracle.py), with contact switches inside a block, invalid
rows, redundant contacts, the weightings it leaves to the analyzer, and N = 0 and 1."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import Contact, ManipulabilityAnalyzer
from comanip_ros.core.batch import BatchEvaluator, horizontal_areas, principal_axes_stacked
from comanip_ros.core.ellipsoid import canonical_axes, horizontal_area, principal_axes
from comanip_ros.core.robots import PRESETS
from comanip_ros.exceptions import ConfigurationError
from oracle import consistent_velocity, kkt_com_acceleration, torque_limit_matrix

RTOL = 1e-12
FIELDS = ("matrix", "center", "radii", "axes", "volume", "horizontal_area", "com", "Jtau", "contact_velocity_residual")


def _block(robot, rng, n: int, scale: float = 0.3):
    """``n`` random postures around the preset's standing one (bases moved and tilted) and velocities."""
    preset = PRESETS[robot.name] if robot.name in PRESETS else None
    q0 = preset.standing_configuration(robot) if preset is not None else robot.neutral()
    q = np.array([pin.integrate(robot.model, q0, scale * rng.normal(size=robot.nv)) for _ in range(n)])
    if robot.floating_base:
        q[:, :3] += rng.normal(size=(n, 3))
    return q, scale * rng.normal(size=(n, robot.nv))


def _assert_row_equals(result, i, e):
    """Row ``i`` of a batch result equals the evaluation ``e``, each array to RTOL of its largest entry."""
    assert result.valid[i], result.errors.get(i)
    for name in FIELDS:
        got, want = np.asarray(getattr(result, name)[i]), np.asarray(getattr(e, name))
        scale = max(float(np.abs(want).max()), 1e-300)
        assert np.abs(got - want).max() <= RTOL * scale, (name, i, got, want)
    assert result.constraint_rows[i] == e.constraint_rows and result.constraint_rank[i] == e.constraint_rank


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_each_row_equals_the_per_sample_evaluation(name, robots, rng):
    robot = robots[name]
    analyzer = ManipulabilityAnalyzer(robot, PRESETS[name].contacts)
    q, v = _block(robot, rng, 24)
    result = BatchEvaluator(analyzer).evaluate(q, v)
    assert len(result) == 24 and not result.errors
    for i in range(24):
        _assert_row_equals(result, i, analyzer.compute(q[i], v[i]))


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_rows_against_the_constrained_dynamics(name, robots, rng):
    """``A`` against the torque-limit matrix of the oracle's Jtau (a dense KKT solve), the centre against the
    CoM acceleration of the KKT system at zero torque (a velocity the contacts allow, so that the projection
    changes nothing)."""
    preset, robot = PRESETS[name], robots[name]
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts)
    q = np.array([robot.random_configuration(rng) for _ in range(4)])
    v = np.array([consistent_velocity(robot, preset.contacts, qi, rng) for qi in q])
    result = BatchEvaluator(analyzer).evaluate(q, v)
    for i in range(4):
        A = torque_limit_matrix(robot, preset.contacts, q[i])
        scale = float(np.abs(A).max())
        np.testing.assert_allclose(result.matrix[i], A, rtol=1e-8, atol=1e-8 * scale)
        area = math.pi * math.sqrt(max(np.linalg.det(A[:2, :2]), 0.0))
        assert result.horizontal_area[i] == pytest.approx(area, rel=1e-8)
        truth = kkt_com_acceleration(robot, preset.contacts, q[i], v[i], np.zeros(robot.num_actuated))
        np.testing.assert_allclose(result.center[i], truth, rtol=1e-7, atol=1e-7 * max(np.abs(truth).max(), 1.0))


def test_contact_switches_inside_a_block_keep_the_rows_order(robots, rng):
    """Double support, each foot alone (point and surface) and flight, interleaved: each row is
    evaluated with its own contact set and the results come back in the rows' order."""
    robot = robots["talos"]
    left, right = "left_sole_link", "right_sole_link"
    sets = [(Contact(left, "surface"), Contact(right, "surface")), (Contact(left, "surface"),), (Contact(right),), ()]
    analyzer = ManipulabilityAnalyzer(robot, sets[0])
    q, v = _block(robot, rng, 17)
    per_row = [sets[(3 * i) % 4] for i in range(17)]
    result = BatchEvaluator(analyzer).evaluate_grouped(q, v, per_row)
    for i in range(17):
        _assert_row_equals(result, i, analyzer.compute(q[i], v[i], per_row[i]))
    assert result.constraint_rows.tolist() == [sum(c.rows for c in s) for s in per_row]


def test_invalid_rows_are_reported_per_row_and_the_rest_evaluated(robots, rng):
    robot = robots["go2"]
    analyzer = ManipulabilityAnalyzer(robot, PRESETS["go2"].contacts)
    q, v = _block(robot, rng, 8)
    q[1, 10] = math.nan
    v[3, 0] = math.inf
    q[5, 3:7] = 0.0  # a zero quaternion: it cannot be normalised
    q[6, 3:7] *= 2.0  # not unit: normalised, as compute() does
    result = BatchEvaluator(analyzer).evaluate(q, v)
    assert sorted(result.errors) == [1, 3, 5] and result.valid.tolist() == [True, False, True, False, True, False,
                                                                              True, True]
    for i in (1, 3, 5):
        with pytest.raises(ConfigurationError) as raised:
            analyzer.compute(q[i], v[i])
        assert result.errors[i] == str(raised.value)
        assert np.isnan(result.matrix[i]).all() and math.isnan(result.horizontal_area[i])
    for i in (0, 2, 4, 6, 7):
        _assert_row_equals(result, i, analyzer.compute(q[i], v[i]))


def test_no_rows_and_one_row(robots, rng):
    robot = robots["talos"]
    analyzer = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts)
    evaluator = BatchEvaluator(analyzer)
    empty = evaluator.evaluate(np.zeros((0, robot.nq)), np.zeros((0, robot.nv)))
    assert len(empty) == 0 and empty.matrix.shape == (0, 3, 3) and empty.Jtau.shape == (0, 3, robot.num_actuated)
    assert len(evaluator.evaluate_grouped(np.zeros((0, robot.nq)), np.zeros((0, robot.nv)), [])) == 0
    q, v = _block(robot, rng, 1)
    _assert_row_equals(evaluator.evaluate(q, v), 0, analyzer.compute(q[0], v[0]))
    _assert_row_equals(evaluator.evaluate(q), 0, analyzer.compute(q[0]))  # v: zero


def test_redundant_contacts_and_the_weightings_it_leaves_to_the_analyzer(robots, rng):
    """Four points of one sole with the sole itself (redundant rows: the analyzer's pivoted factorisation
    decides their rank), the joint_accelerations weighting and a fixed base: the same numbers as compute()."""
    robot = robots["talos"]
    q, v = _block(robot, rng, 6)
    redundant = (Contact("left_sole_link", "surface"), Contact("right_sole_link", "surface"),
                 Contact("left_sole_link", "point"))
    analyzer = ManipulabilityAnalyzer(robot, redundant)
    result = BatchEvaluator(analyzer).evaluate(q, v)
    assert (result.constraint_rank == 12).all() and (result.constraint_rows == 15).all()
    for i in range(6):
        _assert_row_equals(result, i, analyzer.compute(q[i], v[i]))
    weighted = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts, "joint_accelerations")
    result = BatchEvaluator(weighted).evaluate(q, v)
    for i in range(6):
        _assert_row_equals(result, i, weighted.compute(q[i], v[i]))
    panda = robots["panda"]
    fixed = ManipulabilityAnalyzer(panda, PRESETS["panda"].contacts)
    q, v = _block(panda, rng, 5)
    result = BatchEvaluator(fixed).evaluate(q, v)
    for i in range(5):
        _assert_row_equals(result, i, fixed.compute(q[i], v[i]))


def test_a_dof_moving_no_mass_leaves_its_rows_to_the_analyzer(rng):
    """Talos with a massless head: M is singular at every row, so each row goes to the analyzer, whose
    numbers the batch gives (not finite: no acceleration bounds a DoF that moves no mass)."""
    robot = PRESETS["talos"].load()  # its own: its model is changed
    robot.model.inertias[robot.model.getJointId("head_2_joint")] = pin.Inertia.Zero()
    analyzer = ManipulabilityAnalyzer(robot, PRESETS["talos"].contacts)
    q, v = _block(robot, rng, 3)
    result = BatchEvaluator(analyzer).evaluate(q, v)
    for i in range(3):
        e = analyzer.compute(q[i], v[i])
        for name in FIELDS:
            np.testing.assert_allclose(getattr(result, name)[i], getattr(e, name), rtol=RTOL, atol=0, err_msg=name)
    assert not np.isfinite(result.matrix).all()


def test_wrong_shapes_are_refused(robots):
    robot = robots["go2"]
    evaluator = BatchEvaluator(ManipulabilityAnalyzer(robot, PRESETS["go2"].contacts))
    with pytest.raises(ConfigurationError, match=r"q must be an \(N, 19\) array"):
        evaluator.evaluate(np.zeros(robot.nq))
    with pytest.raises(ConfigurationError, match=r"v must be an \(2, 18\) array"):
        evaluator.evaluate(np.zeros((2, robot.nq)), np.zeros((3, robot.nv)))
    with pytest.raises(ConfigurationError, match="one contact set per row"):
        evaluator.evaluate_grouped(np.zeros((2, robot.nq)), np.zeros((2, robot.nv)), [()])


def test_stacked_axes_areas_and_radii_equal_the_single_ones(rng):
    """The stacked eigen-decompositions (LAPACK) give the single ones' (Eigen) radii, canonical axes and
    areas, degenerate ones included (a flat ellipsoid, a zero one)."""
    B = rng.normal(size=(200, 3, 3))
    A = B @ B.transpose(0, 2, 1)
    A[0] = np.diag([4.0, 1.0, 0.0])
    A[1] = 0.0
    A[2, :, 2] = A[2, 2, :] = 0.0  # nothing vertical
    radii, axes, volume = principal_axes_stacked(A)
    areas = horizontal_areas(A)
    for i in range(len(A)):
        r, V, vol = principal_axes(A[i])
        assert np.abs(radii[i] - r).max() <= 1e-12 * max(r[0], 1e-300) and volume[i] == pytest.approx(vol, rel=1e-12)
        if r[0] > 0 and r[2] > 1e-6 * r[0]:
            assert np.abs(axes[i] - V).max() <= 1e-10, i
        assert areas[i] == pytest.approx(horizontal_area(A[i]), rel=1e-12, abs=1e-300)


def test_canonical_axes_do_not_flip_along_a_motion(rng):
    """A slowly changing ``A`` gives slowly changing axes (before the canonical signs, one solver's
    eigenvectors could turn by 180 degrees between two cycles), and any solver's give the same."""
    R0 = pin.exp3(rng.normal(size=3))
    w = rng.normal(size=3)
    previous = None
    for t in np.linspace(0.0, 1.0, 200):
        R = R0 @ pin.exp3(0.5 * t * w)
        A = R @ np.diag([9.0, 4.0, 1.0]) @ R.T
        _, V, _ = principal_axes(A)
        _, U = np.linalg.eigh(A)
        assert np.abs(canonical_axes(U[:, ::-1][None])[0] - V).max() < 1e-10
        assert abs(np.linalg.det(V) - 1.0) < 1e-12
        if previous is not None:
            change = np.abs(V - previous).max()
            top = np.abs(V).max(axis=0)  # (a flip happens only where the largest component changes place)
            assert change < 0.1 or (top < 0.75).any(), (t, change)
        previous = V


@pytest.mark.parametrize("feasible_set", ["none", "torque"])
def test_a_bag_block_gives_the_numbers_of_the_per_sample_path(feasible_set, rng):
    """``bag.evaluation.evaluate_block`` (the batch evaluation, as ``comanip analyze`` runs it) against the
    per-sample path it replaced (``BalancePipeline.finish`` on each prepared sample, its numbers taken one by
    one), with the contact set switching inside the block: every number equal, the torque-limit set's too."""
    from comanip_ros.bag.evaluation import BlockNumbers, evaluate_block
    from comanip_ros.conversion import MessageTypes
    from comanip_ros.pipeline import BalancePipeline, PipelineConfig
    from comanip_ros.pipeline.inputs import PreparedState

    types = MessageTypes.from_rosbags()
    feet = [c.frame for c in PRESETS["talos"].contacts]
    config = PipelineConfig.from_parameters({
        "urdf_path": "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf",
        "contacts": feet, "contact": {f: {"kind": "surface"} for f in feet}, "feasible_set": feasible_set})
    pipeline = BalancePipeline(config, types)
    robot = pipeline.robot
    names = [j.name for j in robot.joints]
    sets = [tuple(Contact(f, "surface") for f in feet), (Contact(feet[0], "surface"),)]
    q, v, contacts, bases, stamps, nows = [], [], [], [], [], []
    for k in range(12):
        qk = robot.random_configuration(rng)
        vk = 0.3 * rng.normal(size=robot.nv)
        msg = types.JointState(header=types.Header(stamp=types.Time(sec=1, nanosec=k), frame_id=""), name=names,
                               position=np.array([qk[j.idx_q] for j in robot.joints]),
                               velocity=np.array([vk[j.idx_v] for j in robot.joints]), effort=np.zeros(0))
        now = 1.0 + 1e-3 * k
        assert pipeline.take_joint_state(msg, now)
        prepared = pipeline.prepare(now, sets[(k // 3) % 2])
        assert prepared is not None, pipeline.last_reason
        q.append(prepared.q.copy())
        v.append(prepared.v.copy())
        contacts.append(prepared.contacts)
        bases.append(prepared.base)
        stamps.append(msg.header.stamp)
        nows.append(now)
    q, v = np.array(q), np.array(v)
    assert len(set(contacts)) == 2
    block, failures, _ = evaluate_block(pipeline, q, v, contacts, bases, stamps, nows)
    one_by_one = BlockNumbers(len(nows), config.feasible_set)
    for k in range(len(nows)):
        one_by_one.put(k, pipeline.finish(PreparedState(q[k], v[k], contacts[k], bases[k]), stamps[k], nows[k], False))
    expected = one_by_one.array()
    assert not failures and np.isfinite(block).all() and block.shape == expected.shape
    scale = np.maximum(np.abs(expected).max(axis=0), 1e-300)
    assert (np.abs(block - expected) <= 1e-10 * scale).all(), np.abs(block - expected).max(axis=0) / scale
