"""Shared fixtures: real robots from example-robot-data, loaded once."""

from __future__ import annotations

import logging
import os

import numpy as np
import pytest

from comanip_ros import RobotModel
from comanip_ros.core.robots import PRESETS


def require_zonotope_kernel() -> None:
    """Skip (fail with ``COMANIP_REQUIRE_KERNEL=1``, as in CI) where the zonotope's compiled kernel was
    not built: the numpy code is then the only one, and its tests run."""
    from comanip_ros.core import zonotope

    if zonotope.compiled():
        return
    reason = ("the zonotope's compiled kernel is not built (no C compiler or no Python headers when the "
              "package was installed): only the numpy code runs")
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
