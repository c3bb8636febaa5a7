# Unitree G1 standing on both feet with weaker actuators: the legs' torque limits (hips, knees,
# ankles) and the upper body's (waist, arms) each scaled from 1 to 1/2, a heat map of the two.
# The corner (0.5, 0.5) is every torque limit halved.
#   comanip study examples/g1_torque_halved.yaml
name: g1_torque_halved
robot: g1
weighting: torque_limits
friction:                     # G1's sole: 0.17 x 0.06 m, its centre 0.035 m ahead and 0.035 m below the ankle
  mu: 0.7
  half_length: 0.085
  half_width: 0.03
  sole_offset: [0.035, 0.0, -0.035]
sweep:
  - name: legs
    torque_scale: [left_hip_pitch_joint, left_hip_roll_joint, left_hip_yaw_joint, left_knee_joint,
                   left_ankle_pitch_joint, left_ankle_roll_joint, right_hip_pitch_joint, right_hip_roll_joint,
                   right_hip_yaw_joint, right_knee_joint, right_ankle_pitch_joint, right_ankle_roll_joint]
    from: 1.0
    to: 0.5
    steps: 6
  - name: upper_body
    torque_scale: [waist_yaw_joint, waist_roll_joint, waist_pitch_joint,
                   left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint, left_elbow_joint,
                   left_wrist_roll_joint, left_wrist_pitch_joint, left_wrist_yaw_joint,
                   right_shoulder_pitch_joint, right_shoulder_roll_joint, right_shoulder_yaw_joint,
                   right_elbow_joint, right_wrist_roll_joint, right_wrist_pitch_joint, right_wrist_yaw_joint]
    from: 1.0
    to: 0.5
    steps: 6
