"""Shared fixtures: real robots from example-robot-data, loaded once."""

from __future__ import annotations

import numpy as np
import pytest

from comanip_ros import RobotModel
from comanip_ros.core.robots import PRESETS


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
