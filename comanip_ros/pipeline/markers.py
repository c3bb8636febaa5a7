"""Which visualization markers to send, and when: the last result's, or their withdrawal.

:class:`MarkerSchedule` turns the last evaluation (and the latest friction set) into a
:class:`~comanip_ros.conversion.outputs.MarkerSet` at the node's ``marker_rate``: the ellipsoid's
markers, the selected feasible set's (its mesh, thousands of triangles for a humanoid, only every
:data:`MESH_PERIOD`), DELETEs once when the result is missing or older than ``joint_timeout``, and
the feasible set's DELETEs once when ``feasible_set`` is switched off at run time. It remembers
only what it has shown.
"""

from __future__ import annotations

import math
from typing import Optional

from ..conversion.messages import MessageTypes, seconds_to_stamp
from ..conversion.outputs import (
    FEASIBLE_NAMESPACES,
    MARKER_NAMESPACES,
    MarkerSet,
    delete_markers,
    ellipsoid_markers,
    feasible_markers,
    friction_markers,
)
from ..core.feasible_set import FeasibleSet
from .config import PipelineConfig
from .evaluation import CycleResult, output_stamp

#: s between two sendings of a feasible set's mesh marker (TRIANGLE_LIST, thousands of points for a
#: humanoid), which lasts three of them; the other markers go at marker_rate.
MESH_PERIOD = 0.5


class MarkerSchedule:
    """What the markers last showed, and the markers due now."""

    def __init__(self) -> None:
        self.shown = False  # the ellipsoid's markers are shown (DELETEs due once the result is gone)
        self.feasible_shown = False  # a feasible set's markers are shown
        self.mesh_sent = -math.inf  # when the feasible set's mesh was last sent (s)

    def withdraw(self) -> None:
        """The result they show is gone (time went back): the next :meth:`marker_set` withdraws them."""
        self.shown = True

    def marker_set(self, last: Optional[CycleResult], friction, config: PipelineConfig, types: MessageTypes,
                   frame_id: str, now: float) -> Optional[MarkerSet]:
        """The markers of ``last`` (and of the fresh ``friction`` set, feasible_set friction), in ``frame_id``
        with ``last``'s stamp; DELETEs when ``last`` is missing or older than ``joint_timeout`` (once);
        None when there is nothing to send."""
        if last is not None and 0.0 <= now - last.now <= config.joint_timeout:
            self.shown = True
            lifetime = max(3.0 / config.marker_rate, 0.5)
            scale = config.marker_scale
            specs = ellipsoid_markers(last.ellipsoid, last.rotation, last.com, scale, lifetime)
            mesh = None  # the sets' meshes: less often than the rest
            if config.feasible_set != FeasibleSet.NONE and not 0.0 <= now - self.mesh_sent < MESH_PERIOD:
                mesh, self.mesh_sent = max(3.0 * MESH_PERIOD, lifetime), now
            if config.feasible_set == FeasibleSet.TORQUE:
                specs += feasible_markers(last.ellipsoid.feasible, last.rotation, last.com, scale, lifetime, mesh)
                self.feasible_shown = True
            elif config.feasible_set == FeasibleSet.FRICTION and friction is not None:
                specs += friction_markers(friction, scale, lifetime, mesh)
                self.feasible_shown = True
            elif self.feasible_shown:  # switched off at run time: withdraw them
                self.feasible_shown = False
                specs += delete_markers(FEASIBLE_NAMESPACES)
            return MarkerSet(specs, output_stamp(types, last.stamp), frame_id)
        if self.shown:
            self.shown = False
            namespaces = MARKER_NAMESPACES + (FEASIBLE_NAMESPACES if self.feasible_shown else ())
            self.feasible_shown = False
            return MarkerSet(delete_markers(namespaces), seconds_to_stamp(types, now), frame_id)
        return None


__all__ = ["MESH_PERIOD", "MarkerSchedule"]
