"""The node's output topics written as a bag (``comanip analyze --write-bag``), the node's bytes."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from ..conversion.encode import CycleEncoder, diagnostic_array_bytes, marker_array_bytes
from ..conversion.messages import MessageTypes
from ..conversion.metrics_message import MSGTYPE as METRICS_MSGTYPE
from ..conversion.metrics_message import metrics_bytes, msg_definition
from ..core.feasible_set import FeasibleSet
from ..exceptions import OutputError
from ..pipeline import BalancePipeline, PipelineConfig
from ..pipeline.cycle_metrics import cycle_metrics
from ..pipeline.outputs import (
    CYCLE_TOPICS,
    DIAGNOSTICS_TOPIC,
    FEASIBLE_TOPICS,
    MARKERS_TOPIC,
    METRICS_TOPIC,
    Due,
    OutputSchedule,
    output_topics,
)

#: The node whose topics the bag holds (``/comanip/radii`` ...).
NODE = "comanip"


class OutputBag:
    """The node's output topics (``pipeline/outputs.py``, those of the config's ``feasible_set``),
    written as a bag (mcap) that Foxglove or ``ros2 bag play`` shows: the same bytes the node publishes
    (``conversion/encode.py``), markers and diagnostics on the node's schedule (:class:`OutputSchedule`)."""

    def __init__(self, path: Path, store, types: MessageTypes, config: PipelineConfig):
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if self.path.exists():
            raise OutputError(f"output bag '{self.path}' exists already")
        self.store, self.types, self.config = store, types, config
        if METRICS_MSGTYPE not in store.types:  # the package's own message, with its definition in the bag
            from rosbags.typesys import get_types_from_msg

            store.register(get_types_from_msg(msg_definition(), METRICS_MSGTYPE))
        try:
            self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            self.writer.open()
        except Exception as exc:  # noqa: BLE001 - rosbags' WriterError, OSError ...
            raise OutputError(f"cannot create the output bag '{self.path}': {' '.join(str(exc).split())}") from exc
        connections = {t.name: self.writer.add_connection(t.resolved(NODE), t.msgtype, typestore=store)
                       for t in output_topics(config.feasible_set)}
        self._cycle = tuple(connections[t.name] for t in CYCLE_TOPICS)
        self._feasible = tuple(connections[t.name] for t in FEASIBLE_TOPICS[FeasibleSet(config.feasible_set)])
        self._markers, self._diagnostics = connections[MARKERS_TOPIC.name], connections[DIAGNOSTICS_TOPIC.name]
        self._metrics = connections[METRICS_TOPIC.name]
        self._encoder = CycleEncoder("")
        self.schedule = OutputSchedule(config)
        self._t0: Optional[float] = None  # the last diagnostics' time (s; None: none written yet)

    def _write_all(self, connections: tuple, data: tuple, t: int) -> None:
        write = self.writer.write
        for connection, raw in zip(connections, data):
            write(connection, t, raw)

    def write_cycle(self, pipeline: BalancePipeline, result, now: float, friction=None) -> None:
        """The cycle's outputs (``friction``: its friction set's numbers, when it got one)."""
        t = int(round(now * 1e9)) + 1
        encoder = self._encoder
        if encoder.frame_id != pipeline.frame_id:  # the first cycle, or a new model (a new root link)
            encoder = self._encoder = CycleEncoder(pipeline.frame_id)
        scale = self.config.marker_scale
        self._write_all(self._cycle, encoder.cycle(result), t)
        latest = friction if friction is not None else pipeline.fresh_friction(now)
        self.writer.write(self._metrics, t, metrics_bytes(cycle_metrics(result, pipeline.config, pipeline.frame_id,
                                                                         friction=latest)))
        kind = self.config.feasible_set
        if kind == FeasibleSet.TORQUE:
            self._write_all(self._feasible, encoder.feasible(result, scale), t)
        elif kind == FeasibleSet.FRICTION and friction is not None:
            self._write_all(self._feasible, encoder.friction(friction, scale), t)
        if self.schedule.due(Due.MARKERS, now):
            markers = pipeline.marker_set(now)
            if markers is not None:
                self.writer.write(self._markers, t, marker_array_bytes(markers))
        if self.schedule.due(Due.DIAGNOSTICS, now):
            if self._t0 is not None:
                self.writer.write(self._diagnostics, t, diagnostic_array_bytes(pipeline.diagnostics(now)))
            else:
                pipeline.window.reset(now)
            self._t0 = now

    def close(self, partial_note: str = "") -> Path:
        """Close the bag; its metadata's ``custom_data`` says whether the analysed bag was read whole
        (``comanip.partial``: ``"false"``, or ``"true"`` and ``comanip.partial_note`` the counts read and
        expected), so that a partial result is never taken for the whole bag's."""
        self.writer.set_custom_data("comanip.partial", "true" if partial_note else "false")
        if partial_note:
            self.writer.set_custom_data("comanip.partial_note", partial_note)
        self.writer.close()
        return self.path


__all__ = ["OutputBag"]
