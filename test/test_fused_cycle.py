"""The fused cycle (issue 29): one evaluation does each Pinocchio pass once.

Every Pinocchio algorithm an evaluation may call is wrapped, in ``pinocchio`` and wherever a module of
the package bound it at import, and counted over one ``compute`` (after a first one, which resolves the
layout): no algorithm twice, one mass-matrix pass (``crba`` where the compiled kernel factorises ``M``, else
``computeMinverse``), at most one pass over the tree at the velocity (``nonLinearEffects``, ``rnea``,
``forwardKinematics`` with ``v``, ...), no joint Jacobians computed again where the mass-matrix pass leaves
them, and per contact one frame Jacobian and one drift. The drift read from ``nonLinearEffects`` is
checked against Pinocchio's own second-order forward kinematics, called here.
"""

from __future__ import annotations

import collections
import sys

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import Contact, ManipulabilityAnalyzer
from comanip_ros.core import analyzer as analyzer_module
from comanip_ros.core.robots import PRESETS
from comanip_ros.core.weighting import Weighting
from oracle import consistent_velocity

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: Pinocchio's algorithms that pass over the kinematic tree, and the frame-level reads.
TREE_PASSES = (
    "crba", "computeMinverse", "computeAllTerms", "aba", "forwardDynamics", "constraintDynamics",
    "nonLinearEffects", "rnea", "computeGeneralizedGravity", "computeCoriolisMatrix",
    "forwardKinematics", "framesForwardKinematics", "updateFramePlacements", "computeJointJacobians",
    "computeFrameJacobian", "centerOfMass", "jacobianCenterOfMass", "computeTotalMass", "ccrba",
    "computeCentroidalMap", "computeCentroidalMomentum", "computeJointJacobiansTimeVariation",
    "normalize", "isNormalized",
)
FRAME_READS = ("getFrameJacobian", "getFrameClassicalAcceleration", "getFrameAcceleration", "getFrameVelocity",
               "updateFramePlacement")
#: The passes that compute the joints' velocities (one is enough for the bias and every drift).
VELOCITY_PASSES = ("nonLinearEffects", "rnea", "forwardKinematics", "computeAllTerms", "aba", "forwardDynamics",
                   "constraintDynamics", "computeCoriolisMatrix", "computeCentroidalMomentum",
                   "computeJointJacobiansTimeVariation")


@pytest.fixture
def pinocchio_calls(monkeypatch):
    """Counts every call of the functions above, with its first arguments after (model, data)."""
    calls: collections.Counter = collections.Counter()
    wrappers = {}
    for name in TREE_PASSES + FRAME_READS:
        original = getattr(pin, name, None)
        if original is None:
            continue

        def counted(*args, _name=name, _original=original, **kwargs):
            key = _name
            if _name in FRAME_READS:  # per frame id
                key = (_name, args[2])
            elif _name == "forwardKinematics" and len(args) == 3:  # (model, data, q): no velocity
                key = "forwardKinematics(q)"
            calls[key] += 1
            return _original(*args, **kwargs)

        wrappers[id(original)] = counted
        monkeypatch.setattr(pin, name, counted)
    # the package's modules bind some at import ("_computeMinverse = pin.computeMinverse"): those too
    for module_name, module in list(sys.modules.items()):
        if module_name.startswith("comanip_ros") and module is not None:
            for attribute, value in list(vars(module).items()):
                if id(value) in wrappers:
                    monkeypatch.setattr(module, attribute, wrappers[id(value)])
    return calls


