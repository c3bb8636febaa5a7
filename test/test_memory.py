"""A node runs for a shift: what it does per message must not grow its memory.

These drive tens of thousands of cycles through what ``comanip_node`` does per input message, without
ROS: the raw CDR decoders, the pipeline (contacts, base from the contacts, the evaluation, the
feasible set), the output encoder, and at their rates the markers and the diagnostics. Growth is
measured where it happens, exactly: the C heap's bytes in use (glibc's ``mallinfo2``: what Pinocchio,
eigenpy and numpy allocate, which tracemalloc does not see; eigenpy's quaternion-from-matrix
constructor leaked 80 B a call there, 0.3 GB an hour at 1 kHz) and Python's allocated blocks. The
resident set would hide a leak for the first tens of thousands of cycles, in the heap's free pages.
``benchmarks/soak_node.py`` measures the real node under ROS for minutes.
"""

from __future__ import annotations

import ctypes
import sys

import numpy as np
import pytest
from messages import TYPESTORE, T, joint_state_of, serialize, wrench

from comanip_ros.conversion.cdr import JointStateDecoder, ValueDecoder
from comanip_ros.conversion.encode import CycleEncoder
from comanip_ros.pipeline import BalancePipeline, PipelineConfig

TALOS_URDF = "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf"
FEET = ("left_sole_link", "right_sole_link")
#: cycles measured after the warm-up
CYCLES = 20_000
#: C-heap bytes a cycle may add on average (the leak found was 80; a steady state adds none)
ALLOWED_BYTES_PER_CYCLE = 4.0
#: Python blocks (objects) the whole run may add: a per-cycle append would add CYCLES
ALLOWED_BLOCKS = 2_000


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks",
                 "keepcost")]


def _heap_in_use():
    """A function giving the C heap's bytes in use (glibc), or None where there is no mallinfo2."""
    try:
        libc = ctypes.CDLL(None)
        mallinfo2 = libc.mallinfo2
    except (OSError, AttributeError):
        return None
    mallinfo2.restype = _MallInfo2

    def in_use() -> int:
        info = mallinfo2()
        return info.uordblks + info.hblkhd  # small chunks in use + the mmap-ed large ones

    return in_use


HEAP_IN_USE = _heap_in_use()


def _driver(feasible_set: str):
    """One node cycle per call: two wrench contacts (the right foot lifted and put down every 500
    cycles, so the contact layout changes), the joint state, its outputs encoded; markers at 30 Hz
    and diagnostics at 1 Hz of the 1 kHz stream."""
    params = {"urdf_path": TALOS_URDF, "contacts": list(FEET), "feasible_set": feasible_set,
              "contact": {f: {"kind": "surface", "source": "wrench", "topic": f"{f}_ft", "force_on": 60.0,
                              "force_off": 30.0} for f in FEET}}
    pipeline = BalancePipeline(PipelineConfig.from_parameters(params), T)
    robot = pipeline.robot
    from comanip_ros.core.robots import PRESETS

    q0 = PRESETS["talos"].standing_configuration(robot)
    rng = np.random.default_rng(7)
    joint_decoder = JointStateDecoder(TYPESTORE)
    wrench_decoder = ValueDecoder(TYPESTORE, "geometry_msgs/msg/WrenchStamped")
    encoder = CycleEncoder(pipeline.frame_id)
    states = [serialize(joint_state_of(robot, q0, v=0.05 * rng.normal(size=robot.nv), t=1000.0 + 0.001 * k))
              for k in range(20)]
    loaded, lifted = serialize(wrench(400.0)), serialize(wrench(5.0))
    evaluated = [0]

    def cycle(k: int) -> None:
        now = 0.001 * k
        pipeline.on_contact_value(FEET[0], wrench_decoder.decode(loaded), now)
        right = lifted if (k // 500) % 2 else loaded
        pipeline.on_contact_value(FEET[1], wrench_decoder.decode(right), now)
        result = pipeline.on_joint_state(joint_decoder.decode(states[k % len(states)]), now, messages=False)
        if result is not None:
            evaluated[0] += 1
            encoder.cycle(result)
            if feasible_set == "torque":
                encoder.feasible(result, 0.002)
        if k % 33 == 0:
            pipeline.marker_set(now)
        if k % 1000 == 0:
            pipeline.diagnostics(now)

    return cycle, evaluated


@pytest.mark.skipif(HEAP_IN_USE is None, reason="measures the C heap with glibc's mallinfo2 (glibc 2.33 or newer)")
@pytest.mark.parametrize("feasible_set", ["none", "torque"])
def test_tens_of_thousands_of_node_cycles_do_not_grow_the_memory(feasible_set):
    cycle, evaluated = _driver(feasible_set)
    for k in range(3000):  # warm-up: caches, the allocator's free lists, both contact layouts
        cycle(k)
    heap, blocks = HEAP_IN_USE(), sys.getallocatedblocks()
    for k in range(3000, 3000 + CYCLES):
        cycle(k)
    heap_growth, block_growth = HEAP_IN_USE() - heap, sys.getallocatedblocks() - blocks
    assert evaluated[0] == 3000 + CYCLES  # every cycle was evaluated (none rejected, none skipped)
    assert heap_growth / CYCLES < ALLOWED_BYTES_PER_CYCLE, f"the C heap grew {heap_growth / CYCLES:.1f} B a cycle"
    assert block_growth < ALLOWED_BLOCKS, f"{block_growth} Python blocks more after {CYCLES} cycles"
