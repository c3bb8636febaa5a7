"""``comanip``: the command line (no ROS needed).

- ``comanip demo``: the main job on a built-in default: a Talos weight shift synthesised, written as
  a real bag and analysed; CSV, figure and summary are left in the output folder.
- ``comanip analyze BAG --config ROBOT.yaml``: analyse a rosbag2 recording (mcap or sqlite3); several
  bags, a folder of bags or a glob: a fleet (bag/fleet.py), each bag into its own folder, and the fleet's
  summary; ``--executor`` runs the bags on a dask.distributed cluster. A fleet in which some bag failed
  (reported in its summary, the others analysed) exits with code 1; a bag read only in part (a damaged
  chunk skipped, its results marked partial), or a fleet with such a bag and none failed, with 4.
- ``comanip robots``: the ellipsoid of each built-in robot standing on its feet.
- ``comanip figures``: the paper's figures (1 to 4) drawn from this package's computations.
- ``comanip study SPEC.yaml``: a design study (named postures or sweeps) from a YAML file: CSV, figure, summary.

Errors (unreadable or corrupt bag, missing topic or joint, bad parameter or argument, an output
place that cannot be written) print one line ``comanip: error: ...`` and exit with code 2, before
any work where they can be known before it; nothing ends in a traceback unless ``--verbose`` asks
for it. A reader that closes the output early (``comanip robots | head -1``) ends the command
quietly (exit code 141, as a SIGPIPE would); SIGTERM ends it and every process it started (143).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import shutil
import signal
import sys
from pathlib import Path

from ..core.feasible_set import FeasibleSet
from ..core.robots import PRESETS, preset
from ..exceptions import ComanipError, OutputError
from ..paper.figures import FIGURES as FIGURE_NUMBERS
from ..study.cli import register as register_study

LOG = logging.getLogger(__name__)

#: Bounds of ``comanip demo``: the synthesis and the analysis must end in reasonable time.
MAX_DEMO_DURATION = 600.0  # s
MAX_DEMO_RATE = 2000.0  # Hz
MAX_DEMO_SAMPLES = 240_000  # duration x rate: 2 min at 2 kHz, 10 min at 400 Hz

#: ``comanip analyze``'s exit code when a bag (no fleet's bag failing) was read only in part: its
#: results are those of what could be read, marked partial.
PARTIAL = 4

_DEMO_BAG_FILES = (".mcap", ".db3", ".yaml", ".db3-shm", ".db3-wal")
_DEMO_STORAGES = ("mcap", "sqlite3")
#: ``comanip figures``' panel lines.
FIGURES_TEXT = "figures.txt"


def _max_jobs() -> int:
    return max(8, 2 * (os.cpu_count() or 1))


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line ``comanip: error: ...`` (exit code 2), not a usage block."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        _error_line(f"{message} (see '{self.prog} --help')")
        raise SystemExit(2)


def _error_line(message: object) -> None:
    print(f"comanip: error: {' '.join(str(message).split())}", file=sys.stderr)


def _positive_number(upper: float, unit: str):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value) or value <= 0.0 or value > upper:
            raise argparse.ArgumentTypeError(f"must be a number in (0, {upper:g}] {unit}, got {text!r}")
        return value

    return parse


def _whole_number(upper: int, unit: str):
    """argparse type: a whole number of ``unit`` from 1 to ``upper``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number of {unit}, got {text!r}") from None
        if not 1 <= value <= upper:
            raise argparse.ArgumentTypeError(f"must be between 1 and {upper} {unit}, got {text!r}")
        return value

    return parse


def _executor(text: str):
    from ..bag.fleet import Executor

    try:
        return Executor.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _check_feasible_every(every: int, configs: dict) -> None:
    """``--feasible-every N`` picks the samples that get the friction set: refused (it would do
    nothing, silently) unless some parameter file (``configs``: file -> PipelineConfig) has
    ``feasible_set: friction``. :raises BagError:."""
    from ..exceptions import BagError

    if every == 1 or any(c.feasible_set == FeasibleSet.FRICTION for c in configs.values()):
        return
    which = ", ".join(f"{f} has feasible_set {c.feasible_set}" for f, c in configs.items())
    raise BagError(f"--feasible-every {every} picks the samples that get the friction set, but {which}: set "
                   f"feasible_set: friction in the parameter file (or leave --feasible-every out)")


