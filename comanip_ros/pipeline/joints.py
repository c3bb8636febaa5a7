"""Joint positions and velocities from ``sensor_msgs/JointState`` streams, merged by joint name.

Real robots publish several JointState streams (legs, arms, hands); each message updates the joints
it names. A message is rejected whole (and counted) when its arrays do not match its names, when a
name repeats, when a value is NaN or infinite, or when a position or a velocity exceeds
:data:`MAX_ABS` in magnitude (no sensor reports such values, and their squares in the dynamics
would leave double precision). Names the model does not know are ignored, with a warning per new set of
names (at most one each :data:`WARN_INTERVAL` seconds); what is kept of them is bounded, whatever a
sender sends. A cycle needs a position for every movable joint, no older than ``timeout``;
velocities are optional (zero when a message has none).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from ..core.model import RobotModel
from ..exceptions import ComanipError, ModelError

LOG = logging.getLogger(__name__)

#: Largest accepted magnitude of a joint position (rad, m) or velocity (rad/s, m/s), and of the
#: base twist and angular velocity from odometry or an IMU.
MAX_ABS = 1e9
#: Seconds between two warnings about unknown joint names.
WARN_INTERVAL = 10.0
#: Unknown names remembered (to warn once each); beyond this they are only counted.
MAX_REMEMBERED_NAMES = 256


class JointStateError(ComanipError):
    """A JointState message or the merged joint state cannot be used; ``reason`` is a short key."""

    def __init__(self, reason: str, message: str):
        self.reason = reason
        super().__init__(message)


#: Indices into an array: a slice where they are consecutive (copies by slice are cheaper), else an index array.
Index = Union[slice, np.ndarray]


@dataclass(frozen=True)
class _NameMap:
    joints: Index  # index of each known name in the model's joint list (a slice when in order)
    fields: Index  # position of those names in the message arrays (a slice when in order)
    unknown: int  # how many names the model does not have
    complete: bool  # every joint of the model is named


def _as_slice(indices: np.ndarray) -> Index:
    """``slice`` for consecutive indices (copies by slice are several times cheaper), else the array."""
    if indices.size and np.array_equal(indices, np.arange(indices[0], indices[0] + indices.size)):
        return slice(int(indices[0]), int(indices[0]) + indices.size)
    return indices


class JointStateMerger:
    """Keeps the latest position and velocity of every single-DoF joint of ``robot``."""

    def __init__(self, robot: RobotModel, timeout: float):
        multi = [j.name for j in robot.joints if not j.single_dof]
        if multi:
            raise ModelError(f"joints with several DoF cannot come from sensor_msgs/JointState: {', '.join(multi)}")
        self.robot = robot
        self.timeout = float(timeout)
        self.names = robot.joint_names
        self._index = {name: i for i, name in enumerate(self.names)}
        joints = robot.joints
        self._positions = np.zeros(len(joints))
        self._velocities = np.zeros(len(joints))
        self._updated = np.full(len(joints), -math.inf)
        cont = np.array([j.continuous for j in joints], dtype=bool)
        self._plain = _as_slice(np.flatnonzero(~cont))
        self._plain_q = _as_slice(np.array([j.idx_q for j in joints], dtype=int)[~cont])
        self._cont = np.flatnonzero(cont)
        self._cont_q = np.array([j.idx_q for j in joints], dtype=int)[cont]
        self._v_index = _as_slice(np.array([j.idx_v for j in joints], dtype=int))
        self._maps: dict[tuple, _NameMap] = {}
        self._last_names: Optional[tuple] = None
        self._last_mapping: Optional[_NameMap] = None
        self._oldest: Optional[float] = None  # known oldest update time, or None: look it up
        self.warned_unknown: set[str] = set()  # bounded: MAX_REMEMBERED_NAMES
        self.unknown_names_seen = 0  # distinct unknown names, counted past the bound too
        self._last_warning = -math.inf

    def _name_map(self, names: tuple) -> _NameMap:
        mapping = self._maps.get(names)
        if mapping is None:
            if len(set(names)) != len(names):
                seen, dup = set(), []
                for n in names:
                    (dup.append(n) if n in seen else seen.add(n))
                raise JointStateError("duplicate", f"joint names listed twice: {_few(sorted(set(dup)))}")
            known = [(self._index[n], i) for i, n in enumerate(names) if n in self._index]
            unknown = tuple(n for n in names if n not in self._index)
            mapping = _NameMap(_as_slice(np.array([k for k, _ in known], dtype=int)),
                               _as_slice(np.array([i for _, i in known], dtype=int)), len(unknown),
                               len(known) == len(self.names))
            if unknown:
                self._note_unknown(unknown)
            if len(self._maps) > 64:  # streams have fixed name lists; do not grow without bound
                self._maps.clear()
            if len(names) <= 4 * len(self.names) + 16:  # a sender's huge name lists are not kept
                self._maps[names] = mapping
        return mapping

    def _note_unknown(self, unknown: tuple) -> None:
        """Remember (boundedly) and warn (throttled) about names the model does not have."""
        new = [n for n in dict.fromkeys(unknown) if n not in self.warned_unknown]
        if not new:
            return
        self.unknown_names_seen += len(new)
        room = MAX_REMEMBERED_NAMES - len(self.warned_unknown)
        self.warned_unknown.update(new[:max(room, 0)])
        wall = time.monotonic()
        if wall - self._last_warning >= WARN_INTERVAL:
            self._last_warning = wall
            LOG.warning("ignoring joints the model does not have: %s (%d unknown names so far)",
                        _few([_short(n) for n in new]), self.unknown_names_seen)

    def unknown_summary(self) -> str:
        """The unknown names for the diagnostics: how many, and a few of them (bounded)."""
        if not self.unknown_names_seen:
            return ""
        return f"{self.unknown_names_seen}: {_few([_short(n) for n in sorted(self.warned_unknown)], 5)}"

    def update(self, msg, now: float) -> None:
        """Take one JointState. :raises JointStateError: the message is rejected (nothing changes)."""
        names = msg.name
        if names is self._last_names:  # the bag decoder hands the same (immutable) tuple on
            mapping = self._last_mapping
        else:
            mapping = None
            names = tuple(names)
        position = np.asarray(msg.position, dtype=float)
        velocity = np.asarray(msg.velocity, dtype=float)
        n = len(names)
        if position.shape != (n,):
            raise JointStateError("length", f"JointState has {position.size} positions for {n} names")
        if velocity.size not in (0, n):
            raise JointStateError("length", f"JointState has {velocity.size} velocities for {n} names")
        if mapping is None:
            mapping = self._name_map(names)
            if type(msg.name) is tuple:
                self._last_names, self._last_mapping = msg.name, mapping
        if not math.hypot(*position.tolist(), *velocity.tolist()) <= MAX_ABS:  # both at once, the usual case
            if not within_bound(position):
                _refuse_values(position, names, "positions")
            if not within_bound(velocity):
                _refuse_values(velocity, names, "velocities")
        self.set_row(mapping, position, velocity, now)

    def set_row(self, mapping: _NameMap, position: np.ndarray, velocity: np.ndarray, now: float) -> None:
        """Keep one accepted message's values (``update`` checked them; ``fill_rows`` does not keep)."""
        joints, fields = mapping.joints, mapping.fields
        self._positions[joints] = position[fields]
        self._velocities[joints] = velocity[fields] if velocity.size else 0.0
        self._updated[joints] = now
        # The oldest update: ``now`` when the message names every joint (the usual single stream).
        self._oldest = now if mapping.complete else None

    # ------------------------------------------------------------------ many messages at once
    def complete_mapping(self, names: tuple, width: int, velocity_width: int) -> Optional[_NameMap]:
        """The name mapping of messages with ``names`` and arrays of these widths, when they name
        every joint and :meth:`update` accepts them as laid out (else None)."""
        if width != len(names) or velocity_width not in (0, width):
            return None
        try:
            mapping = self._name_map(tuple(names))
        except JointStateError:
            return None
        return mapping if mapping.complete else None

    def fill_rows(self, mapping: _NameMap, position: np.ndarray, velocity: np.ndarray, q: np.ndarray,
                  v: np.ndarray) -> None:
        """:meth:`update` then :meth:`fill` for many messages (rows of ``position``, ``velocity``)
        that each name every joint (``mapping.complete``), so each row is the whole joint state:
        row k of ``q`` and ``v`` gets what message k alone gives. The state kept is unchanged
        (:meth:`set_row` sets it to a row)."""
        p = np.empty((len(position), len(self.names)))
        p[:, mapping.joints] = position[:, mapping.fields]
        q[:, self._plain_q] = p[:, self._plain]
        if self._cont.size:
            angles = p[:, self._cont]
            q[:, self._cont_q] = np.cos(angles)
            q[:, self._cont_q + 1] = np.sin(angles)
        if velocity.shape[1]:
            w = np.empty_like(p)
            w[:, mapping.joints] = velocity[:, mapping.fields]
            v[:, self._v_index] = w
        else:
            v[:, self._v_index] = 0.0

    def fill(self, q: np.ndarray, v: np.ndarray, now: float) -> None:
        """Write the joints' part of ``q`` and ``v`` (the base part is left as it is).

        :raises JointStateError: some joint was never received (``missing``) or is older than the
            timeout (``stale``), naming the joints.
        """
        oldest = self._oldest if self._oldest is not None else min(self._updated.tolist())
        if now - oldest > self.timeout:
            missing = [self.names[i] for i in np.flatnonzero(self._updated == -math.inf)]
            if missing:
                raise JointStateError("missing", f"no position received yet for {_few(missing)}")
            stale = [self.names[i] for i in np.flatnonzero(now - self._updated > self.timeout)]
            raise JointStateError("stale", f"positions older than {self.timeout:g} s for {_few(stale)}")
        p = self._positions
        q[self._plain_q] = p[self._plain]
        if self._cont.size:
            angles = p[self._cont]
            q[self._cont_q] = np.cos(angles)
            q[self._cont_q + 1] = np.sin(angles)
        v[self._v_index] = self._velocities

    def reset_time(self) -> None:
        """Forget when each joint was received (after a backward clock jump): every joint must be
        received again before the next cycle."""
        self._updated[:] = -math.inf
        self._oldest = None

    def age(self, now: float) -> float:
        """Age (s) of the oldest joint position; inf before every joint was received."""
        return float(now - self._updated.min())


