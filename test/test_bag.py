"""Bag analysis on real rosbag2 recordings written by rosbags, both storage formats."""

import csv
import math
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.bag.analysis import BagError, analyze_bag
from comanip_ros.bag.columns import CSV_COLUMNS
from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag
from comanip_ros.conversion.cdr import JointStateDecoder, ValueDecoder
from comanip_ros.cli.main import main as cli
from comanip_ros.core.robots import PRESETS
from comanip_ros.exceptions import OutputError
from comanip_ros.pipeline import BalancePipeline, PipelineConfig
from comanip_ros.conversion.messages import MessageTypes, imu_values, odometry_values, wrench_force
from messages import TYPESTORE, boolean, imu, joint_state, joint_state_of, odometry, serialize, wrench

CONFIG = PipelineConfig.from_parameters(TALOS_PARAMETERS)
TALOS_YAML = str(Path(__file__).parents[1] / "config" / "talos.yaml")


@pytest.fixture(scope="module")
def demo_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("bags")
    return {storage: write_demo_bag(root / storage, duration=3.0, rate=100.0, storage=storage)
            for storage in ("mcap", "sqlite3")}


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_demo_bag_analysis_both_formats(demo_bags, tmp_path):
    results = {}
    for storage, bag in demo_bags.items():
        summary = analyze_bag(bag, CONFIG, tmp_path / storage)
        rows = _rows(summary.csv)
        assert list(rows[0]) == list(CSV_COLUMNS)
        assert summary.samples_read == len(rows) == 301  # every sample accounted for
        assert summary.evaluated + sum(summary.skipped.values()) == summary.samples_read
        assert summary.evaluated == 301 and summary.decoder_fallbacks == 0
        assert summary.figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert {r["contacts"] for r in rows} == {"left_sole_link|right_sole_link", "left_sole_link"}
        assert summary.time_below["area_warn"] > 0.5  # single support is below 2500
        results[storage] = [(r["t"], r["horizontal_area"], r["contacts"]) for r in rows]
    assert results["mcap"] == results["sqlite3"]


def test_time_below_each_threshold_is_the_time_of_the_samples_below_it(demo_bags, tmp_path):
    """The summary's time below area_warn and area_error, from the CSV: each ok sample stands for the time
    to the next one (the last for the median step), counted when its area is below the threshold. The
    demo's weight shift has samples on both sides of area_warn, none below area_error."""
    summary = analyze_bag(demo_bags["mcap"], CONFIG, tmp_path / "out", figure=False)
    rows = [r for r in _rows(summary.csv) if r["status"] == "ok"]
    t = np.array([float(r["t"]) for r in rows])
    area = np.array([float(r["horizontal_area"]) for r in rows])
    dt = np.append(np.diff(t), np.median(np.diff(t)))
    for name in ("area_warn", "area_error"):
        threshold = getattr(CONFIG, name)
        assert summary.time_below[name] == pytest.approx(float(dt[area < threshold].sum()), rel=1e-12, abs=1e-12)
        above = float(dt[area >= threshold].sum())
        assert summary.time_below[name] + above == pytest.approx(float(dt.sum()))
    assert 0.5 < summary.time_below["area_warn"] < float(dt.sum()) - 0.5  # both sides of area_warn
    assert summary.time_below["area_error"] == 0.0 and area.min() > CONFIG.area_error


def _independent_replay(bag, config):
    """Expected per-sample area and contact set, from rosbags' own deserialiser, a textbook
    hysteresis and the core directly (no pipeline code)."""
    robot = PRESETS["talos"].load()
    analyzer = ManipulabilityAnalyzer(robot, ())
    contacts = {c.topic: c for c in config.contacts}
    in_contact = {c.frame: False for c in config.contacts}
    imu = None
    expected = []
    with Reader(bag) as reader:
        for conn, timestamp, raw in reader.messages():
            msg = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
            if conn.topic in contacts:
                c = contacts[conn.topic]
                f = abs(msg.wrench.force.z)
                if f > c.force_on:
                    in_contact[c.frame] = True
                elif f < c.force_off:
                    in_contact[c.frame] = False
            elif conn.topic == "/base_imu":
                imu = (msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w)
            elif conn.topic == "/joint_states":
                q = robot.neutral()
                q[3:7] = imu if imu is not None else (0, 0, 0, 1)
                for name, p in zip(msg.name, msg.position):
                    q[robot.joint(name).idx_q] = p
                active = [c for c in PRESETS["talos"].contacts if in_contact[c.frame]]
                e = analyzer.compute(q, contacts=active)
                expected.append(("|".join(c.frame for c in active), e.horizontal_area, e.radii))
    return expected


def test_analysis_equals_direct_core_evaluation(demo_bags, tmp_path):
    bag = demo_bags["mcap"]
    summary = analyze_bag(bag, CONFIG, tmp_path, figure=False)
    rows = _rows(summary.csv)
    expected = _independent_replay(bag, CONFIG)
    assert len(rows) == len(expected)
    # The velocity is projected onto the contacts and the base twist comes from the IMU; the shape
    # does not depend on velocity, so area and radii must match the static evaluation exactly.
    for row, (cset, area, radii) in zip(rows, expected):
        assert row["status"] == "ok" and row["contacts"] == cset
        assert float(row["horizontal_area"]) == pytest.approx(area, rel=1e-8)
        np.testing.assert_allclose([float(row[k]) for k in ("r1", "r2", "r3")], radii, rtol=1e-8)


