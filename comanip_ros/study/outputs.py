"""A study's written outputs: the CSV table and the summary (best and worst case of each metric).

- ``study.csv``: one row per case, the table's columns but ``q`` (:func:`~comanip_ros.study.evaluate.table_fields`),
  numbers at 9 significant digits (``inf``, ``-inf``, ``nan`` as such), booleans ``true``/``false``.
- ``summary.txt``: what was studied, the warnings, the cases with a contact off the ground (they are left
  out of the ranking: their numbers assume a contact the posture does not make), the cases whose friction
  set is empty, and for every ranked metric its best and worst case: highest and lowest, but for ``s_in``
  and ``s_out`` (ratios of the ellipsoid's size to the exact set's), nearest to 1 and farthest from it.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Sequence, Union

import numpy as np

from ..exceptions import OutputError
from .cases import is_prismatic
from .evaluate import FRICTION_METRICS, METRICS, Metric, StudyResult, table_fields

#: File names in the output folder.
CSV_NAME, FIGURE_NAME, SUMMARY_NAME = "study.csv", "study.png", "summary.txt"

#: Values within this relative distance of the best (or worst) are ties.
TIE_RTOL = 1e-9
#: Metrics better the nearer to 1 (ratios of sizes) rather than the higher.
_NEARER_ONE = frozenset(m.name for m in METRICS + FRICTION_METRICS if m.nearer_one)


def csv_text(result: StudyResult) -> str:
    """The CSV of the table (no ``q``)."""
    fields = table_fields(result.spec)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(fields)
    for row in result.table:
        writer.writerow([_cell(row[name]) for name in fields])
    return buffer.getvalue()


def _cell(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return f"{x:.9g}"
    return str(value)


def ranked_metrics(result: StudyResult) -> list[Metric]:
    return [m for m in METRICS + (FRICTION_METRICS if result.spec.friction is not None else ()) if m.ranked]


def best_and_worst(result: StudyResult, metric: str) -> tuple[list[int], list[int]]:
    """Rows (indices into the table) where ``metric`` is best and worst, among the cases with every
    contact on the ground (all cases when none has); NaN values are left out. Ties are listed together.
    Best is highest, but for ``s_in`` and ``s_out`` (ratios of the ellipsoid's size to the exact set's):
    nearest 1, by ``|log s|`` (an ``s_out`` of 4.5 is an ellipsoid far too small, not a good one)."""
    table = result.table
    candidates = [i for i in range(len(table)) if not table["off_ground"][i]] or list(range(len(table)))
    values: Union[np.ndarray, Sequence[float]] = table[metric]  # the column, or the scores made of it below
    candidates = [i for i in candidates if not math.isnan(values[i])]
    if not candidates:
        return [], []
    if metric in _NEARER_ONE:
        values = [-abs(math.log(v)) if 0.0 < v < math.inf else -math.inf for v in values]
    top = max(values[i] for i in candidates)
    bottom = min(values[i] for i in candidates)
    return _near(values, candidates, top), _near(values, candidates, bottom)


def _near(values, rows: list, target: float) -> list[int]:
    if math.isinf(target):
        return [i for i in rows if values[i] == target]
    scale = max(abs(target), 1e-300)
    return [i for i in rows if abs(values[i] - target) <= TIE_RTOL * scale]


def summary_text(result: StudyResult) -> str:
    """The summary (see the module docstring), lines without trailing spaces."""
    spec, table, cases = result.spec, result.table, result.cases
    lines = [f"study '{spec.name}': {result.robot.name}, weighting {spec.weighting.name}, {len(cases)} cases"]
    for axis in spec.axes:
        lines.append(f"  {axis.where}: {_describe_axis(axis, spec, result.robot.base)}")
    default = ", ".join(f"{c.frame} ({c.kind})" for c in result.robot.contacts) or "none"
    if not any(a.kind == "contacts" for a in spec.axes):
        lines.append(f"  contacts: {default}")
    kinds = {c.kind for case in cases for c in case.contacts}
    lines.append("  friction set: " + ("off" if spec.friction is None else _describe_friction(spec.friction, kinds)))
    lines.append(f"evaluated in {result.seconds:.2f} s")
    for warning in result.warnings:
        lines.append(f"warning: {warning}")
    off = [c for c in cases if c.off_ground]
    if off:
        ranked = "not ranked" if len(off) < len(cases) else "every case has one, so all are ranked"
        lines.append(f"contact off the ground ({ranked}; tolerances {spec.ground_tolerance:g} m, "
                     f"{spec.tilt_tolerance:g} rad):")
        for c in off:
            lines.append(f"  {c.label}: {', '.join(c.off_ground)} (lift {c.lift:.4g} m, tilt {c.tilt:.4g} rad)")
    if spec.friction is not None:
        empty = [i for i in range(len(table)) if table["friction_empty"][i]]
        if empty:
            lines.append("friction set empty (no torque in the box keeps every contact):")
            for i in empty:
                lines.append(f"  {cases[i].label}: most violated contact {table['friction_most_violated'][i]}")
    lines.append("")
    lines.append("every metric below is better higher (the CoM can be accelerated more), but s_in and s_out, "
                 "better nearer 1 (the ellipsoid closer to the exact set)")
    if spec.weighting.name != "torque_limits":
        lines.append(f"(the ellipsoid is that of the weighting {spec.weighting.name}; s_in and s_out compare it with "
                     f"the torque-limit set)")
    rows = [("metric", "unit", "best (highest)", "worst (lowest)")]  # (s_in, s_out: nearest 1, farthest)
    for metric in ranked_metrics(result):
        best, worst = best_and_worst(result, metric.name)
        if not best:
            rows.append((metric.name, metric.unit, "no value", ""))
            continue
        values = table[metric.name]
        if values[best[0]] == values[worst[0]] or set(best) == set(worst):
            rows.append((metric.name, metric.unit, f"{_number(values[best[0]])} in every case", ""))
            continue
        rows.append((metric.name, metric.unit, _cases(values, best, cases), _cases(values, worst, cases)))
    widths = [max(len(r[k]) for r in rows) for k in range(3)]
    for r in rows:
        lines.append(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:<{widths[2]}}  {r[3]}".rstrip())
    return "\n".join(lines)


def _cases(values, rows: list, cases: list) -> str:
    label = f"{_number(values[rows[0]])} ({cases[rows[0]].label})"
    if len(rows) > 1:
        label += f" and {len(rows) - 1} more"
    return label


def _number(x: float) -> str:
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.4g}"


def _describe_axis(axis, spec, robot) -> str:
    values = axis.values
    if axis.numeric:
        span = f"{values[0]:g}" if len(values) == 1 else f"{values[0]:g} .. {values[-1]:g} ({len(values)} values)"
    else:
        span = ", ".join(values)
    if axis.kind == "joints":
        units = sorted({"m" if is_prismatic(robot.joint(n)) else spec.angles for n in axis.targets})
        group = ", ".join(f"{n}" if c == 1.0 else f"{c:g} x {n}" for n, c in axis.targets.items())
        return f"{axis.name} = {span} {' or '.join(units)}: {group}"
    if axis.kind == "torque_scale":
        joints = "every actuated joint" if axis.targets is None else ", ".join(axis.targets)
        return f"{axis.name} = {span}: effort limits of {joints} scaled"
    if axis.kind == "mass_scale":
        return f"{axis.name} = {span}: masses and inertias of {', '.join(axis.targets)} scaled"
    if axis.kind == "contacts":
        sets = "; ".join(f"{n}: {', '.join(c.frame for c in s) or 'none'}" for n, s in zip(values, axis.settings))
        return f"contact sets {sets}"
    return span


def _describe_friction(friction, kinds: set) -> str:
    f = friction.default
    parts = [f"mu {f.mu:g}", f"f_min {f.f_min:g} N"]
    if "point" in kinds:
        parts.append(f"point contacts: pyramids of {f.faces} faces, normal {f.normal_frame} {f.normal_axis}")
    if "surface" in kinds:
        parts.append(f"soles {2 * f.half_length:g} x {2 * f.half_width:g} m")
    text = ", ".join(parts)
    if friction.frames:
        text += f" (own values for {', '.join(friction.frames)})"
    return text


def write_outputs(result: StudyResult, out: Path, figure: bool = True) -> list[Path]:
    """Write ``study.csv``, ``summary.txt`` and (``figure``) ``study.png`` into the folder ``out`` (which
    must exist: :func:`comanip_ros.bag.analysis.prepare_output_dir` checks it first). Returns the paths.

    :raises OutputError: a file that cannot be written.
    """
    out = Path(out)
    written = []
    for name, text in ((CSV_NAME, csv_text(result)), (SUMMARY_NAME, summary_text(result) + "\n")):
        path = out / name
        try:
            path.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise OutputError(f"cannot write '{path}': {exc.strerror or exc}") from exc
        written.append(path)
    if figure:
        from .figure import draw_study

        written.append(draw_study(result, out / FIGURE_NAME))
    return written


__all__ = ["CSV_NAME", "FIGURE_NAME", "SUMMARY_NAME", "best_and_worst", "csv_text", "ranked_metrics", "summary_text",
           "write_outputs"]
