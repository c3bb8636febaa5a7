"""The pipeline's model state: no model yet, or a loaded model with the parts made for it.

:attr:`~.pipeline.BalancePipeline.model` is one of the two; the pipeline asks it whether a model is
there (:attr:`loaded`) instead of testing its parts for None, and switches every part at once by
installing a new :class:`LoadedModel`.
"""

from __future__ import annotations

from typing import ClassVar, Optional

import numpy as np

from ..core import RobotModel
from ..feasible.evaluation import ManipulabilityAnalyzer
from .base import BaseEstimator
from .joints import JointStateMerger
from .model import PipelineModel


class NoModel:
    """No robot model yet (the pipeline's ``model_error`` says why): joint states are rejected."""

    __slots__ = ()
    loaded: ClassVar[bool] = False
    robot: ClassVar[None] = None
    text: ClassVar[str] = ""  # no URDF
    source: ClassVar[str] = ""
    frame_id: ClassVar[str] = ""


class LoadedModel:
    """A robot model and what the pipeline made for it: the analyzer, the joint-state merger, the
    base estimator, the output frame (``frame_id``; ``output_frame`` its index when it is not the
    base, with Pinocchio data to place it) and the evaluation's ``q`` / ``v`` buffers."""

    __slots__ = ("robot", "analyzer", "merger", "base", "frame_id", "output_frame", "frame_data", "text", "source",
                 "q", "v")
    loaded: ClassVar[bool] = True

    def __init__(self, parts: PipelineModel):
        self.robot: RobotModel = parts.robot
        self.analyzer: ManipulabilityAnalyzer = parts.analyzer
        self.merger: JointStateMerger = parts.merger
        self.base: BaseEstimator = parts.base
        self.frame_id: str = parts.frame_id
        self.output_frame: Optional[int] = parts.output_frame
        self.frame_data = parts.robot.model.createData() if parts.output_frame is not None else None
        self.text: str = parts.text  # the URDF, for worker processes ('' for a given model)
        self.source: str = parts.source
        self.q: np.ndarray = parts.robot.neutral()
        self.v: np.ndarray = np.zeros(parts.robot.nv)


__all__ = ["LoadedModel", "NoModel"]
