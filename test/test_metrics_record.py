"""The record of results (comanip_ros/core/metrics.py) against today's outputs (issue 27).

Every output's numbers are read from what the output really is: the CSV header and the Parquet
schema the bag tools write, the numbers array behind them (its positions checked against the text
of the CSV written from it), the study table of a real study, the output bag's topics and its
/diagnostics, the node's publishers (read from ros/node.py's source: the node needs ROS), the balance
status' keys (from pipeline/diagnostics.py's source) and the docs' tables. An output that gains a
number the record does not know fails here, and so does a name in the record that no output has.
"""

from __future__ import annotations

import ast
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from comanip_ros.core import metrics
from comanip_ros.core.feasible_set import FeasibleSet
from comanip_ros.core.metrics import RECORD, FeasibleSet as RecordFeasibleSet

ROOT = Path(__file__).resolve().parents[1]
SETS = tuple(FeasibleSet)
#: The bag tools' flags for a feasible set (bag/rows.py SampleRows: feasible, friction_every > 0).
FLAGS = {FeasibleSet.NONE: (False, False), FeasibleSet.TORQUE: (True, False), FeasibleSet.FRICTION: (False, True)}
#: Outputs that carry no number of the record: the markers (drawings of the record's numbers) and the
#: diagnostics (whose balance status the record's ``diagnostics`` describes key by key).
NON_METRIC_TOPICS = {"~/metrics", "~/markers", "/diagnostics"}  # (~/metrics: every metric at once)


# ---------------------------------------------------------------------------------------------- the record
def test_the_record_is_one_name_per_number_each_carried_somewhere():
    names = [m.name for m in RECORD]
    assert len(names) == len(set(names)), "a metric named twice"
    assert RecordFeasibleSet is FeasibleSet
    for m in RECORD:
        assert m.kind in metrics.KINDS, m.name
        assert m.meaning and m.meaning == m.meaning.strip(), m.name
        assert m.feasible_set is None or isinstance(m.feasible_set, FeasibleSet), m.name
        carried = [m.carried(o) for o in metrics.OUTPUTS if m.carried(o) is not None]
        assert carried, f"{m.name}: no output carries it (a number the record invents)"
        for c in carried:
            assert c.names and all(isinstance(n, str) and n for n in c.names), m.name
            assert c.frame in ("", "output", "world"), m.name
        if m.shape == (3,):
            assert len(m.columns) == 3, m.name
        if m.topic is not None:
            assert re.fullmatch(r"\w+/msg/\w+", m.topic.msgtype), m.name
    assert set(metrics.topic_types()) == {t for s in SETS for t in metrics.topics(s)}
    # one column name means one metric in a table (CSV, study), whatever the set
    for output in ("csv", "study"):
        seen = [n for m in RECORD if m.carried(output) is not None for n in m.carried(output).names]
        assert len(seen) == len(set(seen)), output
    for m in RECORD:
        assert metrics.metric(m.name) is m
    with pytest.raises(KeyError, match="no metric 'feasible_area'"):
        metrics.metric("feasible_area")


def test_the_feasible_set_enum_is_the_parameters_text():
    from comanip_ros.pipeline.config import PARAMS

    param = next(p for p in PARAMS if p.name == "feasible_set")
    assert FeasibleSet(param.default) is FeasibleSet.NONE
    for member in FeasibleSet:
        assert member == member.value and str(member) == member.value and f"{member}" == member.value
    for text in re.findall(r"\b(none|torque|friction)\b", param.description):
        FeasibleSet(text)
    assert {m.value for m in FeasibleSet} == set(re.findall(r"\b(none|torque|friction)\b", param.description))


