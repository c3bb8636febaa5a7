"""``comanip analyze`` (analyze_bag and the command line) under bad or unusual input (issue 9): real bags
written with rosbags, the real Talos model of example-robot-data. Every input sample is accounted
for; a bad input is one clear error."""

import csv
import math
import os
import re
import sqlite3
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from comanip_ros.bag.analysis import analyze_bag
from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag
from comanip_ros.cli.main import main as cli
from comanip_ros.core.robots import PRESETS
from comanip_ros.exceptions import BagError, OutputError
from comanip_ros.pipeline import PipelineConfig
from messages import TYPESTORE, T, boolean, imu, joint_state_of, serialize, wrench
from oracle import torque_limit_matrix

JS = "sensor_msgs/msg/JointState"
BOOL = "std_msgs/msg/Bool"
WRENCH = "geometry_msgs/msg/WrenchStamped"
STRING = "std_msgs/msg/String"
URDF_PATH = TALOS_PARAMETERS["urdf_path"]


@pytest.fixture(scope="module")
def talos():
    robot = PRESETS["talos"].load()
    return robot, PRESETS["talos"].standing_configuration(robot)


@pytest.fixture(scope="module")
def demo_bag(tmp_path_factory):
    return write_demo_bag(tmp_path_factory.mktemp("demo") / "sqlite", duration=1.0, rate=50.0, storage="sqlite3")


def write_bag(path, messages, connections=(), storage=StoragePlugin.MCAP):
    """``messages``: (connection key, time s, message or bytes); ``connections``: (key, topic,
    type), in the order they are added (a topic may have several); a connection without a
    message is declared only."""
    with Writer(path, version=9, storage_plugin=storage) as writer:
        conns = {key: writer.add_connection(topic, msgtype, typestore=TYPESTORE) for key, topic, msgtype in connections}
        for key, t, msg in messages:
            writer.write(conns[key], int(round(1e9 * (100.0 + t))), msg if isinstance(msg, bytes) else serialize(msg))
    return path


def rows(summary):
    with open(summary.csv, newline="") as f:
        return list(csv.DictReader(f))


def config(**params):
    return PipelineConfig.from_parameters({"base_orientation": "level", **params})


FEET = ("left_sole_link", "right_sole_link")
BOOL_FEET = {"urdf_path": URDF_PATH, "contacts": list(FEET),
             "contact": {f: {"kind": "surface", "source": "bool", "topic": f"/{f}"} for f in FEET}}


# ---------------------------------------------------------------------------- item 1
def test_model_from_the_bag_after_the_first_samples(talos, tmp_path):
    """The model comes from the bag's /robot_description only, recorded after the first samples,
    after a garbage description, or not at all: rows ``no_model`` until a usable one, then ``ok``,
    in the block replay (one or two processes) as with --write-bag."""
    robot, q = talos
    urdf = PRESETS["talos"].urdf_path().read_text()
    conns = [("d", "/robot_description", STRING), ("j", "/joint_states", JS)]
    msgs = [("j", 0.01 * k, joint_state_of(robot, q)) for k in range(8)]
    msgs += [("d", 0.015, T.String(data="not a urdf at all")), ("d", 0.045, T.String(data=urdf))]
    bag = write_bag(tmp_path / "late", sorted(msgs, key=lambda m: m[1]), conns)
    params = config(contacts=["left_sole_link"], contact={"left_sole_link": {"kind": "surface"}})
    expected = ["no_model"] * 5 + ["ok"] * 3
    one = analyze_bag(bag, params, tmp_path / "one", figure=False)
    assert [r["status"] for r in rows(one)] == expected
    assert one.samples_read == 8 and one.evaluated == 3 and one.skipped == {"no_model": 5}
    assert any("5 joint_states sample(s) without a usable robot model" in w for w in one.warnings)
    two = analyze_bag(bag, params, tmp_path / "two", figure=False, jobs=2)
    assert two.csv.read_text() == one.csv.read_text()
    written = analyze_bag(bag, params, tmp_path / "three", figure=False, write_bag=tmp_path / "outputs")
    assert [r["status"] for r in rows(written)] == expected
    # The topic declared, never published: every sample accounted for, as no_model, and said why.
    silent = write_bag(tmp_path / "silent", [m for m in msgs if m[0] == "j"], conns)
    summary = analyze_bag(silent, params, tmp_path / "four", figure=False)
    assert [r["status"] for r in rows(summary)] == ["no_model"] * 8
    assert any("no robot description yet" in w for w in summary.warnings)


