"""The summary of a bag's analysis (what ``comanip analyze`` prints and ``summary.txt`` holds): the
counts of the samples read, evaluated and skipped, the statistics of the areas and of the feasible
set, the times below the thresholds, the messages per topic and what the replay found odd in the bag.

The reading and the replay add their counts and warnings to it as they go; :class:`SummaryColumns`
takes the rows as the replay hands them on (rows.py) and keeps of them only what the statistics need
whole (the evaluated samples' times and areas, the feasible set's numbers: float64 columns for the
medians and the times below the thresholds, and each sample's stamp and contacts as int64 and int32
for the fleet's worst moments); :func:`summarise` adds the statistics from them at the end. The fleet
(fleet.py) keeps those columns with the summary for its worst moments.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Union

import numpy as np

from ..core.feasible_set import FeasibleSet
from ..core.metrics import csv_metrics, metric
from .columns import column, number_index, set_numbers
from .rows import Column, RetainedRows, RowBlock, SampleRows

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
    # What the fleet's worst moments read of the rows (fleet.py): the summary's columns, or the whole
    # table (``analyze(..., keep_rows=True)``); not printed, not compared.
    rows: Optional[RetainedRows] = field(default=None, repr=False, compare=False)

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


#: A stamp the columns do not know (never a real one: a stamp's seconds are an int32).
NO_STAMP = np.iinfo(np.int64).min


class SummaryColumns:
    """A sink of the rows (rows.py :class:`~comanip_ros.bag.rows.RowStream`): the counts as they come,
    and the columns of the evaluated samples the statistics need whole: their times (s), horizontal
    areas ((m/s^2)^2), the feasible set's numbers (with the friction set only its samples' values,
    and its guaranteed acceleration held from one friction sample to the next), stamps (int64 ns)
    and contact sets (codes into :attr:`labels`)."""

    def __init__(self, feasible_set: FeasibleSet):
        self.feasible_set = feasible_set = FeasibleSet(feasible_set)
        self.feasible = feasible_set is FeasibleSet.TORQUE
        self.friction_every = 1 if feasible_set is FeasibleSet.FRICTION else 0  # (as a flag: the fleet's row)
        self.skipped: Counter = Counter()
        self.rows = 0
        self.t, self.area, self.stamp, self.contact = Column(), Column(), Column(np.int64), Column(np.int32)
        self.labels: list = []  # contact labels, in order of first appearance
        self._codes: dict = {}
        index = number_index(feasible_set)
        self._index = index
        found = csv_metrics(feasible_set)
        self.numbers = {q: Column() for q in set_numbers(feasible_set) if found[q].kind == "number"}
        self.friction_sets = 0
        self.friction_empty = 0
        self.held = Column()  # the friction set's guaranteed acceleration, the last one held
        self._last_held = np.nan

    def take(self, block: RowBlock) -> None:
        """The statistics' share of ``block`` (the next rows)."""
        self.rows += len(block)
        self.skipped.update(s for s in block.status if s != "ok")
        ok = block.ok()
        if not ok.any():
            return
        table = block.numbers[ok]
        index = self._index
        self.t.extend(block.t[ok])
        self.area.extend(table[:, index[column("horizontal_area")]])
        self.stamp.extend(np.array([NO_STAMP if s is None else s for s, good in zip(block.stamp, ok.tolist())
                                    if good], dtype=np.int64))
        codes, labels = self._codes, block.labels()
        self.contact.extend(np.array([codes.setdefault(label, len(codes)) for label, good in zip(labels, ok.tolist())
                                      if good], dtype=np.int32))
        if len(codes) > len(self.labels):
            self.labels = list(codes)
        friction = self.feasible_set is FeasibleSet.FRICTION
        for quantity, values in self.numbers.items():
            numbers = table[:, index[quantity]]
            values.extend(numbers[np.isfinite(numbers)] if friction else numbers)
        if friction:
            self.friction_sets += int(np.isfinite(table[:, index[column("friction_horizontal_area")]]).sum())
            self.friction_empty += int(np.nansum(table[:, index[column("friction_empty")]]))
            held = table[:, index[column("friction_guaranteed_acceleration")]].copy()
            last = self._last_held  # the friction set of every Nth sample stands for the N samples from it
            for i in range(len(held)):
                if np.isfinite(held[i]):
                    last = held[i]
                else:
                    held[i] = last
            self._last_held = last
            self.held.extend(held)

    @property
    def nbytes(self) -> int:
        """The bytes of the columns kept."""
        return sum(c.nbytes for c in (self.t, self.area, self.stamp, self.contact, self.held,
                                      *self.numbers.values()))

    def ok_times(self) -> Optional[np.ndarray]:
        """The evaluated samples' times (s)."""
        return self.t.array()

    def ok_area(self) -> Optional[np.ndarray]:
        """The evaluated samples' horizontal areas ((m/s^2)^2)."""
        return self.area.array()

    def ok_row(self, k: int) -> tuple:
        """(stamp, contacts label) of the ``k``-th evaluated sample."""
        stamp = int(self.stamp.array()[k])
        return (None if stamp == NO_STAMP else stamp), self.labels[int(self.contact.array()[k])]


def summarise(summary: AnalysisSummary, rows: Union[SummaryColumns, SampleRows]) -> None:
    """The summary's counts, statistics and times below the thresholds, from the columns ``rows``
    (or a whole table, closed; the replay has set ``samples_read``, one per row)."""
    if not isinstance(rows, SummaryColumns):
        columns = SummaryColumns(rows.feasible_set)
        columns.take(rows.block())
        rows = columns
    summary.skipped = Counter(rows.skipped)
    summary.evaluated = summary.samples_read - sum(summary.skipped.values())
    if not rows.t.size:
        return
    values = rows.area.array()
    summary.area = {"min": float(values.min()), "median": float(np.median(values)), "max": float(values.max())}
    for quantity, column_values in rows.numbers.items():  # statistics of the numbers, not of the flags
        numbers = column_values.array()
        if numbers.size:
            summary.feasible[quantity] = {"min": float(numbers.min()), "median": float(np.median(numbers)),
                                          "max": float(numbers.max())}
    if rows.feasible_set is FeasibleSet.FRICTION:
        summary.friction_sets = rows.friction_sets
        summary.friction_empty = rows.friction_empty
    times = rows.t.array()
    dts = np.diff(times)
    dts = np.append(dts, float(np.median(dts)) if len(dts) else 0.0)
    for name, threshold in summary.thresholds.items():
        if not name.startswith("guaranteed_acceleration"):
            summary.time_below[name] = float(dts[values < threshold].sum())
        elif rows.feasible:
            guaranteed = rows.numbers[column("torque_guaranteed_acceleration")].array()
            summary.time_below[name] = float(dts[guaranteed < threshold].sum())
        else:  # the friction set of every Nth sample stands for the N samples from it (NaN < x is False)
            summary.time_below[name] = float(dts[rows.held.array() < threshold].sum())


__all__ = ["AnalysisSummary", "NO_STAMP", "SummaryColumns", "summarise"]
