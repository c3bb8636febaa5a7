"""The per-sample table's columns and their text: one place for the CSV writer, the Parquet writer
(tables.py), the figure and the fleet's records.

A per-sample row is ``t`` (s since the bag's start), ``stamp`` (the header stamp), ``status`` (ok, or
why the sample was not evaluated), ``contacts`` (frames joined by ``|``), the ellipsoid's 12 numbers
(r1 r2 r3, the axes' quaternion, the centre in the output frame, the horizontal area, the volume),
``base_orientation`` (the base state's source), then the feasible set's numbers when asked for:
:data:`FEASIBLE_NUMBERS` (``feasible_set: torque``) or :data:`FRICTION_NUMBERS` and
``friction_most_violated`` (``feasible_set: friction``). In the CSV every number has 9 significant
digits (``t`` microseconds), a stamp is exact decimal seconds, a text field is quoted as the csv
module quotes it, and what is unknown is blank.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .rows import SampleRows

CSV_COLUMNS = ("t", "stamp", "status", "contacts", "r1", "r2", "r3", "axes_qx", "axes_qy", "axes_qz", "axes_qw",
               "center_x", "center_y", "center_z", "horizontal_area", "volume", "base_orientation")
#: With ``feasible_set: torque``, the torque-limit set's columns follow (FEASIBLE_NUMBERS); with
#: ``friction``, the friction set's (FRICTION_NUMBERS, then friction_most_violated).

#: The torque-limit set's CSV numbers (``feasible_set: torque``), after the ellipsoid's.
FEASIBLE_NUMBERS = ("feasible_area", "guaranteed_acceleration", "level_cut_area", "level_cut_guaranteed_acceleration",
                    "s_in", "s_out")
#: The friction set's CSV numbers (``feasible_set: friction``, the samples ``--feasible-every`` picks; empty 0/1),
#: then its text column ``friction_most_violated``.
FRICTION_NUMBERS = ("friction_area", "friction_guaranteed_acceleration", "friction_level_cut_area",
                    "friction_level_cut_guaranteed_acceleration", "friction_empty")


def csv_columns(feasible: bool, friction: bool = False) -> tuple:
    """The CSV's columns (with the torque-limit set's when ``feasible``, the friction set's when ``friction``)."""
    return CSV_COLUMNS + (FEASIBLE_NUMBERS if feasible else ()) + \
        (FRICTION_NUMBERS + ("friction_most_violated",) if friction else ())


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


def write_csv(path: Path, rows: SampleRows, partial: str = "") -> None:
    """The per-sample CSV of ``rows`` (closed) at ``path``; ``partial``: why the bag's rows are not all
    of it (:meth:`~comanip_ros.bag.summary.AnalysisSummary.partial_note`), the first line then."""
    friction = bool(rows.friction_every)
    extra = len(FEASIBLE_NUMBERS) if rows.feasible else (len(FRICTION_NUMBERS) if friction else 0)
    # the ellipsoid's 12 numbers, the base source, then the feasible set's (and its most violated contact)
    evaluated = "%.6f,%s,%s,%s," + ",".join([NUMBER] * 12) + ",%s" + ("%s" if friction else ("," + NUMBER) * extra) \
        + "\n"
    skipped = "%.6f,%s,%s,,," + "," * (11 + extra + friction) + "\n"
    lines = [PARTIAL_LINE + " ".join(partial.split()) + "\n"] if partial else []
    lines.append(",".join(csv_columns(rows.feasible, friction)) + "\n")
    quoted: dict = {}
    violated = rows.most_violated
    for k, (t, stamp, status, contacts, numbers, base) in enumerate(zip(
            rows.t, rows.stamp, rows.status, rows.contact_labels(), rows.numbers.tolist(), rows.base)):
        if status == "ok":
            label = quoted.get(contacts)
            if label is None:
                label = quoted[contacts] = csv_field(contacts)
            if friction:  # samples without a friction set leave its columns blank
                tail = "".join("," if math.isnan(x) else "," + NUMBER % x for x in numbers[12:])
                lines.append(evaluated % (t, stamp_text(stamp), status, label, *numbers[:12], base,
                                          tail + "," + csv_field(violated.get(k, ""))))
            else:
                lines.append(evaluated % (t, stamp_text(stamp), status, label, *numbers[:12], base, *numbers[12:]))
        else:
            lines.append(skipped % (t, stamp_text(stamp), status))
    with open(path, "w", newline="") as f:
        f.writelines(lines)


__all__ = ["CSV_COLUMNS", "FEASIBLE_NUMBERS", "FRICTION_NUMBERS", "NUMBER", "PARTIAL_LINE", "csv_columns", "csv_field",
           "stamp_text", "write_csv"]
