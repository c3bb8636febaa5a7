# comanip_node parameters: every parameter with its default and meaning.
# An empty list may be written [] (rcl reads it untyped; the node takes it as empty) or, as below, [""]
# for names ([0.0] for 'weights': unset).
/**:
  ros__parameters:
    # --- robot model: the first of these that is set is used; a new /robot_description rebuilds it
    robot_description: ""                 # URDF XML
    urdf_path: ""                         # URDF file, or package://example-robot-data/robots/...
    robot_description_topic: /robot_description   # std_msgs/String, transient local; "" disables
    floating_base: true                   # free-flying base (legged robot); false for a fixed base
    passive_joints: [""]                  # joints without actuator
    effort_limit_joints: [""]             # override URDF effort limits for these joints ...
    effort_limit_values: [0.0]            # ... with these values (N m or N), same order

    # --- the metric (changeable at run time)
    weighting: torque_limits              # torque_limits | torque_limits_unscaled | identity | diagonal | joint_accelerations
    weights: [0.0]                        # diagonal of W for 'diagonal' (1 value or one per actuated joint)
    joint_weights: [1.0]                  # Wq for 'joint_accelerations' (1 value or nv values)

    # --- inputs
    joint_states_topics: [joint_states]   # sensor_msgs/JointState streams, merged by joint name
    joint_timeout: 0.5                    # s: older joint positions skip the cycle
    max_rate: 0.0                         # Hz: evaluate at most this often; 0 = every joint_states message
    contacts: [""]                        # contact frames; configure each under contact.<frame>
    # contact:
    #   left_sole_link:
    #     kind: surface                   # point (3 rows) | surface (6 rows, flat foot)
    #     source: wrench                  # always | bool (std_msgs/Bool) | wrench (geometry_msgs/WrenchStamped)
    #     topic: /left_ankle_ft
    #     force_on: 30.0                  # N: in contact above this normal force ...
    #     force_off: 15.0                 # N: ... out of contact below this one
    #     normal_axis: z                  # axis of the wrench frame along the contact normal
    #     timeout: 0.25                   # s: silent longer than this = stale
    #     mu: 0.7                         # friction coefficient (feasible_set: friction)
    #     f_min: 0.0                      # N: least normal force
    #     friction_normal: world          # point contacts: world (z up) | x | y | z | -x | -y | -z of the frame
    #     pyramid_faces: 4                # point contacts: faces of the linearised friction cone
    #     sole_half_length: 0.1           # m: surface contacts: half the sole's length (frame x)
    #     sole_half_width: 0.05           # m: surface contacts: half the sole's width (frame y)
    #     sole_offset: [0.0, 0.0, 0.0]    # m: surface contacts: the sole's centre in the frame
    stale_policy: hold                    # stale contact source: hold its last state | release the contact
    base_orientation: auto                # auto | odometry | imu | contacts | level
    odometry_topic: ""                    # nav_msgs/Odometry of the base ("" disables)
    imu_topic: ""                         # sensor_msgs/Imu on the base ("" disables)
    base_timeout: 0.5                     # s: older odometry / IMU messages are not used

    # --- outputs (rates, scale and thresholds changeable at run time)
    frame_id: ""                          # output frame; "" = the URDF root link (the base)
    marker_rate: 30.0                     # Hz of ~/markers
    marker_scale: 0.002                   # m of marker per m/s^2
    diagnostics_rate: 1.0                 # Hz of /diagnostics
    area_warn: 0.0                        # (m/s^2)^2: WARN below this horizontal area (0 disables)
    area_error: 0.0                       # (m/s^2)^2: ERROR below this horizontal area (0 disables)

    # --- the exact feasible sets (changeable at run time)
    feasible_set: none                    # none | torque (the torque-limit zonotope, every cycle) | friction
    feasible_rate: 50.0                   # Hz of the friction set (computed beside the evaluations)
    guaranteed_acceleration_warn: 0.0     # m/s^2: WARN below this guaranteed horizontal acceleration (0 disables)
    guaranteed_acceleration_error: 0.0    # m/s^2: ERROR below it (0 disables)
