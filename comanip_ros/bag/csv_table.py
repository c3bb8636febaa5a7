"""The per-sample CSV (``comanip.csv``): the rows of a replay (rows.py) as text, in the columns and
the text of columns.py (the record's order: the ellipsoid's numbers, the base source, the feasible
set's numbers and, with the friction set, its most violated contact).
"""

from __future__ import annotations

import math
from pathlib import Path

from ..core.feasible_set import FeasibleSet
from ..core.metrics import csv_metrics
from .columns import NUMBER, PARTIAL_LINE, csv_field, number_index, stamp_text
from .rows import SampleRows

#: The record's kinds a CSV prints as a number (a flag as 0 or 1).
_NUMBER_KINDS = ("number", "flag", "count")


def _layout(feasible_set: FeasibleSet) -> tuple[int, int, bool]:
    """(numbers before the base source, numbers after it, a text column last) of the record's CSV:
    the writer's one format string per row is made from them."""
    found = csv_metrics(feasible_set)
    kinds = [m.kind for m in found.values()]
    base = list(found).index("base_orientation")
    before = sum(1 for kind in kinds[:base] if kind in _NUMBER_KINDS)
    after = len(number_index(feasible_set)) - before
    return before, after, "text" in kinds[base + 1:]


def write_csv(path: Path, rows: SampleRows, partial: str = "") -> None:
    """The per-sample CSV of ``rows`` (closed) at ``path``; ``partial``: why the bag's rows are not all
    of it (:meth:`~comanip_ros.bag.summary.AnalysisSummary.partial_note`), the first line then."""
    feasible_set = rows.feasible_set
    names = tuple(csv_metrics(feasible_set))
    before, after, text_last = _layout(feasible_set)
    friction = feasible_set is FeasibleSet.FRICTION  # its numbers are blank for the samples without one
    # t, stamp, status, contacts, the ellipsoid's numbers, the base source, then the feasible set's
    # (the friction set's as one text: blanks among them) and its most violated contact
    evaluated = "%.6f,%s,%s,%s," + ",".join([NUMBER] * before) + ",%s" + \
        ("%s" if friction else ("," + NUMBER) * after) + "\n"
    skipped = "%.6f,%s,%s" + "," * (len(names) - 3) + "\n"
    with open(path, "w", newline="") as f:
        if partial:
            f.write(PARTIAL_LINE + " ".join(partial.split()) + "\n")
        f.write(",".join(names) + "\n")
        all_numbers, labels = rows.closed_numbers(), rows.contact_labels()
        for start in range(0, len(rows.t), CHUNK):  # in chunks: the text of a long bag is never held whole
            end = start + CHUNK
            f.writelines(_lines(rows, start, all_numbers[start:end].tolist(), labels[start:end], evaluated, skipped,
                                before, friction, text_last))


#: Rows formatted and written at a time.
CHUNK = 4096


def _lines(rows: SampleRows, start: int, chunk: list, labels: list, evaluated: str, skipped: str, before: int,
           friction: bool, text_last: bool) -> list:
    """The CSV lines of the rows from ``start``, ``chunk`` their numbers (lists) and ``labels`` their contacts."""
    end = start + len(chunk)
    lines = []
    quoted: dict = {}
    violated = rows.most_violated
    for k, (t, stamp, status, contacts, numbers, base) in enumerate(zip(
            rows.t[start:end], rows.stamp[start:end], rows.status[start:end], labels, chunk, rows.base[start:end]),
            start):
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


__all__ = ["write_csv"]
