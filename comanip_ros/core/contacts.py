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
        if not isinstance(self.frame, str) or not self.frame:
            raise ContactError(f"contact frame must be a non-empty string, got {self.frame!r}")
        if not isinstance(self.kind, str) or self.kind not in ROWS:
            raise ContactError(f"contact '{self.frame}': kind must be one of {CONTACT_KINDS}, got {self.kind!r}")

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
                hint = (f" (a contact given as a (frame, kind) pair goes in a list: [(frame, '{contact.frame}')])"
                        if contact.frame in ROWS else "")
                raise ContactError(f"contact on unknown frame '{contact.frame}'{hint}") from exc
            offsets.append(row)
            row += contact.rows
        return cls(contacts, tuple(frame_ids), tuple(offsets), row)


def as_contacts(contacts) -> tuple[Contact, ...]:
    """Contacts as a tuple of :class:`Contact`: from an iterable of contacts, ``(frame, kind)``
    pairs or frame names, or one :class:`Contact` or frame name alone (not its characters).
    :raises ContactError: anything else, named."""
    if isinstance(contacts, (Contact, str)):
        return (_as_contact(contacts),)
    if isinstance(contacts, (bytes, dict)) or contacts is None:
        raise ContactError(f"contacts must be a Contact, a frame name or a list of them, got {contacts!r}")
    try:
        items = tuple(contacts)
    except TypeError:
        raise ContactError(f"contacts must be a Contact, a frame name or a list of them, got {contacts!r}") from None
    for c in items:
        if type(c) is not Contact:
            return tuple(_as_contact(c) for c in items)
    return items


def _as_contact(item) -> Contact:
    """Accept a Contact, a (frame, kind) pair or a bare frame name (a point contact)."""
    if isinstance(item, Contact):
        return item
    if isinstance(item, str):
        return Contact(item)
    if isinstance(item, Sequence) and not isinstance(item, (bytes, bytearray)) and len(item) == 2:
        return Contact(item[0], item[1])
    raise ContactError(f"cannot make a contact from {item!r}; use Contact(frame, 'point'|'surface')")
