"""Benchmark of the per-cycle computation, as ratios measured in one run.

For Talos double support, Go2 on four feet and G1 double support it prints the median time of:

- one full evaluation with ``ManipulabilityAnalyzer.compute`` (shape and centre, radii, axes and
  horizontal area read),
- a naive implementation of eq. (10) with explicit inverses (shape only: ``A`` and its eigen-
  decomposition),
- one ``pinocchio.crba`` call,

interleaved over rounds so that machine noise hits all three alike, and the ratios
``full / crba`` and ``naive / full`` (medians over rounds of the ratios measured back to back).
Then the batch evaluation (core/batch.py) of blocks of 1,000 random samples per sample, against one
``crba`` and against the same samples evaluated one by one; the pipeline path (a JointState in, the
four per-cycle messages out) against the core alone, and the cost of one MarkerArray. Run: ``python benchmarks/bench_core.py [--rounds N]``.

``--trees DIR [DIR ...]`` compares source trees instead (each a folder holding a ``comanip_ros``, e.g.
``git worktree add /tmp/before <commit>``): one child interpreter per tree, that tree first on PYTHONPATH,
loads the three robots and the pipeline once, then times one round of every function above (full,
naive, crba per robot; pipeline, core, markers) each time the parent asks. Only one child runs at a
time; the trees' turns alternate (ABBA) over ``--rounds`` rounds, so the machine's noise hits all
alike. Prints, per function, each tree's median and best time and its ratio to the first tree's, and
the median over rounds of the ratio of adjacent turns. ``naive`` and ``crba`` call Pinocchio only, the
same in every tree: their ratios show the run's noise.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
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


def core_functions(name: str) -> tuple[dict, float, int]:
    """The three timed functions of robot ``name``, the naive A's agreement with the full one's, and nv."""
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
    return functions, agreement, robot.nv


def measure(name: str, rounds: int, number: int) -> dict:
    functions, agreement, nv = core_functions(name)
    samples = _interleaved(functions, rounds, number)
    med = {key: statistics.median(values) for key, values in samples.items()}
    return {"median_us": med, "full_over_crba": _median_ratio(samples, "full", "crba"),
            "naive_over_full": _median_ratio(samples, "naive", "full"), "agreement": agreement, "nv": nv}


def _interleaved(functions: dict, rounds: int, number: int) -> dict:
    """Per round, each function's best of 3 timings of ``number`` calls (us per call)."""
    samples = {key: [] for key in functions}
    for _ in range(rounds):
        for key, fn in functions.items():
            samples[key].append(min(timeit.repeat(fn, number=number, repeat=3)) / number * 1e6)
    return samples


def _median_ratio(samples: dict, a: str, b: str) -> float:
    """Median over rounds of a/b: both timed back to back, so a slow spell of the machine cancels."""
    return statistics.median(x / y for x, y in zip(samples[a], samples[b]))


#: Samples of a batch block.
BATCH = 1000


def measure_batch(name: str, rounds: int) -> dict:
    """Per-sample times (us) of the batch evaluation of a block of :data:`BATCH` random postures (around the
    standing one, bases tilted, random velocities), of the same samples one by one (``compute``), and of one
    ``crba``; the ratios are medians over ``rounds`` rounds of the three timed back to back."""
    from comanip_ros.core.batch import BatchEvaluator

    preset = PRESETS[name]
    robot = preset.load()
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts, "torque_limits")
    batch = BatchEvaluator(analyzer)
    rng = np.random.default_rng(1)
    q0 = preset.standing_configuration(robot)
    q = np.array([pin.integrate(robot.model, q0, 0.3 * rng.normal(size=robot.nv)) for _ in range(BATCH)])
    v = 0.3 * rng.normal(size=(BATCH, robot.nv))
    model, data = robot.model, robot.model.createData()
    samples: dict = {"batch": [], "single": [], "crba": []}
    for _ in range(rounds):
        samples["crba"].append(min(timeit.repeat(lambda: pin.crba(model, data, q0), number=300, repeat=3)) / 300 * 1e6)
        samples["batch"].append(min(timeit.repeat(lambda: batch.evaluate(q, v), number=1, repeat=3)) / BATCH * 1e6)
        samples["single"].append(min(timeit.repeat(lambda: [analyzer.compute(q[i], v[i]) for i in range(200)],
                                                   number=1, repeat=3)) / 200 * 1e6)
    result = {key: statistics.median(values) for key, values in samples.items()}
    result["batch_over_crba"] = _median_ratio(samples, "batch", "crba")
    result["single_over_crba"] = _median_ratio(samples, "single", "crba")
    return result


