"""The diagnostics of a pipeline: its statuses, judged from a :class:`~.snapshot.PipelineSnapshot`.

:meth:`~comanip_ros.pipeline.pipeline.BalancePipeline.diagnostics` (at ``diagnostics_rate``) is a
``DiagnosticArray`` of these statuses (:func:`statuses`), each named ``<status_prefix>: <task>`` (the
node's name, as ROS 2's diagnostic_updater names them): ``model``, ``joint_states``, ``contacts``,
``base orientation``, ``evaluation``, ``balance`` (the horizontal area and, with a feasible set, the
guaranteed horizontal acceleration, against their thresholds: :func:`balance_level`) and, for
``feasible_set: friction``, ``friction set``. They judge the counters of the window since
its start (rejections per input: :data:`REJECTION_INPUTS`) and the rates of the last window at least
:data:`MIN_DIAGNOSTICS_WINDOW` long; the pipeline counts, this module only judges.

The builders take a frozen snapshot (made by ``BalancePipeline.snapshot``) and read no pipeline;
none is on the per-cycle path.
"""

from __future__ import annotations

import math
from typing import Mapping

from ..conversion.outputs import diagnostic_status
from ..conversion.values import cycle_values
from ..core.feasible_set import FeasibleSet
from .snapshot import PipelineSnapshot
from .window import CONTACT_UNKNOWN, REJECTION_INPUTS, Window, WindowCounts

#: s: the shortest window the diagnostics judge rates over, whatever their rate.
MIN_DIAGNOSTICS_WINDOW = 1.0


def statuses(s: PipelineSnapshot) -> list:
    """The statuses of the snapshot (at its time ``s.now``), in the order of the array."""
    hw = s.model.name if s.model is not None else ""
    found = [model_status(s, hw), joint_states_status(s, hw), contacts_status(s, hw), base_status(s, hw),
             evaluation_status(s, hw), balance_status(s, hw)]
    if s.config.feasible_set == FeasibleSet.FRICTION:
        found.append(friction_status(s, hw))
    return found


def status_name(s: PipelineSnapshot, task: str) -> str:
    return f"{s.prefix}: {task}"


def model_status(s: PipelineSnapshot, hw: str):
    types, w = s.types, s.window
    values: dict[str, object] = {}
    if s.ignored_descriptions:
        values["topic descriptions ignored"] = s.ignored_descriptions
    refused = w.rejected.get("description", 0)
    if s.model is None:
        return diagnostic_status(types, "ERROR", status_name(s, "model"), s.model_error, hw, values)
    m = s.model
    values.update({"nq": m.nq, "nv": m.nv, "actuated joints": m.num_actuated, "frame_id": m.frame_id,
                   "weighting": s.config.weighting})
    if refused:
        return diagnostic_status(types, "WARN", status_name(s, "model"),
                                 f"new description refused, keeping {m.name} from {m.source}: "
                                 f"{w.last_error.get('model', '')}", hw, values)
    return diagnostic_status(types, "ERROR" if s.model_error else "OK", status_name(s, "model"),
                             s.model_error or f"{m.name} from {m.source}", hw, values)


def joint_states_status(s: PipelineSnapshot, hw: str):
    cfg, w = s.config, s.window
    mine = w.rejected_of("joint_states")
    rejected = sum(mine.values())
    values: dict[str, object] = {"messages in window": w.joint_states, "rejected in window": rejected,
              "rejected total": sum(v for k, v in s.totals.items()
                                    if k.startswith("rejected_") and k[9:] not in REJECTION_INPUTS)}
    values.update({f"rejected ({k})": n for k, n in sorted(mine.items())})
    if s.rates is not None:
        values["rate (Hz)"] = s.rates[0]
    if s.model is None:
        return diagnostic_status(s.types, "ERROR", status_name(s, "joint_states"), "no robot model", hw, values)
    age = s.joint_age
    values["oldest joint age (s)"] = age
    if s.unknown_joints:
        values["ignored joint names"] = s.unknown_joints
    if age == math.inf:
        level, msg = "ERROR", "no position yet for every joint"
    elif age > cfg.joint_timeout:
        level, msg = "WARN", f"joint positions stale ({age:.2f} s)"
    elif rejected:
        level, msg = "WARN", f"{rejected} message(s) rejected: {w.last_error.get('joint_states', '')}"
    else:
        level, msg = "OK", "receiving"
    return diagnostic_status(s.types, level, status_name(s, "joint_states"), msg, hw, values)


