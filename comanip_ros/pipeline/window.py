"""The counters of the cycles: what the pipeline counts every cycle, and their frozen copy.

The pipeline's parts (:mod:`.inputs`, :mod:`.evaluation`) count into one :class:`Tally`: the
diagnostics window's :class:`Window`, the totals since the start and the last rejection. The
diagnostics judge a :class:`WindowCounts`, the window's frozen copy taken into a
:class:`~.snapshot.PipelineSnapshot`, and the pipeline then resets the window.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, Optional

#: Which diagnostic status reports the rejections of each reason (the rest: joint_states).
REJECTION_INPUTS = {"contact": "contacts", "base": "base orientation", "description": "model",
                    "contact_unknown": "contacts"}
#: The reason of a joint_states sample not evaluated because a contact source was never heard from.
CONTACT_UNKNOWN = "contact_unknown"


@dataclass(frozen=True, slots=True)
class WindowCounts:
    """A window's counters at one moment (times in s)."""

    start: Optional[float]
    joint_states: int
    evaluations: int
    rate_skipped: int
    nonfinite: int
    rejected: Mapping[str, int]  # per reason
    last_error: Mapping[str, str]  # per input (REJECTION_INPUTS)
    clock_jump: str
    eval_time_sum: float
    eval_time_max: float

    def rejected_of(self, input_name: str) -> Counter:
        """The rejections counted under one input's diagnostic status."""
        return Counter({k: n for k, n in self.rejected.items()
                        if REJECTION_INPUTS.get(k, "joint_states") == input_name})


class Window:
    """The counters since the window's start, which the pipeline counts every cycle and resets
    after each diagnostics (:meth:`~.pipeline.BalancePipeline.diagnostics`)."""

    def __init__(self) -> None:
        self.start: Optional[float] = None
        self.reset(None)

    def reset(self, now: Optional[float]) -> None:
        """Every counter to zero, the window starting at ``now`` (s; None: not yet)."""
        self.start = now
        self.joint_states = 0
        self.evaluations = 0
        self.rate_skipped = 0
        self.nonfinite = 0
        self.rejected: Counter = Counter()
        self.last_error: dict[str, str] = {}  # per input (REJECTION_INPUTS)
        self.clock_jump = ""  # a backward clock jump in this window
        self.eval_time_sum = 0.0
        self.eval_time_max = 0.0

    def rejected_of(self, input_name: str) -> Counter:
        """The rejections counted under one input's diagnostic status."""
        return self.counts().rejected_of(input_name)

    def counts(self) -> WindowCounts:
        """A frozen copy of the counters (the window goes on counting and is reset)."""
        return WindowCounts(self.start, self.joint_states, self.evaluations, self.rate_skipped, self.nonfinite,
                            MappingProxyType(dict(self.rejected)), MappingProxyType(dict(self.last_error)),
                            self.clock_jump, self.eval_time_sum, self.eval_time_max)


class Tally:
    """Every count of the cycles: the diagnostics :attr:`window`'s, the :attr:`totals` since the
    start (``joint_states``, ``evaluations``, ``rejected_<reason>``, ``rate_skipped``,
    ``clock_jumps``) and the last rejection (:attr:`last_error`, :attr:`last_reason`: why the last
    sample was not evaluated)."""

    def __init__(self) -> None:
        self.window = Window()
        self.totals: Counter = Counter()
        self.last_error = ""
        self.last_reason = ""

    def joint_states(self, n: int = 1) -> None:
        """``n`` joint_states samples taken."""
        self.window.joint_states += n
        self.totals["joint_states"] += n

    def reject(self, reason: str, message: str) -> None:
        """A sample or message refused for ``reason`` (the diagnostics' status of its input:
        :data:`REJECTION_INPUTS`), ``message`` saying why."""
        self.window.rejected[reason] += 1
        self.totals[f"rejected_{reason}"] += 1
        if reason != CONTACT_UNKNOWN:  # the contacts status names the silent sources; it keeps the messages' text
            self.window.last_error[REJECTION_INPUTS.get(reason, "joint_states")] = message
        self.last_error = message
        self.last_reason = reason

    def rate_skipped(self) -> None:
        """A sample skipped by ``max_rate``."""
        self.window.rate_skipped += 1
        self.totals["rate_skipped"] += 1
        self.last_reason = "max_rate"

    def evaluated(self, elapsed: float) -> None:
        """An evaluation that took ``elapsed`` s."""
        w = self.window
        w.evaluations += 1
        w.eval_time_sum += elapsed
        w.eval_time_max = max(w.eval_time_max, elapsed)
        self.totals["evaluations"] += 1


__all__ = ["CONTACT_UNKNOWN", "REJECTION_INPUTS", "Tally", "Window", "WindowCounts"]
