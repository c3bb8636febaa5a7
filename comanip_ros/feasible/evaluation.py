"""An evaluation with its exact sets: the ellipsoid, its dynamics, and the sets a caller asks for.

:class:`Evaluation` is the core's :class:`~comanip_ros.core.Ellipsoid` with ``feasible`` (the torque-limit
zonotope) and ``friction`` (the friction set), each computed on first access from what the result holds
(``Jtau``, the centre, the effort limits of the evaluation, its
:class:`~comanip_ros.core.dynamics.ContactDynamics`), with the solvers its analyzer keeps between
evaluations (``friction_cache``: the LP models, warm-started). :class:`ManipulabilityAnalyzer` (the package's
top-level one) is the core's, returning them. No registry and no callback: the core knows none of this.

:func:`torque_set` is the torque-limit set of any result; :meth:`FrictionSetSolver.evaluate
<comanip_ros.feasible.friction.FrictionSetSolver.evaluate>` the friction set of any result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, cast

import numpy as np

from ..core import analyzer as core_analyzer
from ..core.ellipsoid import Ellipsoid
from ..exceptions import TorqueLimitError
from .friction import FrictionSet, analyzer_friction_set
from .zonotope import TorqueZonotope, torque_zonotope


def torque_set(result: Ellipsoid, tau_max: Optional[np.ndarray] = None) -> TorqueZonotope:
    """The torque-limit zonotope ``cddot_vg + Jtau [-tau_max, tau_max]`` of ``result`` (world frame, whatever
    frame it is expressed in), ``tau_max`` (N m) the actuated DoF's limits (default: from the effort limits
    the evaluation captured, checked by the model; :raises TorqueLimitError: naming the joints)."""
    world = result.world
    if tau_max is None:
        analyzer = getattr(world, "analyzer", None)
        if analyzer is None or world.effort_limits is None:
            raise TorqueLimitError([("(no torque limits given with this result)", None)])
        tau_max = analyzer.torque_limits(world.effort_limits)
    zonotope = torque_zonotope(world.Jtau, tau_max, world.center, world.world_matrix)
    assert isinstance(zonotope, TorqueZonotope)  # Jtau is 3 x k: 3-D, not a zonogon
    return zonotope


def row_torque_set(batch, row: int, tau_max: np.ndarray) -> TorqueZonotope:
    """:func:`torque_set` of row ``row`` of a batch evaluation (a
    :class:`~comanip_ros.core.batch.BatchResult`, world frame), ``tau_max`` (N m) the actuated DoF's limits."""
    zonotope = torque_zonotope(batch.Jtau[row], tau_max, batch.center[row], batch.matrix[row])
    assert isinstance(zonotope, TorqueZonotope)  # Jtau is 3 x k: 3-D, not a zonogon
    return zonotope


@dataclass(eq=False, slots=True)
class Evaluation(Ellipsoid):
    """An :class:`~comanip_ros.core.Ellipsoid` from :class:`ManipulabilityAnalyzer`, with its exact sets.

    - ``analyzer``: the analyzer it came from, whose ``frictions``, torque-limit check and solvers
      (``friction_cache``) its sets use.
    """

    analyzer: Optional["ManipulabilityAnalyzer"] = None
    _feasible: Optional[TorqueZonotope] = None
    _friction: Optional[FrictionSet] = None

    @property
    def feasible(self) -> TorqueZonotope:
        """The exact set of CoM accelerations of the torque box ``|tau| <= tau_max``, the zonotope
        ``cddot_vg + Jtau [-tau_max, tau_max]`` (``docs: feasible-sets.md``, section 1), in the world
        frame whatever frame this result is expressed in: facets, vertices, volume, the horizontal
        projection and the level cut with their guaranteed accelerations, and ``s_in``/``s_out``
        against this ellipsoid. Computed on first access, with the torque limits of the evaluation (a
        later change of the model's limits does not change this result).

        :raises TorqueLimitError: the model lacks a valid torque limit (naming the joints).
        """
        world = self.world
        if world._feasible is None:
            world._feasible = torque_set(world)
        return world._feasible

    @property
    def friction(self) -> FrictionSet:
        """The CoM accelerations the torque box gives while every contact stays unilateral, inside its
        friction cone and (flat feet) with its centre of pressure in the sole (``docs:
        feasible-sets.md``, section 2): a :class:`~comanip_ros.feasible.FrictionSet` (world frame) made
        from this evaluation's dynamics, whose horizontal projection, level cut and polytope are
        computed, by LPs, on first access, with the torque limits of the evaluation. The contacts'
        friction comes from the analyzer's ``frictions``.

        :raises TorqueLimitError: the model lacks a valid torque limit (naming the joints).
        """
        world = self.world
        if world._friction is None:
            world._friction = analyzer_friction_set(world.analyzer, world, world.effort_limits)
        return world._friction

    def in_frame(self, rotation: np.ndarray) -> Evaluation:
        out = Ellipsoid.in_frame(self, rotation)
        out.analyzer = self.analyzer
        return out

    in_frame.__doc__ = Ellipsoid.in_frame.__doc__


class ManipulabilityAnalyzer(core_analyzer.ManipulabilityAnalyzer):
    """The core's :class:`~comanip_ros.core.ManipulabilityAnalyzer`, whose results are
    :class:`Evaluation` (the ellipsoid with ``feasible`` and ``friction``)."""

    _result_type = Evaluation

    def compute(self, q, v=None, contacts=None) -> Evaluation:
        # an Evaluation: the core's compute makes a _result_type
        result = cast(Evaluation, core_analyzer.ManipulabilityAnalyzer.compute(self, q, v, contacts))
        result.analyzer = self
        return result

    compute.__doc__ = core_analyzer.ManipulabilityAnalyzer.compute.__doc__


__all__ = ["Evaluation", "ManipulabilityAnalyzer", "row_torque_set", "torque_set"]
