"""The friction worker's supervision without ROS (pipeline/friction_supervisor.py), on real worker
processes: a served set is the core's own, a result of an earlier generation is dropped, a killed
worker is replaced at once and then after a back-off, a stopped (SIGSTOP) worker is replaced once it
is overdue and killed when retired, a worker that does not start in time is replaced.

Truth: the core's friction set computed in this process, and the processes themselves (psutil).
"""

from __future__ import annotations

import os
import signal
import threading
import time

import psutil
import pytest

from comanip_ros import ManipulabilityAnalyzer
from comanip_ros.core.robots import PRESETS
from comanip_ros.pipeline import BalancePipeline, PipelineConfig
from comanip_ros.pipeline.friction_supervisor import FRICTION_BACKOFF, FrictionSupervisor, friction_timeout
from comanip_ros.pipeline.model_state import NoModel
from messages import T, joint_state_of

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs POSIX signals (SIGSTOP)")

TALOS_URDF = "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf"
FEET = ("left_sole_link", "right_sole_link")
START = 180.0  # s a worker may take to start on a loaded machine (a spawn imports the package)


@pytest.fixture(scope="module")
def talos_cycle():
    """A pipeline with the Talos model (friction set selected) and one evaluated cycle."""
    robot = PRESETS["talos"].load()
    q = PRESETS["talos"].standing_configuration(robot)
    config = PipelineConfig.from_parameters({"urdf_path": TALOS_URDF, "contacts": list(FEET), "feasible_set": "friction",
                                             "contact": {f: {"kind": "surface", "source": "always"} for f in FEET}})
    pipeline = BalancePipeline(config, T)
    result = pipeline.on_joint_state(joint_state_of(robot, q), 0.0, messages=False)
    assert result is not None
    truth = ManipulabilityAnalyzer(robot, list(PRESETS["talos"].contacts)).compute(q).friction.horizontal.area
    return pipeline, result, truth


class Results:
    """What the supervisor's workers hand back, from their threads."""

    def __init__(self):
        self.got: list = []
        self.arrived = threading.Event()

    def __call__(self, meta, numbers, error):
        self.got.append((meta, numbers, error))
        self.arrived.set()


def until(condition, timeout: float, step: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(step)
    return condition()


def worker_processes() -> list:
    """This process's friction workers still running (not zombies)."""
    found = []
    for p in psutil.Process().children(recursive=True):
        try:
            if p.status() != psutil.STATUS_ZOMBIE and "spawn_main" in " ".join(p.cmdline()):  # (not the resource tracker)
                found.append(p)
        except psutil.NoSuchProcess:
            pass
    return found


def ready_worker(supervisor: FrictionSupervisor, config, known: set) -> psutil.Process:
    """Wait for the worker to be ready (supervising meanwhile) and return its process, a new one."""
    assert until(lambda: supervisor.supervise(config) is None and supervisor.state == "ready", START), supervisor.state
    new = until(lambda: [p for p in worker_processes() if p.pid not in known], 10.0)
    assert len(new) == 1, new
    known.add(new[0].pid)
    return new[0]


@pytest.fixture
def supervisor():
    results = Results()
    made = FrictionSupervisor(results)
    made.results = results
    yield made
    made.close()
    assert until(lambda: not worker_processes(), 10.0), worker_processes()


def test_a_worker_serves_its_cycles_set_and_an_earlier_generation_is_dropped(talos_cycle, supervisor):
    pipeline, result, truth = talos_cycle
    assert supervisor.state == ""
    supervisor.update(pipeline.model, pipeline.config)
    assert supervisor.state == "starting"
    assert not supervisor.submit(result)  # not ready yet: refused, not queued
    ready_worker(supervisor, pipeline.config, set())
    assert supervisor.submit(result)
    assert supervisor.results.arrived.wait(60.0)
    meta, numbers, error = supervisor.results.got[0]
    assert error == "" and meta.cycle is result and supervisor.accepts(meta)
    assert numbers.area == pytest.approx(truth, rel=1e-4)  # (the LP polygon's refinement tolerance)
    supervisor.update(NoModel(), pipeline.config)  # the model gone: no worker, what came before dropped
    assert supervisor.state == "" and supervisor.worker is None and not supervisor.accepts(meta)


def test_a_killed_worker_is_replaced_at_once_then_after_a_back_off(talos_cycle, supervisor):
    pipeline, _, _ = talos_cycle
    config, known = pipeline.config, set()
    supervisor.update(pipeline.model, config)
    first = ready_worker(supervisor, config, known)
    generation = supervisor.generation
    os.kill(first.pid, signal.SIGKILL)
    message = until(lambda: supervisor.supervise(config), 10.0)
    assert message == "friction set: the friction worker process ended (killed by SIGKILL); a new worker started"
    assert supervisor.state == "starting" and supervisor.generation == generation + 1
    second = ready_worker(supervisor, config, known)
    os.kill(second.pid, signal.SIGKILL)
    message = until(lambda: supervisor.supervise(config), 10.0)
    assert message.endswith(f"failure 2 in a row, a new worker in {FRICTION_BACKOFF[0]:.0f} s"), message
    killed_at = time.monotonic()
    assert supervisor.state == "restarting" and supervisor.worker is None
    assert supervisor.supervise(config) is None and supervisor.worker is None  # not before the back-off
    assert until(lambda: supervisor.supervise(config) is None and supervisor.worker is not None, 5.0)
    assert time.monotonic() - killed_at >= FRICTION_BACKOFF[0] - 0.05
    assert supervisor.state == "starting"


def test_a_stopped_worker_is_replaced_once_overdue_and_killed(talos_cycle, supervisor):
    pipeline, result, _ = talos_cycle
    config, known = pipeline.config, set()
    supervisor.update(pipeline.model, config)
    stopped = ready_worker(supervisor, config, known)
    stopped.send_signal(signal.SIGSTOP)
    asked = time.monotonic()
    assert supervisor.submit(result)
    message = until(lambda: supervisor.supervise(config), friction_timeout(config.feasible_rate) + 10.0)
    assert time.monotonic() - asked >= friction_timeout(config.feasible_rate)
    assert "gave no result for" in message and "(stopped or hung); a new worker started" in message, message
    assert until(lambda: not stopped.is_running() or stopped.status() == psutil.STATUS_ZOMBIE, 10.0)  # retired: killed
    assert not supervisor.results.got  # the stopped worker's request never answered
    ready_worker(supervisor, config, known)
    assert supervisor.submit(result) and supervisor.results.arrived.wait(60.0)
    assert supervisor.accepts(supervisor.results.got[0][0])


def test_a_worker_that_does_not_start_in_time_is_replaced(talos_cycle):
    pipeline, _, _ = talos_cycle
    supervisor = FrictionSupervisor(Results(), startup_timeout=0.2)
    try:
        supervisor.update(pipeline.model, pipeline.config)
        time.sleep(0.3)  # a spawn, an import of the package and a model take longer than that
        message = supervisor.supervise(pipeline.config)
        assert message == "friction set: the friction worker did not start within 0 s; a new worker started"
        assert supervisor.state == "starting" and supervisor.failures == 1
    finally:
        supervisor.close()
    assert until(lambda: not worker_processes(), 15.0), worker_processes()
