"""The evaluation of a posture a caller gives (issue 28's evaluate service, ROS-free): the independent
KKT truth of the oracle for a posture the pipeline never saw, the pipeline's own numbers for the posture
it evaluated, its state untouched, and every bad request answered with a reason."""

import math

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros.core.contacts import Contact
from comanip_ros.core.feasible_set import FeasibleSet
from comanip_ros.core.robots import PRESETS
from comanip_ros.pipeline import BalancePipeline, PipelineConfig
from comanip_ros.pipeline.posture import PostureEvaluator, PostureRequest
from messages import T, joint_state_of
from oracle import constrained_jtau, kkt_com_acceleration

FEET = ("left_sole_link", "right_sole_link")


def _pipeline(robot, **extra) -> BalancePipeline:
    params = {"contacts": list(FEET), "contact": {f: {"kind": "surface", "source": "always"} for f in FEET}}
    params.update(extra)
    return BalancePipeline(PipelineConfig.from_parameters(params), T, robot=robot)


@pytest.fixture(scope="module")
def talos():
    robot = PRESETS["talos"].load()
    return robot, PRESETS["talos"].standing_configuration(robot)


def _request(robot, q, v=None, **kw) -> PostureRequest:
    msg = joint_state_of(robot, q, v)
    return PostureRequest(tuple(msg.name), np.asarray(msg.position), np.asarray(msg.velocity), **kw)


def test_a_posture_the_pipeline_never_saw_gives_the_kkt_truth(talos, rng):
    robot, q0 = talos
    pipeline = _pipeline(robot)
    q = q0.copy()
    q[7:] += rng.uniform(-0.05, 0.05, robot.nv - 6)  # another configuration, the feet still flat
    x, y, z, w = 0.02, -0.03, 0.1, 1.0
    n = math.sqrt(x * x + y * y + z * z + w * w)
    quat = (x / n, y / n, z / n, w / n)
    answer = PostureEvaluator().evaluate(pipeline.model, pipeline.config,
                                         _request(robot, q, contacts=("left_sole_link",), base_orientation=quat), T)
    assert answer.success, answer.reason
    qe = q.copy()
    qe[:3], qe[3:7] = 0.0, quat
    contacts = [Contact("left_sole_link", "surface")]
    e = answer.result.ellipsoid
    Jtau = constrained_jtau(robot, contacts, qe)
    np.testing.assert_allclose(e.Jtau, Jtau, atol=1e-9 * np.abs(Jtau).max())
    center = kkt_com_acceleration(robot, contacts, qe, np.zeros(robot.nv), np.zeros(robot.num_actuated))
    np.testing.assert_allclose(e.center, center, atol=1e-9 * max(np.abs(center).max(), 1.0))
    R = pin.Quaternion(quat[3], *quat[:3]).matrix()
    np.testing.assert_allclose(answer.result.rotation, R, atol=1e-12)  # the outputs' frame: the base's
    assert pipeline.last is None and pipeline.totals["evaluations"] == 0  # the pipeline saw nothing


def test_the_posture_the_pipeline_evaluated_gives_its_numbers_and_leaves_its_state(talos, rng):
    robot, q0 = talos
    pipeline = _pipeline(robot, feasible_set="torque")
    v = np.zeros(robot.nv)
    v[6:] = rng.normal(scale=0.2, size=robot.nv - 6)
    cycle = pipeline.on_joint_state(joint_state_of(robot, q0, v), now=1.0)
    assert cycle is not None
    totals, last = dict(pipeline.totals), pipeline.last
    evaluator = PostureEvaluator()
    for _ in range(2):  # its parts are made once, and kept
        answer = evaluator.evaluate(pipeline.model, pipeline.config, _request(robot, q0, v, contacts=FEET), T)
        assert answer.success, answer.reason
        e, c = answer.result.ellipsoid, cycle.ellipsoid
        np.testing.assert_allclose(e.radii, c.radii, rtol=1e-12)
        np.testing.assert_allclose(e.center, c.center, rtol=1e-12, atol=1e-12)
        assert e.horizontal_area == pytest.approx(c.horizontal_area, rel=1e-12)
        assert answer.feasible_set == FeasibleSet.TORQUE
        assert e.feasible.horizontal.area == pytest.approx(c.feasible.horizontal.area, rel=1e-9)
    assert dict(pipeline.totals) == totals and pipeline.last is last


@pytest.mark.parametrize("case", ["unknown joint", "missing joint", "nan", "lengths", "unknown contact",
                                  "contact twice", "bad quaternion", "bad twist"])
def test_bad_requests_are_answered_with_a_reason(talos, case):
    robot, q0 = talos
    pipeline = _pipeline(robot)
    good = _request(robot, q0, contacts=FEET)
    names, positions = list(good.names), np.array(good.positions)
    request, expected = {
        "unknown joint": (PostureRequest(names + ["no_such_joint"], np.append(positions, 0.0), contacts=FEET),
                          "no_such_joint"),
        "missing joint": (PostureRequest(names[1:], positions[1:], contacts=FEET), names[0]),
        "nan": (PostureRequest(names, np.where(np.arange(positions.size) == 3, np.nan, positions), contacts=FEET),
                names[3]),
        "lengths": (PostureRequest(names, positions[:-1], contacts=FEET), "positions"),
        "unknown contact": (PostureRequest(names, positions, contacts=("left_gripper",)), "left_gripper"),
        "contact twice": (PostureRequest(names, positions, contacts=FEET + FEET[:1]), "twice"),
        "bad quaternion": (PostureRequest(names, positions, contacts=FEET, base_orientation=(0, 0, 0, 0)),
                           "quaternion"),
        "bad twist": (PostureRequest(names, positions, contacts=FEET, base_twist=(0, 0, math.inf, 0, 0, 0)),
                      "twist"),
    }[case]
    answer = PostureEvaluator().evaluate(pipeline.model, pipeline.config, request, T)
    assert not answer.success and answer.result is None
    assert expected in answer.reason and "\n" not in answer.reason


def test_no_model_yet_is_answered_with_a_reason(talos):
    robot, q0 = talos
    pipeline = BalancePipeline(PipelineConfig.from_parameters({}), T)
    answer = PostureEvaluator().evaluate(pipeline.model, pipeline.config, _request(robot, q0), T, pipeline.model_error)
    assert not answer.success and "no robot model" in answer.reason


def test_the_friction_set_is_given_when_asked(talos):
    robot, q0 = talos
    pipeline = _pipeline(robot)
    answer = PostureEvaluator().evaluate(pipeline.model, pipeline.config,
                                         _request(robot, q0, contacts=FEET, feasible_set=FeasibleSet.FRICTION), T)
    assert answer.success, answer.reason
    truth = answer.result.ellipsoid.friction.horizontal  # the evaluation's own friction set
    assert answer.friction is not None and not answer.friction.empty
    assert answer.friction.area == pytest.approx(truth.area, rel=1e-9)
    assert pipeline.config.feasible_set == FeasibleSet.NONE  # the node's parameter unchanged
