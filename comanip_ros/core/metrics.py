"""The record of results: every number the package publishes, defined once.

Each :class:`Metric` gives the one name of a number (in the field's words), its unit, shape and
one-line meaning, the feasible set it belongs to, the columns a table gives it (:attr:`Metric.columns`),
and how each output carries it *today* (:class:`Carried`: the CSV and Parquet per-sample table of the
bag tools, the study table, the node's topics, the node's ``balance`` diagnostics). Issue 28's stamped
message carries every metric with ``message=True`` as a field of the metric's name.

The tables (CSV, Parquet, study) and the balance status' keys use the record's names (issue 27:
``torque_horizontal_area`` was ``feasible_area`` in the CSV and ``zonotope_area`` in a study; docs/bag-analysis.md
lists the renamed columns). The topics keep theirs (a ROS interface), by one rule (:func:`topic_name`): a
feasible set's number on ``~/feasible/<its name without the set's prefix>`` (the set in use's), any other
on ``~/<name>``. :func:`aliases` lists where an output names a number otherwise: none, and a test keeps it
so. ``test/test_metrics_record.py`` compares every output with this record: an output's number unknown
here, or a name here that no output has, fails.

The record's order is the CSV's and the study table's: :func:`csv_columns` and :func:`number_index`
give the per-sample table's columns and the positions in its numbers array with no offset written by
hand, :func:`study_fields` the study's.

Units: accelerations m/s^2, areas (m/s^2)^2, volumes (m/s^2)^3, positions m, times s, stamps ns.
Frames: ``output`` is the node's output frame (``frame_id``, by default the base), ``world`` the
world's (z against gravity); the horizontal plane is the world's in both.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, Optional

from .feasible_set import FeasibleSet


@dataclass(frozen=True)
class Carried:
    """How one output carries a metric today: its ``names`` there (columns, fields, a topic, keys;
    the components in order), the ``frame`` its vectors are in, what else to know (``note``) and, for a
    topic, its message type (``msgtype``)."""

    names: tuple[str, ...]
    frame: str = ""
    note: str = ""
    msgtype: str = ""


#: The kinds of a metric's values: ``number`` (float64), ``flag`` (a bool; 0/1 in the CSV), ``count``
#: (an int), ``text``, ``time`` (s, or a stamp in int ns).
KINDS = ("number", "flag", "count", "text", "time")


@dataclass(frozen=True)
class Metric:
    """One published number (or the text that goes with the numbers: status, contacts ...)."""

    name: str
    unit: str  # "" for ratios, flags and text
    shape: tuple  # () a scalar, (3,) a vector, (3, 3) a matrix, (-1, 2) a polygon's vertices
    meaning: str
    kind: str = "number"
    feasible_set: Optional[FeasibleSet] = None  # the set whose evaluation gives it (None: always)
    components: tuple[str, ...] = ()  # a table's columns of a non-scalar metric (() : one column, ``name``)
    csv: Optional[Carried] = None  # the per-sample CSV and Parquet table (bag/columns.py, bag/tables.py)
    study: Optional[Carried] = None  # the study table (study/evaluate.py)
    topic: Optional[Carried] = None  # the node's topic (ros/node.py) and the output bag's (bag/output_bag.py)
    diagnostics: Optional[Carried] = None  # keys of the node's "balance" status (pipeline/diagnostics.py)
    message: bool = True  # a field of issue 28's stamped message (the metric's name)

    @property
    def columns(self) -> tuple[str, ...]:
        """The record's column names of this metric in a table."""
        return self.components or (self.name,)

    def carried(self, output: str) -> Optional[Carried]:
        """How ``output`` (one of :data:`OUTPUTS`) carries it today (None: it does not)."""
        return getattr(self, output)


#: The outputs the record describes.
OUTPUTS = ("csv", "study", "topic", "diagnostics")

_AXES_Q = ("axes_qx", "axes_qy", "axes_qz", "axes_qw")
_XYZ = ("x", "y", "z")
_AXES_WORLD = tuple(f"axis{i}_{c}" for i in (1, 2, 3) for c in _XYZ)
_T, _F = FeasibleSet.TORQUE, FeasibleSet.FRICTION
_SHARED_TOPIC = "the same topic carries the friction set's number with feasible_set friction"
_V3, _POSE, _F64 = "geometry_msgs/msg/Vector3Stamped", "geometry_msgs/msg/PoseStamped", "std_msgs/msg/Float64"
_POLYGON = "geometry_msgs/msg/PolygonStamped"

