"""The friction worker's life (``feasible_set: friction``): started, watched, replaced, retired.

:class:`FrictionSupervisor` owns the node's :class:`~.friction.FrictionWorker`: one while the
friction set is selected and a model is loaded (a new one for a new model), none otherwise. Every
request carries the supervisor's *generation*; a result of an earlier one (another feasible set,
model or worker since) is not :meth:`~FrictionSupervisor.accepts`-ed. A worker that ended (killed,
crashed), did not start in time, or gives no result for much longer than its period (stopped, hung)
is replaced: at once the first time, then after a back-off doubling while it keeps failing.

ROS-free: the node calls :meth:`~FrictionSupervisor.update` when the model or ``feasible_set``
changes, :meth:`~FrictionSupervisor.supervise` every :data:`FRICTION_SUPERVISION_PERIOD`, and reports
what it returns. Nothing here waits for a process: workers start and end beside the caller's work.
"""

from __future__ import annotations

import threading
import time
from typing import Callable, NamedTuple, Optional

from ..core.feasible_set import FeasibleSet
from .config import PipelineConfig
from .friction import FrictionWorker
from .model_state import LoadedModel, NoModel

#: s between two looks at the friction worker (is it alive, does it answer, is a new one due)
FRICTION_SUPERVISION_PERIOD = 0.1
#: s a friction request may take (or feasible_rate periods, if more) before its worker counts as hung
FRICTION_TIMEOUT = 2.0
FRICTION_TIMEOUT_PERIODS = 20
#: s a friction worker may take to start (spawn an interpreter, import the package, build the model)
FRICTION_STARTUP_TIMEOUT = 60.0
#: s before the second and later restarts of a friction worker that keeps failing: doubled each time
#: up to the last; a worker that served for FRICTION_BACKOFF_RESET s starts the count anew.
FRICTION_BACKOFF = (1.0, 30.0)
FRICTION_BACKOFF_RESET = 30.0


class FrictionMeta(NamedTuple):
    """What travels with a request and comes back with its result: the generation it was made in
    and the cycle (a :class:`~.pipeline.CycleResult`) it belongs to."""

    generation: int
    cycle: object


def friction_timeout(feasible_rate: float) -> float:
    """s a request may wait for its result before its worker counts as stopped or hung."""
    return max(FRICTION_TIMEOUT, FRICTION_TIMEOUT_PERIODS / feasible_rate)


