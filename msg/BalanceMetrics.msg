# One evaluation cycle of comanip_ros: the CoM dynamic manipulability ellipsoid (Azad, Babic, Mistry,
# ICRA 2017), the balance level and the feasible set's numbers, all of one joint state.
# Each field below header is a metric of the package's record of results (comanip_ros.core.metrics,
# a metric's field has its name) except level, feasible_set and friction_stamp; header.stamp carries the
# record's "stamp". Units: accelerations m/s^2, areas (m/s^2)^2, volumes (m/s^2)^3, positions m.
# Vectors are in header.frame_id (the node's output frame); the feasible sets' polygons are in the world's
# horizontal plane. A feasible set's numbers that were not evaluated (see feasible_set) are NaN.

# level: the balance level, as diagnostic_msgs/DiagnosticStatus's (the horizontal area and the
# guaranteed acceleration against the node's thresholds)
uint8 OK=0
uint8 WARN=1
uint8 ERROR=2

# feasible_set: the exact feasible set evaluated beside the ellipsoid (the node's feasible_set parameter)
uint8 NONE=0
uint8 TORQUE=1
uint8 FRICTION=2

# stamp: the evaluated joint state's stamp; frame_id: the frame of the vectors below
std_msgs/Header header

# ---- the ellipsoid
float64[3] radii                    # m/s^2: the radii, largest first
geometry_msgs/Quaternion axes       # the rotation whose columns are the unit principal axes (in the radii's order)
geometry_msgs/Vector3 center        # m/s^2: cddot_vg, the CoM acceleration at zero torque (gravity and velocity)
geometry_msgs/Point com             # m: the CoM position
float64 horizontal_area             # (m/s^2)^2: area of the ellipsoid's horizontal projection (the balance measure)
float64 volume                      # (m/s^2)^3: the ellipsoid's volume
string[] contacts                   # the contact frames in force
string base_orientation             # where the base orientation came from: odometry, imu, contacts or level
uint8 level                         # OK, WARN or ERROR

uint8 feasible_set                  # NONE, TORQUE or FRICTION

# ---- the torque-limit set (feasible_set TORQUE; NaN otherwise, polygon empty)
float64 torque_horizontal_area                      # (m/s^2)^2: area of its horizontal projection
float64 torque_guaranteed_acceleration              # m/s^2: largest horizontal acceleration reached in every direction (negative: origin outside)
float64 torque_level_cut_area                       # (m/s^2)^2: area at constant CoM height (cddot_z = 0)
float64 torque_level_cut_guaranteed_acceleration    # m/s^2: guaranteed horizontal acceleration at constant CoM height
float64 s_in                                        # the ellipsoid scaled by s_in about cddot_vg fits inside the set
float64 s_out                                       # the ellipsoid scaled by s_out contains the set
float64 torque_volume                               # (m/s^2)^3: the set's volume
geometry_msgs/Vector3[] torque_horizontal_polygon   # m/s^2: its horizontal projection's vertices, counter-clockwise (world x, y; z = 0)

# ---- the friction set: torque limits and friction cones (feasible_set FRICTION; NaN otherwise). It is
# computed at the node's feasible_rate, for an earlier cycle than header.stamp's: friction_stamp
builtin_interfaces/Time friction_stamp              # the stamp of the joint state the friction set was computed for (zero: none yet, its numbers NaN)
float64 friction_horizontal_area                    # (m/s^2)^2: area of its horizontal projection (0 when empty)
float64 friction_guaranteed_acceleration            # m/s^2: guaranteed horizontal acceleration (-inf when empty)
float64 friction_level_cut_area                     # (m/s^2)^2: area at constant CoM height
float64 friction_level_cut_guaranteed_acceleration  # m/s^2: guaranteed horizontal acceleration at constant CoM height
bool friction_empty                                 # no torque within the limits keeps every contact
string friction_most_violated                       # the contact an empty set cannot keep ('' when not empty)
geometry_msgs/Vector3[] friction_horizontal_polygon # m/s^2: as torque_horizontal_polygon (none when empty)
uint32 friction_lp_count                            # the linear programs its polygon took
