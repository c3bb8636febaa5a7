"""Fleet analysis (issue 14): several bags, each analysed exactly as alone into its own folder, in one
process, with --jobs 2 and on a real dask.distributed LocalCluster of two workers; a corrupt bag and
a worker that dies are reported and the other bags finish; the Parquet tables read back equal the
CSV, stamps exact. Real bags (mcap and sqlite3) of Talos and Go2 with their shipped parameter files."""

import csv
import os
import re
import shutil
import socket
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

_EXTRAS = "the fleet tests need the test extra's pyarrow: python3 -m pip install -e '.[test]'"
try:  # (not pytest.importorskip here: a module-level skip makes colcon test's launch_testing plugin drop the folder)
    import pyarrow as pa
    import pyarrow.parquet as pq
except ImportError:
    pa = pq = None
needs_pyarrow = pytest.mark.skipif(pa is None, reason=_EXTRAS)
try:
    import distributed
except ImportError:
    distributed = None
_DASK = "the fleet's cluster tests need the test extra's dask[distributed]: python3 -m pip install -e '.[test]'"
needs_dask = pytest.mark.skipif(distributed is None, reason=_DASK)
from rosbags.rosbag2 import StoragePlugin

from comanip_ros.bag.analysis import analyze_bag
from comanip_ros.bag.columns import csv_columns
from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag
from comanip_ros.bag.fleet import (BagJob, Executor, choose_configs, find_bags, run_bag, run_fleet, single_bag)
from comanip_ros.bag.options import AnalysisOptions
from comanip_ros.cli.main import main as cli
from comanip_ros.core.robots import PRESETS
from comanip_ros.exceptions import BagError
from comanip_ros.pipeline import PipelineConfig, load_parameter_file
from messages import boolean, joint_state_of, odometry
from test_bag import _count, _write_bag, damaged_copy, talos_6s  # noqa: F401 - talos_6s: a fixture

REPO = Path(__file__).parents[1]
TALOS_YAML, GO2_YAML = REPO / "config" / "talos.yaml", REPO / "config" / "go2.yaml"
CONFIGS = ["--config", f"talos/*={TALOS_YAML}", "--config", f"go2/*={GO2_YAML}"]
GOOD = ("go2/trot_mcap", "go2/trot_sqlite", "talos/walk_mcap", "talos/walk_sqlite")
CORRUPT = "talos/corrupt"
BAG_FILES = {"comanip.csv", "comanip.png", "summary.txt"}


def write_go2_bag(path: Path, seconds: float, storage=StoragePlugin.MCAP, rate: float = 100.0) -> Path:
    """Go2 standing and swaying, its front left and rear right feet off the ground from 0.6 s to 1.2 s;
    the topics of config/go2.yaml (joint states, four Bool foot contacts, odometry)."""
    robot = PRESETS["go2"].load()
    q0 = PRESETS["go2"].standing_configuration(robot)
    messages = []
    for k in range(int(round(seconds * rate)) + 1):
        t = k / rate
        lifted = 0.6 <= t < 1.2
        for foot in ("FL", "FR", "RL", "RR"):
            messages.append((f"/foot_contact/{foot}", "std_msgs/msg/Bool", t, boolean(not (foot in ("FL", "RR") and lifted))))
        messages.append(("/odom", "nav_msgs/msg/Odometry", t, odometry((0.0, 0.0, 0.0, 1.0), t=t)))
        q = q0.copy()
        q[7:] += 0.05 * np.sin(2 * np.pi * t + np.arange(robot.nq - 7))
        messages.append(("/joint_states", "sensor_msgs/msg/JointState", t + 1e-4, joint_state_of(robot, q, t=t)))
    return _write_bag(path, messages, storage)


