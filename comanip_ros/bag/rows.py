"""The rows of a replay: one per joint_states sample of the bag, in log-time order, the input of every
writer (the CSV and Parquet tables, the figure, the summary, the fleet's worst moments).

Each sample's time, stamp, status, contact set and base source are appended as the replay prepares
it (replay.py); its numbers (columns.py: the ellipsoid's, then the feasible set's, at the record's
positions :func:`~comanip_ros.bag.columns.number_index`) arrive in
blocks as the blocks are evaluated, into arrays of :data:`CHUNK` rows, and :meth:`SampleRows.close` puts
them in one array, NaN where a sample was not evaluated.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..core.feasible_set import FeasibleSet
from .columns import number_index

#: Rows of numbers an array holds while the replay runs (with 12 numbers a row, 6 MB: an array of its own
#: that the C library returns to the system when freed).
CHUNK = 65536


@dataclass
class SampleRows:
    """Columns of the CSV, one entry per joint_states sample; the numbers (r1 r2 r3, axes
    quaternion, centre, area, volume, then the feasible set's: the columns of
    :func:`~comanip_ros.bag.columns.number_index` of :attr:`feasible_set`) arrive in blocks, NaN
    where a sample was not evaluated."""

    t: array = field(default_factory=lambda: array("d"))  # s since the bag's start: 8 bytes a sample, not 32
    stamp: list = field(default_factory=list)  # header stamps, int nanoseconds (exact), None when unknown
    status: list = field(default_factory=list)
    contacts: list = field(default_factory=list)  # tuples of Contact, () when not evaluated
    base: list = field(default_factory=list)
    chunks: list = field(default_factory=list)  # the numbers so far: CHUNK rows an array, NaN until evaluated
    numbers: Optional[np.ndarray] = None  # (rows, width), made by close()
    feasible: bool = False  # the torque-limit set's numbers follow the ellipsoid's
    friction_every: int = 0  # > 0: the friction set's numbers for every this many samples (row index)
    most_violated: dict = field(default_factory=dict)  # row -> the contact an empty friction set cannot keep

    @property
    def feasible_set(self) -> FeasibleSet:
        """The feasible set whose numbers follow the ellipsoid's (NONE: the ellipsoid's only)."""
        return FeasibleSet.TORQUE if self.feasible else FeasibleSet.FRICTION if self.friction_every \
            else FeasibleSet.NONE

    @property
    def width(self) -> int:
        """The numbers' columns (:func:`~comanip_ros.bag.columns.number_index`)."""
        return len(number_index(self.feasible_set))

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

    def prepared(self, now: float, stamp: Optional[int], contacts: tuple, base_source: str) -> int:
        """A sample about to be evaluated (``status`` ok unless the evaluation fails); its index."""
        self.t.append(now)
        self.stamp.append(stamp)
        self.status.append("ok")
        self.contacts.append(contacts)
        self.base.append(base_source)
        return len(self.t) - 1

    def evaluated(self, indices: list, numbers: np.ndarray, failures: dict, violated: Optional[dict] = None) -> None:
        """Numbers for the rows ``indices``; ``failures``: position in the block -> reason;
        ``violated``: position -> the most violated contact of an empty friction set."""
        index = np.asarray(indices, dtype=np.int64)
        if index.size:
            chunks, width = self.chunks, numbers.shape[1]
            first, last = int(index.min()) // CHUNK, int(index.max()) // CHUNK
            while len(chunks) <= last:
                chunks.append(np.full((CHUNK, width), math.nan))
            for c in range(first, last + 1):  # (a block spans one chunk or two)
                inside = (index >= c * CHUNK) & (index < (c + 1) * CHUNK) if first != last else slice(None)
                chunks[c][index[inside] - c * CHUNK] = numbers[inside]
        for k, frame in (violated or {}).items():
            self.most_violated[indices[k]] = frame
        for k, reason in failures.items():
            self.status[indices[k]], self.contacts[indices[k]], self.base[indices[k]] = reason, (), ""

    def close(self) -> None:
        """Put the numbers in one array (:attr:`numbers`), NaN where a sample was not evaluated."""
        n = len(self.t)
        self.numbers = numbers = np.full((n, self.width), math.nan)
        chunks, self.chunks = self.chunks, []
        for c in range(len(chunks)):  # each chunk freed once copied: the chunks and the array are not held twice
            start = c * CHUNK
            numbers[start:start + CHUNK] = chunks[c][:max(0, min(CHUNK, n - start))]
            chunks[c] = None

    def closed_numbers(self) -> np.ndarray:
        """:attr:`numbers`, made by :meth:`close`. :raises RuntimeError: before it."""
        numbers = self.numbers
        if numbers is None:
            raise RuntimeError("the rows' numbers are made by SampleRows.close(), not called yet")
        return numbers

    def contact_labels(self) -> list:
        """The ``contacts`` column: frames joined by ``|``."""
        labels: dict = {}  # id -> (tuple, label): the tuples are few and kept alive here
        out = []
        for contacts in self.contacts:
            entry = labels.get(id(contacts))
            if entry is None:
                entry = labels[id(contacts)] = (contacts, "|".join(c.frame for c in contacts))
            out.append(entry[1])
        return out


__all__ = ["CHUNK", "SampleRows"]
