#!/usr/bin/env python3
"""Mutation check: plausible bugs in the core math, and in the pipeline, bag tools, conversion and studies
above it, must make the tests fail (the core's: the fast core tests; the others': the tests of their layer).

Each mutation is an exact text replacement in one file of ``comanip_ros/`` that must match exactly once
(a refactor that moves or rewrites the code makes this check fail loudly, naming the mutation, instead of
quietly testing nothing). Each is applied to its own scratch copy of the package; the core tests run
against that copy (``PYTHONPATH`` to the copy first, the working directory outside the repository, and
the imported package's path checked: the repository's package is installed editable). Mutations of the
numpy code a compiled kernel replaces (the zonotope's, the cycle's linear algebra and the ellipsoid's
shape) run with the compiled kernels left out of the copy and ``_kernel = None`` in their glue
(``feasible/kernel.py``, ``core/kernel.py``: test/conftest.py would otherwise look for a built kernel on
``sys.path``). A catch counts only if the tests that failed pass on an unmutated copy (with or without
the kernels, as the mutation ran): a broken test or machine is not a caught mutation.

Usage, from the repository root with a Python that has the package's test dependencies:

    python .ci/mutations.py             # stop each run at its first failure (-x): a few minutes on 2 cores
    python .ci/mutations.py --count     # run every core test under every mutation: how many fail
    python .ci/mutations.py --only NAME [--only NAME ...] [--jobs N] [--tests TEST ...]

Prints a table (mutation, tests failed, caught) and exits non-zero when a mutation survives, a
replacement does not match exactly once, or a test that failed under a mutation fails without it.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The fast core tests, fastest first (with -x a caught mutation stops at its first failure).
CORE_TESTS = (
    "test/test_truth.py", "test/test_weighting.py", "test/test_properties.py", "test/test_dynamics.py",
    "test/test_planar.py", "test/test_model.py", "test/test_redundant.py", "test/test_friction.py",
    "test/test_paper.py", "test/test_zonotope.py",
)


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str  # in comanip_ros/
    old: str
    new: str
    kernel: bool = True  # False: the copy goes without the compiled kernels (numpy code mutated)
    tests: tuple = CORE_TESTS  # the tests that must catch it (--tests replaces them for every mutation)


MUTATIONS = (
    Mutation("weighting: torque limits without k (Gu et al.'s W)", "core/weighting.py",
             'scale = float(k) if self.name == "torque_limits" else 1.0', "scale = 1.0"),
    Mutation("weighting: (k tau_max)^2 for k tau_max^2 (A k times too large)", "core/weighting.py",
             "return scale * limits**2", "return (scale * limits) ** 2"),
    Mutation("centre: sign of the contact drift K Jcdot v", "core/analyzer.py",
             "center = base - (JPM.dot(nle) + K.dot(gamma))", "center = base - (JPM.dot(nle) - K.dot(gamma))", kernel=False),
    Mutation("centre: sign of gravity (centroidal form)", "core/analyzer.py",
             "base = model.gravity.linear", "base = -model.gravity.linear"),
    Mutation("centre: velocity term dropped (h at v = 0)", "core/analyzer.py",
             "nle = _nonLinearEffects(model, data, qe, v)", "nle = _nonLinearEffects(model, data, qe, np.zeros_like(v))"),
    Mutation("ellipsoid: horizontal_area x 4 (full axes)", "core/ellipsoid.py",
             "return _xy_eigenvalues_and_area(A.item(0, 0), A.item(0, 1), A.item(1, 1))[2]",
             "return 4.0 * _xy_eigenvalues_and_area(A.item(0, 0), A.item(0, 1), A.item(1, 1))[2]", kernel=False),
    Mutation("ellipsoid: horizontal area of the x-z plane", "core/ellipsoid.py",
             "_xy_eigenvalues_and_area(A.item(0, 0), A.item(0, 1), A.item(1, 1))",
             "_xy_eigenvalues_and_area(A.item(0, 0), A.item(0, 2), A.item(2, 2))", kernel=False),
    Mutation("ellipsoid: radii = eigenvalues (no square root)", "core/ellipsoid.py",
             "r1 = math.sqrt(w1) if w1 > floor else 0.0", "r1 = w1 if w1 > floor else 0.0", kernel=False),
    Mutation("ellipsoid: in_frame rotates by R instead of R^T", "core/ellipsoid.py",
             "matrix=Rt @ self.matrix @ R,", "matrix=R @ self.matrix @ Rt,"),
    Mutation("friction: surface contacts' cone rows left in the contact frame (not rotated to world axes)",
             "feasible/friction.py",
             "Ci[:, :3] @ R.T\n                C[row:row + n, off + 3:off + 6] = Ci[:, 3:] @ R.T",
             "Ci[:, :3]\n                C[row:row + n, off + 3:off + 6] = Ci[:, 3:]"),
    Mutation("friction: sign of the wrench map Lambda", "core/dynamics.py",
             "Lambda = -self.factor.solve(", "Lambda = self.factor.solve("),
    Mutation("wrench cone: sole corners' pyramid at mu (not mu / sqrt 2)", "feasible/wrench_cone.py",
             "W = surface_wrench_cone(friction.half_length, friction.half_width, friction.mu / math.sqrt(2.0))",
             "W = surface_wrench_cone(friction.half_length, friction.half_width, friction.mu)"),
    Mutation("wrench cone: point pyramid at mu (circumscribed)", "feasible/wrench_cone.py",
             "np.full(faces, -mu * math.cos(math.pi / faces))", "np.full(faces, -mu)"),
    Mutation("zonotope (numpy): a generator left out of the facet offsets", "feasible/zonotope.py",
             "width = norms @ absD\n", "width = norms[1:] @ absD[1:]\n", kernel=False),
    Mutation("zonotope (numpy): s_in without the square root", "feasible/zonotope_math.py",
             "return float((width / np.sqrt(extent2)).min())", "return float((width / extent2).min())",
             kernel=False),
    # The layers above the core, each caught by its own layer's tests
    Mutation("pipeline: contact hysteresis switches on at force_off", "pipeline/contacts.py",
             "        elif normal > source.force_on:", "        elif normal > source.force_off:",
             tests=("test/test_pipeline.py",)),
    Mutation("pipeline: stale_policy release never releases", "pipeline/contacts.py",
             'if self.stale_policy == "release" and source.state(now) == "stale":',
             'if self.stale_policy == "release" and source.state(now) == "absent":', tests=("test/test_pipeline.py",)),
    Mutation("pipeline: the held active contacts not made again when a force sensor releases", "pipeline/contacts.py",
             "                source.in_contact = False\n                source.switches += 1\n"
             "                self._active = None",
             "                source.in_contact = False\n                source.switches += 1",
             tests=("test/test_pipeline.py", "test/test_pipeline_parts.py")),
    Mutation("pipeline: a Bool contact source heard is still taken for silent", "pipeline/contacts.py",
             "            self._heard(frame)\n        source.last_update = now",
             "            pass\n        source.last_update = now",
             tests=("test/test_pipeline.py",)),
    Mutation("pipeline: infinite joint values let through (only NaN refused)", "pipeline/joints.py",
             "np.flatnonzero(~np.isfinite(values))", "np.flatnonzero(np.isnan(values))",
             tests=("test/test_pipeline.py", "test/test_api_inputs.py")),
    Mutation("pipeline: an IMU without orientation (REP 145 covariance -1) used", "pipeline/base.py",
             "if orientation_covariance0 == -1.0:", "if orientation_covariance0 == -2.0:", tests=("test/test_pipeline.py",)),
    Mutation("conversion: ellipsoid marker scale = radii (not diameters)", "conversion/outputs.py",
             "diam = tuple(max(2.0 * r * scale, 1e-4)", "diam = tuple(max(r * scale, 1e-4)",
             tests=("test/test_pipeline.py", "test/test_cdr.py")),
    Mutation("conversion: quaternion of a rotation, Shepperd's w branch halved", "conversion/outputs.py",
             "s = 2.0 * math.sqrt(1.0 + trace)", "s = math.sqrt(1.0 + trace)",
             tests=("test/test_pipeline.py", "test/test_cdr.py")),
    Mutation("conversion: JointState blocks decoded without checking their layout", "conversion/cdr.py",
             "same &= (data[:, a:b] == data[0, a:b]).all(axis=1)", "pass",
             tests=("test/test_cdr.py", "test/test_bag_inputs.py", "test/test_pipeline.py")),
    Mutation("bag: a bag read in part taken for whole", "bag/summary.py",
             "return any(self.messages[topic] < n for topic, n in self.expected.items())",
             "return any(self.messages[topic] > n for topic, n in self.expected.items())",
             tests=("test/test_bag.py::test_a_bag_read_only_in_part_is_marked_partial",)),
    Mutation("bag: time below a threshold counted above it", "bag/summary.py",
             "summary.time_below[name] = float(dts[values < threshold].sum())",
             "summary.time_below[name] = float(dts[values > threshold].sum())",
             tests=("test/test_bag.py::test_time_below_each_threshold_is_the_time_of_the_samples_below_it",)),
    Mutation("study: joint values beyond the limits not clipped", "study/cases.py",
             "return min(max(value, bounds[0]), bounds[1]), True", "return value, True", tests=("test/test_study.py",)),
    Mutation("conversion: s_in and s_out swapped in the record's values (every table)", "conversion/values.py",
             '"s_in": float(z.s_in), "s_out": float(z.s_out)}', '"s_in": float(z.s_out), "s_out": float(z.s_in)}',
             tests=("test/test_study.py", "test/test_values.py")),
    Mutation("batch: sign of the contact drift K Jcdot v in the centre", "core/batch.py",
             'np.einsum("nij,nj->ni", JPM, nle) + np.einsum("nij,nj->ni", K, gamma))',
             'np.einsum("nij,nj->ni", JPM, nle) - np.einsum("nij,nj->ni", K, gamma))', kernel=False,
             tests=("test/test_batch.py",)),
    Mutation("batch (compiled): sign of the contact drift K Jcdot v in the centre", "core/batch.py",
             'np.einsum("nij,nj->ni", JPM, nle) + np.einsum("nli,nl->ni", X[:, :, 1:], gamma))',
             'np.einsum("nij,nj->ni", JPM, nle) - np.einsum("nli,nl->ni", X[:, :, 1:], gamma))',
             tests=("test/test_batch.py",)),
    Mutation("batch: gravity not added back to the drift read from nonLinearEffects", "core/batch.py",
             "        gamma += layout.Et.dot(gravity)\n", "        gamma += 0.0\n",
             tests=("test/test_batch.py",)),
    Mutation("batch: the velocity not projected onto the contacts", "core/batch.py",
             'Pv = v - np.einsum("nlv,nl->nv"', 'Pv = v - 0.0 * np.einsum("nlv,nl->nv"', kernel=False,
             tests=("test/test_batch.py",)),
    Mutation("batch: the last Jc column of the contacts' support left out", "core/batch.py",
             "                last = max(last, joint.idx_v + joint.nv)", "                last = max(last, joint.idx_v)",
             kernel=False, tests=("test/test_batch.py",)),
    # The cycle's compiled kernel: the copy's kernel built again from the mutated C file (_build_kernel).
    Mutation("cycle kernel (C): sign of the contact drift K Jcdot v in the centre", "core/_cycle_kernel.c",
             "out[i] = base[i] - (s + t);", "out[i] = base[i] - (s - t);",
             tests=("test/test_truth.py", "test/test_dynamics.py")),
    Mutation("cycle kernel (C): the LDLT solve without D^-1", "core/_cycle_kernel.c",
             "        x[i * stride] /= S[i * l + i];\n", "        x[i * stride] /= 1.0;\n",
             tests=("test/test_truth.py", "test/test_dynamics.py")),
    Mutation("cycle kernel (C): horizontal area of the x-z plane", "core/_cycle_kernel.c",
             "double a = A[0], b = A[1], c = A[4];", "double a = A[0], b = A[2], c = A[8];",
             tests=("test/test_truth.py", "test/test_dynamics.py")),
    Mutation("cycle kernel (C): M's factor with the rank-one update added", "core/_cycle_kernel.c",
             "                        fi[c] -= a * uq[c];", "                        fi[c] += a * uq[c];",
             tests=("test/test_truth.py", "test/test_dynamics.py")),
    Mutation("cycle kernel (C): M's half solve without D^-1", "core/_cycle_kernel.c",
             "        x[i] *= t->dinv[i];", "        x[i] *= 1.0;",
             tests=("test/test_truth.py", "test/test_dynamics.py")),
    Mutation("cycle kernel (C): the four-vector solve skips each run's first DoF", "core/_cycle_kernel.c",
             "            for (Py_ssize_t c = r; c <= j; ++c) {\n                const double f = fi[c];",
             "            for (Py_ssize_t c = r + 1; c <= j; ++c) {\n                const double f = fi[c];",
             tests=("test/test_truth.py", "test/test_dynamics.py")),
    Mutation("bag block: the torque-limit set's numbers not put in the rows", "bag/evaluation.py",
             "        if self.feasible_set is FeasibleSet.TORQUE:\n            for name, j in self._set:\n"
             "                self.numbers[index, j]",
             "        if False:\n            for name, j in self._set:\n                self.numbers[index, j]",
             tests=("test/test_batch.py",)),
)


#: How a copy is made to run the numpy code alone, beside leaving the compiled kernels out: in each kernel's glue.
KERNEL_OFF = ("_kernel = load(_MODULE, KERNEL_VERSION, _WHAT)\n", "_kernel = None  # (mutation check: the numpy code alone)\n")
KERNEL_GLUE = ("feasible/kernel.py", "core/kernel.py")
KERNEL_FILES = ("_zonotope_kernel*.so", "_zonotope_kernel*.pyd", "_cycle_kernel*.so", "_cycle_kernel*.pyd")


@dataclass
class Outcome:
    name: str
    failed: int = 0
    passed: int = 0
    returncode: int = 0
    first: str = ""
    seconds: float = 0.0
    problem: str = ""  # a mutation that cannot be applied, a copy that imports the wrong package, ...
    failing: tuple = ()  # the failing tests' ids


def _copy_package(dest: Path, kernel: bool) -> Path:
    ignore = ["__pycache__", "*.pyc"] + ([] if kernel else list(KERNEL_FILES))
    shutil.copytree(ROOT / "comanip_ros", dest / "comanip_ros", ignore=shutil.ignore_patterns(*ignore))
    return dest


def _apply(package: Path, mutation: Mutation) -> str:
    """Apply ``mutation`` to the copy; a problem's description, or '' when applied."""
    target = package / "comanip_ros" / mutation.path
    text = target.read_text()
    count = text.count(mutation.old)
    if count != 1:
        return f"its text matches {count} times in comanip_ros/{mutation.path} (must be exactly once): update the mutation"
    target.write_text(text.replace(mutation.old, mutation.new))
    if target.suffix == ".c":
        return _build_kernel(target)
    return "" if mutation.kernel else _kernel_off(package)


