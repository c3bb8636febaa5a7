"""Import every module of comanip_ros alone, each in a fresh interpreter, two at a time: an import
circle that one import order hides fails here (test/test_layering.py checks the layers statically).
The rclpy shell (comanip_ros.ros) is imported only where rclpy is. Exit code 1 names what failed."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def names() -> list[str]:
    with_ros = importlib.util.find_spec("rclpy") is not None
    found = []
    for path in sorted((ROOT / "comanip_ros").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        if with_ros or not name.startswith("comanip_ros.ros"):
            found.append(name)
    return found


def import_alone(name: str) -> tuple[str, str]:
    result = subprocess.run([sys.executable, "-c", f"import {name}"], capture_output=True, text=True, cwd=ROOT,
                            timeout=300)
    return name, (result.stderr.strip().splitlines() or ["?"])[-1] if result.returncode else ""


def main() -> int:
    todo = names()
    with ThreadPoolExecutor(max_workers=2) as pool:
        failed = [(n, why) for n, why in pool.map(import_alone, todo) if why]
    for name, why in failed:
        print(f"import {name}: {why}", file=sys.stderr)
    print(f"{len(todo) - len(failed)} of {len(todo)} modules import alone")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
