# The controller's parameters (ros2 run bubble_mppi controller --ros-args --params-file ...);
# cell.launch.py and the off-cell loop start it with this file. Defaults are the paper's
# (table 3) but lambda (see ControllerParams). Keyed /** so that one file serves the node under
# any name or namespace; see `controller --help` for every parameter.
/**:
  ros__parameters:
    autostart: false          # true: configure and activate at start-up (unattended setups)
    task: pivoting            # or drawing
    model: membrane           # membrane, linear, object_pose, fixed, jacobian, pseudo_random
    checkpoint: ''            # empty: the shipped <task>_<model>.pt of bubble_dynamics
    d_env: 0.015              # pivoting: the most one action moves toward the table, m
    alpha_impedance: 0.005    # drawing: the most one action lifts, m
    goal_angle_deg: 0.0       # pivoting goal until /controller/goal says otherwise
    pivoting_press_force: 5.0 # N: pivoting's goal wrench from the table
    drawing_press_force: 2.0  # N: drawing's goal wrench from the board
    lift_weight: 100.0        # per m^2 of predicted lift-off (0: no penalty)
    device: auto              # CUDA where torch can use it, else cpu; or cpu, cuda, cuda:N
    threads: 0                # torch CPU threads; 0: torch's default, one per core
    rate: 10.0                # periodic mode, Hz
    max_steps: 0              # stop after this many actions; 0: never
    calibration_file: ''      # camera extrinsics and surface; empty: the shipped calibration.yaml
    episode_file: ''          # e.g. /var/tmp/controller_episode.json: a restart goes on with it
    mode: blocking            # one action per settled observation; or periodic
    max_input_age: 1.0        # s: no motion while an input is older
    goal_tolerance_deg: 4.0   # pivoting: hold while the estimate is this close to the goal
    lost_imprint_cap: true    # imprint lost: act on the latest estimate, the grip kept from opening
    num_samples: 100          # N
    horizon: 2                # T
    lambda: 0.0001            # the paper's 0.01 weighs our m^2 costs all the same
    sigma_fraction: 0.1       # noise sigma, fraction of each action's range (paper: 0.3)
    iterations: 1             # MPPI rounds of sampling per action
    map_imprint_floor: 0.0015 # m, least deformation of a map's imprint point (paper: 0.003)
    width_nominal: middle     # the nominal grasp width: the width band's middle, or start
    turn_gain: false          # pivoting: scale predicted turns by the episode's observed ones
    wrench_offset: true       # predicted wrenches less the model's offset at a null action
    predicted_pose: icp       # or readout: membrane / linear models' pose readout, not ICP
    icp_mode: fast            # or exact
    icp_iterations: 20        # ICP iterations for predicted states
    icp_min_axis_ratio: 3.0   # variances closer than this: start at the live axis (0: the paper)
    seed: 0                   # seeds the MPPI sampling
