# PAL Talos (example-robot-data talos_reduced): two flat feet with force/torque sensors; soles 0.2 x 0.1 m
# centred on the sole frames (feasible_set: friction).
/**:
  ros__parameters:
    urdf_path: package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf
    floating_base: true
    weighting: torque_limits
    joint_states_topics: [joint_states]
    contacts: [left_sole_link, right_sole_link]
    contact:
      left_sole_link: {kind: surface, source: wrench, topic: left_ankle_ft, force_on: 60.0, force_off: 30.0,
                       mu: 0.7, sole_half_length: 0.1, sole_half_width: 0.05}
      right_sole_link: {kind: surface, source: wrench, topic: right_ankle_ft, force_on: 60.0, force_off: 30.0,
                        mu: 0.7, sole_half_length: 0.1, sole_half_width: 0.05}
    base_orientation: auto
    imu_topic: base_imu
    marker_scale: 0.002
    area_warn: 2500.0
    area_error: 1000.0
