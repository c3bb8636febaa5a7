# Go2 widens its stance: every hip abduction joint turns the leg outwards by w (left legs +w,
# right legs -w), from feet under the body's midline to a wide sprawl. Thighs and calves keep the
# SRDF standing posture (hip abduction there: 0.068 rad). The four feet stay at one height.
#   comanip study examples/go2_stance_width.yaml
name: go2_stance_width
robot: go2                    # four point contacts at the feet
weighting: torque_limits
friction: {mu: 0.7}           # point contacts: the inner friction pyramid, world z normal
sweep:
  - name: width
    joints: {FL_hip_joint: 1.0, RL_hip_joint: 1.0, FR_hip_joint: -1.0, RR_hip_joint: -1.0}
    from: -0.2                # rad: feet tucked in, under the body
    to: 0.5                   # rad: wide
    steps: 15