def test_every_output_names_every_number_as_the_record_does(monkeypatch):
    """Issue 27's renames: no alias is left (the tables and the balance status use the record's names,
    the topics its rule's); the check itself finds an alias in a record that has one."""
    assert metrics.aliases() == []
    for m in RECORD:
        for output in ("csv", "study", "diagnostics"):
            carried = m.carried(output)
            if carried is not None:
                assert carried.names == (m.columns if output != "diagnostics" else (m.name,)), (m.name, output)
    # the topic rule: the set in use's number under the shared name, a set's own with its prefix
    assert metrics.topic_name(metrics.metric("torque_horizontal_area")) == "~/feasible/horizontal_area"
    assert metrics.topic_name(metrics.metric("friction_guaranteed_acceleration")) == "~/feasible/guaranteed_acceleration"
    assert metrics.topic_name(metrics.metric("friction_empty")) == "~/feasible/friction_empty"
    assert metrics.topic_name(metrics.metric("radii")) == "~/radii"
    old = replace(metrics.metric("torque_horizontal_area"), csv=metrics.Carried(("feasible_area",)),
                  topic=metrics.Carried(("~/feasible/area",), msgtype="std_msgs/msg/Float64"))
    record = tuple(old if m.name == old.name else m for m in RECORD)
    monkeypatch.setattr(metrics, "RECORD", record)
    found = {(name, output): (today, target) for name, output, today, target in metrics.aliases()}
    assert found == {("torque_horizontal_area", "csv"): (("feasible_area",), ("torque_horizontal_area",)),
                     ("torque_horizontal_area", "topic"): (("~/feasible/area",), ("~/feasible/horizontal_area",))}


# ---------------------------------------------------------------------------------------------- the bag tools
def _hand_written_offsets(folder: Path) -> list[str]:
    """Where the modules of ``folder`` index the numbers array (or a list of column names) with a
    number written in the code (``numbers[:, 10]``, ``names[4:16]``), or add one of 2 or more to an
    index (``12 + j``): the offsets the record's positions (bag/columns.py number_index) replace."""
    found = []
    for path in sorted(folder.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Subscript):
                base = node.value
                while isinstance(base, ast.Subscript):
                    base = base.value
                named = (isinstance(base, ast.Name) and base.id in ("numbers", "names", "columns")) or \
                    (isinstance(base, ast.Attribute) and base.attr == "numbers")
                if named and any(isinstance(c, ast.Constant) and type(c.value) is int for c in ast.walk(node.slice)):
                    found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
            elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add) and any(
                    isinstance(side, ast.Constant) and type(side.value) is int and side.value >= 2
                    for side in (node.left, node.right)):
                found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
    return found


def test_no_hand_written_column_offset_in_the_bag_tools(tmp_path):
    """The bag tools find a number's column by the record (number_index), never by an offset in the
    code; the check itself finds the offsets of a module written that way."""
    assert _hand_written_offsets(ROOT / "comanip_ros" / "bag") == []
    (tmp_path / "old.py").write_text("def f(rows, names, j):\n    return rows.numbers[ok, 10], names[4:16], "
                                     "numbers[:, 12 + j], {n: 12 + j for j, n in enumerate(names)}\n")
    assert len(_hand_written_offsets(tmp_path)) == 5


@pytest.mark.parametrize("feasible_set", SETS, ids=str)
def test_parquet_columns_and_types_are_the_records(feasible_set):
    pa = pytest.importorskip("pyarrow")
    from comanip_ros.bag.rows import SampleRows
    from comanip_ros.bag.tables import sample_table

    feasible, friction = FLAGS[feasible_set]
    rows = SampleRows(feasible=feasible, friction_every=3 if friction else 0)
    rows.close()
    schema = sample_table(rows).schema
    assert tuple(schema.names) == metrics.csv_columns(feasible_set)
    kinds = {name: m.kind for m in RECORD if m.csv is not None for name in m.csv.names}
    expected = {"number": pa.float64(), "flag": pa.bool_(), "text": pa.string()}
    for name in schema.names:
        if name == "stamp":
            assert schema.field(name).type == pa.int64()
        elif name == "t":
            assert schema.field(name).type == pa.float64()
        else:
            assert schema.field(name).type == expected[kinds[name]], name


@pytest.fixture(scope="module")
def analyses(tmp_path_factory):
    """A short demo bag analysed with each feasible set, the output bag written too."""
    from comanip_ros.bag.analysis import AnalysisOptions, analyze
    from comanip_ros.bag.demo import TALOS_PARAMETERS, write_demo_bag
    from comanip_ros.pipeline import PipelineConfig

    root = tmp_path_factory.mktemp("record")
    bag = write_demo_bag(root / "bag", duration=1.0, rate=20.0)
    config = PipelineConfig.from_parameters(TALOS_PARAMETERS)
    out = {}
    for feasible_set in SETS:
        options = AnalysisOptions(write_bag=root / f"out_{feasible_set.value}", figure=False,
                                  feasible_every=2 if feasible_set is FeasibleSet.FRICTION else 1)
        summary = analyze(bag, replace(config, feasible_set=feasible_set.value), root / feasible_set.value, options,
                          keep_rows=True)  # every row kept: the tests read the numbers behind the CSV
        out[feasible_set] = (summary, root / f"out_{feasible_set.value}")
    return out


