"""Benchmark of the friction feasible set (``feasible/friction.py``), as ratios measured in one run.

For Talos double support (its standing configuration, a small random velocity projected onto the
contacts, the default frictions: mu 0.7, 0.2 x 0.1 m soles) it times:

- ``ellipsoid``: one full ``ManipulabilityAnalyzer.compute`` (radii, axes, centre, horizontal area read),
  the per-cycle cost everything is compared with;
- ``wrench map``: ``FrictionSetSolver.compute`` alone (the dynamics, ``Lambda``, ``lambda_0``, the rows);
- ``projection``: that and the horizontal polygon to the default 1e-3 relative area (vertices, area,
  guaranteed acceleration), from a solver kept between calls as a node would keep it;
- ``projection, fresh solver``: the same with a new solver each time (nothing carried over);
- ``level cut``: the wrench map and the level cut ``cddot_z = 0`` (polygon, area, guaranteed acceleration);
- ``polytope``: the wrench map and the 3-D polytope, at the default tolerance (1e-3 of the set's width
  along an axis, about 0.07 m/s^2 here) and at each ``--tolerance`` (m/s^2; default 0.002, where
  pycapacity takes about a second);
- ``pycapacity``: pycapacity's ``iterative_convex_hull_method`` on the same problem (``x = Jtau tau + c``,
  the torque box, the contact rows on the torques: the smallest form of the problem) at the same
  absolute tolerance, timed in a few rounds, each followed by ``polytope`` so that this ratio too is
  measured back to back.

Times are CPU time of this process (``time.process_time``: other processes on a shared machine do not
count, BLAS threads do); the fast ones are interleaved over rounds, and the ratios are medians over
rounds of ratios measured back to back. Targets (issue 11): ``projection / ellipsoid <= 100`` and
``pycapacity / polytope >= 10``. The LP counts are printed (pycapacity's counted by wrapping the
cvxopt LP call it makes), and the polytope's time in its LPs alone: pycapacity's time over that is
the ratio this LP solver allows however fast the rest becomes.
Run: ``python benchmarks/bench_friction.py [--rounds N] [--number N] [--slow-rounds N] [--tolerance T ...]``.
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
from comanip_ros.feasible import lp
from comanip_ros.feasible.friction import FrictionSetSolver
from comanip_ros.core.robots import PRESETS


def _best(fn, number: int) -> float:
    """Best of 3 timings of ``number`` calls, us of CPU time per call."""
    return min(timeit.repeat(fn, number=number, repeat=3, timer=time.process_time)) / number * 1e6


def _interleaved(functions: dict, rounds: int, numbers: dict) -> dict:
    samples = {key: [] for key in functions}
    for _ in range(rounds):
        for key, fn in functions.items():
            samples[key].append(_best(fn, numbers[key]))
    return samples


def _median_ratio(samples: dict, a: str, b: str) -> float:
    return statistics.median(x / y for x, y in zip(samples[a], samples[b]))


def _lp_time(fn) -> float:
    """CPU time (us) that one call of ``fn`` spends in the friction set's LPs (``LinearProgram.solve``: setting
    the objective, HiGHS's run, reading the solution and the basis)."""
    spent = [0.0]
    solve = lp.LinearProgram.solve

    def timed(self, *args, **kwargs):
        start = time.process_time()
        try:
            return solve(self, *args, **kwargs)
        finally:
            spent[0] += time.process_time() - start

    lp.LinearProgram.solve = timed
    try:
        fn()
    finally:
        lp.LinearProgram.solve = solve
    return spent[0] * 1e6


