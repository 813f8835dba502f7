# gripper_bridge: the grasp width (m) to and from the gripper's driver.
#   ros2 run bubble_bringup gripper_bridge --ros-args --params-file gripper_bridge.yaml
# Set the finger convention to the driver's: a JointState of closed fingers should give
# /gripper/width 0.0, and one of fingers opened by 10 mm each 0.02. The widths commanded
# and the goals' effort are the calibration's (its gripper section).
/**:
  ros__parameters:
    # 'joint_trajectory' (a position controller), 'gripper_action' or
    # 'parallel_gripper_action' (control_msgs actions)
    backend: joint_trajectory
    # the driver's finger joints: one or two per finger, or one for the total gap
    joint_names: [left_finger_joint, right_finger_joint]
    # true: each joint is one finger's travel (grasp width: twice one, or the sum of two);
    # false: one joint is the whole gap
    per_finger: true
    # the joints' unit: 'm' or 'mm'
    unit: m
    # m: the joint position at closed fingers, in metres whatever the unit
    offset: 0.0
    # revolute fingers: 'joint:width ...' (rad:m), e.g. '0.0:0.085 0.8:0.0'; '': linear
    finger_table: ''
    # m: a joint state whose fingers disagree by more is dropped
    finger_tolerance: 0.002
    # joint_trajectory: seconds from receipt to reach the commanded width
    trajectory_time: 0.5
    # the action backends: the controller's action name
    action_name: /gripper_controller/gripper_cmd
    # calibration YAML with the gripper section; '': the shipped one
    calibration_file: ''
    # configure and activate at start-up; false: wait for `ros2 lifecycle set`
    autostart: false
