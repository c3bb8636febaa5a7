"""Shared fixtures: real robots from example-robot-data, loaded once. And two rules for every run,
``python -m pytest`` and ``colcon test`` alike: the compiled kernels are found where the package was
built, and a run in which no test ran fails."""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import logging
import os
import sys
from pathlib import Path

import numpy as np
import pytest

#: The compiled kernels: module name -> (folder in the package, file name's stem).
_KERNELS = {"comanip_ros.feasible._zonotope_kernel": ("feasible", "_zonotope_kernel"),
            "comanip_ros.core._cycle_kernel": ("core", "_cycle_kernel")}


class _BuiltKernelFinder(importlib.abc.MetaPathFinder):
    """``colcon test`` runs the tests on the source tree, while ``colcon build`` (without
    ``--symlink-install``) compiled the kernels into the install space: where the source tree has no
    kernel of its own, take the one of an installed copy of the package on ``sys.path``.
    (Last on ``sys.meta_path``: a kernel beside the sources is always found first. The kernel checks
    its interface version at import, so a stale build is not used.)"""

    def find_spec(self, name, path=None, target=None):
        if name not in _KERNELS:
            return None
        subfolder, stem = _KERNELS[name]
        for entry in sys.path:
            folder = Path(entry or ".") / "comanip_ros" / subfolder
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                candidate = folder / f"{stem}{suffix}"
                if candidate.is_file():
                    return importlib.util.spec_from_file_location(name, candidate)
        return None


sys.meta_path.append(_BuiltKernelFinder())

from comanip_ros import RobotModel  # noqa: E402 - after the finder: the package imports its kernels
from comanip_ros.core.robots import PRESETS  # noqa: E402

_ran = {"tests": 0}


def pytest_configure(config) -> None:
    # A placeholder effort limit (Solo12's 1000 N m) is an error in tests unless a test expects it.
    config.addinivalue_line("filterwarnings", "error::comanip_ros.exceptions.PlaceholderLimitWarning")


def pytest_runtest_logreport(report) -> None:
    if report.when == "call" and not report.skipped:
        _ran["tests"] += 1


def pytest_sessionfinish(session, exitstatus) -> None:
    """A run that collected nothing, or skipped every test, fails: it tested nothing."""
    if session.config.option.collectonly or exitstatus not in (0, 5) or _ran["tests"]:
        return
    session.exitstatus = 1 if exitstatus == 0 else exitstatus
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line("comanip_ros: no test ran (every one skipped or none collected): failing the run",
                            red=True)


def require_zonotope_kernel() -> None:
    """Skip (fail with ``COMANIP_REQUIRE_KERNEL=1``, as in CI) where the zonotope's compiled kernel was
    not built: the numpy code is then the only one, and its tests run."""
    from comanip_ros.feasible import zonotope

    _require_kernel(zonotope.compiled(), "the zonotope's")


def require_cycle_kernel() -> None:
    """The same for the cycle's compiled kernel (``core/_cycle_kernel.c``)."""
    from comanip_ros.core import kernel

    _require_kernel(kernel.compiled(), "the cycle's")


def _require_kernel(compiled: bool, whose: str) -> None:
    if compiled:
        return
    reason = (f"{whose} compiled kernel is not built (no C compiler or no Python headers when the "
              f"package was installed): only the numpy code runs")
    if os.environ.get("COMANIP_REQUIRE_KERNEL") == "1":
        pytest.fail(reason + ", and COMANIP_REQUIRE_KERNEL is set")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def robots() -> dict[str, RobotModel]:
    """Talos, Go2, G1, Solo12 (floating base) and Panda (fixed base), loaded once."""
    return {name: preset.load() for name, preset in PRESETS.items()}


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20170529)  # ICRA 2017


@pytest.fixture(scope="module")
def probe():
    """A ROS 2 probe node for a module of node tests (rosnode.py; those modules skip without ROS)."""
    from rosnode import Probe

    p = Probe()
    yield p
    p.close()


@pytest.fixture(scope="module")
def talos(robots):
    """Talos (example-robot-data) and its standing configuration."""
    return robots["talos"], PRESETS["talos"].standing_configuration(robots["talos"])


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records = []

    def emit(self, record):
        self.records.append(record)


@pytest.fixture
def logged():
    """The records of the package's loggers, taken at the package's logger. (pytest's caplog
    listens at the root; where ROS 2 is installed, launch_testing's plugin makes every logger
    created after it a LaunchLogger that does not propagate: the package's module loggers are made
    to propagate for the test.)"""
    handler, logger = _Records(), logging.getLogger("comanip_ros")
    modules = [lg for name, lg in logging.root.manager.loggerDict.items()
               if name.startswith("comanip_ros.") and isinstance(lg, logging.Logger)]
    propagate = [lg.propagate for lg in modules]
    for lg in modules:
        lg.propagate = True
    logger.addHandler(handler)
    level, logger.level = logger.level, logging.DEBUG
    yield handler.records
    logger.removeHandler(handler)
    logger.setLevel(level)
    for lg, p in zip(modules, propagate):
        lg.propagate = p
