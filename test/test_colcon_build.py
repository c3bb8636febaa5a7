"""The package as `colcon build` installs it (an ament_cmake package: CMakeLists.txt), in the sourced
workspace the tests run in: the generated interfaces beside the hand-written modules, the installed
``comanip_ros/__init__.py`` ours (rosidl_generate_interfaces installs an empty one of its own), the
zonotope's kernel compiled, the console scripts as ``ros2 run`` executables, the shared files as
setup.py's data_files list them, ``ros2 interface show`` of both interfaces.

They need ROS 2 and the package built and sourced; where either is missing they skip, one by one, with
the reason (``COMANIP_REQUIRE_ROS=1``: they fail instead, see rosnode.py).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_interfaces import MSG, SRV, console_scripts, message, parse, service

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed() -> Path:
    """The install prefix of the sourced comanip_ros (``install/comanip_ros``)."""
    import rosnode  # skips (or, with COMANIP_REQUIRE_ROS=1, fails) where rclpy is not installed

    rosnode.require_package()
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix("comanip_ros"))


def _site_packages(prefix: Path) -> Path:
    found = sorted(prefix.glob("lib/python3*/site-packages/comanip_ros"))
    assert found, f"{prefix}: no lib/python3.*/site-packages/comanip_ros: not built by this package's CMakeLists.txt?"
    return found[0].parent


def _python(code: str, cwd: Path, pythonpath: list) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter with only ``pythonpath`` before the site's (the source tree left out
    unless given)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(str(p) for p in pythonpath), PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)


def _install_path(installed: Path) -> list:
    """PYTHONPATH as the sourced workspace gives it, the sources' folder left out."""
    entries = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return [p for p in entries if Path(p).resolve() != ROOT.resolve()] or [_site_packages(installed)]


def test_the_installed_init_is_ours_not_the_generated_one(installed):
    init = _site_packages(installed) / "comanip_ros" / "__init__.py"
    ours = (ROOT / "comanip_ros" / "__init__.py").read_bytes()
    assert ours.strip(), "the sources' __init__.py is empty"
    assert init.read_bytes() == ours, (f"{init} is not the sources' comanip_ros/__init__.py (rosidl's generated "
                                       "one, or a build of other sources: re-run colcon build)")


def test_the_installed_package_imports_its_interfaces_and_its_kernels(installed, tmp_path):
    """From the install alone (run elsewhere than the sources): the generated classes with the .msg's
    fields and constants, the hand-written package's modules, the compiled kernels."""
    code = """
import json, comanip_ros
from comanip_ros.msg import BalanceMetrics
from comanip_ros.srv import EvaluatePosture
from comanip_ros.feasible import zonotope
from comanip_ros.core import kernel
print(json.dumps({"package": comanip_ros.__file__, "kernel": zonotope.compiled(),
                  "kernel_file": __import__("comanip_ros.feasible._zonotope_kernel").feasible._zonotope_kernel.__file__,
                  "cycle_kernel": kernel.compiled(), "cycle_kernel_file": kernel.kernel and kernel.kernel.__file__,
                  "fields": list(BalanceMetrics.get_fields_and_field_types()),
                  "request": list(EvaluatePosture.Request.get_fields_and_field_types()),
                  "response": list(EvaluatePosture.Response.get_fields_and_field_types()),
                  "constants": {n: getattr(BalanceMetrics, n)
                                for n in ("OK", "WARN", "ERROR", "NONE", "TORQUE", "FRICTION")}}))
"""
    run = _python(code, tmp_path, _install_path(installed))
    assert run.returncode == 0, run.stderr
    import json

    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert Path(got["package"]).parent.parent == _site_packages(installed), got["package"]
    assert got["kernel"], "the installed zonotope kernel did not load (comanip_ros.feasible.zonotope.compiled())"
    assert Path(got["kernel_file"]).parent == _site_packages(installed) / "comanip_ros" / "feasible"
    assert got["cycle_kernel"], "the installed cycle kernel did not load (comanip_ros.core.kernel.compiled())"
    assert Path(got["cycle_kernel_file"]).parent == _site_packages(installed) / "comanip_ros" / "core"
    assert got["fields"] == list(message().fields)
    request, response = service(SRV.read_text())
    assert got["request"] == list(request.fields) and got["response"] == list(response.fields)
    assert got["constants"] == {n: v for n, (_, v) in message().constants.items()}


