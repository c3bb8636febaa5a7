"""The fleet's records and summary (``comanip analyze`` of many bags, fleet.py): a bag's outcome
(:class:`BagOutcome`, analysed or failed, which the fleet makes), its row and its worst moments, made
from its analysis' summary and rows where the bag was analysed, and the fleet's files
written from them (``fleet.csv`` / ``.parquet``, ``worst.csv`` / ``.parquet``, ``fleet.png``,
``fleet.txt``) with the tables' writers (tables.py) and the per-sample CSV's text (columns.py).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..core.feasible_set import FeasibleSet
from ..core.metrics import csv_metrics
from ..exceptions import OutputError
from .columns import set_numbers, stamp_text
from .summary import AnalysisSummary
from .tables import record_columns, write_records

LOG = logging.getLogger(__name__)

#: The fleet's own files in the output folder (with the table format's suffix where it has one).
FLEET_TABLES = ("fleet", "worst")
FLEET_FILES = ("fleet.png", "fleet.txt")
#: Two worst moments of one bag are more than this apart: one dip is one moment, not its neighbouring samples.
WORST_SEPARATION = 1.0  # s


def table_file(table_format: str, name: str = "comanip") -> str:
    """The file name of the table ``name`` in ``table_format`` (csv or parquet)."""
    return f"{name}.{table_format}"


#: Every file a bag's analysis may write into its folder, whatever the options.
BAG_OUTPUTS = ("summary.txt", "comanip.csv", "comanip.parquet", "comanip.png", "summary.parquet")


@dataclass
class BagOutcome:
    """A bag's result, analysed or failed (``reason``): its fleet row and its worst moments."""

    label: str
    bag: str
    ok: bool
    reason: str = ""
    row: dict = field(default_factory=dict)
    worst: list = field(default_factory=list)
    seconds: float = 0.0
    worker: str = ""

    @classmethod
    def failed(cls, label: str, bag: str, reason: str, *, seconds: float = 0.0, worker: str = "",
               config_file: str = "", outputs: str = "") -> "BagOutcome":
        """The bag ``label`` (at ``bag``) failed with ``reason`` after ``seconds`` on ``worker``; its row
        names the parameter file and the bag's output folder (``outputs``)."""
        reason = " ".join(str(reason).split())
        row = {"bag": label, "path": bag, "status": "failed", "reason": reason, "config": config_file or None,
               "seconds": seconds, "worker": worker or None, "outputs": outputs}
        return cls(label, bag, False, reason, row, [], seconds, worker)


def remove_stale(out: Path, written: Sequence[str], possible: Sequence[str]) -> None:
    """Remove from ``out`` the files of ``possible`` (this command's own names) but ``written`` (those
    this run has just written): an earlier run's ``comanip.png`` beside a new ``--no-figure`` CSV, or
    its outputs beside a bag that now fails, would pass for this run's."""
    for name in possible:
        path = out / name
        if name not in written and path.is_file():
            try:
                path.unlink()
                LOG.info("removed '%s', an earlier run's (this one does not write it)", path)
            except OSError as exc:
                LOG.warning("cannot remove '%s', an earlier run's: %s", path, exc.strerror or exc)


def summary_row(label: str, summary: AnalysisSummary, config_file: str = "", outputs: str = "") -> dict:
    """The fleet's row of an analysed bag (:func:`fleet_columns` orders and types them)."""
    row = {"bag": label, "path": summary.bag, "status": "partial" if summary.partial else "ok",
           "reason": summary.partial_note() or None, "robot": summary.robot or None,
           "config": config_file or None, "duration_s": summary.duration, "samples_read": summary.samples_read,
           "samples_expected": summary.samples_expected, "evaluated": summary.evaluated,
           "skipped": sum(summary.skipped.values())}
    for reason, n in sorted(summary.skipped.items()):
        row[f"skipped_{reason}"] = n
    if summary.area:
        row.update(area_min=summary.area["min"], area_min_t=_time_of_min(summary), area_median=summary.area["median"],
                   area_max=summary.area["max"])
    for name, value in summary.thresholds.items():
        row[name] = value
        row[f"time_below_{name}_s"] = summary.time_below.get(name)
    for quantity, stats in summary.feasible.items():
        for stat in ("min", "median", "max"):
            row[f"{quantity}_{stat}"] = stats[stat]
    if summary.friction_sets or (summary.rows is not None and summary.rows.friction_every):
        row.update(friction_sets=summary.friction_sets, friction_empty=summary.friction_empty)
    row["warnings"] = len(summary.warnings)
    row["outputs"] = outputs or None
    return row


