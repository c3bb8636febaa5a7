"""Benchmark of the exact torque-limit set (``feasible/zonotope.py``), as ratios measured in one run.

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
  timed in fewer rounds (it takes tens of milliseconds);
- ``numpy``: the whole object from the numpy code alone (``feasible/zonotope.py`` without its compiled
  kernel, as on an install without a C compiler), when the kernel is built.

With ``--groups`` it also times the whole object built up group by group (each step: a fresh object
read up to that group, so that a group's time is what it adds to the ones before it): the cleaned
generators, the facets (normals, offsets), the vertices, the volume, the projection, the level cut,
``s_in``/``s_out``. With ``--baseline FILE`` (another version of ``feasible/zonotope.py``, e.g. from
``git show REV:comanip_ros/feasible/zonotope.py``) it times that version's whole object in the same rounds.

Times are CPU time of this thread (``time.thread_time``), so that other processes on a shared machine
do not count; the fast ones are interleaved over rounds so that the remaining noise hits them alike,
and the ratios are medians over rounds of ratios measured back to back. Targets (issue 10):
``feasible / ellipsoid <= 2``, ``pycapacity / feasible >= 100``.
Run: ``python benchmarks/bench_feasible.py [--rounds N] [--number N] [--robot talos] [--groups]
[--baseline FILE]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
import timeit
from typing import Optional

import numpy as np
import pinocchio as pin

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.core.robots import PRESETS
from comanip_ros.feasible import zonotope
from comanip_ros.feasible.zonotope import torque_zonotope


def whole(e, tau_max, build=torque_zonotope):
    """Every per-cycle attribute of the feasible set, from a fresh object (built by ``build``)."""
    z = build(e.Jtau, tau_max, e.center, e.matrix)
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


#: The attribute groups of the per-cycle object, in the order ``--groups`` adds them.
GROUPS = (
    ("generators", lambda z: z.generators),
    ("facets", lambda z: (z.normals, z.offsets)),
    ("vertices", lambda z: z.vertices),
    ("volume", lambda z: z.volume),
    ("projection", lambda z: (z.horizontal.vertices, z.horizontal.area, z.horizontal.guaranteed_acceleration)),
    ("level cut", lambda z: (z.level_cut.vertices, z.level_cut.area, z.level_cut.guaranteed_acceleration)),
    ("s_in, s_out", lambda z: (z.s_in, z.s_out)),
)


def up_to_group(e, tau_max, count: int):
    """A fresh object read up to (and with) the first ``count`` of :data:`GROUPS`."""
    def read():
        z = torque_zonotope(e.Jtau, tau_max, e.center, e.matrix)
        return [group(z) for _, group in GROUPS[:count]]
    return read


def without_kernel(fn):
    """``fn`` run on the numpy code alone."""
    def run():
        kernel, zonotope._kernel = zonotope._kernel, None
        try:
            return fn()
        finally:
            zonotope._kernel = kernel
    return run


def load_baseline(path: str):
    """``torque_zonotope`` of another version of the module (a self-contained file)."""
    spec = importlib.util.spec_from_file_location("baseline_zonotope", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.torque_zonotope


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


def _group_shares(samples: dict, steps: list) -> list:
    """``(label, us, share of the ellipsoid)`` per step: the median over rounds of what the step adds to
    the one before it (the first: building the object alone)."""
    labels = ["building the object"] + [label for label, _ in GROUPS]
    rows, previous = [], None
    for label, step in zip(labels, steps):
        before = samples[previous] if previous else [0.0] * len(samples[step])
        added = [b - a for a, b in zip(before, samples[step])]
        rows.append((label, statistics.median(added),
                     statistics.median(x / el for x, el in zip(added, samples["ellipsoid"]))))
        previous = step
    return rows


def _median_ratio(samples: dict, a: str, b: str) -> float:
    return statistics.median(x / y for x, y in zip(samples[a], samples[b]))


def measure(name: str, rounds: int, number: int, slow_rounds: int, groups: bool = False,
            baseline: Optional[str] = None) -> dict:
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

    functions = {"feasible": lambda: whole(e, tau_max), "triangles": lambda: with_triangles(e, tau_max),
                 "projection": lambda: projection(e, tau_max), "cut": lambda: cut(e, tau_max), "ellipsoid": ellipsoid}
    if zonotope.compiled():
        functions["numpy"] = without_kernel(lambda: whole(e, tau_max))
    if baseline:
        old = load_baseline(baseline)
        functions["baseline"] = lambda: whole(e, tau_max, old)
    if groups:
        functions["build"] = up_to_group(e, tau_max, 0)
        for count in range(1, len(GROUPS) + 1):
            functions[f"group {count}"] = up_to_group(e, tau_max, count)
    samples = _interleaved(functions, rounds, number)
    # pycapacity is slow: a few rounds of one call each, each followed by the feasible set timed
    # right after it, so that this ratio too is measured back to back.
    slow = {"pycapacity": [], "feasible": []}
    for _ in range(slow_rounds):
        slow["pycapacity"].append(timeit.timeit(pycapacity, number=1, timer=time.thread_time) * 1e6)
        slow["feasible"].append(_best(lambda: whole(e, tau_max), number))
    med = {key: statistics.median(values) for key, values in samples.items()}
    med["pycapacity"] = statistics.median(slow["pycapacity"])
    result = {
        "median_us": med,
        "feasible_over_ellipsoid": _median_ratio(samples, "feasible", "ellipsoid"),
        "triangles_over_ellipsoid": _median_ratio(samples, "triangles", "ellipsoid"),
        "projection_over_ellipsoid": _median_ratio(samples, "projection", "ellipsoid"),
        "cut_over_ellipsoid": _median_ratio(samples, "cut", "ellipsoid"),
        "pycapacity_over_feasible": _median_ratio(slow, "pycapacity", "feasible"),
        "k": robot.num_actuated, "m": len(z.generators), "facets": len(z.normals), "vertices": len(z.vertices),
        "cut_vertices": len(z.level_cut.vertices), "compiled": zonotope.compiled(),
    }
    if zonotope.compiled():
        result["numpy_over_ellipsoid"] = _median_ratio(samples, "numpy", "ellipsoid")
        result["numpy_over_feasible"] = _median_ratio(samples, "numpy", "feasible")
    if baseline:
        result["baseline_over_ellipsoid"] = _median_ratio(samples, "baseline", "ellipsoid")
        result["baseline_over_feasible"] = _median_ratio(samples, "baseline", "feasible")
    if groups:
        result["groups"] = _group_shares(samples, ["build"] + [f"group {count}" for count in range(1, len(GROUPS) + 1)])
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="talos", choices=sorted(PRESETS), help="preset (standing, its contacts)")
    parser.add_argument("--rounds", type=int, default=15, help="interleaved rounds (median over them)")
    parser.add_argument("--number", type=int, default=200, help="calls per timing")
    parser.add_argument("--slow-rounds", type=int, default=5, help="rounds for pycapacity (one call each)")
    parser.add_argument("--groups", action="store_true", help="also time the object group by group")
    parser.add_argument("--baseline", metavar="FILE", help="another version of feasible/zonotope.py, timed alongside")
    args = parser.parse_args(argv)
    print(f"pinocchio {pin.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}; the zonotope's "
          f"compiled kernel: {'in use' if zonotope.compiled() else 'not built (the numpy code alone)'}")
    r = measure(args.robot, args.rounds, args.number, args.slow_rounds, args.groups, args.baseline)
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
    if r["compiled"]:
        rows += (("the feasible set from the numpy code alone (no compiled kernel)", m["numpy"]),)
    if args.baseline:
        rows += ((f"the feasible set of {args.baseline}", m["baseline"]),)
    for label, us in rows:
        print(f"  {label + ':':100s} {us:10.1f} us")
    if args.groups:
        print("the feasible set group by group (what each adds to the ones before it; x: over the ellipsoid):")
        for label, us, share in r["groups"]:
            print(f"  {label + ':':100s} {us:10.1f} us  {share:5.2f} x")
    if r["compiled"]:
        print(f"the numpy code alone: feasible / ellipsoid = {r['numpy_over_ellipsoid']:.2f}, "
              f"{r['numpy_over_feasible']:.2f} x the kernel's time")
    if args.baseline:
        print(f"{args.baseline}: its feasible set / ellipsoid = {r['baseline_over_ellipsoid']:.2f}, "
              f"/ this one's = {r['baseline_over_feasible']:.2f}")
    print(f"feasible / ellipsoid = {r['feasible_over_ellipsoid']:.2f} (target <= 2), "
          f"with triangles {r['triangles_over_ellipsoid']:.2f}, projection alone "
          f"{r['projection_over_ellipsoid']:.2f}, level cut alone {r['cut_over_ellipsoid']:.2f}; "
          f"pycapacity / feasible = {r['pycapacity_over_feasible']:.0f} (target >= 100)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
