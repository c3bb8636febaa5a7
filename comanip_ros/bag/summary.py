"""The summary of a bag's analysis (what ``comanip analyze`` prints and ``summary.txt`` holds): the
counts of the samples read, evaluated and skipped, the statistics of the areas and of the feasible
set, the times below the thresholds, the messages per topic and what the replay found odd in the bag.

The reading and the replay add their counts and warnings to it as they go; :func:`summarise` adds the
statistics from the rows at the end. The fleet (fleet.py) keeps the rows with it for its worst moments.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import numpy as np

from ..core.feasible_set import FeasibleSet
from ..core.metrics import csv_metrics, metric
from .columns import column, number_index, set_numbers

if TYPE_CHECKING:
    from .rows import SampleRows

LOG = logging.getLogger(__name__)

#: The feasible sets' numbers the summary prints the statistics of (record names), in its order.
SUMMARY_NUMBERS = ("torque_horizontal_area", "torque_guaranteed_acceleration",
                   "torque_level_cut_guaranteed_acceleration", "friction_horizontal_area",
                   "friction_guaranteed_acceleration", "friction_level_cut_guaranteed_acceleration")


@dataclass
class AnalysisSummary:
    bag: str
    samples_read: int = 0
    evaluated: int = 0
    skipped: Counter = field(default_factory=Counter)
    duration: float = 0.0
    area: dict = field(default_factory=dict)  # min, median, max
    feasible: dict = field(default_factory=dict)  # the feasible set: quantity -> min, median, max
    friction_sets: int = 0  # samples that got the friction set (feasible_set friction)
    friction_empty: int = 0  # ... of which empty: no torque in the box keeps every contact
    time_below: dict = field(default_factory=dict)  # threshold name -> seconds
    thresholds: dict = field(default_factory=dict)
    messages: Counter = field(default_factory=Counter)  # read, per topic
    expected: Counter = field(default_factory=Counter)  # the bag's metadata's counts, per topic
    samples_expected: int = 0  # joint_states messages the metadata counts (samples_read: those read)
    csv: Optional[Path] = None
    parquet: Optional[Path] = None  # the per-sample table instead of the CSV (table_format parquet)
    figure: Optional[Path] = None
    output_bag: Optional[Path] = None
    decoder_fallbacks: int = 0
    warnings: list = field(default_factory=list)  # what the analysis found odd in the bag, one line each
    undecodable: Counter = field(default_factory=Counter)  # contact, base, description messages skipped, per topic
    robot: str = ""  # the robot model's name (its URDF's) at the end of the bag; '' without one
    # The per-sample rows, for the fleet's worst moments (fleet.py); not printed, not compared.
    rows: Optional[SampleRows] = field(default=None, repr=False, compare=False)

    @property
    def partial(self) -> bool:
        """The bag was read only in part: some configured topic gave fewer messages than its metadata
        counts (a damaged chunk the reader skipped, a truncated file). Its results are those of
        what was read, never the whole bag's."""
        return any(self.messages[topic] < n for topic, n in self.expected.items())

    def partial_note(self) -> str:
        """What a partial result says of itself: the counts read and expected ('' when whole)."""
        if not self.partial:
            return ""
        return (f"read only in part: {self.samples_read} of {self.samples_expected} joint_states messages, "
                f"{sum(self.messages.values())} of {sum(self.expected.values())} messages of the analysed topics "
                f"(the rest could not be read: a damaged or truncated bag)")

    def warn(self, message: str) -> None:
        LOG.warning(message)
        self.warnings.append(message)

    def format(self) -> str:
        lines = [f"bag: {self.bag}"] + ([f"PARTIAL: {self.partial_note()}"] if self.partial else []) + [
                 f"duration: {self.duration:.2f} s",
                 f"joint_states samples: {self.samples_read} read, {self.evaluated} evaluated, "
                 f"{sum(self.skipped.values())} skipped"]
        for reason, n in sorted(self.skipped.items()):
            lines.append(f"  skipped ({reason}): {n}")
        if self.area:
            lines.append(f"horizontal area (m/s^2)^2: min {self.area['min']:.1f}, median {self.area['median']:.1f}, "
                         f"max {self.area['max']:.1f}")
        for name in SUMMARY_NUMBERS:
            quantity = column(name)
            if quantity in self.feasible:
                stats = self.feasible[quantity]
                m = metric(name)
                kind = m.feasible_set or FeasibleSet.TORQUE  # (a set's number: never None)
                what = "friction set" if kind is FeasibleSet.FRICTION else "torque-limit set"
                label = name[len(kind.value) + 1:].replace("_", " ")
                lines.append(f"{what}, {label} {metric(name).unit}: min {stats['min']:.2f}, "
                             f"median {stats['median']:.2f}, max {stats['max']:.2f}")
        if self.friction_sets:
            lines.append(f"friction sets: {self.friction_sets} computed, {self.friction_empty} empty (no torque in "
                         f"the box keeps every contact)")
        for name, seconds in self.time_below.items():
            lines.append(f"time below {name} ({self.thresholds[name]:g}): {seconds:.3f} s")
        lines.extend(f"warning: {w}" for w in self.warnings)
        for path, label in ((self.csv, "csv"), (self.parquet, "parquet"), (self.figure, "figure"),
                            (self.output_bag, "output bag")):
            if path is not None:
                lines.append(f"{label}: {path}")
        return "\n".join(lines)


