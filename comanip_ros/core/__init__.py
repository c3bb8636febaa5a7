"""The ROS-free core: robot model, contacts, weighting and the ellipsoid computation.

The exact feasible sets (the torque-limit zonotope, the friction set) are built on it in
:mod:`comanip_ros.feasible`, which the core never imports: a result's ``feasible`` and ``friction``
come from the makers that package registers (:func:`~comanip_ros.core.ellipsoid.register_exact_set`).
"""

from .analyzer import RANK_TOLERANCE, ManipulabilityAnalyzer
from .contacts import Contact, ContactLayout
from .ellipsoid import Ellipsoid, HorizontalProjection, principal_axes, register_exact_set
from .model import JointInfo, RobotModel
from .weighting import WEIGHTINGS, Weighting

__all__ = [
    "Contact", "ContactLayout", "Ellipsoid", "HorizontalProjection", "JointInfo", "ManipulabilityAnalyzer",
    "RANK_TOLERANCE", "RobotModel", "WEIGHTINGS", "Weighting", "principal_axes", "register_exact_set",
]
