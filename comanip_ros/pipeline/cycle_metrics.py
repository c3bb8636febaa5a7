"""One cycle's stamped metrics (``comanip_ros/msg/BalanceMetrics``): the fields of a :class:`CycleResult`.

:func:`cycle_metrics` gathers, for one evaluation, what the stamped message carries: the record's
numbers in the output frame (:func:`~comanip_ros.conversion.values.cycle_values`), the balance level the
``balance`` diagnostic status gives (:func:`~.diagnostics.cycle_level`), the feasible set evaluated and
its numbers, and the friction set (feasible_set friction) with the stamp of the cycle it was computed
for. The node's ``~/metrics``, the output bag and the evaluate service's answer all take it; the bytes
and message objects are :mod:`comanip_ros.conversion.metrics_message`'s.
"""

from __future__ import annotations

from typing import Optional

from ..conversion.metrics_message import MetricsFields, metrics_fields
from ..conversion.values import cycle_values
from ..core.feasible_set import FeasibleSet
from .config import PipelineConfig
from .diagnostics import cycle_level
from .evaluation import CycleResult
from .friction import FrictionNumbers

#: The numbers the message carries that :func:`cycle_values` gives only when asked.
_EXTRA = ("torque_volume",)


def cycle_metrics(result: CycleResult, config: PipelineConfig, frame_id: str, feasible_set=None,
                  friction: Optional[FrictionNumbers] = None, stamp=None) -> MetricsFields:
    """The stamped message's fields of ``result`` (stamped with ``stamp``, default the joint state's).

    :param config: the parameters in force (the thresholds of the level; ``feasible_set`` by default).
    :param feasible_set: the set evaluated (None: ``config``'s).
    :param friction: the latest friction set's numbers (with feasible_set friction; None: none yet).
    """
    kind = config.feasible_set if feasible_set is None else FeasibleSet(feasible_set)
    friction = friction if kind == FeasibleSet.FRICTION else None
    e = result.ellipsoid
    _, axes, center = result.output  # (the cycle's numbers in the output frame, computed once)
    values = cycle_values(e, kind, friction=friction, frame="output", rotation=result.rotation,
                          contacts=result.contacts, extra=_EXTRA if kind == FeasibleSet.TORQUE else (),
                          output=(axes, center))
    polygon = e.feasible.horizontal.vertices if kind == FeasibleSet.TORQUE else None
    return metrics_fields(values, stamp=result.stamp if stamp is None else stamp, frame_id=frame_id,
                          com=result.com.tolist(), base_orientation=result.base.source,
                          level=cycle_level(config, values, kind), feasible_set=kind, torque_polygon=polygon,
                          friction=friction)


__all__ = ["cycle_metrics"]
