"""The ROS-free pipeline: message objects in, message objects out.

:class:`BalancePipeline` composes the parts of a cycle and is the one entry of the node and the bag
tools: the model state (:mod:`.model_state`, built by :mod:`.model`), the inputs (:mod:`.inputs`:
joint states, contacts, base), the evaluation (:mod:`.evaluation`), the markers' schedule
(:mod:`.markers`), the counters (:mod:`.window`) and the diagnostics (:mod:`.diagnostics`, which
judge a :class:`~.snapshot.PipelineSnapshot` of the pipeline's state). It evaluates the ellipsoid on
every joint_states message (or at most at ``max_rate``) and owns what the parts share: the clock,
the last result and the latest friction set. The shells only feed it messages with a time (``now``,
seconds: the node's clock, or the bag's log time) and publish or write what it returns. Nothing it
is fed can make it raise, except :meth:`set_robot_description` and :meth:`set_parameters`, whose
errors the caller reports while the pipeline keeps its old state.

Time (``now``) only goes forward. When it jumps back by more than :data:`CLOCK_JUMP_TOLERANCE`
(``ros2 bag play --loop``, a restarted simulator, a stepped system clock) every time-based state is
reset (joint, contact and base ages, the ``max_rate`` limiter, the markers) and the jump is reported.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from typing import Optional, Union

import numpy as np

from ..conversion.messages import MessageTypes, imu_values, odometry_values, seconds_to_stamp, wrench_force
from ..conversion.outputs import MarkerSet, diagnostic_array, friction_messages, marker_array
from ..core import RobotModel
from ..core.feasible_set import FeasibleSet
from ..exceptions import ComanipError, ModelError
from ..feasible.evaluation import ManipulabilityAnalyzer
from .base import BaseEstimator
from .config import PipelineConfig
from .contacts import ContactMonitor
from .diagnostics import MIN_DIAGNOSTICS_WINDOW, balance_level, statuses
from .evaluation import CycleEvaluator, CycleResult
from .inputs import Inputs, PreparedState
from .joints import JointStateMerger
from .markers import MESH_PERIOD, MarkerSchedule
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
from .window import Tally, Window

LOG = logging.getLogger(__name__)

#: s: ``now`` going back by more than this is a clock jump (smaller steps are the jitter of the
#: threads and clocks that give the times).
CLOCK_JUMP_TOLERANCE = 0.1


class BalancePipeline:
    """Joint states, contacts and base state in; ellipsoid messages, markers and diagnostics out."""

    def __init__(self, config: PipelineConfig, types: MessageTypes, robot: Optional[RobotModel] = None,
                 logger: logging.Logger = LOG):
        self.types = types
        self.log = logger
        self.tally = Tally()
        self.inputs = Inputs(config, self.tally)
        self.evaluator = CycleEvaluator(config, types, self.tally)
        self.marker_schedule = MarkerSchedule()
        self._config = config
        self.last: Optional[CycleResult] = None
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
        self._friction_asked = -math.inf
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

    # ------------------------------------------------------------------ the parts' shared state
    @property
    def config(self) -> PipelineConfig:
        """The parameters in force (replaced whole by :meth:`set_parameters`, and handed to the parts)."""
        return self._config

    @property
    def model(self) -> Union[NoModel, LoadedModel]:
        """The model state: :class:`~.model_state.NoModel` or :class:`~.model_state.LoadedModel`."""
        return self.inputs.model

    @property
    def model_error(self) -> str:
        """Why there is no model, or why the last description was refused ('' once one is installed)."""
        return self.inputs.model_error

    @model_error.setter
    def model_error(self, error: str) -> None:
        self.inputs.model_error = error

    @property
    def monitor(self) -> ContactMonitor:
        """The contacts' states (the inputs')."""
        return self.inputs.monitor

    @property
    def window(self) -> Window:
        """The diagnostics window's counters."""
        return self.tally.window

    @property
    def totals(self) -> Counter:
        """The counts since the start (:class:`~.window.Tally`)."""
        return self.tally.totals

    @property
    def last_error(self) -> str:
        return self.tally.last_error

    @property
    def last_reason(self) -> str:
        """Why the last sample was not evaluated (a rejection's reason, or ``max_rate``)."""
        return self.tally.last_reason

    # ------------------------------------------------------------------ model
    @property
    def robot(self) -> Optional[RobotModel]:
        """The robot model in use (None: none yet; :attr:`model` says more)."""
        return self.model.robot

    def _loaded(self) -> LoadedModel:
        """The loaded model. :raises ModelError: there is none yet (:attr:`model_error` says why)."""
        model = self.model
        if not isinstance(model, LoadedModel):
            raise ModelError(f"no robot model yet: {self.model_error}")
        return model

    @property
    def analyzer(self) -> ManipulabilityAnalyzer:
        """The model's analyzer (a loaded model only: :meth:`_loaded`)."""
        return self._loaded().analyzer

    @property
    def merger(self) -> JointStateMerger:
        """The model's :class:`~.joints.JointStateMerger` (a loaded model only)."""
        return self._loaded().merger

    @property
    def base(self) -> BaseEstimator:
        """The model's :class:`~.base.BaseEstimator` (a loaded model only)."""
        return self._loaded().base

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
        self.inputs.model = self.evaluator.model = LoadedModel(model)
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
        self.inputs.reset_time(now)
        self.friction = None
        if self.last is not None:
            self.last = None
            self.marker_schedule.withdraw()
        self.window.reset(now)
        self.window.clock_jump = why

    # ------------------------------------------------------------------ inputs (the inputs' part)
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
        if not self.inputs.take_joint_state(msg, now):
            return False
        if self._config.max_rate and now - self.last_eval_now < 1.0 / self._config.max_rate:
            self.tally.rate_skipped()
            return False
        return True

    def reject_input(self, reason: str, message: str) -> None:
        """Count a message the caller could not even decode (``reason``: ``undecodable`` for
        joint_states, ``contact``, ``base`` or ``description`` for the others)."""
        self.inputs.reject_input(reason, message)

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
        self.inputs.on_contact_value(frame, value, now)

    def on_odometry(self, msg, now: float) -> None:
        self.on_odometry_values(*odometry_values(msg), now)

    def on_odometry_values(self, orientation: tuple, twist: tuple, now: float) -> None:
        """See :meth:`BaseEstimator.on_odometry_values`."""
        self._clock(now)
        self.inputs.on_odometry_values(orientation, twist, now)

    def on_imu(self, msg, now: float) -> None:
        self.on_imu_values(*imu_values(msg), now)

    def on_imu_values(self, orientation: tuple, angular_velocity: tuple, orientation_covariance0: float,
                      now: float) -> None:
        """See :meth:`BaseEstimator.on_imu_values`."""
        self._clock(now)
        self.inputs.on_imu_values(orientation, angular_velocity, orientation_covariance0, now)

    # ------------------------------------------------------------------ evaluation (the evaluator's part)
    def evaluate(self, stamp, now: float, messages: bool = True) -> Optional[CycleResult]:
        """Evaluate with the state in force at ``now``; ``stamp`` stamps the outputs."""
        prepared = self.inputs.prepare(now)
        return None if prepared is None else self.finish(prepared, stamp, now, messages)

    def prepare(self, now: float, contacts: Optional[tuple] = None) -> Optional[PreparedState]:
        """The evaluation's inputs at ``now``, or None (rejected): :meth:`.inputs.Inputs.prepare`.
        :meth:`finish` evaluates them, now or later (the bag tools evaluate blocks of them)."""
        return self.inputs.prepare(now, contacts)

    def prepare_rows(self, mapping, position: np.ndarray, velocity: np.ndarray, nows: list, contacts: list,
                     measurements: list) -> tuple[np.ndarray, np.ndarray, list]:
        """:meth:`take_joint_state` then :meth:`prepare` for many JointState messages of one stream read
        ahead (bag replay): :meth:`.inputs.Inputs.prepare_rows`. Their times were seen by
        :meth:`notice_time` when they were read."""
        return self.inputs.prepare_rows(mapping, position, velocity, nows, contacts, measurements)

    def finish(self, prepared: PreparedState, stamp, now: float, messages: bool = True) -> Optional[CycleResult]:
        """Evaluate prepared inputs and build the outputs (``messages=False``: the core result only):
        :meth:`.evaluation.CycleEvaluator.evaluate`; the result becomes the last."""
        result = self.evaluator.evaluate(prepared, stamp, now, messages)
        if result is not None:
            self.last = result
            self.last_eval_now = now
        return result

    # ------------------------------------------------------------------ markers and diagnostics
    def markers(self, now: float):
        """MarkerArray message of :meth:`marker_set` (None when it is None)."""
        markers = self.marker_set(now)
        return None if markers is None else marker_array(self.types, markers)

    def marker_set(self, now: float) -> Optional[MarkerSet]:
        """The markers of the last evaluation; DELETEs when it is missing or too old (once); None
        when there is nothing to send (:class:`~.markers.MarkerSchedule`)."""
        self._clock(now)
        return self.marker_schedule.marker_set(self.last, self.fresh_friction(now), self._config, self.types,
                                               self.frame_id, now)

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
        loaded = state if isinstance(state, LoadedModel) else None
        model = None if loaded is None else ModelSummary(loaded.robot.name, loaded.robot.nq, loaded.robot.nv,
                                                         loaded.robot.num_actuated, state.frame_id, state.source)
        active = tuple(c.frame for c in monitor.active(now))
        contacts = tuple(ContactSourceState(frame, src.config.kind, src.config.source, src.state(now), frame in active,
                                            src.normal_force) for frame, src in monitor.sources.items())
        last = self.last
        return PipelineSnapshot(
            now, self.types, self.status_prefix, self.config, model, self.model_error, self.ignored_descriptions,
            self.window.counts(), dict(self.totals), self.rates,
            loaded.merger.age(now) if loaded is not None else math.inf,
            loaded.merger.unknown_summary() if loaded is not None else "",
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
        numbers.belongs_to(result)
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
        if isinstance(model, LoadedModel) and {"weighting", "weights", "joint_weights"} & set(changes):
            model.analyzer.weighting = make_weighting(config, model.robot)
        if isinstance(model, LoadedModel) and "feasible_set" in changes:
            check_feasible_set(config, model.robot)
        self._config = self.inputs.config = self.evaluator.config = config


#: (balance_level, excerpt, make_frictions, make_weighting, read_urdf, resolve_urdf_path, CycleResult,
#: PreparedState, MESH_PERIOD: from the parts, still importable from here)
__all__ = ["BalancePipeline", "CLOCK_JUMP_TOLERANCE", "CycleResult", "MESH_PERIOD", "PreparedState", "balance_level",
           "excerpt", "make_frictions", "make_weighting", "read_urdf", "resolve_urdf_path"]
