# Nominal camera extrinsics of the two Soft Bubbles (the simulated cell uses these).
# Each camera sits behind its membrane, 100 mm from the undeformed apex, looking at the
# grasp centre; image "up" is the grasp frame's +z. See bubble_msgs_py/calibration.py.
bubbles:
  left:
    camera_frame: bubble_left_camera_optical_frame
    # optical z = grasp +x, optical x = grasp -y, optical y = grasp -z
    apex_to_camera:
      translation: [-0.10, 0.0, 0.0]
      rotation: [-0.5, 0.5, -0.5, 0.5]
  right:
    camera_frame: bubble_right_camera_optical_frame
    # optical z = grasp -x, optical x = grasp +y, optical y = grasp -z
    apex_to_camera:
      translation: [0.10, 0.0, 0.0]
      rotation: [-0.5, -0.5, 0.5, 0.5]

# The gripper's mounting on the arm (the arm bridge reads it; the simulated cell's driver
# interface uses it too). The grasp frame hangs 200 mm below the flange, turned half a turn
# about x: the flange's z points out of the flange, down toward the table, where the grasp
# frame's z points up. The force sensor sits between flange and gripper, 50 mm below the
# flange, axes as the flange's.
arm:
  # T_flange_grasp: the grasp frame in the flange frame
  flange_to_grasp:
    translation: [0.0, 0.0, 0.20]
    rotation: [1.0, 0.0, 0.0, 0.0]
  # T_sensor_grasp: the grasp frame in the force sensor's frame
  sensor_to_grasp:
    translation: [0.0, 0.0, 0.15]
    rotation: [1.0, 0.0, 0.0, 0.0]
