"""The diagnostics of a pipeline: its statuses, built from its state and its window's counters.

:meth:`~comanip_ros.pipeline.pipeline.BalancePipeline.diagnostics` (at ``diagnostics_rate``) is a
``DiagnosticArray`` of these statuses (:func:`statuses`), each named ``<status_prefix>: <task>`` (the
node's name, as ROS 2's diagnostic_updater names them): ``model``, ``joint_states``, ``contacts``,
``base orientation``, ``evaluation``, ``balance`` (the horizontal area and, with a feasible set, the
guaranteed horizontal acceleration, against their thresholds: :func:`balance_level`) and, for
``feasible_set: friction``, ``friction set``. They judge the counters of the :class:`Window` since
its start (rejections per input: :data:`REJECTION_INPUTS`) and the rates of the last window at least
:data:`MIN_DIAGNOSTICS_WINDOW` long; the pipeline counts, this module only reads.

The builders take the pipeline and read its state; none is on the per-cycle path.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import TYPE_CHECKING

from ..conversion.outputs import diagnostic_status

if TYPE_CHECKING:
    from .pipeline import BalancePipeline

#: s: the shortest window the diagnostics judge rates over, whatever their rate.
MIN_DIAGNOSTICS_WINDOW = 1.0
#: Which diagnostic status reports the rejections of each reason (the rest: joint_states).
REJECTION_INPUTS = {"contact": "contacts", "base": "base orientation", "description": "model",
                    "contact_unknown": "contacts"}
#: The reason of a joint_states sample not evaluated because a contact source was never heard from.
CONTACT_UNKNOWN = "contact_unknown"


class Window:
    """The counters since the window's start, which the pipeline counts every cycle and the
    diagnostics judge and reset (:meth:`~.pipeline.BalancePipeline.diagnostics`)."""

    def __init__(self):
        self.start = None
        self.joint_states = 0
        self.evaluations = 0
        self.rate_skipped = 0
        self.nonfinite = 0
        self.rejected: Counter = Counter()
        self.last_error: dict[str, str] = {}  # per input (REJECTION_INPUTS)
        self.clock_jump = ""  # a backward clock jump in this window
        self.eval_time_sum = 0.0
        self.eval_time_max = 0.0

    def reset(self, now: float) -> None:
        self.__init__()
        self.start = now

    def rejected_of(self, input_name: str) -> Counter:
        """The rejections counted under one input's diagnostic status."""
        return Counter({k: n for k, n in self.rejected.items() if REJECTION_INPUTS.get(k, "joint_states") == input_name})


def statuses(p: BalancePipeline, now: float) -> list:
    """The statuses of the pipeline at ``now``, in the order of the array."""
    hw = p.robot.name if p.robot is not None else ""
    found = [model_status(p, hw), joint_states_status(p, now, hw), contacts_status(p, now, hw),
             base_status(p, hw), evaluation_status(p, now, hw), balance_status(p, now, hw)]
    if p.config.feasible_set == "friction":
        found.append(friction_status(p, now, hw))
    return found


def status_name(p: BalancePipeline, task: str) -> str:
    return f"{p.status_prefix}: {task}"


def model_status(p: BalancePipeline, hw: str):
    types, w = p.types, p.window
    values = {}
    if p.ignored_descriptions:
        values["topic descriptions ignored"] = p.ignored_descriptions
    refused = w.rejected.get("description", 0)
    if p.robot is None:
        return diagnostic_status(types, "ERROR", status_name(p, "model"), p.model_error, hw, values)
    r = p.robot
    values.update({"nq": r.nq, "nv": r.nv, "actuated joints": r.num_actuated, "frame_id": p.frame_id,
                   "weighting": p.config.weighting})
    if refused:
        return diagnostic_status(types, "WARN", status_name(p, "model"),
                                 f"new description refused, keeping {r.name} from {p.model_source}: "
                                 f"{w.last_error.get('model', '')}", hw, values)
    return diagnostic_status(types, "ERROR" if p.model_error else "OK", status_name(p, "model"),
                             p.model_error or f"{r.name} from {p.model_source}", hw, values)


def joint_states_status(p: BalancePipeline, now: float, hw: str):
    cfg, w = p.config, p.window
    mine = w.rejected_of("joint_states")
    rejected = sum(mine.values())
    values = {"messages in window": w.joint_states, "rejected in window": rejected,
              "rejected total": sum(v for k, v in p.totals.items()
                                    if k.startswith("rejected_") and k[9:] not in REJECTION_INPUTS)}
    values.update({f"rejected ({k})": n for k, n in sorted(mine.items())})
    if p.rates is not None:
        values["rate (Hz)"] = p.rates[0]
    if p.robot is None:
        return diagnostic_status(p.types, "ERROR", status_name(p, "joint_states"), "no robot model", hw, values)
    age = p.merger.age(now)
    values["oldest joint age (s)"] = age
    unknown = p.merger.unknown_summary()
    if unknown:
        values["ignored joint names"] = unknown
    if age == math.inf:
        level, msg = "ERROR", "no position yet for every joint"
    elif age > cfg.joint_timeout:
        level, msg = "WARN", f"joint positions stale ({age:.2f} s)"
    elif rejected:
        level, msg = "WARN", f"{rejected} message(s) rejected: {w.last_error.get('joint_states', '')}"
    else:
        level, msg = "OK", "receiving"
    return diagnostic_status(p.types, level, status_name(p, "joint_states"), msg, hw, values)


