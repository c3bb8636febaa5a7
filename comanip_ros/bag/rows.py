"""The rows of a replay: one per joint_states sample of the bag, in log-time order, the input of every
writer (the CSV and Parquet tables, the figure, the summary, the fleet's worst moments).

The replay writes into a :class:`RowStream`: each sample's time, stamp, status, contact set and base
source as it prepares it (replay.py), its numbers (columns.py: the ellipsoid's, then the feasible
set's, at the record's positions :func:`~comanip_ros.bag.columns.number_index`) as its block is
evaluated (the blocks may finish out of order: worker processes, the read-ahead). Each run of
:data:`CHUNK` rows whose every row is finished is handed on as a :class:`RowBlock` to the stream's
sinks (the writers, the summary's and the figure's columns) and dropped: the rows held are a chunk and
the blocks in evaluation, whatever the bag's length. :class:`SampleRows` is a sink that keeps every
row (a whole table in memory: the tests and the benchmarks); :class:`Column` is the compact float64
column the summary and the figure keep where a statistic needs all values (a median).
"""

from __future__ import annotations

import math
from array import array
from collections import Counter
from dataclasses import dataclass, field
from typing import Optional, Protocol, Sequence

import numpy as np

from ..core.feasible_set import FeasibleSet
from .columns import column, number_index

#: Rows handed on at a time (with 12 numbers a row, 1.5 MB of numbers; a Parquet row group each).
CHUNK = 16384


def _feasible_set(feasible: bool, friction_every: int) -> FeasibleSet:
    return FeasibleSet.TORQUE if feasible else FeasibleSet.FRICTION if friction_every else FeasibleSet.NONE


def contact_label(contacts: tuple) -> str:
    """A sample's ``contacts`` value: the frames of its contacts (Contact) joined by ``|``."""
    return "|".join(c.frame for c in contacts)


def contact_labels(contacts: Sequence[tuple]) -> list:
    """The ``contacts`` column of ``contacts`` (tuples of Contact): :func:`contact_label` of each."""
    labels: dict = {}  # id -> (tuple, label): the tuples are few and kept alive here
    out = []
    for c in contacts:
        entry = labels.get(id(c))
        if entry is None:
            entry = labels[id(c)] = (c, contact_label(c))
        out.append(entry[1])
    return out


def evaluated_mask(status: Sequence[str]) -> np.ndarray:
    """Which rows of the ``status`` column were evaluated (bool)."""
    return np.fromiter((s == "ok" for s in status), dtype=bool, count=len(status))


@dataclass
class RowBlock:
    """Consecutive finished rows from row ``start``: the columns of the per-sample table."""

    start: int
    t: np.ndarray  # float64, s since the bag's start
    stamp: list  # int nanoseconds, None when unknown
    status: list
    contacts: list  # tuples of Contact, () when not evaluated
    base: list
    numbers: np.ndarray  # (rows, width), NaN where not evaluated
    most_violated: dict  # row in the block -> the contact an empty friction set cannot keep
    feasible_set: FeasibleSet
    _labels: Optional[list] = field(default=None, repr=False)  # made once: every sink reads them

    def __len__(self) -> int:
        return len(self.status)

    def ok(self) -> np.ndarray:
        """Which rows were evaluated (bool)."""
        return evaluated_mask(self.status)

    def labels(self) -> list:
        """The ``contacts`` column: frames joined by ``|``."""
        if self._labels is None:
            self._labels = contact_labels(self.contacts)
        return self._labels


class RowSink(Protocol):
    """What a stream hands its finished rows to."""

    def take(self, block: RowBlock) -> None: ...


class Column:
    """A float64 (or int64 ...) column that grows by pieces: 8 bytes a value, no Python object per value."""

    def __init__(self, dtype=np.float64):
        self.dtype = np.dtype(dtype)
        self.pieces: list = []
        self.size = 0

    def extend(self, values: np.ndarray) -> None:
        if len(values):
            piece = np.array(values, dtype=self.dtype)  # a copy: the block's arrays are not kept
            self.pieces.append(piece)
            self.size += piece.size

    def array(self) -> np.ndarray:
        """The values so far as one array (the pieces joined once, then kept joined)."""
        if len(self.pieces) != 1:
            self.pieces = [np.concatenate(self.pieces) if self.pieces else np.empty(0, self.dtype)]
        return self.pieces[0]

    @property
    def nbytes(self) -> int:
        return sum(p.nbytes for p in self.pieces)


class RetainedRows(Protocol):
    """What the fleet's row and worst moments read of a bag's rows (fleet_records.py): the evaluated
    samples' times and horizontal areas, and a sample's stamp and contacts."""

    friction_every: int

    def ok_times(self) -> Optional[np.ndarray]: ...

    def ok_area(self) -> Optional[np.ndarray]: ...

    def ok_row(self, k: int) -> tuple: ...


