"""The per-sample table's columns and their text, from the record of results (core/metrics.py): one
place for the CSV writer (csv_table.py), the Parquet writer (tables.py), the rows (rows.py), the
summary, the figure and the fleet's records.

A per-sample row is ``t`` (s since the bag's start), ``stamp`` (the header stamp), ``status`` (ok, or
why the sample was not evaluated), ``contacts`` (frames joined by ``|``), the ellipsoid's 12 numbers
(r1 r2 r3, the axes' quaternion, the centre in the output frame, the horizontal area, the volume),
``base_orientation`` (the base state's source), then the feasible set's numbers when asked for:
:data:`FEASIBLE_NUMBERS` (``feasible_set: torque``) or :data:`FRICTION_NUMBERS` and
``friction_most_violated`` (``feasible_set: friction``). The columns and their order are the record's
(:func:`~comanip_ros.core.metrics.csv_columns`); a number's position in
:attr:`SampleRows.numbers <comanip_ros.bag.rows.SampleRows.numbers>` is :func:`number_index`'s, never
an offset written by hand. In the CSV every number has 9 significant digits (``t`` microseconds), a
stamp is exact decimal seconds, a text field is quoted as the csv module quotes it, and what is
unknown is blank.
"""

from __future__ import annotations

import csv
import io
from functools import lru_cache
from typing import Union

from ..core import metrics
from ..core.feasible_set import FeasibleSet

#: The columns of every per-sample table (``feasible_set: none``), in order; with ``torque`` the
#: torque-limit set's columns follow (FEASIBLE_NUMBERS), with ``friction`` the friction set's
#: (FRICTION_NUMBERS, then friction_most_violated).
CSV_COLUMNS = metrics.csv_columns(FeasibleSet.NONE)
#: The ellipsoid's numbers: the first columns of the numbers array, whatever the feasible set.
ELLIPSOID_NUMBERS = metrics.number_columns(FeasibleSet.NONE)


def set_numbers(feasible_set: Union[FeasibleSet, str]) -> tuple[str, ...]:
    """The numbers the feasible set adds after the ellipsoid's (in the numbers array and the CSV)."""
    return metrics.number_columns(feasible_set)[len(ELLIPSOID_NUMBERS):]


#: The torque-limit set's CSV numbers (``feasible_set: torque``), after the ellipsoid's.
FEASIBLE_NUMBERS = set_numbers(FeasibleSet.TORQUE)
#: The friction set's CSV numbers (``feasible_set: friction``, the samples ``--feasible-every`` picks; empty 0/1),
#: then its text column ``friction_most_violated``.
FRICTION_NUMBERS = set_numbers(FeasibleSet.FRICTION)


def csv_columns(feasible_set: Union[FeasibleSet, str] = FeasibleSet.NONE) -> tuple[str, ...]:
    """The CSV's (and the Parquet table's) columns with ``feasible_set``, in order (the record's)."""
    return metrics.csv_columns(feasible_set)


@lru_cache(maxsize=None)
def _index(feasible_set: FeasibleSet) -> tuple[tuple[str, int], ...]:
    return tuple(metrics.number_index(feasible_set).items())


def number_index(feasible_set: Union[FeasibleSet, str] = FeasibleSet.NONE) -> dict[str, int]:
    """``{column: its position in the numbers array}`` with ``feasible_set`` (the record's order)."""
    return dict(_index(FeasibleSet(feasible_set)))


def column(name: str) -> str:
    """The per-sample table's column of the record's scalar metric ``name`` (its name: the table uses the
    record's names since issue 27). :raises KeyError: no such metric in the CSV."""
    m = metrics.metric(name)
    if m.csv is None or len(m.csv.names) != 1:
        raise KeyError(f"metric '{name}' has no one column in the per-sample table")
    return m.csv.names[0]


def stamp_text(ns) -> str:
    """A header stamp (int nanoseconds from sec and nanosec) as exact decimal seconds; blank
    when unknown (an undecodable message), as the other unknown fields (a null in the Parquet table)."""
    if ns is None:
        return ""
    if ns < 0:
        return "-%d.%09d" % divmod(-ns, 1_000_000_000)
    return "%d.%09d" % divmod(ns, 1_000_000_000)


def csv_field(text: str) -> str:
    """``text`` quoted as the csv module quotes a field (frame names may hold commas or quotes)."""
    if not any(ch in text for ch in ',"\r\n'):
        return text
    out = io.StringIO()
    csv.writer(out, lineterminator="").writerow([text])
    return out.getvalue()


#: A number's text in the CSVs (the per-sample one and the summary records): 9 significant digits.
NUMBER = "%.9g"


#: The first line of the per-sample CSV of a bag read only in part, before the header (a comment:
#: ``pandas.read_csv(path, comment="#")``); a whole bag's CSV starts with the header.
PARTIAL_LINE = "# partial: "


__all__ = ["CSV_COLUMNS", "ELLIPSOID_NUMBERS", "FEASIBLE_NUMBERS", "FRICTION_NUMBERS", "NUMBER", "PARTIAL_LINE",
           "column", "csv_columns", "csv_field", "number_index", "set_numbers", "stamp_text"]