def contacts_status(p: BalancePipeline, now: float, hw: str):
    cfg, w = p.config, p.window
    active = p.monitor.active(now)
    active_frames = {c.frame for c in active}
    values = {}
    for frame, s in p.monitor.sources.items():
        state = s.state(now)
        force = "" if math.isnan(s.normal_force) else f", normal force {s.normal_force:.1f} N"
        values[frame] = f"{s.config.kind}, {s.config.source}: {state}, " \
                        f"{'in contact' if frame in active_frames else 'no contact'}{force}"
    rejected = w.rejected.get("contact", 0)
    if rejected:
        values["rejected in window"] = rejected
    silent = p.monitor.silent
    unknown = w.rejected.get(CONTACT_UNKNOWN, 0)
    if silent or unknown:
        values["samples not evaluated in window (contact state unknown)"] = unknown
    stale = p.monitor.stale(now)  # and absent: the silent ones
    message = (f"no message yet from {', '.join(silent)}: contact state unknown, {unknown} joint_states "
               f"sample(s) not evaluated; " if silent else "") \
        + (f"stale or absent: {', '.join(stale)} ({cfg.stale_policy}); " if stale else "") \
        + (f"{rejected} message(s) rejected: {w.last_error.get('contacts', '')}; " if rejected else "") \
        + (f"in contact: {', '.join(c.frame for c in active) or 'none'}" if not silent else
           f"in contact (of those heard): {', '.join(c.frame for c in active) or 'none'}")
    return diagnostic_status(p.types, "WARN" if silent or stale or rejected else "OK", status_name(p, "contacts"),
                             message, hw, values)


def base_status(p: BalancePipeline, hw: str):
    cfg, w = p.config, p.window
    rejected = w.rejected.get("base", 0)
    values = {"rejected in window": rejected} if rejected else {}
    note = f"; {rejected} message(s) rejected: {w.last_error.get('base orientation', '')}" if rejected else ""
    base = p.last.base if p.last is not None else None
    if base is None:
        return diagnostic_status(p.types, "WARN" if rejected else "STALE", status_name(p, "base orientation"),
                                 "no evaluation yet" + note, hw, values)
    level = "WARN" if (base.source == "level" and cfg.base_orientation != "level") or rejected else "OK"
    values.update({"source": base.source, "quaternion xyzw": _q(base.quaternion)})
    return diagnostic_status(p.types, level, status_name(p, "base orientation"), f"{base.source}: {base.detail}{note}",
                             hw, values)


def evaluation_status(p: BalancePipeline, now: float, hw: str):
    cfg, w = p.config, p.window
    values = {"evaluations in window": w.evaluations, "skipped by max_rate": w.rate_skipped,
              "evaluations total": p.totals["evaluations"]}
    if w.evaluations:
        values["mean time (us)"] = 1e6 * w.eval_time_sum / w.evaluations
        values["max time (us)"] = 1e6 * w.eval_time_max
    if p.rates is not None:
        values["rate (Hz)"] = p.rates[1]
    if w.nonfinite:
        values["non-finite results in window"] = w.nonfinite
    if p.clock_jumps:
        values["clock jumps back"] = p.clock_jumps
        values["last clock jump"] = p.last_clock_jump
    # "No evaluation" is judged against the time since the last one, not the window's count,
    # so that fast diagnostics beside slow joint_states do not cry wolf.
    quiet = now - p.last_eval_now > max(cfg.joint_timeout, 1.0 / cfg.diagnostics_rate)
    if w.rejected.get("evaluation"):
        level, msg = "ERROR", p.last_error
    elif w.nonfinite:
        level, msg = "ERROR", f"{w.nonfinite} evaluation(s) gave non-finite values, not published"
    elif w.clock_jump:
        level, msg = "WARN", f"{w.clock_jump}: time-based state reset"
    elif quiet and w.evaluations == 0:
        level, msg = "WARN", "no evaluation in the last period"
    else:
        level, msg = "OK", f"{w.evaluations} evaluations"
    return diagnostic_status(p.types, level, status_name(p, "evaluation"), msg, hw, values)


