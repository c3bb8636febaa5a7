"""Real robot models from ``example-robot-data``: where its URDFs are, and ready presets.

The PyPI wheel of ``example-robot-data`` has no importable module; its files live under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots``. A ROS install puts them under
``/opt/ros/<distro>/share/example-robot-data/robots``. ``EXAMPLE_ROBOT_DATA_DIR`` overrides both.
"""

from __future__ import annotations

import glob
import os
import site
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import pinocchio as pin

from ..exceptions import ModelError
from .contacts import Contact
from .model import RobotModel

ENV_VAR = "EXAMPLE_ROBOT_DATA_DIR"
_SUFFIX = ("share", "example-robot-data", "robots")


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of example-robot-data. :raises ModelError: when it is not installed."""
    candidates = []
    if os.environ.get(ENV_VAR):
        candidates.append(Path(os.environ[ENV_VAR]))
    roots = [*site.getsitepackages(), site.getusersitepackages(), *sys.path]
    candidates += [Path(r, "cmeel.prefix", *_SUFFIX) for r in roots if r]
    candidates += [Path(p) for p in glob.glob(os.path.join(sys.prefix, "lib", "python3*", "site-packages",
                                                           "cmeel.prefix", *_SUFFIX))]
    candidates += [Path(p) for p in sorted(glob.glob(os.path.join("/opt/ros/*", *_SUFFIX)))]
    for path in candidates:
        if path.is_dir():
            return path
    raise ModelError(
        "example-robot-data is not installed: `pip install example-robot-data` (or the ROS package "
        f"ros-$ROS_DISTRO-example-robot-data), or set {ENV_VAR} to its robots/ folder"
    )


@dataclass(frozen=True)
class RobotPreset:
    """A robot of example-robot-data with its usual contacts and a standing configuration."""

    name: str
    urdf: str
    contacts: tuple[Contact, ...]
    srdf: Optional[str] = None
    standing_state: Optional[str] = None
    floating_base: bool = True
    effort_limits: dict = field(default_factory=dict)

    def urdf_path(self) -> Path:
        path = example_robot_data_dir() / self.urdf
        if not path.is_file():
            raise ModelError(f"{self.name}: URDF not found at {path}")
        return path

    def load(self) -> RobotModel:
        return RobotModel.from_urdf(self.urdf_path(), floating_base=self.floating_base,
                                    effort_limits=self.effort_limits)

    def standing_configuration(self, robot: RobotModel) -> np.ndarray:
        """The SRDF standing state if there is one, else neutral; a floating base is then lifted
        so that the lowest contact frame touches z = 0."""
        q = robot.neutral()
        if self.srdf and self.standing_state:
            model = robot.model
            pin.loadReferenceConfigurations(model, str(example_robot_data_dir() / self.srdf), False)
            if self.standing_state in model.referenceConfigurations:
                q = np.array(model.referenceConfigurations[self.standing_state], dtype=float)
        if robot.floating_base and self.contacts:
            data = robot.model.createData()
            pin.framesForwardKinematics(robot.model, data, q)
            lowest = min(data.oMf[robot.frame_id(c.frame)].translation[2] for c in self.contacts)
            q[2] -= lowest
        return q


_SOLO_REAL_EFFORT = 2.7  # N m: Solo12's URDF says 1000 (a placeholder); its actuators give about 2.7

PRESETS: dict[str, RobotPreset] = {
    "talos": RobotPreset(
        "talos", "talos_data/robots/talos_reduced.urdf",
        (Contact("left_sole_link", "surface"), Contact("right_sole_link", "surface")),
        srdf="talos_data/srdf/talos.srdf", standing_state="half_sitting"),
    "go2": RobotPreset(
        "go2", "go2_description/urdf/go2.urdf",
        tuple(Contact(f, "point") for f in ("FL_foot", "FR_foot", "RL_foot", "RR_foot")),
        srdf="go2_description/srdf/go2.srdf", standing_state="standing"),
    "g1": RobotPreset(
        "g1", "g1_description/urdf/g1_29dof_rev_1_0.urdf",
        (Contact("left_ankle_roll_link", "surface"), Contact("right_ankle_roll_link", "surface"))),
    "solo12": RobotPreset(
        "solo12", "solo_description/robots/solo12.urdf",
        tuple(Contact(f, "point") for f in ("FL_FOOT", "FR_FOOT", "HL_FOOT", "HR_FOOT")),
        srdf="solo_description/srdf/solo.srdf", standing_state="standing",
        effort_limits={f"{leg}_{j}": _SOLO_REAL_EFFORT for leg in ("FL", "FR", "HL", "HR")
                       for j in ("HAA", "HFE", "KFE")}),
    "panda": RobotPreset("panda", "panda_description/urdf/panda.urdf", (), floating_base=False),
}


def preset(name: str) -> RobotPreset:
    try:
        return PRESETS[name]
    except (KeyError, TypeError):  # TypeError: not even hashable
        raise ModelError(f"unknown robot preset {name!r}; known: {', '.join(PRESETS)}") from None
