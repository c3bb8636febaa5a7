"""How often one evaluation computes the robot's dynamics (issue 27's measure; test/test_dynamics_once.py asserts it).

Counts the calls of Pinocchio's algorithms by wrapping them in ``pinocchio``'s namespace *before*
``comanip_ros`` is imported (the analyzer binds some of them at import time), then evaluates Talos in
double support (its standing configuration, a small velocity):

- ``compute``: one ``ManipulabilityAnalyzer.compute``;
- ``+ feasible``: that result's torque-limit zonotope (``e.feasible``, its numbers read);
- ``+ friction``: that result's friction set (``e.friction``, its horizontal polygon read);
- ``friction worker request``: what the node's friction worker does per request (``pipeline/friction.py``
  ``_serve``: the friction set of the cycle's result it is handed, ``analyzer_friction_set``, then
  ``friction_numbers``), in this process; the node evaluated the cycle once in its own process;
- ``bag analysis``: ``analyze_bag`` of a short demo bag, per evaluated sample, with ``feasible_set``
  none, torque and friction (``feasible_every`` 1).

Groups: the mass matrix (``crba``, ``computeMinverse``, ``computeAllTerms``, ``aba``, ``forwardDynamics``,
``constraintDynamics``), the bias (``nonLinearEffects``, ``rnea``) and the kinematics (Jacobians,
forward kinematics, centre of mass). The mass matrix: one per evaluation, with or without its friction set.
Run: ``python benchmarks/count_dynamics.py``.
"""

from __future__ import annotations

import collections
import sys
import tempfile
from pathlib import Path

import pinocchio as pin

#: Pinocchio's algorithms counted, by group.
GROUPS = {
    "mass matrix": ("crba", "computeMinverse", "computeAllTerms", "aba", "forwardDynamics", "constraintDynamics"),
    "bias": ("nonLinearEffects", "rnea"),
    "kinematics": ("computeJointJacobians", "forwardKinematics", "framesForwardKinematics", "updateFramePlacements",
                   "jacobianCenterOfMass", "centerOfMass"),
}
CALLS: collections.Counter = collections.Counter()


def _wrap(name: str) -> None:
    original = getattr(pin, name)

    def counted(*args, **kwargs):
        CALLS[name] += 1
        return original(*args, **kwargs)

    setattr(pin, name, counted)


for _names in GROUPS.values():
    for _name in _names:
        if hasattr(pin, _name):
            _wrap(_name)

import numpy as np  # noqa: E402 - after the wrapping, on purpose

from comanip_ros import ManipulabilityAnalyzer  # noqa: E402
from comanip_ros.bag.analysis import analyze_bag  # noqa: E402
from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag  # noqa: E402
from comanip_ros.core.robots import PRESETS  # noqa: E402
from comanip_ros.pipeline import PipelineConfig  # noqa: E402
from comanip_ros.feasible.friction import analyzer_friction_set  # noqa: E402
from comanip_ros.pipeline.friction import friction_numbers, portable_evaluation  # noqa: E402


def _grouped(calls: collections.Counter, per: float = 1.0) -> str:
    parts = []
    for group, names in GROUPS.items():
        found = {n: calls[n] / per for n in names if calls[n]}
        total = sum(found.values())
        parts.append(f"{group} {total:g} (" + ", ".join(f"{n} {k:g}" for n, k in found.items()) + ")")
    return "; ".join(parts)


def _count(fn) -> collections.Counter:
    CALLS.clear()
    fn()
    return collections.Counter(CALLS)


def main() -> int:
    preset = PRESETS["talos"]
    robot = preset.load()
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts, "torque_limits")
    q = preset.standing_configuration(robot)
    v = 0.1 * np.random.default_rng(0).normal(size=robot.nv)
    analyzer.compute(q, v).friction.horizontal  # warm: layouts, solvers made once
    holder = {}

    def compute():
        holder["e"] = analyzer.compute(q, v)

    def feasible():
        z = holder["e"].feasible
        z.horizontal.area, z.level_cut.area, z.s_in, z.s_out

    def friction():
        holder["e"].friction.horizontal.area

    def worker_request():
        friction_numbers(analyzer_friction_set(analyzer, portable_evaluation(holder["e"])))

    print("Talos, double support, one evaluation:")
    for label, fn in (("compute", compute), ("+ feasible", feasible), ("+ friction", friction),
                      ("friction worker request", worker_request)):
        print(f"  {label:24s} {_grouped(_count(fn))}")
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_demo_bag(Path(tmp) / "bag", duration=1.0, rate=50.0)
        print("bag analysis (demo bag, 1 s at 50 Hz), per evaluated sample:")
        for feasible_set in ("none", "torque", "friction"):
            config = PipelineConfig.from_parameters({**TALOS_PARAMETERS, "feasible_set": feasible_set})
            out = {}

            def analyse():
                out["s"] = analyze_bag(bag, config, Path(tmp) / feasible_set, figure=False)

            calls = _count(analyse)
            print(f"  {feasible_set:24s} {_grouped(calls, out['s'].evaluated)}  ({out['s'].evaluated} samples)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
