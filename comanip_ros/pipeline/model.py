"""The pipeline's robot model: where the URDF comes from, and the parts made for a model.

A model comes from the ``robot_description`` parameter (the XML), the ``urdf_path`` parameter (a file,
``package://`` URIs resolved: :func:`resolve_urdf_path`) or the description topic (the XML itself,
never a path: :func:`xml_text`); the parameters take precedence over the topic. :func:`model_of_xml`
and :func:`build_model` make a :class:`PipelineModel`: the robot model and what the pipeline needs
for it (analyzer, joint-state merger, base estimator, output frame), built whole before
:meth:`~comanip_ros.pipeline.pipeline.BalancePipeline.install_model` switches to it at once. A
refused description names its source in one bounded line (:func:`refusal`), quoting at most an
:func:`excerpt` of what a sender sent.

Nothing here touches a pipeline; the pipeline records the errors and installs the models.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..core import RobotModel, Weighting
from ..core.feasible_set import FeasibleSet
from ..core.model import read_urdf_text
from ..exceptions import ComanipError, ContactError, ModelError
from ..feasible.evaluation import ManipulabilityAnalyzer  # (its results carry the exact sets)
from .base import BaseEstimator
from .config import ParameterError, PipelineConfig
from .joints import JointStateMerger

#: Characters of a sender's text that an error message quotes at most.
EXCERPT_LENGTH = 60
#: Characters of a refused model's error message at most (an error may quote what a sender sent).
MAX_ERROR_LENGTH = 600


@dataclass(eq=False)
class PipelineModel:
    """A robot model and the pipeline parts made for it (see :meth:`BalancePipeline.load_description`)."""

    robot: RobotModel
    source: str
    text: str  # the URDF, for worker processes ('' for a given model)
    analyzer: ManipulabilityAnalyzer
    merger: JointStateMerger
    base: BaseEstimator
    frame_id: str
    output_frame: Optional[int]  # frame index of frame_id when it is not the base


def excerpt(text: object, limit: int = EXCERPT_LENGTH) -> str:
    """A short, escaped excerpt of a sender's text for an error message (never its whole content)."""
    text = str(text)
    shown = repr(text[:limit])
    return shown + (f" ... ({len(text)} characters)" if len(text) > limit else "")


def resolve_urdf_path(path: str) -> Path:
    """A URDF path; ``package://example-robot-data/...`` and other ``package://`` URIs resolved.
    :raises ModelError: a URI that cannot be resolved."""
    if path.startswith("package://"):
        package, _, rest = path[len("package://"):].partition("/")
        if package == "example-robot-data":
            from ..core.robots import example_robot_data_dir

            return example_robot_data_dir().parent / rest
        try:
            from ament_index_python.packages import get_package_share_directory
        except ImportError:
            raise ModelError(f"cannot resolve '{path}': ament_index_python is not available") from None
        try:
            return Path(get_package_share_directory(package)) / rest
        except Exception as exc:  # PackageNotFoundError
            raise ModelError(f"cannot resolve '{path}': {exc}") from exc
    return Path(path).expanduser()


def read_urdf(path: Path) -> str:
    """The text of a URDF file. :raises ModelError: it cannot be read (naming it)."""
    return read_urdf_text(Path(path))


def xml_text(text, source: str) -> str:
    """URDF XML as given by a topic or a parameter: text that starts with '<' (after a BOM and
    white space). Anything else is refused, quoting only a short excerpt: a topic's text is never
    taken as a file name (which would publish the file's contents)."""
    if not isinstance(text, str):
        raise ModelError(f"{source}: a URDF must be text, not {type(text).__name__}")
    stripped = text.lstrip("\ufeff \t\r\n")
    if not stripped.startswith("<"):
        raise ModelError(f"{source}: not URDF XML (it must start with '<'; it starts with {excerpt(stripped, 40)})")
    return stripped


def make_frictions(config: PipelineConfig) -> dict:
    """``{frame: ContactFriction}`` of the configured contacts (``contact.<frame>.mu`` ...)."""
    return {c.frame: c.friction() for c in config.contacts}