def measure(rounds: int, number: int, slow_rounds: int, tolerances: list) -> dict:
    preset = PRESETS["talos"]
    robot = preset.load()
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts, "torque_limits")
    q = preset.standing_configuration(robot)
    v = 0.1 * np.random.default_rng(0).normal(size=robot.nv)
    solver = FrictionSetSolver(robot, preset.contacts)
    F = solver.compute(q, v)
    shadow, cut, hull = F.horizontal, F.level_cut, F.polytope()
    counts = {"projection": shadow.lp_count, "cut": cut.lp_count}

    def ellipsoid():
        e = analyzer.compute(q, v)
        return e.radii, e.axes, e.center, e.horizontal_area

    def wrench_map():
        return solver.compute(q, v).Lambda

    def projection():
        polygon = solver.compute(q, v).horizontal
        return polygon.vertices, polygon.area, polygon.guaranteed_acceleration

    def projection_fresh():
        polygon = FrictionSetSolver(robot, preset.contacts).compute(q, v).horizontal
        return polygon.vertices, polygon.area, polygon.guaranteed_acceleration

    def level_cut():
        polygon = solver.compute(q, v).level_cut
        return polygon.vertices, polygon.area, polygon.guaranteed_acceleration

    functions = {"ellipsoid": ellipsoid, "wrench_map": wrench_map, "projection": projection,
                 "projection_fresh": projection_fresh, "cut": level_cut}
    numbers = {"ellipsoid": 20 * number, "wrench_map": 4 * number, "projection": number,
               "projection_fresh": number, "cut": number}
    samples = _interleaved(functions, rounds, numbers)
    med = {key: statistics.median(values) for key, values in samples.items()}
    result = {
        "median_us": med, "counts": counts,
        "projection_over_ellipsoid": _median_ratio(samples, "projection", "ellipsoid"),
        "fresh_over_ellipsoid": _median_ratio(samples, "projection_fresh", "ellipsoid"),
        "cut_over_ellipsoid": _median_ratio(samples, "cut", "ellipsoid"),
        "area": shadow.area, "outer_area": shadow.outer_area, "vertices": len(shadow.vertices),
        "cut_area": cut.area, "k": robot.num_actuated, "rows": len(F.C), "polytopes": [],
    }

    import cvxopt.glpk
    from pycapacity.algorithms import iterative_convex_hull_method
    from scipy.spatial import ConvexHull

    G_in = F.C @ F.Lambda
    h_in = F.d - F.C @ F.lambda_0
    lp_calls = [0]
    glpk_lp = cvxopt.glpk.lp

    def counted_lp(*args, **kwargs):
        lp_calls[0] += 1
        return glpk_lp(*args, **kwargs)

    cvxopt.glpk.lp = counted_lp
    try:
        for tolerance in [hull.tolerance] + list(tolerances):
            def pycapacity():
                # pycapacity's x = M y + x_bias with x_bias = -pinv(A) bias: bias = -c gives x = Jtau tau + c.
                return iterative_convex_hull_method(np.eye(3), F.Jtau, -F.tau_max, F.tau_max, tolerance,
                                                    bias=-F.center, G_in=G_in, h_in=h_in, max_iter=100000)

            def polytope():
                P = solver.compute(q, v).polytope(tolerance)
                return P.vertices, P.normals, P.volume

            lp_calls[0] = 0
            reference = pycapacity()
            pycapacity_lps = lp_calls[0]
            mine = solver.compute(q, v).polytope(tolerance)
            slow = {"pycapacity": [], "polytope": []}
            for _ in range(slow_rounds):
                slow["pycapacity"].append(timeit.timeit(pycapacity, number=1, timer=time.process_time) * 1e6)
                slow["polytope"].append(_best(polytope, 1))
            lp_us = statistics.median(_lp_time(polytope) for _ in range(slow_rounds))
            result["polytopes"].append({
                "tolerance": tolerance, "polytope_us": statistics.median(slow["polytope"]),
                "pycapacity_us": statistics.median(slow["pycapacity"]),
                "ratio": _median_ratio(slow, "pycapacity", "polytope"), "lp_us": lp_us,
                "lps": mine.lp_count, "pycapacity_lps": pycapacity_lps, "vertices": len(mine.vertices),
                "volume": mine.volume, "pycapacity_volume": float(ConvexHull(np.asarray(reference[0]).T).volume),
            })
    finally:
        cvxopt.glpk.lp = glpk_lp
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds (median over them)")
    parser.add_argument("--number", type=int, default=10, help="polygons per timing (x20 ellipsoids)")
    parser.add_argument("--slow-rounds", type=int, default=3, help="rounds for pycapacity (one call each)")
    parser.add_argument("--tolerance", type=float, nargs="*", default=[0.002],
                        help="absolute polytope tolerances (m/s^2) beside the default one")
    args = parser.parse_args(argv)
    import highspy

    print(f"pinocchio {pin.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}, "
          f"highspy {highspy.Highs().version()}")
    r = measure(args.rounds, args.number, args.slow_rounds, args.tolerance)
    m, n = r["median_us"], r["counts"]
    print(f"talos standing, double support: k = {r['k']} torques, {r['rows']} contact rows; projection "
          f"{r['vertices']} vertices, area {r['area']:.1f} (outer {r['outer_area']:.1f}) (m/s^2)^2; level cut "
          f"{r['cut_area']:.1f} (m/s^2)^2")
    rows = [("ellipsoid, full evaluation", m["ellipsoid"], ""),
            ("wrench map (dynamics, Lambda, lambda_0, contact rows)", m["wrench_map"], ""),
            ("horizontal projection to 1e-3 (with the wrench map)", m["projection"], f"{n['projection']} LPs"),
            ("... with a fresh solver", m["projection_fresh"], f"{n['projection']} LPs"),
            ("level cut (with the wrench map)", m["cut"], f"{n['cut']} LPs")]
    for p in r["polytopes"]:
        rows.append((f"3-D polytope at {p['tolerance']:.4f} m/s^2 (with the wrench map): {p['vertices']} vertices, "
                     f"volume {p['volume']:.0f}", p["polytope_us"], f"{p['lps']} LPs"))
        rows.append(("    of which the LPs (objective, HiGHS run, solution, basis)", p["lp_us"],
                     f"{p['lp_us'] / p['lps']:.0f} us per LP"))
        rows.append((f"    pycapacity iterative_convex_hull_method, same tolerance: volume {p['pycapacity_volume']:.0f}",
                     p["pycapacity_us"], f"{p['pycapacity_lps']} LPs"))
    for label, us, lps in rows:
        print(f"  {label + ':':96s} {us:12.1f} us  {lps}")
    ratios = ", ".join(f"{p['ratio']:.1f} at {p['tolerance']:.4f} m/s^2" for p in r["polytopes"])
    print(f"projection / ellipsoid = {r['projection_over_ellipsoid']:.1f} (target <= 100), with a fresh solver "
          f"{r['fresh_over_ellipsoid']:.1f}, level cut {r['cut_over_ellipsoid']:.1f}; "
          f"pycapacity / polytope = {ratios} (target >= 10)")
    caps = ", ".join(f"{p['pycapacity_us'] / p['lp_us']:.1f}" for p in r["polytopes"])
    print(f"pycapacity / the polytope's LPs alone = {caps}: the ratio if everything but the LPs took no time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
