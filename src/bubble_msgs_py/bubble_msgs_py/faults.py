"""Network faults between two topics, as pure logic: drop, delay, duplicate, reorder, blackout.

The fault injector node (`fault_injector`) feeds every message it receives, as bytes, to a
`FaultInjector` and publishes what `due` hands back. Each message is dropped with
probability `drop`, held back to follow the next one with probability `reorder`, sent
twice with probability `duplicate`, and always `delay` seconds late; during the blackout
(`blackout_start` seconds after the first message, for `blackout_duration` seconds)
nothing gets through. Seeded: the same arrivals give the same faults.
"""

from dataclasses import dataclass
import heapq

import numpy as np


@dataclass(frozen=True)
class FaultPlan:
    """Probabilities in [0, 1] and times in seconds."""

    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay: float = 0.0
    blackout_start: float = 0.0
    blackout_duration: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for name in ('drop', 'duplicate', 'reorder'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name} must be a probability in [0, 1], got '
                                 f'{getattr(self, name)}')
        for name in ('delay', 'blackout_start', 'blackout_duration'):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'{name} must be >= 0 s, got {getattr(self, name)}')


class FaultInjector:
    """Decides, message by message, what reaches the other side and when."""

    def __init__(self, plan=FaultPlan()):
        self.plan = plan
        self.rng = np.random.default_rng(plan.seed)
        self.counts = {'received': 0, 'dropped': 0, 'blacked out': 0, 'duplicated': 0,
                       'reordered': 0, 'sent': 0}
        self._queue, self._order = [], 0
        self._held = None
        self._first = None

    def in_blackout(self, now):
        """Return True while the blackout lasts (now in seconds, any monotonic clock)."""
        if self._first is None or self.plan.blackout_duration <= 0.0:
            return False
        start = self._first + self.plan.blackout_start
        return start <= now < start + self.plan.blackout_duration

    def receive(self, now, data):
        """Take one message (any object) arriving at `now` (s)."""
        self.counts['received'] += 1
        if self._first is None:
            self._first = now
        if self.in_blackout(now):
            self.counts['blacked out'] += 1
            return
        plan = self.plan
        if self.rng.random() < plan.drop:
            self.counts['dropped'] += 1
            return
        copies = 2 if self.rng.random() < plan.duplicate else 1
        self.counts['duplicated'] += copies - 1
        if self._held is None and self.rng.random() < plan.reorder:
            self.counts['reordered'] += 1
            self._held = (data, copies)  # goes out right after the next message
            return
        self._schedule(now, data, copies)
        if self._held is not None:
            held, self._held = self._held, None
            self._schedule(now, *held)

    def _schedule(self, now, data, copies):
        for _ in range(copies):
            heapq.heappush(self._queue, (now + self.plan.delay, self._order, data))
            self._order += 1

    def due(self, now):
        """Return the messages to send by `now` (s), in their order."""
        out = []
        while self._queue and self._queue[0][0] <= now:
            out.append(heapq.heappop(self._queue)[2])
        self.counts['sent'] += len(out)
        return out
