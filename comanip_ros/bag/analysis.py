"""``comanip analyze``: a rosbag2 recording through the pipeline, sample by sample, into tables and a figure.

One path, read in one direction: the bag read into time-ordered inputs (inputs.py) -> the replay
through the pipeline (replay.py: the preparation and the block evaluation, evaluation.py, here or in
worker processes, workers.py; with ``--write-bag`` the node's outputs written as it goes,
output_bag.py) -> one row per joint_states sample (rows.py) -> the writers: the CSV (csv_table.py,
in the columns and text of columns.py, the record's), or Parquet (tables.py), the summary
(summary.py) and the figure (figure.py). :func:`analyze_bag` checks the arguments and every output
place first, then runs them in that order.
"""

from __future__ import annotations

import gc
import os
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Optional, Union

from ..core.feasible_set import FeasibleSet
from ..exceptions import BagError, OutputError
from ..pipeline import PipelineConfig
from .columns import CSV_COLUMNS, csv_columns, stamp_text
from .csv_table import CsvTable
from .inputs import open_bag
from .options import DEFAULTS, AnalysisOptions
from .replay import replay_bag
from .rows import RowBlock, SampleRows
from .summary import AnalysisSummary, SummaryColumns, summarise
from .tables import ParquetTable


def analyze_bag(bag: Path, config: PipelineConfig, out_dir: Path, *, write_bag: Optional[Path] = None,
                jobs: int = 1, progress: bool = False, figure: bool = True, name: str = "comanip",
                feasible_every: int = 1, table_format: str = "csv") -> AnalysisSummary:
    """Analyse ``bag``; write ``<name>.csv`` (``<name>.parquet`` with ``table_format`` parquet:
    tables.py) and ``<name>.png`` into ``out_dir``. ``feasible_every`` N > 1 (the friction set of
    every Nth sample) needs ``feasible_set: friction``. The keywords are :class:`AnalysisOptions`'
    fields: this is :func:`analyze` with the options made from them.

    Every output place is checked before the analysis starts. :raises BagError: (the bag, an option),
    :raises OutputError: (an output place), :raises ModelError: (the URDF)."""
    options = AnalysisOptions(write_bag=write_bag, jobs=jobs, progress=progress, figure=figure, name=name,
                              feasible_every=feasible_every, table_format=table_format)
    return analyze(bag, config, out_dir, options)


def analyze(bag: Path, config: PipelineConfig, out_dir: Union[Path, OutputFolder],
            options: AnalysisOptions = DEFAULTS, *, keep_rows: bool = False) -> AnalysisSummary:
    """Analyse ``bag`` with ``options`` into ``out_dir``: a folder, or one prepared already
    (:func:`output_folder`: only the files it has not checked yet are checked). As :func:`analyze_bag`.

    The writers take the rows as the replay finishes them (rows.py): the table is written as it goes
    (into a file beside it, renamed once the analysis is done), the summary and the figure keep only
    the columns they need whole, and the summary's :attr:`~AnalysisSummary.rows` are those columns;
    ``keep_rows`` keeps every row there instead (a :class:`~comanip_ros.bag.rows.SampleRows`, closed:
    the tests and the benchmarks)."""
    from rosbags.rosbag2 import Reader

    if not isinstance(config, PipelineConfig):
        raise BagError(f"config must be a PipelineConfig (PipelineConfig.from_parameters(...)), "
                       f"not {type(config).__name__}")
    if not isinstance(options, AnalysisOptions):
        raise BagError(f"options must be an AnalysisOptions, not {type(options).__name__}")
    if options.feasible_every != 1 and config.feasible_set != FeasibleSet.FRICTION:  # a no-op: refused, not ignored
        raise BagError(f"feasible_every {options.feasible_every} picks the samples that get the friction set, but the "
                       f"parameters' feasible_set is {config.feasible_set}: set feasible_set: friction")
    if options.table_format == "parquet":  # a missing pyarrow is found now, not after the analysis
        from .tables import require_pyarrow

        require_pyarrow()
    bag = _path(bag, "bag")
    if not bag.exists():
        raise BagError(f"no bag at '{bag}'")
    if isinstance(out_dir, OutputFolder):
        folder = out_dir.require(options.files())
    else:
        folder = output_folder(_path(out_dir, "out_dir"), options.files())
    if options.write_bag is not None:
        options = replace(options, write_bag=check_new_bag(options.write_bag))
    config = replace(config, max_rate=0.0)
    thresholds = [("area_warn", config.area_warn), ("area_error", config.area_error)]
    if config.feasible_set in (FeasibleSet.TORQUE, FeasibleSet.FRICTION):
        thresholds += [("guaranteed_acceleration_warn", config.guaranteed_acceleration_warn),
                       ("guaranteed_acceleration_error", config.guaranteed_acceleration_error)]
    summary = AnalysisSummary(str(bag), thresholds={k: v for k, v in thresholds if v})
    reader = open_bag(Reader, bag)
    feasible_set = FeasibleSet(config.feasible_set)
    columns = SummaryColumns(feasible_set)
    sinks: list = [columns]
    figure_data = None
    if options.figure:
        from .figure import FigureData

        figure_data = FigureData(columns)
        sinks.append(figure_data)
    kept = None
    if keep_rows:
        kept = SampleRows(feasible=feasible_set is FeasibleSet.TORQUE,
                          friction_every=options.feasible_every if feasible_set is FeasibleSet.FRICTION else 0)
        sinks.append(kept)
    table = folder.path / options.table_file
    try:
        if options.table_format == "parquet":
            writer: Union[CsvTable, ParquetTable] = ParquetTable(table, feasible_set, bag=str(bag))
        else:
            writer = CsvTable(table, feasible_set)
    except OSError as exc:
        reader.close()
        raise OutputError(f"cannot write '{table}': {exc.strerror or exc}") from exc
    sinks.append(_Writing(writer, table))
    # The objects made so far (typestore, model, modules) live to the end: keep the collector's
    # full passes, frequent at 1 kHz of evaluations, from walking them all again and again.
    gc.freeze()
    try:
        try:
            replay_bag(reader, config, summary, options, sinks)
        finally:
            reader.close()
            gc.unfreeze()
        summarise(summary, columns)
        if kept is not None:
            kept.close()
        summary.rows = kept if kept is not None else columns
        try:  # a bag read only in part: its table says so (its metadata, the CSV's first line)
            if isinstance(writer, CsvTable):
                summary.csv = writer.finish(partial=summary.partial_note())
            else:
                summary.parquet = writer.finish(summary)
        except OSError as exc:
            raise OutputError(f"cannot write '{table}': {exc.strerror or exc}") from exc
    except BaseException:
        writer.discard()  # no table of a failed analysis (an earlier run's stays as it was)
        raise
    if figure_data is not None:
        from .figure import plot_analysis

        summary.figure = folder.path / options.figure_file
        try:
            title = bag.name + (f" (PARTIAL: {summary.samples_read} of {summary.samples_expected} joint_states read)"
                                if summary.partial else "")
            plot_analysis(summary.figure, figure_data, config, title=title)
        except OSError as exc:
            raise OutputError(f"cannot write '{summary.figure}': {exc.strerror or exc}") from exc
    return summary