def test_the_sources_find_the_generated_interfaces_in_the_install(installed):
    """colcon test (and PYTHONPATH=<the repository>) imports the package from the sources, where rosidl
    generates nothing: comanip_ros.msg must come from the install, the package's own modules from here."""
    code = ("import comanip_ros, comanip_ros.msg, comanip_ros.core\n"
            "print(comanip_ros.__file__); print(comanip_ros.msg.__file__); print(comanip_ros.core.__file__)")
    run = _python(code, ROOT, [ROOT, *_install_path(installed)])
    assert run.returncode == 0, run.stderr
    package, msg, core = (Path(line) for line in run.stdout.split())
    assert package == ROOT / "comanip_ros" / "__init__.py"
    assert core == ROOT / "comanip_ros" / "core" / "__init__.py"
    assert msg.parent.parent == _site_packages(installed) / "comanip_ros", msg


def test_the_diagnostic_levels_are_diagnostic_msgs_values(installed, tmp_path):
    code = ("from diagnostic_msgs.msg import DiagnosticStatus as D\n"
            "print(*[ord(getattr(D, n)) for n in ('OK', 'WARN', 'ERROR')])")
    run = _python(code, tmp_path, _install_path(installed))
    assert run.returncode == 0, run.stderr
    constants = message().constants
    assert [int(v) for v in run.stdout.split()] == [constants[n][1] for n in ("OK", "WARN", "ERROR")]


def test_the_console_scripts_are_ros2_run_executables(installed, tmp_path):
    folder = installed / "lib" / "comanip_ros"
    found = sorted(p.name for p in folder.iterdir() if p.is_file() and os.access(p, os.X_OK))
    assert found == sorted(console_scripts())
    import rosnode

    run = subprocess.run([*rosnode.ros2_command(), "run", "comanip_ros", "comanip", "demo", "--help"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("usage: comanip demo"), run.stdout


def test_the_shared_files_are_setup_py_s_data_files(installed):
    """CMakeLists.txt installs into share/comanip_ros what setup.py's data_files give pip, file for file."""
    patterns = re.findall(r'glob\("([^"]+)"\)', (ROOT / "setup.py").read_text())
    assert len(patterns) >= 5, patterns
    share = installed / "share" / "comanip_ros"
    for pattern in patterns:
        folder = Path(pattern).parent
        expected = sorted(p.name for p in ROOT.glob(pattern))
        assert expected, pattern
        got = sorted(p.name for p in (share / folder).iterdir()) if (share / folder).is_dir() else []
        assert got == expected, f"share/comanip_ros/{folder}: {got}, not {expected}"
        for name in expected:
            assert (share / folder / name).read_bytes() == (ROOT / folder / name).read_bytes(), name
    assert (share / "package.xml").read_bytes() == (ROOT / "package.xml").read_bytes()


@pytest.mark.parametrize("interface", ["msg/BalanceMetrics", "srv/EvaluatePosture"])
def test_ros2_interface_show_gives_the_interface(installed, interface, tmp_path):
    import rosnode

    run = subprocess.run([*rosnode.ros2_command(), "interface", "show", f"comanip_ros/{interface}"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    # the top level of what it prints (nested types indented) parsed as the file is
    shown = "\n".join(line for line in run.stdout.splitlines() if not line.startswith(("\t", " ")))
    source = (MSG if interface.startswith("msg") else SRV).read_text()
    if interface.startswith("msg"):
        assert parse(shown).fields.keys() == parse(source).fields.keys()
        assert parse(shown).constants == parse(source).constants
    else:
        for a, b in zip(service(shown), service(source)):
            assert a.fields.keys() == b.fields.keys() and a.constants == b.constants
