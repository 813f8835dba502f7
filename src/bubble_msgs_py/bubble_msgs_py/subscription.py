"""Subscriptions that take the serialized message and decode it in Python.

A typed rclpy subscription whose message does not decode is dropped inside the rmw layer:
the node survives, but nothing counts it and the log fills with rcutils error-state
warnings. Taking the bytes and deserializing here makes an undecodable message one more
counted, throttled cause on /diagnostics (docs/design.md, bad input), like any other.
"""

from bubble_msgs_py.decoders import DECODERS
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.qos import to_rclpy
from rclpy.serialization import deserialize_message


def subscribe_decoded(node, topic, callback, health, qos=None, cause=None, drain=0):
    """Subscribe `node` to a contract `Topic`; `callback(msg)` gets each decoded message.

    `health` (an InputHealth) counts and logs messages that do not decode; `qos` (a
    QosSpec) overrides the topic's. With `cause`, each message also goes through the
    topic's contract decoder (bubble_msgs_py.decoders) and `callback(msg, value)` gets
    both; one that breaks the contract is dropped, counted and logged as `cause`.
    With `drain` > 0, each callback the executor runs also takes up to `drain` more messages
    already queued: rclpy's executor rebuilds its wait set for every message it takes,
    which at a driver's 1 kHz costs more than the message, and a subscription that falls
    behind loses the oldest of its history. Returns the rclpy subscription.
    """
    msg_class = message_class(topic.msg_type)
    decoder = None if cause is None else DECODERS[topic.name]

    def on_raw(data):
        try:
            msg = deserialize_message(data, msg_class)
        except Exception as err:  # noqa: B902 - any undecodable message is dropped
            return health.drop(node.get_logger(), f'undecodable {topic.name}', err)
        if decoder is None:
            return callback(msg)
        try:
            value = decoder(msg)
        except ValueError as err:  # ContractError, or a value numpy cannot take
            return health.drop(node.get_logger(), cause, err)
        callback(msg, value)

    def on_raw_drained(data):
        on_raw(data)
        for _ in range(drain):
            with subscription.handle:
                taken = subscription.handle.take_message(msg_class, True)
            if taken is None:
                return
            on_raw(taken[0])
    subscription = node.create_subscription(msg_class, topic.name,
                                            on_raw_drained if drain else on_raw,
                                            to_rclpy(qos or topic.qos), raw=True)
    return subscription
