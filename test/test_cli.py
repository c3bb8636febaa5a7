"""The ``comanip`` command line under bad input (issue 9): one line ``comanip: error: ...`` and exit
code 2, checked before any work; a closed output pipe and SIGTERM end it cleanly, with every
process it started. Real bags, the real Talos model of example-robot-data."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag
from comanip_ros.cli.main import main as cli
from comanip_ros.core.robots import PRESETS
from messages import TYPESTORE, joint_state_of, serialize, wrench

COMANIP = [sys.executable, "-m", "comanip_ros.cli.main"]


def parameter_file(path, **params):
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {**TALOS_PARAMETERS, **params}}}))
    return path


@pytest.fixture(scope="module")
def demo_bag(tmp_path_factory):
    return write_demo_bag(tmp_path_factory.mktemp("demo") / "mcap", duration=0.5, rate=40.0)


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("comanip: error: "), err
    return err[0]


# ---------------------------------------------------------------------------- item 7
@pytest.mark.parametrize("option, value", [
    ("--duration", "0"), ("--duration", "-1"), ("--duration", "nan"), ("--duration", "inf"), ("--duration", "1e12"),
    ("--rate", "0"), ("--rate", "-5"), ("--rate", "nan"), ("--rate", "inf"), ("--rate", "1e9"), ("--rate", "fast"),
])
def test_demo_duration_and_rate_are_validated_first(tmp_path, capsys, option, value):
    previous = tmp_path / "talos_weight_shift_mcap"
    previous.mkdir()
    (previous / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    assert cli(["demo", "--out", str(tmp_path), option, value, "--quiet"]) == 2
    line = one_error_line(capsys)
    assert f"argument {option}" in line
    assert (previous / "metadata.yaml").exists()  # the previous demo bag is not deleted for nothing


def test_demo_total_samples_are_bounded(tmp_path, capsys):
    assert cli(["demo", "--out", str(tmp_path), "--duration", "600", "--rate", "2000", "--quiet"]) == 2
    assert "samples; the demo makes 1 to 240,000" in one_error_line(capsys)
    assert cli(["demo", "--out", str(tmp_path), "--duration", "0.001", "--rate", "10", "--quiet"]) == 2
    assert not (tmp_path / "comanip.csv").exists()


# ---------------------------------------------------------------------------- item 5
def test_output_places_of_analyze_are_checked_first(demo_bag, tmp_path, capsys):
    config = parameter_file(tmp_path / "talos.yaml")
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me")
    (tmp_path / "taken" / "summary.txt").mkdir(parents=True)
    for extra, match in ((["--out", str(a_file)], "is a file, not a folder"),
                         (["--out", str(a_file / "sub")], "is a file"),
                         (["--out", str(tmp_path / "taken")], "summary.txt': it is a folder"),
                         (["--out", str(tmp_path / "o"), "--write-bag", str(a_file)], "exists already"),
                         (["--out", str(tmp_path / "o"), "--write-bag", str(a_file / "bag")], "is a file")):
        assert cli(["analyze", str(demo_bag), "--config", str(config), "-q", *extra]) == 2
        assert match in one_error_line(capsys)
    assert a_file.read_text() == "keep me"
    assert not (tmp_path / "o" / "comanip.csv").exists()  # refused before the analysis


def test_output_places_of_the_demo_are_checked_first(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me")
    assert cli(["demo", "--out", str(a_file), "--duration", "0.2", "--rate", "20", "--quiet"]) == 2
    assert "is a file, not a folder" in one_error_line(capsys)
    # Something that is not a demo bag where the demo writes its bag: refused, not deleted.
    out = tmp_path / "out"
    (out / "talos_weight_shift_mcap").mkdir(parents=True)
    (out / "talos_weight_shift_mcap" / "thesis.tex").write_text("years of work")
    assert cli(["demo", "--out", str(out), "--duration", "0.2", "--rate", "20", "--quiet"]) == 2
    assert "does not look like a bag" in one_error_line(capsys)
    assert (out / "talos_weight_shift_mcap" / "thesis.tex").read_text() == "years of work"
    (tmp_path / "file_out").mkdir()
    (tmp_path / "file_out" / "talos_weight_shift_mcap").write_text("a file")
    assert cli(["demo", "--out", str(tmp_path / "file_out"), "--duration", "0.2", "--rate", "20", "--quiet"]) == 2
    assert "is in the way of the demo's bag" in one_error_line(capsys)
    # A previous demo is replaced, also one killed before it wrote its bag's metadata.
    assert cli(["demo", "--out", str(out / "again"), "--duration", "0.2", "--rate", "20", "--quiet"]) == 0
    (out / "again" / "talos_weight_shift_mcap" / "metadata.yaml").unlink()
    assert cli(["demo", "--out", str(out / "again"), "--duration", "0.2", "--rate", "20", "--quiet"]) == 0
    assert "joint_states samples: 5 read, 5 evaluated" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["demo", "analyze"])
def test_the_output_folder_is_prepared_once(demo_bag, tmp_path, capsys, monkeypatch, command):
    """Issue 27: the demo prepared its output folder three times (itself, the single-bag work, the
    analysis), a bag's analysis twice; each is prepared once and handed on. Counted by the probe file
    that finds the folder writable (made and removed in it)."""
    import tempfile

    out = tmp_path / "out"
    probes = []
    real = tempfile.mkstemp

    def mkstemp(*args, **kwargs):
        if Path(kwargs.get("dir") or "") == out:
            probes.append(kwargs.get("prefix"))
        return real(*args, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    if command == "demo":
        argv = ["demo", "--out", str(out), "--duration", "0.2", "--rate", "20", "--quiet"]
    else:
        argv = ["analyze", str(demo_bag), "--config", str(parameter_file(tmp_path / "talos.yaml")), "--out", str(out),
                "--quiet"]
    assert cli(argv) == 0
    capsys.readouterr()
    assert probes == [".comanip-"]
    assert {"comanip.csv", "comanip.png", "summary.txt"} <= {p.name for p in out.iterdir()}


def test_the_demo_leaves_no_earlier_run_beside_its_own(tmp_path, capsys):
    """Issue 20, item 10: an earlier run's output bag and its bag of the other storage would pass for
    this run's; what is not a demo bag is left alone."""
    out = tmp_path / "out"
    args = ["--out", str(out), "--duration", "0.2", "--rate", "20", "--quiet"]
    assert cli(["demo", "--storage", "sqlite3", "--write-bag", *args]) == 0
    assert {p.name for p in out.iterdir()} == {"talos_weight_shift_sqlite3", "comanip_outputs", "comanip.csv",
                                               "comanip.png", "summary.txt"}
    (out / "comanip.parquet").write_text("an earlier analysis's")
    assert cli(["demo", *args]) == 0
    assert {p.name for p in out.iterdir()} == {"talos_weight_shift_mcap", "comanip.csv", "comanip.png", "summary.txt"}
    (out / "comanip_outputs").mkdir()
    (out / "comanip_outputs" / "notes.txt").write_text("not a bag")
    assert cli(["demo", *args]) == 0
    assert (out / "comanip_outputs" / "notes.txt").read_text() == "not a bag"
    assert "joint_states samples: 5 read, 5 evaluated" in capsys.readouterr().out


