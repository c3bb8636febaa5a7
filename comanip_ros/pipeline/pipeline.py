"""The ROS-free pipeline: message objects in, message objects out.

:class:`BalancePipeline` owns the robot model, the joint-state merger, the contact monitor and the
base estimator, evaluates the ellipsoid on every joint_states message (or at most at ``max_rate``)
and builds the output messages. The rclpy node and the bag tools only feed it messages with a time
(``now``, seconds: the node's clock, or the bag's log time) and publish or write what it returns.
Nothing it is fed can make it raise, except :meth:`set_robot_description` and
:meth:`set_parameters`, whose errors the caller reports while the pipeline keeps its old state.

This module is the per-cycle flow (inputs, time, evaluation, markers) and the state it keeps; the
model and the parts made for it are built in :mod:`.model`, the diagnostic statuses in
:mod:`.diagnostics` (which judges a :class:`~.snapshot.PipelineSnapshot` of this state and of the
window of counters kept here, :mod:`.window`).

Time (``now``) only goes forward. When it jumps back by more than :data:`CLOCK_JUMP_TOLERANCE`
(``ros2 bag play --loop``, a restarted simulator, a stepped system clock) every time-based state is
reset (joint, contact and base ages, the ``max_rate`` limiter, the markers) and the jump is reported.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import Optional

import numpy as np
import pinocchio as pin

from ..conversion.messages import (
    MessageTypes,
    copy_stamp,
    imu_values,
    odometry_values,
    seconds_to_stamp,
    wrench_force,
)
from ..conversion.outputs import (
    FEASIBLE_NAMESPACES,
    MARKER_NAMESPACES,
    MarkerSet,
    delete_markers,
    diagnostic_array,
    ellipsoid_markers,
    ellipsoid_messages,
    feasible_markers,
    feasible_messages,
    friction_markers,
    friction_messages,
    marker_array,
)
from ..core import RobotModel
from ..core.ellipsoid import Ellipsoid
from ..core.feasible_set import FeasibleSet
from ..exceptions import ComanipError, ModelError
from .base import BaseState
from .config import PipelineConfig
from .contacts import ContactMessageError, ContactMonitor
from .diagnostics import MIN_DIAGNOSTICS_WINDOW, balance_level, statuses
from .joints import JointStateError
from .model import (
    PipelineModel,
    build_model,
    check_feasible_set,
    excerpt,
    make_frictions,
    make_weighting,
    model_of_xml,
    read_urdf,
    refusal,
    resolve_urdf_path,
    xml_text,
)
from .model_state import LoadedModel, NoModel
from .snapshot import ContactSourceState, LastCycle, ModelSummary, PipelineSnapshot
from .window import CONTACT_UNKNOWN, REJECTION_INPUTS, Window

LOG = logging.getLogger("comanip_ros")

#: s: ``now`` going back by more than this is a clock jump (smaller steps are the jitter of the
#: threads and clocks that give the times).
CLOCK_JUMP_TOLERANCE = 0.1
#: s between two sendings of a feasible set's mesh marker (TRIANGLE_LIST, thousands of points for a
#: humanoid), which lasts three of them; the other markers go at marker_rate.
MESH_PERIOD = 0.5


@dataclass(eq=False, slots=True)
class CycleResult:
    """One evaluation: the core result and the four per-cycle messages (None when not built)."""

    stamp: object  # of the joint state, as it came (any message implementation)
    now: float
    ellipsoid: Ellipsoid
    base: BaseState
    contacts: tuple
    radii: object
    axes: object
    center: object
    horizontal_area: object
    rotation: np.ndarray  # world from output frame
    origin: Optional[np.ndarray] = None  # the output frame's origin in the world (None: the base's, 0)
    feasible: Optional[tuple] = None  # the feasible set's three messages (feasible_set torque, messages built)

    @property
    def area(self) -> float:
        return float(self.ellipsoid.horizontal_area)

    @property
    def com(self) -> np.ndarray:
        """The CoM in the output frame (base at the origin), m."""
        com = self.ellipsoid.com if self.origin is None else self.ellipsoid.com - self.origin
        return self.rotation.T @ com


@dataclass(eq=False, slots=True)
class PreparedState:
    """What an evaluation needs: ``q`` and ``v`` (the pipeline's buffers: copy to keep them),
    the active contacts and the base state."""

    q: np.ndarray
    v: np.ndarray
    contacts: tuple
    base: BaseState


class BalancePipeline:
    """Joint states, contacts and base state in; ellipsoid messages, markers and diagnostics out."""

    def __init__(self, config: PipelineConfig, types: MessageTypes, robot: Optional[RobotModel] = None,
                 logger: logging.Logger = LOG):
        self.config = config
        self.types = types
        self.log = logger
        self.model: NoModel | LoadedModel = NoModel()
        self.model_error = "no robot description yet"
        self.monitor = ContactMonitor(config.contacts, config.stale_policy)
        self.window = Window()
        self.totals: Counter = Counter()
        self.last: Optional[CycleResult] = None
        self.last_error = ""
        self.last_reason = ""  # why the last on_joint_state / evaluate returned None
        self.clock_jumps = 0
        self.last_clock_jump = ""  # what the last backward jump was, for the diagnostics
        self.ignored_descriptions = 0  # topic descriptions left out: a parameter gives the model
        self.friction = None  # the latest FrictionNumbers (feasible_set friction)
        self.friction_error = ""
        self.friction_worker_state = ""  # the node's friction worker: starting, ready, restarting ('': none)
        #: what the diagnostic statuses' names start with: the node's name, its namespace included
        #: (``r1/comanip: balance``), as ROS 2's diagnostic_updater names them
        self.status_prefix = "comanip"
        self._latest_now = -math.inf
        self.last_eval_now = -math.inf  # when the last evaluation was (s)
        #: joint_states and evaluations per s over the last window at least MIN_DIAGNOSTICS_WINDOW long
        self.rates: Optional[tuple[float, float]] = None
        self._markers_shown = False
        self._feasible_shown = False
        self._friction_asked = -math.inf
        self._mesh_sent = -math.inf
        if robot is not None:
            self.install_model(build_model(robot, config, "given model", ""))
        elif config.robot_description:
            source = "parameter robot_description"
            self.install_model(self._load_xml(xml_text(config.robot_description, source), source))
        elif config.urdf_path:
            path = resolve_urdf_path(config.urdf_path)
            source = f"urdf_path {path}"
            try:
                text = read_urdf(path)
            except ModelError as exc:
                self.model_error = str(exc)
                raise
            self.install_model(self._load_xml(text, source))

    # ------------------------------------------------------------------ model
    @property
    def robot(self) -> Optional[RobotModel]:
        """The robot model in use (None: none yet; :attr:`model` says more)."""
        return self.model.robot

    @property
    def analyzer(self):
        """The model's :class:`~comanip_ros.core.ManipulabilityAnalyzer` (a loaded model only)."""
        return self.model.analyzer

    @property
    def merger(self):
        """The model's :class:`~.joints.JointStateMerger` (a loaded model only)."""
        return self.model.merger

    @property
    def base(self):
        """The model's :class:`~.base.BaseEstimator` (a loaded model only)."""
        return self.model.base

    @property
    def frame_id(self) -> str:
        """The frame the outputs are in ('' before a model)."""
        return self.model.frame_id

    @property
    def urdf_text(self) -> str:
        """The URDF the model was built from ('' for none, or a given model), for worker processes."""
        return self.model.text

    @property
    def model_source(self) -> str:
        return self.model.source

    @property
    def model_from_parameters(self) -> bool:
        """The model comes from ``robot_description`` or ``urdf_path``, which take precedence over
        the description topic."""
        return bool(self.config.robot_description or self.config.urdf_path)

    def set_robot_description(self, urdf: str, source: str) -> bool:
        """A URDF from the description topic (the node's subscription, a bag's recording): the XML
        text itself, never a path. It (re)builds the model, unless the ``robot_description`` or
        ``urdf_path`` parameter gives it (they take precedence: False, noted once in the log and in
        the diagnostics). :raises ComanipError: it is refused (the old model stays); the message
        quotes at most a short excerpt of the text."""
        model = self.load_description(urdf, source)
        if model is None:
            return False
        self.install_model(model)
        return True

    def load_description(self, urdf: str, source: str) -> Optional[PipelineModel]:
        """The first half of :meth:`set_robot_description`: build the model (which takes a while)
        without touching the pipeline's state but for the error it reports; None when the
        parameters take precedence. The node builds it beside the evaluations, then installs it
        (:meth:`install_model`) between two of them."""
        if self.model_from_parameters:
            self.ignored_descriptions += 1
            if self.ignored_descriptions == 1:
                self.log.info("%s ignored: the %s parameter gives the model", source,
                              "robot_description" if self.config.robot_description else "urdf_path")
            return None
        try:
            text = xml_text(urdf, source)
        except ModelError as exc:
            self.model_error = str(exc)
            raise
        return self._load_xml(text, source)

    def _load_xml(self, text: str, source: str) -> PipelineModel:
        """The model of URDF XML. On error, raise (one line, bounded: :func:`~.model.refusal`); the
        pipeline keeps its model and reports the error."""
        try:
            return model_of_xml(text, source, self.config)
        except ComanipError as exc:
            self.model_error, raised = refusal(exc, source)
            if raised is exc:
                raise
            raise raised from exc

    def install_model(self, model: PipelineModel) -> None:
        """Switch to a model made by :meth:`load_description` (at once: every part together)."""
        robot = model.robot
        self.model = LoadedModel(model)
        self.model_error = ""
        self.last = None
        self.friction = None
        self.log.info("robot model '%s' from %s: nq=%d nv=%d, %d actuated joints", robot.name, model.source,
                      robot.nq, robot.nv, robot.num_actuated)

    # ------------------------------------------------------------------ time
    @property
    def latest_now(self) -> float:
        """The latest time seen (s): a time more than ``CLOCK_JUMP_TOLERANCE`` before it is a jump back."""
        return self._latest_now

    def notice_time(self, now: float) -> None:
        """Notice the time of a message read ahead of its taking (bag replay: :meth:`prepare_rows`,
        ``take_joint_state(..., clock=False)``): a backward jump is reported where it happens."""
        self._clock(now)

    def _clock(self, now: float) -> None:
        """Notice a backward jump of ``now`` (see the module docstring) and reset what depends on time."""
        if now >= self._latest_now:
            self._latest_now = now
        elif now < self._latest_now - CLOCK_JUMP_TOLERANCE:
            self.reset_time(now, f"clock jumped back {self._latest_now - now:.3f} s (to {now:.3f} s)")

    def reset_time(self, now: float, why: str) -> None:
        """Forget every time-based state (as after a backward clock jump): joints must be received
        again, contact sources and base measurements count as stale, ``max_rate`` starts over and
        the markers are withdrawn. Reported in the diagnostics and the log."""
        self.clock_jumps += 1
        self.totals["clock_jumps"] += 1
        self.last_clock_jump = why
        self.log.warning("%s: joint, contact and base ages and the rate limiter reset", why)
        self._latest_now = now
        self.last_eval_now = -math.inf
        if self.model.loaded:
            self.model.merger.reset_time()
            self.model.base.set_measurements((None, None))
        self.monitor.reset_time(now)
        self.friction = None
        if self.last is not None:
            self.last = None
            self._markers_shown = True  # the next markers() withdraws them
        self.window.reset(now)
        self.window.clock_jump = why

    # ------------------------------------------------------------------ inputs
    def _reject(self, reason: str, message: str) -> None:
        self.window.rejected[reason] += 1
        self.totals[f"rejected_{reason}"] += 1
        self.window.last_error[REJECTION_INPUTS.get(reason, "joint_states")] = message
        self.last_error = message
        self.last_reason = reason

    def on_joint_state(self, msg, now: float, messages: bool = True) -> Optional[CycleResult]:
        """Take a JointState; evaluate and return the cycle's outputs, or None (counted, with a
        reason in ``last_reason``). ``messages=False`` skips building the output messages."""
        if not self.take_joint_state(msg, now):
            return None
        return self.evaluate(msg.header.stamp, now, messages)

    def take_joint_state(self, msg, now: float, clock: bool = True) -> bool:
        """The input half of :meth:`on_joint_state`: count and merge the message. False (counted,
        with ``last_reason``) when it is rejected or ``max_rate`` skips the cycle; True when the
        cycle is to be evaluated (:meth:`evaluate`, or :meth:`prepare` then :meth:`finish`).
        ``clock=False``: a message read ahead, whose time :meth:`notice_time` saw when it was read
        (later messages were read since: its time is no jump back)."""
        if clock:
            self._clock(now)
        self.window.joint_states += 1
        self.totals["joint_states"] += 1
        if not self.model.loaded:
            self._reject("no_model", self.model_error)
            return False
        try:
            self.model.merger.update(msg, now)
        except JointStateError as exc:
            self._reject(exc.reason, str(exc))
            return False
        if self.config.max_rate and now - self.last_eval_now < 1.0 / self.config.max_rate:
            self.window.rate_skipped += 1
            self.totals["rate_skipped"] += 1
            self.last_reason = "max_rate"
            return False
        return True

    def _contact_unknown(self) -> None:
        """Count a sample not evaluated because a contact source was never heard from (the
        ``contacts`` status names them; its rejected-message text stays the messages')."""
        self.window.rejected[CONTACT_UNKNOWN] += 1
        self.totals[f"rejected_{CONTACT_UNKNOWN}"] += 1
        self.last_reason = CONTACT_UNKNOWN
        self.last_error = f"contact state unknown: no message yet from {', '.join(self.monitor.silent)}"

    def reject_input(self, reason: str, message: str) -> None:
        """Count a message the caller could not even decode (``reason``: ``undecodable`` for
        joint_states, ``contact``, ``base`` or ``description`` for the others)."""
        if reason not in REJECTION_INPUTS:
            self.window.joint_states += 1
            self.totals["joint_states"] += 1
        self._reject(reason, message)

    def on_contact(self, frame: str, msg, now: float) -> None:
        """A Bool or WrenchStamped for the contact ``frame`` (its configured source type)."""
        source = self.monitor.sources.get(frame)
        kind = source.config.source if source is not None else ""
        value = wrench_force(msg) if kind == "wrench" else bool(msg.data) if kind == "bool" else None
        self.on_contact_value(frame, value, now)  # refuses an unconfigured frame

    def on_contact_value(self, frame: str, value, now: float) -> None:
        """What a contact message carries: the force (N, sensor frame) for a ``wrench`` source, the
        state for a ``bool`` source (the bag tools read these straight from the bytes)."""
        self._clock(now)
        source = self.monitor.sources.get(frame)
        if source is None:
            self._reject("contact", f"message for unconfigured contact {excerpt(frame)}")
            return
        try:
            if source.config.source == "wrench":
                self.monitor.on_force(frame, value, now)
            elif source.config.source == "bool":
                self.monitor.on_state(frame, value, now)
        except ContactMessageError as exc:
            self._reject("contact", str(exc))

    def on_odometry(self, msg, now: float) -> None:
        self.on_odometry_values(*odometry_values(msg), now)

    def on_odometry_values(self, orientation: tuple, twist: tuple, now: float) -> None:
        """See :meth:`BaseEstimator.on_odometry_values`."""
        self._clock(now)
        if self.model.loaded and not self.model.base.on_odometry_values(orientation, twist, now):
            self._reject("base", "Odometry with a zero or non-finite orientation, or a non-finite or implausible "
                                 "twist")

    def on_imu(self, msg, now: float) -> None:
        self.on_imu_values(*imu_values(msg), now)

    def on_imu_values(self, orientation: tuple, angular_velocity: tuple, orientation_covariance0: float,
                      now: float) -> None:
        """See :meth:`BaseEstimator.on_imu_values`."""
        self._clock(now)
        if self.model.loaded and not self.model.base.on_imu_values(orientation, angular_velocity,
                                                                   orientation_covariance0, now):
            self._reject("base", "Imu without a usable orientation, or with a non-finite or implausible angular "
                                 "velocity")

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, stamp, now: float, messages: bool = True) -> Optional[CycleResult]:
        """Evaluate with the state in force at ``now``; ``stamp`` stamps the outputs."""
        prepared = self.prepare(now)
        return None if prepared is None else self.finish(prepared, stamp, now, messages)

    def prepare(self, now: float, contacts: Optional[tuple] = None) -> Optional[PreparedState]:
        """The evaluation's inputs at ``now`` (joint state, contacts, base), or None (rejected).
        :meth:`finish` evaluates them, now or later (the bag tools evaluate blocks of them).
        ``contacts``: the active contacts, when known (default: the monitor's at ``now``).
        While a contact source has never been heard from (:attr:`ContactMonitor.silent`) the
        contact state is unknown: None (``contact_unknown``), never an evaluation that takes the
        silent contacts for feet in the air."""
        model = self.model
        if not model.loaded:
            self._reject("no_model", self.model_error)
            return None
        q, v = model.q, model.v
        try:
            model.merger.fill(q, v, now)
        except JointStateError as exc:
            self._reject(exc.reason, str(exc))
            return None
        if self.monitor.silent:
            self._contact_unknown()
            return None
        if contacts is None:
            contacts = self.monitor.active(now)
        base = model.base.estimate(q, contacts, now)
        self._place_base(q, v, base)
        return PreparedState(q, v, contacts, base)

    def _place_base(self, q: np.ndarray, v: np.ndarray, base: BaseState) -> None:
        """The base part of ``q`` and ``v`` from the base state (nothing for a fixed base)."""
        if self.model.robot.floating_base:
            q[:7] = base.pose  # at the origin: the base position changes nothing in the ellipsoid
            v[:6] = 0.0 if base.twist is None else base.twist

    def prepare_rows(self, mapping, position: np.ndarray, velocity: np.ndarray, nows: list, contacts: list,
                     measurements: list) -> tuple[np.ndarray, np.ndarray, list]:
        """:meth:`take_joint_state` then :meth:`prepare` for many JointState messages of one
        stream read ahead (bag replay): rows of ``position`` and ``velocity``, finite, that each
        name every joint (``mapping`` from :meth:`JointStateMerger.complete_mapping`), each with
        the active contacts and :attr:`BaseEstimator.measurements` in force at its time ``nows[k]``.
        Returns ``(q, v, base states)``, one row each; the pipeline is then as after the last.
        Their times were seen by :meth:`notice_time` when they were read."""
        n = len(nows)
        self.window.joint_states += n
        self.totals["joint_states"] += n
        model = self.model
        robot, base = model.robot, model.base
        q = np.empty((n, robot.nq))
        q[:] = model.q  # the base part is overwritten below (floating) or unused
        v = np.empty((n, robot.nv))
        model.merger.fill_rows(mapping, position, velocity, q, v)
        current, bases = base.measurements, []
        for k in range(n):
            base.set_measurements(measurements[k])
            state = base.estimate(q[k], contacts[k], nows[k])
            bases.append(state)
            self._place_base(q[k], v[k], state)
        base.set_measurements(current)
        model.merger.set_row(mapping, position[-1], velocity[-1], nows[-1])
        return q, v, bases

    def finish(self, prepared: PreparedState, stamp, now: float, messages: bool = True) -> Optional[CycleResult]:
        """Evaluate prepared inputs and build the outputs (``messages=False``: the core result only).
        A result with a non-finite number (inputs too large for double precision) is rejected
        (``nonfinite``), never published."""
        start = time.perf_counter()
        try:
            e = self.model.analyzer.compute(prepared.q, prepared.v, contacts=prepared.contacts)
        except ComanipError as exc:
            self._reject("evaluation", str(exc))
            return None
        elapsed = time.perf_counter() - start
        w = self.window
        if not math.isfinite(e.center.dot(e.center) + e.com.dot(e.com) + e.radii[0] + e.horizontal_area):
            w.nonfinite += 1
            self._reject("nonfinite", "the evaluation gave non-finite values (inputs too large for double precision)")
            return None
        w.evaluations += 1
        w.eval_time_sum += elapsed
        w.eval_time_max = max(w.eval_time_max, elapsed)
        self.totals["evaluations"] += 1
        self.last_eval_now = now
        R, origin = self._output_placement(prepared)
        if messages:
            com = R.T @ (e.com if origin is None else e.com - origin)
            radii, axes, center, area = ellipsoid_messages(self.types, e, R, com, self._stamp(stamp), self.frame_id)
        else:
            radii = axes = center = area = None
        self.last = result = CycleResult(stamp, now, e, prepared.base, prepared.contacts, radii, axes, center, area,
                                         R, origin)
        if messages and self.config.feasible_set == FeasibleSet.TORQUE:
            result.feasible = feasible_messages(self.types, result, self.config.marker_scale, radii.header.stamp,
                                                self.frame_id)
        return result

    def _output_placement(self, prepared: PreparedState) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """World-from-output rotation and the output frame's origin (None: the base's, at the
        origin) for the evaluated configuration."""
        state = self.model
        if state.output_frame is None:
            return prepared.base.rotation, None  # the rotation q was given (the identity for a fixed base)
        model, data = state.robot.model, state.frame_data
        pin.forwardKinematics(model, data, prepared.q)
        placement = pin.updateFramePlacement(model, data, state.output_frame)
        return placement.rotation.copy(), placement.translation.copy()

    def _stamp(self, stamp):
        """``stamp`` as this pipeline's message type (the bag decoder's stamps are plain objects)."""
        if stamp is not None and not isinstance(stamp, self.types.Time):
            return copy_stamp(self.types, stamp)
        return stamp

    # ------------------------------------------------------------------ markers and diagnostics
    def markers(self, now: float):
        """MarkerArray message of :meth:`marker_set` (None when it is None)."""
        markers = self.marker_set(now)
        return None if markers is None else marker_array(self.types, markers)

    def marker_set(self, now: float) -> Optional[MarkerSet]:
        """The markers of the last evaluation; DELETEs when it is missing or too old (once); None
        when there is nothing to send."""
        self._clock(now)
        last = self.last
        fresh = last is not None and 0.0 <= now - last.now <= self.config.joint_timeout
        if fresh:
            self._markers_shown = True
            lifetime = max(3.0 / self.config.marker_rate, 0.5)
            scale = self.config.marker_scale
            specs = ellipsoid_markers(last.ellipsoid, last.rotation, last.com, scale, lifetime)
            friction = self.fresh_friction(now)
            mesh = None  # the sets' meshes: less often than the rest
            if self.config.feasible_set != FeasibleSet.NONE and not 0.0 <= now - self._mesh_sent < MESH_PERIOD:
                mesh, self._mesh_sent = max(3.0 * MESH_PERIOD, lifetime), now
            if self.config.feasible_set == FeasibleSet.TORQUE:
                specs += feasible_markers(last.ellipsoid.feasible, last.rotation, last.com, scale, lifetime, mesh)
                self._feasible_shown = True
            elif self.config.feasible_set == FeasibleSet.FRICTION and friction is not None:
                specs += friction_markers(friction, scale, lifetime, mesh)
                self._feasible_shown = True
            elif self._feasible_shown:  # switched off at run time: withdraw them
                self._feasible_shown = False
                specs += delete_markers(FEASIBLE_NAMESPACES)
            return MarkerSet(specs, self._stamp(last.stamp), self.frame_id)
        if self._markers_shown:
            self._markers_shown = False
            namespaces = MARKER_NAMESPACES + (FEASIBLE_NAMESPACES if self._feasible_shown else ())
            self._feasible_shown = False
            return MarkerSet(delete_markers(namespaces), seconds_to_stamp(self.types, now),
                             self.frame_id)
        return None

    def diagnostics(self, now: float):
        """The DiagnosticArray for the window since its start; the window is reset once it spans
        at least :data:`MIN_DIAGNOSTICS_WINDOW`, and rates are those of the last window that long."""
        self._clock(now)
        types, w = self.types, self.window
        span = max(now - w.start, 1e-9) if w.start is not None else None
        if span is not None and span >= MIN_DIAGNOSTICS_WINDOW:
            self.rates = (w.joint_states / span, w.evaluations / span)
        found = statuses(self.snapshot(now))  # the status builders: diagnostics.py
        if span is None or span >= MIN_DIAGNOSTICS_WINDOW:
            w.reset(now)
        return diagnostic_array(types, seconds_to_stamp(types, now), found)

    def snapshot(self, now: float) -> PipelineSnapshot:
        """A frozen copy of what the diagnostics read, at ``now`` (s); it does not change the pipeline."""
        state, monitor = self.model, self.monitor
        robot = state.robot
        model = None if not state.loaded else \
            ModelSummary(robot.name, robot.nq, robot.nv, robot.num_actuated, state.frame_id, state.source)
        active = tuple(c.frame for c in monitor.active(now))
        contacts = tuple(ContactSourceState(frame, src.config.kind, src.config.source, src.state(now), frame in active,
                                            src.normal_force) for frame, src in monitor.sources.items())
        last = self.last
        return PipelineSnapshot(
            now, self.types, self.status_prefix, self.config, model, self.model_error, self.ignored_descriptions,
            self.window.counts(), dict(self.totals), self.rates,
            state.merger.age(now) if state.loaded else math.inf,
            state.merger.unknown_summary() if state.loaded else "",
            contacts, active, tuple(monitor.silent), tuple(monitor.stale(now)),
            None if last is None else LastCycle(last.now, last.ellipsoid, last.base, last.contacts),
            self.last_eval_now, self.last_error, self.clock_jumps, self.last_clock_jump,
            self.friction, self.fresh_friction(now), self.friction_error, self.friction_worker_state)

    # ------------------------------------------------------------------ the friction set (feasible_set friction)
    def friction_due(self, now: float) -> bool:
        """Whether the friction set of the cycle just evaluated is due (``feasible_rate``)."""
        if self.config.feasible_set != FeasibleSet.FRICTION:
            return False
        due = self.friction is None or now - self._friction_asked >= 1.0 / self.config.feasible_rate \
            or now < self._friction_asked
        return due

    def asked_friction(self, now: float) -> None:
        self._friction_asked = now

    def set_friction(self, numbers, result: CycleResult) -> None:
        """The friction set of ``result``'s cycle (computed elsewhere: the node's worker)."""
        numbers.stamp, numbers.now, numbers.rotation, numbers.com = result.stamp, result.now, result.rotation, result.com
        self.friction, self.friction_error = numbers, ""

    def fresh_friction(self, now: float):
        """The latest friction set, unless it is older than the evaluations may be (``joint_timeout``,
        or three of its periods)."""
        f = self.friction
        if f is None or now - f.now > max(self.config.joint_timeout, 3.0 / self.config.feasible_rate):
            return None
        return f

    def friction_messages(self, numbers):
        return friction_messages(self.types, numbers, self.config.marker_scale, self.frame_id)

    # ------------------------------------------------------------------ parameters
    def set_parameters(self, changes: dict) -> None:
        """Apply run-time parameter changes. :raises ParameterError/ComanipError: with the reason;
        nothing changes then."""
        config = self.config.with_dynamic(changes)
        model = self.model
        if model.loaded and {"weighting", "weights", "joint_weights"} & set(changes):
            model.analyzer.weighting = make_weighting(config, model.robot)
        if model.loaded and "feasible_set" in changes:
            check_feasible_set(config, model.robot)
        self.config = config


#: (balance_level, excerpt, make_frictions, make_weighting, read_urdf, resolve_urdf_path: from
#: .diagnostics and .model, still importable from here)
__all__ = ["BalancePipeline", "CycleResult", "PreparedState", "balance_level", "excerpt", "make_frictions",
           "make_weighting", "read_urdf", "resolve_urdf_path"]
