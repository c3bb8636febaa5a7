"""``comanip study SPEC.yaml [--out DIR] [--clip] [--no-figure]``: a design study from the command line.

:func:`register` adds the ``study`` subcommand to the ``comanip`` parser's subparsers
(``comanip_ros.cli.main.build_parser``); ``main`` runs ``args.func(args)`` and turns a
:class:`~comanip_ros.exceptions.ComanipError` into one line ``comanip: error: ...`` and exit code 2.
The study file and the output folder are checked before any evaluation; an earlier run's outputs in the
folder are removed then (a study that fails after that leaves none that would pass for its own).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from pathlib import Path

OUTPUT_PREFIX = "study_"


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``study`` subcommand to ``subparsers`` (what ``add_subparsers`` returned); returns its parser."""
    parser = subparsers.add_parser(
        "study", help="a design study: compare postures, robots and parameters (a YAML study file)",
        description="Evaluate every case of a study file (named postures, or sweeps of joints, torque-limit "
                    "and link mass scales, contact sets) and write study.csv, study.png and summary.txt "
                    "(the best and worst case of each metric). Examples: the examples/ folder.")
    parser.add_argument("spec", help="the study file (YAML)")
    parser.add_argument("--out", help=f"output folder (default: {OUTPUT_PREFIX}<the study's name>)")
    parser.add_argument("--clip", action="store_true",
                        help="clip joint values to the URDF limits (default: as the file says, else warn)")
    parser.add_argument("--no-figure", action="store_true", help="do not draw study.png")
    parser.set_defaults(func=run_study_command)
    return parser


def run_study_command(args: argparse.Namespace) -> int:
    """The ``study`` subcommand: returns the exit code (0); errors are raised as ``ComanipError``."""
    from ..bag.analysis import prepare_output_dir
    from ..bag.fleet import remove_stale
    from .evaluate import evaluate_study
    from .outputs import CSV_NAME, FIGURE_NAME, SUMMARY_NAME, summary_text, write_outputs
    from .spec import StudyWarning, load_spec

    spec = load_spec(Path(args.spec), clip=True if args.clip else None)
    files = [CSV_NAME, SUMMARY_NAME] + ([] if args.no_figure else [FIGURE_NAME])
    out = prepare_output_dir(Path(args.out) if args.out else Path(f"{OUTPUT_PREFIX}{spec.name}"), files)
    # As `comanip analyze` does: an earlier run's outputs would pass for this one's (its study.png beside
    # a --no-figure CSV, its CSV and summary after this study failed).
    remove_stale(out, (), (CSV_NAME, SUMMARY_NAME, FIGURE_NAME))
    if not args.no_figure:  # missing, matplotlib is reported now (main names the extra), not after the work
        importlib.import_module("matplotlib")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = evaluate_study(spec)
    # The study's warnings are lines of the summary; any other is shown once.
    others = dict.fromkeys(str(w.message) for w in caught if not issubclass(w.category, StudyWarning)
                           and str(w.message) not in result.warnings)
    for message in others:
        print(f"comanip: warning: {' '.join(message.split())}", file=sys.stderr)
    write_outputs(result, out, figure=not args.no_figure)
    print(summary_text(result))
    print(f"\nresults in {out.resolve()}: {', '.join(files)}")
    return 0


__all__ = ["register", "run_study_command"]