# ---------------------------------------------------------------------------- item 4 and item 21
def test_urdf_files_in_the_parameter_file(demo_bag, tmp_path, capsys):
    urdf = PRESETS["talos"].urdf_path().read_text()
    latin = ('<?xml version="1.0" encoding="ISO-8859-1"?>\n<!-- r\u00e9glages -->' + urdf.split("?>", 1)[1])
    files = {"latin1.urdf": latin.encode("iso-8859-1"), "bom.urdf": b"\xef\xbb\xbf" + urdf.encode()}
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
        config = parameter_file(tmp_path / f"{name}.yaml", urdf_path=str(tmp_path / name))
        assert cli(["analyze", str(demo_bag), "--config", str(config), "--out", str(tmp_path / name[:3]), "-q",
                    "--no-figure"]) == 0, capsys.readouterr().err
        assert "21 read, 21 evaluated" in capsys.readouterr().out
    binary = tmp_path / "binary.urdf"
    binary.write_bytes(bytes(range(256)) * 40)
    broken = tmp_path / "broken.urdf"
    broken.write_text(urdf.replace('<child link="torso_2_link"/>', '<child link="no_such_link"/>', 1))
    yaml_as_urdf = parameter_file(tmp_path / "yaml_as_urdf.yaml")
    for path, match in ((binary, "is binary data, not a URDF"), (yaml_as_urdf, "is not XML (it starts with '/**:"),
                        (broken, "child link [no_such_link] of joint [torso_2_joint] not found")):
        config = parameter_file(tmp_path / f"{path.name}.params.yaml", urdf_path=str(path))
        assert cli(["analyze", str(demo_bag), "--config", str(config), "--out", str(tmp_path / "x"), "-q"]) == 2
        line = one_error_line(capsys)
        assert match in line and str(path) in line and len(line) < 400


