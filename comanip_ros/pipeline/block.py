"""A block of prepared states evaluated at once: the batch core evaluation with the cycle's bookkeeping.

:func:`evaluate_prepared_block` is what :meth:`.evaluation.CycleEvaluator.evaluate` does for one
prepared state, for a block of them (the bag tools' samples without an output bag): the model's
analyzer evaluates them with :class:`~comanip_ros.core.batch.BatchEvaluator` (the rows grouped by
contact set), the results with a non-finite number are refused (``nonfinite``), each row is counted
into the pipeline's :class:`~.window.Tally` (an evaluation, its time the block's mean; or a
rejection with its reason), and each row's output rotation is that of
:func:`~.evaluation.output_placement`. No messages are built and the pipeline's last result is not
changed: that is the per-cycle path's.
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from ..core.analyzer import ManipulabilityAnalyzer
from ..core.batch import BatchEvaluator, BatchResult
from .evaluation import NONFINITE, CycleEvaluator, output_placement
from .model_state import LoadedModel

#: One batch evaluator per analyzer (its own pinocchio.Data and layouts), dropped with the analyzer.
_EVALUATORS: "weakref.WeakKeyDictionary[ManipulabilityAnalyzer, BatchEvaluator]" = weakref.WeakKeyDictionary()


@dataclass(eq=False)
class PreparedBlock:
    """A block's evaluations: ``batch`` (world frame, None without a model), each row's world-from-output
    ``rotations`` (N x 3 x 3), and ``failures``: ``{row: the tally's reason}`` of the rows not evaluated."""

    batch: Optional[BatchResult]
    rotations: np.ndarray
    failures: dict = field(default_factory=dict)


def batch_evaluator(analyzer: ManipulabilityAnalyzer) -> BatchEvaluator:
    """The :class:`BatchEvaluator` of ``analyzer`` (made on first use)."""
    found = _EVALUATORS.get(analyzer)
    if found is None:
        found = _EVALUATORS[analyzer] = BatchEvaluator(analyzer)
    return found


def evaluate_prepared_block(evaluator: CycleEvaluator, q: np.ndarray, v: np.ndarray, contacts: Sequence,
                            bases: Sequence) -> PreparedBlock:
    """Evaluate the prepared rows ``q`` (N x nq), ``v`` (N x nv) with their contact sets and base states."""
    n, tally, model = len(q), evaluator.tally, evaluator.model
    rotations = np.empty((n, 3, 3))
    if not isinstance(model, LoadedModel):
        for _ in range(n):
            tally.reject("no_model", "no robot model")
        return PreparedBlock(None, rotations, {k: "no_model" for k in range(n)})
    start = time.perf_counter()
    batch = batch_evaluator(model.analyzer).evaluate_grouped(q, v, contacts)
    elapsed = (time.perf_counter() - start) / max(n, 1)
    failures: dict = {}
    finite = np.isfinite(np.einsum("ij,ij->i", batch.center, batch.center) + np.einsum("ij,ij->i", batch.com, batch.com)
                         + batch.radii[:, 0] + batch.horizontal_area)
    for k in range(n):
        if not batch.valid[k]:
            tally.reject("evaluation", batch.errors.get(k, "not evaluated"))
            failures[k] = "evaluation"
        elif not finite[k]:
            batch.valid[k] = False
            tally.window.nonfinite += 1
            tally.reject("nonfinite", NONFINITE)
            failures[k] = "nonfinite"
        else:
            tally.evaluated(elapsed)
    for k, base in enumerate(bases):  # (the output frame's origin: nothing of a block's numbers needs it)
        rotations[k] = output_placement(model, q[k], base)[0]
    return PreparedBlock(batch, rotations, failures)


__all__ = ["PreparedBlock", "batch_evaluator", "evaluate_prepared_block"]
