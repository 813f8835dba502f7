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
