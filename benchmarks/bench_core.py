"""Benchmark of the per-cycle computation, as ratios measured in one run.

For Talos double support, Go2 on four feet and G1 double support it prints the median time of:

- one full evaluation with ``ManipulabilityAnalyzer.compute`` (shape and centre, radii, axes and
  horizontal area read),
- a naive implementation of eq. (10) with explicit inverses (shape only: ``A`` and its eigen-
  decomposition),
- one ``pinocchio.crba`` call,

interleaved over rounds so that machine noise hits all three alike, and the ratios
``full / crba`` and ``naive / full``. Run: ``python benchmarks/bench_core.py [--rounds N]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import timeit

import numpy as np
import pinocchio as pin

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.core.robots import PRESETS

CASES = (("talos", "Talos double support"), ("go2", "Go2 four feet"), ("g1", "G1 double support"))


def naive_shape(robot, data, contacts, q, winv_actuated):
    """Eq. (10) literally: M^-1, Jc# = M^-1 Jc^T (Jc M^-1 Jc^T)^+, P = I - Jc# Jc, Jtau = J P M^-1 B."""
    model = robot.model
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    Minv = np.linalg.inv(M)
    pin.computeJointJacobians(model, data, q)
    rows = []
    for c in contacts:
        fid = model.getFrameId(c.frame)
        if c.kind == "point":
            rows.append(pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3])
        else:
            rows.append(pin.getFrameJacobian(model, data, fid, pin.LOCAL))
    Jc = np.vstack(rows)
    J = pin.jacobianCenterOfMass(model, data, q)
    Jsharp = Minv @ Jc.T @ np.linalg.pinv(Jc @ Minv @ Jc.T)
    P = np.eye(model.nv) - Jsharp @ Jc
    B = np.eye(model.nv)[:, robot.actuated_dofs]
    Jtau = J @ P @ Minv @ B
    A = Jtau @ np.diag(winv_actuated) @ Jtau.T
    return A, np.linalg.eigh(A)


def measure(name: str, rounds: int, number: int) -> dict:
    preset = PRESETS[name]
    robot = preset.load()
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts, "torque_limits")
    rng = np.random.default_rng(0)
    q = preset.standing_configuration(robot)
    v = 0.1 * rng.normal(size=robot.nv)
    model = robot.model
    data = model.createData()
    winv = robot.num_actuated * robot.effort_limits**2

    def full():
        e = analyzer.compute(q, v)
        return e.radii, e.axes, e.center, e.horizontal_area

    A_naive = naive_shape(robot, data, preset.contacts, q, winv)[0]
    A_full = analyzer.compute(q, v).matrix
    agreement = float(np.abs(A_naive - A_full).max() / np.abs(A_full).max())

    functions = {
        "full": full,
        "naive": lambda: naive_shape(robot, data, preset.contacts, q, winv),
        "crba": lambda: pin.crba(model, data, q),
    }
    samples = {key: [] for key in functions}
    for _ in range(rounds):
        for key, fn in functions.items():
            samples[key].append(min(timeit.repeat(fn, number=number, repeat=3)) / number * 1e6)
    med = {key: statistics.median(values) for key, values in samples.items()}
    return {"median_us": med, "full_over_crba": med["full"] / med["crba"],
            "naive_over_full": med["naive"] / med["full"], "agreement": agreement, "nv": robot.nv}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=15, help="interleaved rounds (median over them)")
    parser.add_argument("--number", type=int, default=300, help="calls per timing")
    args = parser.parse_args(argv)
    print(f"pinocchio {pin.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}")
    print(f"{'case':24s} {'nv':>3s} {'full us':>9s} {'naive us':>9s} {'crba us':>8s} {'full/crba':>10s} {'naive/full':>11s}")
    for name, label in CASES:
        r = measure(name, args.rounds, args.number)
        m = r["median_us"]
        print(f"{label:24s} {r['nv']:3d} {m['full']:9.1f} {m['naive']:9.1f} {m['crba']:8.2f} "
              f"{r['full_over_crba']:10.2f} {r['naive_over_full']:11.2f}   (A agrees to {r['agreement']:.1e})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
