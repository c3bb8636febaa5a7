"""One extraction: the numbers of one evaluation, keyed by the record of results' names (core/metrics.py).

:func:`cycle_values` takes an evaluation's ellipsoid (and, asked for, its torque-limit set and a friction
set's numbers) and returns ``{metric name: value}``: the bag tools' rows (bag/evaluation.py), a study's
rows (study/evaluate.py) and the node's balance status (pipeline/diagnostics.py) read the numbers there,
none out of a result itself. ROS-free.

Frames (the record's ``frame``): ``frame="world"`` gives the vectors as the core has them (``center``,
``com`` and ``axes_world``, the axes' matrix, world frame); ``frame="output"`` gives them in the output
frame of ``rotation`` (world from output): ``center`` rotated and ``axes`` as the unit quaternion
``(x, y, z, w)`` of the rotation whose columns they are. Scalars are the same in both: the horizontal
plane is the world's. Units are the record's: accelerations m/s^2, areas (m/s^2)^2, volumes (m/s^2)^3,
positions m.
"""

from __future__ import annotations

import math
from typing import Collection, Optional

import numpy as np

from ..core import metrics
from ..core.feasible_set import FeasibleSet
from ..feasible.evaluation import Evaluation, row_torque_set
from .outputs import rotation_to_quaternion

#: The frames :func:`cycle_values` gives vectors in.
FRAMES = ("world", "output")
#: The numbers that cost more than reading (``torque_volume``: the torque-limit set's hull; a friction
#: set's level cut: its LPs, when given the set itself): given only when asked for by name.
_LEVEL_CUT = frozenset(("friction_level_cut_area", "friction_level_cut_guaranteed_acceleration"))
ON_REQUEST = frozenset(("torque_volume",)) | _LEVEL_CUT


def cycle_values(ellipsoid: Evaluation, feasible_set=FeasibleSet.NONE, *, friction=None, frame: str = "world",
                 rotation: Optional[np.ndarray] = None, contacts: Optional[tuple] = None,
                 extra: Collection[str] = (), output: Optional[tuple] = None) -> dict:
    """The record's metrics of one evaluation, by name.

    :param ellipsoid: the evaluation (:class:`~comanip_ros.feasible.evaluation.Evaluation`, world frame).
    :param feasible_set: with ``torque``, the torque-limit set's numbers (``ellipsoid.feasible``).
    :param friction: a friction set's numbers (``pipeline.friction.FrictionNumbers``) or the set itself
        (:func:`friction_values`) to give, or None.
    :param frame: ``world`` or ``output`` (then ``rotation``, world from output, 3 x 3, is needed).
    :param contacts: the contacts in force (frame names, or objects with ``.frame``): ``contacts`` and
        ``contact_count``.
    :param extra: names of :data:`ON_REQUEST` to compute too.
    :param output: with ``frame="output"``, the axes' quaternion and the centre in that frame when the caller
        has them already (a cycle's :attr:`~comanip_ros.pipeline.evaluation.CycleResult.output` gives
        :func:`~.outputs.output_frame`'s: the same numbers, computed once for all the cycle's outputs).
    :raises ValueError: an unknown frame, or ``output`` without a rotation.
    """
    e = ellipsoid
    values: dict = {"radii": e.radii, "horizontal_area": float(e.horizontal_area), "volume": float(e.volume)}
    if frame == "world":
        values.update(axes_world=e.axes, center=e.center, com=e.com)
    elif frame == "output":
        if rotation is None:
            raise ValueError("cycle_values: frame 'output' needs the rotation (world from output)")
        if output is not None:
            values["axes"], values["center"] = output
        else:
            Rt = np.asarray(rotation, dtype=float).T
            values.update(axes=rotation_to_quaternion(Rt @ e.axes), center=Rt @ e.center)
    else:
        raise ValueError(f"cycle_values: frame '{frame}' is none of {', '.join(FRAMES)}")
    if contacts is not None:
        frames = [c if isinstance(c, str) else c.frame for c in contacts]
        values.update(contacts="|".join(frames), contact_count=len(frames))
    if feasible_set == FeasibleSet.TORQUE:  # (a str enum: its text too; no FeasibleSet() per call)
        values.update(torque_values(e.feasible, extra))
    if friction is not None:
        values.update(friction_values(friction, extra))
    return values


