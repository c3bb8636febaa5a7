"""One cycle's evaluation: a prepared state in, a :class:`CycleResult` out.

:class:`CycleEvaluator` runs the model's analyzer on a :class:`~.inputs.PreparedState` (one
:class:`~comanip_ros.core.dynamics.ContactDynamics`, the ellipsoid, and the torque-limit set when
the messages ask for it), refuses a non-finite result, places it in the output frame (the rotation
``R`` world-from-output and the frame's origin) and builds the four ellipsoid messages (and the
torque-limit set's three) when asked. It counts into the pipeline's :class:`~.window.Tally` and
keeps no other state.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Optional, Union

import numpy as np
import pinocchio as pin

from ..conversion.messages import MessageTypes, copy_stamp
from ..conversion.outputs import cycle_messages, feasible_messages, output_frame
from ..core.feasible_set import FeasibleSet
from ..exceptions import ComanipError
from ..feasible.evaluation import Evaluation
from .base import BaseState
from .config import PipelineConfig
from .inputs import PreparedState
from .model_state import LoadedModel, NoModel
from .window import Tally

#: Why a result with a non-finite number is refused (the tally's ``nonfinite``).
NONFINITE = "the evaluation gave non-finite values (inputs too large for double precision)"


@dataclass(eq=False, slots=True)
class CycleResult:
    """One evaluation: the core result and the four per-cycle messages (None when not built). Its
    numbers in the output frame (:attr:`com`, :attr:`output`) are computed once, on first use, and
    shared by every output of the cycle (messages, bytes, the stamped metrics): read them, do not
    write into them."""

    stamp: object  # of the joint state, as it came (any message implementation)
    now: float
    ellipsoid: Evaluation  # the world-frame evaluation, with its exact sets
    base: BaseState
    contacts: tuple
    radii: object
    axes: object
    center: object
    horizontal_area: object
    rotation: np.ndarray  # world from output frame
    origin: Optional[np.ndarray] = None  # the output frame's origin in the world (None: the base's, 0)
    feasible: Optional[tuple] = None  # the feasible set's three messages (feasible_set torque, messages built)
    _com: Optional[np.ndarray] = None  # com, once computed
    _output: Optional[tuple] = None  # output, once computed

    @property
    def area(self) -> float:
        return float(self.ellipsoid.horizontal_area)

    @property
    def com(self) -> np.ndarray:
        """The CoM in the output frame (base at the origin), m."""
        com = self._com
        if com is None:
            e = self.ellipsoid
            com = self._com = self.rotation.T @ (e.com if self.origin is None else e.com - self.origin)
        return com

    @property
    def output(self) -> tuple[list, tuple, list]:
        """:func:`~comanip_ros.conversion.outputs.output_frame` of the cycle: the radii (m/s^2), the
        principal axes' quaternion (x, y, z, w) and the centre (m/s^2) in the output frame."""
        output = self._output
        if output is None:
            output = self._output = output_frame(self.ellipsoid, self.rotation)
        return output


class CycleEvaluator:
    """The evaluation of prepared states with the pipeline's :attr:`model` and :attr:`config` (set whole
    when they change), its messages of :attr:`types`."""

    def __init__(self, config: PipelineConfig, types: MessageTypes, tally: Tally) -> None:
        self.config = config
        self.types = types
        self.tally = tally
        self.model: Union[NoModel, LoadedModel] = NoModel()

    def evaluate(self, prepared: PreparedState, stamp, now: float, messages: bool = True) -> Optional[CycleResult]:
        """Evaluate ``prepared`` and build the outputs (``messages=False``: the core result only), or
        None (counted). A result with a non-finite number (inputs too large for double precision)
        is refused (``nonfinite``), never published."""
        model = self.model
        if not isinstance(model, LoadedModel):  # (the pipeline evaluates only what its inputs prepared)
            self.tally.reject("no_model", "no robot model")
            return None
        start = time.perf_counter()
        try:
            e = model.analyzer.compute(prepared.q, prepared.v, contacts=prepared.contacts)
        except ComanipError as exc:
            self.tally.reject("evaluation", str(exc))
            return None
        elapsed = time.perf_counter() - start
        if not math.isfinite(e.center.dot(e.center) + e.com.dot(e.com) + e.radii[0] + e.horizontal_area):
            self.tally.window.nonfinite += 1
            self.tally.reject("nonfinite", NONFINITE)
            return None
        self.tally.evaluated(elapsed)
        R, origin = output_placement(model, prepared.q, prepared.base)
        result = CycleResult(stamp, now, e, prepared.base, prepared.contacts, None, None, None, None, R, origin)
        if messages:
            types = self.types
            stamp_out = output_stamp(types, stamp)
            result.radii, result.axes, result.center, result.horizontal_area = cycle_messages(
                types, result, stamp_out, model.frame_id)
            if self.config.feasible_set == FeasibleSet.TORQUE:
                result.feasible = feasible_messages(types, result, self.config.marker_scale, stamp_out,
                                                    model.frame_id)
        return result

    def stamp(self, stamp):
        """``stamp`` as this pipeline's message type: :func:`output_stamp`."""
        return output_stamp(self.types, stamp)


def output_placement(state: LoadedModel, q: np.ndarray, base: BaseState) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """World-from-output rotation and the output frame's origin (None: the base's, at the origin) for
    the evaluated configuration ``q`` with its base state ``base``."""
    if state.output_frame is None:
        return base.rotation, None  # the rotation q was given (the identity for a fixed base)
    model, data = state.robot.model, state.frame_data
    pin.forwardKinematics(model, data, q)
    placement = pin.updateFramePlacement(model, data, state.output_frame)
    return placement.rotation.copy(), placement.translation.copy()


def output_stamp(types: MessageTypes, stamp):
    """``stamp`` as a ``types.Time`` (the bag decoder's stamps are plain objects)."""
    if stamp is not None and not isinstance(stamp, types.Time):
        return copy_stamp(types, stamp)
    return stamp


__all__ = ["NONFINITE", "CycleEvaluator", "CycleResult", "output_placement", "output_stamp"]