def _write_bag(path, messages, storage=StoragePlugin.MCAP):
    """messages: (topic, msgtype, time_s, message or raw bytes)."""
    with Writer(path, version=9, storage_plugin=storage) as writer:
        conns = {}
        for topic, msgtype, t, msg in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            data = msg if isinstance(msg, bytes) else serialize(msg)
            writer.write(conns[topic], int(round(1e9 * (100.0 + t))), data)
    return path


BOOL_FEET = {"urdf_path": TALOS_PARAMETERS["urdf_path"], "contacts": ["left_sole_link", "right_sole_link"],
             "contact": {f: {"kind": "surface", "source": "bool", "topic": f"/{f}"}
                         for f in ("left_sole_link", "right_sole_link")},
             "base_orientation": "level"}


def test_state_in_force_at_each_sample(tmp_path):
    """A contact switching between two samples applies from the next sample on, not before."""
    robot = PRESETS["talos"].load()
    q = PRESETS["talos"].standing_configuration(robot)
    msgs = [("/left_sole_link", "std_msgs/msg/Bool", 0.0, boolean(True)),
            ("/right_sole_link", "std_msgs/msg/Bool", 0.0, boolean(True))]
    for k in range(10):
        msgs.append(("/joint_states", "sensor_msgs/msg/JointState", 0.01 + 0.1 * k, joint_state_of(robot, q)))
    msgs.append(("/right_sole_link", "std_msgs/msg/Bool", 0.505, boolean(False)))
    msgs.sort(key=lambda m: m[2])
    for k in range(5):  # keep the sources fresh
        msgs.append(("/left_sole_link", "std_msgs/msg/Bool", 0.2 * k + 0.001, boolean(True)))
    msgs.sort(key=lambda m: m[2])
    bag = _write_bag(tmp_path / "switch", msgs)
    summary = analyze_bag(bag, PipelineConfig.from_parameters(BOOL_FEET), tmp_path / "out", figure=False)
    rows = _rows(summary.csv)
    sets = [r["contacts"] for r in rows]
    assert sets == ["left_sole_link|right_sole_link"] * 5 + ["left_sole_link"] * 5


def test_bad_samples_are_accounted_for(tmp_path):
    robot = PRESETS["talos"].load()
    q = PRESETS["talos"].standing_configuration(robot)
    good = joint_state_of(robot, q)
    nan = joint_state(good.name, np.where(np.arange(len(good.name)) == 3, np.nan, good.position))
    partial = joint_state(list(good.name)[:-1], good.position[:-1])
    msgs = [("/left_sole_link", "std_msgs/msg/Bool", 0.0, boolean(True)),
            ("/right_sole_link", "std_msgs/msg/Bool", 0.0, boolean(False))]
    msgs += [("/joint_states", "sensor_msgs/msg/JointState", 0.01, partial),  # a joint never received
             ("/joint_states", "sensor_msgs/msg/JointState", 0.02, good),
             ("/joint_states", "sensor_msgs/msg/JointState", 0.03, nan),
             ("/joint_states", "sensor_msgs/msg/JointState", 0.04, good),
             ("/joint_states", "sensor_msgs/msg/JointState", 0.05, b"\x00\x01\x00\x00garbage")]
    bag = _write_bag(tmp_path / "bad", msgs)
    summary = analyze_bag(bag, PipelineConfig.from_parameters(BOOL_FEET), tmp_path / "out", figure=False)
    rows = _rows(summary.csv)
    assert [r["status"] for r in rows] == ["missing", "ok", "nan", "ok", "undecodable"]
    assert rows[4]["stamp"] == "" and rows[2]["stamp"] != ""  # unknown: blank, as the other unknown fields
    assert summary.samples_read == 5 and summary.evaluated == 2
    assert summary.skipped == {"missing": 1, "nan": 1, "undecodable": 1}
    assert "skipped (nan): 1" in summary.format()


