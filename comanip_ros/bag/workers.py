"""The worker processes of ``comanip analyze --jobs N``: each builds its own pipeline from the same URDF
and parameters and evaluates the blocks it is sent (:func:`~comanip_ros.bag.evaluation.evaluate_block`),
so each sample gets what it would get in this process.

:func:`start_pool` starts them (spawned: no fork of Pinocchio state), :func:`end_pool_now` ends a
pool's workers at once (an error, a signal; also the fleet's pool of bags, fleet.py).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import signal
import threading
import time
from dataclasses import replace
from typing import Optional

import numpy as np

from ..conversion.messages import MessageTypes
from ..pipeline import BalancePipeline, PipelineConfig
from ..pipeline.base import BaseState
from .evaluation import evaluate_block

_WORKER: dict = {}  # this worker's pipeline


def _watch_parent(parent: int) -> None:
    """A worker ends itself once the process that started it is gone (killed, say): it must not
    live on holding that process's pipes (a reader of its output would wait for ever)."""
    while os.getppid() == parent:
        time.sleep(0.25)
    os._exit(1)


def _worker_init(config: PipelineConfig, urdf: str) -> None:
    from rosbags.typesys import Stores, get_typestore

    # Ctrl-C reaches the whole process group: the parent handles it and ends the workers.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), name="comanip-parent-watch", daemon=True).start()

    _WORKER["pipeline"] = BalancePipeline(replace(config, robot_description=urdf, urdf_path=""),
                                          MessageTypes.from_rosbags(get_typestore(Stores.ROS2_JAZZY)))


def evaluate_in_worker(q: np.ndarray, v: np.ndarray, sets: list, set_index: list, rotations: np.ndarray,
                       nows: list, friction: Optional[list] = None):
    """:func:`~comanip_ros.bag.evaluation.evaluate_block` of a block sent compactly: the distinct
    contact sets and each sample's index into them; of the base state only its rotation, all that an
    evaluation reads of it."""
    contacts = [sets[i] for i in set_index]
    bases = [BaseState(rotation=R) for R in rotations]
    return evaluate_block(_WORKER["pipeline"], q, v, contacts, bases, [None] * len(nows), nows, friction)


def start_pool(workers: int, config: PipelineConfig, urdf: str) -> concurrent.futures.ProcessPoolExecutor:
    """``workers`` worker processes, each with a pipeline of ``config`` and the URDF text ``urdf``."""
    context = multiprocessing.get_context("spawn")  # no fork of Pinocchio state
    # An executor, not a Pool: a worker that dies raises BrokenProcessPool instead of hanging.
    return concurrent.futures.ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_init,
                                                  initargs=(config, urdf))


def end_pool_now(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """End a process pool's workers at once, without waiting for what they are on (an error, a
    signal), and the pool with them (also the fleet's pool of bags, fleet.py)."""
    # A block may still be on its way to the workers: the call queue's feeder thread then blocks
    # on a full pipe nobody reads any more, and the executor's manager thread, which notices the
    # workers' end at once, would wait for it forever (Python 3.11.2's concurrent.futures): the
    # queue is to go without that thread, said before the workers end.
    call_queue = getattr(pool, "_call_queue", None)  # private, as _processes
    if call_queue is not None:
        call_queue.cancel_join_thread()
    # Ended first, before the executor lets its queues go: a worker still starting would find
    # their semaphores gone and print a traceback.
    processes = list((getattr(pool, "_processes", None) or {}).values())  # private, but in 3.8 to 3.14
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5.0)
    # The workers gone, the executor's manager thread sees them end and stops: wait for it, or
    # its wake-up pipe is written after it closed, at interpreter exit (an ignored exception).
    pool.shutdown(wait=True, cancel_futures=True)


__all__ = ["end_pool_now", "evaluate_in_worker", "start_pool"]