def balance_status(p: BalancePipeline, now: float, hw: str):
    cfg, last = p.config, p.last
    if last is None or now - last.now > cfg.joint_timeout:
        return diagnostic_status(p.types, "STALE", status_name(p, "balance"), "no recent evaluation", hw, {})
    area = last.area
    level = balance_level(area, cfg.area_warn, cfg.area_error)
    e = last.ellipsoid
    message = f"horizontal area {area:.1f} (m/s^2)^2"
    values = {"horizontal area": area, "area_warn": cfg.area_warn, "area_error": cfg.area_error,
              "radii (m/s^2)": " ".join(f"{r:.2f}" for r in e.radii), "contacts": len(last.contacts)}
    if cfg.feasible_set == "friction":
        f = p.fresh_friction(now)
        if f is None:
            message += "; friction set: none yet" + (f" ({p.friction_error})" if p.friction_error else "")
        elif f.empty:
            level = "ERROR"
            message += f"; friction set EMPTY: no torque in the box keeps every contact ({f.most_violated} " \
                       f"the most violated)"
            values.update({"friction set empty": True, "most violated contact": f.most_violated})
        else:
            level = worst_level(level, balance_level(f.guaranteed_acceleration, cfg.guaranteed_acceleration_warn,
                                                     cfg.guaranteed_acceleration_error))
            message += f"; friction set: guaranteed horizontal acceleration {f.guaranteed_acceleration:.2f} m/s^2"
            values.update({"friction horizontal area": f.area,
                           "guaranteed acceleration (m/s^2)": f.guaranteed_acceleration,
                           "level cut area": f.level_cut_area,
                           "level cut guaranteed acceleration (m/s^2)": f.level_cut_guaranteed_acceleration,
                           "friction set empty": False, "LPs": f.lp_count,
                           "guaranteed_acceleration_warn": cfg.guaranteed_acceleration_warn,
                           "guaranteed_acceleration_error": cfg.guaranteed_acceleration_error})
    if cfg.feasible_set == "torque":
        z = e.feasible
        guaranteed = z.horizontal.guaranteed_acceleration
        level = worst_level(level, balance_level(guaranteed, cfg.guaranteed_acceleration_warn,
                                                 cfg.guaranteed_acceleration_error))
        message += f"; torque-limit set: guaranteed horizontal acceleration {guaranteed:.2f} m/s^2"
        values.update({"feasible horizontal area": z.horizontal.area, "guaranteed acceleration (m/s^2)": guaranteed,
                       "level cut area": z.level_cut.area,
                       "level cut guaranteed acceleration (m/s^2)": z.level_cut.guaranteed_acceleration,
                       "s_in": z.s_in, "s_out": z.s_out,
                       "guaranteed_acceleration_warn": cfg.guaranteed_acceleration_warn,
                       "guaranteed_acceleration_error": cfg.guaranteed_acceleration_error})
    return diagnostic_status(p.types, level, status_name(p, "balance"), message, hw, values)


def friction_status(p: BalancePipeline, now: float, hw: str):
    """Whether friction sets come (feasible_set friction): ERROR while none comes (the worker
    failed, an LP failed, or none for longer than
    :meth:`~.pipeline.BalancePipeline.fresh_friction` allows), WARN while
    the node's worker starts."""
    name, f, last = status_name(p, "friction set"), p.fresh_friction(now), p.last
    values = {"worker": p.friction_worker_state} if p.friction_worker_state else {}
    if p.friction is not None:
        values["age of the last set (s)"] = now - p.friction.now
    if last is None or now - last.now > p.config.joint_timeout:
        return diagnostic_status(p.types, "STALE", name, "no recent evaluation", hw, values)
    if p.friction_error:
        return diagnostic_status(p.types, "ERROR", name, p.friction_error, hw, values)
    if f is not None:
        what = f"empty ({f.most_violated} the most violated)" if f.empty else \
            f"guaranteed horizontal acceleration {f.guaranteed_acceleration:.2f} m/s^2"
        return diagnostic_status(p.types, "OK", name, f"receiving: {what}", hw, values)
    if p.friction_worker_state == "starting":
        return diagnostic_status(p.types, "WARN", name, "the friction worker is starting", hw, values)
    since = "none yet" if p.friction is None else f"the last one is {now - p.friction.now:.1f} s old"
    return diagnostic_status(p.types, "ERROR", name, f"no friction set: {since}", hw, values)


def balance_level(value: float, warn: float, error: float) -> str:
    """OK, WARN or ERROR for a balance measure (a horizontal area, a guaranteed acceleration)
    against the thresholds (0 disables one)."""
    if error and value < error:
        return "ERROR"
    if warn and value < warn:
        return "WARN"
    return "OK"


_LEVELS = ("OK", "WARN", "ERROR")


def worst_level(*levels: str) -> str:
    return max(levels, key=_LEVELS.index)


def _q(quat) -> str:
    return " ".join(f"{c:.4f}" for c in quat)


__all__ = ["CONTACT_UNKNOWN", "MIN_DIAGNOSTICS_WINDOW", "REJECTION_INPUTS", "Window", "balance_level", "statuses",
           "status_name", "worst_level"]