def test_model_changing_in_the_bag_with_worker_processes(talos, tmp_path):
    """A second description later in the bag (other effort limits): the samples after it are
    evaluated with it, with worker processes as in one process (they were refused before)."""
    robot, q = talos
    urdf = PRESETS["talos"].urdf_path().read_text()
    weaker = re.sub(r'effort="([0-9.eE+-]+)"', lambda m: f'effort="{float(m.group(1)) / 2}"', urdf)  # halved
    assert weaker != urdf
    conns = [("d", "/robot_description", STRING), ("j", "/joint_states", JS)]
    msgs = [("d", 0.0, T.String(data=urdf)), ("d", 0.3, T.String(data=weaker))]
    msgs += [("j", 0.001 * k, joint_state_of(robot, q)) for k in range(600)]
    bag = write_bag(tmp_path / "two_models", sorted(msgs, key=lambda m: m[1]), conns)
    params = config(contacts=["left_sole_link"], contact={"left_sole_link": {"kind": "surface"}})
    one = analyze_bag(bag, params, tmp_path / "one", figure=False)
    two = analyze_bag(bag, params, tmp_path / "two", figure=False, jobs=2)
    assert two.csv.read_text() == one.csv.read_text()
    areas = [float(r["horizontal_area"]) for r in rows(one)]
    assert len(areas) == 600 and len(set(areas[:300])) == 1 and len(set(areas[300:])) == 1
    assert areas[300] < areas[0]


def test_an_undecodable_contact_message_is_skipped_not_fatal(talos, tmp_path):
    """As the node, which never receives it: the contact state in force stays, every sample is
    evaluated, and the summary says how many messages of which topic were skipped."""
    robot, q = talos
    conns = [("l", "/left_sole_link", BOOL), ("r", "/right_sole_link", BOOL), ("j", "/joint_states", JS)]
    msgs = [("l", 0.0, boolean(True)), ("r", 0.0, boolean(True)), ("j", 0.01, joint_state_of(robot, q)),
            ("r", 0.015, b"\x00\x01\x00\x00garbage"), ("j", 0.02, joint_state_of(robot, q)),
            ("r", 0.025, boolean(False)), ("j", 0.03, joint_state_of(robot, q))]
    bag = write_bag(tmp_path / "garbled", msgs, conns)
    summary = analyze_bag(bag, config(**BOOL_FEET), tmp_path / "out", figure=False)
    assert [r["contacts"] for r in rows(summary)] == ["left_sole_link|right_sole_link"] * 2 + ["left_sole_link"]
    assert summary.undecodable == {"/right_sole_link": 1}
    assert "warning: topic '/right_sole_link': 1 message(s) that cannot be decoded skipped" in summary.format()


# ---------------------------------------------------------------------------- item 2
@pytest.mark.parametrize("order", [(BOOL, WRENCH), (WRENCH, BOOL)])
def test_every_connection_of_a_contact_topic_is_type_checked(talos, tmp_path, order):
    robot, q = talos
    conns = [("j", "/joint_states", JS), ("a", "/left_sole_link", order[0]), ("b", "/left_sole_link", order[1]),
             ("r", "/right_sole_link", BOOL)]
    value = {BOOL: boolean(True), WRENCH: wrench(500.0)}
    msgs = [("a", 0.0, value[order[0]]), ("b", 0.001, value[order[1]]), ("r", 0.0, boolean(True)),
            ("j", 0.01, joint_state_of(robot, q))]
    bag = write_bag(tmp_path / "two_types", msgs, conns)
    with pytest.raises(BagError, match=r"topic '/left_sole_link' has type geometry_msgs/msg/WrenchStamped "
                                       r"\(2 connections: .*\), expected std_msgs/msg/Bool"):
        analyze_bag(bag, config(**BOOL_FEET), tmp_path / "out", figure=False)


