"""Design studies: compare postures, robots and parameters by their CoM manipulability.

A study file (YAML, :mod:`.spec`) names a robot and either named postures or one or two sweeps
(joints or joint groups over ranges, a torque-limit scale, a link mass scale, contact sets). Every
case (:mod:`.cases`) is evaluated (:mod:`.evaluate`): the ellipsoid, the torque-limit zonotope and,
when asked, the friction set; :mod:`.outputs` writes the CSV and the summary (best and worst case of
each metric), :mod:`.figure` the figure. ``comanip study SPEC.yaml`` (:mod:`.cli`) does all of it;
from Python::

    from comanip_ros.study import run
    table = run("examples/talos_knee_bend.yaml")      # or a dict of the same structure
    table["horizontal_area"], table["knee"], table["q"]
"""

from __future__ import annotations

from typing import Optional, Union

import numpy as np

from .evaluate import FRICTION_METRICS, METRICS, StudyResult, evaluate_study
from .spec import (
    EmptySweepError,
    StudyError,
    StudyRobotError,
    StudySpec,
    StudySpecError,
    StudyWarning,
    UnknownNameError,
    load_spec,
)


def run(spec: Union[StudySpec, dict, str], *, clip: Optional[bool] = None) -> np.ndarray:
    """Evaluate a study and return its table: a numpy structured array, one row per case.

    :param spec: a study file's path (YAML), a dict of the same structure, or a :class:`StudySpec`.
    :param clip: clip joint values to the URDF limits (True) or only warn (False); None: as the spec says.
    :returns: columns ``case``, ``label``, one per axis (named as the axis), ``contacts``, ``off_ground``,
        ``lift`` (m), ``tilt`` (rad), ``out_of_limits``, the numbers of :data:`METRICS` (and
        :data:`FRICTION_METRICS`, ``friction_empty``, ``friction_most_violated`` with friction) and ``q``
        (each case's configuration, nq values).
    :raises ComanipError: a bad study, naming the culprit (see :mod:`.spec`).
    """
    return evaluate_study(spec, clip=clip).table


__all__ = ["EmptySweepError", "FRICTION_METRICS", "METRICS", "StudyError", "StudyResult", "StudyRobotError",
           "StudySpec", "StudySpecError", "StudyWarning", "UnknownNameError", "evaluate_study", "load_spec", "run"]
