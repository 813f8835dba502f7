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

# The table (or drawing board) top in the base frame: a point on it and its upward normal.
surface:
  point: [0.0, 0.0, 0.0]
  normal: [0.0, 0.0, 1.0]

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
  # What hangs below the force sensor (gripper, bubbles, tool): its weight is taken out of
  # the measured wrench, so that turning the wrist does not read as contact. The simulated
  # cell's sensor measures contact only: mass 0.
  payload:
    mass: 0.0                   # kg
    centre_of_mass: [0.0, 0.0, 0.15]  # m, in the force sensor's frame
  # The arm bridge's absolute limits, in the base frame, never re-centred at activation:
  # these are the simulated cell's (its base under the grasp plane, the table at z = 0);
  # set your cell's. A delta that would leave them is shortened to stay inside.
  limits:
    flange_box: {min: [-0.25, -0.6, 0.05], max: [0.25, 0.6, 0.7]}   # m
    grasp_box: {min: [-0.05, -0.4, 0.0], max: [0.05, 0.4, 0.45]}     # m
    nominal_rotation: [0.0, 0.0, 0.0, 1.0]   # the grasp frame's, z up
    max_tilt_deg: 100.0         # the grasp's z from the nominal z (the simulated feeds reach 90)
    max_rotation_deg: 120.0     # the grasp's whole rotation from the nominal
    surface_margin: 0.005       # m: no gripper point comes closer to the surface
    # the gripper's lowest outside: each membrane's rim (semi-axes 44 and 33 mm), grasp frame
    gripper_points:
      - [-0.025, 0.044, 0.0]
      - [-0.025, 0.0311, 0.0233]
      - [-0.025, 0.0, 0.033]
      - [-0.025, -0.0311, 0.0233]
      - [-0.025, -0.044, 0.0]
      - [-0.025, -0.0311, -0.0233]
      - [-0.025, 0.0, -0.033]
      - [-0.025, 0.0311, -0.0233]
      - [0.025, 0.044, 0.0]
      - [0.025, 0.0311, 0.0233]
      - [0.025, 0.0, 0.033]
      - [0.025, -0.0311, 0.0233]
      - [0.025, -0.044, 0.0]
      - [0.025, -0.0311, -0.0233]
      - [0.025, 0.0, -0.033]
      - [0.025, 0.0311, -0.0233]

# The gripper bridge's limits on what it commands: never narrower than min_width, where the
# fingers start to squeeze the membranes against each other; max_effort caps a goal's.
gripper:
  min_width: 0.005              # m, the grasp width
  max_width: 0.1                # m
  max_effort: 20.0              # N
