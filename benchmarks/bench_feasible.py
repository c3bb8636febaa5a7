"""Benchmark of the exact torque-limit set (``core/zonotope.py``), as ratios measured in one run.

For Talos double support (its standing configuration and contacts, a small random velocity) it times:

- ``feasible``: the whole feasible object from the evaluation's ``Jtau``, ``center`` and ``matrix``:
  facets (normals, offsets), vertices, volume, horizontal projection (vertices, area), level cut,
  both guaranteed horizontal accelerations, ``s_in`` and ``s_out``;
- ``triangles``: the triangulated boundary on top of that (what a TRIANGLE_LIST marker needs);
- ``projection``: the horizontal projection alone (polygon, area, guaranteed acceleration): what a
  balance monitor needs, without the facets;
- ``cut``: the level cut alone (polygon, area, guaranteed acceleration), which needs the facets;
- ``ellipsoid``: one full ``ManipulabilityAnalyzer.compute`` (radii, axes, centre, horizontal area read),
  the per-cycle cost the feasible set is compared with;
- ``pycapacity``: pycapacity's ``hyper_plane_shift_method`` on the same ``Jtau`` and limits (facets only),
  timed in fewer rounds (it takes tens of milliseconds).

Times are CPU time of this thread (``time.thread_time``), so that other processes on a shared machine
do not count; the fast ones are interleaved over rounds so that the remaining noise hits them alike,
and the ratios are medians over rounds of ratios measured back to back. Targets (issue 10):
``feasible / ellipsoid <= 2``, ``pycapacity / feasible >= 100``.
Run: ``python benchmarks/bench_feasible.py [--rounds N] [--number N] [--robot talos]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import timeit

import numpy as np
import pinocchio as pin

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.core.robots import PRESETS
from comanip_ros.core.zonotope import torque_zonotope


def whole(e, tau_max):
    """Every per-cycle attribute of the feasible set, from a fresh object."""
    z = torque_zonotope(e.Jtau, tau_max, e.center, e.matrix)
    shadow, cut = z.horizontal, z.level_cut
    return (z.normals, z.offsets, z.vertices, z.volume, shadow.vertices, shadow.area, cut.vertices, cut.area,
            shadow.guaranteed_acceleration, cut.guaranteed_acceleration, z.s_in, z.s_out)


def with_triangles(e, tau_max):
    z = torque_zonotope(e.Jtau, tau_max, e.center, e.matrix)
    shadow, cut = z.horizontal, z.level_cut
    return (z.normals, z.offsets, z.vertices, z.volume, shadow.vertices, shadow.area, cut.vertices, cut.area,
            shadow.guaranteed_acceleration, cut.guaranteed_acceleration, z.s_in, z.s_out, z.triangles)


def projection(e, tau_max):
    shadow = torque_zonotope(e.Jtau, tau_max, e.center, e.matrix).horizontal
    return shadow.vertices, shadow.area, shadow.guaranteed_acceleration


def cut(e, tau_max):
    polygon = torque_zonotope(e.Jtau, tau_max, e.center, e.matrix).level_cut
    return polygon.vertices, polygon.area, polygon.guaranteed_acceleration


def _interleaved(functions: dict, rounds: int, number: int) -> dict:
    """Per round, each function's best of 3 timings of ``number`` calls (us per call)."""
    samples = {key: [] for key in functions}
    for _ in range(rounds):
        for key, fn in functions.items():
            samples[key].append(_best(fn, number))
    return samples


def _best(fn, number: int) -> float:
    """Best of 3 timings of ``number`` calls, us of CPU time per call."""
    return min(timeit.repeat(fn, number=number, repeat=3, timer=time.thread_time)) / number * 1e6


def _median_ratio(samples: dict, a: str, b: str) -> float:
    return statistics.median(x / y for x, y in zip(samples[a], samples[b]))