def torque_values(z, extra: Collection[str] = ()) -> dict:
    """The torque-limit set's numbers by the record's names, of its zonotope ``z``
    (:class:`~comanip_ros.feasible.zonotope.TorqueZonotope`); ``torque_volume`` only when ``extra`` names it."""
    h, cut = z.horizontal, z.level_cut
    values = {"torque_horizontal_area": float(h.area),
              "torque_guaranteed_acceleration": float(h.guaranteed_acceleration),
              "torque_level_cut_area": float(cut.area),
              "torque_level_cut_guaranteed_acceleration": float(cut.guaranteed_acceleration),
              "s_in": float(z.s_in), "s_out": float(z.s_out)}
    if "torque_volume" in extra:
        values["torque_volume"] = float(z.volume)
    return values


#: The torque-limit set's numbers of :func:`torque_values` (those not on request), by the record.
_TORQUE_NUMBERS = metrics.number_columns(FeasibleSet.TORQUE)[len(metrics.number_columns(FeasibleSet.NONE)):]

#: The record's metrics a :class:`~comanip_ros.core.batch.BatchResult` holds, world frame: the metric's name
#: and the result's array.
BLOCK_METRICS = {"radii": "radii", "axes_world": "axes", "center": "center", "com": "com",
                 "horizontal_area": "horizontal_area", "volume": "volume"}


def block_values(batch, feasible_set=FeasibleSet.NONE, tau_max: Optional[np.ndarray] = None) -> dict:
    """:func:`cycle_values` of a block's evaluations (``frame="world"``), each metric an array over the rows:
    the ellipsoid's from the :class:`~comanip_ros.core.batch.BatchResult` ``batch``; with ``torque`` the
    torque-limit set's (``tau_max``: the actuated DoF's limits, N m) of each valid row's zonotope (NaN in the
    others)."""
    values = {name: getattr(batch, field) for name, field in BLOCK_METRICS.items()}
    if feasible_set == FeasibleSet.TORQUE:
        if tau_max is None:
            raise ValueError("block_values: the torque-limit set needs tau_max")
        arrays = {name: np.full(len(batch), math.nan) for name in _TORQUE_NUMBERS}
        for i in np.flatnonzero(batch.valid).tolist():
            for name, value in torque_values(row_torque_set(batch, i, tau_max)).items():
                arrays[name][i] = value
        values.update(arrays)
    return values


def friction_values(f, extra: Collection[str] = ()) -> dict:
    """A friction set's numbers by the record's names: ``f`` is the numbers read of one
    (``pipeline.friction.FrictionNumbers``), or a :class:`~comanip_ros.feasible.friction.FrictionSet`
    itself, read here: its projection (and its level cut only when ``extra`` names one of
    :data:`ON_REQUEST`'s level-cut numbers: more LPs). An empty set: area 0, guaranteed -inf."""
    if not hasattr(f, "horizontal"):  # FrictionNumbers
        return {"friction_horizontal_area": f.area, "friction_guaranteed_acceleration": f.guaranteed_acceleration,
                "friction_level_cut_area": f.level_cut_area,
                "friction_level_cut_guaranteed_acceleration": f.level_cut_guaranteed_acceleration,
                "friction_empty": bool(f.empty), "friction_most_violated": f.most_violated or "",
                "friction_lp_count": f.lp_count}
    empty = bool(f.empty)  # its first LP
    values = {"friction_empty": empty, "friction_most_violated": (f.most_violated or "") if empty else ""}
    polygons = [("friction_horizontal_area", "friction_guaranteed_acceleration", f.horizontal)]
    if _LEVEL_CUT & set(extra):
        polygons.append(("friction_level_cut_area", "friction_level_cut_guaranteed_acceleration", f.level_cut))
    for area, guaranteed, polygon in polygons:
        values[area] = 0.0 if empty else float(polygon.area)
        values[guaranteed] = -math.inf if empty else float(polygon.guaranteed_acceleration)
    values["friction_lp_count"] = f.lp_count
    return values


__all__ = ["BLOCK_METRICS", "FRAMES", "ON_REQUEST", "block_values", "cycle_values", "friction_values", "torque_values"]
