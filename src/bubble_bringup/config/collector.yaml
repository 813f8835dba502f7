# The collector's parameters (ros2 run bubble_dynamics collector --ros-args --params-file
# collector.yaml); cell.launch.py collector:=true starts it with this file, in the
# controller's place. The defaults are the cell's: a person feeds the tool between sequences
# and calls `collector_feed --tool NAME`; the grasp is judged from the membranes.
/**:
  ros__parameters:
    # set up once
    task: pivoting                  # 'pivoting' or 'drawing'
    bag: transitions                # output bag folder; where it exists, a new bag run_NNN in it
    transitions: 100                # kept transitions to record (whole sequences)
    epsilon: 0.15                   # drawing: probability of a random action
    max_lift: 0.02                  # pivoting: m, the largest upward move of a random action
    seed: 0                         # seeds the policies
    calibration_file: ''            # its surface section is the drawing board; '': the shipped one
    reset_service: ''               # '': a person feeds the tool; /sim_cell/reset in simulation
    tool_pose_topic: /tool/pose     # tool pose for the drawing policy, the bag and the grasp check
    in_grasp_topic: ''              # '': the grasp from the membranes; /sim/tool_in_grasp (sim)
    # auto: the arm bridge's settled report once heard, else the streams; streams; arm_bridge
    settled_source: auto
    flush_period: 1.0               # wall s between bag chunk flushes
    # read as the collection goes: may be changed at run time
    sequence_length: 5              # actions per pivoting sequence / drawing episode
    random_line_fraction: 0.3333333333333333  # drawing: share of random-line episodes
    reference_frames: 10            # empty-membrane depth pairs recorded first (0: none)
    tool: ''                        # name of the tool fed (collector_feed --tool sets it)
    tool_id: ''                     # the fed tool's own label or serial (collector_feed --tool-id)
    grasp_imprint: 0.002            # m: tactile deformation above which the tool is held
    tool_pose_age: 1.0              # s (stamps): how far a tool pose may lag the tactile signature
    settle_timeout: 10.0            # s (stamps) an action may take to settle
    feed_timeout: 0.0               # wall s to wait for the tool to be fed (0: forever)
