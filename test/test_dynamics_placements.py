"""The contact frames' placements of a :class:`ContactDynamics`: computed when read, not in every evaluation.

Only the friction set reads them (its cones' rotations), so the per-cycle evaluation must not pay for
them (issue 27: copying them in every evaluation made Go2's evaluation 10 % slower). Counted by
wrapping Pinocchio's frame-placement functions, in ``pinocchio`` and at the analyzer's bound call sites;
the placements read later are those of the evaluated configuration, against Pinocchio called here, even
after the analyzer has evaluated another configuration, and after a trip through pickle.
"""

from __future__ import annotations

import collections
import pickle

import numpy as np
import pinocchio as pin
import pytest

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.core import analyzer as analyzer_module
from comanip_ros.core.robots import PRESETS
from oracle import consistent_velocity

#: Pinocchio's functions that compute frame placements.
PLACEMENTS = ("updateFramePlacement", "updateFramePlacements", "framesForwardKinematics")


@pytest.fixture
def placement_calls(monkeypatch):
    calls: collections.Counter = collections.Counter()
    for name in PLACEMENTS:
        original = getattr(pin, name)

        def counted(*args, _name=name, _original=original, **kwargs):
            calls[_name] += 1
            return _original(*args, **kwargs)

        monkeypatch.setattr(pin, name, counted)
        bound = f"_{name}"
        if hasattr(analyzer_module, bound):  # a call site bound at import
            monkeypatch.setattr(analyzer_module, bound, counted)
    return calls


def _rotations(robot, contacts, q) -> list:
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return [data.oMf[model.getFrameId(c.frame)].rotation.copy() for c in contacts]


@pytest.mark.parametrize("name", ["go2", "talos"])
def test_an_evaluation_computes_no_frame_placement(placement_calls, name, robots, rng):
    robot, contacts = robots[name], PRESETS[name].contacts
    analyzer = ManipulabilityAnalyzer(robot, contacts)
    q = PRESETS[name].standing_configuration(robot)
    q[:3] = (0.3, -0.1, 0.05)  # the base moved: evaluated at the origin
    v = consistent_velocity(robot, contacts, q, rng, 0.3)
    analyzer.compute(q, v)
    placement_calls.clear()
    e = analyzer.compute(q, v)
    assert sum(placement_calls.values()) == 0, dict(placement_calls)

    other = q.copy()
    other[7:] += 0.3  # the analyzer's Data moves on: the first result's placements stay its own
    analyzer.compute(other, v)
    q0 = q.copy()
    q0[:3] = 0.0
    expected = _rotations(robot, contacts, q0)
    for R, mine in zip(expected, e.dynamics.rotations):
        np.testing.assert_allclose(mine, R, atol=1e-12)
    assert any(np.abs(a - b).max() > 1e-3 for a, b in zip(expected, _rotations(robot, contacts, other)))
    # Pickled (the friction worker's copy) with its placements, without the model.
    back = pickle.loads(pickle.dumps(e.dynamics))
    assert back.model is None
    for R, mine in zip(expected, back.rotations):
        np.testing.assert_allclose(mine, R, atol=1e-12)
    np.testing.assert_array_equal(back.Jc, e.dynamics.Jc)
    assert back.contacts == e.dynamics.contacts and back.frame_ids == e.dynamics.frame_ids
