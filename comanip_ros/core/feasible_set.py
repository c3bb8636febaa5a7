"""The exact feasible set evaluated beside the ellipsoid: the kinds a caller may ask for.

A ``str`` enum, so that a member equals the parameter's text (``FeasibleSet.TORQUE == "torque"``) and
the modules that compare strings today keep working while they move to it (issue 27).
"""

from __future__ import annotations

import enum


class FeasibleSet(str, enum.Enum):
    """The ``feasible_set`` parameter's values."""

    #: the ellipsoid alone
    NONE = "none"
    #: the torque-limit zonotope (``Ellipsoid.feasible``), every cycle
    TORQUE = "torque"
    #: torque limits and unilateral contacts with friction (``Ellipsoid.friction``), at ``feasible_rate``
    FRICTION = "friction"

    def __str__(self) -> str:  # the parameter's text, not "FeasibleSet.TORQUE"
        return self.value


__all__ = ["FeasibleSet"]