def _build_kernel(source: Path) -> str:
    """The copy's extension module built again from its mutated ``source`` (the flags of setup.py's
    BuildExt, with Python's headers); a problem's description, or '' when built."""
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    target = source.with_name(source.stem + suffix)
    for old in source.parent.glob(source.stem + ".*"):
        if old.suffix in (".so", ".pyd"):
            old.unlink()
    compiler = (sysconfig.get_config_var("CC") or "cc").split()
    command = [*compiler, "-O3", "-ffp-contract=off", "-fwrapv", "-DNDEBUG", "-fPIC", "-shared",
               f"-I{sysconfig.get_paths()['include']}", str(source), "-o", str(target), "-lm"]
    built = subprocess.run(command, capture_output=True, text=True)
    return "" if built.returncode == 0 else f"the mutated kernel does not build: {built.stderr.strip()[-300:]}"


def _kernel_off(package: Path) -> str:
    """The copy without a kernel found elsewhere either (test/conftest.py looks on ``sys.path``)."""
    for path in KERNEL_GLUE:
        glue = package / "comanip_ros" / path
        text = glue.read_text()
        if text.count(KERNEL_OFF[0]) != 1:
            return f"'{KERNEL_OFF[0].strip()}' matches {text.count(KERNEL_OFF[0])} times in comanip_ros/{path}: update KERNEL_OFF"
        glue.write_text(text.replace(*KERNEL_OFF))
    return ""


