# The deformation node's parameters (ros2 run bubble_perception deformation --ros-args
# --params-file deformation.yaml); cell.launch.py and the off-cell loop start it with this file.
# Keyed /** so that one file serves the node under any name or namespace; see
# `deformation --help` for every parameter.
/**:
  ros__parameters:
    reference_frames: 10        # depth pairs averaged into the reference of the empty membranes
    reference_file: ''          # e.g. /var/tmp/bubble_reference.npz: a restart keeps the reference
    sync_slop: 0.02             # s, the largest stamp difference of a left/right pair
    calibration_file: ''        # camera extrinsics; empty: the nominal calibration.yaml
    crop_top: 15                # first row of the 140-row crop of the 171-row depth image
    crop_left: 24               # first column of the 175-column crop of the 224-column image
    left_frame: ''              # frame id the left camera must stamp; '': any (see camera:=)
    right_frame: ''             # the same for the right camera
    min_deformation: 0.003      # m: the imprint keeps deeper points
    top_fraction: 0.1           # imprint: the fraction of most deformed points kept
    cluster_radius: 0.015       # m, the imprint's cluster radius
