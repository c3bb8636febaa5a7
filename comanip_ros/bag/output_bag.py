"""The node's output topics written as a bag (``comanip analyze --write-bag``)."""

from __future__ import annotations

from pathlib import Path

from ..conversion.messages import MessageTypes
from ..exceptions import OutputError
from ..pipeline import BalancePipeline, PipelineConfig

#: The torque-limit set's topics (``feasible_set: torque``), as the node publishes them.
FEASIBLE_TOPICS = ("/comanip/feasible/horizontal_area", "/comanip/feasible/guaranteed_acceleration",
                   "/comanip/feasible/horizontal_polygon")
FEASIBLE_TYPES = ("std_msgs/msg/Float64", "std_msgs/msg/Float64", "geometry_msgs/msg/PolygonStamped")
FRICTION_EMPTY_TOPIC = "/comanip/feasible/friction_empty"


class OutputBag:
    """The node's output topics, written as a bag (mcap) that Foxglove or ``ros2 bag play`` shows."""

    def __init__(self, path: Path, store, types: MessageTypes, config: PipelineConfig):
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if self.path.exists():
            raise OutputError(f"output bag '{self.path}' exists already")
        self.store, self.types, self.config = store, types, config
        try:
            self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            self.writer.open()
        except Exception as exc:  # noqa: BLE001 - rosbags' WriterError, OSError ...
            raise OutputError(f"cannot create the output bag '{self.path}': {' '.join(str(exc).split())}") from exc
        topics = {"/comanip/radii": "geometry_msgs/msg/Vector3Stamped", "/comanip/axes": "geometry_msgs/msg/PoseStamped",
                  "/comanip/center": "geometry_msgs/msg/Vector3Stamped",
                  "/comanip/horizontal_area": "std_msgs/msg/Float64",
                  "/comanip/markers": "visualization_msgs/msg/MarkerArray",
                  "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}
        if config.feasible_set in ("torque", "friction"):
            topics.update({topic: msgtype for topic, msgtype in zip(FEASIBLE_TOPICS, FEASIBLE_TYPES)})
        if config.feasible_set == "friction":
            topics[FRICTION_EMPTY_TOPIC] = "std_msgs/msg/Bool"
        self.connections = {t: self.writer.add_connection(t, m, typestore=store) for t, m in topics.items()}
        self._next_markers = self._next_diagnostics = 0.0
        self._t0 = None

    def _write(self, topic: str, msg, now: float) -> None:
        self.writer.write(self.connections[topic], int(round(now * 1e9)) + 1,
                          self.store.serialize_cdr(msg, msg.__msgtype__))

    def write_cycle(self, pipeline: BalancePipeline, result, now: float, friction=None) -> None:
        """The cycle's outputs (``friction``: its friction set's numbers, when it got one)."""
        for topic, msg in (("/comanip/radii", result.radii), ("/comanip/axes", result.axes),
                           ("/comanip/center", result.center), ("/comanip/horizontal_area", result.horizontal_area)):
            self._write(topic, msg, now)
        if result.feasible is not None and FEASIBLE_TOPICS[0] in self.connections:
            for topic, msg in zip(FEASIBLE_TOPICS, result.feasible):
                self._write(topic, msg, now)
        if friction is not None and FRICTION_EMPTY_TOPIC in self.connections:
            for topic, msg in zip(FEASIBLE_TOPICS + (FRICTION_EMPTY_TOPIC,), pipeline.friction_messages(friction)):
                self._write(topic, msg, now)
        if now >= self._next_markers:
            markers = pipeline.markers(now)
            if markers is not None:
                self._write("/comanip/markers", markers, now)
            self._next_markers = now + 1.0 / self.config.marker_rate
        if now >= self._next_diagnostics:
            if self._t0 is not None:
                self._write("/diagnostics", pipeline.diagnostics(now), now)
            else:
                pipeline.window.reset(now)
            self._t0 = now
            self._next_diagnostics = now + 1.0 / self.config.diagnostics_rate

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
