"""Replaying a bag's joint_states samples through the pipeline in blocks (``comanip analyze``).

The rows it fills are :class:`~comanip_ros.bag.rows.SampleRows`. :class:`JointReadAhead` reads the
samples of the bag's joint topic ahead, each with the contact set and base measurements in force
at its time, and prepares them together (numpy over the block when each message names every joint,
else one by one with the recorded state). :class:`BlockEvaluator` evaluates the prepared samples
back to back (their working set stays in the cache), here or in worker processes, and puts the
results in the output frame together.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
from typing import Optional

import numpy as np

from ..exceptions import BagError
from ..pipeline import BalancePipeline, PipelineConfig
from ..pipeline.joints import MAX_ABS
from ..pipeline.pipeline import CLOCK_JUMP_TOLERANCE, PreparedState
from ..conversion.cdr import JointStateDecoder
from .evaluation import BlockNumbers, evaluate_block
from .rows import SampleRows
from .workers import end_pool_now, evaluate_in_worker, start_pool


# Interrupts (SIGTERM, Ctrl-C) raised while a worker is being started would leave it half made
# (a truncated start-up message, or queues gone before it opens them: a traceback on stderr).
# The command line's signal handlers defer them to the end of such a section.
_DEFERRING = [0]
_DEFERRED: list = []


@contextlib.contextmanager
def interrupts_deferred():
    _DEFERRING[0] += 1
    try:
        yield
    finally:
        _DEFERRING[0] -= 1
        if not _DEFERRING[0] and _DEFERRED:
            raise_it = _DEFERRED.pop()
            _DEFERRED.clear()
            raise_it()


def defer_interrupt(raise_it) -> bool:
    """From a signal handler: True when the interrupt (``raise_it``, which raises it) is deferred
    to the end of the current :func:`interrupts_deferred` section; False when there is none."""
    if _DEFERRING[0]:
        _DEFERRED.append(raise_it)
        return True
    return False


def prepare_sample(pipeline: BalancePipeline, decoder: JointStateDecoder, rows: SampleRows, raw, now: float,
                   recorded: Optional[tuple] = None) -> Optional[tuple]:
    """Decode one joint_states message and take it through the pipeline
    (:meth:`~BalancePipeline.take_joint_state`, :meth:`~BalancePipeline.prepare`); one row either
    way. ``recorded``: the contact set and base measurements in force at ``now``, for a message
    taken later than it was read (its time then seen by ``notice_time`` already). Returns
    ``(row index, prepared state, stamp)``, or None."""
    try:
        sample = decoder.decode(raw)
    except Exception:  # noqa: BLE001 - a message the library cannot read: counted
        rows.skipped(now, None, "undecodable")
        return None
    stamp = sample.header.stamp
    stamp_ns = stamp.sec * 1_000_000_000 + stamp.nanosec  # exact: the CSV prints it digit for digit
    prepared = None
    if pipeline.take_joint_state(sample, now, clock=recorded is None):  # read ahead: its time was seen then
        if recorded is None or recorded[1] is None:
            prepared = pipeline.prepare(now, None if recorded is None else recorded[0])
        else:
            current = pipeline.base.measurements
            pipeline.base.set_measurements(recorded[1])
            prepared = pipeline.prepare(now, recorded[0])
            pipeline.base.set_measurements(current)
    if prepared is None:
        rows.skipped(now, stamp_ns, pipeline.last_reason)
        return None
    return rows.prepared(now, stamp_ns, prepared.contacts, prepared.base.source), prepared, stamp


class JointReadAhead:
    """The joint_states messages of the bag's one joint topic, read ahead in blocks of ``SIZE``:
    each kept raw with its time and the contact set and base measurements in force then, and all
    decoded and taken through the pipeline at once. The messages that name every joint with one
    layout (a recording's usual stream) go through :meth:`BalancePipeline.prepare_rows`, numpy
    over the block; any other goes through :meth:`~BalancePipeline.take_joint_state` and
    :meth:`~BalancePipeline.prepare` with the state recorded for it, so each gets what it would
    get message by message (the tests compare both)."""

    SIZE = 256

    def __init__(self, pipeline: BalancePipeline, decoder: JointStateDecoder, evaluator: "BlockEvaluator"):
        self.pipeline, self.decoder, self.evaluator = pipeline, decoder, evaluator
        self.monitor = pipeline.monitor
        self._clear()

    def _clear(self) -> None:
        self.raws, self.nows, self.contacts, self.measurements = [], [], [], []

    def before(self, now: float) -> None:
        """Called before any message of the bag is taken (``now``: its time): a jump back in time
        first takes the messages read before it, at the times they belong to."""
        if self.nows and now < self.pipeline.latest_now - CLOCK_JUMP_TOLERANCE:  # what the pipeline resets on
            self.flush()

    def add(self, raw, now: float) -> None:
        self.pipeline.notice_time(now)
        self.raws.append(raw)
        self.nows.append(now)
        self.contacts.append(self.monitor.active(now))
        # No model yet (it comes from the bag's description topic, later): no base estimator
        # either; the sample is counted no_model when taken.
        self.measurements.append(self.pipeline.base.measurements if self.pipeline.robot is not None else None)
        if len(self.raws) == self.SIZE:
            self.flush()

    def flush(self) -> None:
        raws, nows, contacts, measurements = self.raws, self.nows, self.contacts, self.measurements
        if not raws:
            return
        self._clear()
        pipeline, rows, n = self.pipeline, self.evaluator.rows, len(raws)
        fast, block, mapping = np.zeros(n, dtype=bool), None, None
        if pipeline.robot is not None and not pipeline.config.max_rate:
            block = self.decoder.decode_block(raws)
        if block is not None and len(block.rows):
            mapping = pipeline.merger.complete_mapping(block.names, block.position.shape[1], block.velocity.shape[1])
        if mapping is not None:
            # what JointStateMerger.update accepts (NaN fails the comparison); the rest go one by one
            plausible = (np.abs(block.position) <= MAX_ABS).all(axis=1) & (np.abs(block.velocity) <= MAX_ABS).all(axis=1)
            fast[block.rows[plausible]] = True
            where = np.full(n, -1)
            where[block.rows] = np.arange(len(block.rows))
            stamps = (block.sec.astype(np.int64) * 1_000_000_000 + block.nanosec.astype(np.int64)).tolist()
        evaluable, prepared_q, prepared_v, bases = [], [], [], []
        k = 0
        while k < n:
            if fast[k]:  # a run of messages that each carry the whole joint state
                end = k + 1
                while end < n and fast[end]:
                    end += 1
                b = where[k:end]  # rows of the block, consecutive
                q, v, run_bases = pipeline.prepare_rows(mapping, block.position[b], block.velocity[b], nows[k:end],
                                                        contacts[k:end], measurements[k:end])
                evaluable.extend(rows.prepared(nows[j], stamps[where[j]], contacts[j], run_bases[j - k].source)
                                 for j in range(k, end))
                prepared_q.append(q)
                prepared_v.append(v)
                bases.extend(run_bases)
                k = end
                continue
            taken = prepare_sample(pipeline, self.decoder, rows, raws[k], nows[k], (contacts[k], measurements[k]))
            if taken is not None:
                index, prepared, _ = taken
                evaluable.append(index)
                prepared_q.append(prepared.q[None, :].copy())
                prepared_v.append(prepared.v[None, :].copy())
                bases.append(prepared.base)
            k += 1
        if evaluable:
            self.evaluator.submit(evaluable, np.vstack(prepared_q), np.vstack(prepared_v),
                                  [rows.contacts[i] for i in evaluable], bases, [None] * len(evaluable),
                                  [rows.t[i] for i in evaluable])


class BlockEvaluator:
    """Evaluates prepared samples in blocks of ``BLOCK``: in this process, or with ``workers``
    worker processes, each with its own pipeline built from the same URDF and parameters, so each
    sample gets exactly what :meth:`BalancePipeline.on_joint_state` would give it. With an output
    bag every sample is evaluated at once, in order, so the markers and diagnostics written after it
    see the node's state."""

    BLOCK = 256

    def __init__(self, pipeline: BalancePipeline, rows: SampleRows, config: PipelineConfig, writer, workers: int = 0):
        self.pipeline, self.rows, self.config, self.writer = pipeline, rows, config, writer
        self.workers = max(int(workers), 0)
        self.joint_block: Optional[JointReadAhead] = None  # joint_states read ahead, when the bag allows
        self.pool = None
        self._pool_urdf = ""  # the URDF the workers were built with
        self.pending: list = []  # (row indices, future)
        self._new_block()

    def _new_block(self) -> None:
        robot = self.pipeline.robot
        self.n = 0
        self.indices: list = []
        self.contacts: list = []
        self.bases: list = []
        self.stamps: list = []
        self.nows: list = []
        self.q = np.empty((self.BLOCK, robot.nq)) if robot is not None else None
        self.v = np.empty((self.BLOCK, robot.nv)) if robot is not None else None

    def add(self, index: int, prepared: PreparedState, stamp, now: float) -> None:
        if self.writer is not None:
            result = self.pipeline.finish(prepared, stamp, now, messages=True)
            numbers = BlockNumbers(1, self.config.feasible_set == "torque", self.rows.wants_friction([index]))
            numbers.put(0, result)
            self.rows.evaluated([index], numbers.array(), {0: self.pipeline.last_reason} if result is None else {},
                                numbers.violated)
            if result is not None:
                if numbers.last_friction is not None:
                    self.pipeline.set_friction(numbers.last_friction, result)
                self.writer.write_cycle(self.pipeline, result, now, numbers.last_friction)
            return
        if self.q is None or self.q.shape[1] != prepared.q.size:
            self.flush()
            self._new_block()
        n = self.n
        self.q[n] = prepared.q  # the pipeline's buffers: copied
        self.v[n] = prepared.v
        self.indices.append(index)
        self.contacts.append(prepared.contacts)
        self.bases.append(prepared.base)
        self.stamps.append(stamp)
        self.nows.append(now)
        self.n = n + 1
        if self.n == self.BLOCK:
            self.flush()

    def flush(self) -> None:
        """Evaluate (or hand to a worker) the block so far."""
        if not self.n:
            return
        self.submit(self.indices, self.q[:self.n], self.v[:self.n], self.contacts, self.bases, self.stamps, self.nows)
        self._new_block()

    def submit(self, indices: list, q: np.ndarray, v: np.ndarray, contacts: list, bases: list, stamps: list,
               nows: list) -> None:
        """Evaluate (or hand to a worker) prepared samples: rows ``q``, ``v`` and the lists, in order."""
        if self.workers:
            if self.pool is None:
                self._start()
            sets: dict = {}  # id -> (index, contact set): the monitor's few cached tuples
            set_index = [sets.setdefault(id(c), (len(sets), c))[0] for c in contacts]
            rotations = np.array([b.rotation for b in bases])
            with interrupts_deferred():  # a submit may start a worker: not to be cut short
                future = self.pool.submit(evaluate_in_worker, q, v, [c for _, c in sets.values()], set_index,
                                          rotations, nows, self.rows.wants_friction(indices))
            self.pending.append((indices, future))
            if len(self.pending) > 4 * self.workers:  # bounded memory: do not read far ahead of the workers
                self._collect(len(self.pending) - 2 * self.workers)
        else:
            self.rows.evaluated(indices, *evaluate_block(self.pipeline, q, v, contacts, bases, stamps, nows,
                                                          self.rows.wants_friction(indices)))

    def model_changes(self, now: float) -> None:
        """Called before the robot model may change: what was prepared with the old one is
        evaluated (or handed to the workers) now."""
        if self.joint_block is not None:
            self.joint_block.flush()
        self.flush()

    def model_changed(self) -> None:
        """Called after: workers built with another URDF finish their blocks and stop; the next
        block starts new ones with the model in force (the same URDF again keeps them)."""
        if self.pool is not None and self._pool_urdf != self.pipeline.urdf_text:
            self._collect(len(self.pending))
            self.shutdown()

    def _start(self) -> None:
        self._pool_urdf = self.pipeline.urdf_text
        self.pool = start_pool(self.workers, self.config, self.pipeline.urdf_text)

    def _collect(self, count: int) -> None:
        done, self.pending = self.pending[:count], self.pending[count:]
        try:
            for indices, future in done:
                self.rows.evaluated(indices, *future.result())
        except concurrent.futures.process.BrokenProcessPool as exc:
            raise BagError(f"a worker process died ({exc}); run with --jobs 1") from exc

    def close(self) -> None:
        """Evaluate what is left and collect every block."""
        if self.joint_block is not None:
            self.joint_block.flush()
        self.flush()
        self._collect(len(self.pending))

    def shutdown(self, abort: bool = False) -> None:
        """Stop the workers: once their blocks are collected, or at once (``abort``: an error, a
        signal), ending them without waiting for the blocks they are on."""
        pool, self.pool = self.pool, None
        if pool is None:
            return
        if not abort:
            pool.shutdown(wait=True, cancel_futures=True)
            return
        end_pool_now(pool)


__all__ = ["BlockEvaluator", "JointReadAhead", "SampleRows", "end_pool_now", "prepare_sample"]
