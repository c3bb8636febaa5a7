"""A frozen copy of what the diagnostics read of a pipeline at one moment.

:meth:`~.pipeline.BalancePipeline.snapshot` makes it; :func:`~.diagnostics.statuses` judges it and
reads no pipeline, so the statuses of a moment stay what they were however the pipeline goes on
(and the diagnostics module imports nothing of the pipeline's).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional

from ..conversion.messages import MessageTypes
from ..feasible.evaluation import Evaluation
from .base import BaseState
from .config import PipelineConfig
from .friction import FrictionNumbers
from .window import WindowCounts


@dataclass(frozen=True, slots=True)
class ModelSummary:
    """The model in use: its name, sizes, output frame and where it came from."""

    name: str
    nq: int
    nv: int
    num_actuated: int
    frame_id: str
    source: str


@dataclass(frozen=True, slots=True)
class ContactSourceState:
    """One configured contact source at the snapshot's time (force in N, sensor frame; NaN: none)."""

    frame: str
    kind: str
    source: str
    state: str  # always, absent, stale or fresh
    in_force: bool
    normal_force: float


@dataclass(frozen=True, slots=True)
class LastCycle:
    """The last evaluation: its time (s), core result, base state and the contacts in force."""

    now: float
    ellipsoid: Evaluation
    base: BaseState
    contacts: tuple


@dataclass(frozen=True, slots=True)
class PipelineSnapshot:
    """What the diagnostic statuses read, at time ``now`` (s)."""

    now: float
    types: MessageTypes
    prefix: str  # the statuses' names start with it (the node's name)
    config: PipelineConfig
    model: Optional[ModelSummary]  # None: no model (``model_error`` says why)
    model_error: str
    ignored_descriptions: int
    window: WindowCounts
    totals: Mapping[str, int]
    rates: Optional[tuple[float, float]]  # joint_states and evaluations per s of the last full window
    joint_age: float  # s, of the oldest joint position (inf: not every joint yet, or no model)
    unknown_joints: str  # the unknown joint names seen (a summary)
    contacts: tuple[ContactSourceState, ...]  # configuration order
    active_contacts: tuple[str, ...]  # the frames in contact, configuration order
    silent: tuple[str, ...]  # the sources never heard from
    stale: tuple[str, ...]  # the stale or absent sources
    last: Optional[LastCycle]
    last_eval_now: float  # s, of the last evaluation (-inf: none)
    last_error: str
    clock_jumps: int
    last_clock_jump: str
    friction: Optional[FrictionNumbers]  # the latest friction set, fresh or not (feasible_set friction)
    fresh_friction: Optional[FrictionNumbers]  # the same when fresh enough to report, else None
    friction_error: str
    friction_worker_state: str  # starting, ready, restarting ('': no worker)


__all__ = ["ContactSourceState", "LastCycle", "ModelSummary", "PipelineSnapshot"]
