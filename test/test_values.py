"""conversion/values.py cycle_values: one evaluation's numbers by the record's names (issue 27, move 3).

Checked against the core's own objects (the ellipsoid, its torque-limit zonotope, a friction set) and
against rotation algebra for the output frame; the bag tools' vectorised rows are checked to be the
same numbers, and every name it gives is the record's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip_ros.conversion.values import cycle_values, friction_values
from comanip_ros.core import metrics
from comanip_ros.core.feasible_set import FeasibleSet
from comanip_ros.core.robots import PRESETS


@pytest.fixture(scope="module")
def standing(talos):
    """Talos standing on both feet: the robot, its configuration, its contacts and its ellipsoid."""
    from comanip_ros import ManipulabilityAnalyzer

    robot, q = talos
    contacts = PRESETS["talos"].contacts
    return robot, q, contacts, ManipulabilityAnalyzer(robot, contacts).compute(q)


#: The friction set's level-cut numbers (asked for by name: more LPs).
LEVEL_CUT = ("friction_level_cut_area", "friction_level_cut_guaranteed_acceleration")


def _rotation(angle: float, axis) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _quaternion_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_world_values_are_the_cores_numbers(standing):
    _, _, contacts, e = standing
    v = cycle_values(e, FeasibleSet.TORQUE, extra=("torque_volume",), contacts=contacts)
    assert set(v) <= {m.name for m in metrics.RECORD}
    np.testing.assert_array_equal(v["radii"], e.radii)
    np.testing.assert_array_equal(v["axes_world"], e.axes)
    np.testing.assert_array_equal(v["center"], e.center)
    np.testing.assert_array_equal(v["com"], e.com)
    assert v["volume"] == pytest.approx(4 / 3 * math.pi * np.prod(e.radii), rel=1e-12)
    z = e.feasible
    assert v["torque_horizontal_area"] == z.horizontal.area and v["s_in"] == z.s_in and v["s_out"] == z.s_out
    assert v["torque_level_cut_guaranteed_acceleration"] == z.level_cut.guaranteed_acceleration
    assert v["torque_volume"] == z.volume
    assert v["contacts"] == "|".join(c.frame for c in contacts) and v["contact_count"] == 2
    assert "torque_volume" not in cycle_values(e, FeasibleSet.TORQUE)  # its hull only when asked for
    assert not any(name.startswith("torque_") for name in cycle_values(e))


def test_output_values_are_the_world_values_rotated(standing):
    _, _, _, e = standing
    R = _rotation(0.7, (0.2, -0.3, 1.0))  # world from output
    v = cycle_values(e, frame="output", rotation=R)
    np.testing.assert_allclose(R @ v["center"], e.center, atol=1e-12)
    axes = _quaternion_matrix(v["axes"])
    np.testing.assert_allclose(R @ axes, e.axes, atol=1e-9)  # the axes, back in the world
    assert v["horizontal_area"] == float(e.horizontal_area)  # the horizontal plane is the world's
    with pytest.raises(ValueError, match="needs the rotation"):
        cycle_values(e, frame="output")
    with pytest.raises(ValueError, match="is none of"):
        cycle_values(e, frame="base")


def test_friction_values_of_the_set_and_of_its_numbers_agree(standing):
    from comanip_ros.feasible.friction import FrictionSetSolver
    from comanip_ros.pipeline.friction import friction_numbers

    robot, q, contacts, _ = standing
    f = FrictionSetSolver(robot, contacts).compute(q)
    of_set = friction_values(f, extra=LEVEL_CUT)
    of_numbers = friction_values(friction_numbers(f))
    assert of_set["friction_horizontal_area"] == pytest.approx(f.horizontal.area, rel=1e-12)
    assert of_set["friction_horizontal_area"] > 0 and of_set["friction_empty"] is False
    for name in ("friction_horizontal_area", "friction_guaranteed_acceleration", "friction_level_cut_area",
                 "friction_level_cut_guaranteed_acceleration", "friction_empty", "friction_most_violated"):
        assert of_set[name] == pytest.approx(of_numbers[name], rel=1e-9) if isinstance(of_set[name], float) \
            else of_set[name] == of_numbers[name], name
    assert "friction_level_cut_area" not in friction_values(f)  # its LPs only when asked for
    assert set(of_numbers) <= {m.name for m in metrics.RECORD if m.feasible_set is FeasibleSet.FRICTION}


@pytest.mark.parametrize("feasible_set", [FeasibleSet.NONE, FeasibleSet.TORQUE], ids=str)
def test_the_bag_tools_rows_are_cycle_values_in_the_output_frame(standing, feasible_set):
    """BlockNumbers (the per-sample rows, vectors rotated per block) holds, at the record's positions,
    cycle_values' numbers in the output frame, one evaluation at a time (rotations differ per row)."""
    from types import SimpleNamespace

    from comanip_ros import ManipulabilityAnalyzer
    from comanip_ros.bag.columns import number_index
    from comanip_ros.bag.evaluation import BlockNumbers

    robot, q, contacts, _ = standing
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    rng = np.random.default_rng(27)
    results = []
    for k in range(4):
        qk = q.copy()
        qk[7:] += 0.05 * rng.standard_normal(robot.nq - 7)
        results.append(SimpleNamespace(ellipsoid=analyzer.compute(qk),
                                       rotation=_rotation(0.4 * k, rng.standard_normal(3))))
    block = BlockNumbers(len(results) + 1, feasible_set)
    for k, result in enumerate(results):
        block.put(k, result)
    block.put(len(results), None)  # a failed sample: a NaN row
    numbers, index = block.array(), number_index(feasible_set)
    assert numbers.shape == (len(results) + 1, len(index)) and np.all(np.isnan(numbers[-1]))
    checked = set()
    for k, result in enumerate(results):
        v = cycle_values(result.ellipsoid, feasible_set, frame="output", rotation=result.rotation)
        for name, value in v.items():
            for column, x in zip(metrics.metric(name).columns, np.atleast_1d(value)):
                assert numbers[k, index[column]] == pytest.approx(float(x), rel=1e-9, abs=1e-12), (k, column)
                checked.add(column)
    assert checked == set(index)  # every column of the rows