def _time_of_min(summary: AnalysisSummary) -> Optional[float]:
    """When the bag's horizontal area was lowest (s from its start, the first such sample)."""
    rows = summary.rows
    values = rows.ok_area() if rows is not None else None
    times = rows.ok_times() if rows is not None else None
    if values is None or times is None or not np.isfinite(values).any():
        return None
    return float(times[np.nanargmin(values)])


#: The feasible sets' numbers of which a fleet row has the min, median and max (the summary's
#: statistics: the numbers, not the flags), in the record's order.
SUMMARISED = tuple(name for s in (FeasibleSet.TORQUE, FeasibleSet.FRICTION) for name in set_numbers(s)
                   if csv_metrics(s)[name].kind == "number")

THRESHOLD_NAMES = ("area_warn", "area_error", "guaranteed_acceleration_warn", "guaranteed_acceleration_error")


def fleet_columns(records: Sequence[dict]) -> list:
    """The fleet table's columns in their order, typed (tables.Column), those ``records`` have."""
    order = [("bag", "str"), ("path", "str"), ("status", "str"), ("reason", "str"), ("robot", "str"),
             ("config", "str"), ("duration_s", "float"), ("samples_read", "int"), ("samples_expected", "int"),
             ("evaluated", "int"),
             ("skipped", "int")]
    order += [(name, "int") for name in sorted({k for r in records for k in r if k.startswith("skipped_")})]
    order += [("area_min", "float"), ("area_min_t", "float"), ("area_median", "float"), ("area_max", "float")]
    for name in THRESHOLD_NAMES:
        order += [(name, "float"), (f"time_below_{name}_s", "float")]
    for quantity in SUMMARISED:
        order += [(f"{quantity}_{stat}", "float") for stat in ("min", "median", "max")]
    order += [("friction_sets", "int"), ("friction_empty", "int"), ("warnings", "int"), ("seconds", "float"),
              ("worker", "str"), ("outputs", "str")]
    return record_columns(records, order)


WORST_COLUMNS = [("rank", "int"), ("bag", "str"), ("t", "float"), ("stamp", "stamp"), ("horizontal_area", "float"),
                 ("below", "str"), ("contacts", "str"), ("robot", "str"), ("path", "str"), ("bag_status", "str")]


def worst_moments(label: str, summary: AnalysisSummary, count: int, separation: float = WORST_SEPARATION) -> list:
    """At most ``count`` moments of the bag, lowest horizontal area first, one per dip: the lowest
    sample of the dip. A dip is the run of samples around it below the highest area threshold
    (``area_warn``, else ``area_error``), and ``separation`` s beyond; without thresholds, the
    ``separation`` s around it. Where thresholds are set, only moments below one are listed (the top
    is not padded with moments that cross none). Dicts of :data:`WORST_COLUMNS` (without rank)."""
    rows = summary.rows
    found = rows.ok_area() if rows is not None else None
    times = rows.ok_times() if rows is not None else None
    if rows is None or found is None or times is None or count < 1:
        return []
    values = found.copy()
    values[~np.isfinite(values)] = np.inf
    area = values.copy()  # (values is masked dip by dip)
    t = times  # the evaluated samples', in log-time order: sorted
    # The thresholds from the lowest up: a value is below the first one it is under.
    thresholds = sorted((v, n) for n, v in summary.thresholds.items() if n.startswith("area_") and v)
    upper = thresholds[-1][0] if thresholds else None
    moments: list[dict] = []
    while len(moments) < count and values.size:
        k = int(np.argmin(values))
        value = float(values[k])
        if value == math.inf:
            break
        below = next((name for threshold, name in thresholds if value < threshold), None)
        if upper is not None and below is None:
            break  # above every threshold: so is everything left
        stamp, contacts = rows.ok_row(k)
        moments.append({"bag": label, "t": float(t[k]), "stamp": stamp, "horizontal_area": value,
                        "below": below, "contacts": contacts, "robot": summary.robot or None, "path": summary.bag,
                        "bag_status": "partial" if summary.partial else "ok"})
        first = last = k
        if upper is not None:  # the whole run below the threshold is this dip
            while first > 0 and area[first - 1] < upper:
                first -= 1
            while last + 1 < len(area) and area[last + 1] < upper:
                last += 1
        lo = int(np.searchsorted(t, t[first] - separation, side="left"))
        hi = int(np.searchsorted(t, t[last] + separation, side="right"))
        values[lo:hi] = np.inf  # the rest of this dip
    return moments


@dataclass
class FleetReport:
    text: str
    table: Path
    worst: Path
    figure: Optional[Path]
    failed: int
    partial: int = 0  # bags analysed from what could be read of them (status partial)


def fleet_output_files(table_format: str, figure: bool = True) -> list:
    """The fleet's files in the output folder, checked before the analyses."""
    return [table_file(table_format, name) for name in FLEET_TABLES] + \
        [f for f in FLEET_FILES if figure or not f.endswith(".png")]