def test_every_connection_of_the_joint_topic_is_type_checked(talos, tmp_path):
    """A String connection on /joint_states before the JointState one is refused, not read as an
    undecodable sample."""
    robot, q = talos
    conns = [("s", "/joint_states", STRING), ("j", "/joint_states", JS)]
    msgs = [("s", 0.0, T.String(data="hello")), ("j", 0.01, joint_state_of(robot, q))]
    bag = write_bag(tmp_path / "string_first", msgs, conns)
    with pytest.raises(BagError, match="topic '/joint_states' has type std_msgs/msg/String"):
        analyze_bag(bag, config(urdf_path=URDF_PATH), tmp_path / "out", figure=False)


# ---------------------------------------------------------------------------- item 8
def test_sqlite3_timestamp_that_is_not_a_number(demo_bag, tmp_path, capsys):
    bag = tmp_path / "text_time"
    shutil.copytree(demo_bag, bag)
    db = next(bag.glob("*.db3"))
    with sqlite3.connect(db) as con:
        con.execute("UPDATE messages SET timestamp = 'noon' WHERE id = 7")
    config_file = tmp_path / "talos.yaml"
    _write_parameter_file(config_file, TALOS_PARAMETERS)
    with pytest.raises(BagError, match="timestamp 'noon', not a whole number of nanoseconds"):
        analyze_bag(bag, PipelineConfig.from_parameters(TALOS_PARAMETERS), tmp_path / "out", figure=False)
    assert cli(["analyze", str(bag), "--config", str(config_file), "--out", str(tmp_path / "o2"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("comanip: error: bag ") and "noon" in err[0]


def _write_parameter_file(path, params):
    import yaml

    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}))
    return path


# ---------------------------------------------------------------------------- item 9
def test_two_contacts_on_one_topic_both_get_its_messages(talos, tmp_path):
    """As the node, which subscribes once per contact: both contacts follow the one topic."""
    robot, q = talos
    conns = [("f", "/feet", BOOL), ("j", "/joint_states", JS)]
    msgs = []
    for k in range(6):
        msgs.append(("f", 0.01 * k, boolean(k < 3)))
        msgs.append(("j", 0.01 * k + 0.005, joint_state_of(robot, q)))
    bag = write_bag(tmp_path / "one_topic", msgs, conns)
    params = config(urdf_path=URDF_PATH, contacts=list(FEET),
                    contact={f: {"kind": "surface", "source": "bool", "topic": "/feet"} for f in FEET})
    for jobs in (1, 2):
        summary = analyze_bag(bag, params, tmp_path / f"out{jobs}", figure=False, jobs=jobs)
        assert [r["contacts"] for r in rows(summary)] == ["left_sole_link|right_sole_link"] * 3 + [""] * 3
        assert summary.messages["/feet"] == 6


# ---------------------------------------------------------------------------- item 16
def test_a_configured_joint_topic_absent_from_the_bag_is_named(talos, tmp_path):
    robot, q = talos
    bag = write_bag(tmp_path / "legs", [("j", 0.01 * k, joint_state_of(robot, q)) for k in range(3)],
                    [("j", "/legs", JS)])
    summary = analyze_bag(bag, config(urdf_path=URDF_PATH, joint_states_topics=["/legs", "/nope"]),
                          tmp_path / "out", figure=False)
    assert summary.samples_read == 3
    assert any("'/nope'" in w and "not in the bag" in w for w in summary.warnings)
    assert "warning: joint_states topic '/nope' is not in the bag" in summary.format()


