"""Time stamps: builtin_interfaces/Time and std_msgs/Header <-> integer nanoseconds."""

from builtin_interfaces.msg import Time
from std_msgs.msg import Header

NS_PER_S = 1_000_000_000


def time_to_ns(stamp):
    """Return a builtin_interfaces/Time as integer nanoseconds since the epoch."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_time(ns):
    """Return integer nanoseconds (>= 0) as a builtin_interfaces/Time."""
    ns = int(ns)
    if ns < 0:
        raise ValueError(f'a ROS time stamp cannot be negative, got {ns} ns')
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def make_header(stamp_ns=0, frame_id=''):
    """Return a std_msgs/Header with the stamp in nanoseconds and the frame id."""
    return Header(stamp=ns_to_time(stamp_ns), frame_id=frame_id)