class RowStream:
    """The rows as the replay makes them (same calls as :class:`SampleRows` had: :meth:`skipped`,
    :meth:`prepared`, :meth:`evaluated`), handed on to ``sinks`` in :data:`CHUNK` rows once finished;
    :meth:`close` hands on the rest."""

    def __init__(self, feasible: bool = False, friction_every: int = 0, sinks: Sequence[RowSink] = ()):
        self.feasible = feasible  # the torque-limit set's numbers follow the ellipsoid's
        self.friction_every = friction_every  # > 0: the friction set's numbers every this many samples (row index)
        self.sinks = list(sinks)
        self.count = 0  # rows so far
        self.status_counts: Counter = Counter()  # the statuses of the rows handed on
        self.offset = 0  # the first row still held (a multiple of CHUNK)
        self.t = array("d")  # the rows held, from offset
        self.stamp: list = []
        self.status: list = []
        self.contacts: list = []
        self.base: list = []
        self.chunks: dict = {}  # chunk number -> its numbers (CHUNK rows), NaN until evaluated
        self.open: dict = {}  # rows prepared, not evaluated yet -> None (in row order)
        self.most_violated: dict = {}  # row -> the contact an empty friction set cannot keep
        self.width = len(number_index(self.feasible_set))

    @property
    def feasible_set(self) -> FeasibleSet:
        """The feasible set whose numbers follow the ellipsoid's (NONE: the ellipsoid's only)."""
        return _feasible_set(self.feasible, self.friction_every)

    def wants_friction(self, indices: list) -> Optional[list]:
        """Which of the rows ``indices`` get the friction set (None: none of them can)."""
        every = self.friction_every
        return [i % every == 0 for i in indices] if every else None

    def skipped(self, now: float, stamp: Optional[int], reason: str) -> None:
        """A sample that was not evaluated, with the reason."""
        self.t.append(now)
        self.stamp.append(stamp)
        self.status.append(reason)
        self.contacts.append(())
        self.base.append("")
        self.count += 1
        if self.count - self.offset >= CHUNK:
            self._hand_on()

    def prepared(self, now: float, stamp: Optional[int], contacts: tuple, base_source: str) -> int:
        """A sample about to be evaluated (``status`` ok unless the evaluation fails); its index."""
        self.t.append(now)
        self.stamp.append(stamp)
        self.status.append("ok")
        self.contacts.append(contacts)
        self.base.append(base_source)
        index = self.count
        self.open[index] = None
        self.count = index + 1
        return index

    def contacts_at(self, indices: Sequence[int]) -> list:
        """The contact sets of the rows ``indices`` (held: not finished)."""
        offset, contacts = self.offset, self.contacts
        return [contacts[i - offset] for i in indices]

    def times_at(self, indices: Sequence[int]) -> list:
        """The times of the rows ``indices`` (held: not finished)."""
        offset, t = self.offset, self.t
        return [t[i - offset] for i in indices]

    def evaluated(self, indices: list, numbers: np.ndarray, failures: dict, violated: Optional[dict] = None) -> None:
        """Numbers for the rows ``indices``; ``failures``: position in the block -> reason;
        ``violated``: position -> the most violated contact of an empty friction set."""
        index = np.asarray(indices, dtype=np.int64)
        if index.size:
            chunks, width = self.chunks, numbers.shape[1]
            first, last = int(index.min()) // CHUNK, int(index.max()) // CHUNK
            for c in range(first, last + 1):  # (a block spans one chunk or two)
                chunk = chunks.get(c)
                if chunk is None:
                    chunk = chunks[c] = np.full((CHUNK, width), math.nan)
                inside = (index >= c * CHUNK) & (index < (c + 1) * CHUNK) if first != last else slice(None)
                chunk[index[inside] - c * CHUNK] = numbers[inside]
        for k, frame in (violated or {}).items():
            self.most_violated[indices[k]] = frame
        offset = self.offset
        for k, reason in failures.items():
            i = indices[k] - offset
            self.status[i], self.contacts[i], self.base[i] = reason, (), ""
        pop = self.open.pop
        for i in indices:
            pop(i, None)
        if self.count - offset >= CHUNK:
            self._hand_on()

    def _hand_on(self, everything: bool = False) -> None:
        """Hand on each whole chunk of finished rows (``everything``: the rest too)."""
        while self.count > self.offset:
            end = min(self.offset + CHUNK, self.count)
            if not everything and (end - self.offset < CHUNK or next(iter(self.open), self.count) < end):
                return
            self._hand_on_rows(end - self.offset)

    def _hand_on_rows(self, n: int) -> None:
        start = self.offset
        c = start // CHUNK
        chunk = self.chunks.pop(c, None)
        numbers = chunk[:n] if chunk is not None else np.full((n, self.width), math.nan)
        violated = {i - start: f for i, f in self.most_violated.items() if i < start + n}
        for i in list(self.most_violated):
            if i < start + n:
                del self.most_violated[i]
        block = RowBlock(start, np.frombuffer(self.t, dtype=np.float64, count=n).copy(), self.stamp[:n],
                         self.status[:n], self.contacts[:n], self.base[:n], numbers, violated, self.feasible_set)
        del self.t[:n], self.stamp[:n], self.status[:n], self.contacts[:n], self.base[:n]
        self.offset = start + n
        self.status_counts.update(block.status)
        for sink in self.sinks:
            sink.take(block)

    def close(self) -> None:
        """Hand on every row left (a row never evaluated keeps NaN numbers)."""
        self._hand_on(everything=True)