#: The record, in the per-sample CSV's order (the metrics no CSV carries where they read best).
RECORD: tuple[Metric, ...] = (
    # ---- what a per-sample row says besides the numbers
    Metric("t", "s", (), "time of the sample since the bag's start (log time)", kind="time",
           csv=Carried(("t",)), message=False),
    Metric("stamp", "ns", (), "the joint_states message's header stamp", kind="time",
           csv=Carried(("stamp",), note="exact decimal seconds in the CSV, int64 ns in Parquet")),
    Metric("status", "", (), "ok, or why the sample was not evaluated", kind="text", csv=Carried(("status",)),
           message=False),
    # ---- a study case's description (study/cases.py); the study table is in the record's order, the
    # spec's axes' columns after label
    Metric("case", "", (), "the case's index in the study", kind="count", study=Carried(("case",)), message=False),
    Metric("label", "", (), "the case's label (its axes' values)", kind="text", study=Carried(("label",)),
           message=False),
    Metric("contacts", "", (), "the contacts in force, frames joined by '|'", kind="text",
           csv=Carried(("contacts",)), study=Carried(("contacts",))),
    Metric("contact_count", "", (), "how many contacts are in force", kind="count",
           diagnostics=Carried(("contact_count",)), message=False),
    Metric("off_ground", "", (), "contacts off the ground (frames joined by '|')", kind="text",
           study=Carried(("off_ground",)), message=False),
    Metric("lift", "m", (), "highest lift of a contact above the ground", study=Carried(("lift",)), message=False),
    Metric("tilt", "rad", (), "largest tilt of a contact from the ground", study=Carried(("tilt",)), message=False),
    Metric("out_of_limits", "", (), "joints beyond their URDF limits (names joined by '|')", kind="text",
           study=Carried(("out_of_limits",)), message=False),
    # ---- the ellipsoid (core/ellipsoid.py)
    Metric("radii", "m/s^2", (3,), "the ellipsoid's radii, largest first", components=("r1", "r2", "r3"),
           csv=Carried(("r1", "r2", "r3")), study=Carried(("r1", "r2", "r3")),
           topic=Carried(("~/radii",), "output", "x y z", _V3),
           diagnostics=Carried(("radii",), note="text: the three, 2 decimals")),
    Metric("axes", "", (3, 3), "the ellipsoid's unit principal axes (columns, as the radii)", components=_AXES_Q,
           csv=Carried(_AXES_Q, "output", "as a unit quaternion (x y z w) of the rotation whose columns they are"),
           topic=Carried(("~/axes",), "output", "the pose's orientation", _POSE)),
    Metric("axes_world", "", (3, 3), "the ellipsoid's unit principal axes in the world frame, as a matrix (axis i's "
           "world x y z: axis{i}_x/y/z): the study's form of axes", components=_AXES_WORLD,
           study=Carried(_AXES_WORLD, "world", "the matrix, column by column"), message=False),
    Metric("center", "m/s^2", (3,), "cddot_vg: the CoM acceleration at zero torque (gravity and velocity), the "
           "ellipsoid's centre", components=tuple(f"center_{c}" for c in _XYZ),
           csv=Carried(tuple(f"center_{c}" for c in _XYZ), "output"),
           study=Carried(tuple(f"center_{c}" for c in _XYZ), "world"),
           topic=Carried(("~/center",), "output", msgtype=_V3)),
    Metric("com", "m", (3,), "the CoM position", components=tuple(f"com_{c}" for c in _XYZ),
           study=Carried(tuple(f"com_{c}" for c in _XYZ), "world", "base on the ground; com_z: height above the "
                         "lowest contact"),
           topic=Carried(("~/axes",), "output", "the pose's position", _POSE)),
    Metric("horizontal_area", "(m/s^2)^2", (), "area of the ellipsoid's horizontal projection: the balance measure",
           csv=Carried(("horizontal_area",)), study=Carried(("horizontal_area",)),
           topic=Carried(("~/horizontal_area",), msgtype=_F64), diagnostics=Carried(("horizontal_area",))),
    Metric("volume", "(m/s^2)^3", (), "the ellipsoid's volume", csv=Carried(("volume",)),
           study=Carried(("volume",))),
    Metric("base_orientation", "", (), "where the base orientation came from (odometry, imu, contacts, level)",
           kind="text", csv=Carried(("base_orientation",))),
    # ---- the torque-limit set (feasible/zonotope.py)
    Metric("torque_horizontal_area", "(m/s^2)^2", (), "area of the torque-limit set's horizontal projection",
           feasible_set=_T, csv=Carried(("torque_horizontal_area",)), study=Carried(("torque_horizontal_area",)),
           topic=Carried(("~/feasible/horizontal_area",), note=_SHARED_TOPIC, msgtype=_F64),
           diagnostics=Carried(("torque_horizontal_area",))),
    Metric("torque_guaranteed_acceleration", "m/s^2", (), "largest horizontal CoM acceleration the torque-limit "
           "set reaches in every direction (negative: the origin is outside)", feasible_set=_T,
           csv=Carried(("torque_guaranteed_acceleration",)), study=Carried(("torque_guaranteed_acceleration",)),
           topic=Carried(("~/feasible/guaranteed_acceleration",), note=_SHARED_TOPIC, msgtype=_F64),
           diagnostics=Carried(("torque_guaranteed_acceleration",))),
    Metric("torque_level_cut_area", "(m/s^2)^2", (), "area of the torque-limit set at constant CoM height "
           "(cddot_z = 0)", feasible_set=_T, csv=Carried(("torque_level_cut_area",)),
           study=Carried(("torque_level_cut_area",)), diagnostics=Carried(("torque_level_cut_area",))),
    Metric("torque_level_cut_guaranteed_acceleration", "m/s^2", (), "guaranteed horizontal acceleration of the "
           "torque-limit set at constant CoM height", feasible_set=_T,
           csv=Carried(("torque_level_cut_guaranteed_acceleration",)),
           study=Carried(("torque_level_cut_guaranteed_acceleration",)),
           diagnostics=Carried(("torque_level_cut_guaranteed_acceleration",))),
    Metric("s_in", "", (), "the ellipsoid scaled by s_in about cddot_vg fits inside the torque-limit set",
           feasible_set=_T, csv=Carried(("s_in",)), study=Carried(("s_in",)), diagnostics=Carried(("s_in",))),
    Metric("s_out", "", (), "the ellipsoid scaled by s_out contains the torque-limit set (<= 1 for torque_limits)",
           feasible_set=_T, csv=Carried(("s_out",)), study=Carried(("s_out",)), diagnostics=Carried(("s_out",))),
    Metric("torque_volume", "(m/s^2)^3", (), "the torque-limit set's volume", feasible_set=_T,
           study=Carried(("torque_volume",))),
    Metric("torque_horizontal_polygon", "m/s^2", (-1, 2), "the torque-limit set's horizontal projection "
           "(vertices, counter-clockwise, world x y)", feasible_set=_T,
           topic=Carried(("~/feasible/horizontal_polygon",), "output", "around cddot_vg, scaled by marker_scale, in "
                         "the horizontal plane through the CoM; " + _SHARED_TOPIC, _POLYGON)),
    # ---- the friction set (feasible/friction.py)
    Metric("friction_horizontal_area", "(m/s^2)^2", (), "area of the friction set's horizontal projection "
           "(0 when empty)", feasible_set=_F, csv=Carried(("friction_horizontal_area",)),
           study=Carried(("friction_horizontal_area",)),
           topic=Carried(("~/feasible/horizontal_area",), note="at feasible_rate", msgtype=_F64),
           diagnostics=Carried(("friction_horizontal_area",))),
    Metric("friction_guaranteed_acceleration", "m/s^2", (), "guaranteed horizontal acceleration of the friction "
           "set (-inf when empty)", feasible_set=_F, csv=Carried(("friction_guaranteed_acceleration",)),
           study=Carried(("friction_guaranteed_acceleration",)),
           topic=Carried(("~/feasible/guaranteed_acceleration",), note="at feasible_rate", msgtype=_F64),
           diagnostics=Carried(("friction_guaranteed_acceleration",))),
    Metric("friction_level_cut_area", "(m/s^2)^2", (), "area of the friction set at constant CoM height",
           feasible_set=_F, csv=Carried(("friction_level_cut_area",)),
           diagnostics=Carried(("friction_level_cut_area",))),
    Metric("friction_level_cut_guaranteed_acceleration", "m/s^2", (), "guaranteed horizontal acceleration of the "
           "friction set at constant CoM height", feasible_set=_F,
           csv=Carried(("friction_level_cut_guaranteed_acceleration",)),
           diagnostics=Carried(("friction_level_cut_guaranteed_acceleration",))),
    Metric("friction_empty", "", (), "no torque in the box keeps every contact", kind="flag", feasible_set=_F,
           csv=Carried(("friction_empty",), note="0/1"), study=Carried(("friction_empty",)),
           topic=Carried(("~/feasible/friction_empty",), msgtype="std_msgs/msg/Bool"),
           diagnostics=Carried(("friction_empty",))),
    Metric("friction_most_violated", "", (), "the contact an empty friction set cannot keep ('' when not empty)",
           kind="text", feasible_set=_F, csv=Carried(("friction_most_violated",)),
           study=Carried(("friction_most_violated",)), diagnostics=Carried(("friction_most_violated",))),
    Metric("friction_horizontal_polygon", "m/s^2", (-1, 2), "the friction set's horizontal projection (vertices, "
           "counter-clockwise, world x y; none when empty)", feasible_set=_F,
           topic=Carried(("~/feasible/horizontal_polygon",), "output", "as the torque-limit set's", _POLYGON)),
    Metric("friction_lp_count", "", (), "linear programs the friction set's polygon took", kind="count",
           feasible_set=_F, diagnostics=Carried(("friction_lp_count",))),
)

