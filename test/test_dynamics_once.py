"""One contact dynamics per evaluation (issue 27): computed once, in one convention, used by every set.

- :class:`ContactDynamics` against Pinocchio primitives called here (``crba``, ``computeFrameJacobian``,
  ``rnea``, ``framesForwardKinematics``), and its factor against numpy's pseudo-inverse;
- a free body in flight: exactly the zero ellipsoid, its centre gravity;
- the count: Pinocchio's mass-matrix algorithms called once per evaluation with its friction set, in the
  API and in a bag analysis (what ``benchmarks/count_dynamics.py`` measured as 2), counted by wrapping
  the ``pinocchio`` functions and the analyzer's one call site (bound at import).
"""

from __future__ import annotations

import collections
import pickle

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import Contact, ManipulabilityAnalyzer
from comanip_ros.core import analyzer as analyzer_module
from comanip_ros.core.dynamics import ContactDynamics, ContactFactor
from comanip_ros.core.robots import PRESETS
from oracle import consistent_velocity

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Pinocchio's algorithms that compute the mass matrix (or its inverse) on their way.
MASS_MATRIX = ("crba", "computeMinverse", "computeAllTerms", "aba", "forwardDynamics", "constraintDynamics")


@pytest.mark.parametrize("name, contacts", [
    ("talos", PRESETS["talos"].contacts),
    ("go2", PRESETS["go2"].contacts),
    ("talos", PRESETS["talos"].contacts + (Contact("left_sole_link", "point"),)),  # redundant rows
])
def test_contact_dynamics_is_pinocchios(name, contacts, robots, rng):
    robot = robots[name]
    q = PRESETS[name].standing_configuration(robot)
    q[:3] = (0.4, -0.2, 0.1)  # evaluated with the base at the origin
    v = consistent_velocity(robot, contacts, q, rng, 0.5)
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    e = analyzer.compute(q, v)
    analyzer.compute(robot.random_configuration(rng), v)  # the next cycle changes nothing of the first's
    dyn = e.dynamics
    assert isinstance(dyn, ContactDynamics) and e.in_frame(e.base_rotation).dynamics is dyn
    model, data = robot.model, robot.model.createData()
    q0 = q.copy()
    q0[:3] = 0.0
    np.testing.assert_array_equal(dyn.q, q0)
    M = pin.crba(model, data, q0)
    M = np.triu(M) + np.triu(M, 1).T
    pin.framesForwardKinematics(model, data, q0)
    rows, rotations = [], []
    for c in contacts:
        fid = model.getFrameId(c.frame)
        J = pin.computeFrameJacobian(model, data, q0, fid, LWA)
        rows.append(J[:3] if c.kind == "point" else J)
        rotations.append(data.oMf[fid].rotation.copy())
    Jc = np.vstack(rows)
    np.testing.assert_allclose(dyn.Jc, Jc, atol=1e-12)
    JcM = Jc @ np.linalg.inv(M)
    np.testing.assert_allclose(dyn.JcM, JcM, rtol=0, atol=1e-9 * np.abs(JcM).max())
    for R, mine in zip(rotations, dyn.rotations):
        np.testing.assert_allclose(mine, R, atol=1e-12)
    # v projected onto the contacts: Jc v = 0, and v - v_given in range(M^-1 Jc^T).
    assert np.abs(Jc @ dyn.v).max() <= 1e-9 * max(np.abs(v).max(), 1.0)
    np.testing.assert_allclose(dyn.nle, pin.rnea(model, data, q0, dyn.v, np.zeros(robot.nv)), atol=1e-9)
    pin.forwardKinematics(model, data, q0, dyn.v, np.zeros(robot.nv))
    drift = [pin.getFrameClassicalAcceleration(model, data, model.getFrameId(c.frame), LWA) for c in contacts]
    gamma = np.concatenate([a.linear if c.kind == "point" else a.vector for a, c in zip(drift, contacts)])
    np.testing.assert_allclose(dyn.gamma, gamma, atol=1e-9)
    assert dyn.mass == pytest.approx(pin.computeTotalMass(model), rel=1e-12)
    # The factor: S_cc^+ and the null space of S_cc, as numpy's.
    S = Jc @ np.linalg.solve(M, Jc.T)
    R = rng.normal(size=(len(S), 4))
    Splus = np.linalg.pinv(S, rcond=1e-9, hermitian=True)
    np.testing.assert_allclose(dyn.factor.solve(R), Splus @ R, rtol=1e-6, atol=1e-6 * np.abs(Splus @ R).max())
    assert dyn.factor.rank == np.linalg.matrix_rank(S, 1e-9 * np.abs(S).max(), hermitian=True) == e.constraint_rank
    N = dyn.factor.null_space()
    assert N.shape == (len(S), len(S) - dyn.factor.rank)
    assert np.abs(S @ N).max() <= 1e-9 * np.abs(S).max() if N.size else True
    # It travels (the node's friction worker is handed it): the factor is made again, the same.
    back = pickle.loads(pickle.dumps(dyn))
    np.testing.assert_allclose(back.factor.solve(R), dyn.factor.solve(R), rtol=1e-12, atol=1e-12)
    assert back.contacts == dyn.contacts and back.factor.rank == dyn.factor.rank