def _analysis_options(args: argparse.Namespace):
    """``comanip analyze``'s options of a bag's analysis, made once (bag/options.py)."""
    from ..bag.options import AnalysisOptions

    return AnalysisOptions(write_bag=args.write_bag, jobs=args.jobs or 1,
                           progress=not args.quiet and sys.stderr.isatty(), figure=not args.no_figure,
                           feasible_every=args.feasible_every, table_format=args.format)


def _analyze(args: argparse.Namespace) -> int:
    from ..bag import fleet

    options = _analysis_options(args)
    if args.executor is None and fleet.single_bag(args.bag):  # one bag: as it always was
        bag = fleet.FleetBag(Path(args.bag[0]), Path(args.bag[0]).name)
        config_file = fleet.choose_configs(args.config, [bag])[bag.label]
        config = fleet.load_configs([config_file])[config_file]
        _check_feasible_every(args.feasible_every, {config_file: config})
        summary = fleet.analyse_one(bag.path, config, Path(args.out), options, config_file=config_file)
        print(summary.format())
        return PARTIAL if summary.partial else 0  # a result of part of the bag is not the bag's
    return _analyze_fleet(args, fleet, options)


def _analyze_fleet(args: argparse.Namespace, fleet, options) -> int:
    """Several bags (bag/fleet.py): every argument, file and dependency checked before the first bag;
    ``options``: the command's analysis options, each bag's (one process per bag, no progress bar)."""
    from dataclasses import replace

    from ..bag.analysis import prepare_output_dir

    executor = args.executor or fleet.Executor()
    if args.write_bag:
        raise OutputError("--write-bag writes one output bag: it takes one bag, not a fleet")
    if executor.kind != "local" and args.jobs is not None:
        raise fleet.ExecutorError(f"--jobs is the local, engine-free way; with --executor {executor.kind} the "
                                  f"cluster's workers share the bags (local-dask:N for N workers)")
    bags = fleet.find_bags(args.bag, must_exist=executor.kind != "dask")
    # Every file given is read, also one whose glob matches no bag: a mistake in it is one now.
    configs = fleet.load_configs([fleet.ConfigChoice.parse(c).path for c in args.config])
    files = fleet.choose_configs(args.config, bags)
    _check_feasible_every(args.feasible_every, {f: configs[f] for f in dict.fromkeys(files.values())})
    out_files = fleet.fleet_output_files(args.format, not args.no_figure)
    for b in bags:  # a bag's own folder must not be one of the fleet's files, found only at the end
        if b.label.split("/")[0] in out_files:
            raise OutputError(f"bag '{b.label}' would have its output folder at the fleet's file "
                              f"'{b.label.split('/')[0]}' in --out: rename the bag or analyse it apart")
    if args.format == "parquet":
        from ..bag.tables import require_pyarrow

        require_pyarrow()
    fleet.check_executor(executor)
    # Absolute, as the bags' paths: a Dask worker's working folder is not this one's.
    out = prepare_output_dir(Path(args.out).absolute(), out_files)
    def bag_options(config):  # a mixed fleet: every Nth sample of the bags whose parameters have the friction set
        return replace(options, jobs=1, progress=False,
                       feasible_every=args.feasible_every if config.feasible_set == FeasibleSet.FRICTION else 1)

    jobs = [fleet.BagJob(bag=str(b.path), label=b.label, out_dir=str(out / b.label), config=configs[files[b.label]],
                         config_file=str(Path(files[b.label]).absolute()), options=bag_options(configs[files[b.label]]),
                         worst=args.worst) for b in bags]
    done = [0]

    def progress(outcome) -> None:
        done[0] += 1
        if not args.quiet:
            what = f"{outcome.row.get('samples_read', 0)} samples" if outcome.ok else f"FAILED: {outcome.reason}"
            if outcome.ok and outcome.row.get("status") == "partial":
                what += f" (PARTIAL: {outcome.row.get('reason')})"
            print(f"comanip: [{done[0]}/{len(jobs)}] {outcome.label}: {what} ({outcome.seconds:.1f} s)",
                  file=sys.stderr, flush=True)

    if not args.quiet:
        print(f"comanip: {len(jobs)} bags on {executor.describe()}", file=sys.stderr, flush=True)
    outcomes = fleet.run_fleet(jobs, executor, processes=args.jobs or 1, on_outcome=progress)
    report = fleet.write_fleet(out, outcomes, args.format, worst=args.worst, figure=not args.no_figure)
    print(report.text)
    # The summary is written; some bag failed (its row says why), or some was read only in part.
    return 1 if report.failed else PARTIAL if report.partial else 0


