"""The ROS-free core: robot model, contacts, weighting and the ellipsoid computation."""

from .analyzer import RANK_TOLERANCE, ManipulabilityAnalyzer
from .contacts import Contact, ContactLayout
from .ellipsoid import Ellipsoid, HorizontalProjection, principal_axes
from .model import JointInfo, RobotModel
from .weighting import WEIGHTINGS, Weighting

__all__ = [
    "Contact", "ContactLayout", "Ellipsoid", "HorizontalProjection", "JointInfo", "ManipulabilityAnalyzer",
    "RANK_TOLERANCE", "RobotModel", "WEIGHTINGS", "Weighting", "principal_axes",
]