@pytest.fixture(scope="module")
def fleet(tmp_path_factory) -> Path:
    """A fleet folder: talos/{walk_mcap, walk_sqlite, corrupt}, go2/{trot_mcap, trot_sqlite}."""
    root = tmp_path_factory.mktemp("fleet")
    write_demo_bag(root / "talos" / "walk_mcap", duration=3.0, rate=100.0, storage="mcap")
    write_demo_bag(root / "talos" / "walk_sqlite", duration=2.0, rate=100.0, storage="sqlite3")
    write_go2_bag(root / "go2" / "trot_mcap", 2.0)
    write_go2_bag(root / "go2" / "trot_sqlite", 1.5, StoragePlugin.SQLITE3)
    corrupt = root / "talos" / "corrupt"
    corrupt.mkdir()
    for f in (root / "talos" / "walk_mcap").iterdir():  # the mcap cut in half: not readable to its end
        data = f.read_bytes()
        (corrupt / f.name).write_bytes(data[: len(data) // 2] if f.suffix == ".mcap" else data)
    return root


@pytest.fixture(scope="module")
def alone(fleet, tmp_path_factory) -> Path:
    """Each good bag analysed alone by the single-bag command, into <root>/<label>."""
    root = tmp_path_factory.mktemp("alone")
    for label in GOOD:
        config = TALOS_YAML if label.startswith("talos") else GO2_YAML
        assert cli(["analyze", str(fleet / label), "--config", str(config), "--out", str(root / label), "-q"]) == 0
    return root


@pytest.fixture(scope="module")
def cluster():
    """A real dask.distributed LocalCluster of two worker processes on the loopback; a task whose
    worker dies is given up at once (allowed_failures 0), not retried on the other one."""
    if distributed is None:
        pytest.skip(_DASK)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0", "allowed_failures": 0}) as c:
        yield "dask://" + c.scheduler_address[len("tcp://"):]


def _csv(path: Path) -> list:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _same_as_alone(out: Path, alone: Path, label: str, files=BAG_FILES) -> None:
    """The bag's folder under the fleet's ``out`` holds what the single-bag command wrote, byte for
    byte (the summary's lines naming the output folder aside)."""
    mine, theirs = out / label, alone / label
    assert {p.name for p in mine.iterdir()} == set(files)
    for name in files:
        if name == "summary.txt":
            assert (mine / name).read_text().replace(str(out), "OUT") == \
                (theirs / name).read_text().replace(str(alone), "OUT")
        else:
            assert (mine / name).read_bytes() == (theirs / name).read_bytes(), f"{label}/{name}"


def _check_fleet_table(out: Path, alone: Path) -> dict:
    rows = {r["bag"]: r for r in _csv(out / "fleet.csv")}
    assert sorted(rows) == sorted(GOOD + (CORRUPT,))
    assert rows[CORRUPT]["status"] == "failed"
    assert "corrupt or truncated" in rows[CORRUPT]["reason"] or "cannot open bag" in rows[CORRUPT]["reason"]
    for label in GOOD:
        row, samples = rows[label], _csv(alone / label / "comanip.csv")
        assert row["status"] == "ok" and row["reason"] == ""
        assert row["robot"] == {"talos": "talos", "go2": "go2_description"}[label.split("/")[0]]  # the URDFs' names
        assert int(row["samples_read"]) == len(samples) == int(row["evaluated"]) + int(row["skipped"])
        areas = [float(s["horizontal_area"]) for s in samples if s["status"] == "ok"]
        assert row["area_min"] == "%.9g" % min(areas) and row["area_max"] == "%.9g" % max(areas)
        assert float(row["time_below_area_warn_s"]) > 0.0 if label.startswith("talos") else \
            float(row["time_below_area_warn_s"]) == 0.0  # Talos' single support; Go2's two feet stay above
    return rows


def test_fleet_outputs_equal_each_bag_alone(fleet, alone, cluster, tmp_path, capsys):
    """The fleet (a folder, a glob, a list of bags) in one process, with --jobs 2 and on the Dask
    cluster: every good bag's folder as alone; the corrupt bag reported (exit code 1); the table,
    the worst moments and the figure."""
    runs = {"sequential": [str(fleet)],
            "jobs": [str(fleet / "*" / "*"), "--jobs", "2"],
            "dask": [str(fleet / label) for label in GOOD + (CORRUPT,)] + ["--executor", cluster]}
    for name, arguments in runs.items():
        out = tmp_path / name
        assert cli(["analyze", *arguments, *CONFIGS, "--out", str(out), "-q"]) == 1, capsys.readouterr().err
        printed = capsys.readouterr().out
        assert "fleet: 5 bags, 4 analysed, 1 failed" in printed
        assert re.search(rf"^  {CORRUPT} +FAILED: ", printed, re.M)
        for label in GOOD:
            _same_as_alone(out, alone, label)
        rows = _check_fleet_table(out, alone)
        assert (out / "fleet.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / "fleet.txt").read_text().strip() == printed.strip()
    # The worst moments: the lowest areas across the fleet, each one sample of a CSV, one per dip.
    worst = _csv(tmp_path / "sequential" / "worst.csv")
    values = [float(w["horizontal_area"]) for w in worst]
    assert values == sorted(values) and [int(w["rank"]) for w in worst] == list(range(1, len(worst) + 1))
    assert worst[0]["horizontal_area"] == min((rows[label]["area_min"] for label in GOOD), key=float)
    for w in worst:
        samples = {s["t"]: s for s in _csv(alone / w["bag"] / "comanip.csv")}
        sample = samples["%.6f" % float(w["t"])]
        assert (sample["stamp"], sample["horizontal_area"]) == (w["stamp"], w["horizontal_area"])
    assert all(w["below"] in ("area_warn", "area_error") for w in worst)  # no padding above the thresholds
    for label in GOOD:
        times = sorted(float(w["t"]) for w in worst if w["bag"] == label)
        assert bool(times) == (float(rows[label]["time_below_area_warn_s"]) > 0.0)  # Talos dips, Go2 does not
        assert all(b - a > 1.0 for a, b in zip(times, times[1:]))
    assert all(Path(r["config"]).is_absolute() for r in rows.values() if r["config"])  # as the README says


def test_a_long_dip_is_one_worst_moment_and_none_above_the_thresholds():
    """worst_moments on a made-up bag at 100 Hz: a 6 s dip below area_warn with a wobble inside, a short
    dip below area_error, and the rest above both: one row per dip, its lowest sample, nothing else."""
    from types import SimpleNamespace

    from comanip_ros.bag.columns import column, number_index
    from comanip_ros.bag.fleet import worst_moments
    from comanip_ros.bag.rows import SampleRows

    t = np.arange(0.0, 20.0, 0.01)
    area = np.full(t.size, 3000.0)
    long_dip = (t >= 2.0) & (t < 8.0)
    area[long_dip] = 2000.0 + 300.0 * np.sin(3.0 * t[long_dip])  # several local minima, all below 2500
    area[(t >= 12.0) & (t < 12.5)] = 800.0
    area[int(np.argmin(np.abs(t - 12.2)))] = 700.0
    rows = SampleRows(t=t.tolist(), stamp=list(range(t.size)), status=["ok"] * t.size, contacts=[()] * t.size,
                      base=["level"] * t.size)
    rows.close()  # every number NaN but the area, at the record's column
    rows.numbers[:, number_index()[column("horizontal_area")]] = area
    summary = SimpleNamespace(rows=rows, thresholds={"area_warn": 2500.0, "area_error": 1000.0}, robot="r", bag="b",
                              partial=False)
    moments = worst_moments("b", summary, 20)
    assert [(m["horizontal_area"], m["below"]) for m in moments] == [(700.0, "area_error"),
                                                                     (float(area[long_dip].min()), "area_warn")]
    assert moments[1]["t"] == pytest.approx(t[long_dip][np.argmin(area[long_dip])])
    # without thresholds: the lowest of each second around it, as many as asked
    summary.thresholds = {}
    unbounded = worst_moments("b", summary, 20)
    assert 10 <= len(unbounded) <= 20 and unbounded[0]["horizontal_area"] == 700.0
    times = sorted(m["t"] for m in unbounded)
    assert all(b - a > 1.0 for a, b in zip(times, times[1:]))


def crash_task(job: BagJob):
    """run_bag, but the worker process dies on a bag labelled '.../crash'."""
    if job.label.endswith("crash"):
        os._exit(3)
    return run_bag(job)


def test_a_worker_that_dies_is_reported_and_the_others_finish(fleet, cluster, tmp_path):
    config = PipelineConfig.from_parameters(load_parameter_file(TALOS_YAML))
    jobs = [BagJob(bag=str(fleet / "talos" / "walk_sqlite"), label=label, out_dir=str(tmp_path / name / label),
                   config=config, options=AnalysisOptions(figure=False))
            for name in ("dask", "pool") for label in ("talos/crash", "talos/fine")]
    dask = run_fleet(jobs[:2], Executor.parse(cluster), task=crash_task)
    pool = run_fleet(jobs[2:], processes=2, task=crash_task)
    for crashed, fine in (dask, pool):
        assert not crashed.ok and "died" in crashed.reason and crashed.row["status"] == "failed"
        assert fine.ok and fine.row["samples_read"] == 201
    assert "KilledWorker" in dask[0].reason
    assert (tmp_path / "pool" / "talos" / "fine" / "comanip.csv").read_text() == \
        (tmp_path / "dask" / "talos" / "fine" / "comanip.csv").read_text()


def _stamp_ns(text: str) -> int:
    sec, nsec = text.split(".")
    return int(sec) * 1_000_000_000 + (int(nsec) if not sec.startswith("-") else -int(nsec))


def _equal_to_csv(table, rows: list) -> None:
    """A Parquet per-sample table against the CSV of the same analysis: every value as the CSV prints
    it, a null where the CSV is blank, the stamps exact."""
    names = list(rows[0])
    assert table.column_names == names
    assert table.schema.field("stamp").type == pa.int64() and table.schema.field("t").type == pa.float64()
    assert table.schema.field("status").type == pa.string()
    data = table.to_pylist()
    assert len(data) == len(rows)
    for got, row in zip(data, rows):
        assert "%.6f" % got["t"] == row["t"]
        assert got["stamp"] == _stamp_ns(row["stamp"]) and isinstance(got["stamp"], int)
        for name in names[2:]:
            value, text = got[name], row[name]
            if value is None:
                assert text == "", (name, row)
            elif isinstance(value, bool):
                assert text == ("1" if value else "0"), name
            elif isinstance(value, float):
                assert "%.9g" % value == text, (name, value, text)
            else:
                assert value == text, name


@needs_pyarrow
def test_parquet_tables_read_back_equal_the_csv(fleet, alone, cluster, tmp_path, capsys):
    out = tmp_path / "parquet"
    assert cli(["analyze", str(fleet), *CONFIGS, "--out", str(out), "-q", "--no-figure", "--format", "parquet",
                "--executor", cluster]) == 1
    printed = capsys.readouterr().out
    fleet_table = {r["bag"]: r for r in pq.read_table(out / "fleet.parquet").to_pylist()}
    schema = pq.read_table(out / "fleet.parquet").schema
    assert schema.field("samples_read").type == pa.int64() and schema.field("area_min").type == pa.float64()
    assert fleet_table[CORRUPT]["status"] == "failed" and fleet_table[CORRUPT]["samples_read"] is None
    for label in GOOD:
        assert {p.name for p in (out / label).iterdir()} == {"comanip.parquet", "summary.parquet", "summary.txt"}
        _equal_to_csv(pq.read_table(out / label / "comanip.parquet"), _csv(alone / label / "comanip.csv"))
        (summary,) = pq.read_table(out / label / "summary.parquet").to_pylist()
        for key, value in summary.items():
            if key not in ("outputs",):
                assert fleet_table[label][key] == value, key
        assert f"joint_states samples: {summary['samples_read']} read" in (out / label / "summary.txt").read_text()
    worst = pq.read_table(out / "worst.parquet")
    assert worst.schema.field("stamp").type == pa.int64()
    first = worst.to_pylist()[0]
    assert f"(stamp {first['stamp'] // 10**9}.{first['stamp'] % 10**9:09d})" in printed


@needs_pyarrow
def test_an_earlier_runs_files_that_this_run_does_not_write_are_removed(fleet, tmp_path, capsys):
    """A folder used again holds this run's files only (an old comanip.png beside a --no-figure run
    would pass for this one's); files of other names are left alone."""
    bag, out = str(fleet / "talos" / "walk_sqlite"), tmp_path / "again"
    assert cli(["analyze", bag, "--config", str(TALOS_YAML), "--out", str(out), "-q"]) == 0
    (out / "notes.txt").write_text("mine")
    assert {p.name for p in out.iterdir()} == BAG_FILES | {"notes.txt"}
    assert cli(["analyze", bag, "--config", str(TALOS_YAML), "--out", str(out), "-q", "--no-figure",
                "--format", "parquet"]) == 0
    assert {p.name for p in out.iterdir()} == {"comanip.parquet", "summary.parquet", "summary.txt", "notes.txt"}
    # A bag that fails leaves no earlier run's outputs that would pass for its own.
    assert cli(["analyze", str(fleet / CORRUPT), "--config", str(TALOS_YAML), "--out", str(out), "-q"]) == 2
    assert {p.name for p in out.iterdir()} == {"notes.txt"}
    bags = [bag, str(fleet / "go2" / "trot_sqlite")]
    assert cli(["analyze", *bags, *CONFIGS, "--out", str(out / "f"), "-q", "--format", "parquet"]) == 0
    assert cli(["analyze", *bags, *CONFIGS, "--out", str(out / "f"), "-q", "--no-figure"]) == 0
    assert {p.name for p in (out / "f").iterdir() if p.is_file()} == {"fleet.csv", "worst.csv", "fleet.txt"}
    capsys.readouterr()


@needs_pyarrow
def test_parquet_with_the_feasible_sets(fleet, tmp_path):
    """The torque-limit set's and the friction set's columns (blank between friction sets, an empty
    set's most violated contact) typed and equal to the CSV."""
    bag = fleet / "talos" / "walk_sqlite"
    base = PipelineConfig.from_parameters(TALOS_PARAMETERS)
    heavy = replace(base, feasible_set="friction",
                    contacts=tuple(replace(c, f_min=5000.0) if c.frame == "left_sole_link" else c for c in base.contacts))
    for name, config, every in (("torque", replace(base, feasible_set="torque"), 1), ("friction", heavy, 40)):
        summaries = {fmt: analyze_bag(bag, config, tmp_path / name / fmt, figure=False, feasible_every=every,
                                      table_format=fmt) for fmt in ("csv", "parquet")}
        rows = _csv(summaries["csv"].csv)
        table = pq.read_table(summaries["parquet"].parquet)
        assert tuple(rows[0]) == csv_columns(name)
        _equal_to_csv(table, rows)
        assert summaries["parquet"].csv is None and summaries["parquet"].format().endswith(
            f"parquet: {summaries['parquet'].parquet}")
    assert table.schema.field("friction_empty").type == pa.bool_()
    violated = table.column("friction_most_violated").to_pylist()
    assert set(violated) == {None, "left_sole_link"} and violated.count("left_sole_link") == 6  # rows 0, 40 ... 200


@needs_pyarrow
def test_one_bag_keeps_its_layout(fleet, alone, tmp_path, capsys):
    """One bag: today's layout, the files in --out itself (Parquet: the table and a summary row)."""
    bag = fleet / "talos" / "walk_sqlite"
    assert single_bag([str(bag)]) and not single_bag([str(fleet)]) and not single_bag([str(fleet / "*" / "*")])
    out = tmp_path / "parquet"
    assert cli(["analyze", str(bag), "--config", str(TALOS_YAML), "--out", str(out), "-q", "--format", "parquet"]) == 0
    assert {p.name for p in out.iterdir()} == {"comanip.parquet", "summary.parquet", "summary.txt", "comanip.png"}
    assert (out / "comanip.png").read_bytes() == (alone / "talos" / "walk_sqlite" / "comanip.png").read_bytes()
    assert "parquet: " in capsys.readouterr().out


@needs_dask
def test_one_bag_given_an_executor_is_a_fleet_of_one(fleet, alone, tmp_path, capsys):
    """Given an executor, one bag is a fleet of one, in its own folder, the same CSV as alone."""
    bag = fleet / "talos" / "walk_sqlite"
    out = tmp_path / "local_dask"
    assert cli(["analyze", str(bag), "--config", str(TALOS_YAML), "--out", str(out), "-q",
                "--executor", "local-dask:1"]) == 0
    assert "fleet: 1 bags, 1 analysed, 0 failed" in capsys.readouterr().out
    assert (out / "walk_sqlite" / "comanip.csv").read_bytes() == \
        (alone / "talos" / "walk_sqlite" / "comanip.csv").read_bytes()


def test_finding_the_bags_and_their_configs(fleet, tmp_path):
    bags = find_bags([str(fleet)])
    assert [b.label for b in bags] == sorted(GOOD + (CORRUPT,))
    assert [b.label for b in find_bags([str(fleet / "go2" / "*")])] == ["trot_mcap", "trot_sqlite"]
    assert [b.label for b in find_bags([str(fleet / "talos"), str(fleet / "go2" / "trot_mcap")])] == \
        ["talos/corrupt", "talos/walk_mcap", "talos/walk_sqlite", "go2/trot_mcap"]  # in the order given
    mcap = next((fleet / "talos" / "walk_mcap").glob("*.mcap"))
    loose = tmp_path / "loose"
    loose.mkdir()
    shutil.copy(mcap, loose / "a.mcap")  # a storage file on its own is a bag (rosbags opens it)
    assert [b.label for b in find_bags([str(loose)])] == ["a.mcap"]
    chosen = choose_configs([f"go2/*={GO2_YAML}", str(TALOS_YAML)], bags)
    assert chosen["go2/trot_mcap"] == str(GO2_YAML) and chosen["talos/walk_mcap"] == str(TALOS_YAML)
    with pytest.raises(BagError, match="no --config for bag 'talos/corrupt'"):
        choose_configs([f"go2/*={GO2_YAML}"], bags)
    with pytest.raises(BagError, match="no bag at"):
        find_bags([str(fleet / "talos" / "walk_mcap"), str(tmp_path / "nowhere")])
    assert [b.label for b in find_bags([str(tmp_path / "nowhere")], must_exist=False)] == ["nowhere"]
    # Linked bag folders are followed, each real bag once (a link and its target, a link cycle).
    links = tmp_path / "links"
    links.mkdir()
    (links / "l1").symlink_to(fleet / "talos" / "walk_mcap")
    (links / "l2").symlink_to(fleet / "go2" / "trot_sqlite")
    (links / "loop").symlink_to(links)
    (links / "up").symlink_to(tmp_path)  # out of the folder given: not followed ...
    (links / "root").symlink_to("/")  # ... nor a walk of the whole file system
    assert [b.label for b in find_bags([str(links)])] == ["l1", "l2"]
    runs = tmp_path / "runs_folder"
    shutil.copytree(fleet / "go2" / "trot_sqlite", runs / "runs" / "r1")
    (runs / "a_latest").symlink_to(runs / "runs" / "r1")  # sorts first; the bag keeps its real path as label
    assert [b.label for b in find_bags([str(runs)])] == ["r1"] and find_bags([str(runs)])[0].path.parent.name == "runs"
    assert [b.label for b in find_bags([str(links / "l1"), str(fleet / "talos" / "walk_mcap")])] == ["l1"]
    with pytest.raises(BagError, match="an empty bag path"):
        find_bags([""])  # an unset shell variable, not the current folder


@needs_dask
def test_a_scheduler_without_workers_is_an_error_not_a_wait(fleet, tmp_path, capsys, monkeypatch):
    """An existing scheduler with no worker took the bags and never ran them: now an error after
    WORKER_WAIT (found by a probe: the command waited until killed)."""
    from comanip_ros.bag import fleet as fleet_module

    monkeypatch.setattr(fleet_module, "WORKER_WAIT", 1.0)
    bags = [str(fleet / "talos" / "walk_mcap"), str(fleet / "talos" / "walk_sqlite")]
    with distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1", dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as idle:
        address = idle.scheduler_address.split("://")[1]
        assert cli(["analyze", *bags, "--config", str(TALOS_YAML), "--executor", f"dask://{address}",
                    "--out", str(tmp_path / "out"), "-q"]) == 2
    assert "has no worker (waited 1 s): start one with 'dask worker tcp://" in _one_error_line(capsys)


def test_a_config_glob_that_matches_no_bag_is_a_warning(fleet, logged, capsys, tmp_path, monkeypatch):
    bags = find_bags([str(fleet / "talos")])
    chosen = choose_configs([f"zzz*={GO2_YAML}", str(TALOS_YAML)], bags)
    assert set(chosen.values()) == {str(TALOS_YAML)}
    assert [r.getMessage() for r in logged] == [f"--config 'zzz*={GO2_YAML}': the glob matches none of the 3 bag(s)"]
    monkeypatch.chdir(fleet / "talos" / "walk_sqlite")  # inside a bag: '' is still no bag
    assert cli(["analyze", "", "--config", str(TALOS_YAML), "--out", str(tmp_path / "o")]) == 2
    assert "an empty bag path ('')" in capsys.readouterr().err
    for command in ("analyze", "demo", "figures"):  # an unset shell variable is not the current folder
        assert cli([command, *(["x", "--config", str(TALOS_YAML)] if command == "analyze" else []), "--out", ""]) == 2
        assert "--out is empty" in capsys.readouterr().err


def test_a_folder_that_cannot_be_read_is_an_error_not_a_bag_left_out(fleet, tmp_path, monkeypatch):
    """An unreadable folder (PermissionError; as root chmod does not make one, so the OS call fails
    here on purpose) is one clear error: its bags would otherwise be missing from the fleet unseen."""
    shutil.copytree(fleet / "go2", tmp_path / "fleet" / "go2")
    shutil.copytree(fleet / "talos" / "walk_sqlite", tmp_path / "fleet" / "locked" / "walk_sqlite")
    locked = str(tmp_path / "fleet" / "locked")
    scandir, stat = os.scandir, os.stat

    def refused(path, *args, **kwargs):
        if os.fspath(path).startswith(locked):
            raise PermissionError(13, "Permission denied", os.fspath(path))
        return (scandir if refused.what == "scandir" else stat)(path, *args, **kwargs)

    refused.what = "scandir"
    monkeypatch.setattr(os, "scandir", refused)
    with pytest.raises(BagError, match=r"cannot read '.*locked': Permission denied \(its bags would be left out\)"):
        find_bags([str(tmp_path / "fleet")])
    monkeypatch.setattr(os, "scandir", scandir)
    refused.what = "stat"
    monkeypatch.setattr(os, "stat", refused)
    with pytest.raises(BagError, match="cannot read '.*locked.*': Permission denied"):
        find_bags([str(tmp_path / "fleet" / "locked" / "walk_sqlite")])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("comanip: error: "), err
    return err[0]


@needs_dask
def test_an_unreachable_scheduler_is_one_line_before_any_work(fleet, tmp_path, capsys):
    """(With the dask extra: without it, the missing extra is the error, tested below.)"""
    bags = [str(fleet / "talos" / "walk_mcap"), str(fleet / "talos" / "walk_sqlite")]
    out = tmp_path / "out"
    assert cli(["analyze", *bags, "--executor", f"dask://127.0.0.1:{_free_port()}", "--config", str(TALOS_YAML),
                "--out", str(out), "-q"]) == 2
    assert "cannot reach the Dask scheduler at tcp://" in _one_error_line(capsys)
    assert not out.exists()  # refused before any work


def test_fleet_errors_are_one_line_before_any_work(fleet, tmp_path, capsys, monkeypatch):
    bags = [str(fleet / "talos" / "walk_mcap"), str(fleet / "talos" / "walk_sqlite")]
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "out"
    named = tmp_path / "named"  # a bag folder named like a fleet file, beside another
    shutil.copytree(fleet / "go2" / "trot_sqlite", named / "fleet.csv")
    shutil.copytree(fleet / "talos" / "walk_sqlite", named / "walk_b")
    cases = [([str(empty)], "no bag found in"), ([str(tmp_path / "none_*")], "no bag matches"),
             ([*bags, str(tmp_path / "missing")], "no bag at"),
             ([*bags, "--executor", "spark://host:1"], "argument --executor: expected local, local-dask"),
             ([*bags, "--executor", "dask://host"], "expected dask://HOST:PORT"),
             ([*bags, "--executor", "local-dask", "--jobs", "2"], "--jobs is the local, engine-free way"),
             ([*bags, "--write-bag", str(tmp_path / "ob")], "--write-bag writes one output bag"),
             ([str(fleet / "go2")], "no --config for bag 'trot_mcap'"),
             ([""], "an empty bag path"),
             ([str(named), "--config", str(GO2_YAML)],
              "bag 'fleet.csv' would have its output folder at the fleet's file 'fleet.csv'"),
             ([*bags, "--config", f"nothing*={tmp_path / 'missing.yaml'}"], "missing.yaml")]
    for arguments, match in cases:
        assert cli(["analyze", *arguments, "--config", f"walk*={TALOS_YAML}", "--out", str(out), "-q"]) == 2
        assert match in _one_error_line(capsys), arguments
        assert not out.exists(), arguments  # refused before any work
    for module in ("pyarrow", "pyarrow.parquet", "distributed"):  # as if not installed: import fails
        monkeypatch.setitem(sys.modules, module, None)
    for arguments, match in (([bags[0], "--format", "parquet"], "'pyarrow': python3 -m pip install 'comanip_ros[parquet]'"),
                             ([*bags, "--format", "parquet"], "'pyarrow': python3 -m pip install 'comanip_ros[parquet]'"),
                             ([*bags, "--executor", "local-dask"], "'distributed': python3 -m pip install 'comanip_ros[dask]'")):
        assert cli(["analyze", *arguments, "--config", str(TALOS_YAML), "--out", str(out), "-q"]) == 2
        assert match in _one_error_line(capsys), arguments
    assert not out.exists()  # refused before any work


def test_a_bag_read_only_in_part_is_a_partial_row_not_ok(talos_6s, fleet, tmp_path, capsys):
    """Issue 26: in a fleet, a damaged bag that reads only in part was a row with status "ok". Now its
    row is "partial" with the counts read and expected (the reason says them), its worst moments say
    so, the text marks it, and the command exits with 4 (1 when some bag failed too)."""
    bags = tmp_path / "bags"
    shutil.copytree(talos_6s, bags / "whole")
    damaged_copy(talos_6s, bags / "damaged")
    read = _count(bags / "damaged", "/joint_states")
    out = tmp_path / "out"
    assert cli(["analyze", str(bags), "--config", str(TALOS_YAML), "--out", str(out), "-q", "--no-figure"]) == 4
    printed = capsys.readouterr().out
    assert "fleet: 2 bags, 2 analysed (1 read only in part: PARTIAL), 0 failed" in printed
    assert f"PARTIAL: read only in part: {read} of 2401 joint_states messages" in printed
    rows = {r["bag"]: r for r in _csv(out / "fleet.csv")}
    assert rows["damaged"]["status"] == "partial" and rows["whole"]["status"] == "ok"
    assert rows["damaged"]["reason"].startswith(f"read only in part: {read} of 2401 joint_states messages, ")
    assert (rows["damaged"]["samples_read"], rows["damaged"]["samples_expected"]) == (str(read), "2401")
    assert (rows["whole"]["samples_read"], rows["whole"]["samples_expected"], rows["whole"]["reason"]) == \
        ("2401", "2401", "")
    worst = _csv(out / "worst.csv")
    assert {w["bag_status"] for w in worst if w["bag"] == "damaged"} == {"partial"}
    assert {w["bag_status"] for w in worst if w["bag"] == "whole"} == {"ok"}
    # A failed bag as well: the failure's exit code, the partial row still partial.
    shutil.copytree(fleet / "talos" / "corrupt", bags / "corrupt")
    assert cli(["analyze", str(bags), "--config", str(TALOS_YAML), "--out", str(out), "-q", "--no-figure"]) == 1
    assert "fleet: 3 bags, 2 analysed (1 read only in part: PARTIAL), 1 failed" in capsys.readouterr().out
    assert {r["bag"]: r["status"] for r in _csv(out / "fleet.csv")} == {"corrupt": "failed", "damaged": "partial",
                                                                        "whole": "ok"}
