"""Node health: bad-input bookkeeping (log once per cause, count always) and diagnostics.

The policy of docs/design.md: a node never dies on a bad message; it drops or repairs
it, logs it once per cause (then at most every `log_period_s`), and reports the counts on
/diagnostics. This module is that bookkeeping, without rclpy.
"""

from collections import Counter
import time

from bubble_msgs_py.stamp import make_header
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


class InputHealth:
    """Counts problems by cause and tells the caller when a cause is worth logging."""

    def __init__(self, log_period_s=10.0, clock=time.monotonic):
        self.counts = Counter()
        self._last_logged = {}
        self._period, self._clock = log_period_s, clock

    def drop(self, logger, cause, detail=''):
        """Count a dropped input of `cause` and log it (once per cause and period)."""
        if self.report(cause):
            suffix = f': {detail}' if detail else ''
            logger.warning(f'dropped input: {cause}{suffix}')

    def values(self):
        """Return the counts as diagnostic values: {'count <cause>': n}."""
        return {f'count {cause}': n for cause, n in self.counts.items()}

    def report(self, cause):
        """Count one occurrence of `cause`; return True if it should be logged now."""
        self.counts[cause] += 1
        now = self._clock()
        last = self._last_logged.get(cause)
        if last is None or now - last >= self._period:
            self._last_logged[cause] = now
            return True
        return False


def diagnostic_status(name, level, message, values=None, hardware_id=''):
    """Return a DiagnosticStatus; `values` is a dict, each value formatted as text."""
    pairs = [KeyValue(key=str(k), value=f'{v:.6g}' if isinstance(v, float) else str(v))
             for k, v in (values or {}).items()]
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=pairs)


def diagnostic_array(statuses, stamp_ns=0):
    """Return a DiagnosticArray of statuses stamped `stamp_ns`."""
    return DiagnosticArray(header=make_header(stamp_ns), status=list(statuses))
