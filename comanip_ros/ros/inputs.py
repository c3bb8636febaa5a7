"""The node's input path: every input message taken in a thread of its own, in send order.

Why not subscription callbacks: rclpy's executor rebuilds its wait set in Python and makes a task
for every message of every topic. On the machines this was measured on that is about 340 us of
CPU per message for a bare raw subscription (a wait set of our own: about 100 us, DDS included),
and a Talos at 1 kHz with contact and odometry topics beside it falls behind. And a backlogged
executor takes one message per topic per wait, so a queued joint state met contact messages sent
after it ("contacts from the future").

So the input subscriptions (joint states, contacts, odometry, IMU) belong to a callback group the
executor never runs, and :class:`InputLoop` waits on them with one wait set of its own. Each time
it wakes it takes every queued message of every input (raw CDR bytes), orders them by their DDS
source timestamp (the publishers' clocks: keep them synchronised, as for TF) and hands them on in
that order, so every joint state is evaluated with the contact and base state in force when it was
sent. The markers and diagnostics timers are in the same wait set and run in the same thread,
between two batches, so the cycle never waits for them (nor for a lock they hold). The executor
keeps the rest: the parameter services, ``/clock`` and ``/robot_description``.

This uses ``rclpy``'s C extension (``rclpy.impl.implementation_singleton``: ``WaitSet``, the
handles' ``take_message``, ``is_timer_ready``, ``call_timer``) as rclpy's own executor does: the
wait set and the raw take are not in rclpy's Python API, and its executor's per-message path cost
more than the evaluation (docs/speed.md). ``test/test_node_rclpy_private.py`` fails when a ROS
release changes these names or what they do.
"""

from __future__ import annotations

import threading
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from rclpy.callback_groups import CallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

#: ns: the wait's timeout, after which the loop checks that the context still runs.
WAIT_TIMEOUT_NS = 100_000_000


class TakenByInputLoop(CallbackGroup):
    """A callback group the executor never runs: its entities are waited on and taken by an
    :class:`InputLoop` (the executor leaves entities whose group cannot execute out of its wait set)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


@dataclass(frozen=True)
class Input:
    """One input subscription (``raw=True``) and what handles each of its messages (it gets the
    raw CDR bytes; :class:`InputLoop` hands it on to ``process`` as is)."""

    subscription: Any  # an rclpy Subscription (an untyped library)
    handle: Callable[[bytes], None]


class InputLoop:
    """Waits on the inputs' subscriptions and on ``timers`` in a thread. Each wake takes every
    queued message of every input and calls ``process(batch)`` with ``[(handle, raw), ...]`` in
    send order, then calls the callback of every timer that is due. ``timers``: ``(rclpy Timer,
    callback)`` pairs, the timers made in a :class:`TakenByInputLoop` group (their period may be
    changed while the loop runs: ``timer.timer_period_ns``)."""

    def __init__(self, context, inputs: Sequence[Input], process: Callable[[list], None],
                 timers: Sequence[tuple], on_error: Callable[[BaseException], None]):
        self._context = context
        self._inputs = list(inputs)
        self._timers = list(timers)
        self._process = process
        self._on_error = on_error
        self._stop = threading.Event()
        self._wake = GuardCondition(None, None, context=context)
        self._thread = threading.Thread(target=self._run, name="comanip inputs", daemon=True)
        self.batches = 0
        self.messages = 0

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """Ask the thread to end, wake it and wait for it."""
        self._stop.set()
        try:
            self._wake.trigger()
        except Exception:  # noqa: BLE001 - the context may be shut down already
            pass
        if self._thread.is_alive():
            self._thread.join(timeout)
        self._wake.destroy()

    def _run(self) -> None:
        subscriptions = [i.subscription for i in self._inputs]
        handles = [i.handle for i in self._inputs]
        with ExitStack() as held:  # the handles stay valid while the thread waits on them
            try:
                held.enter_context(self._context.handle)
                held.enter_context(self._wake.handle)
                for sub in subscriptions:
                    held.enter_context(sub.handle)
                for timer, _ in self._timers:
                    held.enter_context(timer.handle)
                # private rclpy API (see the module docstring): subscriptions, guard conditions, timers,
                # clients, services, events
                wait_set = _rclpy.WaitSet(len(subscriptions), 1, len(self._timers), 0, 0, 0, self._context.handle)
            except Exception as exc:  # noqa: BLE001 - a signal shut the context down as the loop started
                self._failed(exc)
                return
            takes = [(sub.handle.take_message, sub.msg_type, handle) for sub, handle in zip(subscriptions, handles)]
            timers = [(timer.handle, callback) for timer, callback in self._timers]
            while not self._stop.is_set() and self._context.ok():
                wait_set.clear_entities()
                for sub in subscriptions:
                    wait_set.add_subscription(sub.handle)
                for timer, _ in timers:
                    wait_set.add_timer(timer)
                wait_set.add_guard_condition(self._wake.handle)
                try:
                    wait_set.wait(WAIT_TIMEOUT_NS)
                except Exception as exc:  # noqa: BLE001 - the context was shut down while waiting
                    if self._stop.is_set() or not self._context.ok():
                        break
                    self._on_error(exc)
                    continue
                if self._stop.is_set():
                    break
                batch: list[tuple] = []  # (source time, order, handle, raw)
                for take, msg_type, handle in takes:
                    while True:
                        taken = take(msg_type, True)
                        if taken is None:
                            break
                        raw, info = taken
                        batch.append((info["source_timestamp"], len(batch), handle, raw))
                if batch:
                    if len(batch) > 1:
                        batch.sort()
                    self.batches += 1
                    self.messages += len(batch)
                    try:
                        self._process([(handle, raw) for _, _, handle, raw in batch])
                    except Exception as exc:  # noqa: BLE001 - the loop keeps serving
                        self._failed(exc)
                for timer, callback in timers:
                    if timer.is_timer_ready():
                        timer.call_timer()
                        try:
                            callback()
                        except Exception as exc:  # noqa: BLE001 - the loop keeps serving
                            self._failed(exc)

    def _failed(self, exc: BaseException) -> None:
        """An error of ``process`` or a timer's callback: reported, unless the context was shut
        down meanwhile (a publish then fails with "publisher's context is invalid": the shutdown,
        not an error; the loop ends at its next check)."""
        if self._stop.is_set() or not self._context.ok():
            return
        self._on_error(exc)


__all__ = ["Input", "InputLoop", "TakenByInputLoop", "WAIT_TIMEOUT_NS"]