_BY_NAME = {m.name: m for m in RECORD}


def metric(name: str) -> Metric:
    """The record's metric ``name``; :raises KeyError: naming it."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"no metric '{name}' in the record (comanip_ros.core.metrics)") from None


def _belongs(m: Metric, feasible_set) -> bool:
    return m.feasible_set is None or m.feasible_set == FeasibleSet(feasible_set)


def csv_columns(feasible_set=FeasibleSet.NONE) -> tuple[str, ...]:
    """Today's per-sample CSV (and Parquet) columns with ``feasible_set``, in order."""
    return tuple(name for m in RECORD if m.csv is not None and _belongs(m, feasible_set) for name in m.csv.names)


def number_columns(feasible_set=FeasibleSet.NONE) -> tuple[str, ...]:
    """The columns of the per-sample numbers array (``bag/rows.py`` ``SampleRows.numbers``): the CSV's
    numbers and flags, in order (no time, no text)."""
    return _number_columns(FeasibleSet(feasible_set))


@functools.lru_cache(maxsize=None)
def _number_columns(feasible_set: FeasibleSet) -> tuple[str, ...]:
    # (the record does not change: made once per set, the bag tools ask per block)
    return tuple(name for m in RECORD if m.csv is not None and m.kind in ("number", "flag", "count")
                 and _belongs(m, feasible_set) for name in m.csv.names)


