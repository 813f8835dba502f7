"""Approximate-time synchronisation of several input streams, as pure logic.

message_filters is not on PyPI, so this stands in for its ApproximateTimeSynchronizer.
Policy (first acceptable set): each arriving message is a pivot; from every other input's
queue the message nearest the pivot in time is taken; if all are present and their stamps
span at most `slop`, the set is emitted at once and it and everything as old or older
leave the queues. A message older than the last one emitted from its input is dropped (out of
order), as is the oldest message of a full queue. Both are counted, for diagnostics.

A clock that jumps back (a restarted cell or bag, or a bogus future stamp that was
emitted) would make every later message out of order: after `jump_after` messages in a
row on one input that are more than `jump_ns` older than its last emitted one, the
synchroniser starts afresh from them (counted as a clock jump).
"""

import bisect
from dataclasses import dataclass


@dataclass
class SyncStats:
    """Counts of what the synchroniser did, for diagnostics."""

    emitted: int = 0
    dropped_out_of_order: int = 0
    dropped_queue_full: int = 0
    clock_jumps: int = 0


class ApproximateTimeSynchronizer:
    """Group one message from each of `n_inputs` inputs whose stamps lie within `slop_ns`.

    Args:
        n_inputs: number of input streams (>= 1).
        queue_size: messages kept per input while waiting for partners (>= 1).
        slop_ns: the largest spread of stamps in one emitted set, nanoseconds (>= 0).
        jump_ns, jump_after: how far back (ns) and how many messages in a row make a
            clock jump (see the module).
    """

    def __init__(self, n_inputs, queue_size=10, slop_ns=50_000_000, jump_ns=1_000_000_000,
                 jump_after=3):
        if n_inputs < 1 or queue_size < 1 or slop_ns < 0 or jump_after < 1:
            raise ValueError('need n_inputs >= 1, queue_size >= 1, slop_ns >= 0 and '
                             f'jump_after >= 1, got {n_inputs}, {queue_size}, {slop_ns}, '
                             f'{jump_after}')
        self.n_inputs, self.queue_size, self.slop_ns = n_inputs, queue_size, int(slop_ns)
        self.jump_ns, self.jump_after = int(jump_ns), int(jump_after)
        self.stats = SyncStats()
        self.reset()

    def reset(self):
        """Forget every queued message and the last emitted stamps."""
        self._stamps = [[] for _ in range(self.n_inputs)]
        self._items = [[] for _ in range(self.n_inputs)]
        self._last_emitted = [None] * self.n_inputs
        self._far_back = [0] * self.n_inputs  # messages in a row far older than the last

    def add(self, index, stamp_ns, item):
        """Queue `item` stamped `stamp_ns` on input `index`.

        Returns:
            the emitted set as a tuple (one item per input, in input order), or None.
        """
        if not 0 <= index < self.n_inputs:
            raise IndexError(f'input {index} out of range 0..{self.n_inputs - 1}')
        stamp_ns = int(stamp_ns)
        last = self._last_emitted[index]
        if last is not None and stamp_ns <= last:
            far = stamp_ns < last - self.jump_ns
            self._far_back[index] = self._far_back[index] + 1 if far else 0
            if self._far_back[index] < self.jump_after:
                self.stats.dropped_out_of_order += 1
                return None
            self.stats.clock_jumps += 1
            self.reset()
        self._far_back[index] = 0
        stamps, items = self._stamps[index], self._items[index]
        position = bisect.bisect_right(stamps, stamp_ns)
        stamps.insert(position, stamp_ns)
        items.insert(position, item)
        if len(stamps) > self.queue_size:
            del stamps[0], items[0]
            self.stats.dropped_queue_full += 1
        return self._match(stamp_ns)

    def _match(self, pivot):
        chosen = []
        for stamps in self._stamps:
            if not stamps:
                return None
            position = bisect.bisect_left(stamps, pivot)
            near = [i for i in (position - 1, position) if 0 <= i < len(stamps)]
            chosen.append(min(near, key=lambda i: abs(stamps[i] - pivot)))
        chosen_stamps = [stamps[i] for stamps, i in zip(self._stamps, chosen)]
        if max(chosen_stamps) - min(chosen_stamps) > self.slop_ns:
            return None
        group = tuple(items[i] for items, i in zip(self._items, chosen))
        for k, emitted in enumerate(chosen_stamps):
            self._last_emitted[k] = emitted
            # a message stamped the same as the one emitted leaves too: emitted later it
            # would repeat that stamp, which an input's sets never do
            kept = bisect.bisect_right(self._stamps[k], emitted)
            del self._stamps[k][:kept], self._items[k][:kept]
        self.stats.emitted += 1
        return group