def summarise(summary: AnalysisSummary, rows: SampleRows) -> None:
    """The summary's counts, statistics and times below the thresholds, from ``rows`` (closed; the
    replay has set ``samples_read``, one per row)."""
    summary.skipped = Counter(s for s in rows.status if s != "ok")
    summary.evaluated = summary.samples_read - sum(summary.skipped.values())
    ok = np.array([s == "ok" for s in rows.status], dtype=bool)
    if not ok.any():
        return
    table = rows.closed_numbers()
    feasible_set = rows.feasible_set
    index = number_index(feasible_set)
    values = table[ok, index[column("horizontal_area")]]
    summary.area = {"min": float(values.min()), "median": float(np.median(values)), "max": float(values.max())}
    found = csv_metrics(feasible_set)
    for quantity in set_numbers(feasible_set):  # statistics of the numbers, not of the flags
        if found[quantity].kind != "number":
            continue
        numbers = table[ok, index[quantity]]
        numbers = numbers[np.isfinite(numbers)] if rows.friction_every else numbers
        if numbers.size:
            summary.feasible[quantity] = {"min": float(numbers.min()), "median": float(np.median(numbers)),
                                          "max": float(numbers.max())}
    if rows.friction_every:
        computed = np.isfinite(table[ok, index[column("friction_horizontal_area")]])
        summary.friction_sets = int(computed.sum())
        summary.friction_empty = int(np.nansum(table[ok, index[column("friction_empty")]]))
    times = np.asarray(rows.t)[ok]
    dts = np.diff(times)
    dts = np.append(dts, float(np.median(dts)) if len(dts) else 0.0)
    for name, threshold in summary.thresholds.items():
        if not name.startswith("guaranteed_acceleration"):
            summary.time_below[name] = float(dts[values < threshold].sum())
        elif rows.feasible:
            guaranteed = table[ok, index[column("torque_guaranteed_acceleration")]]
            summary.time_below[name] = float(dts[guaranteed < threshold].sum())
        else:  # the friction set of every Nth sample stands for the N samples from it (NaN < x is False)
            held = table[ok, index[column("friction_guaranteed_acceleration")]].copy()
            for i in range(1, len(held)):
                if not np.isfinite(held[i]):
                    held[i] = held[i - 1]
            summary.time_below[name] = float(dts[held < threshold].sum())


__all__ = ["AnalysisSummary", "summarise"]