# ---------------------------------------------------------------------------- item 17
@pytest.mark.parametrize("read_ahead", [True, False])
def test_header_stamps_are_printed_exactly(talos, tmp_path, read_ahead):
    """From sec and nanosec, digit for digit (a float64 cannot tell ...789 from ...790)."""
    robot, q = talos
    stamps = [(1_700_000_000, 123_456_789), (1_700_000_000, 123_456_790), (1_700_000_000, 123_456_791),
              (0, 5), (-1, 500_000_000), (2_147_483_647, 999_999_999)]
    msgs = []
    for k, (sec, nanosec) in enumerate(stamps):
        msg = joint_state_of(robot, q)
        msg.header.stamp = T.Time(sec=sec, nanosec=nanosec)
        msgs.append(("j", 0.01 * k, msg))
    bag = write_bag(tmp_path / "stamps", msgs, [("j", "/joint_states", JS)])
    # Without read-ahead (an output bag is written): the samples are taken one by one.
    summary = analyze_bag(bag, config(urdf_path=URDF_PATH), tmp_path / "out", figure=False,
                          write_bag=None if read_ahead else tmp_path / "outputs")
    assert [r["stamp"] for r in rows(summary)] == ["1700000000.123456789", "1700000000.123456790",
                                                   "1700000000.123456791", "0.000000005", "-0.500000000",
                                                   "2147483647.999999999"]


@pytest.mark.parametrize("bad", ["nan", "undecodable"])
def test_one_bad_sample_changes_nothing_but_its_row(talos, tmp_path, bad, logged):
    """A bad joint_states sample inside a block read ahead is its own row and nothing else: no
    "clock jumped back" (the contacts and IMU messages read since are later, not a jump), so no
    reset that forgot the IMU's orientation and changed the rows after it."""
    robot, q = talos
    conns = [("j", "/joint_states", JS), ("i", "/imu", "sensor_msgs/msg/Imu")] + [(f, f"/{f}", BOOL) for f in FEET]
    msgs = [(f, 0.5 * k, boolean(True)) for k in range(7) for f in FEET]
    tilt = (math.sin(0.1), 0.0, 0.0, math.cos(0.1))  # 0.2 rad about x: another area than level's
    msgs += [("i", 1.0 * k + 0.001, imu(tilt, t=1.0 * k)) for k in range(3)]

    def bag(name, broken):
        joints = []
        for k in range(300):
            msg = bytes(serialize(joint_state_of(robot, q, t=0.01 * k)))
            if broken and k == 150:
                if bad == "nan":
                    sample = joint_state_of(robot, q, t=0.01 * k)
                    sample.position[3] = float("nan")
                    msg = bytes(serialize(sample))
                else:
                    msg = msg[:20]
            joints.append(("j", 0.01 * k, msg))
        return write_bag(tmp_path / name, sorted(msgs + joints, key=lambda m: m[1]), conns)

    params = PipelineConfig.from_parameters({**BOOL_FEET, "imu_topic": "/imu", "base_timeout": 1.5})
    clean = rows(analyze_bag(bag("clean", False), params, tmp_path / "clean", figure=False))
    assert [r["base_orientation"] for r in clean[1:]] == ["imu"] * 299  # (the first is before the IMU's first)
    broken = rows(analyze_bag(bag("broken", True), params, tmp_path / "broken", figure=False))
    assert len(broken) == len(clean) == 300
    assert broken[150]["status"] == bad and clean[150]["status"] == "ok"
    assert [r for k, r in enumerate(broken) if k != 150] == [r for k, r in enumerate(clean) if k != 150]
    assert not [r for r in logged if "clock jumped back" in r.getMessage()]


