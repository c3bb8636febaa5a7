"""The ROS-free core: robot model, contacts, weighting, the ellipsoid computation and the exact
torque-limit set (the zonotope)."""

from .analyzer import RANK_TOLERANCE, ManipulabilityAnalyzer
from .contacts import Contact, ContactLayout
from .ellipsoid import Ellipsoid, HorizontalProjection, principal_axes
from .model import JointInfo, RobotModel
from .weighting import WEIGHTINGS, Weighting
from .zonotope import ConvexPolygon, TorqueZonotope, Zonogon, torque_zonotope

__all__ = [
    "Contact", "ContactLayout", "ConvexPolygon", "Ellipsoid", "HorizontalProjection", "JointInfo",
    "ManipulabilityAnalyzer", "RANK_TOLERANCE", "RobotModel", "TorqueZonotope", "WEIGHTINGS", "Weighting", "Zonogon",
    "principal_axes", "torque_zonotope",
]
