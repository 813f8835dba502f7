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


class StampGuard:
    """Drops a stream's stale messages, and follows its clock when it jumps back.

    A message stamped more than `max_age_ns` before the newest one accepted is stale (a
    late or replayed message) and refused. But `jump_after` of them in a row mean the
    clock itself went back (a restarted cell or bag, or a bogus future stamp accepted
    earlier): the guard then starts afresh from them, so one bad stamp cannot stop a
    stream for good. `jumps` counts those restarts.
    """

    def __init__(self, max_age_ns, jump_after=3):
        self.max_age_ns, self.jump_after = int(max_age_ns), int(jump_after)
        self.newest, self.jumps, self._stale_in_a_row = None, 0, 0

    def accept(self, stamp_ns):
        """Return True if a message stamped `stamp_ns` (int ns) is to be used."""
        stamp_ns = int(stamp_ns)
        if self.newest is not None and stamp_ns < self.newest - self.max_age_ns:
            self._stale_in_a_row += 1
            if self._stale_in_a_row < self.jump_after:
                return False
            self.jumps += 1
            self.newest = None
        self._stale_in_a_row = 0
        self.newest = stamp_ns if self.newest is None else max(self.newest, stamp_ns)
        return True
