"""The replay of a bag through the pipeline (``comanip analyze``): its inputs (inputs.py) in, its rows
(rows.py) out, in one direction.

:func:`replay_bag` builds the pipeline the node uses and gives it every message of the configured
topics in log-time order, with ``now`` = the message's log time: each joint_states sample is
prepared with the contact and base state in force at that time, and evaluated. Every sample gets a
row, evaluated (``status = ok``) or not (``status`` = the reason). The pipeline's ``max_rate`` does
not apply: every sample is evaluated.

A joint_states sample goes one way: it is prepared (:meth:`~BalancePipeline.take_joint_state`,
:meth:`~BalancePipeline.prepare`), then evaluated (:meth:`~BalancePipeline.finish`) by the
:class:`BlockEvaluator`, in blocks of prepared samples run back to back (evaluation.py), here or in
worker processes (workers.py), whose numbers go to the rows. It is prepared at once
(:func:`prepare_sample`, one message), or, when the bag has one joint topic and no output bag, read
ahead by :class:`JointReadAhead` with the contact set and base measurements in force at its time,
and prepared with the block (numpy over the block when each message names every joint, else one by
one with the recorded state). With an output bag (output_bag.py) each sample is evaluated at once and
its cycle's outputs written, as in the node.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import logging
import math
from collections import Counter
from typing import Any, Callable, Optional, Sequence

import numpy as np

from ..conversion.cdr import JointStateBlock, JointStateDecoder, ValueDecoder
from ..conversion.messages import MessageTypes
from ..core.feasible_set import FeasibleSet
from ..exceptions import BagError, ComanipError
from ..pipeline import BalancePipeline, PipelineConfig
from ..pipeline.diagnostics import CONTACT_UNKNOWN
from ..pipeline.joints import MAX_ABS
from ..pipeline.pipeline import CLOCK_JUMP_TOLERANCE, PreparedState
from .evaluation import BlockNumbers, evaluate_block
from .inputs import BagInputs, typestore
from .options import DEFAULTS, AnalysisOptions
from .output_bag import OutputBag
from .rows import RowSink, RowStream, SampleRows
from .summary import AnalysisSummary
from .workers import end_pool_now, evaluate_in_worker, start_pool

LOG = logging.getLogger(__name__)


def replay_bag(reader, config: PipelineConfig, summary: AnalysisSummary,
               options: AnalysisOptions = DEFAULTS, sinks: Sequence[RowSink] = ()) -> RowStream:
    """Replay the open bag ``reader`` through a pipeline of ``config``: its rows (closed), one per
    joint_states sample, handed on to ``sinks`` as they are finished (rows.py); counts and warnings
    into ``summary``; with ``options.write_bag`` (checked already: analysis.py), the node's output
    topics written there as the samples are evaluated; with ``options.jobs`` processes in all, and the
    friction set of every ``options.feasible_every``-th sample. :raises BagError:, :raises OutputError:."""
    store = typestore()
    types = MessageTypes.from_rosbags(store)
    pipeline = BalancePipeline(config, types)
    inputs = BagInputs(reader, config, pipeline.robot is None, summary)
    decoder = JointStateDecoder(store)
    write_bag = options.write_bag
    writer = OutputBag(write_bag, store, types, config) if write_bag is not None else None
    try:
        rows = RowStream(feasible=config.feasible_set == FeasibleSet.TORQUE,
                         friction_every=options.feasible_every if config.feasible_set == FeasibleSet.FRICTION else 0,
                         sinks=sinks)
        return _replay(inputs, pipeline, decoder, store, config, summary, writer, options, rows)
    finally:
        if writer is not None:
            summary.output_bag = writer.close(summary.partial_note())


def _replay(inputs: BagInputs, pipeline: BalancePipeline, decoder: JointStateDecoder, store, config: PipelineConfig,
            summary: AnalysisSummary, writer: Optional[OutputBag], options: AnalysisOptions,
            rows: RowStream) -> RowStream:
    jobs = options.jobs
    if jobs > 1 and writer is not None:
        LOG.warning("--write-bag needs the messages of every cycle: analysing in one process")
        jobs = 1
    evaluator = BlockEvaluator(pipeline, rows, config, writer, workers=jobs - 1)  # jobs: processes in all
    read_ahead = None
    if writer is None and sum(1 for topic_roles in inputs.roles.values() for role, _ in topic_roles
                              if role == "joints") == 1:
        read_ahead = JointReadAhead(pipeline, decoder, evaluator)
    decoders = [decoder]
    handlers = {c.id: _handler(c, inputs.roles[c.topic], pipeline, store, decoders, read_ahead, evaluator,
                               summary.undecodable) for c in inputs.connections}
    bar = inputs.progress(options.progress)
    try:
        if read_ahead is None:
            for batch in inputs.batches(bar):
                for cid, now, raw in batch:
                    handlers[cid](raw, now)
        else:
            before = read_ahead.before
            # The latest time read less the tolerance: only a time before it can be a jump back (the
            # pipeline's latest time is never later), the read-ahead's check is needed then only.
            floor = -math.inf
            for batch in inputs.batches(bar):
                for cid, now, raw in batch:
                    t = now - CLOCK_JUMP_TOLERANCE
                    if t > floor:
                        floor = t
                    elif now < floor:
                        before(now)
                    handlers[cid](raw, now)
            read_ahead.flush()
        evaluator.close()
    except BaseException:  # an error, Ctrl-C, SIGTERM: the workers are ended at once
        evaluator.shutdown(abort=True)
        raise
    finally:
        if bar is not None:
            bar.close()
        evaluator.shutdown()
    for topic, n in sorted(summary.undecodable.items()):
        summary.warn(f"topic '{topic}': {n} message(s) that cannot be decoded skipped (as if lost)")
    inputs.account(summary)
    if pipeline.totals["clock_jumps"]:  # (a bag's log time only goes back when its files repeat or overlap)
        summary.warn(f"the bag's log time jumped back {pipeline.totals['clock_jumps']} time(s), the last: "
                     f"{pipeline.last_clock_jump}; each reset the joint, contact and base states")
    rows.close()
    summary.samples_read = rows.count  # (before the output bag closes: its metadata says what was read)
    summary.robot = pipeline.robot.name if pipeline.robot is not None else ""
    summary.decoder_fallbacks = sum(d.fallbacks for d in decoders)
    summary.duration = inputs.duration
    unknown = rows.status_counts[CONTACT_UNKNOWN]
    if unknown:
        silent = pipeline.monitor.silent
        summary.warn(f"{unknown} joint_states sample(s) before the first message of every contact source: contact "
                     f"state unknown, not evaluated" + (f"; never heard from: {', '.join(silent)}" if silent else ""))
    no_model = rows.status_counts["no_model"]
    if no_model:
        summary.warn(f"{no_model} joint_states sample(s) without a usable robot model"
                     + (f": {pipeline.model_error}" if pipeline.robot is None else " (it came later)"))
    return rows


def _handler(connection, roles: list, pipeline: BalancePipeline, store, decoders: list,
             read_ahead: Optional[JointReadAhead], evaluator: BlockEvaluator, undecodable: Counter):
    """The function that takes one raw message of ``connection`` and its time (s from the bag's
    start). ``decoders[0]`` decodes joint states; a decoder made here is appended. Several roles
    (contacts on one topic): the message is decoded once and given to each, in order. Joint states
    go to ``read_ahead`` when there is one, else are prepared at once and go to ``evaluator``."""
    if len(roles) == 1:
        return _role_handler(connection, roles[0], pipeline, store, decoders, read_ahead, evaluator, undecodable)
    if any(role != "contact" for role, _ in roles):  # one type per topic: only contacts can share one
        raise BagError(f"topic '{connection.topic}' has several roles: {roles}")
    decoders.append(ValueDecoder(store, connection.msgtype))
    decode, on_value = decoders[-1].decode, pipeline.on_contact_value
    frames = [arg for _, arg in roles]
    topic = connection.topic

    def on_contacts(raw, now: float) -> None:
        value = _decoded(decode, raw, topic, undecodable)
        if value is not None:
            for frame in frames:
                on_value(frame, value, now)

    return on_contacts


def _role_handler(connection, role_arg: tuple, pipeline: BalancePipeline, store, decoders: list,
                  read_ahead: Optional[JointReadAhead], evaluator: BlockEvaluator, undecodable: Counter):
    role, arg = role_arg
    topic, msgtype = connection.topic, connection.msgtype
    if role == "joints" and read_ahead is not None:
        return read_ahead.add
    if role == "joints":
        decoder, rows, add = decoders[0], evaluator.rows, evaluator.add

        def on_joints(raw, now: float) -> None:
            taken = prepare_sample(pipeline, decoder, rows, raw, now)
            if taken is not None:
                add(*taken, now)

        return on_joints
    if role == "description":
        def on_description(raw, now: float) -> None:
            msg = _decoded(lambda r: store.deserialize_cdr(r, msgtype), raw, topic, undecodable)
            if msg is None:
                return
            if not getattr(pipeline, "model_from_parameters", False):  # the parameters' model stays
                if read_ahead is not None:
                    read_ahead.flush()
                evaluator.model_changes(now)
            try:  # the XML text itself, never a file name (the pipeline refuses anything else)
                pipeline.set_robot_description(msg.data, f"{topic} in the bag")
            except ComanipError as exc:
                LOG.warning("robot description at %.3f s refused: %s", now, exc)
            evaluator.model_changed()

        return on_description
    decoders.append(ValueDecoder(store, msgtype))
    decode = decoders[-1].decode
    if role == "contact":
        on_value = pipeline.on_contact_value

        def on_contact(raw, now: float) -> None:
            value = _decoded(decode, raw, topic, undecodable)
            if value is not None:
                on_value(arg, value, now)

        return on_contact
    # (the two take different values: the decoder's for the topic's type)
    on_values: Callable[..., None] = pipeline.on_odometry_values if role == "odometry" else pipeline.on_imu_values

    def on_base(raw, now: float) -> None:
        values = _decoded(decode, raw, topic, undecodable)
        if values is not None:
            on_values(*values, now)

    return on_base


def _decoded(decode, raw, topic: str, undecodable: Counter):
    """The decoded message or values; None for a message that cannot be decoded, counted: it is
    skipped, as the node, which never receives it, would (the state in force stays)."""
    try:
        return decode(raw)
    except Exception:  # noqa: BLE001 - rosbags raises several kinds
        undecodable[topic] += 1
        return None


def prepare_sample(pipeline: BalancePipeline, decoder: JointStateDecoder, rows: RowStream, raw, now: float,
                   recorded: Optional[tuple] = None) -> Optional[tuple[int, PreparedState, Any]]:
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
        self.raws: list = []  # the messages' bytes
        self.nows: list[float] = []
        self.contacts: list[tuple] = []  # the contact set in force at each
        self.measurements: list = []  # the base measurements in force at each (None: no model yet)

    def before(self, now: float) -> None:
        """Called before any message of the bag is taken (``now``: its time): a jump back in time
        first takes the messages read before it, at the times they belong to."""
        if self.nows and now < self.pipeline.latest_now - CLOCK_JUMP_TOLERANCE:  # what the pipeline resets on
            self.flush()

    def add(self, raw, now: float) -> None:
        pipeline, monitor = self.pipeline, self.monitor
        pipeline.notice_time(now)
        if monitor.silent:  # a contact state unknown at its time: taken now (not evaluated, counted)
            self.flush()
            taken = prepare_sample(pipeline, self.decoder, self.evaluator.rows, raw, now)
            if taken is not None:
                self.evaluator.add(*taken, now)
            return
        raws = self.raws
        raws.append(raw)
        self.nows.append(now)
        self.contacts.append(monitor.active(now))
        # No model yet (it comes from the bag's description topic, later): no base estimator
        # either; the sample is counted no_model when taken.
        model = pipeline.model
        self.measurements.append(model.base.measurements if model.robot is not None else None)
        if len(raws) == self.SIZE:
            self.flush()

    def flush(self) -> None:
        raws, nows, contacts, measurements = self.raws, self.nows, self.contacts, self.measurements
        if not raws:
            return
        self._clear()
        pipeline, rows, n = self.pipeline, self.evaluator.rows, len(raws)
        fast = np.zeros(n, dtype=bool)
        block: Optional[JointStateBlock] = None
        if pipeline.robot is not None and not pipeline.config.max_rate:
            block = self.decoder.decode_block(raws)
        if block is not None and len(block.rows):
            position, velocity = block.position, block.velocity
            mapping = pipeline.merger.complete_mapping(block.names, position.shape[1], velocity.shape[1])
            if mapping is not None:
                # what JointStateMerger.update accepts (NaN fails the comparison); the rest go one by one
                plausible = (np.abs(position) <= MAX_ABS).all(axis=1) & (np.abs(velocity) <= MAX_ABS).all(axis=1)
                fast[block.rows[plausible]] = True
                where = np.full(n, -1)
                where[block.rows] = np.arange(len(block.rows))
                stamps = (block.sec.astype(np.int64) * 1_000_000_000 + block.nanosec.astype(np.int64)).tolist()
        evaluable: list[int] = []
        prepared_q: list[np.ndarray] = []
        prepared_v: list[np.ndarray] = []
        bases: list = []
        k = 0
        while k < n:
            if fast[k]:  # a run of messages that each carry the whole joint state
                end = k + 1
                while end < n and fast[end]:
                    end += 1
                b = where[k:end]  # rows of the block, consecutive
                q, v, run_bases = pipeline.prepare_rows(mapping, position[b], velocity[b], nows[k:end],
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
                                  rows.contacts_at(evaluable), bases, [None] * len(evaluable),
                                  rows.times_at(evaluable))


class BlockEvaluator:
    """Evaluates prepared samples in blocks of ``BLOCK``: in this process, or with ``workers``
    worker processes, each with its own pipeline built from the same URDF and parameters, so each
    sample gets exactly what :meth:`BalancePipeline.on_joint_state` would give it. With an output
    bag every sample is evaluated at once, in order, so the markers and diagnostics written after it
    see the node's state."""

    BLOCK = 256

    def __init__(self, pipeline: BalancePipeline, rows: RowStream, config: PipelineConfig, writer, workers: int = 0):
        self.pipeline, self.rows, self.config, self.writer = pipeline, rows, config, writer
        self.workers = max(int(workers), 0)
        self.pool: Optional[concurrent.futures.ProcessPoolExecutor] = None
        self._pool_urdf = ""  # the URDF the workers were built with
        self.pending: list = []  # (row indices, future)
        self._new_block()

    def _new_block(self) -> None:
        self.n = 0
        self.indices: list = []
        self.contacts: list = []
        self.bases: list = []
        self.stamps: list = []
        self.nows: list = []
        # the rows, made by the block's first sample (its sizes): new arrays for each block, as a
        # worker's block is sent after submit returns
        self.q: Optional[np.ndarray] = None
        self.v: Optional[np.ndarray] = None

    def add(self, index: int, prepared: PreparedState, stamp, now: float) -> None:
        if self.writer is not None:
            result = self.pipeline.finish(prepared, stamp, now, messages=False)
            numbers = BlockNumbers(1, self.config.feasible_set, self.rows.wants_friction([index]))
            numbers.put(0, result)
            self.rows.evaluated([index], numbers.array(), {0: self.pipeline.last_reason} if result is None else {},
                                numbers.violated)
            if result is not None:
                if numbers.last_friction is not None:
                    self.pipeline.set_friction(numbers.last_friction, result)
                self.writer.write_cycle(self.pipeline, result, now, numbers.last_friction)
            return
        q, v = self.q, self.v
        if q is None or v is None or q.shape[1] != prepared.q.size:  # a block's first sample, or a new model
            self.flush()
            q = self.q = np.empty((self.BLOCK, prepared.q.size))
            v = self.v = np.empty((self.BLOCK, prepared.v.size))
        n = self.n
        q[n] = prepared.q  # the pipeline's buffers: copied
        v[n] = prepared.v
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
        q, v, n = self.q, self.v, self.n
        if not n or q is None or v is None:  # (the arrays are there from a block's first sample)
            return
        self.submit(self.indices, q[:n], v[:n], self.contacts, self.bases, self.stamps, self.nows)
        self._new_block()

    def submit(self, indices: list, q: np.ndarray, v: np.ndarray, contacts: list, bases: list, stamps: list,
               nows: list) -> None:
        """Evaluate (or hand to a worker) prepared samples: rows ``q``, ``v`` and the lists, in order."""
        if self.workers:
            pool = self.pool if self.pool is not None else self._start()
            sets: dict = {}  # id -> (index, contact set): the monitor's few cached tuples
            set_index = [sets.setdefault(id(c), (len(sets), c))[0] for c in contacts]
            rotations = np.array([b.rotation for b in bases])
            with interrupts_deferred():  # a submit may start a worker: not to be cut short
                future = pool.submit(evaluate_in_worker, q, v, [c for _, c in sets.values()], set_index,
                                          rotations, nows, self.rows.wants_friction(indices))
            self.pending.append((indices, future))
            if len(self.pending) > 4 * self.workers:  # bounded memory: do not read far ahead of the workers
                self._collect(len(self.pending) - 2 * self.workers)
        else:
            self.rows.evaluated(indices, *evaluate_block(self.pipeline, q, v, contacts, bases, stamps, nows,
                                                          self.rows.wants_friction(indices)))

    def model_changes(self, now: float) -> None:
        """Called before the robot model may change (after the read-ahead handed over what it
        prepared): what was prepared with the old one is evaluated (or handed to the workers) now."""
        self.flush()

    def model_changed(self) -> None:
        """Called after: workers built with another URDF finish their blocks and stop; the next
        block starts new ones with the model in force (the same URDF again keeps them)."""
        if self.pool is not None and self._pool_urdf != self.pipeline.urdf_text:
            self._collect(len(self.pending))
            self.shutdown()

    def _start(self) -> concurrent.futures.ProcessPoolExecutor:
        self._pool_urdf = self.pipeline.urdf_text
        self.pool = start_pool(self.workers, self.config, self.pipeline.urdf_text)
        return self.pool

    def _collect(self, count: int) -> None:
        done, self.pending = self.pending[:count], self.pending[count:]
        try:
            for indices, future in done:
                self.rows.evaluated(indices, *future.result())
        except concurrent.futures.process.BrokenProcessPool as exc:
            raise BagError(f"a worker process died ({exc}); run with --jobs 1") from exc

    def close(self) -> None:
        """Evaluate what is left (the read-ahead's handed over first) and collect every block."""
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


__all__ = ["BlockEvaluator", "JointReadAhead", "SampleRows", "defer_interrupt", "end_pool_now", "interrupts_deferred",
           "prepare_sample", "replay_bag"]
