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
    """Keeps a stream to its newest message, and follows its clock when it jumps back.

    `check(stamp)` says 'new' for a message at least as recent as the newest one so far
    (use it), 'old' for one stamped before it (late, reordered or replayed: do not use).
    But `jump_after` messages in a row stamped more than `max_age_ns` before the newest
    mean the clock itself went back (a restarted cell or bag, or a bogus future stamp
    taken earlier): the last of them is 'jump', and the stream goes on from it, so one
    bad stamp cannot stop a stream for good.
    """

    def __init__(self, max_age_ns, jump_after=3):
        self.max_age_ns, self.jump_after = int(max_age_ns), int(jump_after)
        self.newest, self._far_in_a_row = None, 0

    def check(self, stamp_ns):
        """Return 'new', 'old' or 'jump' for a message stamped `stamp_ns` (int ns)."""
        stamp_ns = int(stamp_ns)
        if self.newest is None or stamp_ns >= self.newest:
            self.newest, self._far_in_a_row = stamp_ns, 0
            return 'new'
        if stamp_ns >= self.newest - self.max_age_ns:
            return 'old'
        self._far_in_a_row += 1
        if self._far_in_a_row < self.jump_after:
            return 'old'
        self.newest, self._far_in_a_row = stamp_ns, 0
        return 'jump'