def _remove_previous(path: Path, what: str, in_the_way: bool = True) -> None:
    """Remove a previous demo bag at ``path``. Anything else there is refused when it is ``in_the_way``
    of what this run writes, else left alone (it is not the demo's)."""
    if not path.exists() and not path.is_symlink():
        return
    if path.is_symlink() or not path.is_dir():
        if not in_the_way:
            return
        raise OutputError(f"'{path}' is in the way of the demo's {what} and is not one: remove or move it")
    # A bag's files only (metadata.yaml may be missing: a demo killed while it wrote its bag).
    if not all(e.is_file() and e.name.endswith(_DEMO_BAG_FILES) for e in path.iterdir()):
        if not in_the_way:
            return
        raise OutputError(f"'{path}' is in the way of the demo's {what} and does not look like a bag: "
                          f"remove or move it")
    shutil.rmtree(path)


def _demo(args: argparse.Namespace) -> int:
    from ..bag.analysis import output_folder
    from ..bag.demo import TALOS_PARAMETERS, demo_bag_name, write_demo_bag
    from ..bag.fleet import analyse_one, one_bag_files
    from ..bag.options import AnalysisOptions
    from ..pipeline import PipelineConfig

    config = PipelineConfig.from_parameters(TALOS_PARAMETERS)
    output_bag = Path(args.out) / "comanip_outputs"
    options = AnalysisOptions(write_bag=output_bag if args.write_bag else None,
                              progress=not args.quiet and sys.stderr.isatty())
    folder = output_folder(Path(args.out), one_bag_files(options))  # once: the analysis is handed it
    out = folder.path
    bag = out / demo_bag_name(args.storage)
    # Only now, every argument and place checked: this run's bags, and an earlier run's that it does
    # not write (its other storage's bag, its output bag) which would pass for this run's.
    for storage in _DEMO_STORAGES:
        _remove_previous(out / demo_bag_name(storage), "bag", in_the_way=storage == args.storage)
    _remove_previous(output_bag, "output bag", in_the_way=args.write_bag)
    print(f"synthesising {args.duration:g} s of Talos shifting its weight at {args.rate:g} Hz -> {bag}")
    write_demo_bag(bag, duration=args.duration, rate=args.rate, storage=args.storage, progress=options.progress)
    # As `comanip analyze` does it (its earlier outputs removed first, summary.txt written).
    summary = analyse_one(bag, config, folder, options)
    print(summary.format())
    print(f"\nresults in {out.resolve()}: comanip.csv, comanip.png, summary.txt")
    return 0


def _robots(args: argparse.Namespace) -> int:
    from ..core import ManipulabilityAnalyzer, Weighting

    weighting = Weighting(args.weighting)  # a bad one is refused before any line is printed
    names = args.robots or list(PRESETS)
    print(f"{'robot':8s} {'contacts':20s} {'radii (m/s^2)':>24s} {'horizontal area':>16s} {'centre (m/s^2)':>24s}")
    for name in names:
        p = preset(name)
        robot = p.load()
        e = ManipulabilityAnalyzer(robot, p.contacts, weighting).compute(p.standing_configuration(robot))
        contacts = f"{len(p.contacts)} {p.contacts[0].kind}" if p.contacts else "none (fixed base)"
        radii = " ".join(f"{r:7.1f}" for r in e.radii)
        centre = " ".join(f"{c:7.2f}" for c in e.center)
        print(f"{name:8s} {contacts:20s} {radii:>24s} {e.horizontal_area:16.1f} {centre:>24s}", flush=True)
    return 0


