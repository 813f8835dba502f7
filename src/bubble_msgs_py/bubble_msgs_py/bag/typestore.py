"""Message definitions for bag metadata, from rosbags' ROS 2 Jazzy type store."""

from functools import lru_cache

from bubble_msgs_py.bag.errors import BagError
from rosbags.typesys import get_typestore, Stores


@lru_cache(maxsize=1)
def jazzy_typestore():
    """Return the rosbags type store of ROS 2 Jazzy's standard interfaces."""
    return get_typestore(Stores.ROS2_JAZZY)


def message_definition(msg_type):
    """Return (msgdef text, RIHS01 hash) of a message type such as 'sensor_msgs/msg/Image'."""
    store = jazzy_typestore()
    if msg_type not in store.fielddefs:
        raise BagError(f'message type {msg_type!r} is not in the ROS 2 Jazzy type store; '
                       'only standard interfaces can be recorded')
    msgdef, _ = store.generate_msgdef(msg_type, ros_version=2)
    return msgdef, store.hash_rihs01(msg_type)


def canonical_cdr(data, msg_type):
    """Return CDR bytes of a serialized message with its alignment padding zeroed.

    rclpy's serializer leaves padding bytes uninitialised, so the same message can
    serialize to different bytes; re-serializing through rosbags makes them canonical, for
    bags that must be reproducible byte for byte.
    """
    store = jazzy_typestore()
    return bytes(store.serialize_cdr(store.deserialize_cdr(data, msg_type), msg_type))