def within_bound(values: np.ndarray) -> bool:
    """Every value finite and at most :data:`MAX_ABS` in magnitude. ``math.hypot`` of them decides the
    usual case in one call (the length bounds each value; NaN and inf fail it, and it scales, so huge
    values raise no overflow warning), about a third of ``abs().max()``'s cost on a JointState; only
    values it cannot clear get the exact test."""
    if math.hypot(*values.tolist()) <= MAX_ABS:
        return True
    return bool(np.abs(values).max(initial=0.0) <= MAX_ABS)  # NaN fails too


def _refuse_values(values: np.ndarray, names, what: str) -> None:
    """:raises JointStateError: ``nan`` naming the non-finite entries, else ``range``."""
    bad = [names[i] for i in np.flatnonzero(~np.isfinite(values))]
    if bad:
        raise JointStateError("nan", f"JointState has non-finite {what} for {_few([_short(n) for n in bad])}")
    large = [names[i] for i in np.flatnonzero(np.abs(values) > MAX_ABS)]
    raise JointStateError("range", f"JointState has {what} beyond +-{MAX_ABS:g} for {_few([_short(n) for n in large])}")


def _short(name: str, limit: int = 40) -> str:
    """A sender's name as a log or diagnostic shows it: escaped, at most ``limit`` characters."""
    text = name if name.isprintable() else repr(name)[1:-1]
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _few(names, limit: int = 6) -> str:
    return ", ".join(names[:limit]) + (f" and {len(names) - limit} more" if len(names) > limit else "")
