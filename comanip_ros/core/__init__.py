"""The ROS-free core: robot model, contacts, weighting and the ellipsoid computation.

The exact feasible sets (the torque-limit zonotope, the friction set) are built on it in
:mod:`comanip_ros.feasible`, which the core never imports: its analyzer's results
(:class:`~comanip_ros.feasible.evaluation.Evaluation`) offer ``feasible`` and ``friction``; the core's
carry what those need (``Jtau``, the centre, the effort limits, the :class:`ContactDynamics`).
"""

from .analyzer import RANK_TOLERANCE, ManipulabilityAnalyzer
from .contacts import Contact, ContactLayout
from .dynamics import ContactDynamics, ContactFactor
from .ellipsoid import Ellipsoid, HorizontalProjection, principal_axes
from .model import JointInfo, RobotModel
from .weighting import WEIGHTINGS, Weighting

__all__ = [
    "Contact", "ContactDynamics", "ContactFactor", "ContactLayout", "Ellipsoid", "HorizontalProjection", "JointInfo",
    "ManipulabilityAnalyzer",
    "RANK_TOLERANCE", "RobotModel", "WEIGHTINGS", "Weighting", "principal_axes",
]