def contacts_status(s: PipelineSnapshot, hw: str):
    cfg, w = s.config, s.window
    active = s.active_contacts
    values: dict[str, object] = {}
    for c in s.contacts:
        force = "" if math.isnan(c.normal_force) else f", normal force {c.normal_force:.1f} N"
        values[c.frame] = f"{c.kind}, {c.source}: {c.state}, {'in contact' if c.in_force else 'no contact'}{force}"
    rejected = w.rejected.get("contact", 0)
    if rejected:
        values["rejected in window"] = rejected
    silent = s.silent
    unknown = w.rejected.get(CONTACT_UNKNOWN, 0)
    if silent or unknown:
        values["samples not evaluated in window (contact state unknown)"] = unknown
    stale = s.stale  # and absent: the silent ones
    message = (f"no message yet from {', '.join(silent)}: contact state unknown, {unknown} joint_states "
               f"sample(s) not evaluated; " if silent else "") \
        + (f"stale or absent: {', '.join(stale)} ({cfg.stale_policy}); " if stale else "") \
        + (f"{rejected} message(s) rejected: {w.last_error.get('contacts', '')}; " if rejected else "") \
        + (f"in contact: {', '.join(active) or 'none'}" if not silent else
           f"in contact (of those heard): {', '.join(active) or 'none'}")
    return diagnostic_status(s.types, "WARN" if silent or stale or rejected else "OK", status_name(s, "contacts"),
                             message, hw, values)


def base_status(s: PipelineSnapshot, hw: str):
    cfg, w = s.config, s.window
    rejected = w.rejected.get("base", 0)
    values: dict[str, object] = {"rejected in window": rejected} if rejected else {}
    note = f"; {rejected} message(s) rejected: {w.last_error.get('base orientation', '')}" if rejected else ""
    base = s.last.base if s.last is not None else None
    if base is None:
        return diagnostic_status(s.types, "WARN" if rejected else "STALE", status_name(s, "base orientation"),
                                 "no evaluation yet" + note, hw, values)
    level = "WARN" if (base.source == "level" and cfg.base_orientation != "level") or rejected else "OK"
    values.update({"source": base.source, "quaternion xyzw": _q(base.quaternion)})
    return diagnostic_status(s.types, level, status_name(s, "base orientation"), f"{base.source}: {base.detail}{note}",
                             hw, values)


def evaluation_status(s: PipelineSnapshot, hw: str):
    cfg, w, now = s.config, s.window, s.now
    values: dict[str, object] = {"evaluations in window": w.evaluations, "skipped by max_rate": w.rate_skipped,
              "evaluations total": s.totals.get("evaluations", 0)}
    if w.evaluations:
        values["mean time (us)"] = 1e6 * w.eval_time_sum / w.evaluations
        values["max time (us)"] = 1e6 * w.eval_time_max
    if s.rates is not None:
        values["rate (Hz)"] = s.rates[1]
    if w.nonfinite:
        values["non-finite results in window"] = w.nonfinite
    if s.clock_jumps:
        values["clock jumps back"] = s.clock_jumps
        values["last clock jump"] = s.last_clock_jump
    # "No evaluation" is judged against the time since the last one, not the window's count,
    # so that fast diagnostics beside slow joint_states do not cry wolf.
    quiet = now - s.last_eval_now > max(cfg.joint_timeout, 1.0 / cfg.diagnostics_rate)
    if w.rejected.get("evaluation"):
        level, msg = "ERROR", s.last_error
    elif w.nonfinite:
        level, msg = "ERROR", f"{w.nonfinite} evaluation(s) gave non-finite values, not published"
    elif w.clock_jump:
        level, msg = "WARN", f"{w.clock_jump}: time-based state reset"
    elif quiet and w.evaluations == 0:
        level, msg = "WARN", "no evaluation in the last period"
    else:
        level, msg = "OK", f"{w.evaluations} evaluations"
    return diagnostic_status(s.types, level, status_name(s, "evaluation"), msg, hw, values)


#: The balance status' keys of an empty friction set, of a non-empty one and of the torque-limit set: the
#: record's names (core/metrics.py), in its order.
_EMPTY_KEYS = ("friction_empty", "friction_most_violated")
_FRICTION_KEYS = ("friction_horizontal_area", "friction_guaranteed_acceleration", "friction_level_cut_area",
                  "friction_level_cut_guaranteed_acceleration", "friction_empty", "friction_lp_count")
_TORQUE_KEYS = ("torque_horizontal_area", "torque_guaranteed_acceleration", "torque_level_cut_area",
                "torque_level_cut_guaranteed_acceleration", "s_in", "s_out")