# ---------------------------------------------------------------------------- argparse
@pytest.mark.parametrize("argv", [[], ["analyze"], ["analyze", "bag"], ["frobnicate"],
                                  ["analyze", "bag", "--config", "c.yaml", "--jobs", "0"],
                                  ["analyze", "bag", "--config", "c.yaml", "--jobs", "many"],
                                  ["robots", "--robots", "r2d2"]])
def test_bad_arguments_are_one_line(argv, capsys):
    assert cli(argv) == 2
    one_error_line(capsys)


def test_an_empty_write_bag_is_refused_not_ignored(demo_bag, tmp_path, capsys):
    """``--write-bag ""`` (an unset shell variable) was taken as no output bag; it is an error now, as
    an empty ``--out`` is, before any work."""
    config = parameter_file(tmp_path / "talos.yaml")
    assert cli(["analyze", str(demo_bag), "--config", str(config), "--out", str(tmp_path / "o"), "-q",
                "--write-bag", ""]) == 2
    assert "--write-bag is empty" in one_error_line(capsys)
    assert not (tmp_path / "o").exists()


def test_jobs_are_bounded(demo_bag, tmp_path, capsys):
    """--jobs is a process count: a huge one is refused, not attempted."""
    config = parameter_file(tmp_path / "talos.yaml")
    assert cli(["analyze", str(demo_bag), "--config", str(config), "--out", str(tmp_path / "o"), "-q",
                "--jobs", "100000"]) == 2
    assert "argument --jobs: must be between 1 and" in one_error_line(capsys)
    assert not (tmp_path / "o").exists()


def test_robots_refuses_a_bad_weighting_before_printing(capsys):
    assert cli(["robots", "--weighting", "diagonal"]) == 2  # 'diagonal' needs weights the command has not
    assert capsys.readouterr().out == ""