CASES = {
    "talos double support": ("talos", PRESETS["talos"].contacts, "torque_limits"),
    "go2 four feet": ("go2", PRESETS["go2"].contacts, "torque_limits"),
    "panda fixed base": ("panda", (), "torque_limits"),
    "panda with a point contact": ("panda", (Contact("panda_hand_tcp", "point"),), "torque_limits"),
    "talos joint accelerations": ("talos", PRESETS["talos"].contacts, "joint_accelerations"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_one_evaluation_does_each_pinocchio_pass_once(case, pinocchio_calls, robots, rng):
    name, contacts, weighting = CASES[case]
    robot = robots[name]
    analyzer = ManipulabilityAnalyzer(robot, contacts, Weighting(weighting))
    q = PRESETS[name].standing_configuration(robot) if robot.floating_base else pin.neutral(robot.model) + 0.1
    v = consistent_velocity(robot, contacts, q, rng, 0.3)
    analyzer.compute(q, v)
    pinocchio_calls.clear()
    e = analyzer.compute(q, v)
    e.radii, e.axes, e.center, e.horizontal_area, e.volume
    calls = dict(pinocchio_calls)
    assert calls, "nothing counted: the wrappers missed the analyzer's calls"
    twice = {key: n for key, n in calls.items() if n > 1}
    assert not twice, f"called more than once in one evaluation: {twice} (all: {calls})"
    velocity = {key: n for key, n in calls.items() if key in VELOCITY_PASSES}
    assert sum(velocity.values()) == 1, f"passes over the tree at the velocity: {velocity} (all: {calls})"
    # one mass-matrix pass: crba where the compiled kernel factorises M (contacts, a diagonal weighting),
    # else computeMinverse; neither recomputes the joint Jacobians where it leaves them
    from comanip_ros.core import kernel
    if kernel.compiled() and contacts and Weighting(weighting).is_diagonal:
        assert calls.get("crba") == 1 and "computeMinverse" not in calls, calls
        fills = analyzer_module.crba_fills_kinematics(robot.model)
    else:
        assert calls.get("computeMinverse") == 1 and "crba" not in calls, calls
        fills = analyzer_module.minverse_fills_jacobians(robot.model)
    if fills:
        assert "computeJointJacobians" not in calls, calls
    frames = [robot.frame_id(c.frame) for c in contacts]
    for read in ("getFrameJacobian", "getFrameClassicalAcceleration"):
        assert sorted(k[1] for k in calls if isinstance(k, tuple) and k[0] == read) == sorted(frames), calls


@pytest.mark.parametrize("case", list(CASES))
def test_the_drift_read_from_the_bias_pass_is_pinocchios_second_order_kinematics(case, robots, rng):
    """``Jcdot v`` of the dynamics and the centre against ``forwardKinematics(q, v, 0)`` (and, off contacts,
    the CoM drift ``centerOfMass`` gives after it), evaluated here on a Data of their own."""
    name, contacts, weighting = CASES[case]
    robot = robots[name]
    model = robot.model
    q = PRESETS[name].standing_configuration(robot) if robot.floating_base else pin.neutral(model) + 0.1
    if robot.floating_base:
        q[:3] = 0.0  # the dynamics are evaluated with the base at the origin
    v = consistent_velocity(robot, contacts, q, rng, 0.5)
    e = ManipulabilityAnalyzer(robot, contacts, Weighting(weighting)).compute(q, v)
    dyn = e.dynamics
    data = model.createData()
    pin.forwardKinematics(model, data, q, dyn.v, np.zeros(model.nv))
    drift = [pin.getFrameClassicalAcceleration(model, data, robot.frame_id(c.frame), LWA) for c in contacts]
    gamma = np.concatenate([a.linear if c.kind == "point" else a.vector for a, c in zip(drift, contacts)] or [[]])
    np.testing.assert_allclose(dyn.gamma, gamma, rtol=0, atol=1e-12 * max(1.0, np.abs(gamma).max(initial=0.0)))
    # the centre from the same drift: cddot_vg = Jdot v - J P M^-1 (h + g) - K Jcdot v (fixed base or a joint
    # weighting: the CoM's own drift from centerOfMass; free base, diagonal weighting: the centroidal form)
    pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, False)
    J = pin.jacobianCenterOfMass(model, data, q, False)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(model, data, q, dyn.v)
    Minv = np.linalg.inv(M)
    if contacts:
        Jc = dyn.Jc
        S = Jc @ Minv @ Jc.T
        K = J @ Minv @ Jc.T @ np.linalg.pinv(S, rcond=1e-9, hermitian=True)
        JPM = J @ Minv - K @ Jc @ Minv
        expected = data.acom[0] - JPM @ nle - K @ gamma
    else:
        expected = data.acom[0] - J @ Minv @ nle
    if robot.floating_base and not contacts:
        expected = model.gravity.linear
    np.testing.assert_allclose(e.center, expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))


def test_reused_buffers_carry_nothing_between_weightings_and_contacts(robots, rng):
    """The layout's buffers are reused: a joint weighting fills the CoM rows the centroidal form leaves
    zero; after switching back (and after other contacts in between) each result is a fresh analyzer's."""
    robot = robots["talos"]
    feet = PRESETS["talos"].contacts
    q = PRESETS["talos"].standing_configuration(robot)
    v = consistent_velocity(robot, feet, q, rng, 0.3)
    fresh = ManipulabilityAnalyzer(robot, feet).compute(q, v)
    analyzer = ManipulabilityAnalyzer(robot, feet, Weighting("joint_accelerations"))
    analyzer.compute(q, v)
    analyzer.compute(q, v, contacts=feet[:1])
    analyzer.weighting = "torque_limits"
    analyzer.compute(q, v, contacts=())
    again = analyzer.compute(q, v)
    for field in ("matrix", "center", "radii", "axes", "Jtau", "com"):
        np.testing.assert_array_equal(getattr(again, field), getattr(fresh, field), err_msg=field)
    np.testing.assert_array_equal(again.dynamics.gamma, fresh.dynamics.gamma)
    np.testing.assert_array_equal(again.dynamics.Jc, fresh.dynamics.Jc)


@pytest.mark.parametrize("name", ["talos", "go2"])
def test_the_batch_does_each_pass_once_per_row(name, pinocchio_calls, robots, rng):
    """A block of N rows: per row one mass-matrix pass (``crba`` with the cycle's compiled kernel, which
    factorises ``M``, else ``computeMinverse``), one pass at the velocity and per contact one frame Jacobian
    and one drift; with the kernel each row's passes run back to back, so no placements are computed again
    (numpy's stacked form does once per row: its second loop's)."""
    from comanip_ros.core import kernel
    from comanip_ros.core.batch import BatchEvaluator

    robot, contacts = robots[name], PRESETS[name].contacts
    evaluator = BatchEvaluator(ManipulabilityAnalyzer(robot, contacts))
    n = 5
    q = np.array([robot.random_configuration(rng) for _ in range(n)])
    v = 0.3 * rng.normal(size=(n, robot.nv))
    evaluator.evaluate(q[:1], v[:1])  # the layout resolved
    pinocchio_calls.clear()
    result = evaluator.evaluate(q, v)
    assert result.valid.all()
    calls = dict(pinocchio_calls)
    mass = "crba" if kernel.compiled() else "computeMinverse"
    assert calls.get(mass) == n and not {"crba", "computeMinverse"} - {mass} & set(calls), calls
    assert [k for k in calls if k in VELOCITY_PASSES] == ["nonLinearEffects"] and calls["nonLinearEffects"] == n, calls
    for read in ("getFrameJacobian", "getFrameClassicalAcceleration"):
        assert sorted(k[1] for k, c in calls.items() if isinstance(k, tuple) and k[0] == read for _ in range(c)) \
            == sorted(robot.frame_id(c.frame) for c in contacts for _ in range(n)), calls
    assert calls.get("forwardKinematics(q)", 0) == (0 if kernel.compiled() else n), calls
