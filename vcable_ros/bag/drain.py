"""Take every message DDS holds for a set of raw subscriptions, in receive-time order.

The receive time is the middleware's (rmw message info `received_timestamp`, the
time the sample reached the reader), as rosbag2's recorder takes it
(rosbag2_transport 0.26.5, recorder.cpp, create_subscription: `received_timestamp`
and `source_timestamp` of `get_rmw_message_info()`): a recorder busy closing a
split delays when a message is written, never the time recorded for it.

One drain takes every subscription's queue dry with `take_message` (about 2 µs a
message against some 35 µs for an executor callback each), so the cost per message
falls as the backlog grows: a recorder that falls behind catches up.  Messages
received after the drain began are held back to the next drain, when every topic's
messages up to that time have been taken: the writer gets one stream ordered by
receive time across topics.
"""

import time
from bisect import bisect_right
from operator import itemgetter


class Drain:
    """Raw subscriptions drained into `write(topic, received_ns, sent_ns, data)`."""

    def __init__(self, write):
        self._write = write
        self._subscriptions = []   # (topic, subscription)
        self._batch = []           # (received_ns, sent_ns, order, topic, data)
        self._order = 0            # ties in received_ns keep the order of taking

    def add(self, topic, subscription):
        self._subscriptions.append((topic, subscription))

    def put(self, topic, data, info):
        """A message an executor callback took (`callback(data, info)`)."""
        now = time.time_ns()
        self._order += 1
        self._batch.append((info['received_timestamp'] or now, info['source_timestamp'] or now,
                            self._order, topic, data))

    def __call__(self, flush=False):
        """Take what every subscription holds; write, in receive-time order, what was
        received before this drain began (everything if `flush`). Returns the count written."""
        began = time.time_ns()
        batch = self._batch
        for topic, subscription in self._subscriptions:
            handle, msg_type = subscription.handle, subscription.msg_type
            with handle:
                while True:
                    taken = handle.take_message(msg_type, True)
                    if taken is None:
                        break
                    data, info = taken
                    self._order += 1
                    batch.append((info['received_timestamp'] or began,
                                  info['source_timestamp'] or began, self._order, topic, data))
        batch.sort()
        ready = len(batch) if flush else bisect_right(batch, began, key=itemgetter(0))
        write = self._write
        for received, sent, _, topic, data in batch[:ready]:
            write(topic, received, sent, data)
        self._batch = batch[ready:]
        return ready

