"""A block of prepared samples evaluated through the pipeline, back to back, and their numbers.

:func:`evaluate_block` runs :meth:`BalancePipeline.finish` on each prepared sample of a block (their
working set stays in the cache), here or in a worker process (workers.py); :class:`BlockNumbers`
takes the CSV numbers (columns.py) from each result as it comes and puts them in the output frame
together, the numbers of the block's rows (rows.py).
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..conversion.outputs import output_frames
from ..pipeline import BalancePipeline
from ..pipeline.friction import friction_numbers
from ..pipeline.pipeline import PreparedState
from .columns import FEASIBLE_NUMBERS, FRICTION_NUMBERS


class BlockNumbers:
    """The CSV numbers of ``n`` evaluations, taken from each result as it comes (so that its
    arrays are freed at once) and put in the output frame together (:func:`output_frames`)."""

    def __init__(self, n: int, feasible: bool = False, friction: Optional[list] = None):
        self.radii, self.centers = np.zeros((n, 3)), np.zeros((n, 3))
        self.axes, self.rotations = np.zeros((n, 3, 3)), np.zeros((n, 3, 3))
        self.area, self.volume = np.zeros(n), np.zeros(n)
        self.feasible = np.zeros((n, len(FEASIBLE_NUMBERS))) if feasible else None
        self.wants_friction = friction  # per row, or None
        self.friction = np.full((n, len(FRICTION_NUMBERS)), math.nan) if friction is not None else None
        self.violated: dict = {}
        self.last_friction = None  # the FrictionNumbers of the last row that got one
        self.failed = np.zeros(n, dtype=bool)

    def put(self, k: int, result) -> None:
        """Row ``k``: a CycleResult, or None (failed: a NaN row)."""
        if result is None:
            self.failed[k] = True
            return
        e = result.ellipsoid
        self.radii[k], self.axes[k], self.centers[k], self.rotations[k] = e.radii, e.axes, e.center, result.rotation
        self.area[k], self.volume[k] = e.horizontal_area, e.volume
        if self.feasible is not None:
            z = e.feasible
            h, cut = z.horizontal, z.level_cut
            self.feasible[k] = (h.area, h.guaranteed_acceleration, cut.area, cut.guaranteed_acceleration, z.s_in,
                                z.s_out)
        if self.wants_friction is not None and self.wants_friction[k]:
            f = self.last_friction = friction_numbers(e.friction)
            self.friction[k] = (f.area, f.guaranteed_acceleration, f.level_cut_area,
                                f.level_cut_guaranteed_acceleration, float(f.empty))
            if f.empty:
                self.violated[k] = f.most_violated

    def array(self) -> np.ndarray:
        """(n, 12 to 18): r1 r2 r3, axes quaternion, centre (output frame), area, volume, then
        :data:`FEASIBLE_NUMBERS` or :data:`FRICTION_NUMBERS` when asked for."""
        columns = (output_frames(self.radii, self.axes, self.centers, self.rotations), self.area, self.volume)
        if self.feasible is not None:
            columns += (self.feasible,)
        if self.friction is not None:
            columns += (self.friction,)
        numbers = np.column_stack(columns)
        numbers[self.failed] = math.nan
        return numbers


def evaluate_block(pipeline: BalancePipeline, q: np.ndarray, v: np.ndarray, contacts: list, bases: list,
                   stamps: list, nows: list, friction: Optional[list] = None) -> tuple[np.ndarray, dict, dict]:
    """Evaluate a block of prepared samples, back to back; (numbers, failures by position, empty
    friction sets' most violated contacts by position). ``friction``: which samples get the friction set."""
    finish = pipeline.finish
    numbers, failures = BlockNumbers(len(nows), pipeline.config.feasible_set == "torque", friction), {}
    for k, (contact_set, base, stamp, now) in enumerate(zip(contacts, bases, stamps, nows)):
        result = finish(PreparedState(q[k], v[k], contact_set, base), stamp, now, False)
        if result is None:
            failures[k] = pipeline.last_reason
        numbers.put(k, result)
    return numbers.array(), failures, numbers.violated


__all__ = ["BlockNumbers", "evaluate_block"]