def test_a_free_body_in_flight_has_exactly_the_zero_ellipsoid(robots, rng):
    """No contact, floating base: the torques cannot move the CoM (momentum), which falls at g. Exactly
    zero (not round-off: a threshold on the area or an empty-set test then holds)."""
    robot = robots["talos"]
    q = PRESETS["talos"].standing_configuration(robot)
    e = ManipulabilityAnalyzer(robot, ()).compute(q, 0.3 * rng.normal(size=robot.nv))
    assert not np.any(e.matrix) and not np.any(e.Jtau)
    np.testing.assert_array_equal(e.center, robot.model.gravity.linear)
    assert e.horizontal_area == 0.0 and e.volume == 0.0 and not np.any(e.radii)
    # A fixed base without contacts keeps its ellipsoid.
    panda = robots["panda"]
    assert np.any(ManipulabilityAnalyzer(panda, ()).compute(pin.neutral(panda.model)).matrix)


@pytest.fixture
def mass_matrix_calls(monkeypatch):
    """Counts the mass-matrix algorithms called through ``pinocchio`` and the analyzer's bound call site;
    the analyzer's once-per-analyzer probes (:func:`minverse_fills_jacobians`, :func:`crba_fills_kinematics`)
    and the model's check at its load (``_require_mass``) are counted apart."""
    calls: collections.Counter = collections.Counter()
    probing = []
    for name in MASS_MATRIX:
        if hasattr(pin, name):
            original = getattr(pin, name)

            def counted(*args, _name=name, _original=original, **kwargs):
                if not probing:
                    calls[_name] += 1
                return _original(*args, **kwargs)

            monkeypatch.setattr(pin, name, counted)
    monkeypatch.setattr(analyzer_module, "_computeMinverse", pin.computeMinverse)
    monkeypatch.setattr(analyzer_module, "_crba", pin.crba)
    from comanip_ros.core import model as model_module
    for module, name in ((analyzer_module, "minverse_fills_jacobians"), (analyzer_module, "crba_fills_kinematics"),
                         (model_module, "_require_mass")):
        def counted_probe(*args, _probe=getattr(module, name)):
            calls["probe"] += 1
            probing.append(True)
            try:
                return _probe(*args)
            finally:
                probing.pop()

        monkeypatch.setattr(module, name, counted_probe)
    return calls


def _mass_matrices(calls) -> int:
    return sum(calls[name] for name in MASS_MATRIX)


