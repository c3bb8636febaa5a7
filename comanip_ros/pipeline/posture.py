"""A posture a caller asks about: the evaluation of a given state, beside the cycles and without touching them.

A motion planner asks "how well could the robot balance in this posture, with these contacts?": the
node's evaluate service hands a :class:`PostureRequest` (joint positions by name, optionally
velocities, the base orientation and twist, the contacts to assume, the feasible set wanted) to a
:class:`PostureEvaluator`, which answers a :class:`PostureAnswer`: the evaluation with the node's
model and parameters, or ``success = False`` with a one-line reason. It has a model's parts of its
own (its analyzer holds its own Pinocchio data), so it runs in a thread beside the cycles and
leaves the pipeline's state as it was. It never raises.

Units: joint positions rad or m, velocities rad/s or m/s (the JointState's); the base orientation
a unit quaternion ``(x, y, z, w)``, world from base; its twist ``(vx, vy, vz, wx, wy, wz)`` in the
base frame (m/s, rad/s), as ``nav_msgs/Odometry``'s child-frame twist.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from ..core.contacts import Contact
from ..core.feasible_set import FeasibleSet
from ..exceptions import ComanipError
from .base import BaseEstimator, BaseState
from .config import PipelineConfig
from .evaluation import CycleEvaluator, CycleResult
from .friction import FrictionNumbers, friction_numbers
from .inputs import PreparedState, place_base
from .joints import MAX_ABS, JointStateError, JointStateMerger
from .model import build_model, check_feasible_set
from .model_state import LoadedModel, NoModel
from .window import Tally

LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class PostureRequest:
    """A posture to evaluate. ``velocities``: empty for zero; ``base_orientation`` / ``base_twist``:
    None for the pipeline's rule without measurements (the orientation that levels the contacts, or
    level; a zero twist); ``feasible_set``: None for the node's."""

    names: Sequence[str]
    positions: Sequence[float]
    velocities: Sequence[float] = ()
    contacts: Sequence[str] = ()
    base_orientation: Optional[Sequence[float]] = None
    base_twist: Optional[Sequence[float]] = None
    feasible_set: Optional[FeasibleSet] = None
    stamp: object = None  # the answer's stamp (a Time: ``sec``, ``nanosec``), for its messages


@dataclass
class PostureAnswer:
    """What a request gets: ``success`` and, when False, the one-line ``reason``; the evaluation
    (``result``, in the node's output frame as a cycle's) and the friction set's numbers when asked."""

    success: bool
    reason: str = ""
    result: Optional[CycleResult] = None
    feasible_set: FeasibleSet = FeasibleSet.NONE
    friction: Optional[FrictionNumbers] = None


def _refused(reason: str) -> PostureAnswer:
    return PostureAnswer(False, reason)