def test_a_jump_back_in_the_bag_is_the_same_read_ahead_or_one_by_one(talos, tmp_path, logged):
    """A bag whose metadata lists its file twice plays it twice: the log time jumps back once. The
    messages read ahead before the jump are taken at their own times, then the jump resets the
    pipeline, exactly as when every sample is taken as it is read (with an output bag)."""
    import yaml

    robot, q = talos
    conns = [("j", "/joint_states", JS), ("i", "/imu", "sensor_msgs/msg/Imu")] + [(f, f"/{f}", BOOL) for f in FEET]
    msgs = [(f, 0.5 * k, boolean(True)) for k in range(4) for f in FEET]
    msgs += [("i", 0.7 * k + 0.001, imu((math.sin(0.1), 0.0, 0.0, math.cos(0.1)), t=0.7 * k)) for k in range(3)]
    msgs += [("j", 0.01 * k, joint_state_of(robot, q, t=0.01 * k)) for k in range(180)]
    bag = write_bag(tmp_path / "twice", sorted(msgs, key=lambda m: m[1]), conns)
    meta_path = bag / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    info = meta["rosbag2_bagfile_information"]
    info["relative_file_paths"] *= 2
    info["files"] *= 2
    meta_path.write_text(yaml.safe_dump(meta))
    params = PipelineConfig.from_parameters({**BOOL_FEET, "imu_topic": "/imu", "base_timeout": 1.5})
    summary = analyze_bag(bag, params, tmp_path / "ahead", figure=False)
    ahead = rows(summary)
    jumps = sum(r.getMessage().startswith("clock jumped back") for r in logged)
    one_by_one = rows(analyze_bag(bag, params, tmp_path / "one", figure=False, write_bag=tmp_path / "outputs"))
    assert any("log time jumped back 1 time(s)" in w for w in summary.warnings), summary.warnings
    assert len(ahead) == 360 and jumps == 1
    assert sum(r.getMessage().startswith("clock jumped back") for r in logged) == 2
    assert ahead == one_by_one



def test_the_read_ahead_looks_for_a_jump_back_only_at_a_time_before_the_latest(demo_bag, tmp_path, monkeypatch):
    """The read-ahead takes what it holds before a jump back (the test above); a bag whose time never
    goes back by the jump tolerance asks it at no message (every message of the bag did)."""
    from comanip_ros.bag.replay import JointReadAhead

    asked = []
    before = JointReadAhead.before
    monkeypatch.setattr(JointReadAhead, "before", lambda self, now: asked.append(now) or before(self, now))
    summary = analyze_bag(demo_bag, PipelineConfig.from_parameters(TALOS_PARAMETERS), tmp_path / "out", figure=False)
    assert summary.samples_read == 51 and len(rows(summary)) == 51
    assert asked == []


# ---------------------------------------------------------------------------- item 18
def test_frame_names_with_commas_and_quotes_keep_the_csv_columns(talos, tmp_path):
    robot, q = talos
    odd = ('left,sole "link"', "right_sole_link")
    urdf = PRESETS["talos"].urdf_path().read_text().replace('"left_sole_link"', '"left,sole &quot;link&quot;"')
    conns = [("l", "/l", BOOL), ("r", "/r", BOOL), ("j", "/joint_states", JS)]
    msgs = [("l", 0.0, boolean(True)), ("r", 0.0, boolean(True)), ("j", 0.01, joint_state_of(robot, q)),
            ("r", 0.015, boolean(False)), ("j", 0.02, joint_state_of(robot, q))]
    bag = write_bag(tmp_path / "odd", msgs, conns)
    params = config(robot_description=urdf, contacts=list(odd),
                    contact={odd[0]: {"kind": "surface", "source": "bool", "topic": "/l"},
                             odd[1]: {"kind": "surface", "source": "bool", "topic": "/r"}})
    summary = analyze_bag(bag, params, tmp_path / "out", figure=False)
    table = rows(summary)
    assert [r["contacts"] for r in table] == ['left,sole "link"|right_sole_link', 'left,sole "link"']
    assert all(len(r) == 17 and None not in r for r in table)  # no column spilled over
    assert all(float(r["horizontal_area"]) > 0 for r in table) and table[0]["base_orientation"] == "level"


