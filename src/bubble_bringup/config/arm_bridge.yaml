# The arm bridge's parameters (ros2 run bubble_bringup arm_bridge --ros-args --params-file ...).
# Keyed /** so that one file serves the node under any name or namespace; see
# `arm_bridge --help` for what each one means.
/**:
  ros__parameters:
    backend: pose                   # pose: /arm/target_pose; twist: /arm/target_twist
    twist_stamped: true             # twist: TwistStamped; false: Twist (the LBR FRI stack)
    pose_source: tf                 # the measured flange: tf (/tf, /tf_static) or topic
    target_controller: ''           # pose: the FZI controller node whose frames to check
    rate: 100.0                     # Hz, the command stream
    base_frame: base_link           # the driver's base frame id
    flange_frame: tool0             # the driver's flange (end-effector) frame id
    grasp_frame: grasp_frame        # the frame id of the deltas
    sensor_frame: ft_sensor         # the frame id of the measured wrench
    calibration_file: ''            # with the arm and surface sections; '': the shipped one
    autostart: false                # true: configure at start, activate once measured
    max_force: 25.0                 # N of contact at the grasp: beyond it, hold until activate
    max_torque: 2.5                 # N m at the grasp
    state_timeout: 0.25             # s without a measured pose or wrench: the deadman holds
    command_timeout: 1.0            # s: an older delta is dropped
    max_step: 0.05                  # m per delta
    max_step_rotation: 0.6          # rad per delta
    max_linear_speed: 0.1           # m/s of the commanded flange
    max_angular_speed: 1.0          # rad/s
    twist_gain: 2.0                 # 1/s, twist backend
    settle_tolerance: 0.002         # m; settled: still and at the equilibrium
    settle_rotation_tolerance: 0.02 # rad
    settle_speed: 0.005             # m/s: still below it
    max_pose_jump: 0.03             # m between two measured poses: a restart or a push, hold
    max_pose_jump_rotation: 0.3     # rad
    max_tracking_error: 0.05        # m, target and measured flange apart: hold after...
    max_tracking_rotation: 0.5      # rad
    tracking_timeout: 1.0           # s