def balance_status(s: PipelineSnapshot, hw: str):
    cfg, last, now = s.config, s.last, s.now
    if last is None or now - last.now > cfg.joint_timeout:
        return diagnostic_status(s.types, "STALE", status_name(s, "balance"), "no recent evaluation", hw, {})
    f = s.fresh_friction if cfg.feasible_set == FeasibleSet.FRICTION else None
    n = cycle_values(last.ellipsoid, cfg.feasible_set, friction=f, contacts=last.contacts)
    level = cycle_level(cfg, n, cfg.feasible_set)
    area = n["horizontal_area"]
    message = f"horizontal area {area:.1f} (m/s^2)^2"
    values: dict[str, object] = {"horizontal_area": area, "area_warn": cfg.area_warn, "area_error": cfg.area_error,
              "radii": " ".join(f"{r:.2f}" for r in n["radii"]), "contact_count": n["contact_count"]}
    thresholds = {"guaranteed_acceleration_warn": cfg.guaranteed_acceleration_warn,
                  "guaranteed_acceleration_error": cfg.guaranteed_acceleration_error}
    if cfg.feasible_set == FeasibleSet.FRICTION:
        if f is None:
            message += "; friction set: none yet" + (f" ({s.friction_error})" if s.friction_error else "")
        elif f.empty:
            message += f"; friction set EMPTY: no torque in the box keeps every contact ({f.most_violated} " \
                       f"the most violated)"
            values.update({key: n[key] for key in _EMPTY_KEYS})
        else:
            guaranteed = n["friction_guaranteed_acceleration"]
            message += f"; friction set: guaranteed horizontal acceleration {guaranteed:.2f} m/s^2"
            values.update({key: n[key] for key in _FRICTION_KEYS})
            values.update(thresholds)
    if cfg.feasible_set == FeasibleSet.TORQUE:
        guaranteed = n["torque_guaranteed_acceleration"]
        message += f"; torque-limit set: guaranteed horizontal acceleration {guaranteed:.2f} m/s^2"
        values.update({key: n[key] for key in _TORQUE_KEYS})
        values.update(thresholds)
    return diagnostic_status(s.types, level, status_name(s, "balance"), message, hw, values)


def cycle_level(config, values: Mapping, feasible_set) -> str:
    """The balance level (OK, WARN or ERROR) of one cycle's numbers (``values``: :func:`cycle_values`' keys):
    the horizontal area against ``area_warn`` / ``area_error`` and, with ``feasible_set`` torque or friction,
    the set's guaranteed acceleration against ``guaranteed_acceleration_warn`` / ``_error``; ERROR for an
    empty friction set. A friction set not in ``values`` (none yet) leaves the area's level. The balance
    status and the stamped metrics message both read it."""
    level = balance_level(values["horizontal_area"], config.area_warn, config.area_error)
    if feasible_set == FeasibleSet.FRICTION and "friction_empty" in values:
        if values["friction_empty"]:
            return "ERROR"
        guaranteed = values["friction_guaranteed_acceleration"]
    elif feasible_set == FeasibleSet.TORQUE:
        guaranteed = values["torque_guaranteed_acceleration"]
    else:
        return level
    return worst_level(level, balance_level(guaranteed, config.guaranteed_acceleration_warn,
                                            config.guaranteed_acceleration_error))


def friction_status(s: PipelineSnapshot, hw: str):
    """Whether friction sets come (feasible_set friction): ERROR while none comes (the worker
    failed, an LP failed, or none for longer than
    :meth:`~.pipeline.BalancePipeline.fresh_friction` allows), WARN while
    the node's worker starts."""
    name, f, last, now = status_name(s, "friction set"), s.fresh_friction, s.last, s.now
    values: dict[str, object] = {"worker": s.friction_worker_state} if s.friction_worker_state else {}
    if s.friction is not None:
        values["age of the last set (s)"] = now - s.friction.now
    if last is None or now - last.now > s.config.joint_timeout:
        return diagnostic_status(s.types, "STALE", name, "no recent evaluation", hw, values)
    if s.friction_error:
        return diagnostic_status(s.types, "ERROR", name, s.friction_error, hw, values)
    if f is not None:
        what = f"empty ({f.most_violated} the most violated)" if f.empty else \
            f"guaranteed horizontal acceleration {f.guaranteed_acceleration:.2f} m/s^2"
        return diagnostic_status(s.types, "OK", name, f"receiving: {what}", hw, values)
    if s.friction_worker_state == "starting":
        return diagnostic_status(s.types, "WARN", name, "the friction worker is starting", hw, values)
    since = "none yet" if s.friction is None else f"the last one is {now - s.friction.now:.1f} s old"
    return diagnostic_status(s.types, "ERROR", name, f"no friction set: {since}", hw, values)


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


#: (CONTACT_UNKNOWN, REJECTION_INPUTS, Window, WindowCounts: from .window, still importable from here)
__all__ = ["CONTACT_UNKNOWN", "MIN_DIAGNOSTICS_WINDOW", "REJECTION_INPUTS", "Window", "WindowCounts", "balance_level",
           "cycle_level", "statuses", "status_name", "worst_level"]
