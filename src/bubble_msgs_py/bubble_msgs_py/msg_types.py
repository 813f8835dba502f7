"""ROS 2 interface names ('pkg/msg/Type') <-> generated Python message classes."""

import importlib

from bubble_msgs_py.contract import ContractError


def message_class(type_name):
    """Return the Python class of a ROS 2 message type such as 'sensor_msgs/msg/Image'.

    Raises:
        ContractError: a malformed name, or a type whose package is not installed.
    """
    parts = type_name.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise ContractError(f'message type {type_name!r} is not of the form pkg/msg/Type')
    package, _, name = parts
    try:
        module = importlib.import_module(f'{package}.msg')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise ContractError(
            f'message type {type_name!r} is not installed (no {package}.msg.{name})') from None


def type_name(msg_class):
    """Return the ROS 2 interface name ('pkg/msg/Type') of a generated message class."""
    package = msg_class.__module__.split('.')[0]
    return f'{package}/msg/{msg_class.__name__}'