# ---------------------------------------------------------------------------- item 6
def test_a_closed_output_pipe_ends_quietly():
    """``comanip robots | head -1``: the reader goes after one line; no traceback, no error."""
    process = subprocess.Popen([*COMANIP, "robots", "--robots", "go2", "panda", "solo12"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = process.stdout.readline()
    process.stdout.close()
    err = process.stderr.read().decode()
    process.wait(timeout=60)
    assert first.startswith(b"robot")
    assert err == "" and process.returncode == 141
    # --help into a reader that reads nothing.
    process = subprocess.Popen([*COMANIP, "analyze", "--help"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()
    err = process.stderr.read().decode()
    process.wait(timeout=60)
    assert err == "" and process.returncode in (0, 141)


# ---------------------------------------------------------------------------- item 20
def _children(pid: int) -> list:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except (OSError, IndexError):
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def _descendants(pid: int) -> list:
    todo, found = [pid], []
    while todo:
        for child in _children(todo.pop()):
            found.append(child)
            todo.append(child)
    return found


def _running(pid: int) -> bool:
    """Alive and not a zombie (an ended process its new parent has not reaped)."""
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _long_bag(path: Path, seconds: float) -> Path:
    robot = PRESETS["talos"].load()
    joints = bytes(serialize(joint_state_of(robot, PRESETS["talos"].standing_configuration(robot))))
    force = bytes(serialize(wrench(500.0)))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {t: writer.add_connection(t, m, typestore=TYPESTORE) for t, m in (
            ("/joint_states", "sensor_msgs/msg/JointState"), ("/left_ankle_ft", "geometry_msgs/msg/WrenchStamped"),
            ("/right_ankle_ft", "geometry_msgs/msg/WrenchStamped"))}
        for k in range(int(seconds * 1000)):
            ns = 10**18 + k * 1_000_000
            writer.write(conns["/left_ankle_ft"], ns, force)
            writer.write(conns["/right_ankle_ft"], ns, force)
            writer.write(conns["/joint_states"], ns + 1, joints)
    return path


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc (Linux)")
def test_sigterm_ends_every_process_it_started(tmp_path):
    """SIGTERM to ``comanip analyze --jobs 3``: it exits (143), its workers and the resource tracker
    end with it, and a reader of its output pipes is not left waiting."""
    bag = _long_bag(tmp_path / "long", 40.0)
    params = {k: v for k, v in TALOS_PARAMETERS.items() if k != "imu_topic"}
    config = tmp_path / "talos.yaml"
    config.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    process = subprocess.Popen([*COMANIP, "analyze", str(bag), "--config", str(config), "--jobs", "3", "--out",
                                str(tmp_path / "out"), "-q", "--no-figure"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    started = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and process.poll() is None:
            started = _descendants(process.pid)
            if len(started) >= 3:  # the resource tracker and two workers
                break
            time.sleep(0.05)
        assert process.poll() is None and len(started) >= 3, "the analysis ended before its workers were seen"
        time.sleep(0.3)
        started = sorted(set(started) | set(_descendants(process.pid)))
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=30)  # hangs while any process still holds the pipes
        assert process.returncode == 128 + signal.SIGTERM, err
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_running(pid) for pid in started):
            time.sleep(0.1)
        assert not [pid for pid in started if _running(pid)]
        assert b"Traceback" not in err
    finally:  # whatever a failure left running, of the processes this test started
        for pid in started:
            if _running(pid):
                os.kill(pid, signal.SIGKILL)
        if process.poll() is None:
            process.kill()
            process.communicate()


# ---------------------------------------------------------------------------- issue 26, item 5
def test_feasible_every_without_the_friction_set_is_refused_not_ignored(demo_bag, tmp_path, capsys):
    """--feasible-every N picks the samples that get the friction set; with a parameter file without
    it (the shipped config/talos.yaml, as docs/bag-analysis.md's example had it) it did nothing and
    said nothing. Now: one line, exit code 2, before any work; with feasible_set friction, every Nth
    sample gets the set; a fleet applies it to its bags that have the friction set."""
    import csv
    import shutil

    from comanip_ros.bag.analysis import analyze_bag
    from comanip_ros.exceptions import BagError
    from comanip_ros.pipeline import PipelineConfig

    talos_yaml = Path(__file__).parents[1] / "config" / "talos.yaml"
    out = tmp_path / "out"
    assert cli(["analyze", str(demo_bag), "--config", str(talos_yaml), "--out", str(out), "-q",
                "--feasible-every", "10"]) == 2
    assert f"--feasible-every 10 picks the samples that get the friction set, but {talos_yaml} has feasible_set " \
           f"none: set feasible_set: friction in the parameter file" in one_error_line(capsys)
    assert not out.exists()  # before any work
    with pytest.raises(BagError, match="feasible_every 3 picks the samples that get the friction set, but the "
                                       "parameters' feasible_set is torque"):
        analyze_bag(demo_bag, PipelineConfig.from_parameters({**TALOS_PARAMETERS, "feasible_set": "torque"}),
                    tmp_path / "api", feasible_every=3)
    friction = parameter_file(tmp_path / "friction.yaml", feasible_set="friction")
    assert cli(["analyze", str(demo_bag), "--config", str(friction), "--out", str(out), "-q", "--no-figure",
                "--feasible-every", "10"]) == 0
    rows = list(csv.DictReader(open(out / "comanip.csv")))
    assert [k for k, r in enumerate(rows) if r["friction_horizontal_area"]] == list(range(0, len(rows), 10))
    # A fleet: refused when no bag's parameters have the friction set ...
    fleet = tmp_path / "fleet"
    for name in ("a_friction", "b_plain"):
        shutil.copytree(demo_bag, fleet / name)
    capsys.readouterr()
    assert cli(["analyze", str(fleet), "--config", str(talos_yaml), "--out", str(tmp_path / "f1"), "-q",
                "--feasible-every", "10"]) == 2
    assert "--feasible-every 10 picks the samples that get the friction set" in one_error_line(capsys)
    assert not (tmp_path / "f1").exists()
    # ... and applied to those that have it when some do.
    assert cli(["analyze", str(fleet), "--config", f"a_*={friction}", "--config", str(talos_yaml), "--out",
                str(tmp_path / "f2"), "-q", "--no-figure", "--feasible-every", "10"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "f2" / "a_friction" / "comanip.csv")))
    assert [k for k, r in enumerate(rows) if r["friction_horizontal_area"]] == list(range(0, len(rows), 10))
    assert "friction_horizontal_area" not in next(csv.DictReader(open(tmp_path / "f2" / "b_plain" / "comanip.csv")))
