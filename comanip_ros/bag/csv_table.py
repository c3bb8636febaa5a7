"""The per-sample CSV (``comanip.csv``): the rows of a replay (rows.py) as text, in the columns and
the text of columns.py (the record's order: the ellipsoid's numbers, the base source, the feasible
set's numbers and, with the friction set, its most violated contact).

:class:`CsvTable` takes the rows block by block as the replay hands them on, into a file beside the
table's (``.<name>.part``) that :meth:`CsvTable.finish` renames to it once the analysis is done: a
failed analysis leaves no table, and an earlier run's stays whole until the new one replaces it. A bag
read only in part gets the partial line first, which is known only at the end (the file is copied
then, a chunk at a time).
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
from pathlib import Path
from typing import IO, Callable, Optional

from ..core.feasible_set import FeasibleSet
from ..core.metrics import csv_metrics
from .columns import NUMBER, PARTIAL_LINE, csv_field, number_index, stamp_text
from .rows import RowBlock, SampleRows

#: The record's kinds a CSV prints as a number (a flag as 0 or 1).
_NUMBER_KINDS = ("number", "flag", "count")

#: Rows formatted and written at a time.
CHUNK = 4096


def _layout(feasible_set: FeasibleSet) -> tuple[int, int, bool]:
    """(numbers before the base source, numbers after it, a text column last) of the record's CSV:
    the writer's one format string per row is made from them."""
    found = csv_metrics(feasible_set)
    kinds = [m.kind for m in found.values()]
    base = list(found).index("base_orientation")
    before = sum(1 for kind in kinds[:base] if kind in _NUMBER_KINDS)
    after = len(number_index(feasible_set)) - before
    return before, after, "text" in kinds[base + 1:]


def part_path(path: Path) -> Path:
    """The file a table is written into until it is whole: ``.<name>.part`` beside it."""
    path = Path(path)
    return path.with_name(f".{path.name}.part")


def replace_whole(path: Path, write: Callable[[Path], None]) -> None:
    """The file at ``path`` made by ``write(other)`` into another file beside it, then put in its place:
    a write that fails leaves the file at ``path`` as it was."""
    whole = path.with_name(f".{path.name}.whole")
    try:
        write(whole)
        os.replace(whole, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(whole)
        raise


class CsvTable:
    """The per-sample CSV at ``path`` with ``feasible_set``'s columns, written as the blocks come
    (:meth:`take`), whole at :meth:`finish`; :meth:`discard` removes what was written."""

    def __init__(self, path: Path, feasible_set: FeasibleSet):
        self.path, self.part = Path(path), part_path(path)
        self.feasible_set = feasible_set = FeasibleSet(feasible_set)
        names = tuple(csv_metrics(feasible_set))
        self.before, after, self.text_last = _layout(feasible_set)
        self.friction = feasible_set is FeasibleSet.FRICTION  # its numbers are blank for the samples without one
        # t, stamp, status, contacts, the ellipsoid's numbers, the base source, then the feasible set's
        # (the friction set's as one text: blanks among them) and its most violated contact
        self.evaluated = "%.6f,%s,%s,%s," + ",".join([NUMBER] * self.before) + ",%s" + \
            ("%s" if self.friction else ("," + NUMBER) * after) + "\n"
        self.skipped = "%.6f,%s,%s" + "," * (len(names) - 3) + "\n"
        self.file: Optional[IO[str]] = open(self.part, "w", newline="")
        self.file.write(",".join(names) + "\n")

    def take(self, block: RowBlock) -> None:
        """The lines of ``block`` (the next rows). :raises OSError:."""
        f = self.file
        if f is None:
            raise ValueError(f"the table '{self.path}' is finished")
        labels = block.labels()
        for start in range(0, len(block), CHUNK):  # in chunks: the text of a long bag is never held whole
            end = start + CHUNK
            f.writelines(_lines(block, start, block.numbers[start:end].tolist(), labels[start:end], self.evaluated,
                                self.skipped, self.before, self.friction, self.text_last))

    def finish(self, partial: str = "") -> Path:
        """The table made whole at :attr:`path`; ``partial``: why the bag's rows are not all of it
        (:meth:`~comanip_ros.bag.summary.AnalysisSummary.partial_note`), the first line then. :raises OSError:."""
        f, self.file = self.file, None
        if f is None:
            raise ValueError(f"the table '{self.path}' is finished")
        f.close()
        if partial:
            def write(whole: Path) -> None:
                with open(self.part, newline="") as body, open(whole, "w", newline="") as out:
                    out.write(PARTIAL_LINE + " ".join(partial.split()) + "\n")
                    shutil.copyfileobj(body, out)

            replace_whole(self.path, write)
            os.unlink(self.part)
        else:
            os.replace(self.part, self.path)
        return self.path

    def discard(self) -> None:
        """Remove what was written (an analysis that failed): the table at :attr:`path` is untouched."""
        f, self.file = self.file, None
        if f is not None:
            f.close()
        try:
            os.unlink(self.part)
        except FileNotFoundError:
            pass


def write_csv(path: Path, rows: SampleRows, partial: str = "") -> None:
    """The per-sample CSV of ``rows`` (a whole table, closed) at ``path``; ``partial`` as
    :meth:`CsvTable.finish`."""
    table = CsvTable(path, rows.feasible_set)
    try:
        table.take(rows.block())
        table.finish(partial)
    except BaseException:
        table.discard()
        raise


def _lines(block: RowBlock, start: int, chunk: list, labels: list, evaluated: str, skipped: str, before: int,
           friction: bool, text_last: bool) -> list:
    """The CSV lines of the block's rows from ``start``, ``chunk`` their numbers (lists) and ``labels``
    their contacts."""
    end = start + len(chunk)
    lines = []
    quoted: dict = {}
    violated = block.most_violated
    for k, (t, stamp, status, contacts, numbers, base) in enumerate(zip(
            block.t[start:end].tolist(), block.stamp[start:end], block.status[start:end], labels, chunk,
            block.base[start:end]), start):
        if status == "ok":
            label = quoted.get(contacts)
            if label is None:
                label = quoted[contacts] = csv_field(contacts)
            if friction:
                tail = "".join("," if math.isnan(x) else "," + NUMBER % x for x in numbers[before:])
                if text_last:
                    tail += "," + csv_field(violated.get(k, ""))
                lines.append(evaluated % (t, stamp_text(stamp), status, label, *numbers[:before], base, tail))
            else:
                lines.append(evaluated % (t, stamp_text(stamp), status, label, *numbers[:before], base,
                                          *numbers[before:]))
        else:
            lines.append(skipped % (t, stamp_text(stamp), status))
    return lines


__all__ = ["CsvTable", "part_path", "replace_whole", "write_csv"]