def write_fleet(out: Path, outcomes: Sequence[BagOutcome], table_format: str = "csv", worst: int = 20,
                figure: bool = True) -> FleetReport:
    """The fleet's table, worst moments, figure and text into ``out``. :raises OutputError:."""
    remove_stale(out, fleet_output_files(table_format, figure),
                 fleet_output_files("csv") + fleet_output_files("parquet"))
    rows = [o.row for o in outcomes]
    moments = sorted((m for o in outcomes for m in o.worst), key=lambda m: (m["horizontal_area"], m["bag"], m["t"]))
    moments = [{"rank": k + 1, **m} for k, m in enumerate(moments[:worst])]
    table, worst_path = out / table_file(table_format, "fleet"), out / table_file(table_format, "worst")
    figure_path = out / "fleet.png" if figure else None
    text = format_fleet(outcomes, moments)
    target = table
    try:
        write_records(table, rows, fleet_columns(rows), table_format)
        target = worst_path
        write_records(worst_path, moments, WORST_COLUMNS, table_format)
        if figure_path is not None:
            from .figure import plot_fleet

            target = figure_path
            plot_fleet(figure_path, rows)
        lines = [f"fleet table: {table}", f"worst moments: {worst_path}"] + \
            ([f"figure: {figure_path}"] if figure_path else [])
        text = text + "\n" + "\n".join(lines)
        target = out / "fleet.txt"
        target.write_text(text + "\n")
    except OSError as exc:
        raise OutputError(f"cannot write '{target}': {exc.strerror or exc}") from exc
    return FleetReport(text, table, worst_path, figure_path, sum(1 for o in outcomes if not o.ok),
                       sum(1 for o in outcomes if o.ok and o.row.get("status") == "partial"))


def format_fleet(outcomes: Sequence[BagOutcome], moments: Sequence[dict]) -> str:
    """The fleet's summary as text: a line per bag, the failures, the worst moments."""
    done = [o for o in outcomes if o.ok]
    partial = [o for o in done if o.row.get("status") == "partial"]
    read = sum(o.row.get("samples_read", 0) for o in done)
    evaluated = sum(o.row.get("evaluated", 0) for o in done)
    seconds = sum(o.row.get("duration_s", 0.0) for o in done)
    lines = [f"fleet: {len(outcomes)} bags, {len(done)} analysed"
             + (f" ({len(partial)} read only in part: PARTIAL)" if partial else "")
             + f", {len(outcomes) - len(done)} failed; "
             f"{seconds:.1f} s recorded, joint_states samples: {read} read, {evaluated} evaluated"]
    width = max([len(o.label) for o in outcomes] + [3])
    lines.append(f"  {'bag':{width}s} {'robot':12s} {'duration':>9s} {'samples':>8s} {'skipped':>8s} "
                 f"{'area min':>9s} {'median':>9s} {'below warn':>11s}")
    for o in outcomes:
        if not o.ok:
            lines.append(f"  {o.label:{width}s} FAILED: {o.reason}")
            continue
        r = o.row

        def number(key: str, fmt: str = "%.1f", r: dict = r) -> str:  # r bound now: the loop's row
            value = r.get(key)
            return fmt % value if value is not None else "-"

        below = number("time_below_area_warn_s", "%.3f s")
        lines.append(f"  {o.label:{width}s} {(r.get('robot') or '-')[:12]:12s} {r['duration_s']:7.2f} s "
                     f"{r['samples_read']:8d} {r['skipped']:8d} {number('area_min'):>9s} {number('area_median'):>9s} "
                     f"{below:>11s}")
        if r.get("status") == "partial":
            lines.append(f"  {'':{width}s} PARTIAL: {r.get('reason') or ''}")
    if moments:
        lines.append("worst moments (horizontal area, (m/s^2)^2; t: s from the bag's start):")
        for m in moments:
            below = f" below {m['below']}" if m["below"] else ""
            part = " (bag read only in part: PARTIAL)" if m.get("bag_status") == "partial" else ""
            lines.append(f"  {m['rank']:3d}. {m['bag']} t {m['t']:.3f} s (stamp {stamp_text(m['stamp'])}): "
                         f"{m['horizontal_area']:.1f}{below}, contacts {m['contacts'] or 'none'}{part}")
    return "\n".join(lines)


__all__ = ["BAG_OUTPUTS", "BagOutcome", "FLEET_FILES", "FLEET_TABLES", "FleetReport", "SUMMARISED", "THRESHOLD_NAMES",
           "WORST_COLUMNS", "WORST_SEPARATION", "fleet_columns", "fleet_output_files", "format_fleet", "remove_stale",
           "summary_row", "table_file", "worst_moments", "write_fleet"]
