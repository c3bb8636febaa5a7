"""The options of a bag's analysis as one value (:class:`AnalysisOptions`), made once (by the command
line, or by :func:`~comanip_ros.bag.analysis.analyze_bag` from its keywords) and passed whole through
the analysis (analysis.py), the fleet (fleet.py, each bag's job) and the replay (replay.py).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..exceptions import BagError

#: The per-sample table's formats (``--format``).
TABLE_FORMATS = ("csv", "parquet")


@dataclass(frozen=True)
class AnalysisOptions:
    """How one bag is analysed; each field is checked when the value is made. :raises BagError:."""

    #: also write the node's output topics to this new bag (None: no output bag)
    write_bag: Optional[Path] = None
    #: processes in all: this one reads the bag, the others evaluate
    jobs: int = 1
    #: a progress bar on stderr
    progress: bool = False
    #: draw ``<name>.png``
    figure: bool = True
    #: the per-sample table and figure are ``<name>.csv`` (or ``.parquet``) and ``<name>.png``
    name: str = "comanip"
    #: with ``feasible_set: friction``, the friction set of every this many samples (1: every one)
    feasible_every: int = 1
    #: the per-sample table as ``csv`` or ``parquet``
    table_format: str = "csv"

    def __post_init__(self) -> None:
        if self.write_bag is not None:
            if not isinstance(self.write_bag, (str, os.PathLike)) or isinstance(self.write_bag, bytes) or \
                    not str(self.write_bag):
                raise BagError(f"write_bag must be a path, got {self.write_bag!r}")
            object.__setattr__(self, "write_bag", Path(self.write_bag))  # frozen: one canonical value
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1:
            raise BagError(f"jobs must be a whole number of processes, at least 1; got {self.jobs!r}")
        every = self.feasible_every
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise BagError(f"feasible_every must be a whole number of samples, at least 1; got {self.feasible_every!r}")
        name = self.name
        if not isinstance(name, str) or not name or name in (".", "..") or Path(name).name != name:
            raise BagError(f"name must be a plain file name (the CSV and figure are <name>.csv, <name>.png), "
                           f"got {name!r}")
        if self.table_format not in TABLE_FORMATS:
            raise BagError(f"table_format must be 'csv' or 'parquet', got {self.table_format!r}")

    @property
    def table_file(self) -> str:
        """The per-sample table's file name in the output folder."""
        return f"{self.name}.{self.table_format}"

    @property
    def figure_file(self) -> str:
        """The figure's file name in the output folder (written only with ``figure``)."""
        return f"{self.name}.png"

    def files(self) -> list[str]:
        """The files the analysis writes into its output folder."""
        return [self.table_file] + ([self.figure_file] if self.figure else [])


#: The options of a plain analysis: every field's default (frozen, so one value serves every default argument).
DEFAULTS = AnalysisOptions()

__all__ = ["AnalysisOptions", "DEFAULTS", "TABLE_FORMATS"]
