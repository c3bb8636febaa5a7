"""The output topics, their message types and when each is due: one table for the node and the output bag.

The topics that carry the record's numbers come from the record (``comanip_ros.core.metrics``: each
metric's ``topic`` names its topic and message type), in the order the encoder writes their
messages (``conversion.encode``: :data:`~comanip_ros.conversion.encode.CYCLE_METRICS` and the
feasible sets'); beside them ``~/metrics``, the stamped message of every metric of one cycle
(``comanip_ros/msg/BalanceMetrics``, :mod:`.cycle_metrics`), and the two that carry no number of the
record, ``~/markers`` and ``/diagnostics``. Each :class:`OutputTopic` says for which ``feasible_set`` it
exists and when it is due (:class:`Due`); :func:`output_topics` gives those of a set, and
:class:`OutputSchedule` when the markers and the diagnostics are due. ``ros/node.py`` creates its
publishers from this table (the ``~/feasible/*`` ones made and destroyed when ``feasible_set`` changes) and
``bag/output_bag.py`` its connections; both write the encoder's bytes.

Topic names are relative to the node (``~/radii``) or absolute (``/diagnostics``);
:meth:`OutputTopic.resolved` gives a node's full name (the output bag writes the node ``comanip``'s).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from ..conversion.encode import CYCLE_METRICS, FRICTION_METRICS, TORQUE_METRICS
from ..conversion.metrics_message import MSGTYPE as METRICS_MSGTYPE
from ..core.feasible_set import FeasibleSet
from ..core.metrics import metric
from .config import PipelineConfig


class Due(enum.Enum):
    """When a topic's message is due."""

    CYCLE = "every evaluation"
    #: the torque-limit set: every evaluation; the friction set: when one is computed (at most at
    #: ``feasible_rate``: the pipeline's ``friction_due``, the bag tools' ``feasible_every``)
    FEASIBLE = "with its feasible set"
    MARKERS = "at marker_rate"
    DIAGNOSTICS = "at diagnostics_rate"


@dataclass(frozen=True)
class OutputTopic:
    """One output topic: ``name`` (``~/...`` relative to the node), its ``msgtype``, when it is
    :attr:`due` and the ``feasible_sets`` it exists for."""

    name: str
    msgtype: str
    due: Due
    feasible_sets: frozenset

    def resolved(self, node: str = "comanip") -> str:
        """The full name for the node ``node`` (no namespace): ``~/radii`` -> ``/comanip/radii``."""
        return f"/{node}/{self.name[2:]}" if self.name.startswith("~/") else self.name


_EVERY_SET = frozenset(FeasibleSet)


def _of_metrics(names: tuple, due: Due, sets: frozenset) -> tuple[OutputTopic, ...]:
    """The topics of the record's metrics ``names`` (each metric's first topic name and its type)."""
    topics = []
    for name in names:
        carried = metric(name).topic
        if carried is None:
            raise ValueError(f"metric '{name}' has no topic in the record")
        topics.append(OutputTopic(carried.names[0], carried.msgtype, due, sets))
    return tuple(topics)


#: The per-evaluation topics, in the order of ``CycleEncoder.cycle``'s messages.
CYCLE_TOPICS = _of_metrics(CYCLE_METRICS, Due.CYCLE, _EVERY_SET)
#: The feasible set's topics, in the order of ``CycleEncoder.feasible`` / ``.friction``'s messages.
FEASIBLE_TOPICS = {
    FeasibleSet.NONE: (),
    FeasibleSet.TORQUE: _of_metrics(TORQUE_METRICS, Due.FEASIBLE, frozenset({FeasibleSet.TORQUE})),
    FeasibleSet.FRICTION: _of_metrics(FRICTION_METRICS, Due.FEASIBLE, frozenset({FeasibleSet.FRICTION})),
}
#: Every metric of one cycle, stamped (needs the package's generated interfaces under ROS).
METRICS_TOPIC = OutputTopic("~/metrics", METRICS_MSGTYPE, Due.CYCLE, _EVERY_SET)
MARKERS_TOPIC = OutputTopic("~/markers", "visualization_msgs/msg/MarkerArray", Due.MARKERS, _EVERY_SET)
DIAGNOSTICS_TOPIC = OutputTopic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", Due.DIAGNOSTICS, _EVERY_SET)


def _merged() -> tuple[OutputTopic, ...]:
    found: dict = {}
    for topic in CYCLE_TOPICS + FEASIBLE_TOPICS[FeasibleSet.TORQUE] + FEASIBLE_TOPICS[FeasibleSet.FRICTION] + \
            (METRICS_TOPIC, MARKERS_TOPIC, DIAGNOSTICS_TOPIC):
        seen = found.get(topic.name)
        if seen is not None and seen.msgtype != topic.msgtype:
            raise ValueError(f"{topic.name}: two message types ({seen.msgtype}, {topic.msgtype})")
        found[topic.name] = topic if seen is None else \
            OutputTopic(topic.name, topic.msgtype, topic.due, seen.feasible_sets | topic.feasible_sets)
    return tuple(found.values())


#: Every output topic once (a topic the two sets share, ``~/feasible/horizontal_area``, once, for both).
OUTPUT_TOPICS: tuple[OutputTopic, ...] = _merged()


def output_topics(feasible_set) -> tuple[OutputTopic, ...]:
    """The topics that exist with ``feasible_set`` (a :class:`FeasibleSet` or its text), in
    :data:`OUTPUT_TOPICS`' order."""
    kind = FeasibleSet(feasible_set)
    return tuple(t for t in OUTPUT_TOPICS if kind in t.feasible_sets)


def period(due: Due, config: PipelineConfig) -> float:
    """s between two messages of a topic due at a rate (markers, diagnostics, the friction set)."""
    if due is Due.MARKERS:
        return 1.0 / config.marker_rate
    if due is Due.DIAGNOSTICS:
        return 1.0 / config.diagnostics_rate
    if due is Due.FEASIBLE and config.feasible_set == FeasibleSet.FRICTION:
        return 1.0 / config.feasible_rate
    raise ValueError(f"{due}: due with the evaluations, at no rate of its own")


class OutputSchedule:
    """When the markers and the diagnostics are due, by a time ``now`` (s) that the caller gives (the
    output bag's log time): the first call is due, then every :func:`period` of the config in force."""

    def __init__(self, config: PipelineConfig):
        self.config = config
        self._next = {Due.MARKERS: 0.0, Due.DIAGNOSTICS: 0.0}

    def due(self, kind: Due, now: float) -> bool:
        """Whether ``kind``'s message is due at ``now``; when it is, the next is one period later."""
        if now < self._next[kind]:
            return False
        self._next[kind] = now + period(kind, self.config)
        return True


__all__ = ["CYCLE_TOPICS", "DIAGNOSTICS_TOPIC", "FEASIBLE_TOPICS", "MARKERS_TOPIC", "METRICS_TOPIC", "OUTPUT_TOPICS",
           "Due", "OutputSchedule", "OutputTopic", "output_topics", "period"]