def _environment(package: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(package)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # the test folder is shared between parallel runs
    env.pop("COMANIP_REQUIRE_KERNEL", None)  # a copy without the kernel skips the kernel's own tests
    return env


def _check_import(package: Path, cwd: Path, env: dict, kernel: bool) -> str:
    code = ("import comanip_ros, comanip_ros.feasible.zonotope as z, comanip_ros.core.kernel as k; "
            "print(comanip_ros.__file__); print(z.compiled() or k.compiled())")
    out = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True)
    if out.returncode:
        return f"the copy does not import: {out.stderr.strip().splitlines()[-1:]}"
    where, compiled = out.stdout.split()
    if not Path(where).resolve().is_relative_to(package.resolve()):
        return f"the tests would import {where}, not the copy in {package}"
    if not kernel and compiled != "False":
        return "the copy without the kernel still uses it"
    return ""


def _run(name: str, package: Path, scratch: Path, kernel: bool, stop_first: bool, tests=CORE_TESTS) -> Outcome:
    outcome = Outcome(name)
    env = _environment(package)
    outcome.problem = _check_import(package, scratch, env, kernel)
    if outcome.problem:
        return outcome
    tag = re.sub(r"[^A-Za-z0-9]+", "_", name)[:60]
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
               f"--basetemp={scratch / 'tmp' / tag}", *(["-x"] if stop_first else []), *tests]
    start = time.monotonic()
    run = subprocess.run(command, cwd=scratch, env=env, capture_output=True, text=True)
    outcome.seconds = time.monotonic() - start
    outcome.returncode = run.returncode
    tail = run.stdout.strip().splitlines()
    summary = tail[-1] if tail else ""
    for number, word in re.findall(r"(\d+) (failed|passed|error)", summary):
        if word == "passed":
            outcome.passed = int(number)
        else:
            outcome.failed += int(number)
    outcome.failing = re.findall(r"^(?:FAILED|ERROR) (\S+)", run.stdout, re.M)
    outcome.first = outcome.failing[0] if outcome.failing else ""
    if run.returncode not in (0, 1):
        outcome.problem = f"pytest exited {run.returncode}: {summary or run.stderr.strip()[-300:]}"
    return outcome


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", action="store_true", help="run every core test (no -x): count the failures")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    parser.add_argument("--only", action="append", default=[], help="a mutation's name (a part of it)")
    parser.add_argument("--tests", nargs="+", default=None,
                        help="the tests to run under every mutation (default: each mutation's own)")
    args = parser.parse_args(argv)
    selected = [m for m in MUTATIONS if not args.only or any(o.lower() in m.name.lower() for o in args.only)]
    if not selected:
        print("no mutation matches", args.only, file=sys.stderr)
        return 2
    scratch = Path(tempfile.mkdtemp(prefix="comanip-mutations-"))
    try:
        shutil.copytree(ROOT / "test", scratch / "test", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        shutil.copy2(ROOT / "setup.cfg", scratch / "setup.cfg")
        for folder in ("config", "examples"):  # the parameter and study files the layers' tests read
            shutil.copytree(ROOT / folder, scratch / folder)
        (scratch / "tmp").mkdir()
        jobs = []  # (name, package, kernel, problem)
        for i, mutation in enumerate(selected):
            package = _copy_package(scratch / f"mutation_{i}", mutation.kernel)
            jobs.append((mutation.name, package, mutation.kernel, _apply(package, mutation)))
        start = time.monotonic()

        def work(job):
            name, package, kernel, problem = job
            if problem:
                return Outcome(name, problem=problem)
            mutation = next(m for m in selected if m.name == name)
            return _run(name, package, scratch, kernel, stop_first=not args.count, tests=args.tests or mutation.tests)

        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            outcomes = list(pool.map(work, jobs))
        # A catch counts only if the tests that failed pass on the unmutated package (with the kernel or
        # without it, as the mutation ran): one run of just those tests, not of the whole core set.
        baselines = []
        for kernel in (True, False):
            ids = sorted({t for o, m in zip(outcomes, selected) if m.kernel == kernel for t in o.failing})
            if ids:
                name = "(none: the failing tests on the package as it is" + (")" if kernel else ", without the kernel)")
                package = _copy_package(scratch / f"baseline_{int(kernel)}", kernel)
                problem = "" if kernel else _kernel_off(package)
                base = Outcome(name, problem=problem) if problem else _run(name, package, scratch, kernel,
                                                                            stop_first=False, tests=ids)
                baselines.append(base)
                for o, m in zip(outcomes, selected):
                    also = [t for t in o.failing if t in base.failing] if m.kernel == kernel else []
                    if also:
                        o.problem = f"fails without the mutation too: {also[0]}"
        outcomes = baselines + outcomes
        elapsed = time.monotonic() - start
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

    width = max(len(o.name) for o in outcomes)
    print(f"\n{'mutation':<{width}}  {'tests failed':>12}  caught  {'s':>5}  first failure")
    bad = 0
    for i, o in enumerate(outcomes):
        baseline = o.name.startswith("(none")
        if o.problem:
            verdict, bad = "ERROR", bad + 1
        elif baseline:
            verdict = "clean" if o.returncode == 0 else "FAILS"
            bad += o.returncode != 0
        else:
            verdict = "yes" if o.returncode == 1 and o.failed > 0 else "NO"
            bad += verdict == "NO"
        failed = f"{o.failed}{'+' if not args.count and o.failed and not baseline else ''}"
        print(f"{o.name:<{width}}  {failed:>12}  {verdict:<6}  {o.seconds:5.0f}  {o.problem or o.first}")
    print(f"\n{len(selected)} mutations, {sum(1 for o in outcomes if not o.name.startswith('(none') and not o.problem and o.returncode == 1)}"
          f" caught, {elapsed:.0f} s ({'every test' if args.count else 'stopped at the first failure, -x'})")
    survived = [o.name for o in outcomes if not o.name.startswith("(none") and not o.problem and o.returncode == 0]
    if survived:
        print("SURVIVED (no core test fails):", "; ".join(survived), file=sys.stderr)
    if bad:
        print(f"mutation check failed: {bad} problem(s) above", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