def make_weighting(config: PipelineConfig, robot: RobotModel) -> Weighting:
    """The core :class:`Weighting` for the configured name and parameters."""
    if config.weighting == "diagonal":
        w = np.asarray(config.weights, dtype=float)
        if w.size == 1:
            w = np.full(robot.num_actuated, w[0])
        return Weighting("diagonal", weights=w)
    if config.weighting == "joint_accelerations":
        wq = np.asarray(config.joint_weights, dtype=float)
        if wq.size == 1:
            return Weighting("joint_accelerations", joint_weights=float(wq[0]))
        if wq.size == robot.nv:
            return Weighting("joint_accelerations", joint_weights=wq)
        raise ParameterError(f"joint_weights: give 1 value or nv = {robot.nv} values, not {wq.size}")
    return Weighting(config.weighting)


def check_feasible_set(config: PipelineConfig, robot: RobotModel) -> None:
    """:raises ParameterError: the configured feasible set needs what the model lacks (torque limits)."""
    if config.feasible_set != FeasibleSet.NONE:
        try:
            robot.torque_limits()
        except ComanipError as exc:
            raise ParameterError(f"feasible_set '{config.feasible_set}' needs torque limits: {exc}") from exc


def build_model(robot: RobotModel, config: PipelineConfig, source: str, text: str) -> PipelineModel:
    """The pipeline parts for ``robot`` under ``config``. :raises ComanipError: a contact frame or
    ``frame_id`` the model lacks, a feasible set it cannot give, a weighting that does not fit it."""
    for c in config.contacts:
        if not robot.has_frame(c.frame):
            raise ContactError(f"contact frame '{c.frame}' is not in the model")
    check_feasible_set(config, robot)
    frame_id = config.frame_id or robot.root_link
    output_frame = None
    if frame_id != robot.root_link:
        if not robot.has_frame(frame_id):
            raise ModelError(f"frame_id '{frame_id}' is not a frame of the model (its root link is "
                             f"'{robot.root_link}')")
        output_frame = robot.frame_id(frame_id)
    return PipelineModel(
        robot, source, text, ManipulabilityAnalyzer(robot, (), make_weighting(config, robot),
                                                    frictions=make_frictions(config)),
        JointStateMerger(robot, config.joint_timeout),
        BaseEstimator(robot, config.base_orientation, config.base_timeout, bool(config.odometry_topic),
                      bool(config.imu_topic)),
        frame_id, output_frame)


def model_of_xml(text: str, source: str, config: PipelineConfig) -> PipelineModel:
    """The model of URDF XML (see :func:`build_model`). :raises ComanipError: as the core or
    :func:`build_model` raise it (:func:`refusal` makes it what the pipeline reports)."""
    robot = RobotModel.from_urdf(text, floating_base=config.floating_base, passive_joints=config.passive_joints,
                                 effort_limits=config.effort_limits)
    return build_model(robot, config, source, text)


def refusal(exc: ComanipError, source: str) -> tuple[str, ComanipError]:
    """What a model refused with ``exc`` reports: ``(error, exception to raise)``. The error is one
    line of at most :data:`MAX_ERROR_LENGTH` characters naming ``source``; the exception is a
    :class:`ModelError` of it, unless ``exc`` is a subclass that names the culprit in one short line
    already (then ``exc`` itself)."""
    message = " ".join(str(exc).split())
    if len(message) > MAX_ERROR_LENGTH:  # bounded: an error may quote what a sender sent
        message = message[:MAX_ERROR_LENGTH - 3] + "..."
    error = f"{source}: {message}"
    if type(exc) is ModelError or message != str(exc):  # name the source (its subclasses name the culprit)
        return error, ModelError(error)
    return error, exc


__all__ = ["EXCERPT_LENGTH", "PipelineModel", "build_model", "check_feasible_set", "excerpt", "make_frictions",
           "make_weighting", "model_of_xml", "read_urdf", "refusal", "resolve_urdf_path", "xml_text"]
