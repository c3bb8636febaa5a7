# Talos bends its knees from straight legs to a deep squat, both feet flat on the ground.
#   comanip study examples/talos_knee_bend.yaml
# One parameter, the knee angle k, moves six joints: each knee to k, each hip pitch and ankle pitch
# to -k/2, so that thigh, shank and sole turn by -k/2, +k/2 and 0: the soles stay level. The base keeps
# its orientation and goes down with the squat (the lowest sole stays on the ground); the arms, torso
# and head keep the half-sitting posture of Talos's SRDF.
name: talos_knee_bend
robot: talos                  # both soles in surface contact (the preset's contacts)
weighting: torque_limits
friction:                     # the friction set too: soles 0.2 x 0.1 m, mu 0.7 (the defaults, said here)
  mu: 0.7
  half_length: 0.1
  half_width: 0.05
sweep:
  - name: knee
    joints:
      leg_left_4_joint: 1.0
      leg_right_4_joint: 1.0
      leg_left_3_joint: -0.5
      leg_right_3_joint: -0.5
      leg_left_5_joint: -0.5
      leg_right_5_joint: -0.5
    from: 0.0                 # rad: straight legs (the knee's lower limit)
    to: 2.4                   # rad: a deep squat (the ankles at -1.2 rad, within their -1.31 limit)
    steps: 13
