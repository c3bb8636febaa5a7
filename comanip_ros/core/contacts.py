"""Contacts: bilateral kinematic constraints on model frames.

A *point* contact fixes the linear velocity of the frame origin (3 rows, world-aligned axes);
a *surface* contact (a flat foot) fixes the frame's whole twist (6 rows, frame axes). Stacked,
they give ``Jc`` (l x nv) with ``Jc v = 0`` and ``Jc a + Jcdot v = 0`` (eq. 2 of the paper).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from ..exceptions import ContactError, UnknownFrameError

CONTACT_KINDS = ("point", "surface")
ROWS = {"point": 3, "surface": 6}


@dataclass(frozen=True)
class Contact:
    """A contact on the frame ``frame``: ``kind`` is ``"point"`` (3 rows) or ``"surface"`` (6 rows)."""

    frame: str
    kind: str = "point"

    def __post_init__(self) -> None:
        if self.kind not in ROWS:
            raise ContactError(f"contact '{self.frame}': kind must be one of {CONTACT_KINDS}, got '{self.kind}'")
        if not isinstance(self.frame, str) or not self.frame:
            raise ContactError(f"contact frame must be a non-empty string, got {self.frame!r}")

    @property
    def rows(self) -> int:
        return ROWS[self.kind]


@dataclass(frozen=True, eq=False)  # identity hash: the analyzer keys its buffers by layout
class ContactLayout:
    """Contacts resolved against a model: frame ids and their rows in the stacked ``Jc``."""

    contacts: tuple[Contact, ...]
    frame_ids: tuple[int, ...]
    offsets: tuple[int, ...]
    num_rows: int

    @classmethod
    def resolve(cls, robot, contacts: Iterable[Contact]) -> "ContactLayout":
        contacts = tuple(_as_contact(c) for c in contacts)
        frame_ids, offsets, row = [], [], 0
        for contact in contacts:
            try:
                frame_ids.append(robot.frame_id(contact.frame))
            except UnknownFrameError as exc:
                raise ContactError(f"contact on unknown frame '{contact.frame}'") from exc
            offsets.append(row)
            row += contact.rows
        return cls(contacts, tuple(frame_ids), tuple(offsets), row)


def _as_contact(item) -> Contact:
    """Accept a Contact, a (frame, kind) pair or a bare frame name (a point contact)."""
    if isinstance(item, Contact):
        return item
    if isinstance(item, str):
        return Contact(item)
    if isinstance(item, Sequence) and len(item) == 2:
        return Contact(str(item[0]), str(item[1]))
    raise ContactError(f"cannot make a contact from {item!r}; use Contact(frame, 'point'|'surface')")