def test_bad_bags_fail_with_a_clear_message(demo_bags, tmp_path, capsys):
    config_file = Path(__file__).parents[1] / "config" / "talos.yaml"
    with pytest.raises(BagError, match="no bag at"):
        analyze_bag(tmp_path / "missing", CONFIG, tmp_path / "o1")
    # A truncated mcap file.
    bag = demo_bags["mcap"]
    broken = tmp_path / "truncated"
    broken.mkdir()
    for f in bag.iterdir():
        data = f.read_bytes()
        (broken / f.name).write_bytes(data[: len(data) // 2] if f.suffix == ".mcap" else data)
    with pytest.raises(BagError, match="cannot open bag|corrupt or truncated"):
        analyze_bag(broken, CONFIG, tmp_path / "o2")
    # Garbage instead of a database.
    junk = tmp_path / "junk"
    junk.mkdir()
    for f in demo_bags["sqlite3"].iterdir():
        (junk / f.name).write_bytes(b"not a database" * 100 if f.suffix == ".db3" else f.read_bytes())
    with pytest.raises(BagError):
        analyze_bag(junk, CONFIG, tmp_path / "o3")
    # A topic of the wrong type, and a missing contact topic.
    wrong = _write_bag(tmp_path / "wrong", [("/joint_states", "std_msgs/msg/Bool", 0.0, boolean(True))])
    with pytest.raises(BagError, match="has type std_msgs/msg/Bool, expected sensor_msgs/msg/JointState"):
        analyze_bag(wrong, CONFIG, tmp_path / "o4")
    robot = PRESETS["talos"].load()
    only_joints = _write_bag(tmp_path / "only", [("/joint_states", "sensor_msgs/msg/JointState", 0.0,
                                                  joint_state_of(robot, robot.neutral()))])
    with pytest.raises(BagError, match="topic '/left_ankle_ft'"):
        analyze_bag(only_joints, CONFIG, tmp_path / "o5")
    # The command line: one line and exit code 2, no traceback.
    assert cli(["analyze", str(only_joints), "--config", str(config_file), "--out", str(tmp_path / "o6")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("comanip: error: topic '/left_ankle_ft'") and "Traceback" not in err
    assert cli(["analyze", str(broken), "--config", str(config_file), "--out", str(tmp_path / "o7")]) == 2
    assert cli(["analyze", str(bag), "--config", str(tmp_path / "none.yaml")]) == 2


def test_several_processes_give_the_same_rows(demo_bags, tmp_path):
    one = analyze_bag(demo_bags["mcap"], CONFIG, tmp_path / "one", figure=False)
    two = analyze_bag(demo_bags["mcap"], CONFIG, tmp_path / "two", figure=False, jobs=2)
    assert one.csv.read_text() == two.csv.read_text()


def test_output_bag_reads_back(demo_bags, tmp_path):
    out = tmp_path / "outputs"
    summary = analyze_bag(demo_bags["mcap"], CONFIG, tmp_path / "o", write_bag=out, figure=False)
    with Reader(out) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert types == {"/comanip/radii": "geometry_msgs/msg/Vector3Stamped",
                         "/comanip/axes": "geometry_msgs/msg/PoseStamped",
                         "/comanip/center": "geometry_msgs/msg/Vector3Stamped",
                         "/comanip/horizontal_area": "std_msgs/msg/Float64",
                         "/comanip/metrics": "comanip_ros/msg/BalanceMetrics",
                         "/comanip/markers": "visualization_msgs/msg/MarkerArray",
                         "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
        assert counts["/comanip/radii"] == counts["/comanip/horizontal_area"] == summary.evaluated
        assert counts["/comanip/metrics"] == summary.evaluated
        assert 50 < counts["/comanip/markers"] <= 3.0 * 30 + 1
        areas = [TYPESTORE.deserialize_cdr(raw, c.msgtype).data
                 for c, _, raw in reader.messages() if c.topic == "/comanip/horizontal_area"]
        # the stamped message, read with the definition the bag itself holds (as Foxglove reads it)
        (metrics,) = [c for c in reader.connections if c.topic == "/comanip/metrics"]
        own = get_typestore(Stores.EMPTY)
        own.register(get_types_from_msg(metrics.msgdef.data, metrics.msgtype))
        stamped = [own.deserialize_cdr(raw, metrics.msgtype) for c, _, raw in reader.messages([metrics])]
    rows = _rows(summary.csv)
    np.testing.assert_allclose(areas, [float(r["horizontal_area"]) for r in rows], rtol=1e-8)
    np.testing.assert_allclose([m.horizontal_area for m in stamped], areas, rtol=0)
    assert [Decimal(m.header.stamp.sec) + Decimal(m.header.stamp.nanosec) / 10**9 for m in stamped] == \
        [Decimal(r["stamp"]) for r in rows]
    with pytest.raises(OutputError, match="exists already"):
        analyze_bag(demo_bags["mcap"], CONFIG, tmp_path / "o", write_bag=out)


def test_demo_command_end_to_end(tmp_path, capsys):
    assert cli(["demo", "--out", str(tmp_path), "--duration", "2", "--rate", "50", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "joint_states samples: 101 read, 101 evaluated" in out
    for name in ("comanip.csv", "comanip.png", "summary.txt"):
        assert (tmp_path / name).stat().st_size > 100


def test_joint_state_decoder_matches_rosbags(demo_bags):
    decoder = JointStateDecoder(TYPESTORE)
    with Reader(demo_bags["sqlite3"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/joint_states"]
        for _, _, raw in reader.messages(connections=conns):
            ref = TYPESTORE.deserialize_cdr(raw, "sensor_msgs/msg/JointState")
            fast = decoder.decode(raw)
            assert fast.name == tuple(ref.name)
            assert np.array_equal(fast.position, ref.position) and np.array_equal(fast.velocity, ref.velocity)
            assert (fast.header.stamp.sec, fast.header.stamp.nanosec) == (ref.header.stamp.sec, ref.header.stamp.nanosec)
    assert decoder.fallbacks == 0
    # Names changing between messages are re-read; a truncated message falls back and raises.
    a = serialize(joint_state(["a", "b"], [1.0, 2.0]))
    b = serialize(joint_state(["a", "c", "d"], [1.0, 2.0, 3.0], [0.1, 0.2, 0.3]))
    assert decoder.decode(a).name == ("a", "b") and decoder.decode(b).name == ("a", "c", "d")
    assert decoder.decode(a).name == ("a", "b")
    with pytest.raises(Exception):
        decoder.decode(b[:-9])
    assert math.isfinite(decoder.decode(b).velocity.sum())


def test_value_decoders_match_rosbags():
    """The fixed-layout readers give what the pipeline reads from the rosbags-decoded message, for
    every frame_id length (the CDR padding differs), and fall back to rosbags for big-endian data."""
    rng = np.random.default_rng(7)
    for frame in ("", "a", "ab", "abc", "abcd", "left_sole_link", "x" * 37):
        f = rng.normal(size=3) * 100
        w = wrench(f[2], t=12.25, frame=frame, fx=f[0])
        o = odometry(tuple(rng.normal(size=4)), tuple(rng.normal(size=6)), t=3.5)
        o.child_frame_id, o.header.frame_id = frame[::-1], frame
        i = imu(tuple(rng.normal(size=4)), tuple(rng.normal(size=3)), has_orientation=len(frame) % 2 == 0)
        i.header.frame_id = frame
        for msg, read in ((w, wrench_force), (o, odometry_values), (i, imu_values), (boolean(len(frame) % 2), None)):
            decoder = ValueDecoder(TYPESTORE, msg.__msgtype__)
            expected = read(msg) if read else bool(msg.data)
            assert decoder.decode(serialize(msg)) == expected
            assert decoder.decode(bytes(serialize(msg))) == expected
            assert decoder.fallbacks == 0
            big = TYPESTORE.serialize_cdr(msg, msg.__msgtype__, little_endian=False)
            assert decoder.decode(big) == expected and decoder.fallbacks == 1
    assert ValueDecoder(TYPESTORE, i.__msgtype__).decode(serialize(imu((0, 0, 0, 1), has_orientation=False)))[2] == -1.0
    decoder = ValueDecoder(TYPESTORE, w.__msgtype__)
    with pytest.raises(Exception):  # truncated: the fast reader refuses, rosbags raises
        decoder.decode(bytes(serialize(w))[:-20])
    assert decoder.fallbacks == 1


def test_robots_command(capsys):
    """``comanip robots`` prints each built-in robot's ellipsoid, standing (values from the core)."""
    assert cli(["robots", "--robots", "go2", "panda"]) == 0
    out = capsys.readouterr().out.splitlines()
    robot = PRESETS["go2"].load()
    e = ManipulabilityAnalyzer(robot, PRESETS["go2"].contacts).compute(PRESETS["go2"].standing_configuration(robot))
    go2 = next(line for line in out if line.startswith("go2"))
    assert f"{e.horizontal_area:.1f}" in go2 and f"{e.radii[0]:.1f}" in go2
    assert any(line.startswith("panda") and "fixed base" in line for line in out)
    assert cli(["robots", "--weighting", "nonsense"]) == 2


def test_missing_optional_dependency_is_a_clear_error(monkeypatch, capsys, tmp_path):
    import builtins

    real_import = builtins.__import__

    def no_rosbags(name, *args, **kwargs):
        if name.startswith("rosbags"):
            raise ModuleNotFoundError("No module named 'rosbags'", name="rosbags")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    assert cli(["demo", "--out", str(tmp_path), "--duration", "1", "--rate", "20", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "needs the Python package 'rosbags'" in err and "comanip_ros[demo]" in err


def _pipeline_replay(bag, config):
    """Each joint_states message of a Talos bag through a pipeline, message by message, decoded by
    rosbags: the CycleResult, or why the sample was skipped (``undecodable`` when rosbags refuses it)."""
    from dataclasses import replace

    pipeline = BalancePipeline(replace(config, max_rate=0.0), MessageTypes.from_rosbags(TYPESTORE))
    with Reader(bag) as reader:
        t0 = reader.start_time
        for conn, timestamp, raw in reader.messages():
            now = (timestamp - t0) * 1e-9
            try:
                msg = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
            except Exception:  # noqa: BLE001 - a corrupt message
                if conn.topic == "/joint_states":
                    yield "undecodable"
                continue
            if conn.topic == "/joint_states":
                result = pipeline.on_joint_state(msg, now, messages=False)
                yield pipeline.last_reason if result is None else result
            elif conn.topic == "/base_imu":
                pipeline.on_imu(msg, now)
            elif "ankle" in conn.topic or "sole" in conn.topic:
                pipeline.on_contact("left_sole_link" if "left" in conn.topic else "right_sole_link", msg, now)


def test_read_ahead_gives_what_each_message_gives(tmp_path):
    """The block path (joint_states read ahead, decoded and merged with numpy) against the node's
    path, message by message through ``BalancePipeline.on_joint_state``: over several blocks, with
    messages that name every joint and others that do not (partial, reordered, NaN, no velocity,
    efforts, undecodable), contacts switching by hysteresis and IMU messages that stop (contact
    fallback) or carry no orientation."""
    from comanip_ros.conversion.outputs import output_frame

    robot = PRESETS["talos"].load()
    rng = np.random.default_rng(3)
    q0 = PRESETS["talos"].standing_configuration(robot)
    msgs, t = [], 0.0
    for k in range(700):
        t = 0.001 * k + (0.4 if k >= 500 else 0.0)  # a gap: the IMU and the feet go stale
        if k < 450:  # the feet switch often, each on its own period (every contact set occurs)
            left, right = (k // 7) % 2, (k // 11) % 3 != 0
            msgs.append(("/left_ankle_ft", "geometry_msgs/msg/WrenchStamped", t - 2e-4, wrench(20 + 500 * left, t, "l")))
            msgs.append(("/right_ankle_ft", "geometry_msgs/msg/WrenchStamped", t - 1e-4,
                         wrench(20 + 500 * right, t, "r")))
        if k % 2 == 0 and k < 400:
            quat = rng.normal(size=4) * [0.05, 0.05, 0.05, 1.0]
            msgs.append(("/base_imu", "sensor_msgs/msg/Imu", t - 3e-4, imu(tuple(quat), tuple(rng.normal(size=3)),
                                                                         has_orientation=k % 50 != 0)))
        q = q0.copy()
        q[7:] += rng.normal(size=robot.nq - 7) * 0.05
        v = rng.normal(size=robot.nv)
        msg = joint_state_of(robot, q, v, t=t)
        if k % 97 == 5:
            msg = joint_state_of(robot, q, v, t=t, only=set(msg.name[::2]))  # partial
        elif k % 89 == 7:
            order = rng.permutation(len(msg.name))
            msg = joint_state([msg.name[i] for i in order], msg.position[order], msg.velocity[order], t=t)
        elif k % 83 == 11:
            msg.position[4] = np.nan
        elif k % 79 == 13:
            msg = joint_state_of(robot, q, None, t=t)  # no velocities
        elif k % 71 == 17:
            msg.effort = rng.normal(size=len(msg.name))
        elif k % 67 == 23:
            msg.velocity[3] = 1e160  # finite but beyond what the dynamics can represent: 'range'
        data = b"\x00\x01\x00\x00broken" if k % 113 == 19 else msg
        msgs.append(("/joint_states", "sensor_msgs/msg/JointState", t, data))
    msgs.sort(key=lambda m: m[2])
    bag = _write_bag(tmp_path / "mixed", msgs)
    config = PipelineConfig.from_parameters({**TALOS_PARAMETERS, "base_timeout": 0.05, "stale_policy": "release"})
    summary = analyze_bag(bag, config, tmp_path / "out", figure=False)
    rows = _rows(summary.csv)

    expected = []
    for result in _pipeline_replay(bag, config):
        if isinstance(result, str):
            expected.append((result,))
        else:
            radii, quat, center = output_frame(result.ellipsoid, result.rotation)
            expected.append(("ok", "|".join(c.frame for c in result.contacts), result.base.source,
                             [*radii, *quat, *center, result.ellipsoid.horizontal_area, result.ellipsoid.volume]))
    assert len(rows) == len(expected) == 700
    statuses = [r["status"] for r in rows]
    assert statuses == [e[0] for e in expected]
    assert {"nan", "range", "undecodable", "ok"} <= set(statuses) and statuses.count("ok") > 600
    assert {r["base_orientation"] for r in rows} >= {"imu", "contacts"}
    assert {r["contacts"] for r in rows} >= {"left_sole_link|right_sole_link", "left_sole_link", "right_sole_link", ""}
    numbers = CSV_COLUMNS[4:16]
    for row, exp in zip(rows, expected):
        if exp[0] == "ok":
            assert (row["contacts"], row["base_orientation"]) == exp[1:3]
            np.testing.assert_allclose([float(row[c]) for c in numbers], exp[3], rtol=1e-8, atol=1e-12)
    two = analyze_bag(bag, config, tmp_path / "two", figure=False, jobs=2)
    assert two.csv.read_text() == summary.csv.read_text()


def test_the_torque_limit_set_in_the_analysis(demo_bags, tmp_path):
    """With feasible_set torque: six more CSV columns equal to a direct evaluation's zonotope, the
    same with worker processes, the figure's third panel, the summary's lines and the output bag's
    three topics."""
    from dataclasses import replace

    from comanip_ros.bag.columns import FEASIBLE_NUMBERS, csv_columns

    config = replace(CONFIG, feasible_set="torque", guaranteed_acceleration_warn=12.0)
    bag = demo_bags["mcap"]
    summary = analyze_bag(bag, config, tmp_path / "one", write_bag=tmp_path / "outputs")
    rows = _rows(summary.csv)
    assert tuple(rows[0].keys()) == csv_columns("torque") == CSV_COLUMNS + FEASIBLE_NUMBERS
    expected = []
    for result in _pipeline_replay(bag, config):
        z = result.ellipsoid.feasible
        expected.append([z.horizontal.area, z.horizontal.guaranteed_acceleration, z.level_cut.area,
                         z.level_cut.guaranteed_acceleration, z.s_in, z.s_out])
    assert len(rows) == len(expected) and all(r["status"] == "ok" for r in rows)
    np.testing.assert_allclose([[float(r[c]) for c in FEASIBLE_NUMBERS] for r in rows], expected, rtol=1e-8)
    # single support shrinks the guaranteed acceleration below the threshold: counted, as for the area
    assert summary.time_below["guaranteed_acceleration_warn"] > 0.1
    assert "torque-limit set, guaranteed acceleration" in summary.format()
    assert summary.figure.stat().st_size > 10_000
    two = analyze_bag(bag, config, tmp_path / "two", figure=False, jobs=2)
    assert two.csv.read_text() == summary.csv.read_text()
    with Reader(tmp_path / "outputs") as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/comanip/feasible/horizontal_area"] == counts["/comanip/feasible/horizontal_polygon"] == len(rows)
        areas = [TYPESTORE.deserialize_cdr(raw, c.msgtype).data for c, _, raw in reader.messages()
                 if c.topic == "/comanip/feasible/horizontal_area"]
    np.testing.assert_allclose(areas, [e[0] for e in expected], rtol=1e-8)


def test_the_friction_set_in_the_analysis(demo_bags, tmp_path):
    """With feasible_set friction: the friction set's columns for every Nth sample (blank for the
    others), equal to the friction set of the same state evaluated directly, the same with worker
    processes; an empty set names its most violated contact; the output bag's friction topics."""
    from dataclasses import replace

    from comanip_ros.bag.columns import FRICTION_NUMBERS, csv_columns

    config = replace(CONFIG, feasible_set="friction")
    bag = demo_bags["mcap"]
    summary = analyze_bag(bag, config, tmp_path / "one", write_bag=tmp_path / "outputs", feasible_every=7)
    rows = _rows(summary.csv)
    assert tuple(rows[0].keys()) == csv_columns("friction")
    direct = list(_pipeline_replay(bag, config))
    assert len(rows) == len(direct)
    computed = 0
    for k, (row, result) in enumerate(zip(rows, direct)):
        if k % 7:
            assert all(row[c] == "" for c in FRICTION_NUMBERS + ("friction_most_violated",))
            continue
        computed += 1
        f = result.ellipsoid.friction
        assert float(row["friction_horizontal_area"]) == pytest.approx(f.horizontal.area, rel=1e-8)
        assert float(row["friction_guaranteed_acceleration"]) == pytest.approx(f.horizontal.guaranteed_acceleration,
                                                                                 rel=1e-8)
        assert float(row["friction_level_cut_area"]) == pytest.approx(f.level_cut.area, rel=1e-8)
        assert row["friction_empty"] == "0" and row["friction_most_violated"] == ""
    assert summary.friction_sets == computed and summary.friction_empty == 0
    assert "friction sets: %d computed" % computed in summary.format()
    two = analyze_bag(bag, config, tmp_path / "two", figure=False, jobs=2, feasible_every=7)
    assert two.csv.read_text() == summary.csv.read_text()
    with Reader(tmp_path / "outputs") as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/comanip/feasible/friction_empty"] == counts["/comanip/feasible/horizontal_area"] == computed

    # A contact that must push with five body weights cannot be kept: empty, naming it.
    heavy = replace(config, contacts=tuple(replace(c, f_min=5000.0) if c.frame == "left_sole_link" else c
                                           for c in config.contacts))
    summary = analyze_bag(bag, heavy, tmp_path / "heavy", figure=False, feasible_every=50)
    rows = [r for r in _rows(summary.csv) if r["friction_empty"]]
    assert rows and all(r["friction_empty"] == "1" and r["friction_most_violated"] == "left_sole_link" for r in rows)
    assert summary.friction_empty == len(rows)


def test_the_demo_bag_carries_what_a_viewer_needs(tmp_path):
    """The demo bag also records /robot_description (the URDF, once, first) and /tf (odom -> base_link,
    the base's pose at the IMU's rate): played into the node and RViz it draws the robot; the analysis
    takes neither (the parameters give the model)."""
    from rosbags.highlevel import AnyReader

    from comanip_ros.bag.demo import write_demo_bag
    from comanip_ros.core.robots import PRESETS

    bag = write_demo_bag(tmp_path / "demo", duration=1.0, rate=100.0)
    with AnyReader([bag]) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        (first,) = list(reader.messages(connections=[by_topic["/robot_description"]]))[:1]
        assert reader.deserialize(first[2], first[0].msgtype).data == PRESETS["talos"].urdf_path().read_text()
        assert first[1] == min(t for _, t, _ in reader.messages())
        imu = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=[by_topic["/base_imu"]])]
        tf = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=[by_topic["/tf"]])]
    assert len(tf) == len(imu) > 0
    for t, i in zip(tf, imu):
        (transform,) = t.transforms
        assert (transform.header.frame_id, transform.child_frame_id) == ("odom", "base_link")
        assert transform.header.stamp == i.header.stamp
        r = transform.transform.rotation
        assert (r.x, r.y, r.z, r.w) == (i.orientation.x, i.orientation.y, i.orientation.z, i.orientation.w)
        assert 0.9 < transform.transform.translation.z < 1.2  # the base about a metre up


# ---------------------------------------------------------------------------- issue 26
@pytest.fixture(scope="module")
def talos_6s(tmp_path_factory):
    """A 6 s Talos recording at 400 Hz (2,401 joint_states samples), mcap."""
    return write_demo_bag(tmp_path_factory.mktemp("talos_6s") / "talos", duration=6.0, rate=400.0, storage="mcap")


def _copy_without(bag, path, drop):
    """A copy of ``bag`` written by rosbags, the raw messages for which ``drop(topic, t)`` (t: s from
    the bag's start) is true left out."""
    messages = []
    with Reader(bag) as reader:
        for c, timestamp, raw in reader.messages():
            t = (timestamp - reader.start_time) * 1e-9
            if not drop(c.topic, t):
                messages.append((c.topic, c.msgtype, t, bytes(raw)))
    return _write_bag(path, messages)


@pytest.mark.parametrize("way", ["read_ahead", "one_by_one", "two_processes"])
def test_samples_before_the_first_contact_message_are_not_evaluated(talos_6s, tmp_path, way):
    """Issue 26: contact topics that start 0.5 s after the joint states. The samples before were
    evaluated as a flight phase (199 rows 'ok' with an area of 1e-26); now each is a row
    'contact_unknown' without numbers, counted in the summary, and nothing is written for it in the
    output bag; the samples after are those of the whole bag."""
    contact_topics = {c.topic for c in CONFIG.contacts}
    late = _copy_without(talos_6s, tmp_path / "late", lambda topic, t: topic in contact_topics and t < 0.5)
    options = {"read_ahead": {}, "one_by_one": {"write_bag": tmp_path / "outputs"}, "two_processes": {"jobs": 2}}[way]
    summary = analyze_bag(late, CONFIG, tmp_path / "late_out", figure=False, **options)
    whole = _rows(analyze_bag(talos_6s, CONFIG, tmp_path / "whole_out", figure=False).csv)
    rows = _rows(summary.csv)
    with Reader(late) as reader:  # the truth: the joint states logged before every contact topic has a message
        heard, before = set(), 0
        for c, _, _ in reader.messages():
            heard |= {c.topic} & contact_topics
            before += c.topic == "/joint_states" and heard != contact_topics
    assert 199 <= before <= 201  # 0.5 s at 400 Hz
    assert len(rows) == len(whole) == summary.samples_read == 2401
    assert [r["status"] for r in rows[:before]] == ["contact_unknown"] * before
    assert all(r["horizontal_area"] == r["r1"] == r["contacts"] == "" for r in rows[:before])
    assert rows[before:] == whole[before:]  # every later sample as in the whole bag
    assert summary.skipped == {"contact_unknown": before} and summary.evaluated == 2401 - before
    assert summary.area["min"] > 1000.0 and f"  skipped (contact_unknown): {before}" in summary.format()
    assert summary.warnings == [f"{before} joint_states sample(s) before the first message of every contact source: "
                                f"contact state unknown, not evaluated"]
    if way == "one_by_one":
        with Reader(tmp_path / "outputs") as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/comanip/horizontal_area"] == counts["/comanip/radii"] == 2401 - before


def damaged_copy(bag, path):
    """A copy of the mcap ``bag`` with 4,000 bytes overwritten near its start, in its first chunk
    record's header (rosbags' reader then skips that chunk quietly: the bag reads only in part)."""
    import shutil
    import struct

    shutil.copytree(bag, path)
    mcap = next(path.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    pos = 8  # after the magic: records of opcode (1 byte), length (uint64 LE), content
    while data[pos] != 0x06:  # the first Chunk record
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    data[pos + 109:pos + 4109] = bytes(4000)
    mcap.write_bytes(bytes(data))
    return path


def _count(bag, topic):
    """Messages of ``topic`` that rosbags' own reader gives (the truth of what can be read)."""
    with Reader(bag) as reader:
        return sum(1 for c, _, _ in reader.messages() if c.topic == topic)


def test_a_bag_read_only_in_part_is_marked_partial(talos_6s, tmp_path, capsys):
    """Issue 26: a damaged bag of which rosbags reads only part was analysed to exit 0 as if whole,
    a warning line its only trace. Now the result is marked partial everywhere (summary, the CSV's
    first line, the Parquet metadata and summary row, the figure's title) with the counts read and
    expected, the exit code is 4, and the samples that were read are analysed and written."""
    import json

    import pyarrow.parquet as pq

    damaged = damaged_copy(talos_6s, tmp_path / "damaged")
    read = _count(damaged, "/joint_states")
    assert 0 < read < 2401
    out = tmp_path / "out"
    assert cli(["analyze", str(damaged), "--config", TALOS_YAML, "--out", str(out), "-q"]) == 4
    printed = capsys.readouterr().out
    note = f"read only in part: {read} of 2401 joint_states messages, "
    assert f"\nPARTIAL: {note}" in printed and (out / "summary.txt").read_text() == printed
    assert "warning: topic '/joint_states'" in printed  # the warning stays
    lines = (out / "comanip.csv").read_text().splitlines()
    assert lines[0].startswith(f"# partial: {note}") and lines[1].startswith("t,stamp,status,")
    rows = list(csv.DictReader(lines[1:]))
    assert len(rows) == read and sum(r["status"] == "ok" for r in rows) > read // 2  # analysed
    assert float(min(r["horizontal_area"] for r in rows if r["status"] == "ok")) > 1000.0
    # Parquet: the table's metadata and the summary row.
    assert cli(["analyze", str(damaged), "--config", TALOS_YAML, "--out", str(tmp_path / "pq"), "-q",
                "--format", "parquet", "--no-figure"]) == 4
    assert f"\nPARTIAL: {note}" in capsys.readouterr().out
    table = pq.read_table(tmp_path / "pq" / "comanip.parquet")
    about = json.loads(table.schema.metadata[b"comanip"])
    assert about["partial"] is True and about["samples_read"] == read == table.num_rows
    assert about["samples_expected"] == 2401 and about["partial_note"].startswith(note)
    row = pq.read_table(tmp_path / "pq" / "summary.parquet").to_pylist()[0]
    assert row["status"] == "partial" and row["reason"].startswith(note)
    assert (row["samples_read"], row["samples_expected"]) == (read, 2401)
    # The output bag: its metadata's custom_data (rosbag2's place for a writer's own facts).
    assert cli(["analyze", str(damaged), "--config", TALOS_YAML, "--out", str(tmp_path / "wb"), "-q", "--no-figure",
                "--write-bag", str(tmp_path / "wb" / "outputs")]) == 4
    capsys.readouterr()
    custom = _custom_data(tmp_path / "wb" / "outputs")
    assert custom["comanip.partial"] == "true" and custom["comanip.partial_note"].startswith(note)
    with Reader(tmp_path / "wb" / "outputs") as reader:  # the samples that were read, written
        assert 0 < sum(1 for c, _, _ in reader.messages() if c.topic == "/comanip/horizontal_area") <= read
    # The whole bag: exit 0, no mark anywhere.
    whole = tmp_path / "whole"
    assert cli(["analyze", str(talos_6s), "--config", TALOS_YAML, "--out", str(whole), "-q",
                "--format", "parquet", "--no-figure"]) == 0
    assert "PARTIAL" not in capsys.readouterr().out
    assert json.loads(pq.read_table(whole / "comanip.parquet").schema.metadata[b"comanip"])["partial"] is False
    assert pq.read_table(whole / "summary.parquet").to_pylist()[0]["status"] == "ok"
    assert cli(["analyze", str(talos_6s), "--config", TALOS_YAML, "--out", str(tmp_path / "wb-whole"), "-q",
                "--no-figure", "--write-bag", str(tmp_path / "wb-whole" / "outputs")]) == 0
    custom = _custom_data(tmp_path / "wb-whole" / "outputs")
    assert custom["comanip.partial"] == "false" and "comanip.partial_note" not in custom


def _custom_data(bag) -> dict:
    """The ``custom_data`` of a rosbag2 bag's metadata.yaml (rosbags' reader does not expose it)."""
    import yaml

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return info.get("custom_data") or {}


def test_the_bag_tools_loggers_are_named_after_their_modules():
    """Issue 27: each module of the bag tools and the command line logs as itself (``__name__``), not
    as a module it was split from (summary.py logged as bag.analysis, fleet_records.py as bag.fleet);
    a logger of another library (``distributed``) is set by its own name."""
    import ast

    package = Path(__file__).resolve().parents[1] / "comanip_ros"
    named = []
    for path in sorted([*(package / "bag").glob("*.py"), *(package / "cli").glob("*.py")]):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "getLogger" and node.args:
                arg = node.args[0]
                if not (isinstance(arg, ast.Name) and arg.id == "__name__"):
                    named.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
    assert [n for n in named if "'comanip" in n] == []
    assert any("getLogger('distributed')" in n for n in named)  # (the check sees a logger named by a string)


def test_analyze_bags_keywords_are_the_analysis_options(demo_bags, tmp_path):
    """analyze_bag's keywords are AnalysisOptions' fields, with its defaults (the front makes the
    options, nothing else); the options are checked when made, and analyze refuses anything else."""
    import dataclasses
    import inspect
    import pickle

    from comanip_ros.bag.analysis import AnalysisOptions, analyze

    keywords = {name: p.default for name, p in inspect.signature(analyze_bag).parameters.items()
                if p.kind is inspect.Parameter.KEYWORD_ONLY}
    assert keywords == {f.name: f.default for f in dataclasses.fields(AnalysisOptions)}
    options = AnalysisOptions(write_bag=str(tmp_path / "out_bag"), table_format="parquet")
    assert options.write_bag == tmp_path / "out_bag" and options.files() == ["comanip.parquet", "comanip.png"]
    assert pickle.loads(pickle.dumps(options)) == options  # a fleet's job travels to its worker
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.jobs = 2
    for bad, match in (({"jobs": 0}, "jobs must be"), ({"feasible_every": True}, "feasible_every must be"),
                       ({"table_format": "xlsx"}, "table_format must be"), ({"write_bag": b"x"}, "write_bag must be"),
                       ({"name": "a/b"}, "name must be")):
        with pytest.raises(BagError, match=match):
            AnalysisOptions(**bad)
    with pytest.raises(BagError, match="options must be an AnalysisOptions"):
        analyze(demo_bags["mcap"], CONFIG, tmp_path / "o", {"figure": False})
    assert not (tmp_path / "o").exists()


def test_the_figures_lines_keep_every_dip_and_peak_of_a_long_bag():
    """A 10-minute 1 kHz series is drawn from a few thousand points: each bucket's lowest and highest, in
    time order, so a one-sample dip (a foot lifted) and a one-sample peak stay in the figure; NaN runs stay
    gaps; a short series is drawn whole."""
    from comanip_ros.bag.figure import ENVELOPE_BUCKETS, envelope

    t = np.arange(600_000) * 1e-3
    y = 3000.0 + 100.0 * np.sin(t)
    y[123_457], y[400_001] = 200.0, 9000.0
    y[500_000:510_000] = np.nan
    tt, yy = envelope(t, y)
    assert len(tt) <= 2 * ENVELOPE_BUCKETS and (np.diff(tt) > 0).all()
    assert yy[tt == t[123_457]].tolist() == [200.0] and yy[tt == t[400_001]].tolist() == [9000.0]
    assert np.isnan(yy[(tt >= 500.0) & (tt < 510.0)]).all() and np.isnan(yy).any()
    assert np.nanmin(yy) == 200.0 and np.nanmax(yy) == 9000.0
    short = np.arange(100.0)
    assert envelope(short, short)[0] is short
