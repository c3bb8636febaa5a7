"""The inputs of the cycles: joint states, contact values and base measurements, up to one evaluation's state.

:class:`Inputs` takes what the shells decode (a JointState, a contact's force or state, the
odometry's or IMU's values), merges the joint states into the model's buffers, keeps the contacts'
states (:class:`~.contacts.ContactMonitor`) and the base measurements, and prepares what one
evaluation needs (:class:`PreparedState`: ``q``, ``v``, the contacts in force, the base state) or
counts why not (a :class:`~.window.Tally` reason). It knows nothing of time going back (the
pipeline's clock resets it, :meth:`Inputs.reset_time`), of the evaluation or of the outputs.

``now`` is the caller's time (s): the node's clock or the bag's log time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from ..exceptions import ComanipError
from .base import BaseState
from .config import PipelineConfig
from .contacts import ContactMessageError, ContactMonitor
from .joints import JointStateError
from .model import excerpt
from .model_state import LoadedModel, NoModel
from .window import CONTACT_UNKNOWN, REJECTION_INPUTS, Tally


@dataclass(eq=False, slots=True)
class PreparedState:
    """What an evaluation needs: ``q`` and ``v`` (the model's buffers: copy to keep them),
    the active contacts and the base state."""

    q: np.ndarray
    v: np.ndarray
    contacts: tuple
    base: BaseState


class Inputs:
    """Joint states, contacts and base measurements in; a :class:`PreparedState` (or a counted
    reason) out. :attr:`model` and :attr:`config` are the pipeline's, set whole when they change."""

    def __init__(self, config: PipelineConfig, tally: Tally) -> None:
        self.config = config
        self.tally = tally
        self.model: Union[NoModel, LoadedModel] = NoModel()
        self.model_error = "no robot description yet"  # why there is no model
        self.monitor = ContactMonitor(config.contacts, config.stale_policy)

    def reset_time(self, now: float) -> None:
        """Time went back: joints must be received again, contact sources and base measurements count as stale."""
        model = self.model
        if isinstance(model, LoadedModel):
            model.merger.reset_time()
            model.base.set_measurements((None, None))
        self.monitor.reset_time(now)

    # ------------------------------------------------------------------ joint states
    def take_joint_state(self, msg, now: float) -> bool:
        """Count and merge a JointState. False (counted, with the tally's ``last_reason``) when it is refused."""
        self.tally.joint_states()
        model = self.model
        if not isinstance(model, LoadedModel):
            self.tally.reject("no_model", self.model_error)
            return False
        try:
            model.merger.update(msg, now)
        except JointStateError as exc:
            self.tally.reject(exc.reason, str(exc))
            return False
        return True

    def reject_input(self, reason: str, message: str) -> None:
        """Count a message the caller could not even decode (``reason``: ``undecodable`` for
        joint_states, ``contact``, ``base`` or ``description`` for the others)."""
        if reason not in REJECTION_INPUTS:
            self.tally.joint_states()
        self.tally.reject(reason, message)

    # ------------------------------------------------------------------ contacts and base
    def on_contact_value(self, frame: str, value, now: float) -> None:
        """What a contact message carries: the force (N, sensor frame) for a ``wrench`` source, the
        state for a ``bool`` source."""
        source = self.monitor.sources.get(frame)
        if source is None:
            self.tally.reject("contact", f"message for unconfigured contact {excerpt(frame)}")
            return
        try:
            if source.config.source == "wrench":
                self.monitor.on_force(frame, value, now)
            elif source.config.source == "bool":
                self.monitor.on_state(frame, value, now)
        except ContactMessageError as exc:
            self.tally.reject("contact", str(exc))

    def on_odometry_values(self, orientation: tuple, twist: tuple, now: float) -> None:
        """See :meth:`~.base.BaseEstimator.on_odometry_values`."""
        model = self.model
        if isinstance(model, LoadedModel) and not model.base.on_odometry_values(orientation, twist, now):
            self.tally.reject("base", "Odometry with a zero or non-finite orientation, or a non-finite or "
                                      "implausible twist")

    def on_imu_values(self, orientation: tuple, angular_velocity: tuple, orientation_covariance0: float,
                      now: float) -> None:
        """See :meth:`~.base.BaseEstimator.on_imu_values`."""
        model = self.model
        if isinstance(model, LoadedModel) and not model.base.on_imu_values(orientation, angular_velocity,
                                                                           orientation_covariance0, now):
            self.tally.reject("base", "Imu without a usable orientation, or with a non-finite or implausible "
                                      "angular velocity")

    # ------------------------------------------------------------------ one evaluation's state
    def prepare(self, now: float, contacts: tuple | None = None) -> PreparedState | None:
        """The evaluation's inputs at ``now`` (joint state, contacts, base), or None (counted).
        ``contacts``: the active contacts, when known (default: the monitor's at ``now``).
        While a contact source has never been heard from (:attr:`ContactMonitor.silent`) the
        contact state is unknown: None (``contact_unknown``), never an evaluation that takes the
        silent contacts for feet in the air."""
        model = self.model
        if not isinstance(model, LoadedModel):
            self.tally.reject("no_model", self.model_error)
            return None
        q, v = model.q, model.v
        try:
            model.merger.fill(q, v, now)
        except JointStateError as exc:
            self.tally.reject(exc.reason, str(exc))
            return None
        if self.monitor.silent:
            self.tally.reject(CONTACT_UNKNOWN, "contact state unknown: no message yet from "
                              + ", ".join(self.monitor.silent))
            return None
        if contacts is None:
            contacts = self.monitor.active(now)
        base = model.base.estimate(q, contacts, now)
        if model.robot.floating_base:
            place_base(q, v, base)
        return PreparedState(q, v, contacts, base)

    def prepare_rows(self, mapping, position: np.ndarray, velocity: np.ndarray, nows: list, contacts: list,
                     measurements: list) -> tuple[np.ndarray, np.ndarray, list]:
        """:meth:`take_joint_state` then :meth:`prepare` for many JointState messages of one
        stream read ahead (bag replay): rows of ``position`` and ``velocity``, finite, that each
        name every joint (``mapping`` from :meth:`~.joints.JointStateMerger.complete_mapping`), each
        with the active contacts and :attr:`~.base.BaseEstimator.measurements` in force at its time
        ``nows[k]``. Returns ``(q, v, base states)``, one row each; the inputs are then as after the last."""
        model = self.model
        if not isinstance(model, LoadedModel):
            raise ComanipError("prepare_rows needs a model")
        n = len(nows)
        self.tally.joint_states(n)
        robot, base = model.robot, model.base
        q = np.empty((n, robot.nq))
        q[:] = model.q  # the base part is overwritten below (floating) or unused
        v = np.empty((n, robot.nv))
        model.merger.fill_rows(mapping, position, velocity, q, v)
        current, bases = base.measurements, []
        set_measurements, estimate = base.set_measurements, base.estimate
        for k in range(n):  # (the estimate reads the joints of q, not its base part)
            set_measurements(measurements[k])
            bases.append(estimate(q[k], contacts[k], nows[k]))
        base.set_measurements(current)
        if robot.floating_base:  # place_base, row by row, at once
            q[:, :7] = [state.pose for state in bases]
            v[:, :6] = [_twist(state) for state in bases]
        model.merger.set_row(mapping, position[-1], velocity[-1], nows[-1])
        return q, v, bases


def place_base(q: np.ndarray, v: np.ndarray, base: BaseState) -> None:
    """The free-flyer part of ``q`` and ``v`` (a floating base) from the base state: the base at the origin
    (its position changes nothing in the ellipsoid), its orientation and twist (zero when unknown)."""
    q[:7] = base.pose
    v[:6] = _twist(base)


def _twist(base: BaseState) -> np.ndarray:
    """The base's twist (6,), zero when unknown (an array: copied faster than a scalar is spread)."""
    return _NO_TWIST if base.twist is None else base.twist


_NO_TWIST = np.zeros(6)
_NO_TWIST.flags.writeable = False


__all__ = ["Inputs", "PreparedState", "place_base"]
