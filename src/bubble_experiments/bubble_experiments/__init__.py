"""The simulated cell's harness: closed loops, experiments, the demo and simulated collection.

Everything that drives `bubble_sim` lives here, so that the packages that run on the real
cell (bubble_msgs_py, bubble_perception, bubble_dynamics, bubble_mppi) never import or
start the simulator.
"""
