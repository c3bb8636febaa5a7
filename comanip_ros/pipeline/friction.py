"""The friction set beside the evaluations (``feasible_set: friction``).

The friction set (:attr:`~comanip_ros.feasible.evaluation.Evaluation.friction`) takes a few milliseconds of
LPs (Talos: about 4 ms for the horizontal projection, 1.4 ms for the level cut), too long for every
1 kHz cycle. It is evaluated at ``feasible_rate``: in the bag tools for every Nth sample, in the node
by :class:`FrictionWorker`, a process of its own (HiGHS keeps the GIL for the whole of each LP, so in a
thread it would delay the joint states by milliseconds), which always takes the latest state and
drops what it could not get to. It is handed the cycle's result with its contact dynamics
(:func:`portable_evaluation`) and computes none of its own: one dynamics per cycle, node and worker.

:class:`FrictionNumbers` is what the outputs, the diagnostics and the CSV read of one friction set.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import multiprocessing
import threading
import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..core.ellipsoid import Ellipsoid

#: Every this many friction sets the worker also computes the 3-D polytope (for the markers).
POLYTOPE_EVERY = 25


@dataclass
class FrictionNumbers:
    """What is read of one friction set (world frame; accelerations in m/s^2, areas in (m/s^2)^2).

    ``vertices``: the horizontal projection's vertices (n, 2), absolute; ``center``: ``cddot_vg`` (3,),
    which the drawings are relative to; ``empty`` with ``most_violated``, the contact that cannot be
    kept; ``polytope``: ``(vertices (m, 3), triangles (t, 3))`` when computed, else None.
    """

    area: float
    guaranteed_acceleration: float
    level_cut_area: float
    level_cut_guaranteed_acceleration: float
    empty: bool
    most_violated: str
    vertices: np.ndarray
    center: np.ndarray
    lp_count: int = 0
    polytope: Optional[tuple] = None
    # filled by whoever asked for it: the cycle it belongs to
    stamp: object = None
    now: float = -math.inf
    rotation: Optional[np.ndarray] = None  # world from output frame
    com: Optional[np.ndarray] = None  # the CoM in the output frame (m)

    def belongs_to(self, result) -> None:
        """Say which cycle these numbers are of: ``result`` (a ``CycleResult``): its stamp, time, output
        frame and CoM."""
        self.stamp, self.now, self.rotation, self.com = result.stamp, result.now, result.rotation, result.com


def friction_numbers(friction, polytope: bool = False) -> FrictionNumbers:
    """Read a :class:`~comanip_ros.feasible.friction.FrictionSet` (its LPs run here)."""
    if friction.empty:
        return FrictionNumbers(0.0, -math.inf, 0.0, -math.inf, True, friction.most_violated or "",
                               np.zeros((0, 2)), np.asarray(friction.center, dtype=float), friction.lp_count)
    h, cut = friction.horizontal, friction.level_cut
    numbers = FrictionNumbers(float(h.area), float(h.guaranteed_acceleration), float(cut.area),
                              float(cut.guaranteed_acceleration), False, "", np.asarray(h.vertices, dtype=float),
                              np.asarray(friction.center, dtype=float))
    if polytope:
        p = friction.polytope()
        numbers.polytope = (np.asarray(p.vertices, dtype=float), np.asarray(p.triangles, dtype=np.intp))
    numbers.lp_count = friction.lp_count
    return numbers


@dataclass
class FrictionRequest:
    """A cycle's state for the worker; ``request_id`` comes back with the numbers (what the cycle
    was stays with :class:`FrictionWorker`, which hands it back with them). ``evaluation``: the cycle's
    result (world frame, with its :class:`~comanip_ros.core.dynamics.ContactDynamics`, no callbacks), whose
    friction set the worker computes without computing the dynamics again (about 18 KB for Talos);
    None: the worker evaluates ``(q, v)`` itself."""
    q: np.ndarray
    v: np.ndarray
    contacts: tuple  # (frame, kind) pairs
    polytope: bool
    request_id: int = 0
    evaluation: object = None


def portable_evaluation(ellipsoid):
    """The world-frame ``ellipsoid`` as plain data for another process: the core's
    :class:`~comanip_ros.core.Ellipsoid` (its arrays and dynamics), without the analyzer an
    :class:`~comanip_ros.feasible.evaluation.Evaluation` refers to or the sets computed of it."""
    world = ellipsoid.world  # (which refers to no other: its copy's _world is None)
    return Ellipsoid(**{f.name: getattr(world, f.name) for f in dataclasses.fields(Ellipsoid)})


def _serve(connection, config, urdf_text: str) -> None:
    """The worker process: a pipeline's model and analyzer, then requests until the pipe closes.
    Ctrl-C (and a closed terminal's SIGHUP) reaches the whole process group: the node handles it and
    closes the pipe, which ends this. Sends ``("ready",)`` once the model is built, ``("failed", why)``
    when it cannot be, then ``("result", request_id, numbers or None, error)`` per request."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):  # (not on Windows)
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    from ..core import ManipulabilityAnalyzer, RobotModel  # (the core's: the worker asks for the friction set)
    from ..feasible.friction import analyzer_friction_set
    from .model import make_frictions, make_weighting

    try:
        robot = RobotModel.from_urdf(urdf_text, floating_base=config.floating_base,
                                     passive_joints=config.passive_joints, effort_limits=config.effort_limits)
        analyzer = ManipulabilityAnalyzer(robot, (), make_weighting(config, robot), frictions=make_frictions(config))
    except Exception as exc:  # noqa: BLE001 - reported to the node, which keeps serving
        connection.send(("failed", f"the model could not be built: {_one_line(exc)}"))
        return
    connection.send(("ready",))
    while True:
        try:
            request = connection.recv()
        except (EOFError, OSError):
            return
        if request is None:
            return
        try:
            if request.evaluation is not None:  # the cycle's dynamics, computed once by the node
                friction = analyzer_friction_set(analyzer, request.evaluation)
            else:
                friction = analyzer_friction_set(analyzer, analyzer.compute(request.q, request.v,
                                                                            contacts=request.contacts))
            numbers = friction_numbers(friction, request.polytope)
            connection.send(("result", request.request_id, numbers, ""))
        except Exception as exc:  # noqa: BLE001 - reported to the node, which keeps serving
            connection.send(("result", request.request_id, None, _one_line(exc)))


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"


def _ended(exitcode: Optional[int]) -> str:
    """How a process ended, as a person says it."""
    if exitcode is None:
        return "it is not known how"
    if exitcode < 0:
        try:
            import signal

            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


class FrictionWorker:
    """Friction sets computed in a process of its own (spawned: the node's DDS threads must not be
    forked), one request at a time: :meth:`submit` is refused while one is being computed, so the
    worker always works on a recent state.

    Nothing here blocks its caller: the process is started by this object's thread (a spawn takes
    seconds: the child imports the package before it reads its arguments), which then takes the
    results. Each result goes to ``on_result(meta, numbers, error)``, from that thread, with the
    ``meta`` given to :meth:`submit` for that very request (the cycle it belongs to travels with the
    request, never read from elsewhere); the worker takes no new request before ``on_result``
    returned.

    :attr:`state` says where it is: ``starting``, ``ready``, ``failed`` (:attr:`failure` says why:
    the process ended, or could not build the model) or ``closed``. A stopped or hung process is
    seen as :meth:`overdue`. Whoever owns it replaces a failed or overdue worker (:meth:`close`
    ends any process, a stopped one too, within about a second)."""

    def __init__(self, config, urdf_text: str, on_result):
        context = multiprocessing.get_context("spawn")
        self._connection, self._child = context.Pipe()
        self._process = context.Process(target=_serve, args=(self._child, config, urdf_text),
                                        name="comanip friction", daemon=True)
        self._on_result = on_result
        self._lock = threading.Lock()
        self._pending: Optional[tuple] = None  # (request id, meta, time sent: monotonic s)
        self._next_id = 0
        self._closing = threading.Event()
        self._started = threading.Event()
        self.urdf_text = urdf_text
        self.state = "starting"
        self.failure = ""
        self.created = time.monotonic()
        self.ready_since: Optional[float] = None  # monotonic s
        self.results = 0
        self._thread = threading.Thread(target=self._run, name="comanip friction results", daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        return self._pending is not None

    def submit(self, q: np.ndarray, v: np.ndarray, contacts: tuple, meta, evaluation=None) -> bool:
        """Send a state (copied) unless the worker is not ready or one is being computed; True when
        sent. ``meta`` comes back with its result. ``evaluation``: the cycle's ellipsoid, whose dynamics
        the worker then uses (:func:`portable_evaluation`) instead of evaluating ``(q, v)`` again."""
        with self._lock:
            if self.state != "ready" or self._pending is not None:
                return False
            request_id = self._next_id
            self._next_id += 1
            self._pending = (request_id, meta, time.monotonic())
        request = FrictionRequest(np.array(q), np.array(v), tuple((c.frame, c.kind) for c in contacts),
                                  request_id % POLYTOPE_EVERY == 0, request_id,
                                  None if evaluation is None else portable_evaluation(evaluation))
        try:
            self._connection.send(request)
        except (OSError, ValueError):
            with self._lock:
                self._pending = None
            return False
        return True

    def overdue(self, now: float, timeout: float) -> float:
        """How long (s) the request in flight has waited beyond ``timeout`` (0: none is overdue);
        ``now``: ``time.monotonic()``."""
        pending = self._pending
        if pending is None:
            return 0.0
        waited = now - pending[2]
        return waited if waited > timeout else 0.0

    def _run(self) -> None:
        try:
            self._process.start()
        except Exception as exc:  # noqa: BLE001 - (out of memory, no interpreter ...)
            self._fail(f"the worker process could not be started: {_one_line(exc)}")
            return
        finally:
            self._child.close()
            self._started.set()
        if self._closing.is_set():  # closed while it was starting
            self._stop_process()
            return
        while True:
            try:
                message = self._connection.recv()
            except (EOFError, OSError):
                break
            if message[0] == "ready":
                with self._lock:
                    if self.state == "starting":
                        self.state, self.ready_since = "ready", time.monotonic()
            elif message[0] == "failed":
                self.failure = message[1]
            else:
                self._take(*message[1:])
        # The process ended (or the pipe was closed by close()): reap it, say why.
        self._process.join(1.0)
        if not self._closing.is_set():
            self._fail(self.failure or f"the friction worker process ended ({_ended(self._process.exitcode)})")

    def _take(self, request_id: int, numbers, error: str) -> None:
        with self._lock:
            pending = self._pending
        if pending is None or pending[0] != request_id:
            return  # a request given up on (overdue): its cycle is gone
        self.results += 1
        try:
            self._on_result(pending[1], numbers, error)
        except Exception as exc:  # noqa: BLE001 - the thread keeps taking results
            logging.getLogger("comanip_ros").error("friction set: its result could not be taken: %s", _one_line(exc))
        finally:
            with self._lock:
                if self._pending is pending:
                    self._pending = None

    def _fail(self, why: str) -> None:
        with self._lock:
            if self.state != "closed":
                self.state, self.failure = "failed", why

    def close(self, wait: float = 1.0) -> None:
        """End the worker: ask, then terminate, then kill (a stopped process takes only SIGKILL),
        and reap it. Returns within about 2 ``wait`` + 0.5 s whatever the process's state. A process
        still starting is waited for up to ``wait`` (its start returns once the child is spawned), so
        that none is left to outlive the close; past that, this object's thread ends it once its start
        returns."""
        with self._lock:
            self.state = "closed"
            self._pending = None
        self._closing.set()
        if not self._started.wait(wait):
            return  # _run ends it when the start returns
        try:
            self._connection.send(None)
        except (OSError, ValueError):
            pass
        self._stop_process(wait)
        self._thread.join(0.5)  # it sees the pipe's end and returns
        self._connection.close()

    def _stop_process(self, wait: float = 1.0) -> None:
        process = self._process
        if process.pid is None:
            return
        process.join(wait / 3)
        for end in (process.terminate, process.kill):
            if process.exitcode is not None:
                break
            end()
            process.join(wait / 3)


__all__ = ["FrictionNumbers", "FrictionRequest", "FrictionWorker", "POLYTOPE_EVERY", "friction_numbers",
           "portable_evaluation"]
