# gripper_bridge: the grasp width (m) to and from the gripper's driver.
#   ros2 run bubble_bringup gripper_bridge --ros-args --params-file gripper_bridge.yaml
# Set the finger convention to the driver's: a JointState of closed fingers should give
# /gripper/width 0.0, and one of fingers opened by 10 mm each 0.02.
/**:
  ros__parameters:
    # 'joint_trajectory' (a position controller) or 'gripper_action' (control_msgs)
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
    # m: commanded grasp widths are clamped to [min_width, max_width]
    min_width: 0.0
    max_width: 0.1
    # m: a joint state whose fingers disagree by more is dropped
    finger_tolerance: 0.002
    # gripper_action: the goal's max_effort (N)
    max_effort: 20.0
    # joint_trajectory: seconds from now to reach the commanded width
    trajectory_time: 0.5
    # gripper_action: the GripperCommand action's name
    action_name: /gripper_controller/gripper_cmd
    # configure and activate at start-up; false: wait for `ros2 lifecycle set`
    autostart: false
