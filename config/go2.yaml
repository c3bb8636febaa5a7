# Unitree Go2 (example-robot-data go2): four point feet with contact flags; rubber feet, mu 0.6 (feasible_set:
# friction; normal world z).
/**:
  ros__parameters:
    urdf_path: package://example-robot-data/robots/go2_description/urdf/go2.urdf
    floating_base: true
    weighting: torque_limits
    contacts: [FL_foot, FR_foot, RL_foot, RR_foot]
    contact:
      FL_foot: {kind: point, source: bool, topic: foot_contact/FL, mu: 0.6}
      FR_foot: {kind: point, source: bool, topic: foot_contact/FR, mu: 0.6}
      RL_foot: {kind: point, source: bool, topic: foot_contact/RL, mu: 0.6}
      RR_foot: {kind: point, source: bool, topic: foot_contact/RR, mu: 0.6}
    base_orientation: auto
    odometry_topic: odom
    marker_scale: 0.003
    area_warn: 1500.0
    area_error: 300.0
