"""A block of prepared samples evaluated through the pipeline, back to back, and their numbers.

:func:`evaluate_block` runs :meth:`BalancePipeline.finish` on each prepared sample of a block (their
working set stays in the cache), here or in a worker process (workers.py); :class:`BlockNumbers`
takes each result's numbers as it comes (:func:`~comanip_ros.conversion.values.cycle_values`, by the
record's names) and puts them at the record's positions (columns.py ``number_index``), the vectors in
the output frame together (:func:`output_frames`), the numbers of the block's rows (rows.py).
"""

from __future__ import annotations

import math
from typing import Optional, Union

import numpy as np

from ..conversion.outputs import output_frames
from ..conversion.values import block_values, cycle_values
from ..core.feasible_set import FeasibleSet
from ..core.metrics import metric
from ..pipeline import BalancePipeline
from ..pipeline.block import PreparedBlock, evaluate_prepared_block
from ..pipeline.friction import FrictionNumbers, friction_numbers
from ..pipeline.pipeline import PreparedState
from .columns import ELLIPSOID_NUMBERS, number_index, set_numbers

#: The vectors' columns, given by output_frames together (r1 r2 r3, the axes' quaternion, the centre):
#: the record's radii, axes and center, first in the numbers array.
_VECTORS = ("radii", "axes", "center")


class BlockNumbers:
    """The numbers of ``n`` evaluations, taken from each result as it comes (so that its arrays are
    freed at once) by the record's names, put at the record's positions; the vectors are kept in the
    world frame and put in the output frame together (:func:`output_frames`: one rotation of the
    block, not one per row)."""

    def __init__(self, n: int, feasible_set: Union[FeasibleSet, str] = FeasibleSet.NONE,
                 friction: Optional[list] = None):
        self.feasible_set = FeasibleSet(feasible_set)
        index = number_index(self.feasible_set)
        self.radii, self.centers = np.zeros((n, 3)), np.zeros((n, 3))
        self.axes, self.rotations = np.zeros((n, 3, 3)), np.zeros((n, 3, 3))
        self.numbers = np.full((n, len(index)), math.nan)
        # the scalars' (name, position): the ellipsoid's after its vectors, then the set's
        width = sum(len(metric(name).columns) for name in _VECTORS)
        assert ELLIPSOID_NUMBERS[:width] == tuple(c for name in _VECTORS for c in metric(name).columns)
        self._width = width
        self._scalars = [(name, index[name]) for name in ELLIPSOID_NUMBERS[width:]]
        self._set = [(name, index[name]) for name in set_numbers(self.feasible_set)]
        self.wants_friction = friction  # per row, or None
        self.violated: dict = {}
        self.last_friction: Optional[FrictionNumbers] = None  # of the last row that got one
        self.failed = np.zeros(n, dtype=bool)

    def put(self, k: int, result) -> None:
        """Row ``k``: a CycleResult, or None (failed: a NaN row)."""
        if result is None:
            self.failed[k] = True
            return
        friction = None
        if self.wants_friction is not None and self.wants_friction[k]:
            friction = self.last_friction = friction_numbers(result.ellipsoid.friction)
        values = cycle_values(result.ellipsoid, self.feasible_set, friction=friction)
        self.radii[k], self.axes[k], self.centers[k] = values["radii"], values["axes_world"], values["center"]
        self.rotations[k] = result.rotation
        row = self.numbers[k]
        for name, j in self._scalars:
            row[j] = values[name]
        if friction is not None or self.feasible_set is FeasibleSet.TORQUE:
            for name, j in self._set:
                row[j] = values[name]
            if friction is not None and friction.empty:
                self.violated[k] = values["friction_most_violated"]

    def put_block(self, rows: list, block: PreparedBlock, tau_max: Optional[np.ndarray] = None) -> None:
        """Rows ``rows`` from a block's evaluations (:func:`~comanip_ros.pipeline.block.evaluate_prepared_block`),
        its k-th row at ``rows[k]``: the numbers by the record's names (:func:`block_values`), the rows
        that failed NaN."""
        index = np.asarray(rows, dtype=int)
        batch = block.batch
        if batch is None:  # (no model: every row failed)
            self.failed[index] = True
            return
        values = block_values(batch, self.feasible_set, tau_max)
        self.radii[index], self.axes[index] = values["radii"], values["axes_world"]
        self.centers[index] = values["center"]
        self.rotations[index] = block.rotations
        for name, j in self._scalars:
            self.numbers[index, j] = values[name]
        if self.feasible_set is FeasibleSet.TORQUE:
            for name, j in self._set:
                self.numbers[index, j] = values[name]
        self.failed[index[~batch.valid]] = True

    def array(self) -> np.ndarray:
        """(n, the record's numbers with the set): r1 r2 r3, axes quaternion, centre (output frame), area,
        volume, then the set's numbers (columns.py ``set_numbers``; NaN where a row has none)."""
        numbers = self.numbers
        numbers[:, :self._width] = output_frames(self.radii, self.axes, self.centers, self.rotations)
        numbers[self.failed] = math.nan
        return numbers


def evaluate_block(pipeline: BalancePipeline, q: np.ndarray, v: np.ndarray, contacts: list, bases: list,
                   stamps: list, nows: list, friction: Optional[list] = None) -> tuple[np.ndarray, dict, dict]:
    """Evaluate a block of prepared samples; (numbers, failures by position, empty friction sets' most
    violated contacts by position). ``friction``: which samples get the friction set. The samples without
    one are evaluated together (:func:`~comanip_ros.pipeline.block.evaluate_prepared_block`: the batch core
    evaluation, the same numbers); those with one one by one, back to back (:meth:`BalancePipeline.finish`)."""
    n = len(nows)
    numbers, failures = BlockNumbers(n, pipeline.config.feasible_set, friction), {}
    wants = friction if friction is not None else [False] * n
    single = [k for k in range(n) if wants[k]]
    together = [k for k in range(n) if not wants[k]]
    if together:
        if len(together) < n:
            index = np.asarray(together)
            block = evaluate_prepared_block(pipeline.evaluator, q[index], v[index], [contacts[k] for k in together],
                                            [bases[k] for k in together])
        else:
            block = evaluate_prepared_block(pipeline.evaluator, q, v, contacts, bases)
        tau_max = None
        if pipeline.config.feasible_set == FeasibleSet.TORQUE and block.batch is not None:
            tau_max = pipeline.analyzer.torque_limits()
        numbers.put_block(together, block, tau_max)
        failures.update({together[j]: reason for j, reason in block.failures.items()})
    finish = pipeline.finish
    for k in single:
        result = finish(PreparedState(q[k], v[k], contacts[k], bases[k]), stamps[k], nows[k], False)
        if result is None:
            failures[k] = pipeline.last_reason
        numbers.put(k, result)
    return numbers.array(), failures, numbers.violated


__all__ = ["BlockNumbers", "evaluate_block"]
