# A design change: Go2 carrying a payload on its trunk, modelled as the base link's mass and
# inertia scaled from 1 (6.9 kg) to 2.5, in the SRDF standing posture on its four feet.
#   comanip study examples/go2_payload.yaml
name: go2_payload
robot: go2
weighting: torque_limits
friction: true
sweep:
  - name: base_mass
    mass_scale: [base]
    from: 1.0
    to: 2.5
    steps: 7