@pytest.mark.parametrize("feasible_set", SETS, ids=str)
def test_csv_header_written_is_the_records_columns_in_order(analyses, feasible_set):
    """The header of the CSV the bag tools wrote (the file, not the names they build it from) is the
    record's columns, in order; the numbers array behind it has one column per number of the record."""
    summary, _ = analyses[feasible_set]
    with open(summary.csv, newline="") as f:
        header = f.readline().rstrip("\n").split(",")
    assert tuple(header) == metrics.csv_columns(feasible_set)
    numbers = [name for name in header if metrics.csv_metrics(feasible_set)[name].kind in ("number", "flag", "count")]
    assert summary.rows.numbers.shape[1] == summary.rows.width == len(numbers)
    assert tuple(numbers) == metrics.number_columns(feasible_set)


@pytest.mark.parametrize("feasible_set", SETS, ids=str)
def test_number_index_finds_each_csv_columns_values(analyses, feasible_set):
    """The record's positions in the numbers array (today ``12 + j`` in tables.py, summary.py, figure.py)
    pick the values the CSV writer printed under each column's name."""
    import csv

    summary, _ = analyses[feasible_set]
    with open(summary.csv, newline="") as f:
        table = list(csv.DictReader(f))
    numbers = summary.rows.numbers
    index = metrics.number_index(feasible_set)
    assert numbers.shape == (len(table), len(index))
    assert summary.evaluated > 10
    checked = 0
    for k, row in enumerate(table):
        if row["status"] != "ok":
            continue
        for name, j in index.items():
            if row[name] == "":
                assert np.isnan(numbers[k, j]), (k, name)  # a sample without the friction set
                continue
            assert row[name] == "%.9g" % numbers[k, j], (k, name)
            checked += 1
    assert checked >= summary.evaluated * 12


@pytest.mark.parametrize("feasible_set", SETS, ids=str)
def test_number_index_columns_mean_what_the_record_says(analyses, feasible_set):
    """The values at the record's positions obey what the record says they are: radii largest first,
    a unit quaternion, volume 4/3 pi r1 r2 r3, a level cut inside the projection, s_in <= s_out, a flag
    0 or 1 (a swap of two numbers in the bag tools fails here)."""
    summary, _ = analyses[feasible_set]
    ok = np.array([s == "ok" for s in summary.rows.status])
    numbers = summary.rows.numbers[ok]
    index = metrics.number_index(feasible_set)

    def column(name):
        return numbers[:, index[metrics.metric(name).csv.names[0]]]

    r1, r2, r3 = (numbers[:, index[c]] for c in metrics.metric("radii").csv.names)
    assert np.all(r1 >= r2) and np.all(r2 >= r3) and np.all(r3 > 0)
    q = numbers[:, [index[c] for c in metrics.metric("axes").csv.names]]
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0) and np.all(q[:, 3] >= 0)  # w >= 0
    assert np.allclose(column("volume"), 4.0 / 3.0 * np.pi * r1 * r2 * r3, rtol=1e-9)
    assert np.all(column("horizontal_area") <= np.pi * r1 * r2 * (1 + 1e-9))  # a shadow of the ellipsoid
    for prefix in ("torque", "friction"):
        if feasible_set.value != prefix:
            continue
        area, cut = column(f"{prefix}_horizontal_area"), column(f"{prefix}_level_cut_area")
        got = np.isfinite(area)
        assert got.sum() >= 5
        assert np.all(cut[got] <= area[got] * (1 + 1e-9)) and np.all(area[got] > 0)
        g, g_cut = column(f"{prefix}_guaranteed_acceleration"), column(f"{prefix}_level_cut_guaranteed_acceleration")
        assert np.all(g_cut[got] <= g[got] + 1e-9) and np.all(g[got] ** 2 * np.pi <= area[got] * (1 + 1e-9))
    if feasible_set is FeasibleSet.TORQUE:
        assert np.all(column("s_in") <= column("s_out")) and np.all(column("s_out") <= 1 + 1e-9)
    if feasible_set is FeasibleSet.FRICTION:
        flag = column("friction_empty")
        assert set(flag[np.isfinite(flag)].tolist()) <= {0.0, 1.0}


def _relative(topic: str) -> str:
    """An output bag's topic (``/comanip/radii``: the node is ``comanip``) as the node names it."""
    return "~/" + topic[len("/comanip/"):] if topic.startswith("/comanip/") else topic