def measure(name: str, rounds: int, number: int, slow_rounds: int) -> dict:
    preset = PRESETS[name]
    robot = preset.load()
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts, "torque_limits")
    q = preset.standing_configuration(robot)
    v = 0.1 * np.random.default_rng(0).normal(size=robot.nv)
    e = analyzer.compute(q, v)
    tau_max = robot.torque_limits()
    z = torque_zonotope(e.Jtau, tau_max, e.center, e.matrix)

    def ellipsoid():
        x = analyzer.compute(q, v)
        return x.radii, x.axes, x.center, x.horizontal_area

    from pycapacity.algorithms import hyper_plane_shift_method

    def pycapacity():
        return hyper_plane_shift_method(e.Jtau, -tau_max, tau_max)

    samples = _interleaved({"feasible": lambda: whole(e, tau_max), "triangles": lambda: with_triangles(e, tau_max),
                            "projection": lambda: projection(e, tau_max), "cut": lambda: cut(e, tau_max),
                            "ellipsoid": ellipsoid}, rounds, number)
    # pycapacity is slow: a few rounds of one call each, each followed by the feasible set timed
    # right after it, so that this ratio too is measured back to back.
    slow = {"pycapacity": [], "feasible": []}
    for _ in range(slow_rounds):
        slow["pycapacity"].append(timeit.timeit(pycapacity, number=1, timer=time.thread_time) * 1e6)
        slow["feasible"].append(_best(lambda: whole(e, tau_max), number))
    med = {key: statistics.median(values) for key, values in samples.items()}
    med["pycapacity"] = statistics.median(slow["pycapacity"])
    return {
        "median_us": med,
        "feasible_over_ellipsoid": _median_ratio(samples, "feasible", "ellipsoid"),
        "triangles_over_ellipsoid": _median_ratio(samples, "triangles", "ellipsoid"),
        "projection_over_ellipsoid": _median_ratio(samples, "projection", "ellipsoid"),
        "cut_over_ellipsoid": _median_ratio(samples, "cut", "ellipsoid"),
        "pycapacity_over_feasible": _median_ratio(slow, "pycapacity", "feasible"),
        "k": robot.num_actuated, "m": len(z.generators), "facets": len(z.normals), "vertices": len(z.vertices),
        "cut_vertices": len(z.level_cut.vertices),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="talos", choices=sorted(PRESETS), help="preset (standing, its contacts)")
    parser.add_argument("--rounds", type=int, default=15, help="interleaved rounds (median over them)")
    parser.add_argument("--number", type=int, default=200, help="calls per timing")
    parser.add_argument("--slow-rounds", type=int, default=5, help="rounds for pycapacity (one call each)")
    args = parser.parse_args(argv)
    print(f"pinocchio {pin.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}")
    r = measure(args.robot, args.rounds, args.number, args.slow_rounds)
    m = r["median_us"]
    print(f"{args.robot} standing, its contacts: k = {r['k']} actuated, m = {r['m']} generators after cleaning, "
          f"{r['facets']} facets, {r['vertices']} vertices, {r['cut_vertices']} level-cut vertices")
    rows = (("feasible set (facets, vertices, volume, projection, cut, guaranteed accelerations, s_in/s_out)",
             m["feasible"]),
            ("... and the triangulated boundary", m["triangles"]),
            ("the horizontal projection alone (polygon, area, guaranteed acceleration)", m["projection"]),
            ("the level cut alone (polygon, area, guaranteed acceleration)", m["cut"]),
            ("ellipsoid, full evaluation", m["ellipsoid"]),
            ("pycapacity hyper_plane_shift_method (facets only)", m["pycapacity"]))
    for label, us in rows:
        print(f"  {label + ':':100s} {us:10.1f} us")
    print(f"feasible / ellipsoid = {r['feasible_over_ellipsoid']:.2f} (target <= 2), "
          f"with triangles {r['triangles_over_ellipsoid']:.2f}, projection alone "
          f"{r['projection_over_ellipsoid']:.2f}, level cut alone {r['cut_over_ellipsoid']:.2f}; "
          f"pycapacity / feasible = {r['pycapacity_over_feasible']:.0f} (target >= 100)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