class PostureEvaluator:
    """Evaluates :class:`PostureRequest` with the pipeline's model and parameters on parts of its own
    (made again when the model or the parameters change). One per thread."""

    def __init__(self) -> None:
        self._key: tuple = ()
        self._model: Optional[LoadedModel] = None
        self._evaluator: Optional[CycleEvaluator] = None

    def evaluate(self, model: Union[NoModel, LoadedModel], config: PipelineConfig, request: PostureRequest,
                 types, model_error: str = "") -> PostureAnswer:
        """The answer to ``request`` with ``model`` (the pipeline's :attr:`~.pipeline.BalancePipeline.model`)
        and ``config``; ``types``: the message classes of the result's messages."""
        if not isinstance(model, LoadedModel):
            return _refused(f"no robot model loaded yet ({model_error or 'no robot description'})")
        try:
            return self._evaluate(model, config, request, types)
        except ComanipError as exc:
            return _refused(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        except Exception as exc:  # noqa: BLE001 - a request never takes the node down; the log has it whole
            LOG.exception("posture evaluation failed")
            return _refused(f"internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")

    # ------------------------------------------------------------------ the parts
    def _parts(self, model: LoadedModel, config: PipelineConfig, types) -> tuple[LoadedModel, CycleEvaluator]:
        key = (id(model), id(config), id(types))
        if key != self._key or self._model is None or self._evaluator is None:
            parts = build_model(model.robot, config, model.source, model.text)
            self._model = LoadedModel(parts)
            self._evaluator = CycleEvaluator(config, types, Tally())
            self._evaluator.model = self._model
            self._key = key
        return self._model, self._evaluator

    def _evaluate(self, model: LoadedModel, config: PipelineConfig, request: PostureRequest, types) -> PostureAnswer:
        robot = model.robot
        feasible_set = config.feasible_set if request.feasible_set is None else FeasibleSet(request.feasible_set)
        if feasible_set != config.feasible_set:
            config = dataclasses.replace(config, feasible_set=feasible_set)
            check_feasible_set(config, robot)
        own, evaluator = self._parts(model, config, types)
        q, v = self._joints(own, request)
        contacts = self._contacts(config, request.contacts)
        base = self._base(own, q, contacts, request)
        if robot.floating_base:
            place_base(q, v, base)
        tally = evaluator.tally
        result = evaluator.evaluate(PreparedState(q, v, contacts, base), request.stamp, 0.0, messages=False)
        if result is None:
            return _refused(tally.last_error)
        answer = PostureAnswer(True, "", result, feasible_set)
        if feasible_set == FeasibleSet.TORQUE:
            result.ellipsoid.feasible  # noqa: B018 - computed here, in the service's thread
        elif feasible_set == FeasibleSet.FRICTION:
            answer.friction = friction_numbers(result.ellipsoid.friction)
            answer.friction.belongs_to(result)  # (its now: 0, as the result's: a posture has no time)
        return answer

    @staticmethod
    def _joints(model: LoadedModel, request: PostureRequest) -> tuple[np.ndarray, np.ndarray]:
        """``q`` and ``v`` of the request's joints (base part: the neutral one). :raises ComanipError:
        a name repeated or unknown, a joint missing, arrays of the wrong length, a value not finite."""
        robot = model.robot
        names = [str(n) for n in request.names]
        known = set(robot.joint_names)
        unknown = [n for n in dict.fromkeys(names) if n not in known]
        if unknown:
            shown = ", ".join(repr(n[:64]) for n in unknown[:5]) + (" ..." if len(unknown) > 5 else "")
            raise JointStateError("unknown", f"joints the model does not have: {shown}")
        positions = np.asarray(request.positions, dtype=float)
        velocities = np.asarray(request.velocities, dtype=float)
        message = _JointState(names, positions, velocities)
        merger = JointStateMerger(robot, 1.0)  # this request's joints only (a joint not in it: missing)
        merger.update(message, 0.0)
        q, v = robot.neutral(), np.zeros(robot.nv)
        merger.fill(q, v, 0.0)
        return q, v

    @staticmethod
    def _contacts(config: PipelineConfig, frames: Sequence[str]) -> tuple[Contact, ...]:
        """The configured contacts named, in the configuration's order. :raises ComanipError: a frame
        not configured as a contact, or named twice."""
        configured = {c.frame: c for c in config.contacts}
        names = [str(f) for f in frames]
        if len(set(names)) != len(names):
            raise ComanipError(f"contacts listed twice: {', '.join(sorted({n for n in names if names.count(n) > 1}))}")
        unknown = [n for n in names if n not in configured]
        if unknown:
            raise ComanipError(f"unknown contact frame(s) {', '.join(repr(n[:64]) for n in unknown[:5])} (configured: "
                               f"{', '.join(configured) or 'none'})")
        wanted = set(names)
        return tuple(Contact(c.frame, c.kind) for c in config.contacts if c.frame in wanted)

    @staticmethod
    def _base(model: LoadedModel, q: np.ndarray, contacts: tuple, request: PostureRequest) -> BaseState:
        """The base state: the request's orientation and twist, or the pipeline's rule without
        measurements. :raises ComanipError: an orientation or twist that is not usable, or one given
        for a fixed base."""
        robot = model.robot
        given = request.base_orientation is not None or request.base_twist is not None
        if not robot.floating_base:
            if given:
                raise ComanipError("a base orientation or twist was given for a fixed-base model")
            return BaseEstimator(robot).estimate(q, contacts, 0.0)
        twist = None if request.base_twist is None else tuple(float(x) for x in request.base_twist)
        if twist is not None and (len(twist) != 6 or not all(math.isfinite(x) and abs(x) <= MAX_ABS for x in twist)):
            raise ComanipError(f"the base twist must be 6 finite numbers at most {MAX_ABS:g} in magnitude")
        estimator = BaseEstimator(robot, "auto", math.inf)
        if request.base_orientation is not None:
            orientation = tuple(float(x) for x in request.base_orientation)
            if len(orientation) != 4 or not estimator.on_odometry_values(orientation, twist or (0.0,) * 6, 0.0):
                raise ComanipError("the base orientation must be a finite, non-zero quaternion (x, y, z, w)")
            state = estimator.estimate(q, contacts, 0.0)
            return state if twist is not None else BaseState(state.quaternion, None, "request", "given orientation",
                                                             state.rotation)
        state = estimator.estimate(q, contacts, 0.0)
        if twist is not None:
            state = BaseState(state.quaternion, np.array(twist), state.source, state.detail, state.rotation)
        return state


@dataclass
class _JointState:
    """The request's joints as the merger reads a JointState message."""

    name: list
    position: np.ndarray
    velocity: np.ndarray

    @property
    def effort(self) -> np.ndarray:
        return np.zeros(0)


__all__ = ["PostureAnswer", "PostureEvaluator", "PostureRequest"]
