# The paper's Fig. 4 (Azad, Babic, Mistry, ICRA 2017) as a study: the five-link planar chain (unit
# links and masses, first joint passive, torque limits 1 N m, no gravity) in two configurations,
# compared by the joint-acceleration ellipse of Wq = I (eqs. 19-21: the CoM accelerations of joint
# accelerations of unit norm; the larger, the smaller the joint accelerations a CoM acceleration
# needs) and by the exact torque-limit set (its polygon, the zonotope columns).
#   comanip study examples/paper_fig4.yaml
name: paper_fig4
robot: {planar: 5}
weighting: {name: joint_accelerations, joint_weights: 1.0}
postures:                     # rad: comanip_ros.paper.figures.FIGURE_4_CONFIGURATIONS
  configuration_1: {joint1: 1.0, joint2: 0.8, joint3: -0.9, joint4: 1.1, joint5: 0.9}
  configuration_2: {joint1: 1.3, joint2: -1.2, joint3: 1.4, joint4: -1.3, joint5: 1.2}