def _figures(args: argparse.Namespace) -> int:
    from ..bag.analysis import prepare_output_dir
    from ..paper.figures import FIGURES, draw_figures, figure_file

    which = sorted(set(args.figure))
    out = prepare_output_dir(Path(args.out), [figure_file(n) for n in which] + [FIGURES_TEXT])
    # Only the figures asked for are replaced: an earlier run's others stay, with their numbers in
    # figures.txt (which describes every figure in the folder), and the run says which it kept.
    earlier = _figure_sections(out / FIGURES_TEXT)
    kept = [figure_file(n) for n in FIGURES if n not in which and (out / figure_file(n)).is_file()]
    sections = {name: earlier[name] for name in kept if name in earlier}
    drawn = []
    for path, panels in draw_figures(out, which):
        sections[path.name] = [f"{path.name}:"] + [f"  {panel.line()}" for panel in panels]
        drawn.extend(sections[path.name])
    text = "\n".join(line for n in FIGURES for line in sections.get(figure_file(n), ()))
    (out / FIGURES_TEXT).write_text(text + "\n")
    print("\n".join(drawn))
    if kept:
        unnumbered = [name for name in kept if name not in sections]
        print(f"\nkept from an earlier run (not asked for): {', '.join(kept)}"
              + (f"; {FIGURES_TEXT} has no numbers for {', '.join(unnumbered)}" if unnumbered else ""))
    print(f"\nfigures in {out.resolve()}")
    return 0


#: Bytes at most read of an earlier figures.txt (a run writes about 3 kB).
_MAX_FIGURES_TEXT = 2**20


def _figure_sections(path: Path) -> dict[str, list[str]]:
    """The sections of an earlier run's figures.txt by figure file: ``figN.png:`` and its indented panel
    lines. Nothing when there is none or it cannot be read as such (its figures are then kept without
    numbers)."""
    from ..core.files import read_regular_file

    if not path.exists():
        return {}
    try:
        text = read_regular_file(path, FIGURES_TEXT, OutputError, _MAX_FIGURES_TEXT).decode("utf-8")
    except (OutputError, UnicodeDecodeError):
        return {}
    sections: dict[str, list[str]] = {}
    current = None
    for line in text.splitlines():
        if line.endswith(":") and not line[:1].isspace():
            current = sections.setdefault(line[:-1], [line])
        elif current is not None and line[:1].isspace():
            current.append(line)
    return sections


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="comanip", description="CoM dynamic manipulability of legged robots")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug information and tracebacks")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    analyze = sub.add_parser("analyze", help="analyse a rosbag2 recording (mcap or sqlite3), or a fleet of them")
    analyze.add_argument("bag", nargs="+", metavar="BAG",
                         help="the bag directory (or file); several, a folder of bags or a glob: a fleet")
    analyze.add_argument("--config", required=True, action="append", metavar="FILE|GLOB=FILE",
                         help="the robot's parameter file (the node's format); GLOB=FILE: for the bags whose name or "
                              "path matches (repeatable, the first match wins, a plain FILE for the others)")
    analyze.add_argument("--out", default="comanip_analysis", help="output folder (default: %(default)s)")
    analyze.add_argument("--write-bag", metavar="OUT",
                         help="also write the node's output topics to this new bag (one bag, not a fleet)")
    analyze.add_argument("--jobs", type=_whole_number(_max_jobs(), "processes"), default=None,
                         help="processes in all: this one reads the bag, the others evaluate (default: 1); "
                              "a fleet: bags analysed at a time, each in its own process")
    analyze.add_argument("--format", choices=("csv", "parquet"), default="csv",
                         help="the per-sample table and summaries as CSV or Parquet (pyarrow) (default: %(default)s)")
    analyze.add_argument("--executor", type=_executor, metavar="local|local-dask[:N]|dask://HOST:PORT",
                         help="a fleet's bags as tasks of a dask.distributed cluster: a LocalCluster of N workers, or "
                              "the scheduler of an existing one (default: this machine)")
    analyze.add_argument("--worst", type=_whole_number(10_000, "moments"), default=20, metavar="N",
                         help="a fleet: the N worst moments across it (default: %(default)s)")
    analyze.add_argument("--feasible-every", type=_whole_number(1_000_000, "samples"), default=1, metavar="N",
                         help="with feasible_set friction: the friction set of every Nth sample (default: every one)")
    analyze.add_argument("--no-figure", action="store_true", help="do not draw the PNG figure")
    analyze.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    analyze.set_defaults(func=_analyze)

    demo = sub.add_parser("demo", help="synthesise a Talos weight shift as a bag and analyse it (no robot, no ROS)")
    demo.add_argument("--out", default="comanip_demo", help="output folder (default: %(default)s)")
    demo.add_argument("--duration", type=_positive_number(MAX_DEMO_DURATION, "s"), default=12.0,
                      help=f"seconds of motion, at most {MAX_DEMO_DURATION:g} (default: %(default)s)")
    demo.add_argument("--rate", type=_positive_number(MAX_DEMO_RATE, "Hz"), default=200.0,
                      help=f"joint_states rate in Hz, at most {MAX_DEMO_RATE:g} (default: %(default)s)")
    demo.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage format")
    demo.add_argument("--write-bag", action="store_true", help="also write the output topics as a bag")
    demo.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    demo.set_defaults(func=_demo)

    robots = sub.add_parser("robots", help="the ellipsoid of each built-in robot, standing")
    robots.add_argument("--robots", nargs="*", choices=sorted(PRESETS), help="robots to evaluate (default: all)")
    robots.add_argument("--weighting", default="torque_limits", help="weighting of the torque norm")
    robots.set_defaults(func=_robots)

    figures = sub.add_parser("figures", help="the paper's figures, drawn from this package's computations")
    figures.add_argument("--out", default="comanip_figures", help="output folder (default: %(default)s)")
    figures.add_argument("--figure", type=int, nargs="+", choices=FIGURE_NUMBERS, default=list(FIGURE_NUMBERS),
                         help="which figures (default: all)")
    figures.set_defaults(func=_figures)

    register_study(sub)
    return parser