def number_index(feasible_set=FeasibleSet.NONE) -> Mapping[str, int]:
    """``{column: its position in the numbers array}`` (what ``12 + j`` is written as today), read-only."""
    return _number_index(FeasibleSet(feasible_set))


@functools.lru_cache(maxsize=None)
def _number_index(feasible_set: FeasibleSet) -> Mapping[str, int]:
    return MappingProxyType({name: j for j, name in enumerate(_number_columns(feasible_set))})


def csv_metrics(feasible_set=FeasibleSet.NONE) -> dict[str, Metric]:
    """``{column: the metric it carries}`` of today's per-sample CSV with ``feasible_set``, in the CSV's order."""
    return {name: m for m in RECORD if m.csv is not None and _belongs(m, feasible_set) for name in m.csv.names}


def study_fields(friction: bool) -> tuple[str, ...]:
    """The study table's fields the record describes (not the spec's axes' columns, which follow
    ``label``), in the record's order: the table's."""
    return tuple(name for m in RECORD if m.study is not None and (m.feasible_set != _F or friction)
                 for name in m.study.names)


def topics(feasible_set=FeasibleSet.NONE) -> tuple[str, ...]:
    """Today's topics (relative to the node, ``~/...``) that carry a metric with ``feasible_set``, each once.
    (The node creates every one at start, whatever the set; the output bag only those of its set.)"""
    found: dict = {}
    for m in RECORD:
        if m.topic is not None and _belongs(m, feasible_set):
            found.update(dict.fromkeys(m.topic.names))
    return tuple(found)