def pipeline_functions() -> dict:
    """Talos double support: a JointState in, every per-cycle output message out (rosbags Jazzy
    classes); the bare core evaluation; one MarkerArray."""
    from comanip_ros.conversion import MessageTypes
    from comanip_ros.pipeline import BalancePipeline, PipelineConfig

    types = MessageTypes.from_rosbags()
    preset = PRESETS["talos"]
    feet = [c.frame for c in preset.contacts]
    config = PipelineConfig.from_parameters({
        "urdf_path": "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf",
        "contacts": feet, "contact": {f: {"kind": "surface"} for f in feet}, "odometry_topic": "/odom",
        "base_timeout": 3600.0})
    pipeline = BalancePipeline(config, types)
    robot = pipeline.robot
    q = preset.standing_configuration(robot)
    rng = np.random.default_rng(0)
    v = 0.1 * rng.normal(size=robot.nv)
    names = [j.name for j in robot.joints]
    msg = types.JointState(
        header=types.Header(stamp=types.Time(sec=1, nanosec=0), frame_id=""), name=names,
        position=np.array([q[j.idx_q] for j in robot.joints]), velocity=np.array([v[j.idx_v] for j in robot.joints]),
        effort=np.zeros(0))
    odom = types.Odometry(
        header=types.Header(stamp=types.Time(sec=1, nanosec=0), frame_id="odom"), child_frame_id="base_link",
        pose=types.PoseWithCovariance(pose=types.Pose(position=types.Point(x=0.0, y=0.0, z=1.0),
                                                      orientation=types.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                                      covariance=np.zeros(36)),
        twist=types.TwistWithCovariance(twist=types.Twist(linear=types.Vector3(x=0.0, y=0.0, z=0.0),
                                                          angular=types.Vector3(x=0.0, y=0.0, z=0.0)),
                                        covariance=np.zeros(36)))
    clock = [0.0]
    pipeline.on_odometry(odom, 0.0)  # odometry has its own callback: fresh for the whole run

    def cycle():
        clock[0] += 1e-3
        return pipeline.on_joint_state(msg, clock[0])

    assert cycle() is not None
    analyzer = ManipulabilityAnalyzer(robot, preset.contacts)
    q_eval = q.copy()
    q_eval[:7] = (0, 0, 0, 0, 0, 0, 1)

    def core():
        e = analyzer.compute(q_eval, v)
        return e.radii, e.axes, e.center, e.horizontal_area

    return {"pipeline": cycle, "core": core, "markers": lambda: pipeline.markers(clock[0])}


def measure_pipeline(rounds: int, number: int) -> dict:
    """The pipeline path against the bare core evaluation; markers timed on their own."""
    samples = _interleaved(pipeline_functions(), rounds, number)
    result = {key: statistics.median(values) for key, values in samples.items()}
    result["ratio"] = _median_ratio(samples, "pipeline", "core")
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=15, help="interleaved rounds (median over them)")
    parser.add_argument("--number", type=int, default=300, help="calls per timing")
    parser.add_argument("--trees", nargs="+", metavar="DIR", help="compare these source trees (PYTHONPATH each)")
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)  # --trees' child
    args = parser.parse_args(argv)
    if args.serve:
        return _serve(args.number)
    if args.trees:
        return _compare_trees(args.trees, args.rounds, args.number)
    print(f"pinocchio {pin.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}")
    print(f"{'case':24s} {'nv':>3s} {'full us':>9s} {'naive us':>9s} {'crba us':>8s} {'full/crba':>10s} {'naive/full':>11s}")
    for name, label in CASES:
        r = measure(name, args.rounds, args.number)
        m = r["median_us"]
        print(f"{label:24s} {r['nv']:3d} {m['full']:9.1f} {m['naive']:9.1f} {m['crba']:8.2f} "
              f"{r['full_over_crba']:10.2f} {r['naive_over_full']:11.2f}   (A agrees to {r['agreement']:.1e})")
    print(f"\nbatch evaluation (core/batch.py), blocks of {BATCH} random postures and velocities, per sample:")
    for name, label in CASES:
        r = measure_batch(name, max(3, args.rounds // 3))
        print(f"{label:24s} {r['batch']:6.1f} us = {r['batch_over_crba']:.2f} x crba ({r['crba']:.2f} us); "
              f"one by one {r['single']:.1f} us = {r['single_over_crba']:.2f} x crba")
    m = measure_pipeline(args.rounds, args.number)
    print(f"\npipeline, Talos double support (JointState in, radii/axes/center/area out): "
          f"{m['pipeline']:.1f} us = {m['ratio']:.2f} x the core evaluation ({m['core']:.1f} us); "
          f"markers {m['markers']:.1f} us per MarkerArray")
    return 0


def _serve(number: int) -> int:
    """--trees' child: its package's path, then one JSON line of per-call times (us) per line read."""
    import comanip_ros

    functions = {}
    for name, _ in CASES:
        for key, fn in core_functions(name)[0].items():
            functions[f"{name} {key}"] = fn
    for key, fn in pipeline_functions().items():
        functions[f"talos {key}"] = fn
    print(os.path.dirname(comanip_ros.__file__), flush=True)
    for _ in sys.stdin:
        times = {key: values[0] for key, values in _interleaved(functions, 1, number).items()}
        print(json.dumps(times), flush=True)
    return 0


def _compare_trees(trees: list, rounds: int, number: int) -> int:
    """One child per tree, asked for one round each in turn (ABBA); per function each tree's times."""
    trees = [os.path.realpath(t) for t in trees]
    for tree in trees:
        if not os.path.isfile(os.path.join(tree, "comanip_ros", "__init__.py")):
            print(f"no comanip_ros in '{tree}'", file=sys.stderr)
            return 2
    children = []
    try:
        for tree in trees:
            path = [tree] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])
            env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
            child = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--serve", "--number", str(number)],
                                     env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     cwd="/", start_new_session=True)
            children.append(child)
            package = child.stdout.readline().strip()
            if not package.startswith(tree):
                print(f"'{tree}' ran the comanip_ros of '{package or '(nothing: it failed)'}'", file=sys.stderr)
                return 1
        print(f"pinocchio {pin.__version__}, numpy {np.__version__}; {rounds} rounds of {number} calls x 3 "
              f"per function, the trees' turns alternating")
        times = [[] for _ in trees]  # per tree, per round: {function: us}
        for r in range(rounds):
            order = range(len(trees)) if r % 2 == 0 else reversed(range(len(trees)))
            for i in order:
                children[i].stdin.write("round\n")
                children[i].stdin.flush()
                line = children[i].stdout.readline()
                if not line:
                    print(f"the child of '{trees[i]}' ended", file=sys.stderr)
                    return 1
                times[i].append(json.loads(line))
            print(f"  round {r + 1}: " + "; ".join(
                f"{key} " + "/".join(f"{t[-1][key]:.1f}" for t in times) for key in times[0][-1]
                if key.endswith(("full", "pipeline"))), flush=True)
    finally:
        for child in children:
            child.stdin.close()
            try:
                child.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(child.pid, 9)
                child.wait()
    print(f"\n{'function':16s} " + " ".join(f"{'median':>8s} {'best':>7s}" for _ in trees)
          + "   ratios to the first tree: median, best, median of adjacent turns")
    for key in times[0][0]:
        per = [[t[key] for t in tree_times] for tree_times in times]
        med = [statistics.median(p) for p in per]
        best = [min(p) for p in per]
        cells = " ".join(f"{m:8.2f} {b:7.2f}" for m, b in zip(med, best))
        ratios = "; ".join(f"{med[i] / med[0]:.3f} {best[i] / best[0]:.3f} "
                           f"{statistics.median(x / y for x, y in zip(per[i], per[0])):.3f}"
                           for i in range(1, len(trees)))
        print(f"{key:16s} {cells}   {ratios}")
    for i, tree in enumerate(trees):
        print(f"tree {i + 1}: {tree}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