class FrictionSupervisor:
    """The friction worker of a node: ``on_result(meta, numbers, error)`` is called from the worker's
    thread with each result (check :meth:`accepts` under the caller's own lock before using it).

    ``startup_timeout`` (s): how long a worker may take to start (tests make it short)."""

    def __init__(self, on_result: Callable, startup_timeout: float = FRICTION_STARTUP_TIMEOUT):
        self.on_result = on_result
        self.startup_timeout = startup_timeout
        self.worker: Optional[FrictionWorker] = None
        self.generation = 0
        self.failures = 0  # in a row
        self._lock = threading.Lock()  # the worker's life (never held while calling out)
        self._wanted = False  # feasible_set friction and a model loaded, as of the last update
        self._urdf_text = ""
        self._restart_at = 0.0  # time.monotonic() of the next start
        self._retiring: list[threading.Thread] = []  # workers being closed beside the caller's work

    @property
    def state(self) -> str:
        """The worker's state for the diagnostics: ``starting``, ``ready``, ``failed``, ``closed``,
        ``restarting`` (none, a new one is due), or '' (none wanted)."""
        worker = self.worker
        if worker is None:
            return "restarting" if self._wanted else ""
        return worker.state

    def update(self, model: NoModel | LoadedModel, config: PipelineConfig) -> None:
        """A worker while ``config.feasible_set`` is friction and ``model`` is loaded (a new one for
        another URDF), none otherwise. What is in flight belongs to the state before: dropped."""
        with self._lock:
            self.generation += 1
            self._wanted = model.loaded and config.feasible_set == FeasibleSet.FRICTION
            self._urdf_text = model.text
            worker = self.worker
            if worker is not None and (not self._wanted or worker.urdf_text != model.text):
                self.worker = None
                self._retire(worker)
            if self._wanted and self.worker is None:
                self.failures, self._restart_at = 0, 0.0
                self._start(config)

    def submit(self, result) -> bool:
        """Ask the worker for the friction set of ``result`` (a CycleResult), handing it the cycle's
        dynamics (the worker evaluates nothing again); False when there is no ready, idle worker (the
        request is not sent)."""
        worker = self.worker
        return worker is not None and worker.submit(result.ellipsoid.q, result.ellipsoid.v, result.contacts,
                                                    FrictionMeta(self.generation, result), result.ellipsoid)

    def accepts(self, meta: FrictionMeta) -> bool:
        """Whether a result with ``meta`` belongs to the current generation (else it is dropped)."""
        return meta.generation == self.generation

    def supervise(self, config: PipelineConfig, now: Optional[float] = None) -> Optional[str]:
        """Look at the worker (``now``: ``time.monotonic()``); replace a failed, stalled or hung one,
        or start the one a back-off delayed. Returns what went wrong, for the log and the
        diagnostics, or None. ``config``: the parameters in force (the timeout's feasible_rate; a
        new worker's model options)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            worker = self.worker
            if worker is None:
                if self._wanted and self.failures and now >= self._restart_at:
                    self._start(config)
                return None
            why = ""
            if worker.state == "failed":
                why = worker.failure
            elif worker.state == "starting" and now - worker.created > self.startup_timeout:
                why = f"the friction worker did not start within {self.startup_timeout:.0f} s"
            else:
                late = worker.overdue(now, friction_timeout(config.feasible_rate))
                if late:
                    why = f"the friction worker gave no result for {late:.1f} s (stopped or hung)"
            if not why:
                if worker.results and worker.ready_since is not None and \
                        now - worker.ready_since > FRICTION_BACKOFF_RESET:
                    self.failures = 0
                return None
            self.failures += 1
            first, last = FRICTION_BACKOFF
            delay = 0.0 if self.failures == 1 else min(last, first * 2 ** (self.failures - 2))
            self._restart_at = now + delay
            self.generation += 1
            self.worker = None
            self._retire(worker)
            if delay == 0.0:
                self._start(config)
        return f"friction set: {why}; " + ("a new worker started" if delay == 0.0 else
                                           f"failure {self.failures} in a row, a new worker in {delay:.0f} s")

    def close(self, wait: float = 1.5) -> None:
        """End the worker and wait (up to ``wait`` s each) for those being retired: within about
        3 s whatever their state (a stopped or hung one is killed)."""
        with self._lock:
            worker, self.worker = self.worker, None
            retiring, self._retiring = self._retiring, []
            self._wanted = False
        if worker is not None:
            worker.close()
        for thread in retiring:
            thread.join(wait)

    def _start(self, config: PipelineConfig) -> None:
        self.worker = FrictionWorker(config, self._urdf_text, self.on_result)

    def _retire(self, worker: FrictionWorker) -> None:
        """Close ``worker`` in a thread of its own (it may take a second: a stopped one is killed)."""
        self._retiring = [t for t in self._retiring if t.is_alive()]
        thread = threading.Thread(target=worker.close, name="comanip friction close", daemon=True)
        thread.start()
        self._retiring.append(thread)


__all__ = ["FRICTION_BACKOFF", "FRICTION_BACKOFF_RESET", "FRICTION_STARTUP_TIMEOUT", "FRICTION_SUPERVISION_PERIOD",
           "FRICTION_TIMEOUT", "FRICTION_TIMEOUT_PERIODS", "FrictionMeta", "FrictionSupervisor", "friction_timeout"]
