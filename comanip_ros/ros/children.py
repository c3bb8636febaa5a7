"""The node's child processes ended and reaped before it exits.

The friction worker is a ``multiprocessing`` spawn child, and spawning starts multiprocessing's
resource tracker, another child. A worker still starting when the node stops cannot be reached
through its ``Process`` object (the start, in the worker's thread, has not returned: no pid yet),
and the tracker ends only after the node's exit: either would outlive the node, re-parented, and
stay a zombie (``[python] <defunct>``) where nothing reaps orphans promptly (a container's first
process, ros2 launch's process group). So the node, as it stops, finds its spawned children in
``/proc``, ends them, reaps them, and stops the tracker. Linux only (elsewhere: nothing is done).
"""

from __future__ import annotations

import os
import signal
import time
from multiprocessing import resource_tracker

#: s between two looks at a child that was asked to end
_POLL = 0.01


def child_pids(marker: bytes = b"") -> list[int]:
    """The pids of this process's live or zombie children whose command line holds ``marker``, from
    ``/proc`` (empty where there is none)."""
    me = os.getpid()
    found: list[int] = []
    try:
        entries = os.listdir("/proc")
    except OSError:
        return found
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                stat = f.read()
        except OSError:  # ended meanwhile
            continue
        # pid (comm) state ppid ...: comm may hold spaces and parentheses, so split after the last ')'
        fields = stat[stat.rfind(b")") + 2:].split()
        if len(fields) > 1 and int(fields[1]) == me and (not marker or marker in _command_line(entry)):
            found.append(int(entry))
    return found


def _command_line(pid: str) -> bytes:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read()
    except OSError:  # ended meanwhile (a zombie's is empty)
        return b""


def _reaped(pid: int) -> bool:
    """Reap ``pid`` if it has ended; True when it is no longer our child (ended and reaped)."""
    try:
        done, _ = os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:  # reaped elsewhere (multiprocessing's own join)
        return True
    return done == pid


#: What the command line of a multiprocessing spawn child holds (the friction worker's)
SPAWNED = b"multiprocessing.spawn"


def end_children(timeout: float = 1.0) -> list:
    """End this process's multiprocessing spawn children (SIGTERM, then SIGKILL after half of
    ``timeout``), reap them, then stop multiprocessing's resource tracker (it ends when the last
    writer of its pipe is gone). Other children (a process embedding the node may have its own) are
    left alone. Returns the pids that could not be reaped within ``timeout`` (s)."""
    tracker = getattr(resource_tracker._resource_tracker, "_pid", None)  # (stdlib; private, stable since 3.8)
    end = time.monotonic() + timeout
    children = [pid for pid in child_pids(SPAWNED) if pid != tracker]
    for sig, until in ((signal.SIGTERM, time.monotonic() + timeout / 2), (signal.SIGKILL, end)):
        for pid in children:
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        while children and time.monotonic() < until:
            children = [pid for pid in children if not _reaped(pid)]
            if children:
                time.sleep(_POLL)
        if not children:
            break
    if tracker is not None and tracker in child_pids():
        stop = getattr(resource_tracker._resource_tracker, "_stop", None)
        if stop is not None:
            stop()  # closes its pipe and reaps it
        else:
            os.kill(tracker, signal.SIGKILL)
            os.waitpid(tracker, 0)
    return children


__all__ = ["child_pids", "end_children"]
