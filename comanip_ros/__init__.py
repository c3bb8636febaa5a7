"""comanip_ros: the CoM dynamic manipulability ellipsoid (Azad, Babic, Mistry, ICRA 2017) for ROS 2.

The public API is ROS-free (importing it never imports rclpy)::

    from comanip_ros import RobotModel, Contact, ManipulabilityAnalyzer
    robot = RobotModel.from_urdf("talos.urdf", floating_base=True)
    analyzer = ManipulabilityAnalyzer(robot, [Contact("left_sole_link", "surface")], "torque_limits")
    e = analyzer.compute(q, v)
"""

from .core import (
    WEIGHTINGS,
    Contact,
    Ellipsoid,
    HorizontalProjection,
    JointInfo,
    RobotModel,
    Weighting,
)
from .exceptions import (
    BagError,
    ComanipError,
    ConfigurationError,
    ContactError,
    ExecutorError,
    MissingExtraError,
    ModelError,
    OutputError,
    PlaceholderLimitWarning,
    TorqueLimitError,
    UnknownFrameError,
    UnknownJointError,
    WeightingError,
)
from .feasible import (  # its analyzer: the core's, whose results carry the exact sets
    ContactFriction,
    ConvexPolygon,
    Evaluation,
    FrictionSet,
    FrictionSetSolver,
    ManipulabilityAnalyzer,
    TorqueZonotope,
    Zonogon,
    friction_set,
    torque_zonotope,
)

__version__ = "0.1.0"


def _with_generated_interfaces(path: list) -> list:
    """The package's folders: ``path`` and, after it, the installed copies on ``sys.path`` that hold the
    ROS interfaces (``comanip_ros.msg``, ``.srv`` and their typesupport modules), which ``colcon build``
    generates into the install space only: imported from the sources (``colcon test``,
    ``PYTHONPATH=<the repository>``) the package finds them there. Its own modules come from ``path``."""
    import os
    import sys

    found = list(path)
    for entry in sys.path:
        folder = os.path.join(entry or os.curdir, __name__)
        if os.path.isfile(os.path.join(folder, "msg", "__init__.py")) and \
                not any(os.path.samefile(folder, f) for f in found if os.path.isdir(f)):
            found.append(folder)
    return found


__path__ = _with_generated_interfaces(__path__)

__all__ = [
    "BagError", "ComanipError", "ConfigurationError", "Contact", "ContactError", "ContactFriction", "ConvexPolygon",
    "Ellipsoid", "Evaluation", "ExecutorError", "FrictionSet", "FrictionSetSolver",
    "HorizontalProjection", "JointInfo", "ManipulabilityAnalyzer", "MissingExtraError", "ModelError", "OutputError",
    "PlaceholderLimitWarning",
    "RobotModel", "TorqueLimitError", "TorqueZonotope", "UnknownFrameError", "UnknownJointError", "Weighting",
    "WEIGHTINGS", "WeightingError", "Zonogon", "friction_set", "torque_zonotope",
]