@pytest.mark.parametrize("feasible_set", SETS, ids=str)
def test_output_bag_topics_are_the_records(analyses, feasible_set):
    from rosbags.rosbag2 import Reader

    _, path = analyses[feasible_set]
    with Reader(path) as reader:
        written = {_relative(c.topic): c.msgtype for c in reader.connections}
    assert set(written) - NON_METRIC_TOPICS == set(metrics.topics(feasible_set))
    assert NON_METRIC_TOPICS <= set(written)
    types = metrics.topic_types()
    for topic in metrics.topics(feasible_set):
        assert written[topic] == types[topic], topic


def _balance_values(path: Path) -> list[dict]:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    found = []
    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic == "/diagnostics"]
        for connection, _, raw in reader.messages(connections=connections):
            for status in store.deserialize_cdr(raw, connection.msgtype).status:
                if status.name.endswith(": balance"):
                    found.append({kv.key: kv.value for kv in status.values})
    return found


#: Keys of the balance status that echo a parameter (pipeline/config.py), not a number of the cycle.
def _parameter_names() -> set:
    from comanip_ros.pipeline.config import PARAMS

    return {p.name for p in PARAMS}


@pytest.mark.parametrize("feasible_set", SETS, ids=str)
def test_balance_diagnostics_in_the_output_bag_carry_only_the_records_keys(analyses, feasible_set):
    _, path = analyses[feasible_set]
    statuses = _balance_values(path)
    assert statuses, "no balance status written"
    keys = set().union(*statuses)
    known = set(metrics.diagnostics_keys(feasible_set))
    assert keys - (_parameter_names() - known) <= known
    assert {"horizontal_area", "radii", "contact_count"} <= keys
    if feasible_set is FeasibleSet.TORQUE:
        assert {"torque_horizontal_area", "torque_guaranteed_acceleration", "s_in", "s_out"} <= keys
    if feasible_set is FeasibleSet.FRICTION:  # each set's number under its own key
        assert not keys & set(metrics.diagnostics_keys(FeasibleSet.TORQUE)) - set(metrics.diagnostics_keys())


def _string_keys(function: ast.FunctionDef) -> set:
    """Every string key of a dict literal or ``update(...)`` keyword in ``function``."""
    keys = set()
    for node in ast.walk(function):
        if isinstance(node, ast.Dict):
            keys |= {k.value for k in node.keys if isinstance(k, ast.Constant) and isinstance(k.value, str)}
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "update":
            keys |= {kw.arg for kw in node.keywords if kw.arg}
    return keys


def test_balance_status_source_keys_are_the_records():
    """Every key the balance status can carry (read from its source: an empty friction set's keys
    appear only then) is the record's or a parameter's, and every key of the record is there."""
    tree = ast.parse((ROOT / "comanip_ros" / "pipeline" / "diagnostics.py").read_text())
    function = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == "balance_status")
    keys = _string_keys(function)
    for node in tree.body:  # and the module's tables of keys it copies (_TORQUE_KEYS ...)
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id.endswith("_KEYS")
                                                for t in node.targets):
            keys |= set(ast.literal_eval(node.value))
    known = {k for s in SETS for k in metrics.diagnostics_keys(s)}
    assert keys - (_parameter_names() - known) == known  # ("contacts", the count, is a parameter's name too)


# ---------------------------------------------------------------------------------------------- the node
def _node_publishers() -> set:
    """The topics ros/node.py creates publishers for: every one from pipeline/outputs.py's table (read
    from its source that it has no publisher of its own: importing it needs ROS)."""
    from comanip_ros.pipeline.outputs import output_topics

    tree = ast.parse((ROOT / "comanip_ros" / "ros" / "node.py").read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
             and n.func.attr == "create_publisher"]
    assert calls and not [ast.unparse(n) for n in calls if isinstance(n.args[1], ast.Constant)]
    assert any(isinstance(n, ast.Name) and n.id == "output_topics" for n in ast.walk(tree))
    return {t.name for s in SETS for t in output_topics(s)}


def test_the_nodes_topics_are_the_records():
    published = _node_publishers()
    assert NON_METRIC_TOPICS <= published
    assert published - NON_METRIC_TOPICS == {t for s in SETS for t in metrics.topics(s)}


