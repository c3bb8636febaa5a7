"""``comanip``: the command line (no ROS needed).

- ``comanip demo``: the main job on a built-in default: a Talos weight shift synthesised, written as
  a real bag and analysed; CSV, figure and summary are left in the output folder.
- ``comanip analyze BAG --config ROBOT.yaml``: analyse a rosbag2 recording (mcap or sqlite3).
- ``comanip robots``: the ellipsoid of each built-in robot standing on its feet.

Errors (unreadable or corrupt bag, missing topic or joint, bad parameter) print one clear line and
exit with code 2; nothing ends in a traceback unless ``--verbose`` asks for it.
"""

from __future__ import annotations

import argparse
import logging
import shutil
import sys
from pathlib import Path

from ..core.robots import PRESETS, preset
from ..exceptions import ComanipError

LOG = logging.getLogger("comanip")


def _analyze(args: argparse.Namespace) -> int:
    from ..bag.analysis import analyze_bag
    from ..pipeline import PipelineConfig, load_parameter_file

    config = PipelineConfig.from_parameters(load_parameter_file(args.config))
    out = Path(args.out)
    summary = analyze_bag(Path(args.bag), config, out, write_bag=Path(args.write_bag) if args.write_bag else None,
                          jobs=args.jobs, progress=not args.quiet and sys.stderr.isatty(), figure=not args.no_figure)
    text = summary.format()
    (out / "summary.txt").write_text(text + "\n")
    print(text)
    return 0


def _demo(args: argparse.Namespace) -> int:
    from ..bag.analysis import analyze_bag
    from ..bag.demo import TALOS_PARAMETERS, write_demo_bag
    from ..pipeline import PipelineConfig

    out = Path(args.out)
    bag = out / f"talos_weight_shift_{args.storage}"
    if bag.exists():
        shutil.rmtree(bag)
    out.mkdir(parents=True, exist_ok=True)
    print(f"synthesising {args.duration:g} s of Talos shifting its weight at {args.rate:g} Hz -> {bag}")
    write_demo_bag(bag, duration=args.duration, rate=args.rate, storage=args.storage)
    output_bag = out / "comanip_outputs"
    if output_bag.exists():
        shutil.rmtree(output_bag)
    summary = analyze_bag(bag, PipelineConfig.from_parameters(TALOS_PARAMETERS), out,
                          write_bag=output_bag if args.write_bag else None,
                          progress=not args.quiet and sys.stderr.isatty())
    text = summary.format()
    (out / "summary.txt").write_text(text + "\n")
    print(text)
    print(f"\nresults in {out.resolve()}: comanip.csv, comanip.png, summary.txt")
    return 0


def _robots(args: argparse.Namespace) -> int:
    from ..core import ManipulabilityAnalyzer

    names = args.robots or list(PRESETS)
    print(f"{'robot':8s} {'contacts':20s} {'radii (m/s^2)':>24s} {'horizontal area':>16s} {'centre (m/s^2)':>24s}")
    for name in names:
        p = preset(name)
        robot = p.load()
        e = ManipulabilityAnalyzer(robot, p.contacts, args.weighting).compute(p.standing_configuration(robot))
        contacts = f"{len(p.contacts)} {p.contacts[0].kind}" if p.contacts else "none (fixed base)"
        radii = " ".join(f"{r:7.1f}" for r in e.radii)
        centre = " ".join(f"{c:7.2f}" for c in e.center)
        print(f"{name:8s} {contacts:20s} {radii:>24s} {e.horizontal_area:16.1f} {centre:>24s}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="comanip", description="CoM dynamic manipulability of legged robots")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug information and tracebacks")
    sub = parser.add_subparsers(dest="command", required=True)

    analyze = sub.add_parser("analyze", help="analyse a rosbag2 recording (mcap or sqlite3)")
    analyze.add_argument("bag", help="the bag directory (or file)")
    analyze.add_argument("--config", required=True, help="the robot's parameter file (the node's format)")
    analyze.add_argument("--out", default="comanip_analysis", help="output folder (default: %(default)s)")
    analyze.add_argument("--write-bag", metavar="OUT", help="also write the node's output topics to this new bag")
    analyze.add_argument("--jobs", type=int, default=1, help="processes in all: this one reads the bag, the others evaluate (default: 1)")
    analyze.add_argument("--no-figure", action="store_true", help="do not draw the PNG figure")
    analyze.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    analyze.set_defaults(func=_analyze)

    demo = sub.add_parser("demo", help="synthesise a Talos weight shift as a bag and analyse it (no robot, no ROS)")
    demo.add_argument("--out", default="comanip_demo", help="output folder (default: %(default)s)")
    demo.add_argument("--duration", type=float, default=12.0, help="seconds of motion (default: %(default)s)")
    demo.add_argument("--rate", type=float, default=200.0, help="joint_states rate in Hz (default: %(default)s)")
    demo.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage format")
    demo.add_argument("--write-bag", action="store_true", help="also write the output topics as a bag")
    demo.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    demo.set_defaults(func=_demo)

    robots = sub.add_parser("robots", help="the ellipsoid of each built-in robot, standing")
    robots.add_argument("--robots", nargs="*", choices=sorted(PRESETS), help="robots to evaluate (default: all)")
    robots.add_argument("--weighting", default="torque_limits", help="weighting of the torque norm")
    robots.set_defaults(func=_robots)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(message)s")
    if getattr(args, "jobs", 1) < 1:
        parser.error("--jobs must be at least 1")
    try:
        return args.func(args)
    except ComanipError as exc:
        print(f"comanip: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:  # an optional dependency of the bag tools
        extra = "demo" if args.command == "demo" else "bag"
        print(f"comanip: error: '{args.command}' needs the Python package '{exc.name}': "
              f"python3 -m pip install 'comanip_ros[{extra}]' (or -e '.[{extra}]' in a clone)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # noqa: BLE001 - a clear line rather than a traceback
        if args.verbose:
            raise
        print(f"comanip: unexpected error: {type(exc).__name__}: {exc} (run with --verbose for details)",
              file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
