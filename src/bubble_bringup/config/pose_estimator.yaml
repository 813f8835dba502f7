# The pose estimator's parameters (ros2 run bubble_perception pose_estimator --ros-args
# --params-file pose_estimator.yaml); cell.launch.py and the off-cell loop start it with this file.
# Keyed /** so that one file serves the node under any name or namespace; see
# `pose_estimator --help` for every parameter.
/**:
  ros__parameters:
    mode: fast                  # ICP correspondences: fast (closest-point field) or exact
    iterations: 20              # ICP iterations
    start_noise_deg: 20.0       # ICP's start: the main axis turned at random up to this (A.3)
    min_axis_ratio: 3.0         # variances closer than this: no main axis, start at the prior (0: A.3)
    contact_threshold: 1.5      # N along the surface normal that means contact
    calibration_file: ''        # its surface section is the table or board; '': the shipped one
    max_input_age: 0.2          # s, the largest stamp gap between imprint and wrench or grasp pose
    device: auto                # CUDA where torch can use it, else cpu; or cpu, cuda, cuda:N
    seed: 0                     # seeds the random ICP start
