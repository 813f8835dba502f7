"""The bubble-cell interface contract.

Topic names, frames, QoS and units; conversions between ROS messages and numpy; rosbag2 MCAP
bag tools; time synchronisation.
"""
