"""The ROS-free pipeline: message objects in, message objects out.

:class:`BalancePipeline` owns the robot model, the joint-state merger, the contact monitor and the
base estimator, evaluates the ellipsoid on every joint_states message (or at most at ``max_rate``)
and builds the output messages. The rclpy node and the bag tools only feed it messages with a time
(``now``, seconds: the node's clock, or the bag's log time) and publish or write what it returns.
Nothing it is fed can make it raise, except :meth:`set_robot_description` and
:meth:`set_parameters`, whose errors the caller reports while the pipeline keeps its old state.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..conversion.messages import (
    MessageTypes,
    copy_stamp,
    imu_values,
    odometry_values,
    seconds_to_stamp,
    wrench_force,
)
from ..conversion.outputs import (
    delete_markers,
    diagnostic_array,
    diagnostic_status,
    ellipsoid_markers,
    ellipsoid_messages,
)
from ..core import ManipulabilityAnalyzer, RobotModel, Weighting
from ..core.ellipsoid import Ellipsoid
from ..exceptions import ComanipError, ContactError, ModelError
from .base import BaseEstimator, BaseState
from .config import ParameterError, PipelineConfig
from .contacts import ContactMessageError, ContactMonitor
from .joints import JointStateError, JointStateMerger

LOG = logging.getLogger("comanip_ros")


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

    @property
    def area(self) -> float:
        return float(self.ellipsoid.horizontal_area)

    @property
    def com(self) -> np.ndarray:
        """The CoM in the output frame (base at the origin), m."""
        return self.rotation.T @ self.ellipsoid.com


@dataclass(eq=False, slots=True)
class PreparedState:
    """What an evaluation needs: ``q`` and ``v`` (the pipeline's buffers: copy to keep them),
    the active contacts and the base state."""

    q: np.ndarray
    v: np.ndarray
    contacts: tuple
    base: BaseState


class _Window:
    """Counters since the last diagnostics, and totals."""

    def __init__(self):
        self.start = None
        self.joint_states = 0
        self.evaluations = 0
        self.rate_skipped = 0
        self.rejected: Counter = Counter()
        self.eval_time_sum = 0.0
        self.eval_time_max = 0.0

    def reset(self, now: float) -> None:
        self.__init__()
        self.start = now


def resolve_urdf_path(path: str) -> Path:
    """A URDF path; ``package://example-robot-data/...`` and other ``package://`` URIs resolved."""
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


class BalancePipeline:
    """Joint states, contacts and base state in; ellipsoid messages, markers and diagnostics out."""

    def __init__(self, config: PipelineConfig, types: MessageTypes, robot: Optional[RobotModel] = None,
                 logger: logging.Logger = LOG):
        self.config = config
        self.types = types
        self.log = logger
        self.robot: Optional[RobotModel] = None
        self.urdf_text = ""  # the URDF the model was built from
        self.model_source = ""
        self.model_error = "no robot description yet"
        self.monitor = ContactMonitor(config.contacts, config.stale_policy)
        self.window = _Window()
        self.totals: Counter = Counter()
        self.last: Optional[CycleResult] = None
        self.last_error = ""
        self.last_reason = ""  # why the last on_joint_state / evaluate returned None
        self._last_eval_now = -math.inf
        self._markers_shown = False
        if robot is not None:
            self._build(robot, "given model")
        elif config.robot_description:
            self.set_robot_description(config.robot_description, "parameter robot_description")
        elif config.urdf_path:
            path = resolve_urdf_path(config.urdf_path)
            self.set_robot_description(path, f"urdf_path {path}")

    # ------------------------------------------------------------------ model
    def set_robot_description(self, urdf, source: str) -> None:
        """(Re)build the model from a URDF (XML string or path). On error, raise and keep the old one."""
        try:
            text = urdf if isinstance(urdf, str) and urdf.lstrip().startswith("<") else Path(urdf).read_text()
            robot = RobotModel.from_urdf(text, floating_base=self.config.floating_base,
                                         passive_joints=self.config.passive_joints,
                                         effort_limits=self.config.effort_limits)
            self._build(robot, source)
            self.urdf_text = text
        except OSError as exc:
            self.model_error = f"{source}: cannot read the URDF: {exc.strerror or exc}"
            raise ModelError(self.model_error) from exc
        except ComanipError as exc:
            self.model_error = f"{source}: {exc}"
            raise

    def _build(self, robot: RobotModel, source: str) -> None:
        for c in self.config.contacts:
            if not robot.has_frame(c.frame):
                raise ContactError(f"contact frame '{c.frame}' is not in the model")
        analyzer = ManipulabilityAnalyzer(robot, (), make_weighting(self.config, robot))
        merger = JointStateMerger(robot, self.config.joint_timeout)
        base = BaseEstimator(robot, self.config.base_orientation, self.config.base_timeout,
                             bool(self.config.odometry_topic), bool(self.config.imu_topic))
        # Everything built: switch over at once.
        self.robot, self.analyzer, self.merger, self.base = robot, analyzer, merger, base
        self.frame_id = self.config.frame_id or robot.root_link
        self._q = robot.neutral()
        self._v = np.zeros(robot.nv)
        self.model_source, self.model_error = source, ""
        self.last = None
        self.log.info("robot model '%s' from %s: nq=%d nv=%d, %d actuated joints", robot.name, source, robot.nq,
                      robot.nv, robot.num_actuated)

    # ------------------------------------------------------------------ inputs
    def _reject(self, reason: str, message: str) -> None:
        self.window.rejected[reason] += 1
        self.totals[f"rejected_{reason}"] += 1
        self.last_error = message
        self.last_reason = reason

    def on_joint_state(self, msg, now: float, messages: bool = True) -> Optional[CycleResult]:
        """Take a JointState; evaluate and return the cycle's outputs, or None (counted, with a
        reason in ``last_reason``). ``messages=False`` skips building the output messages."""
        if not self.take_joint_state(msg, now):
            return None
        return self.evaluate(msg.header.stamp, now, messages)

    def take_joint_state(self, msg, now: float) -> bool:
        """The input half of :meth:`on_joint_state`: count and merge the message. False (counted,
        with ``last_reason``) when it is rejected or ``max_rate`` skips the cycle; True when the
        cycle is to be evaluated (:meth:`evaluate`, or :meth:`prepare` then :meth:`finish`)."""
        self.window.joint_states += 1
        self.totals["joint_states"] += 1
        if self.robot is None:
            self._reject("no_model", self.model_error)
            return False
        try:
            self.merger.update(msg, now)
        except JointStateError as exc:
            self._reject(exc.reason, str(exc))
            return False
        if self.config.max_rate and now - self._last_eval_now < 1.0 / self.config.max_rate:
            self.window.rate_skipped += 1
            self.totals["rate_skipped"] += 1
            self.last_reason = "max_rate"
            return False
        return True

    def on_contact(self, frame: str, msg, now: float) -> None:
        """A Bool or WrenchStamped for the contact ``frame`` (its configured source type)."""
        source = self.monitor.sources.get(frame)
        kind = source.config.source if source is not None else ""
        value = wrench_force(msg) if kind == "wrench" else bool(msg.data) if kind == "bool" else None
        self.on_contact_value(frame, value, now)  # refuses an unconfigured frame

    def on_contact_value(self, frame: str, value, now: float) -> None:
        """What a contact message carries: the force (N, sensor frame) for a ``wrench`` source, the
        state for a ``bool`` source (the bag tools read these straight from the bytes)."""
        source = self.monitor.sources.get(frame)
        if source is None:
            self._reject("contact", f"message for unconfigured contact '{frame}'")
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
        if self.robot is not None and not self.base.on_odometry_values(orientation, twist, now):
            self._reject("base", "Odometry with a zero or non-finite orientation or twist")

    def on_imu(self, msg, now: float) -> None:
        self.on_imu_values(*imu_values(msg), now)

    def on_imu_values(self, orientation: tuple, angular_velocity: tuple, orientation_covariance0: float,
                      now: float) -> None:
        """See :meth:`BaseEstimator.on_imu_values`."""
        if self.robot is not None and not self.base.on_imu_values(orientation, angular_velocity,
                                                                  orientation_covariance0, now):
            self._reject("base", "Imu without a usable orientation")

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, stamp, now: float, messages: bool = True) -> Optional[CycleResult]:
        """Evaluate with the state in force at ``now``; ``stamp`` stamps the outputs."""
        prepared = self.prepare(now)
        return None if prepared is None else self.finish(prepared, stamp, now, messages)

    def prepare(self, now: float, contacts: Optional[tuple] = None) -> Optional[PreparedState]:
        """The evaluation's inputs at ``now`` (joint state, contacts, base), or None (rejected).
        :meth:`finish` evaluates them, now or later (the bag tools evaluate blocks of them).
        ``contacts``: the active contacts, when known (default: the monitor's at ``now``)."""
        if self.robot is None:
            self._reject("no_model", self.model_error)
            return None
        q, v = self._q, self._v
        try:
            self.merger.fill(q, v, now)
        except JointStateError as exc:
            self._reject(exc.reason, str(exc))
            return None
        if contacts is None:
            contacts = self.monitor.active(now)
        base = self.base.estimate(q, contacts, now)
        self._place_base(q, v, base)
        return PreparedState(q, v, contacts, base)

    def _place_base(self, q: np.ndarray, v: np.ndarray, base: BaseState) -> None:
        """The base part of ``q`` and ``v`` from the base state (nothing for a fixed base)."""
        if self.robot.floating_base:
            q[:7] = base.pose  # at the origin: the base position changes nothing in the ellipsoid
            v[:6] = 0.0 if base.twist is None else base.twist

    def prepare_rows(self, mapping, position: np.ndarray, velocity: np.ndarray, nows: list, contacts: list,
                     measurements: list) -> tuple[np.ndarray, np.ndarray, list]:
        """:meth:`take_joint_state` then :meth:`prepare` for many JointState messages of one
        stream read ahead (bag replay): rows of ``position`` and ``velocity``, finite, that each
        name every joint (``mapping`` from :meth:`JointStateMerger.complete_mapping`), each with
        the active contacts and :attr:`BaseEstimator.measurements` in force at its time ``nows[k]``.
        Returns ``(q, v, base states)``, one row each; the pipeline is then as after the last."""
        n = len(nows)
        self.window.joint_states += n
        self.totals["joint_states"] += n
        robot, base = self.robot, self.base
        q = np.empty((n, robot.nq))
        q[:] = self._q  # the base part is overwritten below (floating) or unused
        v = np.empty((n, robot.nv))
        self.merger.fill_rows(mapping, position, velocity, q, v)
        current, bases = base.measurements, []
        for k in range(n):
            base.set_measurements(measurements[k])
            state = base.estimate(q[k], contacts[k], nows[k])
            bases.append(state)
            self._place_base(q[k], v[k], state)
        base.set_measurements(current)
        self.merger.set_row(mapping, position[-1], velocity[-1], nows[-1])
        return q, v, bases

    def finish(self, prepared: PreparedState, stamp, now: float, messages: bool = True) -> Optional[CycleResult]:
        """Evaluate prepared inputs and build the outputs (``messages=False``: the core result only)."""
        start = time.perf_counter()
        try:
            e = self.analyzer.compute(prepared.q, prepared.v, contacts=prepared.contacts)
        except ComanipError as exc:
            self._reject("evaluation", str(exc))
            return None
        elapsed = time.perf_counter() - start
        w = self.window
        w.evaluations += 1
        w.eval_time_sum += elapsed
        w.eval_time_max = max(w.eval_time_max, elapsed)
        self.totals["evaluations"] += 1
        self._last_eval_now = now
        R = prepared.base.rotation  # the rotation q was given (the identity for a fixed base)
        if messages:
            radii, axes, center, area = ellipsoid_messages(self.types, e, R, R.T @ e.com, self._stamp(stamp), self.frame_id)
        else:
            radii = axes = center = area = None
        self.last = CycleResult(stamp, now, e, prepared.base, prepared.contacts, radii, axes, center, area, R)
        return self.last

    def _stamp(self, stamp):
        """``stamp`` as this pipeline's message type (the bag decoder's stamps are plain objects)."""
        if stamp is not None and not isinstance(stamp, self.types.Time):
            return copy_stamp(self.types, stamp)
        return stamp

    # ------------------------------------------------------------------ markers and diagnostics
    def markers(self, now: float):
        """MarkerArray of the last evaluation; DELETEs when it is missing or too old (once)."""
        last = self.last
        fresh = last is not None and now - last.now <= self.config.joint_timeout
        if fresh:
            self._markers_shown = True
            lifetime = max(3.0 / self.config.marker_rate, 0.5)
            return ellipsoid_markers(self.types, last.ellipsoid, last.rotation, last.com, self._stamp(last.stamp),
                                     self.frame_id, self.config.marker_scale, lifetime)
        if self._markers_shown:
            self._markers_shown = False
            return delete_markers(self.types, seconds_to_stamp(self.types, now), getattr(self, "frame_id", ""))
        return None

    def diagnostics(self, now: float):
        """The DiagnosticArray for the window since the last call (which it then resets)."""
        types, cfg, w = self.types, self.config, self.window
        span = max(now - w.start, 1e-9) if w.start is not None else None
        hw = self.robot.name if self.robot is not None else ""
        statuses = []
        # model
        if self.robot is None:
            statuses.append(diagnostic_status(types, "ERROR", "comanip: model", self.model_error, hw, {}))
        else:
            r = self.robot
            statuses.append(diagnostic_status(
                types, "ERROR" if self.model_error else "OK", "comanip: model",
                self.model_error or f"{r.name} from {self.model_source}", hw,
                {"nq": r.nq, "nv": r.nv, "actuated joints": r.num_actuated, "frame_id": self.frame_id,
                 "weighting": cfg.weighting}))
        # joint states
        rejected = sum(w.rejected.values())
        values = {"messages in window": w.joint_states, "rejected in window": rejected,
                  "rejected total": sum(v for k, v in self.totals.items() if k.startswith("rejected_"))}
        values.update({f"rejected ({k})": n for k, n in sorted(w.rejected.items())})
        if span:
            values["rate (Hz)"] = w.joint_states / span
        if self.robot is not None:
            age = self.merger.age(now)
            values["oldest joint age (s)"] = age
            if self.merger.warned_unknown:
                values["ignored joint names"] = ", ".join(sorted(self.merger.warned_unknown))
            if age == math.inf:
                level, msg = "ERROR", "no position yet for every joint"
            elif age > cfg.joint_timeout:
                level, msg = "WARN", f"joint positions stale ({age:.2f} s)"
            elif rejected:
                level, msg = "WARN", f"{rejected} message(s) rejected: {self.last_error}"
            else:
                level, msg = "OK", "receiving"
        else:
            level, msg = "ERROR", "no robot model"
        statuses.append(diagnostic_status(types, level, "comanip: joint_states", msg, hw, values))
        # contacts
        active = self.monitor.active(now)
        values = {}
        for frame, s in self.monitor.sources.items():
            state = s.state(now)
            force = "" if math.isnan(s.normal_force) else f", normal force {s.normal_force:.1f} N"
            values[frame] = f"{s.config.kind}, {s.config.source}: {state}, " \
                            f"{'in contact' if frame in {c.frame for c in active} else 'no contact'}{force}"
        stale = self.monitor.stale(now)
        statuses.append(diagnostic_status(
            types, "WARN" if stale else "OK", "comanip: contacts",
            (f"stale or absent: {', '.join(stale)} ({cfg.stale_policy}); " if stale else "")
            + f"in contact: {', '.join(c.frame for c in active) or 'none'}", hw, values))
        # base orientation
        base = self.last.base if self.last is not None else None
        if base is None:
            statuses.append(diagnostic_status(types, "STALE", "comanip: base orientation", "no evaluation yet", hw, {}))
        else:
            level = "WARN" if base.source == "level" and cfg.base_orientation != "level" else "OK"
            statuses.append(diagnostic_status(types, level, "comanip: base orientation",
                                              f"{base.source}: {base.detail}", hw,
                                              {"source": base.source, "quaternion xyzw": _q(base.quaternion)}))
        # evaluation
        values = {"evaluations in window": w.evaluations, "skipped by max_rate": w.rate_skipped,
                  "evaluations total": self.totals["evaluations"]}
        if w.evaluations:
            values["mean time (us)"] = 1e6 * w.eval_time_sum / w.evaluations
            values["max time (us)"] = 1e6 * w.eval_time_max
        if span:
            values["rate (Hz)"] = w.evaluations / span
        if w.rejected.get("evaluation"):
            level, msg = "ERROR", self.last_error
        elif w.evaluations == 0:
            level, msg = "WARN", "no evaluation in the last period"
        else:
            level, msg = "OK", f"{w.evaluations} evaluations"
        statuses.append(diagnostic_status(types, level, "comanip: evaluation", msg, hw, values))
        # balance
        statuses.append(self._balance_status(now, hw))
        w.reset(now)
        return diagnostic_array(types, seconds_to_stamp(types, now), statuses)

    def _balance_status(self, now: float, hw: str):
        cfg, last = self.config, self.last
        if last is None or now - last.now > cfg.joint_timeout:
            return diagnostic_status(self.types, "STALE", "comanip: balance", "no recent evaluation", hw, {})
        area = last.area
        level = balance_level(area, cfg.area_warn, cfg.area_error)
        e = last.ellipsoid
        return diagnostic_status(
            self.types, level, "comanip: balance", f"horizontal area {area:.1f} (m/s^2)^2", hw,
            {"horizontal area": area, "area_warn": cfg.area_warn, "area_error": cfg.area_error,
             "radii (m/s^2)": " ".join(f"{r:.2f}" for r in e.radii), "contacts": len(last.contacts)})

    # ------------------------------------------------------------------ parameters
    def set_parameters(self, changes: dict) -> None:
        """Apply run-time parameter changes. :raises ParameterError/ComanipError: with the reason;
        nothing changes then."""
        config = self.config.with_dynamic(changes)
        if self.robot is not None and {"weighting", "weights", "joint_weights"} & set(changes):
            self.analyzer.weighting = make_weighting(config, self.robot)
        self.config = config


def balance_level(area: float, warn: float, error: float) -> str:
    """OK, WARN or ERROR for a horizontal area against the thresholds (0 disables one)."""
    if error and area < error:
        return "ERROR"
    if warn and area < warn:
        return "WARN"
    return "OK"


def _q(quat) -> str:
    return " ".join(f"{c:.4f}" for c in quat)


__all__ = ["BalancePipeline", "CycleResult", "PreparedState", "balance_level", "make_weighting", "resolve_urdf_path"]
