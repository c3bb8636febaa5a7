"""``comanip``: the command line (no ROS needed).

- ``comanip demo``: the main job on a built-in default: the CoM dynamic manipulability of real
  robots from example-robot-data, standing on their usual contacts.
"""

from __future__ import annotations

import argparse
import logging
import sys

import numpy as np

from ..core import ManipulabilityAnalyzer
from ..core.robots import PRESETS, preset
from ..exceptions import ComanipError

LOG = logging.getLogger("comanip")


def _demo(args: argparse.Namespace) -> int:
    names = args.robots or ["talos", "go2", "g1", "solo12", "panda"]
    print(f"{'robot':8s} {'contacts':28s} {'radii (m/s^2)':>24s} {'horizontal area':>16s} {'centre (m/s^2)':>24s}")
    for name in names:
        p = preset(name)
        robot = p.load()
        analyzer = ManipulabilityAnalyzer(robot, p.contacts, args.weighting)
        e = analyzer.compute(p.standing_configuration(robot))
        contacts = f"{len(p.contacts)} {p.contacts[0].kind}" if p.contacts else "none (fixed base)"
        radii = " ".join(f"{r:7.1f}" for r in e.radii)
        centre = " ".join(f"{c:7.2f}" for c in e.center)
        print(f"{name:8s} {contacts:28s} {radii:>24s} {e.horizontal_area:16.1f} {centre:>24s}")
    print("\nradii: principal semi-axes of the CoM acceleration ellipsoid under the torque limits;"
          "\nhorizontal area: its shadow on the ground plane ((m/s^2)^2), the balance measure.")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="comanip", description="CoM dynamic manipulability of legged robots")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug information")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="run on built-in robots from example-robot-data (no robot, no ROS)")
    demo.add_argument("--robots", nargs="*", choices=sorted(PRESETS), help="robots to evaluate (default: all)")
    demo.add_argument("--weighting", default="torque_limits", help="weighting of the torque norm")
    demo.set_defaults(func=_demo)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(message)s")
    try:
        return args.func(args)
    except ComanipError as exc:
        print(f"comanip: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
