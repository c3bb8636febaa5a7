"""Which contacts are active: one source per configured contact frame.

Sources: ``always`` (declared permanently in contact), ``bool`` (``std_msgs/Bool``) and
``wrench`` (``geometry_msgs/WrenchStamped`` of a force sensor: in contact once the normal force,
the absolute value of the force along ``normal_axis`` of the sensor frame, rises above
``force_on``, out of contact once it falls below ``force_off``: hysteresis).

A source silent for longer than its ``timeout`` is *stale*. The ``stale_policy`` says what then:
``hold`` keeps its last state (the default: a dropped sensor does not make the robot fall in the
metric), ``release`` takes the contact away. A source never heard from is *absent*: its contact
state is unknown (:attr:`ContactMonitor.silent`), and the pipeline evaluates no sample until every
source has been heard (it would otherwise take a foot it knows nothing of for one in the air).
Staleness and absence are reported in the diagnostics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable

from ..core.contacts import Contact
from ..exceptions import ComanipError
from .config import ContactConfig

_AXIS = {"x": 0, "y": 1, "z": 2}


class ContactMessageError(ComanipError):
    """A contact message cannot be used (NaN force ...)."""


@dataclass
class ContactSource:
    config: ContactConfig
    in_contact: bool
    last_update: float = -math.inf
    normal_force: float = math.nan
    switches: int = 0
    axis: int = field(init=False, default=2)  # index of normal_axis in (x, y, z)
    # the config's thresholds (N), read per message (a force sensor's 1 kHz)
    force_on: float = field(init=False, default=math.inf)
    force_off: float = field(init=False, default=-math.inf)

    def __post_init__(self) -> None:
        self.axis = _AXIS[self.config.normal_axis]
        self.force_on, self.force_off = self.config.force_on, self.config.force_off

    @property
    def contact(self) -> Contact:
        return Contact(self.config.frame, self.config.kind)

    def state(self, now: float) -> str:
        """``always``, ``absent``, ``stale`` or ``fresh``."""
        if self.config.source == "always":
            return "always"
        if self.last_update == -math.inf:
            return "absent"
        return "stale" if now - self.last_update > self.config.timeout else "fresh"


class ContactMonitor:
    """Contact state of every configured frame, and the active set at a given time."""

    def __init__(self, configs: Iterable[ContactConfig], stale_policy: str = "hold"):
        self.sources = {c.frame: ContactSource(c, in_contact=c.source == "always") for c in configs}
        self.stale_policy = stale_policy
        self._contacts = {frame: s.contact for frame, s in self.sources.items()}
        self._active_cache: dict[tuple, tuple[Contact, ...]] = {}
        self._source_list = list(self.sources.values())
        self._all_always = all(s.config.source == "always" for s in self._source_list)
        self._always = tuple(self._contacts.values())
        #: ``hold``: the active set depends on the sources' states only, kept until one changes (None: to
        #: be made again); ``release`` makes it at each call (it depends on ``now``)
        self._active: tuple[Contact, ...] | None = None
        #: The frames whose source was never heard from (configuration order): their contact state is
        #: unknown. It only shrinks (a clock jump makes a heard source stale, not unheard).
        self.silent: tuple[str, ...] = tuple(f for f, s in self.sources.items() if s.config.source != "always")

    def _heard(self, frame: str) -> None:
        self.silent = tuple(f for f in self.silent if f != frame)

    def on_state(self, frame: str, state: bool, now: float) -> None:
        """A contact state as such (a ``bool`` source's message)."""
        source = self.sources[frame]
        if state != source.in_contact:
            source.switches += 1
            source.in_contact = state
            self._active = None
        if source.last_update == -math.inf:
            self._heard(frame)
        source.last_update = now

    def on_force(self, frame: str, force: tuple, now: float) -> None:
        """Hysteresis on the normal force; ``force`` (N) in the sensor frame, as in a WrenchStamped.

        :raises ContactMessageError: non-finite force.
        """
        source = self.sources[frame]
        normal = abs(float(force[source.axis]))
        if not normal < math.inf:  # NaN or infinite
            raise ContactMessageError(f"contact '{frame}': non-finite force in WrenchStamped")
        if source.in_contact:
            if normal < source.force_off:
                source.in_contact = False
                source.switches += 1
                self._active = None
        elif normal > source.force_on:
            source.in_contact = True
            source.switches += 1
            self._active = None
        if source.last_update == -math.inf:
            self._heard(frame)
        source.normal_force = normal
        source.last_update = now

    def reset_time(self, now: float) -> None:
        """After a backward clock jump: every heard-from source counts as stale from ``now`` (its
        last state is of unknown age), so the stale policy applies until it is heard again."""
        for s in self._source_list:
            if s.last_update != -math.inf:
                s.last_update = now - s.config.timeout - 1e-9

    def active(self, now: float) -> tuple[Contact, ...]:
        """The contacts in force at ``now`` (configuration order), after the stale policy; a silent
        source's (:attr:`silent`) is not among them, but its state is unknown, not "no contact"."""
        if self._all_always:
            return self._always
        if self.stale_policy == "hold":
            active = self._active
            if active is None:
                active = self._active = self._set_in_force(now)
            return active
        return self._set_in_force(now)

    def _set_in_force(self, now: float) -> tuple[Contact, ...]:
        key = tuple([self._in_force(s, now) for s in self._source_list])
        active = self._active_cache.get(key)
        if active is None:
            active = tuple(self._contacts[f] for f, on in zip(self.sources, key) if on)
            self._active_cache[key] = active
        return active

    def _in_force(self, source: ContactSource, now: float) -> bool:
        if not source.in_contact:
            return False
        if self.stale_policy == "release" and source.state(now) == "stale":
            return False
        return True

    def stale(self, now: float) -> list[str]:
        return [f for f, s in self.sources.items() if s.state(now) in ("stale", "absent")]
