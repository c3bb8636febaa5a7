"""Tables written as files: the per-sample table as Parquet (``--format parquet``; the CSV is
csv_table.py's, with the same columns: columns.py's, the record's; :class:`ParquetTable` writes it a
row group per block of rows as the replay hands them on), and the summary records (a bag's
summary row, the fleet's rows, its worst moments) as CSV, in the per-sample CSV's text (columns.py),
or Parquet.

The Parquet per-sample table has the CSV's columns, typed: ``t`` float64 (s since the bag's start,
not rounded to the CSV's microseconds), ``stamp`` int64 nanoseconds (the header stamp exactly as
:class:`~comanip_ros.bag.rows.SampleRows` holds it; null when unknown), ``status``, ``contacts``,
``base_orientation`` and ``friction_most_violated`` strings, every number float64, ``friction_empty``
bool. Where the CSV leaves a field blank the table has a null: the numbers, contacts and base source
of a sample that was not evaluated, and the friction set's columns of a sample without one.
``contacts`` is ``""`` for an evaluated sample without contact (null: not evaluated).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Optional, Sequence

import numpy as np

from ..core.feasible_set import FeasibleSet
from ..core.metrics import csv_metrics
from .columns import NUMBER, csv_field, number_index, stamp_text
from .csv_table import part_path, replace_whole
from .extras import require
from .rows import RowBlock, SampleRows

if TYPE_CHECKING:
    from .summary import AnalysisSummary

#: A record column: (name, kind), kind one of "str", "int", "float", "stamp" (int nanoseconds: exact
#: decimal seconds in a CSV, as the per-sample CSV prints them; int64 in Parquet).
Column = tuple


def require_pyarrow():
    """pyarrow and pyarrow.parquet; :raises MissingExtraError: naming the ``parquet`` extra."""
    pa = require("pyarrow", "parquet", "--format parquet")
    pq = require("pyarrow.parquet", "parquet", "--format parquet")
    return pa, pq


def _block_table(block: RowBlock):
    """The per-sample table of ``block``'s rows as a pyarrow Table (no metadata), the CSV's columns in its order."""
    pa, _ = require_pyarrow()
    n = len(block)
    ok = block.ok()
    skipped = ~ok
    labels = block.labels()
    numbers = block.numbers
    feasible_set = block.feasible_set
    index = number_index(feasible_set)
    given = {
        "t": pa.array(np.asarray(block.t, dtype=np.float64)),
        "stamp": pa.array(block.stamp, type=pa.int64()),  # Python ints: exact, None -> null
        "status": pa.array(block.status, type=pa.string()),
        "contacts": pa.array([label if good else None for label, good in zip(labels, ok.tolist())], type=pa.string()),
        "base_orientation": pa.array([b if good else None for b, good in zip(block.base, ok.tolist())],
                                     type=pa.string()),
    }
    if feasible_set is FeasibleSet.FRICTION:
        violated = [None] * n
        for k, frame in block.most_violated.items():
            violated[k] = frame
        given["friction_most_violated"] = pa.array(violated, type=pa.string())
    columns = {}
    for name, m in csv_metrics(feasible_set).items():  # the CSV's columns, in its order
        if name in given:
            columns[name] = given[name]
            continue
        values = numbers[:, index[name]]
        # null where the CSV is blank: a sample not evaluated; the friction set's numbers of a sample without one
        mask = np.isnan(values) if m.feasible_set is FeasibleSet.FRICTION else skipped
        columns[name] = pa.array(values > 0.5, mask=mask) if m.kind == "flag" else pa.array(values, mask=mask)
    return pa.table(columns)


def _metadata(bag: str, summary: Optional[AnalysisSummary]) -> dict:
    """The table's schema metadata ``comanip`` (JSON): the bag, the units and, with the analysis'
    ``summary``, whether the bag was read whole."""
    about: dict[str, object] = {"bag": bag, "t": "s since the bag's start", "stamp": "header stamp, int64 ns",
                                "units": "m/s^2, (m/s^2)^2, (m/s^2)^3"}
    if summary is not None:
        about.update(partial=summary.partial, partial_note=summary.partial_note() or None,
                     samples_read=summary.samples_read, samples_expected=summary.samples_expected)
    return {"comanip": json.dumps(about)}


def sample_table(rows: SampleRows, bag: str = "", summary: Optional[AnalysisSummary] = None):
    """The per-sample table of ``rows`` (a whole table, closed) as a pyarrow Table, the CSV's columns
    in its order. Its schema metadata ``comanip`` (JSON) names the bag and the units and, with the
    analysis' ``summary``, says whether the bag was read whole: ``partial`` (bool), ``partial_note``,
    and the joint_states messages read and expected (``samples_read``, ``samples_expected``)."""
    return _block_table(rows.block()).replace_schema_metadata(_metadata(bag, summary))


class ParquetTable:
    """The per-sample table at ``path`` as Parquet, a row group per block as the blocks come
    (:meth:`take`), into ``.<name>.part`` beside it; :meth:`finish` writes the table at ``path`` from
    it with the schema metadata known only at the end (:func:`sample_table`'s), a row group at a
    time; :meth:`discard` removes what was written."""

    def __init__(self, path: Path, feasible_set: FeasibleSet, bag: str = ""):
        require_pyarrow()
        self.path, self.part, self.bag = Path(path), part_path(path), bag
        self.feasible_set = FeasibleSet(feasible_set)
        self.writer: Any = None  # a pyarrow.parquet.ParquetWriter from the first block

    def take(self, block: RowBlock) -> None:
        """The rows of ``block`` (the next ones), a row group. :raises OSError:."""
        _, pq = require_pyarrow()
        table = _block_table(block)
        if self.writer is None:
            self.writer = pq.ParquetWriter(str(self.part), table.schema)
        self.writer.write_table(table)

    def finish(self, summary: Optional[AnalysisSummary] = None) -> Path:
        """The table made whole at :attr:`path`, its metadata from ``summary``. :raises OSError:."""
        _, pq = require_pyarrow()
        if self.writer is None:  # no row: the empty table's schema
            empty = SampleRows(feasible=self.feasible_set is FeasibleSet.TORQUE,
                               friction_every=1 if self.feasible_set is FeasibleSet.FRICTION else 0)
            empty.close()
            self.take(empty.block())
        writer, self.writer = self.writer, None
        writer.close()
        part = pq.ParquetFile(str(self.part))
        try:
            schema = part.schema_arrow.with_metadata(_metadata(self.bag, summary))

            def write(whole: Path) -> None:
                with pq.ParquetWriter(str(whole), schema) as out:
                    for group in range(part.num_row_groups):
                        out.write_table(part.read_row_group(group).replace_schema_metadata(schema.metadata))

            replace_whole(self.path, write)
        finally:
            part.close()
        os.unlink(self.part)
        return self.path

    def discard(self) -> None:
        """Remove what was written (an analysis that failed): the table at :attr:`path` is untouched."""
        writer, self.writer = self.writer, None
        if writer is not None:
            try:
                writer.close()
            except OSError:
                pass
        try:
            os.unlink(self.part)
        except FileNotFoundError:
            pass


def write_samples(path: Path, rows: SampleRows, bag: str = "", summary: Optional[AnalysisSummary] = None) -> Path:
    """Write the per-sample table of ``rows`` to ``path`` (Parquet, :func:`sample_table`); ``path``."""
    _, pq = require_pyarrow()
    pq.write_table(sample_table(rows, bag, summary), str(path))
    return Path(path)


def record_columns(records: Sequence[dict], order: Sequence[Column]) -> list:
    """The columns of ``order`` that any of ``records`` has (a column of every record stays even when
    all its values are None)."""
    present: set[str] = set()
    for record in records:
        present.update(record)
    return [(name, kind) for name, kind in order if name in present]


def write_records_parquet(path: Path, records: Sequence[dict], columns: Sequence[Column]) -> Path:
    """``records`` (dicts; a missing key or None is null) as a typed Parquet table of ``columns``."""
    pa, pq = require_pyarrow()
    types = {"str": pa.string(), "int": pa.int64(), "float": pa.float64(), "stamp": pa.int64()}
    arrays = {name: pa.array([r.get(name) for r in records], type=types[kind]) for name, kind in columns}
    schema = pa.schema([(name, types[kind]) for name, kind in columns])
    pq.write_table(pa.table(arrays, schema=schema), str(path))
    return Path(path)


def _field(value, kind: str) -> str:
    """A record's value as the per-sample CSV writes its fields (columns.py)."""
    if value is None:
        return ""
    if kind == "str":
        return csv_field(str(value))
    if kind == "int":
        return "%d" % value
    if kind == "stamp":
        return stamp_text(value)
    return NUMBER % value


def write_records_csv(path: Path, records: Iterable[dict], columns: Sequence[Column]) -> Path:
    """``records`` as CSV: a header of the column names, numbers as the per-sample CSV prints them
    (9 significant digits), None blank."""
    lines = [",".join(name for name, _ in columns) + "\n"]
    for record in records:
        lines.append(",".join(_field(record.get(name), kind) for name, kind in columns) + "\n")
    with open(path, "w", newline="") as f:
        f.writelines(lines)
    return Path(path)


def write_records(path: Path, records: Sequence[dict], columns: Sequence[Column], table_format: str) -> Path:
    """``records`` to ``path`` as ``table_format`` (csv or parquet)."""
    if table_format == "parquet":
        return write_records_parquet(path, records, columns)
    return write_records_csv(path, records, columns)


def read_table(path: Path) -> Optional[object]:
    """A Parquet file as a pyarrow Table (for the tests and the benchmark)."""
    _, pq = require_pyarrow()
    return pq.read_table(str(path))


__all__ = ["ParquetTable", "require_pyarrow", "sample_table", "write_samples", "record_columns", "write_records",
           "write_records_csv", "write_records_parquet", "read_table"]