# ---------------------------------------------------------------------------- item 21
def test_corrupt_metadata_is_one_line_naming_file_and_position(demo_bag, tmp_path, capsys):
    bag = tmp_path / "corrupt_metadata"
    shutil.copytree(demo_bag, bag)
    metadata = bag / "metadata.yaml"
    lines = metadata.read_text().splitlines()
    lines[3] += " : : ["
    metadata.write_text("\n".join(lines) + "\n")
    with pytest.raises(BagError) as error:
        analyze_bag(bag, PipelineConfig.from_parameters(TALOS_PARAMETERS), tmp_path / "out", figure=False)
    message = str(error.value)
    assert "\n" not in message and f"{metadata} line 4, column " in message
    config_file = _write_parameter_file(tmp_path / "talos.yaml", TALOS_PARAMETERS)
    assert cli(["analyze", str(bag), "--config", str(config_file), "--out", str(tmp_path / "o2"), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"comanip: error: cannot open bag '{bag}': {metadata} line 4")


# ---------------------------------------------------------------------------- item 22
def test_sqlite3_metadata_counting_messages_the_database_lacks_warns(demo_bag, tmp_path):
    bag = tmp_path / "short_db"
    shutil.copytree(demo_bag, bag)
    with sqlite3.connect(next(bag.glob("*.db3"))) as con:
        (topic_id,) = con.execute("SELECT id FROM topics WHERE name = '/joint_states'").fetchone()
        con.execute("DELETE FROM messages WHERE topic_id = ? AND id % 2 = 0", (topic_id,))
        (left,) = con.execute("SELECT COUNT(*) FROM messages WHERE topic_id = ?", (topic_id,)).fetchone()
    summary = analyze_bag(bag, PipelineConfig.from_parameters(TALOS_PARAMETERS), tmp_path / "out", figure=False)
    assert summary.samples_read == left
    assert any(f"'/joint_states' ({JS}): the bag's metadata counts 51 messages, {left} could be read: the bag may be corrupt" in w
               for w in summary.warnings)
    assert "warning: topic '/joint_states'" in summary.format()
    assert summary.partial and f"PARTIAL: read only in part: {left} of 51 joint_states messages" in summary.format()
    # An intact bag: no warning.
    assert analyze_bag(demo_bag, PipelineConfig.from_parameters(TALOS_PARAMETERS), tmp_path / "o2",
                       figure=False).warnings == []


# ---------------------------------------------------------------------------- item 5
def _unwritable_folder(tmp_path) -> Path:
    """An existing folder this process cannot write into: a read-only one, or for root (who may
    write anywhere on a normal file system) /sys or /proc, where nothing can be created. Skips (only
    the case that needs it) where there is none."""
    if os.geteuid() != 0:
        folder = tmp_path / "read_only"
        folder.mkdir()
        folder.chmod(0o500)
        return folder
    for candidate in (Path("/sys"), Path("/proc")):
        if candidate.is_dir():
            try:
                (candidate / "comanip-probe").touch()
            except OSError:
                return candidate
            (candidate / "comanip-probe").unlink()
    pytest.skip("no unwritable folder on this machine")


@pytest.fixture(scope="module")
def junk_bag(demo_bag, tmp_path_factory):
    """The demo bag with its database replaced by junk: reading it would raise BagError."""
    junk = tmp_path_factory.mktemp("junk") / "junk"
    junk.mkdir()
    for f in demo_bag.iterdir():
        (junk / f.name).write_bytes(b"not a database" * 100 if f.suffix == ".db3" else f.read_bytes())
    return junk


def _output_place(tmp_path, place: str) -> Path:
    if place in ("a file", "under a file"):
        a_file = tmp_path / "a_file"
        a_file.write_text("keep me")
        return a_file if place == "a file" else a_file / "sub"
    if place == "CSV name taken by a folder":
        (tmp_path / "taken" / "comanip.csv").mkdir(parents=True)
        return tmp_path / "taken"
    unwritable = _unwritable_folder(tmp_path)  # skips this case alone where none can be had
    return unwritable if place == "unwritable folder" else unwritable / "outputs"


@pytest.mark.parametrize("option, place, match", [
    ("out", "a file", "is a file, not a folder"),
    ("out", "under a file", "is a file"),
    ("out", "unwritable folder", "is not writable"),
    ("out", "CSV name taken by a folder", "comanip.csv': it is a folder"),
    ("write_bag", "a file", "exists already"),
    ("write_bag", "under a file", "is a file"),
    ("write_bag", "under an unwritable folder", "is not writable"),
], ids=lambda x: x.replace(" ", "_") if isinstance(x, str) and " " in x else None)
def test_output_places_are_checked_before_the_analysis(junk_bag, tmp_path, option, place, match):
    """--out or --write-bag an existing file, a path under a file, an unwritable folder, a CSV name
    taken by a folder: one OutputError naming it, before the bag is read (here a corrupt bag, which
    would raise BagError once read). One case each: a place that cannot be set up skips only its own."""
    params = PipelineConfig.from_parameters(TALOS_PARAMETERS)
    where = _output_place(tmp_path, place)
    with pytest.raises(OutputError, match=match):
        if option == "out":
            analyze_bag(junk_bag, params, where, figure=False)
        else:
            analyze_bag(junk_bag, params, tmp_path / "out", figure=False, write_bag=where)
    if place.endswith("file"):
        assert (tmp_path / "a_file").read_text() == "keep me"


def test_good_output_places_let_the_corrupt_bag_fail(junk_bag, tmp_path):
    with pytest.raises(BagError):  # with good output places, the corrupt bag is what fails
        analyze_bag(junk_bag, PipelineConfig.from_parameters(TALOS_PARAMETERS), tmp_path / "out", figure=False,
                    write_bag=tmp_path / "new_bag")


@pytest.mark.parametrize("jobs", [0, -1, 2.5, "2", True, None])
def test_bad_jobs_or_config_arguments(demo_bag, tmp_path, jobs):
    with pytest.raises(BagError, match="jobs must be"):
        analyze_bag(demo_bag, PipelineConfig.from_parameters(TALOS_PARAMETERS), tmp_path, figure=False, jobs=jobs)
    with pytest.raises(BagError, match="config must be a PipelineConfig"):
        analyze_bag(demo_bag, TALOS_PARAMETERS, tmp_path, figure=False)
    for name in ("../outside", "", "a/b", None):
        with pytest.raises(BagError, match="name must be a plain file name"):
            analyze_bag(demo_bag, PipelineConfig.from_parameters(TALOS_PARAMETERS), tmp_path / "in", name=name)
    assert not (tmp_path / "outside.csv").exists()


def test_description_from_the_bag_is_never_a_file_name(talos, tmp_path):
    """A /robot_description that is not XML is refused (not opened as a local file), and one with
    a byte-order mark is read."""
    robot, q = talos
    urdf = PRESETS["talos"].urdf_path().read_text()
    decoy = tmp_path / "decoy.urdf"
    decoy.write_text(urdf)
    conns = [("d", "/robot_description", STRING), ("j", "/joint_states", JS)]
    msgs = [("d", 0.0, T.String(data=str(decoy))), ("j", 0.01, joint_state_of(robot, q)),
            ("d", 0.015, T.String(data="\ufeff" + urdf)), ("j", 0.02, joint_state_of(robot, q))]
    bag = write_bag(tmp_path / "names", msgs, conns)
    feet = PRESETS["talos"].contacts
    params = config(contacts=[c.frame for c in feet], contact={c.frame: {"kind": "surface"} for c in feet})
    summary = analyze_bag(bag, params, tmp_path / "out", figure=False)
    assert [r["status"] for r in rows(summary)] == ["no_model", "ok"]
    # The CSV's column is the torque-limit ellipse's area from the constrained dynamics (both soles,
    # level base): pi sqrt(det A_xy) of the oracle's Jtau.
    A = torque_limit_matrix(robot, feet, q)
    truth = math.pi * math.sqrt(np.linalg.det(A[:2, :2]))
    assert truth > 1.0
    assert float(rows(summary)[1]["horizontal_area"]) == pytest.approx(truth, rel=1e-7, abs=0.0)  # (the CSV has 9 digits)
