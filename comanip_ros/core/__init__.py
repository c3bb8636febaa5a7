"""The ROS-free core: robot model, contacts, weighting, the ellipsoid computation and the exact
torque-limit set (the zonotope)."""

from .analyzer import RANK_TOLERANCE, ManipulabilityAnalyzer
from .contacts import Contact, ContactLayout
from .ellipsoid import Ellipsoid, HorizontalProjection, principal_axes
from .model import JointInfo, RobotModel
from .weighting import WEIGHTINGS, Weighting
from .friction import FrictionPolygon, FrictionPolytope, FrictionSet, FrictionSetSolver, friction_set
from .wrench_cone import ContactFriction
from .zonotope import ConvexPolygon, TorqueZonotope, Zonogon, torque_zonotope

__all__ = [
    "Contact", "ContactFriction", "ContactLayout", "ConvexPolygon", "FrictionPolygon", "FrictionPolytope",
    "FrictionSet", "FrictionSetSolver", "Ellipsoid", "HorizontalProjection", "JointInfo",
    "ManipulabilityAnalyzer", "RANK_TOLERANCE", "RobotModel", "TorqueZonotope", "WEIGHTINGS", "Weighting", "Zonogon",
    "friction_set", "principal_axes", "torque_zonotope",
]
