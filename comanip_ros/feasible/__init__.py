"""The exact feasible sets of CoM accelerations, built on the core's ellipsoid computation:

- :mod:`.zonotope`: the torque-limit set, the zonotope ``cddot_vg + Jtau [-tau_max, tau_max]``, with
  its horizontal projection (:class:`Zonogon`) and level cut; :mod:`.zonotope_boundary` its vertices,
  rings and triangles; :mod:`.generators` the checks and cleaning of its generators;
  :mod:`.zonotope_math` the numpy building blocks; :mod:`.kernel` finds its
  compiled kernel (``_zonotope_kernel.c``), which does the same as the numpy code in one call.
- :mod:`.wrench_cone`: each contact's friction (pyramids, a flat sole's wrench cone).
- :mod:`.friction`: the friction set, what the contacts' friction leaves of the zonotope, by LPs;
  :mod:`.refinement` refines its polygons and polytope, asking :mod:`.lp` (its linear programme, HiGHS)
  for support points.
- :mod:`.polygon`: the convex polygons both sets' projections are.

- :mod:`.evaluation`: :class:`Evaluation`, a result with its exact sets (``feasible``, ``friction``), which
  its :class:`ManipulabilityAnalyzer` (the package's top-level one) returns; :func:`torque_set`.
"""

from .evaluation import Evaluation, ManipulabilityAnalyzer, torque_set
from .friction import FrictionSet, FrictionSetSolver, friction_set
from .polygon import ConvexPolygon
from .refinement import FrictionPolygon, FrictionPolytope
from .wrench_cone import ContactFriction
from .zonotope import TorqueZonotope, Zonogon, compiled, torque_zonotope

__all__ = [
    "ContactFriction", "ConvexPolygon", "Evaluation", "FrictionPolygon", "FrictionPolytope", "FrictionSet",
    "FrictionSetSolver", "ManipulabilityAnalyzer", "TorqueZonotope", "Zonogon", "compiled", "friction_set",
    "torque_set", "torque_zonotope",
]
