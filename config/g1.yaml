# Unitree G1 29-DoF (example-robot-data g1_29dof_rev_1_0): two flat feet; the sole (from the URDF's foot
# contact spheres) 0.17 x 0.05 m, its centre 35 mm ahead of and below the ankle roll link (feasible_set: friction).
/**:
  ros__parameters:
    urdf_path: package://example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf
    floating_base: true
    weighting: torque_limits
    contacts: [left_ankle_roll_link, right_ankle_roll_link]
    contact:
      left_ankle_roll_link: {kind: surface, source: wrench, topic: left_foot_wrench, force_on: 40.0, force_off: 20.0,
                             mu: 0.7, sole_half_length: 0.085, sole_half_width: 0.025, sole_offset: [0.035, 0.0, -0.035]}
      right_ankle_roll_link: {kind: surface, source: wrench, topic: right_foot_wrench, force_on: 40.0, force_off: 20.0,
                              mu: 0.7, sole_half_length: 0.085, sole_half_width: 0.025, sole_offset: [0.035, 0.0, -0.035]}
    base_orientation: auto
    imu_topic: imu
    marker_scale: 0.002
    area_warn: 5000.0
    area_error: 1000.0
