"""Attributes computed once, on first access: what the feasible sets are made of (each set computes
only what is read of it)."""

from __future__ import annotations

from typing import Optional


class cached_property:
    """An attribute computed on first access and then stored on the instance. Like
    ``functools.cached_property`` without its lock (Python < 3.12 takes one on every first access,
    which costs more than most of the attributes here).

    ``source``: another attribute whose computation may store this one beside it (the compiled
    kernel's groups: the facets come with the half-spaces, the volume and the vertices). It is computed
    first, and what it stored is this attribute; a value stored meanwhile always wins over the one
    computed here, so that related attributes come from one code."""

    def __init__(self, function, source: Optional[str] = None):
        self.function = function
        self.source = source
        self.name = function.__name__
        self.__doc__ = function.__doc__

    def __set_name__(self, owner, name) -> None:
        self.name = name

    def __get__(self, instance, owner=None):
        if instance is None:
            return self
        stored = instance.__dict__
        if self.source is not None:
            getattr(instance, self.source)
            if self.name in stored:
                return stored[self.name]
        return stored.setdefault(self.name, self.function(instance))


def filled_by(source: str):
    """A :class:`cached_property` that the computation of ``source`` may store first."""
    return lambda function: cached_property(function, source)


__all__ = ["cached_property", "filled_by"]