@dataclass
class SampleRows:
    """Every row of a replay in memory (a sink of :class:`RowStream`; the tests and the benchmarks):
    the columns of the CSV, one entry per joint_states sample; the numbers (r1 r2 r3, axes
    quaternion, centre, area, volume, then the feasible set's: the columns of
    :func:`~comanip_ros.bag.columns.number_index` of :attr:`feasible_set`), NaN where a sample was
    not evaluated, in one array once :meth:`close` has run."""

    t: array = field(default_factory=lambda: array("d"))  # s since the bag's start
    stamp: list = field(default_factory=list)  # header stamps, int nanoseconds (exact), None when unknown
    status: list = field(default_factory=list)
    contacts: list = field(default_factory=list)  # tuples of Contact, () when not evaluated
    base: list = field(default_factory=list)
    chunks: list = field(default_factory=list)  # the numbers of the blocks taken
    numbers: Optional[np.ndarray] = None  # (rows, width), made by close()
    feasible: bool = False  # the torque-limit set's numbers follow the ellipsoid's
    friction_every: int = 0  # > 0: the friction set's numbers for every this many samples (row index)
    most_violated: dict = field(default_factory=dict)  # row -> the contact an empty friction set cannot keep

    @property
    def feasible_set(self) -> FeasibleSet:
        """The feasible set whose numbers follow the ellipsoid's (NONE: the ellipsoid's only)."""
        return _feasible_set(self.feasible, self.friction_every)

    @property
    def width(self) -> int:
        """The numbers' columns (:func:`~comanip_ros.bag.columns.number_index`)."""
        return len(number_index(self.feasible_set))

    def take(self, block: RowBlock) -> None:
        """The rows of ``block`` (the next ones) appended."""
        start = len(self.status)
        self.t.extend(block.t.tolist())
        self.stamp.extend(block.stamp)
        self.status.extend(block.status)
        self.contacts.extend(block.contacts)
        self.base.extend(block.base)
        self.chunks.append(np.array(block.numbers))
        self.most_violated.update({start + k: f for k, f in block.most_violated.items()})

    def close(self) -> None:
        """Put the numbers in one array (:attr:`numbers`), NaN where a sample was not evaluated."""
        n = len(self.t)
        numbers = np.full((n, self.width), math.nan)
        row = 0
        for chunk in self.chunks:
            numbers[row:row + len(chunk)] = chunk
            row += len(chunk)
        self.numbers, self.chunks = numbers, []

    def closed_numbers(self) -> np.ndarray:
        """:attr:`numbers`, made by :meth:`close`. :raises RuntimeError: before it."""
        numbers = self.numbers
        if numbers is None:
            raise RuntimeError("the rows' numbers are made by SampleRows.close(), not called yet")
        return numbers

    def block(self) -> RowBlock:
        """Every row as one block (closed)."""
        numbers = self.numbers if self.numbers is not None else np.full((len(self.t), self.width), math.nan)
        return RowBlock(0, np.asarray(self.t, dtype=np.float64), self.stamp, self.status, self.contacts, self.base,
                        numbers, self.most_violated, self.feasible_set)

    def contact_labels(self) -> list:
        """The ``contacts`` column: frames joined by ``|``."""
        return contact_labels(self.contacts)

    def _ok(self) -> np.ndarray:
        return np.flatnonzero(evaluated_mask(self.status))

    def ok_times(self) -> Optional[np.ndarray]:
        """The evaluated samples' times (s), None before :meth:`close`."""
        return None if self.numbers is None else np.asarray(self.t, dtype=float)[self._ok()]

    def ok_area(self) -> Optional[np.ndarray]:
        """The evaluated samples' horizontal areas ((m/s^2)^2), None before :meth:`close`."""
        if self.numbers is None:
            return None
        return self.numbers[self._ok(), number_index(self.feasible_set)[column("horizontal_area")]]

    def ok_row(self, k: int) -> tuple:
        """(stamp, contacts label) of the ``k``-th evaluated sample."""
        i = int(self._ok()[k])
        return self.stamp[i], contact_label(self.contacts[i])


__all__ = ["CHUNK", "Column", "RetainedRows", "RowBlock", "RowSink", "RowStream", "SampleRows", "contact_label",
           "contact_labels", "evaluated_mask"]
