"""Study files, parameter files and output folders under bad input (issue 20): every refusal is one
line ``comanip: error: ...`` naming its place in the file, exit code 2, and nothing crashes (exit 3),
reads until the memory runs out, takes quadratic time or leaves an earlier run's outputs looking
current. The real CLI (comanip_ros.cli.main.main) and the real models."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from comanip_ros.cli.main import main as cli
from comanip_ros.exceptions import ModelError
from comanip_ros.pipeline import PipelineConfig, load_parameter_file
from comanip_ros.pipeline.config import MAX_YAML_FILE_BYTES, ParameterError
from comanip_ros.study import StudySpecError, evaluate_study, load_spec, run
from comanip_ros.study.spec import parse_spec

HUGE = "1" + "0" * 400  # an integer beyond the float range
PLANAR = {"planar": 5}
KNEE = {"joint": "joint2", "values": [0.1, 0.2]}


def study_file(tmp_path: Path, text: str, name: str = "study.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def study_error(tmp_path: Path, capsys, path, *options: str) -> str:
    """``comanip study path``: exit code 2 and its one error line."""
    code = cli(["study", str(path), "--out", str(tmp_path / "out"), "--no-figure", *options])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and err[0].startswith("comanip: error: "), err
    return err[0]


def best_time(call, repeats: int = 3) -> float:
    """The least wall time of ``repeats`` calls (the machine is shared: the least is the call's own)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


# ---------------------------------------------------------------------------- item 3
def test_an_effort_limit_of_1e300_is_refused_at_its_place(tmp_path, capsys):
    """The model refuses the limit (naming the joint); the study says where the file gives it."""
    path = study_file(tmp_path, "robot: {planar: 5, effort_limits: {joint2: 1.0e300}}\n"
                                "sweep: [{joint: joint2, values: [0.1, 0.2]}]\n")
    line = study_error(tmp_path, capsys, path)
    assert "robot.effort_limits.joint2: " in line and "joint2" in line.split("robot.effort_limits.joint2: ")[1]
    # (the model's bounds; the study has none of its own)
    from comanip_ros.core.model import MAX_EFFORT_LIMIT, MAX_LIMIT_SPREAD

    others = {f"joint{i}": MAX_EFFORT_LIMIT / MAX_LIMIT_SPREAD for i in (3, 4, 5)}  # (within the spread)
    at_most = {"robot": {"planar": 5, "effort_limits": {"joint2": MAX_EFFORT_LIMIT, **others}}}
    assert run({**at_most, "sweep": [{"torque_scale": ["joint2"], "values": [1e-3, 1.0]}]}).shape == (2,)
    with pytest.raises(ModelError, match=r"^study: sweep\[0\]: case 'torque_scale=2': .*'joint2'"):
        run({**at_most, "sweep": [{"torque_scale": ["joint2"], "values": [1.0, 2.0]}]})


def test_a_refused_effort_limit_is_named_where_the_file_sets_it(monkeypatch):
    """Whichever way the model refuses a limit (as it is set, or when a case's analyzer reads it), the
    study names the key, or the torque-scale axis and case that made it."""
    from comanip_ros.core.model import RobotModel

    original = RobotModel.set_effort_limits

    def refusing(self, overrides):  # a model that refuses limits above 1e4 N m, naming the joint
        for name, value in overrides.items():
            if value > 1e4:
                raise ModelError(f"effort limit of joint '{name}' is {value:g}: beyond 10000")
        original(self, overrides)

    monkeypatch.setattr(RobotModel, "set_effort_limits", refusing)
    with pytest.raises(ModelError, match=r"^study: robot\.effort_limits\.joint3: effort limit of joint 'joint3'"):
        run({"robot": {"planar": 5, "effort_limits": {"joint2": 5.0, "joint3": 2e4}}, "sweep": [KNEE]})
    with pytest.raises(ModelError, match=r"^study: sweep\[0\]: case 'torque_scale=1e\+06': effort limit of joint"):
        run({"robot": {"planar": 5, "effort_limits": {"joint2": 5.0}},
             "sweep": [{"torque_scale": ["joint2"], "values": [1.0, 1e6]}]})


# ---------------------------------------------------------------------------- item 4
@pytest.mark.parametrize("text, place", [
    (f"robot: {{planar: 5}}\nsweep: [{{joint: joint2, values: [0.1, {HUGE}]}}]\n", "sweep[0].values[1]"),
    (f"robot: {{planar: 5, gravity: [0, {HUGE}, 0]}}\nsweep: [{{joint: joint2, values: [0.1]}}]\n", "robot.gravity[1]"),
    (f"robot: {{planar: 5, contacts: [tip]}}\nfriction: {{mu: {HUGE}}}\nsweep: [{{joint: joint2, values: [0.1]}}]\n",
     "friction.mu"),
    (f"robot: {{planar: 5, contacts: [tip]}}\nfriction: {{faces: {HUGE}}}\nsweep: [{{joint: joint2, values: [0.1]}}]\n",
     "friction.faces"),
], ids=["values", "gravity", "mu", "faces"])
def test_an_integer_beyond_the_float_range_is_refused_at_its_place(tmp_path, capsys, text, place):
    line = study_error(tmp_path, capsys, study_file(tmp_path, text))
    assert f"{place}: must be" in line and len(line) < 300


@pytest.mark.parametrize("spec, place", [
    ({"robot": PLANAR, "sweep": [{"joint": "joint2", "values": [0.1, 10 ** 400]}]}, "sweep[0].values[1]"),
    ({"robot": {**PLANAR, "gravity": [0, 10 ** 400, 0]}, "sweep": [KNEE]}, "robot.gravity[1]"),
    ({"robot": {**PLANAR, "contacts": ["tip"]}, "friction": {"mu": 10 ** 400}, "sweep": [KNEE]}, "friction.mu"),
    ({"robot": PLANAR, "sweep": [{"joint": "joint2", "from": 0, "to": 10 ** 400, "steps": 3}]}, "sweep[0].to"),
], ids=["values", "gravity", "mu", "to"])
def test_an_integer_beyond_the_float_range_is_refused_through_run(spec, place):
    with pytest.raises(StudySpecError, match=rf"^study: {re.escape(place)}: must be finite"):
        run(spec)


# ---------------------------------------------------------------------------- item 5
def test_a_device_is_refused_before_it_is_read(tmp_path, capsys):
    start = time.perf_counter()
    line = study_error(tmp_path, capsys, "/dev/zero")
    assert "study file '/dev/zero' is a character device, not a regular file" in line
    assert study_error(tmp_path, capsys, tmp_path).endswith("is a folder, not a regular file")
    with pytest.raises(ParameterError, match="parameter file '/dev/zero' is a character device"):
        load_parameter_file("/dev/zero")
    assert time.perf_counter() - start < 30  # (before: read until the memory ran out)


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "study.fifo"
    os.mkfifo(fifo)
    done = subprocess.run([sys.executable, "-m", "comanip_ros.cli.main", "study", str(fifo), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "is a FIFO (named pipe), not a regular file" in done.stderr


def test_a_file_larger_than_any_study_is_refused_unread(tmp_path, capsys):
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:  # sparse: nothing is written, the size is what counts
        f.truncate(MAX_YAML_FILE_BYTES + 1)
    assert f"is over {MAX_YAML_FILE_BYTES / 2**20:g} MiB" in study_error(tmp_path, capsys, big)
    with pytest.raises(ParameterError, match="is over"):
        load_parameter_file(big)
    exactly = tmp_path / "exactly.yaml"  # at the bound: read (and refused for what it says)
    exactly.write_bytes(b"robot: talos\n" + b"#" * (MAX_YAML_FILE_BYTES - 14) + b"\n")
    assert "nothing to compare" in study_error(tmp_path, capsys, exactly)


# ---------------------------------------------------------------------------- item 6
def _names(n: int, prefix: str) -> list:
    return [f"{prefix}_{i:06d}" for i in range(n)]


@pytest.mark.parametrize("key", ["mass_scale", "torque_scale", "joints"])
def test_name_lists_are_checked_in_linear_time(key):
    """10 times more names may take about 10 times as long, not 100 (60,000 links took minutes)."""
    def parse(n: int):
        return lambda: parse_spec({"robot": "talos", "sweep": [{key: _names(n, "link"), "values": [2.0]}]})

    small, large = best_time(parse(5_000)), best_time(parse(50_000))
    assert large < 20 * small + 0.05, (small, large)


def test_passive_joints_are_checked_in_linear_time(tmp_path):
    def load(n: int):
        def call():
            with pytest.raises(ModelError, match="robot.urdf: cannot read URDF file"):
                run({"robot": {"urdf": str(tmp_path / "missing.urdf"), "passive_joints": _names(n, "joint")},
                     "sweep": [KNEE]})
        return call

    small, large = best_time(load(5_000)), best_time(load(50_000))
    assert large < 20 * small + 0.05, (small, large)


# ---------------------------------------------------------------------------- item 7
@pytest.mark.parametrize("axis", [{"joint": "joint2"}, {"torque_scale": "all"}, {"mass_scale": ["link2"]}],
                         ids=["joint", "torque_scale", "mass_scale"])
def test_a_range_of_values_equal_at_12_digits_is_refused_as_a_repeated_value(axis):
    with pytest.raises(StudySpecError, match=r"sweep\[0\]\.steps: 3 values from 1.0 to 1.0000000000001 give 1 twice"):
        run({"robot": PLANAR, "sweep": [{**axis, "from": 1.0, "to": 1.0000000000001, "steps": 3}]})
    with pytest.raises(StudySpecError, match=r"sweep\[0\]\.values\[1\]: 1 is given twice"):
        run({"robot": PLANAR, "sweep": [{**axis, "values": [1.0, 1.0]}]})


def test_values_that_read_alike_at_six_digits_get_labels_that_tell_them_apart():
    table = run({"robot": PLANAR, "sweep": [{"joint": "joint2", "values": [1.0, 1.0000001, 1.5]}]})
    assert list(table["label"]) == ["joint2=1", "joint2=1.0000001", "joint2=1.5"]
    assert list(run({"robot": PLANAR, "sweep": [KNEE]})["label"]) == ["joint2=0.1", "joint2=0.2"]


# ---------------------------------------------------------------------------- item 8
def test_two_contact_sets_with_the_same_label_are_refused(tmp_path, capsys):
    path = study_file(tmp_path, 'robot: {planar: 5}\nsweep: [{contacts: {"1": [tip], 1: []}}]\n')
    assert "sweep[0].contacts: two sets are named '1'" in study_error(tmp_path, capsys, path)
    with pytest.raises(StudySpecError, match="two sets are named 'True'"):
        run({"robot": PLANAR, "sweep": [{"contacts": {"True": ["tip"], True: []}}]})


# ---------------------------------------------------------------------------- item 9
@pytest.mark.parametrize("text, place", [
    ("robot: {planar: 5}\nweighting: {name: diagonal, weights: [1, 1, -1, 1]}\n",
     "weighting.weights: diagonal weights"),
    ("robot: {planar: 5}\nweighting: {name: diagonal, weights: [1, 1]}\n", "weighting.weights: weights must have 4"),
    ("robot: {planar: 5}\nweighting: {name: joint_accelerations, joint_weights: [1, 2]}\n",
     "weighting.joint_weights: joint_weights must be"),
    ("robot: nosuchrobot\n", "robot: unknown robot preset 'nosuchrobot'"),
    ("robot: {preset: nosuchrobot}\n", "robot: unknown robot preset 'nosuchrobot'"),
    ("robot: {urdf: nosuch.urdf}\n", "robot.urdf: cannot read URDF file"),
    ("robot: {urdf: bad.urdf}\n", "robot.urdf: URDF is not well-formed XML"),
], ids=["weights", "weight count", "joint weights", "preset", "preset key", "urdf missing", "urdf bad"])
def test_model_and_weighting_errors_name_their_place(tmp_path, capsys, text, place):
    (tmp_path / "bad.urdf").write_text('<robot name="x"><link name="a"/><joint')
    path = study_file(tmp_path, text + "sweep: [{joint: joint2, values: [0.1]}]\n")
    assert f"study '{path}': {place}" in study_error(tmp_path, capsys, path)


def test_robot_errors_are_still_model_errors():
    with pytest.raises(ModelError, match="^study: robot: unknown robot preset"):
        run({"robot": "robby", "sweep": [KNEE]})


# ---------------------------------------------------------------------------- item 10
def test_a_study_leaves_no_earlier_output_beside_its_own(tmp_path, capsys):
    out = tmp_path / "out"
    good = study_file(tmp_path, "robot: {planar: 3}\nsweep: [{joint: joint2, values: [0.1, 0.2]}]\n")
    assert cli(["study", str(good), "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {"study.csv", "summary.txt", "study.png"}
    assert cli(["study", str(good), "--out", str(out), "--no-figure"]) == 0
    assert {p.name for p in out.iterdir()} == {"study.csv", "summary.txt"}
    (out / "notes.txt").write_text("mine")  # not the study's: kept
    bad = study_file(tmp_path, "robot: {planar: 3}\nsweep: [{joint: knee, values: [0.1]}]\n", "bad.yaml")
    assert cli(["study", str(bad), "--out", str(out)]) == 2
    assert {p.name for p in out.iterdir()} == {"notes.txt"}
    capsys.readouterr()


def test_figures_replace_only_those_asked_for_and_say_which_they_kept(tmp_path, capsys):
    """``comanip figures --figure 2`` removed an earlier run's other figures (issue 26): they are kept, with
    their numbers in figures.txt (which describes every figure in the folder, in figure order), the run
    says so, and only the figures asked for are replaced (their earlier numbers too)."""
    out = tmp_path / "figures"
    out.mkdir()
    (out / "fig4.png").write_bytes(b"an earlier run's")
    (out / "fig3.png").write_bytes(b"an earlier run's, its numbers lost")
    (out / "fig5.png").write_bytes(b"not ours")
    (out / "figures.txt").write_text("fig1.png:\n  an earlier fig1\nfig4.png:\n  an earlier fig4: area 1.0\n")
    assert cli(["figures", "--figure", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert {p.name for p in out.iterdir()} == {"fig1.png", "fig3.png", "fig4.png", "fig5.png", "figures.txt"}
    assert (out / "fig4.png").read_bytes() == b"an earlier run's" and (out / "fig1.png").stat().st_size > 1000
    text = (out / "figures.txt").read_text()
    assert text.startswith("fig1.png:\n") and "an earlier fig1" not in text
    assert text.endswith("fig4.png:\n  an earlier fig4: area 1.0\n")
    assert "kept from an earlier run (not asked for): fig3.png, fig4.png; figures.txt has no numbers for fig3.png" \
        in printed
    assert "an earlier fig4" not in printed  # (what the run prints is what it drew)


# ---------------------------------------------------------------------------- item 11
def test_clip_must_be_a_bool():
    spec = {"robot": PLANAR, "sweep": [KNEE]}
    for call, given in ((lambda: run(spec, clip="no"), "'no'"),
                        (lambda: evaluate_study(load_spec(spec), clip="no"), "'no'"),
                        (lambda: load_spec(spec, clip=1), "1")):
        with pytest.raises(StudySpecError, match=rf"^study: clip must be True, False or None \(as the file says\), "
                                                 rf"got {given}$"):
            call()
    assert evaluate_study(load_spec(spec), clip=np.bool_(True)).spec.clip is True
    assert run(spec, clip=None).shape == (2,)


# ---------------------------------------------------------------------------- item 12
def test_gravity_has_a_range(tmp_path, capsys):
    path = study_file(tmp_path, "robot: {planar: 5, gravity: [0, -1.0e300, 0]}\n"
                                "sweep: [{joint: joint2, values: [0.1]}]\n")
    assert "robot.gravity[1]: -1e+300 m/s^2 is beyond 1000" in study_error(tmp_path, capsys, path)
    table = run({"robot": {**PLANAR, "gravity": [0, -9.81, 0], "contacts": ["tip"]}, "sweep": [KNEE]})
    assert np.all(np.isfinite(table["torque_guaranteed_acceleration"]))


def test_the_scales_of_two_axes_multiply_within_the_scale_range():
    two = [{"torque_scale": "all", "values": [1e-6, 1.0]},
           {"torque_scale": ["joint2"], "name": "t2", "values": [1e-6, 1.0]}]
    with pytest.raises(StudySpecError, match=r"sweep\[0\] and sweep\[1\]: in case 'torque_scale=1e-06, t2=1e-06' the "
                                             r"scales of joint 'joint2' multiply to 1e-12, outside 1e-06 \.\. 1e\+06"):
        run({"robot": PLANAR, "sweep": two})
    masses = [{"mass_scale": ["link2"], "values": [1e3, 1.0]}, {"mass_scale": ["link2"], "name": "m2", "values": [1e4]}]
    with pytest.raises(StudySpecError, match="scales of link 'link2' multiply to 1e\\+07"):
        run({"robot": PLANAR, "sweep": masses})
    at_the_bound = [{"torque_scale": "all", "values": [1e-3]}, {"torque_scale": "all", "name": "t2", "values": [1e-3]}]
    assert np.all(np.isfinite(run({"robot": PLANAR, "sweep": at_the_bound})["s_in"]))


# ---------------------------------------------------------------------------- item 13
def parameter_file(path: Path, body: str) -> Path:
    path.write_text("/**:\n  ros__parameters:\n" + "".join(f"    {line}\n" for line in body.splitlines()))
    return path


def test_parameter_files_read_numbers_as_rcl_does(tmp_path):
    """PyYAML's YAML 1.1 reads 2.5e3 and 1.0e300 as strings; rcl (the node) as doubles."""
    from comanip_ros.bag.demo import TALOS_PARAMETERS

    flat = load_parameter_file(parameter_file(tmp_path / "p.yaml", yaml.safe_dump(
        {k: v for k, v in TALOS_PARAMETERS.items() if k not in ("area_warn", "area_error")}) +
        "area_warn: 2.5e3\narea_error: 1e3\neffort_limit_values: [1.0e300, 2E+2, -.5, 08]\n"
        "quoted: '2.5e3'\nunderscored: 1_000\nsexagesimal: 1:30\nhex: 0x1F\noctal: 010\n"
        f"int64: 9223372036854775807\nbeyond_int64: 9223372036854775808\nbeyond_double: {HUGE}\n"))
    assert flat["area_warn"] == 2500.0 and flat["area_error"] == 1000.0
    assert flat["effort_limit_values"] == [1e300, 200.0, -0.5, 8.0]
    # strings to rcl too (quoted, or what strtol and strtod do not read whole), and rcl's integers
    assert (flat["quoted"], flat["underscored"], flat["sexagesimal"]) == ("2.5e3", "1_000", "1:30")
    assert (flat["hex"], flat["octal"], flat["int64"]) == (31, 8, 2**63 - 1)
    assert flat["beyond_int64"] == 2.0**63 and isinstance(flat["beyond_int64"], float)
    assert flat["beyond_double"] == HUGE  # strtod's ERANGE: rcl keeps the text
    config = PipelineConfig.from_parameters({k: v for k, v in flat.items() if k in TALOS_PARAMETERS})
    assert config.area_warn == 2500.0


def test_the_study_and_the_parameter_files_read_numbers_alike(tmp_path):
    path = study_file(tmp_path, "robot: {planar: 5}\nsweep: [{torque_scale: all, values: [1e-3, 2.5e3, 1.0e2]}]\n")
    assert load_spec(path).axes[0].values == (1e-3, 2500.0, 100.0)
    assert parse_spec({"robot": PLANAR, "sweep": [{"joint": "joint2", "values": ["1e-3", " 2 "]}]}).axes[0].values == \
        (1e-3, 2.0)  # a dict PyYAML's own loader made holds 1e-3 as a string
    with pytest.raises(StudySpecError, match=r"values\[0\]: must be a number, got '1_000'"):
        parse_spec({"robot": PLANAR, "sweep": [{"joint": "joint2", "values": ["1_000"]}]})


# ---------------------------------------------------------------------------- issue 26, item 6
@pytest.mark.parametrize("params, place", [
    ({"joint_timeout": 10 ** 400}, "joint_timeout"),
    ({"max_rate": -10 ** 400}, "max_rate"),
    ({"effort_limit_joints": ["a", "b"], "effort_limit_values": [1.0, 10 ** 400]}, r"effort_limit_values\[1\]"),
    ({"weights": [10 ** 5000]}, r"weights\[0\]"),  # (beyond 4,300 digits Python refuses to write an integer)
    ({"contacts": ["x"], "contact.x.mu": 10 ** 400}, "contact.x.mu"),
    ({"contacts": ["x"], "contact.x.sole_offset": [0, 10 ** 400, 0]}, r"contact.x.sole_offset\[1\]"),
    ({"contacts": ["x"], "contact.x.pyramid_faces": 10 ** 5000}, "contact.x.pyramid_faces"),
], ids=["number", "negative", "list", "digits", "contact", "vector", "integer"])
def test_an_integer_beyond_the_float_range_is_a_parameter_error_naming_the_parameter(params, place):
    """``PipelineConfig.from_parameters`` (the bag tools' and the API's; a Python dict may hold any
    integer): before, ``OverflowError: int too large to convert to float``. The message stays short."""
    with pytest.raises(ParameterError, match=rf"^{place}: ") as info:
        PipelineConfig.from_parameters(params)
    assert "10^" in str(info.value) and len(str(info.value)) < 200
    config = PipelineConfig.from_parameters({})
    with pytest.raises(ParameterError, match=r"^marker_rate: .*10\^400"):  # a run-time change too
        config.with_dynamic({"marker_rate": 10 ** 400})


def test_a_urdf_path_that_is_no_regular_file_is_refused_unread(tmp_path):
    """``read_urdf_text`` (the node's urdf_path, the CLI's --urdf, a study's robot.urdf) read /dev/zero until
    the memory ran out: what is not a regular file, or is larger than any URDF, is refused, as the
    parameter and study files are."""
    from comanip_ros import RobotModel
    from comanip_ros.core.model import MAX_URDF_FILE_BYTES, read_urdf_text

    start = time.perf_counter()
    with pytest.raises(ModelError, match="URDF file '/dev/zero' is a character device, not a regular file"):
        read_urdf_text("/dev/zero")
    with pytest.raises(ModelError, match="is a character device"):
        RobotModel.from_urdf(Path("/dev/zero"))
    with pytest.raises(ModelError, match="is a folder, not a regular file"):
        read_urdf_text(tmp_path)
    big = tmp_path / "big.urdf"
    with open(big, "wb") as f:  # sparse: nothing is written, the size is what counts
        f.truncate(MAX_URDF_FILE_BYTES + 1)
    with pytest.raises(ModelError, match=f"URDF file '{big}' is over {MAX_URDF_FILE_BYTES / 2**20:g} MiB"):
        read_urdf_text(str(big))
    assert time.perf_counter() - start < 30
    fifo = tmp_path / "robot.fifo"  # (opened, a FIFO waits for a writer: in a process of its own)
    os.mkfifo(fifo)
    done = subprocess.run([sys.executable, "-c", "import sys\nfrom comanip_ros.core.model import read_urdf_text\n"
                           "try:\n    read_urdf_text(sys.argv[1])\nexcept Exception as exc:\n    print(exc)\n",
                           str(fifo)], capture_output=True, text=True, timeout=120)
    assert "is a FIFO (named pipe), not a regular file" in done.stdout, done.stderr


# ---------------------------------------------------------------------------- issue 26, item 5
def test_the_output_folders_of_the_documented_commands_are_ignored_by_git():
    """Every default output folder of ``comanip`` (its parser's ``--out`` defaults, a study's
    ``study_<name>`` for the examples) and every ``--out`` folder of the README's and docs' commands is
    covered by .gitignore, anchored to the clone's root (results/ and comanip_figures/ were not)."""
    import argparse
    import shutil

    from comanip_ros.cli.main import build_parser
    from comanip_ros.study.cli import OUTPUT_PREFIX

    root = Path(__file__).resolve().parents[1]
    inside = shutil.which("git") is not None and subprocess.run(
        ["git", "-C", str(root), "rev-parse", "--is-inside-work-tree"], capture_output=True, timeout=60).returncode == 0
    if not inside or not (root / ".gitignore").is_file():
        pytest.skip("not a git clone with its .gitignore (an installed package, a source archive), or no git")
    folders = set()
    for action in build_parser()._subparsers._group_actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                folders |= {a.default for a in sub._actions if "--out" in a.option_strings and a.default}
    assert {"comanip_demo", "comanip_analysis", "comanip_figures"} <= folders
    folders |= {f"{OUTPUT_PREFIX}{load_spec(path).name}" for path in (root / "examples").glob("*.yaml")}
    for doc in [root / "README.md", *(root / "docs").glob("*.md")]:
        folders |= {m.split("/")[0] for m in re.findall(r"--out[ =]([\w./-]+)", doc.read_text(encoding="utf-8"))}
    assert "results" in folders
    for folder in sorted(folders):
        probe = f"{folder}/comanip.csv"
        done = subprocess.run(["git", "-C", str(root), "check-ignore", "--no-index", "-q", probe], timeout=60)
        assert done.returncode == 0, f"{probe} is not ignored by .gitignore"
        nested = subprocess.run(["git", "-C", str(root), "check-ignore", "--no-index", "-q", f"docs/{probe}"],
                                timeout=60)
        assert nested.returncode == 1, f"docs/{probe} is ignored: {folder}/ is not anchored to the root"