class _Writing:
    """A table writer as a sink of the rows: a failed write is the table's :class:`OutputError`."""

    def __init__(self, writer, path: Path):
        self.writer, self.path = writer, path

    def take(self, block: RowBlock) -> None:
        try:
            self.writer.take(block)
        except OSError as exc:
            raise OutputError(f"cannot write '{self.path}': {exc.strerror or exc}") from exc


def _path(value, name: str) -> Path:
    if isinstance(value, (str, os.PathLike)) and not isinstance(value, bytes) and str(value):
        return Path(value)
    raise BagError(f"{name} must be a path, got {value!r}")


@dataclass(frozen=True)
class OutputFolder:
    """An output folder made and found writable, and the files in it found writable (``files``):
    :func:`output_folder` makes it; a caller that has one hands it on, so that the folder is
    prepared once (the demo, a fleet's bag)."""

    path: Path
    files: frozenset = frozenset()

    def require(self, files: Iterable[str]) -> OutputFolder:
        """This folder with ``files`` checked too (those it has not checked yet). :raises OutputError:."""
        todo = [name for name in files if name not in self.files]
        if not todo:
            return self
        _check_files(self.path, todo)
        return OutputFolder(self.path, self.files | frozenset(todo))


def output_folder(path: Path, files: Iterable[str] = ()) -> OutputFolder:
    """Create the output folder ``path`` if needed and check that it and ``files`` in it can be
    written, before any work. :raises OutputError: naming the place and the reason."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"output folder '{path}' is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocker = next((p for p in reversed(path.parents) if p.exists() and not p.is_dir()), None)
        raise OutputError(f"cannot create the output folder '{path}': '{blocker or path}' is a file") from None
    except OSError as exc:
        raise OutputError(f"cannot create the output folder '{path}': {exc.strerror or exc}") from exc
    try:  # os.access is not enough (root, read-only or special file systems): try it
        fd, probe = tempfile.mkstemp(prefix=".comanip-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"output folder '{path}' is not writable: {exc.strerror or exc}") from exc
    files = list(files)
    _check_files(path, files)
    return OutputFolder(path, frozenset(files))


def _check_files(path: Path, files: Iterable[str]) -> None:
    """Each of ``files`` in the folder ``path`` can be written (a new file, or an existing one kept as
    it is). :raises OutputError:."""
    for name in files:
        target = path / name
        if target.is_dir():
            raise OutputError(f"cannot write '{target}': it is a folder")
        if target.exists():
            try:
                open(target, "ab").close()  # appends nothing: the file is kept as it is
            except OSError as exc:
                raise OutputError(f"cannot write '{target}': {exc.strerror or exc}") from exc


def prepare_output_dir(path: Path, files: Iterable[str] = ()) -> Path:
    """:func:`output_folder`'s path (the study and the figures, which hand on no folder)."""
    return output_folder(path, files).path


def check_new_bag(path: Path) -> Path:
    """``path`` can be a new output bag: it does not exist and its nearest existing parent is a
    writable folder. :raises OutputError:."""
    path = Path(path)
    if path.exists() or path.is_symlink():
        raise OutputError(f"output bag '{path}' exists already")
    parent = next((p for p in path.absolute().parents if p.exists()), None)
    if parent is None or not parent.is_dir():
        raise OutputError(f"cannot create the output bag '{path}': '{parent}' is a file")
    try:
        fd, probe = tempfile.mkstemp(prefix=".comanip-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"cannot create the output bag '{path}': '{parent}' is not writable: "
                          f"{exc.strerror or exc}") from exc
    return path


__all__ = ["AnalysisOptions", "AnalysisSummary", "BagError", "CSV_COLUMNS", "OutputError", "OutputFolder", "analyze",
           "analyze_bag", "check_new_bag", "csv_columns", "output_folder", "prepare_output_dir", "stamp_text"]