def topic_types() -> dict[str, str]:
    """``{topic: its message type}`` of every topic that carries a metric today.

    :raises ValueError: two metrics give one topic two types (the record would be wrong)."""
    found: dict = {}
    for m in RECORD:
        if m.topic is not None:
            for topic in m.topic.names:
                if found.setdefault(topic, m.topic.msgtype) != m.topic.msgtype:
                    raise ValueError(f"{topic}: two message types in the record ({found[topic]}, {m.topic.msgtype})")
    return found


def diagnostics_keys(feasible_set=FeasibleSet.NONE) -> tuple[str, ...]:
    """Today's keys of the balance status that carry a metric with ``feasible_set``, each once."""
    found: dict = {}
    for m in RECORD:
        if m.diagnostics is not None and _belongs(m, feasible_set):
            found.update(dict.fromkeys(m.diagnostics.names))
    return tuple(found)


def message_fields() -> tuple[str, ...]:
    """The fields of issue 28's stamped message: the metrics it carries, by their record names."""
    return tuple(m.name for m in RECORD if m.message)


def topic_name(m: Metric) -> str:
    """The topic the rule names ``m``'s (the topics keep their names: a ROS interface): a metric of a
    feasible set whose number the other set has too is on ``~/feasible/<its name without the set's
    prefix>`` (``torque_horizontal_area`` and ``friction_horizontal_area``: ``~/feasible/horizontal_area``,
    the set in use's), one only its set has on ``~/feasible/<name>`` (``~/feasible/friction_empty``),
    any other on ``~/<name>``."""
    if m.feasible_set is None or m.feasible_set is FeasibleSet.NONE:
        return f"~/{m.name}"
    stem = m.name.removeprefix(f"{m.feasible_set.value}_")
    others = {f"{s.value}_{stem}" for s in FeasibleSet if s not in (FeasibleSet.NONE, m.feasible_set)}
    return f"~/feasible/{stem}" if others & set(_BY_NAME) else f"~/feasible/{m.name}"


def aliases() -> list[tuple[str, str, tuple, tuple]]:
    """Where an output names a metric otherwise than the record: ``(metric, output, today's names,
    the record's)``. A table's names are compared with :attr:`Metric.columns`, a diagnostics key with
    the name, a topic with :func:`topic_name`'s; a topic whose message carries several metrics (``~/axes``,
    a pose: the axes as its orientation, the CoM as its position) is named for the first of them in the
    record. (Empty since issue 27: every table and the balance status use the record's names.)"""
    named_for: dict = {}
    for m in RECORD:
        if m.topic is not None:
            for topic in m.topic.names:
                named_for.setdefault(topic, m)
    found = []
    for m in RECORD:
        for output in OUTPUTS:
            carried = m.carried(output)
            if carried is None:
                continue
            if output == "topic":
                # each topic the rule's name of the first metric it carries (m itself, but on a pose)
                target = tuple(t if t == topic_name(named_for[t]) else topic_name(m) for t in carried.names)
            else:
                target = m.columns if output in ("csv", "study") else (m.name,)
            if carried.names != target:
                found.append((m.name, output, carried.names, target))
    return found


__all__ = ["Carried", "FeasibleSet", "KINDS", "Metric", "OUTPUTS", "RECORD", "aliases", "csv_columns", "csv_metrics",
           "diagnostics_keys", "message_fields", "metric", "number_columns", "number_index", "study_fields",
           "topic_name", "topic_types", "topics"]
