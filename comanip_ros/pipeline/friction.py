"""The friction set beside the evaluations (``feasible_set: friction``).

The friction set (:attr:`~comanip_ros.core.ellipsoid.Ellipsoid.friction`) takes a few milliseconds of
LPs (Talos: about 4 ms for the horizontal projection, 1.4 ms for the level cut), too long for every
1 kHz cycle. It is evaluated at ``feasible_rate``: in the bag tools for every Nth sample, in the node
by :class:`FrictionWorker`, a process of its own (HiGHS keeps the GIL for the whole of each LP, so in a
thread it would delay the joint states by milliseconds), which always takes the latest state and
drops what it could not get to.

:class:`FrictionNumbers` is what the outputs, the diagnostics and the CSV read of one friction set.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import threading
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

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


def friction_numbers(friction, polytope: bool = False) -> FrictionNumbers:
    """Read a :class:`~comanip_ros.core.friction.FrictionSet` (its LPs run here)."""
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
    """A cycle's state for the worker; ``meta`` comes back with the numbers."""

    q: np.ndarray
    v: np.ndarray
    contacts: tuple  # (frame, kind) pairs
    polytope: bool
    meta: dict = field(default_factory=dict)


def _serve(connection, config, urdf_text: str) -> None:
    """The worker process: a pipeline's model and analyzer, then requests until the pipe closes.
    Ctrl-C (and a closed terminal's SIGHUP) reaches the whole process group: the node handles it and
    closes the pipe, which ends this."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):  # (not on Windows)
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    from ..core import ManipulabilityAnalyzer, RobotModel
    from .pipeline import make_frictions, make_weighting

    robot = RobotModel.from_urdf(urdf_text, floating_base=config.floating_base, passive_joints=config.passive_joints,
                                 effort_limits=config.effort_limits)
    analyzer = ManipulabilityAnalyzer(robot, (), make_weighting(config, robot), frictions=make_frictions(config))
    while True:
        try:
            request = connection.recv()
        except (EOFError, OSError):
            return
        if request is None:
            return
        try:
            e = analyzer.compute(request.q, request.v, contacts=request.contacts)
            numbers = friction_numbers(e.friction, request.polytope)
            connection.send((request.meta, numbers, ""))
        except Exception as exc:  # noqa: BLE001 - reported to the node, which keeps serving
            connection.send((request.meta, None, f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"))


class FrictionWorker:
    """Friction sets computed in a process of its own (spawned: the node's DDS threads must not be
    forked), one request at a time: :meth:`submit` is refused while one is being computed, so the
    worker always works on a recent state. Results come to ``on_result(meta, numbers, error)`` from a
    thread of this object's."""

    def __init__(self, config, urdf_text: str, on_result):
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child, config, urdf_text), name="comanip friction",
                                        daemon=True)
        self._process.start()
        child.close()
        self._busy = threading.Event()
        self._on_result = on_result
        self._count = 0
        self.urdf_text = urdf_text
        self._receiver = threading.Thread(target=self._receive, name="comanip friction results", daemon=True)
        self._receiver.start()

    @property
    def busy(self) -> bool:
        return self._busy.is_set()

    def submit(self, q: np.ndarray, v: np.ndarray, contacts: tuple, meta: dict) -> bool:
        """Send a state (copied) unless one is being computed; True when sent."""
        if self._busy.is_set() or not self._process.is_alive():
            return False
        self._busy.set()
        polytope = self._count % POLYTOPE_EVERY == 0
        self._count += 1
        try:
            self._connection.send(FrictionRequest(np.array(q), np.array(v), tuple((c.frame, c.kind) for c in contacts),
                                                  polytope, meta))
        except (OSError, ValueError):
            self._busy.clear()
            return False
        return True

    def _receive(self) -> None:
        while True:
            try:
                meta, numbers, error = self._connection.recv()
            except (EOFError, OSError):
                return
            self._busy.clear()
            try:
                self._on_result(meta, numbers, error)
            except Exception as exc:  # noqa: BLE001 - the thread keeps taking results
                logging.getLogger("comanip_ros").error("friction set: its result could not be taken: %s: %s",
                                                       type(exc).__name__, " ".join(str(exc).split())[:300])

    def close(self) -> None:
        try:
            self._connection.send(None)
        except (OSError, ValueError):
            pass
        self._process.join(2.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(2.0)
        self._connection.close()
        self._receiver.join(2.0)


__all__ = ["FrictionNumbers", "FrictionRequest", "FrictionWorker", "POLYTOPE_EVERY", "friction_numbers"]