def test_the_docs_topic_table_is_the_records():
    """docs/node.md's topic table: its output topics are the node's, and each metric's topic is there."""
    text = (ROOT / "docs" / "node.md").read_text()
    documented = set(re.findall(r"^\| `([~/][^`]*)` \| `[^`]+` \| out \|", text, re.MULTILINE))
    assert documented == _node_publishers()


def test_the_docs_name_every_csv_column():
    """docs/bag-analysis.md's description of comanip.csv names each of the record's columns (``r1 r2 r3``,
    ``axes_qx ... axes_qw`` and ``center_x/y/z`` as it abbreviates them; the base source in words)."""
    text = (ROOT / "docs" / "bag-analysis.md").read_text()
    start = text.index("- `comanip.csv`")
    paragraph = text[start:text.index("\n- ", start + 1)]
    named = set()
    for code in re.findall(r"`([^`]+)`", paragraph):
        if re.fullmatch(r"\w+ \.\.\. \w+", code):
            first, last = code.split(" ... ")
            stem = first[:-2]
            named |= {stem + c for c in ("qx", "qy", "qz", "qw")} if first.endswith("qx") and last.endswith("qw") \
                else {first, last}
        elif "/" in code:
            stem, rest = code.split("_", 1) if "_" in code else (code, "")
            named |= {f"{stem}_{c}" for c in rest.split("/")}
        else:
            named |= set(code.split())
    columns = {c for s in SETS for c in metrics.csv_columns(s)}
    assert columns - named == {"base_orientation"}
    assert "base orientation source" in " ".join(paragraph.split())


# ---------------------------------------------------------------------------------------------- the studies
@pytest.fixture(scope="module")
def studies():
    from comanip_ros.study.evaluate import evaluate_study

    plain = evaluate_study({"robot": {"planar": 3}, "postures": {"p": {"joint1": 0.3, "joint2": -0.4,
                                                                         "joint3": 0.2}}})
    friction = evaluate_study({"robot": "talos", "friction": True,
                               "sweep": [{"joint": "leg_left_4_joint", "values": [0.859]}]})
    return {False: plain, True: friction}


@pytest.mark.parametrize("friction", [False, True], ids=["torque", "friction"])
def test_study_fields_are_the_records(studies, friction):
    """The study table's fields (a real study's array), but its axes' columns (the spec names them)
    and ``q`` (not in study.csv), are the record's; its units are the record's."""
    from comanip_ros.study.evaluate import FRICTION_METRICS, METRICS

    result = studies[friction]
    axes = [a.name for a in result.spec.axes]
    names = list(result.table.dtype.names)
    assert names[2:2 + len(axes)] == axes  # the spec's axes after case and label
    fields = [n for n in names if n not in axes and n != "q"]
    assert tuple(fields) == metrics.study_fields(friction)  # the record's names, in its order
    units = {name: m.unit for m in RECORD if m.study is not None for name in m.study.names}
    for m in METRICS + (FRICTION_METRICS if friction else ()):
        assert m.unit == units[m.name], m.name


# ---------------------------------------------------------------------------------------------- the docs' tables
def record_table(output: str) -> str:
    """The docs' table of ``output``'s metrics (``csv``: docs/bag-analysis.md's columns; ``diagnostics``:
    docs/node.md's balance keys) as the record gives them: names, units, set and meaning, in its order."""
    head = "column" if output == "csv" else "key"
    rows = [f"| {head} | unit | with `feasible_set` | meaning |", "|---|---|---|---|"]
    for m in RECORD:
        carried = m.carried(output)
        if carried is None:
            continue
        names = " ".join(f"`{n}`" for n in carried.names)
        where = "" if m.feasible_set is None else f"`{m.feasible_set}`"
        notes = "; ".join(x for x in (f"{carried.frame} frame" if carried.frame else "", carried.note) if x)
        meaning = f"{m.meaning} ({notes})" if notes else m.meaning
        rows.append(f"| {names} | {m.unit} | {where} | {meaning.replace('|', '&#124;')} |")
    return "\n".join(rows)


@pytest.mark.parametrize("output, page", [("csv", "bag-analysis.md"), ("diagnostics", "node.md")])
def test_the_docs_tables_of_columns_and_keys_are_the_records(output, page):
    """docs/bag-analysis.md's table of the CSV's columns and docs/node.md's of the balance status' keys
    are the record's (names, units, sets, meanings), as docs/node.md's parameter table is the schema."""
    text = (ROOT / "docs" / page).read_text()
    assert record_table(output) in text, f"docs/{page}: regenerate its table with record_table({output!r})"
