"""Message definitions for bag metadata, from rosbags' ROS 2 Jazzy type store.

Also the one message of a cell's bags that has no rclpy class off the cell,
tf2_msgs/TFMessage, read and written through the same store.
"""

from functools import lru_cache

from bubble_msgs_py.bag.errors import BagError
from bubble_msgs_py.pose import transform_stamped_to_matrix
from bubble_msgs_py.se3 import matrix_to_quaternion
from bubble_msgs_py.stamp import NS_PER_S, time_to_ns
import numpy as np
from rosbags.typesys import get_typestore, Stores

TF_MESSAGE = 'tf2_msgs/msg/TFMessage'
JOINT_STATE = 'sensor_msgs/msg/JointState'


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


def joint_state_cdr(msg):
    """Return canonical CDR bytes of an rclpy sensor_msgs/JointState.

    rclpy pads an empty float64 sequence to 8-byte alignment where rosbags does not, so a
    JointState without velocities or efforts does not round-trip through `canonical_cdr`;
    its fields are serialized by rosbags directly.
    """
    store = jazzy_typestore()
    types = store.types
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=msg.header.stamp.sec,
                                                   nanosec=msg.header.stamp.nanosec),
        frame_id=msg.header.frame_id)
    as_array = lambda values: np.asarray(values, dtype=np.float64)  # noqa: E731
    state = types[JOINT_STATE](header=header, name=list(msg.name),
                               position=as_array(msg.position),
                               velocity=as_array(msg.velocity), effort=as_array(msg.effort))
    return bytes(store.serialize_cdr(state, JOINT_STATE))


def tf_message_transforms(data):
    """Return the (parent, child, T_parent_child (4, 4), stamp ns) of a TFMessage's CDR.

    Frame ids lose a leading '/' (tf2's old spelling of the same frame).

    Raises:
        BagError: the bytes are no TFMessage.
    """
    try:
        message = jazzy_typestore().deserialize_cdr(bytes(data), TF_MESSAGE)
    except Exception as err:  # noqa: B902 - rosbags fails on bad bytes in many ways
        raise BagError(f'not a valid {TF_MESSAGE}: {type(err).__name__}: {err}') from None
    return [(edge.header.frame_id.lstrip('/'), edge.child_frame_id.lstrip('/'),
             transform_stamped_to_matrix(edge), time_to_ns(edge.header.stamp))
            for edge in message.transforms]


def tf_message_cdr(transforms):
    """Return the CDR bytes of a TFMessage of (parent, child, T_parent_child (4, 4), stamp ns)."""
    store = jazzy_typestore()
    types = store.types
    edges = []
    for parent, child, matrix, stamp_ns in transforms:
        x, y, z, w = matrix_to_quaternion(matrix[:3, :3])
        header = types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=int(stamp_ns // NS_PER_S),
                                                       nanosec=int(stamp_ns % NS_PER_S)),
            frame_id=parent)
        transform = types['geometry_msgs/msg/Transform'](
            translation=types['geometry_msgs/msg/Vector3'](*map(float, matrix[:3, 3])),
            rotation=types['geometry_msgs/msg/Quaternion'](float(x), float(y), float(z),
                                                           float(w)))
        edges.append(types['geometry_msgs/msg/TransformStamped'](header, child, transform))
    return bytes(store.serialize_cdr(types[TF_MESSAGE](transforms=edges), TF_MESSAGE))