def test_one_mass_matrix_per_evaluation_with_its_friction_set(mass_matrix_calls, robots, rng):
    preset = PRESETS["talos"]
    robot = robots["talos"]
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts)
    q = preset.standing_configuration(robot)
    v = consistent_velocity(robot, preset.contacts, q, rng, 0.1)
    analyzer.compute(q, v).friction.horizontal  # warm: the solver made once
    mass_matrix_calls.clear()
    for _ in range(3):
        e = analyzer.compute(q, v)
        z, f = e.feasible, e.friction
        z.horizontal.area, f.horizontal.area, f.level_cut.area
    assert _mass_matrices(mass_matrix_calls) == 3, dict(mass_matrix_calls)


def test_one_mass_matrix_per_sample_in_a_bag_analysis(mass_matrix_calls, tmp_path):
    from comanip_ros.bag.analysis import analyze_bag
    from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag
    from comanip_ros.pipeline import PipelineConfig

    bag = write_demo_bag(tmp_path / "bag", duration=0.4, rate=50.0)
    config = PipelineConfig.from_parameters({**TALOS_PARAMETERS, "feasible_set": "friction"})
    mass_matrix_calls.clear()
    summary = analyze_bag(bag, config, tmp_path / "out", figure=False, feasible_every=1)
    assert summary.evaluated >= 10
    assert _mass_matrices(mass_matrix_calls) == summary.evaluated, (dict(mass_matrix_calls), summary.evaluated)


def test_the_friction_worker_uses_the_cycles_dynamics(rng):
    """The node's friction worker (a real spawned process, no ROS) is handed the cycle's result: its set is
    that result's, not that of the state sent beside it (which it would have evaluated again)."""
    import threading

    from comanip_ros.bag.demo import TALOS_PARAMETERS
    from comanip_ros.core import RobotModel
    from comanip_ros.pipeline import PipelineConfig
    from comanip_ros.pipeline.friction import FrictionWorker, friction_numbers
    from comanip_ros.pipeline.model import make_frictions, make_weighting

    config = PipelineConfig.from_parameters({**TALOS_PARAMETERS, "feasible_set": "friction"})
    text = PRESETS["talos"].urdf_path().read_text()
    robot = RobotModel.from_urdf(text, floating_base=config.floating_base, passive_joints=config.passive_joints,
                                 effort_limits=config.effort_limits)
    contacts = PRESETS["talos"].contacts
    analyzer = ManipulabilityAnalyzer(robot, contacts, make_weighting(config, robot), frictions=make_frictions(config))
    q = PRESETS["talos"].standing_configuration(robot)
    v = consistent_velocity(robot, contacts, q, rng, 0.3)
    e = analyzer.compute(q, v)
    other = q.copy()
    other[7:] += 0.2
    expected = friction_numbers(e.friction, True)
    assert friction_numbers(analyzer.compute(other, v).friction).area != pytest.approx(expected.area, rel=1e-3)

    got, done = [], threading.Event()
    worker = FrictionWorker(config, text, lambda meta, numbers, error: (got.append((meta, numbers, error)), done.set()))
    try:
        deadline = 120.0
        while worker.state == "starting" and deadline > 0:
            done.wait(0.1)
            deadline -= 0.1
        assert worker.state == "ready", worker.failure
        assert worker.submit(other, v, e.contacts, "cycle 1", e.in_frame(e.base_rotation))
        assert done.wait(60.0)
        done.clear()
        assert worker.submit(q, v, e.contacts, "cycle 2")  # no dynamics handed: the worker evaluates (q, v)
        assert done.wait(60.0)
    finally:
        worker.close()
    meta, numbers, error = got[1]
    assert meta == "cycle 2" and not error, error
    assert numbers.area == pytest.approx(expected.area, rel=1e-9)
    meta, numbers, error = got[0]
    assert meta == "cycle 1" and not error, error
    assert numbers.area == pytest.approx(expected.area, rel=1e-9)
    assert numbers.level_cut_area == pytest.approx(expected.level_cut_area, rel=1e-9)
    np.testing.assert_allclose(numbers.center, expected.center, atol=1e-12)
