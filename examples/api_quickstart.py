"""The Python API in one file: Talos standing, its CoM manipulability ellipsoid and the exact sets.

    python examples/api_quickstart.py

Needs the package and example-robot-data (``pip install -e ".[demo]"`` or ``".[test]"``); no ROS.
test/test_docs.py runs it and checks the lines it prints.
"""

import numpy as np

from comanip_ros import Contact, ContactFriction, ManipulabilityAnalyzer
from comanip_ros.core.robots import PRESETS

talos = PRESETS["talos"]
robot = talos.load()                         # RobotModel.from_urdf(talos.urdf_path(), floating_base=True)
q = talos.standing_configuration(robot)      # the SRDF's half_sitting, soles on z = 0
v = np.zeros(robot.nv)                       # at rest (v is optional: zero by default)

contacts = [Contact("left_sole_link", "surface"), Contact("right_sole_link", "surface")]
analyzer = ManipulabilityAnalyzer(robot, contacts, weighting="torque_limits")

# Double support: the ellipsoid, its radii and the balance measure.
e = analyzer.compute(q, v)
print(f"double support: radii {e.radii[0]:.1f} {e.radii[1]:.1f} {e.radii[2]:.1f} m/s^2, "
      f"horizontal area {e.horizontal_area:.0f} (m/s^2)^2")

# The exact torque-limit set (a zonotope), computed when first read.
z = e.feasible
print(f"torque-limit set: horizontal area {z.horizontal.area:.0f} (m/s^2)^2, "
      f"guaranteed acceleration {z.horizontal.guaranteed_acceleration:.2f} m/s^2, s_out {z.s_out:.2f}")

# Single support on the left foot: the contacts of one call overridden.
single = analyzer.compute(q, v, contacts=[contacts[0]])
print(f"single support: horizontal area {single.horizontal_area:.0f} (m/s^2)^2")

# The friction set: torque limits and unilateral contacts with friction (linear programmes).
with_friction = ManipulabilityAnalyzer(robot, contacts,
                                       frictions=ContactFriction(mu=0.7, half_length=0.1, half_width=0.05))
f = with_friction.compute(q, v).friction
print(f"friction set: empty {f.empty}, horizontal area {f.horizontal.area:.0f} (m/s^2)^2, "
      f"guaranteed acceleration {f.horizontal.guaranteed_acceleration:.2f} m/s^2")