class _Terminated(BaseException):
    """SIGTERM: unwinds like KeyboardInterrupt, so that worker processes are ended on the way."""


def _raise_terminated():
    raise _Terminated()


def _raise_interrupt():
    raise KeyboardInterrupt()


def _deferred(raise_it) -> bool:
    """While the bag tools start a worker process, an interrupt waits until it is started."""
    replay = sys.modules.get("comanip_ros.bag.replay")
    return replay is not None and replay.defer_interrupt(raise_it)


def _on_sigterm(signum, frame):
    if not _deferred(_raise_terminated):
        _raise_terminated()


def _on_sigint(signum, frame):
    if not _deferred(_raise_interrupt):
        _raise_interrupt()


def _quiet_stdout() -> None:
    """After a closed pipe: what is still buffered for stdout goes nowhere (no second error at exit)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass


def main(argv=None) -> int:
    try:
        return _main(argv)
    except BrokenPipeError:  # the reader has gone (`comanip robots | head -1`): not an error to report
        _quiet_stdout()
        return 128 + signal.SIGPIPE if hasattr(signal, "SIGPIPE") else 1


def _main(argv) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command in ("analyze", "demo", "figures") and not args.out.strip():
            parser.error("--out is empty: give an output folder (an unset shell variable?)")
        if args.command == "analyze" and args.write_bag is not None and not args.write_bag.strip():
            parser.error("--write-bag is empty: give the new output bag's path (an unset shell variable?)")
        if args.command == "demo":
            samples = args.duration * args.rate
            if not 1.0 <= samples <= MAX_DEMO_SAMPLES:
                parser.error(f"--duration x --rate is {samples:g} samples; the demo makes 1 to {MAX_DEMO_SAMPLES:,}")
    except SystemExit as exc:  # argparse: --help (0) or a bad argument (2, its one line printed)
        sys.stdout.flush()
        return exc.code if isinstance(exc.code, int) else 0
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(message)s")
    previous = {}
    try:
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _on_sigterm)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous[signal.SIGINT] = signal.signal(signal.SIGINT, _on_sigint)
    except ValueError:  # not the main thread: leave the signals alone
        pass
    try:
        code = args.func(args)
        sys.stdout.flush()
        return code
    except ComanipError as exc:
        _error_line(exc)
        return 2
    except ModuleNotFoundError as exc:  # an optional dependency of the bag tools
        extra = "demo" if args.command == "demo" else "bag"  # (parquet and dask: MissingExtraError)
        _error_line(f"'{args.command}' needs the Python package '{exc.name}': "
                    f"python3 -m pip install 'comanip_ros[{extra}]' (or -e '.[{extra}]' in a clone)")
        return 2
    except BrokenPipeError:
        raise  # for main()
    except KeyboardInterrupt:
        return 130
    except _Terminated:
        return 128 + signal.SIGTERM
    except Exception as exc:  # noqa: BLE001 - a clear line rather than a traceback
        if args.verbose:
            raise
        print(f"comanip: unexpected error: {' '.join(f'{type(exc).__name__}: {exc}'.split())} "
              f"(run with --verbose for details)", file=sys.stderr)
        return 3
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


if __name__ == "__main__":
    sys.exit(main())
